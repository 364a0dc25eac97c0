"""Orders and input delays of the MISO ARX model, Eq. (12), and their checks.

:class:`ArxOrders` is the structure of the ARX model; :func:`check_orders` is the one place
that turns what a user gives (a tuple, a list, an :class:`ArxOrders`) into checked orders, and
:func:`check_int` / :func:`check_int_range` the integer checks that the search grid
(:class:`~identification.order_search.ArxGrid`), the prediction-error orders
(:class:`~identification.pem.PemOrders`) and the whiteness test share.

This module sits below :mod:`~identification.arx`, :mod:`~identification.order_search` and
:mod:`~identification.pem` because all three need the orders: the order search returns
:class:`ArxOrders`, and :func:`~identification.arx.arx_identify` runs the search, so the orders
cannot live in ``arx.py`` without the two modules importing each other.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from identification.errors import InputError

__all__ = [
    "ArxOrders",
    "OrderError",
    "check_int",
    "check_int_range",
    "check_orders",
    "check_record_length",
]


class OrderError(InputError):
    """Orders, delays or a candidate grid that the model or the record cannot take."""


class ArxOrders(NamedTuple):
    """Orders and input delays of the MISO ARX model, Eq. (12).

    Attributes
    ----------
    na : int
        Order of ``A(q)`` (number of ``a`` coefficients), >= 0.
    nb_e, nb_x : int
        Number of coefficients of ``Be(q)`` and ``Bx(q)``, >= 1.
    nk_e, nk_x : int
        Input delays of ``e`` and ``x'`` [samples], >= 0.
    """

    na: int
    nb_e: int
    nb_x: int
    nk_e: int
    nk_x: int

    @property
    def n_params(self) -> int:
        """Number of estimated coefficients ``na + nb_e + nb_x``."""
        return self.na + self.nb_e + self.nb_x

    @property
    def max_lag(self) -> int:
        """Longest lag in the regression [samples]: the first usable sample index."""
        return max(self.na, self.nk_e + self.nb_e - 1, self.nk_x + self.nb_x - 1)

    def to_dict(self) -> dict[str, int]:
        """Plain-Python representation (JSON-ready)."""
        return {k: int(v) for k, v in self._asdict().items()}


#: Smallest value of each field of :class:`ArxOrders`: ``A`` may be absent, each ``B`` has at
#: least one coefficient, delays are not negative.
ARX_ORDER_MINIMA: dict[str, int] = {"na": 0, "nb_e": 1, "nb_x": 1, "nk_e": 0, "nk_x": 0}


def check_int(name: str, value: Any, minimum: int) -> int:
    """``value`` as an ``int`` of at least ``minimum``.

    Parameters
    ----------
    name : str
        The argument's name in messages (``"na"``, ``"max_lag"``).
    value : Any
        The value as given (an integer; ``bool`` is refused).
    minimum : int
        Smallest value accepted.

    Raises
    ------
    TypeError
        For something other than an integer.
    OrderError
        For a value below ``minimum``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer; got {value!r}")
    if value < minimum:
        raise OrderError(f"{name} must be >= {minimum}; got {value}")
    return int(value)


def check_int_range(name: str, values: Any, minimum: int) -> tuple[int, ...]:
    """``values`` (one integer or a sequence) as a sorted tuple of distinct checked integers.

    Parameters
    ----------
    name : str
        The argument's name in messages.
    values : int or iterable of int
        The candidates as given.
    minimum : int
        Smallest value accepted.

    Raises
    ------
    TypeError
        For values that are not integers.
    OrderError
        For a value below ``minimum`` or an empty sequence.
    """
    if isinstance(values, (int, np.integer)) and not isinstance(values, bool):
        values = (values,)
    try:
        out = tuple(sorted({check_int(name, v, minimum) for v in values}))
    except TypeError as exc:
        raise TypeError(f"{name} must be a sequence of integers; got {values!r}") from exc
    if not out:
        raise OrderError(f"{name} must hold at least one value")
    return out


def check_orders(orders: Any) -> ArxOrders:
    """``orders`` as checked :class:`ArxOrders` (the structure of Eq. 12).

    Parameters
    ----------
    orders : ArxOrders or sequence of 5 int
        ``(na, nb_e, nb_x, nk_e, nk_x)``: orders of ``A``, ``Be``, ``Bx`` and the delays of
        ``e`` and ``x'`` [samples].

    Raises
    ------
    TypeError
        For something that is not a sequence of integers.
    OrderError
        For another number of values or a value below its minimum (:data:`ARX_ORDER_MINIMA`).
    """
    if isinstance(orders, ArxOrders):
        vals: Sequence[Any] = orders
    else:
        try:
            vals = tuple(orders)
        except TypeError:
            raise TypeError(
                f"orders must be (na, nb_e, nb_x, nk_e, nk_x); got {orders!r}"
            ) from None
    if len(vals) != 5:
        raise OrderError(f"orders must be (na, nb_e, nb_x, nk_e, nk_x); got {len(vals)} values")
    return ArxOrders(
        *(
            check_int(n, v, ARX_ORDER_MINIMA[n])
            for n, v in zip(ArxOrders._fields, vals, strict=True)
        )
    )


def check_record_length(what: str, n_params: int, max_lag: int, n_samples: int) -> int:
    """The number of equations ``N = n_samples - max_lag``, checked to exceed ``n_params``.

    Parameters
    ----------
    what : str
        The model or grid in messages (``"ARX orders (8, 8, 8, 3, 2)"``, ``"ARX grid"``).
    n_params : int
        Number of coefficients to estimate.
    max_lag : int
        Longest lag of the regression [samples]: the first ``max_lag`` samples give no
        equation.
    n_samples : int
        Length of the record [samples].

    Raises
    ------
    OrderError
        If the lags reach beyond the record or there are not more equations than parameters.
    """
    if max_lag >= n_samples:
        raise OrderError(
            f"{what} needs lags up to {max_lag} samples but the record has only {n_samples}; "
            "shorten the delays or orders"
        )
    rows = n_samples - max_lag
    if n_params >= rows:
        raise OrderError(
            f"{what} has {n_params} parameters but only {rows} usable samples ({n_samples} "
            f"minus the longest lag {max_lag}); more parameters than data"
        )
    return rows
