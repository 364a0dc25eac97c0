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
Eq. (10) (so that :math:`E|N_k|^2 = S^2_N` of Eq. 10). The noise is circular and
independent over bins (DFT of a stationary noise over an integer number of periods).

A remnant that is not periodic in the window breaks ``dX = Hc dU``: the DFT of ``x``, a
double integral, then holds a transient that leaks over all bins (on the simulated loop,
``E|X|^2`` at the non-excited bins is 11-25 times ``|Hc|^2 E|U|^2`` at 10-16 rad/s). The
second noise model, :func:`neighbour_noise_covariance`, measures the joint spectrum of
``(U, X)`` at the same neighbouring bins instead of assuming ``(1, Hc)``; it equals the
loop's where there is no leakage (periodic remnant).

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
in ``1 / r`` (the heavy tail of ``1 / (Fd + N1)``) are not in ``C``.

How close it is
---------------
Against the sample covariance of Monte Carlo estimates (``tests/identification/
test_fc_covariance*.py``): with a periodic remnant (300 runs, the assumptions met) the
predicted variances are 0.87-1.33 of the sample's where ``r1 >= 10`` (median 1.05) and the
correlations (``Hpe``-``Hpx`` -0.2 to -0.98, neighbouring disturbance/target frequencies
0.94-1.00) agree to the sampling error, for both noise models. On the simulated loop
(100 cells of 10 averaged runs, median prediction over cells / sample variance): 2-9 rad/s
loop 0.85, neighbours 0.99; 10-17 rad/s loop 0.45, neighbours 0.72 (0.94 on another seed);
element by element 0.3-1.9. What remains is the leakage's correlation over frequency,
which neither model holds. Below 2 rad/s single runs have ``r1 < 1`` and the first-order
model does not describe their heavy-tailed spread.

References
----------
Seed paper, Sec. III, Eqs. (1)-(3), (5), (7), (10).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Literal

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
    from identification.input_lines import InputFrequencies

__all__ = [
    "fc_estimate_covariance",
    "fc_frf_covariance",
    "interpolation_jacobian",
    "neighbour_noise_covariance",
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
    f: NDArray[np.complex128],
    src: NDArray[np.bool_],
    dst: NDArray[np.bool_],
    omega: NDArray[np.float64],
    interpolation: Interpolation,
) -> tuple[NDArray, NDArray, NDArray]:
    """The residuals ``r_a``, ``r_b`` (module notes) of the rows at ``dst`` per unit noise.

    The noise of a bin is ``(dU, dX)`` (and ``dE = -dX``). ``own`` holds the ``dst`` rows
    (``u, e, x`` over ``F``) and their estimates, ``other`` the ``src`` rows. Returns
    ``ra`` (nd, 2): ``r_a`` per ``dU``, ``dX`` of the own bin; ``rb_a``, ``rb_b``
    (2, nd, nf): ``r_b`` per ``dU``, ``dX`` and per their conjugates at every bin (zero
    outside ``src``).
    """
    hpe, hpx = own["Hpe"], own["Hpx"]
    coef = {"u": np.ones_like(hpe), "e": -hpe, "x": hpx}  # r = du - Hpe de + Hpx dx
    ra = np.stack([1.0 / f[dst], (hpe + hpx) / f[dst]], axis=-1)
    nd, nf = int(dst.sum()), omega.size
    rb_a = np.zeros((2, nd, nf), dtype=complex)
    rb_b = np.zeros((2, nd, nf), dtype=complex)
    for s, comp, sign in (("u", 0, 1.0), ("e", 1, -1.0), ("x", 1, 1.0)):
        a, b = interpolation_jacobian(omega[src], other[s], omega[dst], interpolation)
        # delta v_i = sign d(comp)_i / F_i: dU for u, -dX for e, dX for x.
        rb_a[comp][:, src] += sign * coef[s][:, None] * a / f[src][None, :]
        rb_b[comp][:, src] += sign * coef[s][:, None] * b / np.conj(f[src])[None, :]
    return ra, rb_a, rb_b


