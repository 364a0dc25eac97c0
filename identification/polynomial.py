r"""Frequency responses of the MISO polynomial models and their variance, Eqs. (13)-(18).

The general model (Ljung 1999, Eq. 4.33, with a common ``F`` for both inputs as ARX has a
common ``A``) is

.. math::

    A(q)\, u(t) = \frac{B_e(q)}{F(q)} q^{-n_{k,e}} e(t) + \frac{B_x(q)}{F(q)} q^{-n_{k,x}} x'(t)
                + \frac{C(q)}{D(q)} n_w(t), \qquad x' = -x

with the frequency responses

.. math::

    \hat H_{pe}(j\omega) = \frac{B_e(e^{-j\omega T})\, e^{-j\omega T n_{k,e}}}
        {A(e^{-j\omega T}) F(e^{-j\omega T})} \quad \text{Eq. (13)}, \qquad
    \hat H_{px}(j\omega) = \frac{B_x(e^{-j\omega T})\, e^{-j\omega T n_{k,x}}}
        {A(e^{-j\omega T}) F(e^{-j\omega T})} \quad \text{Eq. (14)}

ARX (Eq. 12, :mod:`~identification.arx`) is ``F = C = D = 1``; ARMAX, output-error and
Box-Jenkins (:mod:`~identification.pem`) fill in the other polynomials.

* :class:`PolynomialModel` -- the methods every such model shares: FRFs (Eqs. 13-14) and
  their gradient (the sensitivity of Eq. 18), the analytic standard deviations of Eqs. (16)-(17),
  the simulated output of the VAF (Eq. A3) and a stability check;
* :func:`frf_variance` -- Eqs. (16)-(18) from an FRF, its parameter gradient and covariance;
* :func:`check_signals` -- the checks of the ``u, e, x`` records every model takes.

**Sign of the state input.** The loop of Eq. (1) is ``U = Hpe E - Hpx X + N``: the second
model input is the negated state ``x' = -x``, so that ``Bx/(A F)`` is ``Hpx`` with the paper's
sign. Every function takes the measured ``x`` and negates it internally.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from identification.checks import SignalError, as_signal, check_not_constant, check_same_shape
from identification.frf import FrequencyResponseEstimate
from identification.tsqr import tsqr_r

__all__ = ["PolynomialModel", "check_signals", "frf_variance"]

#: Memory of the per-run work arrays (FRF gradients, free responses) processed at once by
#: the methods of a batch model [bytes]; 10,000 runs are handled block by block.
_CHUNK_BYTES = 32 * 2**20

#: A run counts as constant when its peak-to-peak range is at most this fraction of its
#: largest magnitude: such a regressor makes the least squares rank deficient.
_CONSTANT_RTOL = 1e-12


def check_signals(
    u: ArrayLike, e: ArrayLike, x: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``u, e, x`` as finite float arrays of one shape, (samples,) or (runs, samples), varying.

    Parameters
    ----------
    u : array_like
        Pilot control [control unit].
    e : array_like
        Tracking error [rad].
    x : array_like
        Controlled-element output (roll angle) [rad], as measured.

    Raises
    ------
    TypeError
        For values that are not numeric.
    SignalError
        For another number of dimensions, NaN or infinity, different shapes, or a signal that
        is constant in some run.
    """
    arrays = {name: as_signal(name, value) for name, value in (("u", u), ("e", e), ("x", x))}
    check_same_shape(arrays)
    for name, arr in arrays.items():
        check_not_constant(name, arr, rtol=_CONSTANT_RTOL)
    return arrays["u"], arrays["e"], arrays["x"]


def _zpow(omega: NDArray[np.float64], dt: float, powers: NDArray[np.int64]) -> NDArray:
    """``z^{-k}`` at ``z = exp(j omega dt)``: shape (len(powers), nf)."""
    return np.exp(-1j * np.multiply.outer(powers, omega) * dt)


class _Coefficients:
    """One polynomial of a :class:`PolynomialModel` as a read-only attribute.

    Reads the block ``block`` of the model's ``theta``; a monic polynomial gets its leading 1.
    """

    def __init__(self, block: str, *, monic: bool, doc: str) -> None:
        self.block, self.monic, self.__doc__ = block, monic, f"Coefficients {doc}."

    def __get__(self, model: PolynomialModel | None, owner: type | None = None) -> Any:
        if model is None:
            return self
        c = model._block(self.block)
        if not self.monic:
            return c
        return np.concatenate([np.ones((*c.shape[:-1], 1)), c], axis=-1)


