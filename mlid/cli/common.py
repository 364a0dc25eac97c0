"""What the ``mlid`` sub-commands share: the user-error type, ``argparse`` types, user paths.

The paths a user names on the command line are checked here, before any work, and refused with
a :class:`CliError` that names the argument: a missing file, a directory where a file is
expected (or the reverse), no permission. An ``OSError`` raised later, deeper inside, is not
the user's path and keeps its traceback.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from identification.errors import MlidError

__all__ = [
    "CliError",
    "finite_float",
    "in_path",
    "nonneg_float",
    "nonneg_int",
    "out_dir",
    "out_path",
    "parse_arx_orders",
    "parse_columns",
    "parse_plant",
    "positive_float",
    "positive_int",
    "recipe_arg",
]


class CliError(MlidError):
    """A user error reported as ``mlid: error: ...`` with exit status 2."""


def in_path(text: str, what: str) -> Path:
    """The input file ``text``, checked to be a readable file.

    Parameters
    ----------
    text : str
        The path as given on the command line.
    what : str
        What the file holds, for the message (``"episode file"``).

    Raises
    ------
    CliError
        For a path with no file, a directory, or a file the user may not read.
    """
    path = Path(text)
    if path.is_dir():
        raise CliError(f"{text!r} is a directory; expected a file ({what})")
    if not path.is_file():
        raise CliError(f"no {what} at {text!r}")
    if not os.access(path, os.R_OK):
        raise CliError(f"cannot read the {what} {text!r}: permission denied")
    return path


def _check_writable_dir(flag: str, text: str, directory: Path) -> None:
    if not directory.is_dir():
        raise CliError(f"{flag} {text!r}: {str(directory)!r} is not a directory")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise CliError(f"{flag} {text!r}: cannot write in {str(directory)!r}: permission denied")


def out_path(text: str, suffixes: Sequence[str], flag: str = "--out") -> Path:
    """The output file ``text``, checked for a suffix and a writable, existing directory.

    Parameters
    ----------
    text : str
        The argument as given.
    suffixes : sequence of str
        Accepted suffixes, lower case with the dot (``".npz"``).
    flag : str
        The option's name, for the message.

    Raises
    ------
    CliError
        For another suffix, an existing directory of that name, or a directory that does
        not exist or cannot be written in.
    """
    path = Path(text)
    if path.suffix.lower() not in suffixes:
        raise CliError(f"{flag} {text!r}: unknown suffix; expected one of {', '.join(suffixes)}")
    if path.is_dir():
        raise CliError(f"{flag} {text!r} is a directory; expected a file name")
    if not path.parent.exists():
        raise CliError(f"{flag} {text!r}: directory {str(path.parent)!r} does not exist")
    _check_writable_dir(flag, text, path.parent)
    return path


def out_dir(text: str, flag: str = "--out") -> Path:
    """The output directory ``text``: an existing writable directory, or one that can be made.

    Nothing is created here: the caller creates the directory when it has something to write.

    Parameters
    ----------
    text : str
        The argument as given.
    flag : str
        The option's name, for the message.

    Raises
    ------
    CliError
        For an existing file of that name, or when the nearest existing folder above it is a
        file or cannot be written in.
    """
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise CliError(f"{flag} {text!r} exists and is not a directory")
    existing = next(p for p in (path, *path.parents) if p.exists())  # "." exists
    _check_writable_dir(flag, text, existing)
    return path


def parse_arx_orders(text: str, flag: str = "--arx-orders") -> tuple[int, int, int, int, int]:
    """``"NA,NBE,NBX,NKE,NKX"`` as five integers (``na >= 0``, ``nb >= 1``, ``nk >= 0``).

    Parameters
    ----------
    text : str
        The orders and delays as given after ``flag``, comma-separated [samples].
    flag : str
        The option that gave them (``--arx-orders``), named in the message.

    Raises
    ------
    CliError
        For anything but five such integers.
    """
    try:
        orders = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise CliError(f"{flag} expects NA,NBE,NBX,NKE,NKX integers; got {text!r}") from None
    if len(orders) != 5:
        raise CliError(f"{flag} expects 5 integers NA,NBE,NBX,NKE,NKX; got {len(orders)}")
    if any(v < m for v, m in zip(orders, (0, 1, 1, 0, 0), strict=True)):
        raise CliError(
            f"{flag} needs NA >= 0, NBE >= 1, NBX >= 1, NKE >= 0, NKX >= 0; got {text!r}"
        )
    na, nb_e, nb_x, nk_e, nk_x = orders
    return na, nb_e, nb_x, nk_e, nk_x


def parse_columns(text: str, flag: str = "--columns") -> dict[str, str]:
    """``"ft=ref,fd=dis,u=inp,x=y"`` as a mapping canonical name -> the file's column name.

    Parameters
    ----------
    text : str
        Comma-separated ``NAME=COLUMN`` pairs as given after ``flag``; ``NAME`` one of
        :data:`identification.episode_io.CANONICAL` (``t, dt, ft, fd, e, u, x, n``).
    flag : str
        The option that gave them, named in the message.

    Returns
    -------
    dict of str to str
        For :meth:`Episode.load(path, columns=...) <identification.episode.Episode.load>`,
        which checks the columns against the file.

    Raises
    ------
    CliError
        For a pair without ``=``, an empty name or column, an unknown name, a name given
        twice, or one column given for two names.
    """
    from identification.episode_io import CANONICAL

    form = f"{flag} expects NAME=COLUMN pairs separated by ',' (e.g. ft=ref,fd=dis,u=inp,x=y)"
    out: dict[str, str] = {}
    for pair in text.split(","):
        name, eq, column = (part.strip() for part in pair.partition("="))
        if not eq or not name or not column:
            raise CliError(f"{form}; got {pair.strip()!r} in {text!r}")
        if name not in CANONICAL:
            raise CliError(f"{flag}: unknown name {name!r}; expected one of {', '.join(CANONICAL)}")
        if name in out:
            raise CliError(f"{flag} names {name!r} twice in {text!r}")
        if column in out.values():
            other = next(k for k, v in out.items() if v == column)
            raise CliError(f"{flag} maps {other!r} and {name!r} to the one column {column!r}")
        out[name] = column
    return out


def _float_type(expected: str, ok: Callable[[float], bool], name: str) -> Callable[[str], float]:
    """An ``argparse`` type: a finite number for which ``ok`` holds, else a message."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}; got {text!r}") from None
        if not (math.isfinite(value) and ok(value)):
            raise argparse.ArgumentTypeError(f"expected {expected}; got {text!r}")
        return value

    parse.__name__ = parse.__qualname__ = name
    parse.__doc__ = f"""``text`` as {expected} (an ``argparse`` type).

    Parameters
    ----------
    text : str
        The argument as given.
    """
    return parse


