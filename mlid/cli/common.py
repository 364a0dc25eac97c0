"""What the ``mlid`` sub-commands share: the user-error type, ``argparse`` types, output paths."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from identification.errors import MlidError

__all__ = ["CliError", "finite_float", "nonneg_float", "out_path", "positive_int"]


class CliError(MlidError):
    """A user error reported as ``mlid: error: ...`` with exit status 2."""


def out_path(text: str, suffixes: Sequence[str]) -> Path:
    """The output file ``text``, checked for one of ``suffixes`` and an existing directory.

    Parameters
    ----------
    text : str
        The ``--out`` argument as given.
    suffixes : sequence of str
        Accepted suffixes, lower case with the dot (``".npz"``).

    Raises
    ------
    CliError
        For another suffix or a directory that does not exist.
    """
    path = Path(text)
    if path.suffix.lower() not in suffixes:
        raise CliError(f"--out {text!r}: unknown suffix; expected one of {', '.join(suffixes)}")
    if not path.parent.exists():
        raise CliError(f"--out {text!r}: directory {str(path.parent)!r} does not exist")
    return path


def positive_int(text: str) -> int:
    """An integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer; got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer; got {value}")
    return value


def finite_float(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number; got {text!r}") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number; got {text!r}")
    return value


def nonneg_float(text: str) -> float:
    """A finite number >= 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0; got {text!r}")
    return value