def _loop_noise(s_un: NDArray[np.float64], h: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """``E[z z^H]`` of ``z = (dU, dX) = nu (1, Hc)`` with ``E|nu|^2 = S_UN^2``, (nf, 2, 2)."""
    g = np.stack([np.ones_like(h), h], axis=-1)
    return s_un[:, None, None] * g[:, :, None] * np.conj(g)[:, None, :]


def _real_noise(sigma: NDArray[np.complex128]) -> NDArray[np.float64]:
    """Covariance of ``[Re dU, Re dX, Im dU, Im dX]`` of all bins (blocks of nf) from
    circular ``E[z z^H] = sigma`` (nf, 2, 2): ``[[Re S, -Im S], [Im S, Re S]] / 2``."""
    nf = sigma.shape[0]
    q = np.zeros((4 * nf, 4 * nf))
    idx = np.arange(nf)
    for a in range(2):
        for b in range(2):
            re, im = sigma[:, a, b].real / 2, sigma[:, a, b].imag / 2
            q[a * nf + idx, b * nf + idx] = re
            q[(2 + a) * nf + idx, (2 + b) * nf + idx] = re
            q[a * nf + idx, (2 + b) * nf + idx] = -im
            q[(2 + a) * nf + idx, b * nf + idx] = im
    return q


def fc_frf_covariance(
    coefficients: FourierCoefficients,
    Hpe: ArrayLike,
    Hpx: ArrayLike,
    *,
    interpolation: Interpolation = DEFAULT_INTERPOLATION,
    Kc: float = KC_DEFAULT,
    hc: ArrayLike | None = None,
    noise_covariance: ArrayLike | None = None,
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
    noise_covariance : array_like of complex, shape (nf, 2, 2), optional
        ``E[z z^H]`` of the noise ``z = (dU, dX)`` of every input bin (``dE = -dX``), e.g.
        :func:`neighbour_noise_covariance` of the run; by default the loop's
        ``S_UN^2 (1, Hc) (1, Hc)^H`` (module notes).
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
    if noise_covariance is None:
        s_un = np.asarray(_one_run(c.u_neighbour_power, run, "u_neighbour_power"), dtype=float)
        sigma = _loop_noise(s_un, h)
    else:
        sigma = np.asarray(noise_covariance, dtype=complex)
        if sigma.shape != (nf, 2, 2):
            raise FourierIdentificationError(
                f"noise_covariance must have shape ({nf}, 2, 2); got {sigma.shape}"
            )
    f = np.empty(nf, dtype=complex)
    f[is_t] = _one_run(c.ft, run, "ft")
    f[~is_t] = _one_run(c.fd, run, "fd")
    rows = {s: _one_run(getattr(c, s), run, s) / f for s in "uex"}
    # d H / d z and d H / d conj(z), z = (dU, dX) of every bin: (2 estimates, 2 parts, nf, nf)
    alpha = np.zeros((2, 2, nf, nf), dtype=complex)
    beta = np.zeros((2, 2, nf, nf), dtype=complex)
    for dst in (~is_t, is_t):
        src = ~dst
        own = {s: rows[s][dst] for s in "uex"} | {"Hpe": hpe[dst], "Hpx": hpx[dst]}
        other = {s: rows[s][src] for s in "uex"}
        tilde = {
            s: interpolate_coefficients(omega[src], other[s], omega[dst], interpolation)
            for s in "uex"
        }
        ra, rb_a, rb_b = _row_jacobians(own, other, f, src, dst, omega, interpolation)
        det = tilde["e"] * own["x"] - own["e"] * tilde["x"]
        idx = np.flatnonzero(dst)
        for i, (ga, gb) in enumerate(((-tilde["x"], own["x"]), (-tilde["e"], own["e"]))):
            # delta H = (ga r_a + gb r_b) / det, r_a at the own bin only
            for comp in range(2):
                alpha[i, comp, idx] = (gb / det)[:, None] * rb_a[comp]
                alpha[i, comp, idx, idx] += ga * ra[:, comp] / det
                beta[i, comp, idx] = (gb / det)[:, None] * rb_b[comp]
    # Real Jacobian: d/dRe z = alpha + beta, d/dIm z = j (alpha - beta); columns
    # [Re dU, Re dX, Im dU, Im dX] (blocks of nf), rows [Re Hpe, Im Hpe, Re Hpx, Im Hpx].
    d_re = np.concatenate([alpha[:, 0] + beta[:, 0], alpha[:, 1] + beta[:, 1]], axis=-1)
    d_im = 1j * np.concatenate([alpha[:, 0] - beta[:, 0], alpha[:, 1] - beta[:, 1]], axis=-1)
    d = np.concatenate([d_re, d_im], axis=-1)  # (2, nf, 4 nf)
    g = np.concatenate([d[0].real, d[0].imag, d[1].real, d[1].imag])  # (4 nf, 4 nf)
    cov = g @ _real_noise(sigma) @ g.T
    bad = np.tile(np.isnan(hpe) | np.isnan(hpx), 4)
    cov[bad, :] = np.nan
    cov[:, bad] = np.nan
    return cov


def neighbour_noise_covariance(
    u: ArrayLike,
    x: ArrayLike,
    frequencies: InputFrequencies,
    neighbours: int = 2,
    *,
    Kc: float = KC_DEFAULT,
    plant: Callable[[NDArray[np.float64]], NDArray[np.complex128]] | None = None,
) -> NDArray[np.complex128]:
    """``E[z z^H]`` of ``z = (U, X)`` at the non-excited bins next to every input bin.

    The remnant's joint spectrum of ``u`` and ``x`` measured where nothing else is: the
    mean of ``z_b z_b^H`` over the ``neighbours`` nearest non-excited bins ``b`` on each
    side (those of Eq. 10), with ``z_b = (U_b, X_b Hc(omega_k) / Hc(omega_b))``: ``x``
    carried to the input frequency ``omega_k`` through the plant (the neighbours of the
    densely excited low frequencies lie up to a factor 2 away in frequency, where ``Hc``
    differs by up to 4). Unlike the loop's ``(1, Hc)`` it holds what of the remnant in ``x``
    is not ``Hc`` times that in ``u``: the leakage of a remnant that is not periodic in the
    window (module notes).

    Parameters
    ----------
    u, x : array_like, shape (samples,)
        One run's control signal and state over the window.
    frequencies : InputFrequencies
        The input bins.
    neighbours : int
        Non-excited bins on each side.
    Kc : float
        Gain of ``Hc = Kc / s^2``.
    plant : callable, optional
        ``plant(omega) -> Hc(j omega)`` for another controlled element.

    Returns
    -------
    ndarray of complex, shape (nf, 2, 2)
        [control unit^2, control unit rad; rad^2], DFT-sum scaling like ``|U|^2``.
    """
    from identification.fourier import _neighbour_bins, dft_coefficients

    uu, xx = np.asarray(u, dtype=float), np.asarray(x, dtype=float)
    if uu.ndim != 1 or uu.shape != xx.shape or uu.size != frequencies.n_samples:
        raise FourierIdentificationError(
            f"u and x must be one run of {frequencies.n_samples} samples; got shapes "
            f"{uu.shape}, {xx.shape}"
        )
    bins = _neighbour_bins(frequencies.k, uu.size, int(neighbours))
    union = np.unique(np.concatenate(bins))
    hc_of = (lambda w: hc_frf(w, Kc)) if plant is None else plant
    w0 = frequencies.omega0
    z = np.stack([dft_coefficients(uu, union), dft_coefficients(xx, union)])  # (2, nb)
    z[1] /= np.asarray(hc_of(union * w0), dtype=complex)
    hc_k = np.asarray(hc_of(frequencies.omega), dtype=complex)
    out = np.empty((frequencies.k.size, 2, 2), dtype=complex)
    for i, b in enumerate(bins):
        zb = z[:, np.searchsorted(union, b)] * np.array([1.0, hc_k[i]])[:, None]
        out[i] = zb @ zb.conj().T / b.size
    return out


def fc_estimate_covariance(
    estimate: FrequencyResponseEstimate,
    episode: Episode,
    *,
    plant: Callable[[NDArray[np.float64]], NDArray[np.complex128]] | None = None,
    noise: Literal["loop", "neighbours"] = "loop",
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
    plant : callable, optional
        ``plant(omega) -> Hc(j omega)`` for a controlled element other than
        ``settings["Kc"] / s^2`` (the ``plant`` of ``fc_identify``).
    noise : {"loop", "neighbours"}
        The noise of the coefficients: the loop's ``S_UN^2 (1, Hc) (1, Hc)^H`` (Eq. 10's
        remnant power) or the joint spectrum of ``u`` and ``x`` at the neighbouring bins
        (:func:`neighbour_noise_covariance`).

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

    if noise not in ("loop", "neighbours"):
        raise FourierIdentificationError(f"noise must be 'loop' or 'neighbours'; got {noise!r}")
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
    sigma = None
    kc = float(st["Kc"])
    if noise == "neighbours":
        sigma = neighbour_noise_covariance(
            episode.u, episode.x, freqs, int(st["neighbours"]), Kc=kc, plant=plant
        )
    return fc_frf_covariance(
        coefs,
        hpe,
        hpx,
        interpolation=st["interpolation"],
        Kc=kc,
        hc=None if plant is None else plant(freqs.omega),
        noise_covariance=sigma,
    )