class PolynomialModel:
    """Shared frequency-domain and simulation methods of the ARX and PEM models.

    ``theta`` holds the blocks ``a, be, bx, c, d, f`` in that order, absent blocks having
    length 0 (:meth:`_blocks` gives the lengths); ``P`` is its covariance. A leading runs
    axis on ``theta`` and ``P`` makes a batch model (one model per run).
    """

    theta: NDArray[np.float64]
    P: NDArray[np.float64]
    dt: float
    nk_e: int
    nk_x: int

    # subclasses provide the block lengths
    def _blocks(self) -> dict[str, int]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _subset(self, sl: slice) -> PolynomialModel:  # pragma: no cover - batch models only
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

    #: The polynomials of the model as coefficient arrays (leading batch axes kept): ``A``,
    #: ``C``, ``D``, ``F`` monic (``[1]`` where the structure has none), ``Be`` and ``Bx``
    #: without their delays; ``Bx`` is for the input ``x' = -x`` (so ``Bx/A`` is ``Hpx``).
    A = _Coefficients("a", monic=True, doc="``[1, a_1, ..., a_na]`` of ``A(q)``")
    Be = _Coefficients("be", monic=False, doc="``[b_1, ..., b_nb_e]`` of ``Be(q)``")
    Bx = _Coefficients("bx", monic=False, doc="``[b_1, ..., b_nb_x]`` of ``Bx(q)``")
    C = _Coefficients("c", monic=True, doc="noise numerator ``[1, c_1, ...]``")
    D = _Coefficients("d", monic=True, doc="noise denominator ``[1, d_1, ...]``")
    F = _Coefficients("f", monic=True, doc="common input denominator ``[1, f_1, ...]``")

    # ------------------------------------------------------------ frequency responses
    def frf(self, omega: ArrayLike) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        """``(Hpe, Hpx)`` at ``omega`` [rad/s], Eqs. (13)-(14) [control unit / rad].

        Parameters
        ----------
        omega : array_like, shape (nf,)
            Frequencies [rad/s].

        Returns
        -------
        Hpe, Hpx : ndarray of complex, shape (nf,) or (runs, nf) for a batch model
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
        """Analytic standard deviations of ``|H|`` and ``angle(H)``, Eqs. (16)-(18).

        Parameters
        ----------
        omega : array_like, shape (nf,)
            Frequencies [rad/s] at which the FRFs of :meth:`frf` are taken.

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
            Measured control [control unit]. If given, the initial conditions are estimated
            (as MATLAB's ``compare`` does): the free response of the model, spanned by the
            ``m`` impulse responses of ``1/(A F)`` started at ``t = 0 .. m-1`` (``m`` the
            longest lag of the model), is fitted to ``u - u_sim(rest)`` by least squares,
            ``m`` numbers per run. Without ``u`` the model starts from rest (zero initial
            conditions); its transient then lowers the VAF (by up to tens of percent on the
            paper's data at 10 Hz).

        Returns
        -------
        ndarray
            ``u_sim`` [control unit], the shape of ``e``.

        Raises
        ------
        SignalError
            If ``u`` has another shape than ``e``, or a batch model gets other runs.
        """
        e_arr = np.asarray(e, dtype=float)
        xm = -np.asarray(x, dtype=float)
        u_arr = None if u is None else np.asarray(u, dtype=float)
        if u_arr is not None and u_arr.shape != e_arr.shape:
            raise SignalError(f"u must have the shape of e {e_arr.shape}; got {u_arr.shape}")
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
        from scipy.signal import lfilter as lf  # here, not at import: 0.6 s

        batch = den.ndim > 1
        if batch and (e_arr.ndim != 2 or e_arr.shape[0] != den.shape[0]):
            raise SignalError(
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
            return _with_initial_conditions(y, u_arr, den, m)

    def is_stable(self) -> NDArray[np.bool_] | bool:
        """Whether all roots of ``A F`` lie inside the unit circle (per run for a batch)."""
        den = _polymul_batch(self.A, self.F)
        flat = den.reshape(-1, den.shape[-1])
        n = flat.shape[-1] - 1
        if n == 0:
            ok = np.ones(flat.shape[0], dtype=bool)
        else:
            # The roots are the eigenvalues of the companion matrices, all runs in one batched
            # call (np.roots does the same per polynomial, one at a time); A F is monic.
            comp = np.zeros((flat.shape[0], n, n))
            comp[:, 0, :] = -flat[:, 1:] / flat[:, :1]
            comp[:, np.arange(1, n), np.arange(n - 1)] = 1.0
            with np.errstate(all="ignore"):
                finite = np.all(np.isfinite(comp), axis=(1, 2))
                comp[~finite] = 0.0
                ok = np.all(np.abs(np.linalg.eigvals(comp)) < 1, axis=-1) & finite
        return bool(ok[0]) if den.ndim == 1 else ok.reshape(den.shape[:-1])

    def to_frequency_response(
        self, omega: ArrayLike, method: str, settings: dict[str, Any] | None = None
    ) -> FrequencyResponseEstimate:
        """The model's FRFs (Eqs. 13-14) and standard deviations (Eqs. 16-17) as a result.

        Parameters
        ----------
        omega : array_like, shape (nf,)
            Frequencies [rad/s].
        method : str
            The estimate's ``method`` label (``"arx"``, ``"bj"``, ...).
        settings : dict, optional
            The estimate's ``settings``.
        """
        w = np.asarray(omega, dtype=float)
        Hpe, Hpx = self.frf(w)
        return FrequencyResponseEstimate(
            omega=w, Hpe=Hpe, Hpx=Hpx, method=method, settings=settings or {}, **self.frf_std(w)
        )


def _with_initial_conditions(
    y: NDArray[np.float64], u: NDArray[np.float64], den: NDArray[np.float64], m: int
) -> NDArray[np.float64]:
    """``y`` plus the free response of ``1/den`` fitted to ``u - y`` (see ``simulate``).

    The free responses ``G`` (runs, m, samples) are the impulse responses of ``1/den`` from
    ``t = 0 .. m-1``; the ``m`` weights per run are the least-squares solution by QR of
    ``[G^T | u - y]``: ``c = R11^-1 r12``. Runs whose model diverged keep ``y``.
    """
    from scipy.signal import lfilter as lf  # here, not at import: 0.6 s

    batch = den.ndim > 1
    n = y.shape[-1]
    imp = np.zeros((m, n))
    imp[np.arange(m), np.arange(m)] = 1.0
    if batch:
        G = np.array([lf([1.0], d, imp, axis=-1) for d in den])
    else:
        G = np.broadcast_to(lf([1.0], den, imp, axis=-1), (*y.shape[:-1], m, n))
    ok = np.all(np.isfinite(G), axis=(-2, -1)) & np.all(np.isfinite(y), axis=-1)
    if not np.any(ok):
        return y  # an unstable model: no initial-condition fit
    Gok = G[ok] if batch or y.ndim > 1 else G[None]
    r = (u - y)[ok] if y.ndim > 1 else (u - y)[None]
    R = tsqr_r(np.concatenate([np.swapaxes(Gok, -1, -2), r[..., None]], axis=-1))
    c = scipy.linalg.solve_triangular(R[:, :m, :m], R[:, :m, m:])[..., 0]
    fit = np.einsum("rm,rmn->rn", c, Gok)
    if y.ndim == 1:
        return y + fit[0]
    y[ok] += fit
    return y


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
    is what is computed here; Eq. (17) agrees with the expansion as printed. The tests check
    the ``+`` sign against the expansion and a Monte Carlo simulation.

    Parameters
    ----------
    H : array_like of complex, shape (..., nf)
        Frequency response (Eqs. 13-14) [unit of H].
    dH_dtheta : array_like of complex, shape (..., p, nf)
        Its sensitivity to the ``p`` parameters (Eq. 18).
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
    gr, gi = np.ascontiguousarray(g.real), np.ascontiguousarray(g.imag)
    # P g by BLAS, then the column sums (numpy's three-operand einsum took 5x longer)
    Pgr, Pgi = P @ gr, P @ gi
    C1 = np.sum(gr * Pgr, axis=-2)
    C2 = np.sum(gi * Pgi, axis=-2)
    C3 = np.sum(gr * Pgi, axis=-2)
    re, im = H.real, H.imag
    mag2 = re**2 + im**2
    var_mag = (re**2 * C1 + 2 * re * im * C3 + im**2 * C2) / mag2
    var_phase = (180 / np.pi) ** 2 * (im**2 * C1 - 2 * re * im * C3 + re**2 * C2) / mag2**2
    return np.maximum(var_mag, 0.0), np.maximum(var_phase, 0.0)
