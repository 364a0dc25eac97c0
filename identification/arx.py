r"""MISO ARX identification of the pilot's error and state responses (seed paper Sec. IV).

The pilot's control ``u`` is modelled from the measured error ``e`` and state ``x``:

.. math::

    A(q)\, u(t) = B_e(q)\, q^{-n_{k,e}} e(t) + B_x(q)\, q^{-n_{k,x}} x'(t) + n_w(t)
    \qquad \text{Eq. (12)}

    A(q) = 1 + a_1 q^{-1} + \dots + a_{n_a} q^{-n_a}, \qquad
    B_{e,x}(q) = b_1 + b_2 q^{-1} + \dots + b_{n_b} q^{-n_b + 1}

with ``nw`` white noise, so that the remnant model is ``1/A``. The frequency responses are

.. math::

    \hat H_{pe}(j\omega) = \frac{B_e(e^{-j\omega T})\, e^{-j\omega T n_{k,e}}}{A(e^{-j\omega T})}
    \quad \text{Eq. (13)}, \qquad
    \hat H_{px}(j\omega) = \frac{B_x(e^{-j\omega T})\, e^{-j\omega T n_{k,x}}}{A(e^{-j\omega T})}
    \quad \text{Eq. (14)}

**Sign of the state input.** The loop of Eq. (1) is ``U = Hpe E - Hpx X + N``. The second
model input is therefore the *negated* state ``x' = -x``; with it ``Bx/A`` is ``Hpx`` with the
paper's sign (Eqs. 13-14) and every function here takes the measured ``x`` and negates it
internally.

Contents

* :func:`arx_fit` -- least squares by QR (never the normal equations), one run or a batch of
  runs at once with a batched QR; returns an :class:`ArxModel` with the parameter covariance
  ``P = sigma^2 (Phi^T Phi)^{-1}`` computed as ``sigma^2 R^{-1} R^{-T}`` from the QR factor.
* :func:`arx_order_search` -- orders and delays over an :class:`ArxGrid` by Akaike's final
  prediction error (or AIC, MDL) from one QR of the full regression matrix (Sec. IV.A).
* :func:`resample_episode` -- anti-aliasing filter and resampling (Sec. IV.D).
* :func:`frf_variance` -- Eqs. (16)-(18) from the FRF's parameter gradient (with the sign
  of the ``C3`` term of Eq. 16 as the first-order expansion gives it; see there).
* :func:`vaf` (Eq. A3) and :func:`whiteness_test` (residual autocorrelation, Ljung-Box).
* :func:`pem_fit` -- beyond the paper: MISO ARMAX, output-error and Box-Jenkins models by
  prediction-error minimisation (Sec. VI mentions Box-Jenkins; Sec. VII asks for them).
* :func:`arx_identify`, :func:`pem_identify` -- episode in, :class:`FrequencyResponseEstimate`
  out.

References
----------
.. [1] Nieuwenhuizen, F. M., Zaal, P. M. T., Mulder, M., van Paassen, M. M. and Mulder, J. A.,
   "Modeling Human Multichannel Perception and Control Using Linear Time-Invariant Models",
   J. Guidance, Control, and Dynamics 31(4), 2008, doi:10.2514/1.32307 (the seed paper).
.. [2] Ljung, L., *System Identification: Theory for the User*, 2nd ed., Prentice Hall, 1999
   (ARX least squares Sec. 7.3; FPE/AIC/MDL Sec. 16.4; PEM gradients Sec. 10.3;
   residual tests Sec. 16.6).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Literal, NamedTuple

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.signal
import scipy.stats
from numpy.typing import ArrayLike, NDArray

from identification.episode import Episode
from identification.frf import FrequencyResponseEstimate

__all__ = [
    "CRITERIA",
    "PAPER_MAX_INPUT_OMEGA",
    "RECOMMENDED_ORDERS",
    "RECOMMENDED_RATE",
    "ArxGrid",
    "ArxModel",
    "ArxOrders",
    "OrderSearch",
    "PemModel",
    "PemOrders",
    "WhitenessTest",
    "arx_fit",
    "arx_identify",
    "arx_order_search",
    "frf_variance",
    "input_omega",
    "pem_fit",
    "pem_identify",
    "resample_episode",
    "resample_signals",
    "vaf",
    "whiteness_test",
]

#: Order-selection criteria of :func:`arx_order_search` (Ljung 1999, Sec. 16.4).
CRITERIA: tuple[str, ...] = ("fpe", "aic", "mdl")

from identification.paper import (  # noqa: E402  (re-exported; defined with the paper)
    PAPER_MAX_INPUT_OMEGA,
    RECOMMENDED_ORDERS,
    RECOMMENDED_RATE,
)

#: Memory of one block of regression matrices in the batched fixed-order fit [bytes]: small
#: enough to stay in cache (measured: 4 MiB blocks fit 1.5-3 times faster than 64 MiB ones).
_BATCH_BYTES = 4 * 2**20

#: Memory of the per-run work arrays (FRF gradients, free responses) processed at once by
#: the methods of a batch model [bytes]; 10,000 runs are handled block by block.
_CHUNK_BYTES = 32 * 2**20


# ====================================================================== orders and grids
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


def _int(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer; got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}; got {value}")
    return int(value)


def _as_orders(orders: Any) -> ArxOrders:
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
        raise ValueError(f"orders must be (na, nb_e, nb_x, nk_e, nk_x); got {len(vals)} values")
    mins = dict(na=0, nb_e=1, nb_x=1, nk_e=0, nk_x=0)
    return ArxOrders(*(_int(n, v, mins[n]) for n, v in zip(ArxOrders._fields, vals, strict=True)))


def _int_range(name: str, values: Any, minimum: int) -> tuple[int, ...]:
    if isinstance(values, (int, np.integer)) and not isinstance(values, bool):
        values = (values,)
    try:
        out = tuple(sorted({_int(name, v, minimum) for v in values}))
    except TypeError as exc:
        raise TypeError(f"{name} must be a sequence of integers; got {values!r}") from exc
    if not out:
        raise ValueError(f"{name} must hold at least one value")
    return out


@dataclass(frozen=True)
class ArxGrid:
    """Candidate orders and delays for :func:`arx_order_search` [samples].

    Every combination of the five sequences is a candidate. Build the physically motivated
    default for a sample time with :meth:`default`.

    Parameters
    ----------
    na : sequence of int
        Orders of ``A`` (>= 0).
    nb_e, nb_x : sequence of int
        Numbers of ``Be`` and ``Bx`` coefficients (>= 1).
    nk_e, nk_x : sequence of int
        Delays of ``e`` and ``x'`` [samples] (>= 0).
    """

    na: tuple[int, ...]
    nb_e: tuple[int, ...]
    nb_x: tuple[int, ...]
    nk_e: tuple[int, ...]
    nk_x: tuple[int, ...]

    def __post_init__(self) -> None:
        mins = dict(na=0, nb_e=1, nb_x=1, nk_e=0, nk_x=0)
        for name, minimum in mins.items():
            object.__setattr__(self, name, _int_range(name, getattr(self, name), minimum))

    @classmethod
    def default(cls, dt: float) -> ArxGrid:
        """The default grid at sample time ``dt`` [s].

        * ``na, nb_e, nb_x`` in 1..8: the pilot model of Fig. 5 is about fifth order (lead,
          second-order neuromuscular system, canal lead-lag, a double differentiation in
          ``Hpx``); ``A`` needs a few more coefficients to approximate the remnant shape
          (Eq. 21 is not ``1/A``) and ``B`` a few more to interpolate a fractional delay. At
          10 Hz the noise-free FRFs need ``nb = 8`` to come within 1 %, and on the paper's
          data FPE then finds its minimum inside the grid (with 1..6 it sits on the edge).
        * ``nk_e, nk_x``: delays from 0.10 s to 0.40 s, covering the human visual and
          vestibular delays (Table 1: 0.32 s and 0.29 s, published ranges ~0.15-0.35 s), in
          steps of ``max(dt, 0.03 s)`` so the grid stays about the same size at high rates
          (the ``B`` polynomials interpolate between the grid's delays). At 10 Hz: 1..4
          samples; at 100 Hz: 10..40 in steps of 3.
        """
        dt = float(dt)
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be positive [s]; got {dt}")
        step = max(1, round(0.03 / dt))
        lo, hi = max(0, math.floor(0.10 / dt + 1e-9)), max(0, math.ceil(0.40 / dt - 1e-9))
        delays = tuple(range(lo, hi + 1, step))
        orders = tuple(range(1, 9))
        return cls(na=orders, nb_e=orders, nb_x=orders, nk_e=delays, nk_x=delays)

    @property
    def size(self) -> int:
        """Number of candidate models."""
        return len(self.na) * len(self.nb_e) * len(self.nb_x) * len(self.nk_e) * len(self.nk_x)

    @property
    def max_lag(self) -> int:
        """Longest lag of any candidate [samples]."""
        return max(
            max(self.na), max(self.nk_e) + max(self.nb_e) - 1, max(self.nk_x) + max(self.nb_x) - 1
        )

    @property
    def max_params(self) -> int:
        """Largest number of coefficients of any candidate."""
        return max(self.na) + max(self.nb_e) + max(self.nb_x)

    def check(self, n_samples: int) -> None:
        """Raise ``ValueError`` if the grid does not fit a record of ``n_samples``."""
        if self.max_lag >= n_samples:
            raise ValueError(
                f"ARX grid needs lags up to {self.max_lag} samples but the record has only "
                f"{n_samples}; shorten the delays or orders"
            )
        rows = n_samples - self.max_lag
        if self.max_params >= rows:
            raise ValueError(
                f"ARX grid has candidates with {self.max_params} parameters but only {rows} "
                f"usable samples ({n_samples} minus the longest lag {self.max_lag}); more "
                "parameters than data"
            )

    def to_dict(self) -> dict[str, list[int]]:
        """Plain-Python representation (JSON-ready)."""
        return {f.name: list(getattr(self, f.name)) for f in dataclasses.fields(self)}


# ====================================================================== input checks
def _check_signals(
    u: ArrayLike, e: ArrayLike, x: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Validate ``u, e, x``: numeric, finite, same shape (samples,) or (runs, samples), varying."""
    arrays = []
    for name, value in (("u", u), ("e", e), ("x", x)):
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"signal {name!r} must be numeric; got {type(value).__name__}") from exc
        if arr.ndim not in (1, 2):
            raise ValueError(
                f"signal {name!r} must have shape (samples,) or (runs, samples); got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
            raise ValueError(f"signal {name!r} contains {bad} NaN or infinite values")
        arrays.append(arr)
    shapes = {n: a.shape for n, a in zip("uex", arrays, strict=True)}
    if len(set(shapes.values())) != 1:
        raise ValueError(f"signals u, e, x must have the same shape; got {shapes}")
    for name, arr in zip("uex", arrays, strict=True):
        scale = np.max(np.abs(arr), axis=-1)
        const = np.ptp(arr, axis=-1) <= 1e-12 * np.maximum(scale, 1e-300)
        if np.any(const):
            which = "" if arr.ndim == 1 else f" in {int(np.count_nonzero(const))} run(s)"
            raise ValueError(
                f"signal {name!r} is constant{which}; ARX identification needs varying signals"
            )
    return arrays[0], arrays[1], arrays[2]


def _check_dt(dt: Any) -> float:
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)):
        raise TypeError(f"dt must be a number of seconds; got {dt!r}")
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be positive [s]; got {dt}")
    return float(dt)


