r"""Joint covariance of an FC estimate over frequency and between ``Hpe`` and ``Hpx``.

Eqs. (5), (7) of the seed paper give the variance of every FC estimate on its own. The
estimates are not independent: the estimate at a disturbance frequency uses the target
frequencies' coefficients interpolated onto it (Eq. 2), which the neighbouring target
frequencies' estimates use as their own row, and ``Hpe`` and ``Hpx`` at one frequency are
solved from the same two rows (Eq. 3). :func:`fc_frf_covariance` propagates the remnant in
the Fourier coefficients through Eqs. (2), (3) to first order and returns the covariance of
``[Re Hpe, Im Hpe, Re Hpx, Im Hpx]`` at all frequencies, in the layout of
:func:`identification.pipeline.arx_frf_covariance`, for
:func:`identification.fit.parameter_covariance`.

Noise model
-----------
With the loop of Fig. 1, ``x = Hc (u + fd)`` and ``e = ft - x``, the remnant moves the
coefficients of an input bin ``k`` together,

.. math::

   (\delta U_k, \delta E_k, \delta X_k) = \nu_k\,(1, -H_c, H_c), \qquad
   E|\nu_k|^2 = S^2_{U_N}(\nu_k),

with :math:`\nu_k = N_k / (1 + H_c (H_{pe} + H_{px}))` the remnant's share of ``U`` and its
power the mean ``|U|^2`` at the neighbouring non-excited bins, the :math:`S^2_{U_N}` of
Eq. (10) (so that :math:`E|N_k|^2 = S^2_N` of Eq. 10). The :math:`\nu_k` are circular and
independent over bins (DFT of a stationary noise over an integer number of periods).

Propagation
-----------
Each estimate solves ``u = Hpe e - Hpx x`` in its own row ``a`` (its bin's coefficients
divided by its forcing coefficient) and the interpolated row ``b`` of the other forcing
function. To first order, with the rows' residuals
:math:`r = \delta u - H_{pe}\,\delta e + H_{px}\,\delta x`,

.. math::

   \begin{pmatrix}\delta H_{pe}\\ \delta H_{px}\end{pmatrix}
   = \frac{1}{e_b x_a - e_a x_b}
     \begin{pmatrix}-x_b & x_a\\ -e_b & e_a\end{pmatrix}
     \begin{pmatrix}r_a\\ r_b\end{pmatrix},

where ``r_a`` holds the noise of the own bin and ``r_b`` that of the other function's bins
carried by the interpolation (for the schemes linear in the values, its weights; for
``"magnitude-phase"`` and ``"log-magnitude-phase"`` their derivatives). Hence
``delta H = A nu + B conj(nu)`` over all bins, and ``C = G diag(S_UN^2 / 2) G^T`` with ``G``
the real Jacobian with respect to ``Re nu`` and ``Im nu``.

Where the interpolation is exact (closed-loop responses linear in frequency between the
input frequencies) and the SNR is large, the diagonal of ``C`` reproduces the first-order
terms of Eqs. (5), (7): ``|Hpe|^2 / r1 + 1 / r~2`` (``nearest``) for the complex error of
``Hpe``, where the linear schemes replace ``1 / r~2`` by ``sum_i W_ji^2 / r2_i`` (averaging
two independent noises lowers their variance). The terms of Eqs. (4)-(9) beyond first order
in ``1 / r`` (the heavy tail of ``1 / (Fd + N1)``) are not in ``C``; nor is the leakage of a
remnant that is not periodic in the window, which makes the spread of ``x`` exceed the model
above about 10 rad/s (module notes of :mod:`identification.fourier_uncertainty`).

References
----------
Seed paper, Sec. III, Eqs. (1)-(3), (5), (7), (10).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.fourier_errors import FourierIdentificationError
from identification.fourier_interpolation import (
    DEFAULT_INTERPOLATION,
    Interpolation,
    check_interpolation,
    interpolate_coefficients,
    interpolation_weights,
)
from identification.pilot_model import KC_DEFAULT, hc_frf

if TYPE_CHECKING:
    from identification.episode import Episode
    from identification.fourier import FourierCoefficients
    from identification.frf import FrequencyResponseEstimate

__all__ = [
    "fc_estimate_covariance",
    "fc_frf_covariance",
    "interpolation_jacobian",
]


def interpolation_jacobian(
    omega_src: ArrayLike,
    values: ArrayLike,
    omega_dst: ArrayLike,
    interpolation: Interpolation = DEFAULT_INTERPOLATION,
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    r"""First-order change of :func:`interpolate_coefficients` with its values.

    ``delta out = A delta v + B conj(delta v)``: ``B = 0`` for the schemes holomorphic in the
    values (``linear-complex``, ``nearest``, ``cubic``: ``A = W``; ``log-magnitude-phase``:
    ``A_ji = out_j W_ji / v_i``); for ``magnitude-phase``
    ``out_j = M_j exp(j phi_j)`` with ``M = W |v|`` and ``phi = W angle(v)``, whose change
    has both parts (``d|v| = Re(conj(v) dv) / |v|``, ``d angle v = Im(dv / v)``).

    Parameters
    ----------
    omega_src : array_like, shape (ns,)
        Ascending source frequencies [rad/s].
    values : array_like of complex, shape (ns,)
        The values interpolated (one run).
    omega_dst : array_like, shape (nd,)
        Destination frequencies [rad/s].
    interpolation : str
        One of :data:`~identification.fourier_interpolation.INTERPOLATIONS`.

    Returns
    -------
    A, B : ndarray of complex, shape (nd, ns)
        [unit of ``out`` per unit of ``v``].
    """
    check_interpolation(interpolation)
    v = np.asarray(values, dtype=complex)
    if v.ndim != 1:
        raise FourierIdentificationError(f"values must be one run's 1-D array; got shape {v.shape}")
    base = {"nearest": "nearest", "cubic": "cubic"}.get(interpolation, "linear")
    w = interpolation_weights(omega_src, omega_dst, base).astype(complex)
    if interpolation in ("linear-complex", "nearest", "cubic"):
        return w, np.zeros_like(w)
    out = interpolate_coefficients(omega_src, v, omega_dst, interpolation)[:, None]
    if interpolation == "log-magnitude-phase":
        return out * w / v[None, :], np.zeros_like(w)
    mag = np.abs(v)[None, :]
    m_dst = (np.abs(v) @ w.real.T)[:, None]
    a = out * w * (np.conj(v)[None, :] / (2 * mag * m_dst) + 0.5 / v[None, :])
    b = out * w * (v[None, :] / (2 * mag * m_dst) - 0.5 / np.conj(v)[None, :])
    return a, b


def _one_run(values: NDArray, run: int | None, name: str) -> NDArray:
    """``values`` of one run (1-D), the run ``run`` of a ``(runs, nf)`` array."""
    arr = np.asarray(values)
    if arr.ndim == 1:
        return arr
    if run is None:
        raise FourierIdentificationError(
            f"{name} has a runs axis {arr.shape}; pass run= to choose the run"
        )
    return arr[run]


def _row_jacobians(
    own: dict[str, NDArray],
    other: dict[str, NDArray],
    h: NDArray[np.complex128],
    f: NDArray[np.complex128],
    src: NDArray[np.bool_],
    dst: NDArray[np.bool_],
    omega: NDArray[np.float64],
    interpolation: Interpolation,
) -> tuple[NDArray, NDArray, NDArray]:
    """``r_a`` and the two parts of ``r_b`` (module notes) of the rows at ``dst``.

    ``own`` holds the ``dst`` rows (``u, e, x`` over ``F``), ``other`` the ``src`` rows; the
    returned ``ra`` (nd,) multiplies ``nu`` at the own bin, ``rb_a``, ``rb_b`` (nd, nf) the
    ``nu`` and ``conj(nu)`` of every bin (zero outside ``src``).
    """
    hpe, hpx = own["Hpe"], own["Hpx"]
    coef = {"u": np.ones_like(hpe), "e": -hpe, "x": hpx}  # r = du - Hpe de + Hpx dx
    gain = {"u": np.ones_like(h), "e": -h, "x": h}  # (dU, dE, dX) = nu (1, -Hc, Hc)
    ra = sum(coef[s] * gain[s][dst] for s in "uex") / f[dst]
    nd, nf = int(dst.sum()), omega.size
    rb_a = np.zeros((nd, nf), dtype=complex)
    rb_b = np.zeros((nd, nf), dtype=complex)
    for s in "uex":
        a, b = interpolation_jacobian(omega[src], other[s], omega[dst], interpolation)
        dv = gain[s][src] / f[src]  # delta v_i = nu_i dv_i
        rb_a[:, src] += coef[s][:, None] * a * dv[None, :]
        rb_b[:, src] += coef[s][:, None] * b * np.conj(dv)[None, :]
    return ra, rb_a, rb_b


def fc_frf_covariance(
    coefficients: FourierCoefficients,
    Hpe: ArrayLike,
    Hpx: ArrayLike,
    *,
    interpolation: Interpolation = DEFAULT_INTERPOLATION,
    Kc: float = KC_DEFAULT,
    hc: ArrayLike | None = None,
    run: int | None = None,
) -> NDArray[np.float64]:
    r"""Joint covariance of the FC estimate (Eqs. 2, 3) from the remnant in its coefficients.

    See the module notes for the noise model and the propagation.

    Parameters
    ----------
    coefficients : FourierCoefficients
        The coefficients the estimate was solved from
        (:func:`identification.fourier.fourier_coefficients`); their ``u_neighbour_power`` is
        the remnant power :math:`S^2_{U_N}` of Eq. (10).
    Hpe, Hpx : array_like of complex, shape (nf,) or (runs, nf)
        The estimates on ``coefficients.frequencies.omega`` [control unit / rad].
    interpolation : str
        The interpolation the estimate used.
    Kc : float
        Gain of ``Hc = Kc / s^2`` [rad/s^2 per control unit].
    hc : array_like of complex, optional
        The controlled element's FRF at the input frequencies for another plant.
    run : int, optional
        The run, where the coefficients have a runs axis.

    Returns
    -------
    ndarray, shape (4 nf, 4 nf)
        Real covariance of ``[Re Hpe, Im Hpe, Re Hpx, Im Hpx]`` (blocks of ``nf``, ascending
        ``omega``) [(control unit / rad)^2]; rows and columns of a singular frequency (NaN
        estimate) are NaN.
    """
    check_interpolation(interpolation)
    c = coefficients
    fr = c.frequencies
    omega, is_t = fr.omega, fr.is_target
    nf = omega.size
    hpe = np.asarray(_one_run(np.asarray(Hpe, dtype=complex), run, "Hpe"))
    hpx = np.asarray(_one_run(np.asarray(Hpx, dtype=complex), run, "Hpx"))
    if hpe.shape != (nf,) or hpx.shape != (nf,):
        raise FourierIdentificationError(
            f"Hpe and Hpx must hold one value per input frequency ({nf}); got {hpe.shape}, "
            f"{hpx.shape}"
        )
    h = hc_frf(omega, Kc) if hc is None else np.asarray(hc, dtype=complex)
    if h.shape != (nf,):
        raise FourierIdentificationError(f"hc must have shape ({nf},); got {h.shape}")
    f = np.empty(nf, dtype=complex)
    f[is_t] = _one_run(c.ft, run, "ft")
    f[~is_t] = _one_run(c.fd, run, "fd")
    rows = {s: _one_run(getattr(c, s), run, s) / f for s in "uex"}
    s_un = np.asarray(_one_run(c.u_neighbour_power, run, "u_neighbour_power"), dtype=float)
    d_alpha = {k: np.zeros((nf, nf), dtype=complex) for k in ("pe", "px")}
    d_beta = {k: np.zeros((nf, nf), dtype=complex) for k in ("pe", "px")}
    for dst in (~is_t, is_t):
        src = ~dst
        own = {s: rows[s][dst] for s in "uex"} | {"Hpe": hpe[dst], "Hpx": hpx[dst]}
        other = {s: rows[s][src] for s in "uex"}
        tilde = {
            s: interpolate_coefficients(omega[src], other[s], omega[dst], interpolation)
            for s in "uex"
        }
        ra, rb_a, rb_b = _row_jacobians(own, other, h, f, src, dst, omega, interpolation)
        det = tilde["e"] * own["x"] - own["e"] * tilde["x"]
        idx = np.flatnonzero(dst)
        for key, ga, gb in (("pe", -tilde["x"], own["x"]), ("px", -tilde["e"], own["e"])):
            # delta H = (ga r_a + gb r_b) / det, r_a at the own bin only
            d_alpha[key][idx] = (gb / det)[:, None] * rb_a
            d_alpha[key][idx, idx] += ga * ra / det
            d_beta[key][idx] = (gb / det)[:, None] * rb_b
    # Real Jacobian: d/dRe nu = alpha + beta, d/dIm nu = j (alpha - beta).
    blocks = []
    for key in ("pe", "px"):
        d_re = d_alpha[key] + d_beta[key]
        d_im = 1j * (d_alpha[key] - d_beta[key])
        blocks += [np.hstack([d_re.real, d_im.real]), np.hstack([d_re.imag, d_im.imag])]
    g = np.vstack(blocks)  # (4 nf, 2 nf)
    var = np.concatenate([s_un, s_un]) / 2.0  # E(Re nu)^2 = E(Im nu)^2 = S_UN^2 / 2
    cov = (g * var[None, :]) @ g.T
    bad = np.tile(np.isnan(hpe) | np.isnan(hpx), 4)
    cov[bad, :] = np.nan
    cov[:, bad] = np.nan
    return cov


def fc_estimate_covariance(
    estimate: FrequencyResponseEstimate,
    episode: Episode,
    *,
    hc: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """:func:`fc_frf_covariance` of an :func:`~identification.fourier.fc_identify` estimate.

    The Fourier coefficients are computed again from ``episode`` with the estimate's bins,
    neighbours and interpolation (its ``settings``), and the equations solved again; the
    result must equal the estimate, so that the covariance is the estimate's.

    Parameters
    ----------
    estimate : FrequencyResponseEstimate
        ``method="fc"``, one run (e.g. the averaged runs).
    episode : Episode
        The window the estimate was identified from (averaged where it was averaged).
    hc : array_like of complex, optional
        The controlled element's FRF at the estimate's frequencies for a plant other than
        ``settings["Kc"] / s^2``.

    Returns
    -------
    ndarray, shape (4 nf, 4 nf)
        As :func:`fc_frf_covariance`.

    Raises
    ------
    FourierIdentificationError
        Not an FC estimate of one run, or ``episode`` not the data it was identified from.
    """
    from identification.fourier import _fourier_coefficients, _frequency_response
    from identification.input_lines import input_frequencies

    st = estimate.settings
    if estimate.method != "fc" or "target_k" not in st:
        raise FourierIdentificationError(
            f"estimate must be an FC estimate (fc_identify); got method {estimate.method!r}"
        )
    if estimate.n_runs is not None or episode.u.ndim != 1:
        raise FourierIdentificationError(
            "fc_estimate_covariance takes an estimate of one run and its one-run episode "
            f"(average the runs first); got episode signals of shape {episode.u.shape}"
        )
    freqs = input_frequencies(
        episode.ft,
        episode.fd,
        episode.dt,
        target_k=np.asarray(st["target_k"], dtype=np.int64),
        disturbance_k=np.asarray(st["disturbance_k"], dtype=np.int64),
    )
    coefs = _fourier_coefficients(
        {s: getattr(episode, s) for s in ("ft", "fd", "e", "u", "x")},
        freqs,
        int(st["neighbours"]),
        "auto",
    )
    hpe, hpx, _ = _frequency_response(coefs, st["interpolation"])
    same = np.array_equal(hpe, estimate.Hpe, equal_nan=True) and np.array_equal(
        hpx, estimate.Hpx, equal_nan=True
    )
    if not same:
        raise FourierIdentificationError(
            "episode is not the data the estimate was identified from: its Fourier "
            "coefficients give another Hpe, Hpx (pass the window the estimate saw, averaged "
            "where it was averaged)"
        )
    return fc_frf_covariance(
        coefs, hpe, hpx, interpolation=st["interpolation"], Kc=float(st["Kc"]), hc=hc
    )
