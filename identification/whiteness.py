"""Whiteness test of one-step prediction errors: autocorrelation band and Ljung-Box statistic.

A model whose noise model is right leaves white prediction errors (Ljung 1999, Sec. 16.6);
:func:`whiteness_test` checks that for the residuals of the ARX and PEM models (Sec. IV of
the seed paper validates its ARX models by the VAF of Eq. A3; this is the complementary check
of the noise model).

References
----------
.. [1] Ljung, G. M. and Box, G. E. P., "On a measure of lack of fit in time series models",
   Biometrika 65(2), 1978, doi:10.1093/biomet/65.2.297.
.. [2] Ljung, L., *System Identification: Theory for the User*, 2nd ed., Prentice Hall, 1999,
   Sec. 16.6.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.errors import InputError
from identification.jsonio import to_jsonable
from identification.orders import check_int

__all__ = ["WhitenessTest", "whiteness_test"]


@dataclass(frozen=True, eq=False)
class WhitenessTest:
    """Residual whiteness test: autocorrelation against the 99 % band and Ljung-Box.

    Attributes
    ----------
    lags : ndarray of int, shape (m,)
        Lags 1..m [samples].
    autocorrelation : ndarray, shape (..., m)
        Normalised residual autocorrelation ``r(tau) = sum eps_t eps_{t-tau} / sum eps_t^2``.
    bound : float
        Band of a white sequence at level ``alpha``, ``z_{1-alpha/2} / sqrt(N)``
        (2.576 / sqrt(N) for ``alpha = 0.01``).
    fraction_outside : ndarray or float
        Fraction of lags with ``|r| > bound`` (about ``alpha`` for white residuals).
    q : ndarray or float
        Ljung-Box statistic ``N (N+2) sum r(tau)^2 / (N - tau)``.
    p_value : ndarray or float
        ``P(chi^2_m > q)``.
    alpha : float
        Level of the test.
    """

    lags: NDArray[np.int64]
    autocorrelation: NDArray[np.float64]
    bound: float
    fraction_outside: NDArray[np.float64] | float
    q: NDArray[np.float64] | float
    p_value: NDArray[np.float64] | float
    alpha: float = 0.01

    @property
    def white(self) -> NDArray[np.bool_] | bool:
        """Residuals judged white: the Ljung-Box p-value is at least ``alpha``."""
        w = np.asarray(self.p_value) >= self.alpha
        return bool(w) if w.ndim == 0 else w

    def to_dict(self) -> dict[str, Any]:
        """Summary for a result's ``settings`` (JSON-ready; lists for several runs)."""
        return to_jsonable(
            {
                "test": "Ljung-Box on the one-step residuals",
                "max_lag": int(self.lags[-1]),
                "bound_99": float(self.bound),
                "fraction_outside": self.fraction_outside,
                "q": self.q,
                "p_value": self.p_value,
                "white": self.white,
                "alpha": self.alpha,
            }
        )


def whiteness_test(residuals: ArrayLike, max_lag: int = 25, alpha: float = 0.01) -> WhitenessTest:
    """Autocorrelation and Ljung-Box test of residuals (Ljung 1999, Sec. 16.6).

    Parameters
    ----------
    residuals : array_like, shape (samples,) or (runs, samples)
        One-step prediction errors [control unit].
    max_lag : int
        Largest lag tested [samples].
    alpha : float
        Level of the test (0.01: the 99 % band).

    Raises
    ------
    InputError
        If ``max_lag`` is not below the number of residuals.
    """
    eps = np.asarray(residuals, dtype=float)
    m = check_int("max_lag", max_lag, 1)
    n = eps.shape[-1]
    if m >= n:
        raise InputError(f"max_lag must be below the number of residuals {n}; got {m}")
    eps = eps - eps.mean(axis=-1, keepdims=True)
    nfft = 1 << (2 * n - 1).bit_length()
    spec = np.fft.rfft(eps, nfft, axis=-1)
    acov = np.fft.irfft(np.abs(spec) ** 2, nfft, axis=-1)[..., : m + 1]
    r = acov[..., 1:] / acov[..., :1]
    lags = np.arange(1, m + 1)
    import scipy.stats  # here, not at import

    bound = float(scipy.stats.norm.ppf(1 - alpha / 2) / np.sqrt(n))
    q = n * (n + 2) * np.sum(r**2 / (n - lags), axis=-1)
    pv = scipy.stats.chi2.sf(q, m)
    frac = np.mean(np.abs(r) > bound, axis=-1)

    def sc(v: NDArray) -> Any:
        return float(v) if np.ndim(v) == 0 else v

    return WhitenessTest(lags, r, bound, sc(frac), sc(q), sc(np.asarray(pv)), float(alpha))