def _check_criterion(criterion: str) -> str:
    c = str(criterion).lower()
    if c not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}; got {criterion!r}")
    return c


def _lags(s: NDArray[np.float64], lags: Iterable[int], t0: int) -> NDArray[np.float64]:
    """Columns ``s[..., t - L]`` for ``t = t0 .. n-1``, one per lag ``L``: (..., n - t0, len)."""
    n = s.shape[-1]
    return np.stack([s[..., t0 - L : n - L] for L in lags], axis=-1)


def _qr_r(X: NDArray[np.float64]) -> NDArray[np.float64]:
    """Triangular factor ``R`` (..., k, k) of the QR factorisation of tall ``X`` (..., N, k).

    Tall-skinny QR (TSQR; Demmel, Grigori, Hoemmen and Langou, SIAM J. Sci. Comput. 34(1),
    2012, doi:10.1137/080731992): the rows are split into blocks of ``b = max(256, 4 k)``,
    every block is factored (one batched ``numpy.linalg.qr`` call over blocks and runs), the
    stacked ``R`` factors are factored again, and so on. The result is the Householder ``R``
    up to the signs of its rows, which change neither the least-squares solution nor
    ``R^{-1} R^{-T}``. The flop count equals one Householder QR; the gain is that every
    LAPACK call is small and cache-resident, so multi-threaded BLAS never synchronises on
    it (on a machine whose cores are busy, the direct call on a 790 x 25 matrix was measured
    up to 100 times slower than with one thread; the blocked one is not).
    """
    *lead, N, k = X.shape
    b = max(256, 4 * k)
    while N > b:
        nb = -(-N // b)
        if nb * b != N:
            X = np.concatenate([X, np.zeros((*lead, nb * b - N, k))], axis=-2)
        R = np.linalg.qr(X.reshape(-1, b, k), mode="r")
        X = R.reshape(*lead, nb * k, k)
        N = nb * k
    return np.linalg.qr(X, mode="r")


def _regression(
    u: NDArray[np.float64],
    e: NDArray[np.float64],
    xm: NDArray[np.float64],
    o: ArxOrders,
    t0: int,
    out: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    r"""The ARX regression matrix ``[Phi | y]`` of Eq. (12) from sample ``t0`` on.

    Row ``t``:

    .. math::

        [-u(t-1) \dots -u(t-n_a),\; e(t-n_{k,e}) \dots e(t-n_{k,e}-n_{b,e}+1),\;
         x'(t-n_{k,x}) \dots x'(t-n_{k,x}-n_{b,x}+1) \;|\; u(t)]

    so that ``theta = [a_1..a_na, be_1..be_nbe, bx_1..bx_nbx]``. Shape (..., N, p + 1); the
    array is filled column by column in a column-major layout (a transposed view), which is
    both the fast way to write lagged copies and the layout LAPACK's QR works in. ``out``
    (shape (..., p + 1, N)) is filled in place if given: the batched fit reuses one buffer,
    since fresh large arrays cost a page fault per 4 KiB on first touch.
    """
    n = u.shape[-1]
    if out is None:
        out = np.empty((*u.shape[:-1], o.n_params + 1, n - t0))
    j = 0
    for s, lags, sign in (
        (u, range(1, o.na + 1), -1.0),
        (e, range(o.nk_e, o.nk_e + o.nb_e), 1.0),
        (xm, range(o.nk_x, o.nk_x + o.nb_x), 1.0),
    ):
        for L in lags:
            np.multiply(s[..., t0 - L : n - L], sign, out=out[..., j, :])
            j += 1
    out[..., j, :] = u[..., t0:]
    return np.swapaxes(out, -1, -2)


# ====================================================================== polynomial models
def _zpow(omega: NDArray[np.float64], dt: float, powers: NDArray[np.int64]) -> NDArray:
    """``z^{-k}`` at ``z = exp(j omega dt)``: shape (len(powers), nf)."""
    return np.exp(-1j * np.multiply.outer(powers, omega) * dt)


class _PolynomialModel:
    """Shared frequency-domain and simulation methods of :class:`ArxModel` and :class:`PemModel`.

    The general model is ``A u = Be/F q^-nk_e e + Bx/F q^-nk_x x' + C/D nw`` (Ljung Eq. 4.33
    with a common ``F`` for both inputs, as ARX has a common ``A``); ``theta`` holds the
    blocks ``a, be, bx, c, d, f`` in that order, absent blocks having length 0.
    """

    theta: NDArray[np.float64]
    P: NDArray[np.float64]
    dt: float
    nk_e: int
    nk_x: int

    # subclasses provide the block lengths
    def _blocks(self) -> dict[str, int]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _subset(self, sl: slice) -> _PolynomialModel:  # pragma: no cover - batch models only
        raise NotImplementedError

    def _run_slices(self, per_run_bytes: int) -> list[slice] | None:
        """Blocks of runs whose work arrays fit :data:`_CHUNK_BYTES`; ``None`` if one block."""
        if self.theta.ndim == 1:
            return None
        runs = self.theta.shape[0]
        step = max(1, _CHUNK_BYTES // max(per_run_bytes, 1))
        if step >= runs:
            return None
        return [slice(i, i + step) for i in range(0, runs, step)]

    def _block(self, name: str) -> NDArray[np.float64]:
        start = 0
        for k, n in self._blocks().items():
            if k == name:
                return self.theta[..., start : start + n]
            start += n
        raise KeyError(name)

    def _monic(self, name: str) -> NDArray[np.float64]:
        c = self._block(name)
        one = np.ones((*c.shape[:-1], 1))
        return np.concatenate([one, c], axis=-1)

    @property
    def A(self) -> NDArray[np.float64]:
        """Coefficients ``[1, a_1, ..., a_na]`` of ``A(q)`` (leading batch axes kept)."""
        return self._monic("a")

    @property
    def Be(self) -> NDArray[np.float64]:
        """Coefficients ``[b_1, ..., b_nb_e]`` of ``Be(q)`` (delay ``nk_e`` not included)."""
        return self._block("be")

    @property
    def Bx(self) -> NDArray[np.float64]:
        """Coefficients of ``Bx(q)`` for the input ``x' = -x`` (so ``Bx/A`` is ``Hpx``)."""
        return self._block("bx")

    @property
    def C(self) -> NDArray[np.float64]:
        """Noise numerator ``[1, c_1, ...]`` (``[1]`` where the structure has none)."""
        return self._monic("c")

    @property
    def D(self) -> NDArray[np.float64]:
        """Noise denominator ``[1, d_1, ...]`` (``[1]`` where the structure has none)."""
        return self._monic("d")

    @property
    def F(self) -> NDArray[np.float64]:
        """Common input denominator ``[1, f_1, ...]`` (``[1]`` where the structure has none)."""
        return self._monic("f")

    # ------------------------------------------------------------ frequency responses
    def frf(self, omega: ArrayLike) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        """``(Hpe, Hpx)`` at ``omega`` [rad/s], Eqs. (13)-(14) [control unit / rad].

        For a batch of runs the arrays have shape ``(runs, nf)``.
        """
        w = np.asarray(omega, dtype=float)
        return self._frf_and_gradient(w, gradient=False)[:2]

    def _frf_and_gradient(
        self, w: NDArray[np.float64], gradient: bool = True
    ) -> tuple[NDArray, NDArray, NDArray | None, NDArray | None]:
        """FRFs and their gradients ``dH/dtheta`` (..., p, nf), the sensitivity of Eq. (18)."""
        dt = self.dt
        blocks = self._blocks()
        na, nbe, nbx, nf = blocks["a"], blocks["be"], blocks["bx"], blocks["f"]
        za = _zpow(w, dt, np.arange(na + 1))
        zf = _zpow(w, dt, np.arange(nf + 1))
        zbe = _zpow(w, dt, self.nk_e + np.arange(nbe))
        zbx = _zpow(w, dt, self.nk_x + np.arange(nbx))
        Aw = self.A @ za
        Fw = self.F @ zf
        AF = Aw * Fw
        Hpe = (self.Be @ zbe) / AF
        Hpx = (self.Bx @ zbx) / AF
        if not gradient:
            return Hpe, Hpx, None, None
        p = self.theta.shape[-1]
        shape = (*Hpe.shape[:-1], p, w.size)
        ge = np.zeros(shape, dtype=complex)
        gx = np.zeros(shape, dtype=complex)
        start = 0
        for name, n in blocks.items():
            sl = slice(start, start + n)
            if n and name == "a":
                # dH/da_k = -H z^-k / A
                ge[..., sl, :] = -Hpe[..., None, :] * za[1:] / Aw[..., None, :]
                gx[..., sl, :] = -Hpx[..., None, :] * za[1:] / Aw[..., None, :]
            elif n and name == "be":
                ge[..., sl, :] = zbe / AF[..., None, :]
            elif n and name == "bx":
                gx[..., sl, :] = zbx / AF[..., None, :]
            elif n and name == "f":
                ge[..., sl, :] = -Hpe[..., None, :] * zf[1:] / Fw[..., None, :]
                gx[..., sl, :] = -Hpx[..., None, :] * zf[1:] / Fw[..., None, :]
            start += n
        return Hpe, Hpx, ge, gx

    def frf_std(self, omega: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """Analytic standard deviations of ``|H|`` and ``angle(H)`` [deg], Eqs. (16)-(18).

        Returns
        -------
        dict
            ``std_mag_Hpe``, ``std_mag_Hpx`` [control unit / rad] and ``std_phase_Hpe``,
            ``std_phase_Hpx`` [deg], each of shape (..., nf).
        """
        w = np.asarray(omega, dtype=float)
        slices = self._run_slices(2 * 16 * self.theta.shape[-1] * w.size)
        if slices is not None:
            parts = [self._subset(sl).frf_std(w) for sl in slices]
            return {k: np.concatenate([q[k] for q in parts]) for k in parts[0]}
        Hpe, Hpx, ge, gx = self._frf_and_gradient(w)
        assert ge is not None and gx is not None
        sm_e, sp_e = frf_variance(Hpe, ge, self.P)
        sm_x, sp_x = frf_variance(Hpx, gx, self.P)
        return {
            "std_mag_Hpe": np.sqrt(sm_e),
            "std_mag_Hpx": np.sqrt(sm_x),
            "std_phase_Hpe": np.sqrt(sp_e),
            "std_phase_Hpx": np.sqrt(sp_x),
        }

    # ------------------------------------------------------------ time domain
    def simulate(
        self, e: ArrayLike, x: ArrayLike, u: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Simulated model output ``u_sim = Be/(A F) q^-nk_e e + Bx/(A F) q^-nk_x (-x)``.

        The model runs on the measured ``e`` and ``x`` alone and never sees the measured
        ``u`` in its recursion: this is the simulation of the VAF of Eq. (A3), not the
        one-step prediction.

        Parameters
        ----------
        e, x : array_like, shape (samples,) or (runs, samples)
            Error and state [rad] (``x`` as measured); a batch model needs matching runs.
        u : array_like, optional
            Measured control. If given, the initial conditions are estimated (as MATLAB's
            ``compare`` does): the free response of the model, spanned by the ``m`` impulse
            responses of ``1/(A F)`` started at ``t = 0 .. m-1`` (``m`` the longest lag of the
            model), is fitted to ``u - u_sim(rest)`` by least squares, ``m`` numbers per run.
            Without ``u`` the model starts from rest (zero initial conditions); its transient
            then lowers the VAF (by up to tens of percent on the paper's data at 10 Hz).

        Returns
        -------
        ndarray
            ``u_sim`` [control unit], the shape of ``e``.
        """
        e_arr = np.asarray(e, dtype=float)
        xm = -np.asarray(x, dtype=float)
        u_arr = None if u is None else np.asarray(u, dtype=float)
        if u_arr is not None and u_arr.shape != e_arr.shape:
            raise ValueError(f"u must have the shape of e {e_arr.shape}; got {u_arr.shape}")
        slices = self._run_slices(16 * (self.theta.shape[-1] + 2) * e_arr.shape[-1])
        if slices is not None and e_arr.ndim == 2 and e_arr.shape[0] == self.theta.shape[0]:
            return np.concatenate(
                [
                    self._subset(sl).simulate(
                        e_arr[sl], -xm[sl], None if u_arr is None else u_arr[sl]
                    )
                    for sl in slices
                ]
            )
        den = _polymul_batch(self.A, self.F)
        be = np.concatenate([np.zeros((*self.Be.shape[:-1], self.nk_e)), self.Be], axis=-1)
        bx = np.concatenate([np.zeros((*self.Bx.shape[:-1], self.nk_x)), self.Bx], axis=-1)
        m = max(den.shape[-1], be.shape[-1], bx.shape[-1]) - 1
        lf = scipy.signal.lfilter
        batch = den.ndim > 1
        if batch and (e_arr.ndim != 2 or e_arr.shape[0] != den.shape[0]):
            raise ValueError(
                f"a model of {den.shape[0]} runs needs e and x of shape "
                f"({den.shape[0]}, samples); got {e_arr.shape}"
            )
        with np.errstate(all="ignore"):
            if batch:
                y = np.array(
                    [
                        lf(be[i], den[i], e_arr[i]) + lf(bx[i], den[i], xm[i])
                        for i in range(len(den))
                    ]
                )
            else:
                y = lf(be, den, e_arr, axis=-1) + lf(bx, den, xm, axis=-1)
            if u_arr is None or m == 0:
                return y
            # Free responses G (runs, m, samples): impulse responses of 1/(A F) from t = 0..m-1.
            n = e_arr.shape[-1]
            imp = np.zeros((m, n))
            imp[np.arange(m), np.arange(m)] = 1.0
            if batch:
                G = np.array([lf([1.0], d, imp, axis=-1) for d in den])
            else:
                G = np.broadcast_to(lf([1.0], den, imp, axis=-1), (*e_arr.shape[:-1], m, n))
            ok = np.all(np.isfinite(G), axis=(-2, -1)) & np.all(np.isfinite(y), axis=-1)
            if not np.any(ok):
                return y  # an unstable model: no initial-condition fit
            # Least squares by QR of [G^T | u - y] per run: c = R11^-1 r12.
            Gok = G[ok] if batch or e_arr.ndim > 1 else G[None]
            r = (u_arr - y)[ok] if e_arr.ndim > 1 else (u_arr - y)[None]
            R = _qr_r(np.concatenate([np.swapaxes(Gok, -1, -2), r[..., None]], axis=-1))
            c = scipy.linalg.solve_triangular(R[:, :m, :m], R[:, :m, m:])[..., 0]
            fit = np.einsum("rm,rmn->rn", c, Gok)
            if e_arr.ndim == 1:
                return y + fit[0]
            y[ok] += fit
            return y

    def is_stable(self) -> NDArray[np.bool_] | bool:
        """Whether all roots of ``A F`` lie inside the unit circle (per run for a batch)."""
        den = _polymul_batch(self.A, self.F)
        flat = den.reshape(-1, den.shape[-1])
        ok = np.array([np.all(np.abs(np.roots(d)) < 1) if d.size > 1 else True for d in flat])
        return bool(ok[0]) if den.ndim == 1 else ok.reshape(den.shape[:-1])

    def to_frequency_response(
        self, omega: ArrayLike, method: str, settings: dict[str, Any] | None = None
    ) -> FrequencyResponseEstimate:
        """The model's FRFs and their analytic standard deviations as a result object."""
        w = np.asarray(omega, dtype=float)
        Hpe, Hpx = self.frf(w)
        return FrequencyResponseEstimate(
            omega=w, Hpe=Hpe, Hpx=Hpx, method=method, settings=settings or {}, **self.frf_std(w)
        )


def _polymul_batch(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Polynomial product over the last axis with broadcasting batch axes."""
    if a.shape[-1] == 1 or b.shape[-1] == 1:
        return a * b
    if a.ndim == 1 and b.ndim == 1:
        return np.convolve(a, b)
    a2, b2 = np.broadcast_arrays(a[..., :, None], b[..., None, :])
    out = np.zeros((*a2.shape[:-2], a.shape[-1] + b.shape[-1] - 1))
    for i in range(a.shape[-1]):
        out[..., i : i + b.shape[-1]] += a2[..., i, :] * b2[..., i, :]
    return out


def frf_variance(
    H: ArrayLike, dH_dtheta: ArrayLike, P: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""Variances of ``|H|`` and ``angle(H)`` from the parameter covariance, Eqs. (16)-(18).

    .. math::

        C_1 = \Re(\partial H/\partial\theta)^T P \Re(\partial H/\partial\theta), \quad
        C_2 = \Im(\cdot)^T P \Im(\cdot), \quad C_3 = \Re(\cdot)^T P \Im(\cdot)
        \qquad \text{Eq. (18)}

        \operatorname{Var}|H| = \frac{\Re(H)^2 C_1 + 2\Re(H)\Im(H) C_3 + \Im(H)^2 C_2}{|H|^2}
        \qquad \text{Eq. (16)}

        \operatorname{Var}\angle H = \left(\frac{180}{\pi}\right)^2
        \frac{\Im(H)^2 C_1 - 2\Re(H)\Im(H) C_3 + \Re(H)^2 C_2}{|H|^4}
        \qquad \text{Eq. (17)}

    ``C1, C2, C3`` are the variances of ``Re H``, ``Im H`` and their covariance. Eq. (16) of
    the seed paper prints ``-2 Re Im C3``; the first-order (delta-method) expansion of
    ``|H| = sqrt(Re^2 + Im^2)`` gives ``+2 Re Im C3`` (``d|H| = (Re dRe + Im dIm)/|H|``), which
    is what is computed here; Eq. (17) agrees with the expansion as printed. The Monte Carlo
    test of the module confirms the ``+`` sign.

    Parameters
    ----------
    H : array_like of complex, shape (..., nf)
        Frequency response.
    dH_dtheta : array_like of complex, shape (..., p, nf)
        Its sensitivity to the ``p`` parameters.
    P : array_like, shape (..., p, p)
        Parameter covariance matrix.

    Returns
    -------
    var_mag : ndarray, shape (..., nf)
        Variance of ``|H|`` [unit of H squared].
    var_phase : ndarray, shape (..., nf)
        Variance of the phase [deg^2].
    """
    H = np.asarray(H, dtype=complex)
    g = np.asarray(dH_dtheta, dtype=complex)
    P = np.asarray(P, dtype=float)
    gr, gi = g.real, g.imag
    C1 = np.einsum("...if,...ij,...jf->...f", gr, P, gr)
    C2 = np.einsum("...if,...ij,...jf->...f", gi, P, gi)
    C3 = np.einsum("...if,...ij,...jf->...f", gr, P, gi)
    re, im = H.real, H.imag
    mag2 = re**2 + im**2
    var_mag = (re**2 * C1 + 2 * re * im * C3 + im**2 * C2) / mag2
    var_phase = (180 / np.pi) ** 2 * (im**2 * C1 - 2 * re * im * C3 + re**2 * C2) / mag2**2
    return np.maximum(var_mag, 0.0), np.maximum(var_phase, 0.0)


# ====================================================================== ARX
@dataclass(frozen=True, eq=False)
class ArxModel(_PolynomialModel):
    r"""A MISO ARX model, Eq. (12), estimated by least squares (one run or a batch of runs).

    Attributes
    ----------
    na, nb_e, nb_x, nk_e, nk_x : int
        Orders and input delays [samples] (see :class:`ArxOrders`).
    dt : float
        Sample time [s].
    theta : ndarray, shape (..., p)
        ``[a_1..a_na, be_1..be_nbe, bx_1..bx_nbx]``, ``p = na + nb_e + nb_x``; the ``bx``
        belong to the input ``x' = -x``. A leading runs axis for a batch fit.
    P : ndarray, shape (..., p, p)
        Parameter covariance ``sigma^2 (Phi^T Phi)^{-1}``, computed as
        ``sigma^2 R^{-1} R^{-T}`` from the triangular QR factor ``R`` of ``Phi``.
    noise_variance : ndarray or float
        ``sigma^2 = RSS / (N - p)``, variance of ``nw`` [control unit^2].
    n_samples : int
        Number ``N`` of equations (samples after the longest lag).
    loss : ndarray or float
        ``RSS / N``, mean squared one-step prediction error [control unit^2].
    """

    na: int
    nb_e: int
    nb_x: int
    nk_e: int
    nk_x: int
    dt: float
    theta: NDArray[np.float64]
    P: NDArray[np.float64]
    noise_variance: NDArray[np.float64] | float
    n_samples: int
    loss: NDArray[np.float64] | float

    def _blocks(self) -> dict[str, int]:
        return {"a": self.na, "be": self.nb_e, "bx": self.nb_x, "c": 0, "d": 0, "f": 0}

    @property
    def orders(self) -> ArxOrders:
        """``(na, nb_e, nb_x, nk_e, nk_x)``."""
        return ArxOrders(self.na, self.nb_e, self.nb_x, self.nk_e, self.nk_x)

    @property
    def n_params(self) -> int:
        """Number of estimated coefficients."""
        return self.na + self.nb_e + self.nb_x

    @property
    def n_runs(self) -> int | None:
        """Runs of a batch fit, ``None`` for a single model."""
        return None if self.theta.ndim == 1 else int(self.theta.shape[0])

    @property
    def std(self) -> NDArray[np.float64]:
        """Standard errors of ``theta`` (square roots of the diagonal of ``P``)."""
        return np.sqrt(np.diagonal(self.P, axis1=-2, axis2=-1))

    def criterion(self, name: str = "fpe") -> NDArray[np.float64] | float:
        """Order-selection criterion of this fit (see :func:`arx_order_search`)."""
        return _criterion(
            _check_criterion(name), np.asarray(self.loss), self.n_params, self.n_samples
        )

    def run(self, i: int) -> ArxModel:
        """Run ``i`` of a batch fit as a single model."""
        if self.theta.ndim == 1:
            raise IndexError("this ARX model is not a batch; it has no runs axis")
        return dataclasses.replace(
            self,
            theta=self.theta[i],
            P=self.P[i],
            noise_variance=float(np.asarray(self.noise_variance)[i]),
            loss=float(np.asarray(self.loss)[i]),
        )

    def residuals(self, u: ArrayLike, e: ArrayLike, x: ArrayLike) -> NDArray[np.float64]:
        """One-step prediction errors ``A u - Be q^-nk_e e - Bx q^-nk_x x'`` from sample max_lag.

        Shape (..., samples - max_lag).
        """
        u_, e_, x_ = _check_signals(u, e, x)
        o = self.orders
        slices = self._run_slices(8 * (self.n_params + 1) * u_.shape[-1])
        if slices is not None and u_.ndim == 2:
            return np.concatenate(
                [self._subset(sl).residuals(u_[sl], e_[sl], x_[sl]) for sl in slices]
            )
        reg = _regression(u_, e_, -x_, o, o.max_lag)
        return reg[..., -1] - np.einsum("...np,...p->...n", reg[..., :-1], self.theta)

    def _subset(self, sl: slice) -> ArxModel:
        return dataclasses.replace(
            self,
            theta=self.theta[sl],
            P=self.P[sl],
            noise_variance=np.asarray(self.noise_variance)[sl],
            loss=np.asarray(self.loss)[sl],
        )


def _criterion(name: str, loss: NDArray[np.float64], p: ArrayLike, n: int) -> NDArray[np.float64]:
    """FPE, AIC or MDL of a fit with mean squared residual ``loss``, ``p`` parameters, ``n`` rows.

    * FPE ``= V (1 + p/N) / (1 - p/N)`` (Akaike's final prediction error),
    * AIC ``= N ln V + 2 p``,
    * MDL ``= N ln V + p ln N`` (Rissanen; the same as BIC).
    """
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore"):
        if name == "fpe":
            return loss * (1 + p / n) / (1 - p / n)
        if name == "aic":
            return n * np.log(loss) + 2 * p
        return n * np.log(loss) + p * np.log(n)


def _solve_r(R: NDArray[np.float64], p: int, n_rows: int) -> dict[str, NDArray[np.float64]]:
    """theta, P, sigma^2 and loss from the QR factor ``R`` (..., p+1, p+1) of ``[Phi | y]``."""
    Rp = R[..., :p, :p]
    diag = np.abs(np.diagonal(Rp, axis1=-2, axis2=-1))
    if p and np.any(diag <= 1e-12 * np.max(diag, axis=-1, keepdims=True)):
        raise ValueError(
            "the ARX regression matrix is rank deficient (collinear or constant regressors, "
            "e.g. noise-free data of a system of lower order than the model); "
            "lower the orders or check the signals"
        )
    theta = scipy.linalg.solve_triangular(Rp, R[..., :p, p, None])[..., 0]
    rss = R[..., p, p] ** 2
    sigma2 = rss / (n_rows - p)
    eye = np.broadcast_to(np.eye(p), Rp.shape)
    Rinv = scipy.linalg.solve_triangular(Rp, eye)
    P = sigma2[..., None, None] * (Rinv @ np.swapaxes(Rinv, -1, -2))
    return {"theta": theta, "P": P, "noise_variance": sigma2, "loss": rss / n_rows}


def arx_fit(
    u: ArrayLike, e: ArrayLike, x: ArrayLike, dt: float, orders: ArxOrders | Sequence[int]
) -> ArxModel:
    r"""Least-squares MISO ARX model of Eq. (12) for fixed orders and delays.

    The regression ``y = Phi theta + nw`` (rows as in the module docstring, from the first
    sample at which every lag exists) is solved through the QR factorisation
    ``[Phi | y] = Q R`` (Householder QR by ``numpy.linalg.qr`` in the blocked TSQR form of
    :func:`_qr_r`): ``theta = R_11^{-1} r_12``, residual sum of squares ``r_22^2``, and
    ``P = sigma^2 R_11^{-1} R_11^{-T}`` by triangular solves (Ljung 1999, Sec. 10.1); the
    normal equations are never formed and ``Q`` is never stored.

    .. math::

        \Phi = \begin{bmatrix}
            -u(t_0-1) & \cdots & -u(t_0-n_a) & e(t_0-n_{k,e}) & \cdots
                & x'(t_0-n_{k,x}-n_{b,x}+1) \\
            \vdots & & & & & \vdots \\
            -u(N-2) & \cdots & -u(N-1-n_a) & e(N-1-n_{k,e}) & \cdots
                & x'(N-n_{k,x}-n_{b,x})
        \end{bmatrix}, \quad
        y = \begin{bmatrix} u(t_0) \\ \vdots \\ u(N-1) \end{bmatrix}

    Parameters
    ----------
    u : array_like, shape (samples,) or (runs, samples)
        Pilot control [control unit].
    e : array_like, same shape
        Tracking error [rad].
    x : array_like, same shape
        Controlled-element output (roll angle) [rad], as measured; the model input is ``-x``.
    dt : float
        Sample time [s].
    orders : ArxOrders or sequence of 5 int
        ``(na, nb_e, nb_x, nk_e, nk_x)``.

    Examples
    --------
    A first-order process ``u(t) = 0.5 u(t-1) + 2 e(t-1) - 1 x(t-2) + nw(t)``:

    >>> rng = np.random.default_rng(0)
    >>> e, x, nw = rng.standard_normal((3, 2000))
    >>> u = scipy.signal.lfilter([0, 2], [1, -0.5], e) + scipy.signal.lfilter(
    ...     [0, 0, 1], [1, -0.5], -x) + scipy.signal.lfilter([1], [1, -0.5], 0.1 * nw)
    >>> m = arx_fit(u, e, x, dt=0.1, orders=(1, 1, 1, 1, 2))
    >>> np.round(m.theta, 1)  # [a1, be1, bx1]: A = 1 - 0.5 q^-1, Be = 2, Bx = 1 (for -x)
    array([-0.5,  2. ,  1. ])

    Returns
    -------
    ArxModel
        For 2-D signals a batch model (leading runs axis on ``theta``, ``P``, ...). The runs
        are fitted separately with a batched QR (``numpy.linalg.qr`` on stacked matrices) in
        blocks of about 4 MiB: 10,000 runs of 800 samples with the recommended orders in about
        4 s on one core (``benchmarks/bench_arx.py``).

    Raises
    ------
    ValueError
        For non-finite, constant or mismatched signals, or more parameters than equations.
    """
    u_, e_, x_ = _check_signals(u, e, x)
    dt = _check_dt(dt)
    o = _as_orders(orders)
    n = u_.shape[-1]
    t0 = o.max_lag
    N = n - t0
    p = o.n_params
    if t0 >= n or p >= N:
        raise ValueError(
            f"ARX orders {tuple(o)} need {p} parameters and lags up to {t0} samples, but the "
            f"record has {n} samples ({max(N, 0)} equations); more parameters than data"
        )
    if u_.ndim == 1:
        sol = _solve_r(_qr_r(_regression(u_, e_, -x_, o, t0)), p, N)
        sol = {k: (float(v) if np.ndim(v) == 0 else v) for k, v in sol.items()}
    else:
        runs = u_.shape[0]
        chunk = max(1, min(runs, _BATCH_BYTES // (8 * N * (p + 1))))
        buf = np.empty((chunk, p + 1, N))
        parts = []
        for s in range(0, runs, chunk):
            sl = slice(s, s + chunk)
            k = min(chunk, runs - s)
            X = _regression(u_[sl], e_[sl], -x_[sl], o, t0, out=buf[:k])
            parts.append(_solve_r(_qr_r(X), p, N))
        sol = {k: np.concatenate([q[k] for q in parts]) for k in parts[0]}
    return ArxModel(*o, dt=dt, n_samples=N, **sol)


# ====================================================================== order search
@dataclass(frozen=True, eq=False)
class OrderSearch:
    """Result of :func:`arx_order_search`: every candidate with its loss and criteria.

    Attributes
    ----------
    orders : ArxOrders
        The candidate with the smallest ``criterion``.
    criterion : str
        ``"fpe"``, ``"aic"`` or ``"mdl"``.
    value : float
        Its criterion value.
    candidates : ndarray of int, shape (K, 5)
        ``(na, nb_e, nb_x, nk_e, nk_x)`` of every candidate.
    loss : ndarray, shape (K,)
        Mean squared one-step prediction error ``RSS / N`` [control unit^2].
    n_samples : int
        Number of equations ``N``, the same for all candidates (rows after the grid's
        longest lag) so that the criteria compare like with like.
    grid : ArxGrid
        The grid searched.
    """

    orders: ArxOrders
    criterion: str
    value: float
    candidates: NDArray[np.int64]
    loss: NDArray[np.float64]
    n_samples: int
    grid: ArxGrid

    @property
    def n_params(self) -> NDArray[np.int64]:
        """Number of coefficients of every candidate."""
        return self.candidates[:, :3].sum(axis=1)

    def values(self, criterion: str | None = None) -> NDArray[np.float64]:
        """Criterion values of every candidate (``criterion`` defaults to the one searched)."""
        c = self.criterion if criterion is None else _check_criterion(criterion)
        return _criterion(c, self.loss, self.n_params, self.n_samples)

    def best(self, criterion: str | None = None) -> ArxOrders:
        """The orders minimising ``criterion`` (ties: fewest parameters, then first found)."""
        v = self.values(criterion)
        i = np.lexsort((self.n_params, v))[0]
        return ArxOrders(*(int(k) for k in self.candidates[i]))


def arx_order_search(
    u: ArrayLike,
    e: ArrayLike,
    x: ArrayLike,
    dt: float,
    *,
    grid: ArxGrid | None = None,
    criterion: str = "fpe",
) -> OrderSearch:
    r"""Orders and delays of the MISO ARX model by Akaike's FPE, AIC or MDL (Sec. IV.A).

    Fast subset least squares: the full regression matrix ``X = [Phi_full | y]`` holding
    every lagged column any candidate uses is QR-factored once, ``X = Q R``. A candidate is a
    subset of columns, ``X[:, c] = Q R[:, c]``, so its residual is that of the small problem
    ``R[:, c] theta ~ R[:, y]`` of ``p_full + 1`` rows (``Q`` is orthonormal). The candidates
    are stacked and solved with one batched ``numpy.linalg.qr`` per group of equal size, with
    the ``A`` lags placed last so that one factorisation yields the residual of every ``na``
    (the residual of the first ``k`` columns is the norm of the rotated ``y`` below row
    ``k``). All candidates use the same ``N`` rows (after the grid's longest lag).

    Parameters
    ----------
    u, e, x : array_like, shape (samples,)
        One run: control [control unit], error [rad], state [rad] (the model input is ``-x``).
    dt : float
        Sample time [s] (used for the default grid).
    grid : ArxGrid, optional
        Candidates; :meth:`ArxGrid.default` for ``dt`` if omitted.
    criterion : {"fpe", "aic", "mdl"}
        Selection criterion, with ``V`` the loss ``RSS / N`` and ``p`` the number of
        coefficients: Akaike's final prediction error ``FPE = V (1 + p/N) / (1 - p/N)``
        (Sec. IV.A), ``AIC = N ln V + 2 p`` or ``MDL = N ln V + p ln N`` (Rissanen, = BIC);
        all three remain available through :meth:`OrderSearch.best`.

    Returns
    -------
    OrderSearch

    Raises
    ------
    ValueError
        If the grid needs longer lags or more parameters than the record has samples, or for
        invalid signals.
    """
    u_, e_, x_ = _check_signals(u, e, x)
    if u_.ndim != 1:
        raise ValueError(
            f"arx_order_search takes one run of shape (samples,); got {u_.shape}. "
            "Search run by run or average the runs first"
        )
    dt = _check_dt(dt)
    crit = _check_criterion(criterion)
    grid = ArxGrid.default(dt) if grid is None else grid
    if not isinstance(grid, ArxGrid):
        raise TypeError(f"grid must be an ArxGrid; got {type(grid).__name__}")
    n = u_.size
    grid.check(n)
    t0 = grid.max_lag
    N = n - t0
    na_max = max(grid.na)
    le = np.arange(min(grid.nk_e), max(grid.nk_e) + max(grid.nb_e))
    lx = np.arange(min(grid.nk_x), max(grid.nk_x) + max(grid.nb_x))
    full = np.concatenate(
        [
            _lags(e_, le, t0),
            _lags(-x_, lx, t0),
            -_lags(u_, range(1, na_max + 1), t0),
            u_[t0:, None],
        ],
        axis=-1,
    )
    R = _qr_r(full)
    iy = full.shape[1] - 1
    ia = np.arange(le.size + lx.size, le.size + lx.size + na_max)
    na_sel = np.asarray(grid.na)
    cands: list[NDArray[np.int64]] = []
    losses: list[NDArray[np.float64]] = []
    for nbe in grid.nb_e:
        for nbx in grid.nb_x:
            nke = np.repeat(grid.nk_e, len(grid.nk_x))
            nkx = np.tile(grid.nk_x, len(grid.nk_e))
            ce = (nke - le[0])[:, None] + np.arange(nbe)
            cx = le.size + (nkx - lx[0])[:, None] + np.arange(nbx)
            G = nke.size
            cols = np.concatenate(
                [ce, cx, np.broadcast_to(ia, (G, na_max)), np.full((G, 1), iy)], axis=1
            )
            sub = np.moveaxis(R[:, cols], 0, 1)  # (G, p_full+1, m)
            Rs = np.linalg.qr(sub, mode="r")  # (G, m, m)
            ry2 = Rs[:, :, -1] ** 2
            # residual with the first k columns: sum of ry^2 over rows k..m-1
            tail = np.cumsum(ry2[:, ::-1], axis=1)[:, ::-1]
            k = nbe + nbx + na_sel
            # A candidate whose columns are (numerically) dependent is over-parameterised
            # (e.g. noise-free data of a lower-order system): it is left out (loss inf).
            d = np.abs(np.diagonal(Rs, axis1=1, axis2=2))[:, :-1]
            dependent = np.cumsum(d <= 1e-10 * d.max(axis=1, keepdims=True), axis=1) > 0
            lk = tail[:, k] / N
            lk[dependent[:, k - 1]] = np.inf
            losses.append(lk.ravel())
            block = np.empty((G, na_sel.size, 5), dtype=np.int64)
            block[..., 0] = na_sel
            block[..., 1] = nbe
            block[..., 2] = nbx
            block[..., 3] = nke[:, None]
            block[..., 4] = nkx[:, None]
            cands.append(block.reshape(-1, 5))
    candidates = np.concatenate(cands)
    loss = np.concatenate(losses)
    if not np.any(np.isfinite(loss) & (loss > 0)):
        raise ValueError(
            "every ARX candidate of the grid has dependent regressors or fits exactly; "
            "the signals do not excite the grid's orders (give smaller orders)"
        )
    result = OrderSearch(
        orders=ArxOrders(0, 1, 1, 0, 0),
        criterion=crit,
        value=0.0,
        candidates=candidates,
        loss=loss,
        n_samples=N,
        grid=grid,
    )
    best = result.best()
    i = int(np.flatnonzero(np.all(candidates == np.asarray(best), axis=1))[0])
    return dataclasses.replace(result, orders=best, value=float(result.values()[i]))


# ====================================================================== validation
def vaf(u: ArrayLike, u_sim: ArrayLike) -> NDArray[np.float64] | float:
    r"""Variance accounted for, Eq. (A3) [%], as :func:`identification.metrics.vaf`.

    Over the last axis; ``u_sim`` should be the *simulated* model output
    (:meth:`ArxModel.simulate`), not the one-step prediction. A run whose simulated output
    diverged (an unstable ``A``) gets ``-inf`` instead of an error.
    """
    from identification.metrics import vaf as _vaf

    u_ = np.asarray(u, dtype=float)
    s = np.asarray(u_sim, dtype=float)
    finite = np.all(np.isfinite(s), axis=-1)
    out = np.asarray(_vaf(u_, np.where(finite[..., None], s, 0.0)), dtype=float)
    out = np.where(finite, out, -np.inf)
    return float(out) if out.ndim == 0 else out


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
        99 % band of a white sequence, ``z_{0.995} / sqrt(N)`` (2.576 / sqrt(N)).
    fraction_outside : ndarray or float
        Fraction of lags with ``|r| > bound`` (about 1 % for white residuals).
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

        def js(v: Any) -> Any:
            a = np.asarray(v)
            return a.item() if a.ndim == 0 else a.tolist()

        return {
            "test": "Ljung-Box on the one-step residuals",
            "max_lag": int(self.lags[-1]),
            "bound_99": float(self.bound),
            "fraction_outside": js(self.fraction_outside),
            "q": js(self.q),
            "p_value": js(self.p_value),
            "white": js(self.white),
            "alpha": self.alpha,
        }


def whiteness_test(residuals: ArrayLike, max_lag: int = 25, alpha: float = 0.01) -> WhitenessTest:
    """Autocorrelation and Ljung-Box test of residuals (Ljung 1999, Sec. 16.6).

    Parameters
    ----------
    residuals : array_like, shape (samples,) or (runs, samples)
        One-step prediction errors.
    max_lag : int
        Largest lag tested [samples].
    alpha : float
        Level of the test (0.01: the 99 % band of the brief).
    """
    eps = np.asarray(residuals, dtype=float)
    m = _int("max_lag", max_lag, 1)
    n = eps.shape[-1]
    if m >= n:
        raise ValueError(f"max_lag must be below the number of residuals {n}; got {m}")
    eps = eps - eps.mean(axis=-1, keepdims=True)
    nfft = 1 << (2 * n - 1).bit_length()
    spec = np.fft.rfft(eps, nfft, axis=-1)
    acov = np.fft.irfft(np.abs(spec) ** 2, nfft, axis=-1)[..., : m + 1]
    r = acov[..., 1:] / acov[..., :1]
    lags = np.arange(1, m + 1)
    bound = float(scipy.stats.norm.ppf(1 - alpha / 2) / np.sqrt(n))
    q = n * (n + 2) * np.sum(r**2 / (n - lags), axis=-1)
    pv = scipy.stats.chi2.sf(q, m)
    frac = np.mean(np.abs(r) > bound, axis=-1)

    def sc(v: NDArray) -> Any:
        return float(v) if np.ndim(v) == 0 else v

    return WhitenessTest(lags, r, bound, sc(frac), sc(q), sc(np.asarray(pv)), float(alpha))


# ====================================================================== preprocessing
def input_omega(episode: Episode) -> NDArray[np.float64] | None:
    """The sorted input frequencies [rad/s] of the episode's forcing functions, if known."""
    parts = [ms.omega for ms in (episode.target, episode.disturbance) if ms is not None]
    if not parts:
        return None
    return np.unique(np.concatenate(parts))


def resample_episode(
    episode: Episode,
    rate: float,
    *,
    max_input_omega: float | None = None,
    trim: bool = True,
) -> Episode:
    """Anti-aliasing filter and resampling of every signal to ``rate`` [Hz] (Sec. IV.D).

    ``scipy.signal.resample_poly`` with the rational factor ``up/down`` of the two rates:
    a linear-phase (Kaiser-window, beta 5) FIR low-pass applied with its delay compensated,
    i.e. zero phase, whose cutoff is the *new* Nyquist frequency, as Sec. IV.D asks
    ("higher than or equal to the Nyquist frequency of the resampled signal"). All signals
    pass the same filter, so the relations between ``e``, ``x`` and ``u`` (the FRFs) are
    unchanged; only the noise spectrum the ARX model sees changes (Eq. 15).

    Parameters
    ----------
    episode : Episode
        Recorded runs.
    rate : float
        New sample rate [Hz]; ``dt_new = 1 / rate``.
    max_input_omega : float, optional
        Highest frequency that must stay below the new Nyquist frequency [rad/s]; by default
        the highest frequency of the episode's forcing functions, or
        :data:`PAPER_MAX_INPUT_OMEGA` (16.3 rad/s) when the episode does not carry them.
    trim : bool
        Drop the samples at both ends within the filter's half length (``10 * max(up, down)``
        input samples), where the filter's zero padding distorts the signals.

    Raises
    ------
    ValueError
        If the new Nyquist frequency ``pi * rate`` is below ``max_input_omega``, or the rate is
        not a positive number.
    """
    if not isinstance(episode, Episode):
        raise TypeError(f"episode must be an Episode; got {type(episode).__name__}")
    if isinstance(rate, bool) or not isinstance(rate, (int, float, np.floating)):
        raise TypeError(f"rate must be a number [Hz]; got {rate!r}")
    if not np.isfinite(rate) or rate <= 0:
        raise ValueError(f"rate must be a positive sample rate [Hz]; got {rate}")
    if max_input_omega is None:
        w_in = input_omega(episode)
        max_input_omega = float(w_in.max()) if w_in is not None else PAPER_MAX_INPUT_OMEGA
    nyquist = np.pi * rate
    if nyquist < max_input_omega:
        raise ValueError(
            f"resampling to {rate} Hz puts the Nyquist frequency at {nyquist:.2f} rad/s, below "
            f"the highest input frequency {max_input_omega:.2f} rad/s; use a rate of at least "
            f"{max_input_omega / np.pi:.2f} Hz"
        )
    if Fraction(float(rate) * episode.dt).limit_denominator(1000) == 1:
        return episode
    sig, dt_new, first = resample_signals(episode.signals(), episode.dt, rate, trim=trim)
    n_new = next(iter(sig.values())).shape[-1]
    t = episode.t[0] + dt_new * np.arange(first, first + n_new)
    meta = {**episode.metadata, "resampled_from_dt": episode.dt, "resampled_to_hz": float(rate)}
    return dataclasses.replace(episode, t=t, dt=dt_new, metadata=meta, **sig)


def resample_signals(
    signals: dict[str, NDArray[np.float64]], dt: float, rate: float, *, trim: bool = True
) -> tuple[dict[str, NDArray[np.float64]], float, int]:
    """The resampling of :func:`resample_episode` for a dict of ``(..., samples)`` arrays.

    No checks of the rate against the input frequencies (the caller does them). Returns the
    resampled signals, the new sample time [s] and the index (at the new rate) of the first
    sample kept after trimming.
    """
    ratio = Fraction(float(rate) * dt).limit_denominator(1000)
    up, down = ratio.numerator, ratio.denominator
    dt_new = dt * down / up
    sig = {}
    for k, v in signals.items():
        if v.ndim == 2 and v.flags.f_contiguous and not v.flags.c_contiguous:
            # Time-major memory (as simulations record it): filter along the contiguous axis.
            sig[k] = scipy.signal.resample_poly(v.T, up, down, axis=0).T
        else:
            sig[k] = scipy.signal.resample_poly(v, up, down, axis=-1)
    n_new = next(iter(sig.values())).shape[-1]
    cut = math.ceil(10 * max(up, down) / down) if trim else 0
    if n_new - 2 * cut < 2:
        raise ValueError(
            f"resampling to {rate} Hz leaves {n_new - 2 * cut} samples; the record is too short"
        )
    sl = slice(cut, n_new - cut)
    return {k: v[..., sl] for k, v in sig.items()}, dt_new, cut


def _prepare(
    episode: Episode, average: bool, resample_to: float | None, omega: ArrayLike | None
) -> tuple[Episode, NDArray[np.float64], dict[str, Any]]:
    if not isinstance(episode, Episode):
        raise TypeError(f"episode must be an Episode; got {type(episode).__name__}")
    settings: dict[str, Any] = {"dt_original": episode.dt}
    if average:
        settings["averaged_runs"] = episode.n_runs
        episode = episode.average()
    if resample_to is not None:
        episode = resample_episode(episode, resample_to)
    settings["resample_to"] = None if resample_to is None else float(resample_to)
    settings["dt"] = episode.dt
    if omega is None:
        w = input_omega(episode)
        if w is None:
            hi = min(30.0, 0.95 * np.pi / episode.dt)
            w = np.logspace(-1, np.log10(hi), 100)
    else:
        w = np.asarray(omega, dtype=float)
        if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ValueError(f"omega must be a 1-D array of positive frequencies [rad/s]; got {w}")
        w = np.sort(w)
    nyq = np.pi / episode.dt
    if w.max() > nyq:
        raise ValueError(
            f"omega reaches {w.max():.3g} rad/s, above the Nyquist frequency {nyq:.3g} rad/s "
            f"of the data (dt = {episode.dt} s)"
        )
    settings["x_input"] = "x' = -x, so Bx/A is Hpx of Eq. (1) with its sign"
    return episode, w, settings


def _js(v: Any) -> Any:
    a = np.asarray(v)
    return a.item() if a.ndim == 0 else a.tolist()


# ====================================================================== public entry: ARX
def arx_identify(
    episode: Episode,
    *,
    orders: ArxOrders | Sequence[int] | None = None,
    criterion: str = "fpe",
    grid: ArxGrid | None = None,
    average: bool = False,
    omega: ArrayLike | None = None,
    resample_to: float | None = None,
    max_lag: int = 25,
) -> FrequencyResponseEstimate:
    """Identify ``Hpe`` and ``Hpx`` of an episode with a MISO ARX model (Sec. IV).

    Steps: optional time-domain averaging of the runs (Sec. III.D / IV.D), optional
    anti-aliasing and resampling (:func:`resample_episode`), order and delay selection
    (:func:`arx_order_search`) unless ``orders`` are given, least squares
    (:func:`arx_fit`), the FRFs of Eqs. (13)-(14) with the standard deviations of
    Eqs. (16)-(17), the VAF of Eq. (A3) and a residual whiteness test.

    For the paper's data use ``resample_to=RECOMMENDED_RATE`` (10 Hz) and
    ``orders=RECOMMENDED_ORDERS``; at the recorded 100 Hz the estimates are biased (Sec. IV.D).

    Parameters
    ----------
    episode : Episode
        One or several runs of one condition (``x`` the measured roll angle; ``-x`` is the
        model input).
    orders : (na, nb_e, nb_x, nk_e, nk_x), optional
        Fixed orders and delays [samples at the working rate] for every run. If omitted the
        orders are searched, **separately for every run** (each run gets its own orders; the
        settings then hold lists). For Monte Carlo work give the orders: every run is then
        fitted in one batched QR. :data:`RECOMMENDED_ORDERS` suit the paper's data at
        :data:`RECOMMENDED_RATE`.
    criterion : {"fpe", "aic", "mdl"}
        Order-selection criterion (Akaike's FPE as in Sec. IV.A).
    grid : ArxGrid, optional
        Candidates of the search; :meth:`ArxGrid.default` at the working sample time.
    average : bool
        Average the runs in the time domain first (one estimate). This divides the remnant
        variance by the number of runs, but the closed-loop bias of the ARX noise model
        (Eq. 15) falls off only very slowly with the remnant level (worst |Hpx| error at
        10 Hz with :data:`RECOMMENDED_ORDERS`: 60 % at r = 0.1, 25 % at 1e-2, 14 % at 1e-4,
        0.5 % at 1e-8; a structure with poorly determined directions given 24 forcing
        lines): on the paper's data averaged over 300 runs the FRFs are still 7 % (``Hpe``)
        and 16 % (``Hpx``) off.
    omega : array_like, optional
        Frequencies [rad/s] of the FRFs; by default the episode's input frequencies (both
        forcing functions, sorted) when known, else 100 log-spaced points from 0.1 rad/s to
        ``min(30, 0.95 Nyquist)`` rad/s.
    resample_to : float, optional
        New sample rate [Hz] (``None``: keep the episode's rate).
    max_lag : int
        Largest lag of the whiteness test [samples].

    Returns
    -------
    FrequencyResponseEstimate
        ``method="arx"``, ``omega`` ascending; ``Hpe``, ``Hpx`` and the standard deviations
        (``std_phase_*`` in deg) carry a leading runs axis when the signals are
        ``(runs, samples)`` (even for one run) and ``average`` is false. ``settings`` holds
        ``orders`` (dict, or list of dicts per run), ``criterion`` and ``criterion_value``,
        ``vaf_percent`` (Eq. A3 of the *simulated* output, as ``vaf_of`` states),
        ``noise_variance``, ``whiteness`` (:meth:`WhitenessTest.to_dict`), ``n_samples``,
        ``dt``, ``resample_to`` and the convention for ``x'``.
    """
    criterion = _check_criterion(criterion)
    ep, w, settings = _prepare(episode, average, resample_to, omega)
    u, e, x = ep.u, ep.e, ep.x
    settings.update({"criterion": criterion, "orders_fixed": orders is not None})
    batch: ArxModel | None = None
    models: list[ArxModel] = []
    if orders is not None:
        # Fixed orders: one (batch) model, every run in the batched QR.
        batch = arx_fit(u, e, x, ep.dt, orders)
        crit_values = batch.criterion(criterion)
        settings["orders"] = batch.orders.to_dict()
    else:
        # Orders searched run by run; each run is fitted with its own orders.
        searches = []
        for i in range(ep.n_runs):
            r = ep.run(i)
            s = arx_order_search(r.u, r.e, r.x, ep.dt, grid=grid, criterion=criterion)
            searches.append(s)
            models.append(arx_fit(r.u, r.e, r.x, ep.dt, s.orders))
        crit_values = np.array([s.value for s in searches])
        od = [s.orders.to_dict() for s in searches]
        settings["orders"] = od[0] if u.ndim == 1 else od
        settings["grid"] = searches[0].grid.to_dict()
        settings["criterion_over"] = "the search's common rows (after the grid's longest lag)"
    if batch is not None:
        Hpe, Hpx = batch.frf(w)
        stds = batch.frf_std(w)
        u_sim = batch.simulate(e, x, u)
        res = batch.residuals(u, e, x)
        nv, n_used = batch.noise_variance, batch.n_samples
    else:
        fr = [m.frf(w) for m in models]
        Hpe = np.array([f[0] for f in fr])
        Hpx = np.array([f[1] for f in fr])
        st = [m.frf_std(w) for m in models]
        stds = {k: np.array([s[k] for s in st]) for k in st[0]}
        u2 = np.atleast_2d(u)
        e2, x2 = np.atleast_2d(e), np.atleast_2d(x)
        u_sim = np.array([m.simulate(e2[i], x2[i], u2[i]) for i, m in enumerate(models)])
        res_list = [m.residuals(u2[i], e2[i], x2[i]) for i, m in enumerate(models)]
        wt_list = [whiteness_test(r_, max_lag) for r_ in res_list]
        nv = np.array([m.noise_variance for m in models])
        n_used = [m.n_samples for m in models]
        if u.ndim == 1:
            Hpe, Hpx = Hpe[0], Hpx[0]
            stds = {k: v[0] for k, v in stds.items()}
            u_sim = u_sim[0]
            nv, n_used = nv[0], n_used[0]
    v = vaf(u, u_sim)
    if batch is not None:
        wt = whiteness_test(res, max_lag).to_dict()
    else:
        d = [t.to_dict() for t in wt_list]
        wt = d[0] if u.ndim == 1 else {k: [x_[k] for x_ in d] for k in d[0]}
        wt.update({k: d[0][k] for k in ("test", "max_lag", "alpha")})
    settings.update(
        {
            "criterion_value": _js(crit_values),
            "vaf_percent": _js(v),
            "vaf_of": "simulated output u_sim = Be/A e + Bx/A x' (Eq. A3) with least-squares "
            "initial conditions, not the one-step prediction",
            "noise_variance": _js(nv),
            "n_samples": _js(n_used),
            "whiteness": wt,
        }
    )
    return FrequencyResponseEstimate(
        omega=w, Hpe=Hpe, Hpx=Hpx, method="arx", settings=settings, **stds
    )


# ====================================================================== beyond the paper: PEM
_STRUCTURES = ("armax", "oe", "bj")


@dataclass(frozen=True)
class PemOrders:
    """Orders of the general MISO polynomial model ``A u = Be/F e + Bx/F x' + C/D nw``.

    Attributes
    ----------
    na, nb_e, nb_x, nc, nd, nf : int
        Numbers of coefficients of ``A`` (monic, without the leading 1), ``Be``, ``Bx``,
        ``C``, ``D``, ``F`` (monic).
    nk_e, nk_x : int
        Input delays [samples].
    """

    na: int = 0
    nb_e: int = 1
    nb_x: int = 1
    nc: int = 0
    nd: int = 0
    nf: int = 0
    nk_e: int = 0
    nk_x: int = 0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            minimum = 1 if f.name in ("nb_e", "nb_x") else 0
            object.__setattr__(self, f.name, _int(f.name, getattr(self, f.name), minimum))

    @classmethod
    def for_structure(
        cls, structure: str, arx: ArxOrders | Sequence[int], nc: int = 1, nd: int = 2
    ) -> PemOrders:
        """Orders of ``structure`` built around ARX orders ``(na, nb_e, nb_x, nk_e, nk_x)``.

        * ARMAX: ``A, Be, Bx`` of the ARX orders and ``C`` of ``nc`` coefficients;
        * OE: ``F`` of order ``na`` instead of ``A`` (noise model 1);
        * BJ: ``F`` of order ``na`` and a noise model ``C/D`` of ``nc``, ``nd`` coefficients
          (default 1 and 2, the shape of the remnant filter Eq. 21: one zero, two poles).
        """
        s = _check_structure(structure)
        o = _as_orders(arx)
        common = dict(nb_e=o.nb_e, nb_x=o.nb_x, nk_e=o.nk_e, nk_x=o.nk_x)
        if s == "armax":
            return cls(na=o.na, nc=nc, **common)
        if s == "oe":
            return cls(nf=o.na, **common)
        return cls(nf=o.na, nc=nc, nd=nd, **common)

    @property
    def n_params(self) -> int:
        """Number of estimated coefficients."""
        return self.na + self.nb_e + self.nb_x + self.nc + self.nd + self.nf

    @property
    def max_lag(self) -> int:
        """Longest lag [samples]."""
        b_lag = max(self.nk_e + self.nb_e - 1, self.nk_x + self.nb_x - 1)
        return max(self.na, b_lag, self.nc, self.nd, self.nf)

    def to_dict(self) -> dict[str, int]:
        """Plain-Python representation (JSON-ready)."""
        return dataclasses.asdict(self)


def _check_structure(structure: str) -> str:
    s = str(structure).lower()
    if s not in _STRUCTURES:
        raise ValueError(f"structure must be one of {_STRUCTURES}; got {structure!r}")
    return s


@dataclass(frozen=True, eq=False)
class PemModel(_PolynomialModel):
    r"""A MISO ARMAX, output-error or Box-Jenkins model estimated by prediction-error minimisation.

    .. math::

        A(q) u(t) = \frac{B_e(q)}{F(q)} q^{-n_{k,e}} e(t) + \frac{B_x(q)}{F(q)} q^{-n_{k,x}} x'(t)
                  + \frac{C(q)}{D(q)} n_w(t)

    with ``F = C = D = 1`` for ARX, ``F = D = 1`` for ARMAX, ``A = C = D = 1`` for OE and
    ``A = 1`` for BJ. ``Hpe = Be q^-nk_e / (A F)``, ``Hpx = Bx q^-nk_x / (A F)``.

    Attributes
    ----------
    structure : str
        ``"armax"``, ``"oe"`` or ``"bj"``.
    orders : PemOrders
        Orders and delays.
    dt : float
        Sample time [s].
    theta : ndarray, shape (p,)
        Blocks ``a, be, bx, c, d, f``.
    P : ndarray, shape (p, p)
        Asymptotic covariance ``sigma^2 (J^T J)^{-1}`` (``J`` the Jacobian of the prediction
        errors at the optimum), computed from the QR factor of ``J``.
    noise_variance : float
        ``sigma^2 = sum eps^2 / (N - p)`` [control unit^2].
    n_samples : int
        Number of prediction errors in the criterion.
    loss : float
        ``sum eps^2 / N``.
    success : bool
        Whether the optimiser converged and the model is stable (``F`` and ``C``).
    nfev : int
        Number of residual evaluations.
    """

    structure: str
    orders: PemOrders
    dt: float
    theta: NDArray[np.float64]
    P: NDArray[np.float64]
    noise_variance: float
    n_samples: int
    loss: float
    success: bool
    nfev: int

    @property
    def nk_e(self) -> int:  # type: ignore[override]
        """Delay of ``e`` [samples]."""
        return self.orders.nk_e

    @property
    def nk_x(self) -> int:  # type: ignore[override]
        """Delay of ``x'`` [samples]."""
        return self.orders.nk_x

    def _blocks(self) -> dict[str, int]:
        o = self.orders
        return {"a": o.na, "be": o.nb_e, "bx": o.nb_x, "c": o.nc, "d": o.nd, "f": o.nf}

    @property
    def std(self) -> NDArray[np.float64]:
        """Standard errors of ``theta``."""
        return np.sqrt(np.diag(self.P))

    def residuals(self, u: ArrayLike, e: ArrayLike, x: ArrayLike) -> NDArray[np.float64]:
        """Prediction errors ``D/C (A u - Be/F q^-nk_e e - Bx/F q^-nk_x x')`` from rest."""
        u_, e_, x_ = _check_signals(u, e, x)
        return _PemProblem(u_, e_, -x_, self.orders).residuals(self.theta)


class _PemProblem:
    """Prediction errors and their analytic Jacobian (Ljung 1999, Sec. 10.3)."""

    def __init__(
        self, u: NDArray[np.float64], e: NDArray[np.float64], xm: NDArray[np.float64], o: PemOrders
    ) -> None:
        self.u, self.o = u, o
        self.ek = np.r_[np.zeros(o.nk_e), e[: e.size - o.nk_e]]
        self.xk = np.r_[np.zeros(o.nk_x), xm[: xm.size - o.nk_x]]
        self.sizes = [o.na, o.nb_e, o.nb_x, o.nc, o.nd, o.nf]
        self.t0 = o.max_lag

    def unpack(self, th: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        idx = np.cumsum([0, *self.sizes])
        a, be, bx, c, d, f = (th[idx[i] : idx[i + 1]] for i in range(6))
        return [np.r_[1.0, a], be, bx, np.r_[1.0, c], np.r_[1.0, d], np.r_[1.0, f]]

    def _parts(self, th: NDArray[np.float64]) -> tuple:
        A, be, bx, C, D, F = self.unpack(th)
        lf = scipy.signal.lfilter
        we = lf(be, F, self.ek)
        wx = lf(bx, F, self.xk)
        v = lf(A, [1.0], self.u) - we - wx
        eps = lf(D, C, v)
        return A, be, bx, C, D, F, we, wx, v, eps

    def residuals(self, th: NDArray[np.float64]) -> NDArray[np.float64]:
        with np.errstate(all="ignore"):
            eps = self._parts(th)[-1]
        # An unstable trial polynomial makes the filters explode: cap the errors so the
        # optimiser sees a large but finite cost and steps back.
        return np.clip(np.where(np.isfinite(eps), eps, 1e100), -1e100, 1e100)

    def fun(self, th: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.residuals(th)[self.t0 :]

    def jac(self, th: NDArray[np.float64]) -> NDArray[np.float64]:
        _, _, _, C, D, F, we, wx, v, eps = self._parts(th)
        lf = scipy.signal.lfilter
        n = self.u.size
        cols = []

        def shifts(s: NDArray[np.float64], k: int, first: int) -> list[NDArray[np.float64]]:
            return [np.r_[np.zeros(first + i), s[: n - first - i]] for i in range(k)]

        o = self.o
        DC_u = lf(D, C, self.u)
        cols += shifts(DC_u, o.na, 1)  # d eps / d a_i = D/C q^-i u
        DCF_e = lf(D, np.convolve(C, F), self.ek)
        cols += [-s for s in shifts(DCF_e, o.nb_e, 0)]  # -D/(C F) q^-(i-1) e_k
        DCF_x = lf(D, np.convolve(C, F), self.xk)
        cols += [-s for s in shifts(DCF_x, o.nb_x, 0)]
        C_eps = lf([1.0], C, eps)
        cols += [-s for s in shifts(C_eps, o.nc, 1)]  # -1/C q^-i eps
        C_v = lf([1.0], C, v)
        cols += shifts(C_v, o.nd, 1)  # 1/C q^-i v
        DCF_w = lf(D, np.convolve(C, F), we + wx)
        cols += shifts(DCF_w, o.nf, 1)  # D/(C F) q^-i (we + wx)
        J = np.column_stack(cols)[self.t0 :]
        return np.where(np.isfinite(J), J, 0.0)


def _stabilised(poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """Monic ``poly`` with roots outside the unit circle reflected in it (radius at most 0.99)."""
    if poly.size < 2:
        return poly
    r = np.roots(poly)
    mag = np.abs(r)
    if np.all(mag < 1):
        return poly
    out = mag >= 1
    r[out] = r[out] / mag[out] * np.minimum(1 / mag[out], 0.99)
    return np.poly(r).real


def _initial_theta(
    u: NDArray[np.float64],
    e: NDArray[np.float64],
    x: NDArray[np.float64],
    dt: float,
    structure: str,
    o: PemOrders,
    arx: ArxModel | None,
) -> NDArray[np.float64]:
    """Start values from an ARX fit of the same ``B`` orders and delays.

    ARMAX: ``A, Be, Bx`` of the ARX model, ``C = 1``. OE and BJ: ``F = A_arx`` (ARX order
    ``na = nf``, stabilised); BJ: ``C = 1`` and ``D`` from a least-squares AR(nd) fit to the
    output error ``u - Be/F e - Bx/F x'`` of that plant model.
    """
    na0 = o.na if structure == "armax" else o.nf
    want = ArxOrders(na0, o.nb_e, o.nb_x, o.nk_e, o.nk_x)
    if arx is None or arx.orders != want or arx.theta.ndim != 1:
        arx = arx_fit(u, e, x, dt, want)
    be, bx = arx.Be, arx.Bx
    if structure == "armax":
        return np.r_[arx.A[1:], be, bx, np.zeros(o.nc)]
    f = _stabilised(arx.A)
    if structure == "oe":
        return np.r_[be, bx, f[1:]]
    d = np.zeros(o.nd)
    if o.nd:
        lf = scipy.signal.lfilter
        v = u - lf(np.r_[np.zeros(o.nk_e), be], f, e) - lf(np.r_[np.zeros(o.nk_x), bx], f, -x)
        v = v[o.max_lag :]
        reg = -np.column_stack([v[o.nd - i - 1 : v.size - i - 1] for i in range(o.nd)])
        d = _stabilised(np.r_[1.0, np.linalg.lstsq(reg, v[o.nd :], rcond=None)[0]])[1:]
    return np.r_[be, bx, np.zeros(o.nc), d, f[1:]]


def pem_fit(
    u: ArrayLike,
    e: ArrayLike,
    x: ArrayLike,
    dt: float,
    structure: Literal["armax", "oe", "bj"],
    orders: PemOrders,
    *,
    init: ArxModel | None = None,
    max_nfev: int = 400,
) -> PemModel:
    """MISO ARMAX, OE or BJ model by prediction-error minimisation (Ljung 1999, Ch. 7, 10).

    Minimises ``sum eps(t)^2`` of the prediction errors
    ``eps = D/C (A u - Be/F q^-nk_e e - Bx/F q^-nk_x x')`` with
    ``scipy.optimize.least_squares`` (Levenberg-Marquardt, MINPACK) and the analytic Jacobian
    (each column a filtered, shifted signal), started from an ARX fit
    (:func:`_initial_theta`). Filters start from rest and the first ``max_lag`` errors are
    left out of the criterion.

    Parameters
    ----------
    u, e, x : array_like, shape (samples,)
        One run (``x`` as measured; the model input is ``-x``).
    dt : float
        Sample time [s].
    structure : {"armax", "oe", "bj"}
        Model structure; ``orders`` must match it (:meth:`PemOrders.for_structure`).
    orders : PemOrders
        Orders and delays [samples].
    init : ArxModel, optional
        ARX model to start from (refitted if its orders do not match).
    max_nfev : int
        Limit of residual evaluations.

    Returns
    -------
    PemModel
    """
    u_, e_, x_ = _check_signals(u, e, x)
    if u_.ndim != 1:
        raise ValueError(f"pem_fit takes one run of shape (samples,); got {u_.shape}")
    dt = _check_dt(dt)
    s = _check_structure(structure)
    if not isinstance(orders, PemOrders):
        raise TypeError(f"orders must be PemOrders; got {type(orders).__name__}")
    o = orders
    allowed = {"armax": ("nd", "nf"), "oe": ("na", "nc", "nd"), "bj": ("na",)}[s]
    bad = [k for k in allowed if getattr(o, k)]
    if bad:
        raise ValueError(f"a {s.upper()} model has no {', '.join(bad)}; got orders {o}")
    N = u_.size - o.max_lag
    if o.n_params >= N:
        raise ValueError(
            f"{s.upper()} orders need {o.n_params} parameters but the record gives {N} "
            "prediction errors; more parameters than data"
        )
    prob = _PemProblem(u_, e_, -x_, o)
    th0 = _initial_theta(u_, e_, x_, dt, s, o, init)
    sol = scipy.optimize.least_squares(
        prob.fun, th0, jac=prob.jac, method="lm", x_scale="jac", max_nfev=max_nfev
    )
    th = sol.x
    eps = prob.fun(th)
    rss = float(eps @ eps)
    p = th.size
    sigma2 = rss / (N - p)
    R = _qr_r(prob.jac(th))
    try:
        Rinv = scipy.linalg.solve_triangular(R, np.eye(p))
        P = sigma2 * Rinv @ Rinv.T
    except np.linalg.LinAlgError:
        P = np.full((p, p), np.nan)
    Apoly, _, _, C, _, F = prob.unpack(th)
    stable = all(np.all(np.abs(np.roots(c)) < 1) for c in (Apoly, C, F) if c.size > 1)
    if not stable:
        warnings.warn(
            f"the {s.upper()} model has roots outside the unit circle", RuntimeWarning, stacklevel=2
        )
    return PemModel(
        structure=s,
        orders=o,
        dt=dt,
        theta=th,
        P=P,
        noise_variance=sigma2,
        n_samples=N,
        loss=rss / N,
        success=bool(sol.success and stable),
        nfev=int(sol.nfev),
    )


def pem_identify(
    episode: Episode,
    *,
    structure: Literal["armax", "oe", "bj"] = "bj",
    orders: PemOrders | None = None,
    arx_orders: ArxOrders | Sequence[int] | None = None,
    criterion: str = "fpe",
    grid: ArxGrid | None = None,
    average: bool = False,
    omega: ArrayLike | None = None,
    resample_to: float | None = None,
    max_lag: int = 25,
) -> FrequencyResponseEstimate:
    """Identify ``Hpe`` and ``Hpx`` with a MISO ARMAX, OE or Box-Jenkins model.

    The same steps and outputs as :func:`arx_identify` (``method`` is the structure's name),
    with :func:`pem_fit` in place of the least squares. Orders: ``orders`` if given; else
    :meth:`PemOrders.for_structure` around ``arx_orders``, or around the ARX orders chosen by
    :func:`arx_order_search` (per run) when neither is given. Runs are fitted one by one.
    """
    s = _check_structure(structure)
    criterion = _check_criterion(criterion)
    ep, w, settings = _prepare(episode, average, resample_to, omega)
    settings["structure"] = s
    out: dict[str, list[Any]] = {k: [] for k in ("Hpe", "Hpx", "vaf", "orders", "ok", "nv")}
    stds: list[dict[str, NDArray]] = []
    wts = []
    for i in range(ep.n_runs):
        r = ep.run(i)
        if orders is not None:
            o = orders
        else:
            ao = arx_orders
            if ao is None:
                ao = arx_order_search(r.u, r.e, r.x, ep.dt, grid=grid, criterion=criterion).orders
            o = PemOrders.for_structure(s, ao)
        m = pem_fit(r.u, r.e, r.x, ep.dt, s, o)
        He, Hx = m.frf(w)
        out["Hpe"].append(He)
        out["Hpx"].append(Hx)
        stds.append(m.frf_std(w))
        out["vaf"].append(vaf(r.u, m.simulate(r.e, r.x, r.u)))
        out["orders"].append(o.to_dict())
        out["nv"].append(m.noise_variance)
        wts.append(whiteness_test(m.residuals(r.u, r.e, r.x)[o.max_lag :], max_lag).to_dict())
        out["ok"].append(m.success)
    one = ep.u.ndim == 1

    def pick(v: list[Any]) -> Any:
        return v[0] if one else v

    std_arr = {k: np.array([d[k] for d in stds]) for k in stds[0]}
    settings.update(
        {
            "orders": pick(out["orders"]),
            "vaf_percent": pick([float(v) for v in out["vaf"]]),
            "vaf_of": "simulated output u_sim = Be/(AF) e + Bx/(AF) x' (Eq. A3) with "
            "least-squares initial conditions, not the one-step prediction",
            "noise_variance": pick(out["nv"]),
            "converged": pick(out["ok"]),
            "whiteness": wts[0] if one else {k: [d[k] for d in wts] for k in wts[0]},
        }
    )
    Hpe, Hpx = np.array(out["Hpe"]), np.array(out["Hpx"])
    if one:
        Hpe, Hpx = Hpe[0], Hpx[0]
        std_arr = {k: v[0] for k, v in std_arr.items()}
    return FrequencyResponseEstimate(
        omega=w, Hpe=Hpe, Hpx=Hpx, method=s, settings=settings, **std_arr
    )