def _int_type(expected: str, ok: Callable[[int], bool], name: str) -> Callable[[str], int]:
    """An ``argparse`` type: an integer for which ``ok`` holds, else a message."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}; got {text!r}") from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f"expected {expected}; got {value}")
        return value

    parse.__name__ = parse.__qualname__ = name
    parse.__doc__ = f"""``text`` as {expected} (an ``argparse`` type).

    Parameters
    ----------
    text : str
        The argument as given.
    """
    return parse


#: An integer >= 1.
positive_int = _int_type("a positive integer", lambda v: v >= 1, "positive_int")
#: An integer >= 0, e.g. a seed (argparse names the option).
nonneg_int = _int_type("a non-negative integer", lambda v: v >= 0, "nonneg_int")
#: A finite number.
finite_float = _float_type("a finite number", lambda v: True, "finite_float")
#: A finite number >= 0.
nonneg_float = _float_type("a finite number >= 0", lambda v: v >= 0, "nonneg_float")
#: A finite number > 0.
positive_float = _float_type("a finite number > 0", lambda v: v > 0, "positive_float")


def parse_plant(text: str) -> dict[str, Any]:
    """``--plant NAME[,KC[,A]]``: the controlled element for FC's uncertainty (Eqs. 6, 7, 10)."""
    from identification.pilot_model import PLANTS

    parts = [p.strip() for p in text.split(",")]
    if parts[0] not in PLANTS or len(parts) > 3:
        raise CliError(
            f"--plant expects NAME[,KC[,A]] with NAME one of {list(PLANTS)}; got {text!r}"
        )
    out: dict[str, Any] = {"plant": parts[0]}
    try:
        if len(parts) > 1:
            out["Kc"] = float(parts[1])
        if len(parts) > 2:
            out["plant_pole"] = float(parts[2])
    except ValueError:
        raise CliError(f"--plant: KC and A must be numbers; got {text!r}") from None
    return out


def recipe_arg(spec: str | None, default: str = "default") -> Any:
    """``--recipe NAME|FILE.json`` as an :class:`~identification.recipe.IdentificationSettings`.

    Raises
    ------
    CliError
        For an unknown name or an unreadable or malformed recipe file.
    """
    from identification.recipe import RecipeError, load_recipe

    try:
        return load_recipe(spec or default)
    except RecipeError as exc:
        raise CliError(f"--recipe: {exc}") from None
