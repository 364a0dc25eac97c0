"""The multichannel pilot model (Fig. 5, Table 1): parameters and frequency responses.

.. math::

    H_{pe}(j\\omega) &= K_v (1 + \\tau_{vl} j\\omega) e^{-j\\omega\\tau_v} H_{nm}(j\\omega) \\\\
    H_{px}(j\\omega) &= (j\\omega)^2 H_v(j\\omega) K_m e^{-j\\omega\\tau_m} H_{nm}(j\\omega) \\\\
    H_v(j\\omega) &= \\frac{1 + \\tau_{v1} j\\omega}{1 + \\tau_{v2} j\\omega}
        \\quad \\text{Eq. (19)} \\\\
    H_{nm}(j\\omega) &= \\frac{\\omega_{nm}^2}
        {\\omega_{nm}^2 + 2\\zeta_{nm}\\omega_{nm} j\\omega + (j\\omega)^2} \\quad \\text{Eq. (20)}

:func:`pilot_model_frf` is the one implementation of these responses, vectorised over
parameter sets; :meth:`PilotModelParameters.Hpe`, :meth:`~PilotModelParameters.Hpx` and the fit
(:mod:`identification.fit`) call it. The controlled element of the seed paper is
``Hc(s) = Kc / s^2`` with ``Kc = 4`` (Sec. V.A). These are the continuous-time (analytic)
responses; the discrete-time pilot that flies the environment lives in
:mod:`agents.pilot_model` and uses the same :class:`PilotModelParameters`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.errors import InputError

__all__ = [
    "FIT_PARAMETER_NAMES",
    "KC_DEFAULT",
    "PilotModelParameters",
    "hc_frf",
    "neuromuscular_frf",
    "pilot_model_frf",
    "vestibular_frf",
]

#: Gain of the controlled element ``Hc = Kc / s^2`` of the seed paper (Sec. V.A).
KC_DEFAULT = 4.0

#: The seven parameters estimated in Sec. V.B.4 (the vestibular time constants are held).
FIT_PARAMETER_NAMES: tuple[str, ...] = (
    "Kv",
    "tau_vl",
    "tau_v",
    "Km",
    "tau_m",
    "zeta_nm",
    "omega_nm",
)


def hc_frf(omega: ArrayLike, Kc: float = KC_DEFAULT) -> NDArray[np.complex128]:
    """Frequency response of the controlled element ``Kc / (j omega)^2`` [rad per unit input].

    Parameters
    ----------
    omega : array_like
        Frequencies [rad/s], non-zero.
    Kc : float
        Gain of the double integrator [rad/s^2 per unit input].
    """
    jw = 1j * np.asarray(omega, dtype=float)
    return Kc / jw**2


#: Controlled elements the identification knows by name (:func:`plant_frf`).
PLANTS = ("double-integrator", "integrator", "integrator-lag")


def plant_frf(
    omega: ArrayLike, plant: str = "double-integrator", Kc: float = KC_DEFAULT, a: float = 0.0
) -> NDArray[np.complex128]:
    """Frequency response of a controlled element by name [rad per unit input].

    ``"double-integrator"``: ``Kc / s^2`` (the paper's, Sec. V.A); ``"integrator"``:
    ``Kc / s``; ``"integrator-lag"``: ``Kc / (s (s + a))``. The same plants as
    :mod:`mlid_env.plant` flies; here for the toolkit, which must not import the env.

    Parameters
    ----------
    omega : array_like
        Frequencies [rad/s], non-zero.
    plant : str
        One of :data:`PLANTS`.
    Kc : float
        Gain.
    a : float
        Pole of ``"integrator-lag"`` [rad/s].
    """
    jw = 1j * np.asarray(omega, dtype=float)
    if plant == "double-integrator":
        return Kc / jw**2
    if plant == "integrator":
        return Kc / jw
    if plant == "integrator-lag":
        return Kc / (jw * (jw + a))
    raise ValueError(f"plant must be one of {list(PLANTS)}; got {plant!r}")


@dataclass(frozen=True)
class PilotModelParameters:
    """Parameters of the multichannel pilot model; defaults are Table 1 of the seed paper.

    Attributes
    ----------
    Kv : float
        Visual perception gain [-] (per unit of control per rad of error).
    tau_vl : float
        Visual lead time constant [s].
    tau_v : float
        Visual perception time delay [s].
    Km : float
        Motion perception gain [-].
    tau_m : float
        Motion perception time delay [s].
    zeta_nm : float
        Neuromuscular damping ratio [-].
    omega_nm : float
        Neuromuscular natural frequency [rad/s].
    tau_v1 : float
        Vestibular (semicircular canal) lead time constant [s], Eq. (19).
    tau_v2 : float
        Vestibular lag time constant [s], Eq. (19).
    """

    Kv: float = 0.17
    tau_vl: float = 2.93
    tau_v: float = 0.32
    Km: float = 1.59
    tau_m: float = 0.29
    zeta_nm: float = 0.30
    omega_nm: float = 12.0
    tau_v1: float = 0.10
    tau_v2: float = 6.00

    UNITS: ClassVar[dict[str, str]] = {
        "Kv": "-",
        "tau_vl": "s",
        "tau_v": "s",
        "Km": "-",
        "tau_m": "s",
        "zeta_nm": "-",
        "omega_nm": "rad/s",
        "tau_v1": "s",
        "tau_v2": "s",
    }

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise TypeError(f"pilot-model parameter {f.name} must be a number; got {value!r}")
            if not np.isfinite(value):
                raise InputError(f"pilot-model parameter {f.name} must be finite; got {value}")
            object.__setattr__(self, f.name, float(value))
        for name in ("tau_vl", "tau_v", "tau_m", "tau_v1"):
            if getattr(self, name) < 0:
                raise InputError(f"{name} must be >= 0 s; got {getattr(self, name)}")
        for name in ("omega_nm", "tau_v2", "zeta_nm"):
            if getattr(self, name) <= 0:
                raise InputError(f"{name} must be > 0; got {getattr(self, name)}")

    # ------------------------------------------------------------------ vectors
    def fit_vector(self) -> NDArray[np.float64]:
        """The seven fitted parameters in :data:`FIT_PARAMETER_NAMES` order."""
        return np.array([getattr(self, n) for n in FIT_PARAMETER_NAMES])

    def with_fit_vector(self, theta: ArrayLike) -> PilotModelParameters:
        """A copy with the seven fitted parameters replaced by ``theta``.

        Parameters
        ----------
        theta : array_like, shape (7,)
            New values in :data:`FIT_PARAMETER_NAMES` order (units in :attr:`UNITS`); the
            vestibular time constants are kept.
        """
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (len(FIT_PARAMETER_NAMES),):
            raise InputError(
                f"expected {len(FIT_PARAMETER_NAMES)} parameters {FIT_PARAMETER_NAMES}; "
                f"got shape {theta.shape}"
            )
        return dataclasses.replace(
            self, **dict(zip(FIT_PARAMETER_NAMES, theta.tolist(), strict=True))
        )

    def to_dict(self) -> dict[str, float]:
        """All nine parameters as a plain dict."""
        return dataclasses.asdict(self)

    # ------------------------------------------------------------ responses
    def Hv(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """Semicircular-canal dynamics at ``omega``; see :func:`vestibular_frf`, Eq. (19).

        Parameters
        ----------
        omega : array_like
            Frequencies [rad/s].
        """
        return vestibular_frf(omega, self.tau_v1, self.tau_v2)

    def Hnm(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """Neuromuscular dynamics at ``omega``; see :func:`neuromuscular_frf`, Eq. (20).

        Parameters
        ----------
        omega : array_like
            Frequencies [rad/s].
        """
        return neuromuscular_frf(omega, self.zeta_nm, self.omega_nm)

    def Hpe(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """Error response ``Hpe`` (visual path and ``Hnm``); see :func:`pilot_model_frf`.

        Parameters
        ----------
        omega : array_like
            Frequencies [rad/s].

        Returns
        -------
        ndarray of complex, shape of ``omega``
            [control unit / rad].
        """
        return pilot_model_frf(self.fit_vector(), omega, self.tau_v1, self.tau_v2)[0]

    def Hpx(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """State response ``Hpx``, on the roll angle ``x``, at ``omega`` [rad/s] (``j omega``
        times the vestibular path and ``Hnm``; :func:`pilot_model_frf`); an array of the
        shape of ``omega`` [control unit / rad].

        Parameters
        ----------
        omega : array_like
            Frequencies [rad/s].
        """
        return pilot_model_frf(self.fit_vector(), omega, self.tau_v1, self.tau_v2)[1]

    def closed_loop(self, omega: ArrayLike, Kc: float = KC_DEFAULT) -> dict[str, NDArray]:
        """Analytic continuous closed-loop responses of Fig. 1 at ``omega`` [rad/s].

        Parameters
        ----------
        omega : array_like
            Frequencies [rad/s], non-zero.
        Kc : float
            Gain of the controlled element ``Kc / s^2`` [rad/s^2 per unit input].

        Returns
        -------
        dict of str to ndarray of complex
            A dict with the responses of ``e``, ``u`` and ``x`` to ``ft`` and to ``fd``
        (keys ``"e_ft"``, ``"u_ft"``, ``"x_ft"``, ``"e_fd"``, ``"u_fd"``, ``"x_fd"``) and to the
        remnant ``n`` (``"u_n"``, ``"x_n"``, ``"e_n"``). The loop is ``x = Hc (u + fd)``,
        ``e = ft - x``, ``u = Hpe e - Hpx x + n``; denominator ``1 + Hc (Hpe + Hpx)``.
        """
        hc = hc_frf(omega, Kc)
        hpe, hpx = pilot_model_frf(self.fit_vector(), omega, self.tau_v1, self.tau_v2)
        den = 1 + hc * (hpe + hpx)
        x_ft = hc * hpe / den
        x_fd = hc / den
        x_n = hc / den
        return {
            "x_ft": x_ft,
            "e_ft": 1 - x_ft,
            "u_ft": hpe / den,
            "x_fd": x_fd,
            "e_fd": -x_fd,
            "u_fd": -(hpe + hpx) * hc / den,
            "x_n": x_n,
            "e_n": -x_n,
            "u_n": 1 / den,
        }


# ================================================================ the model's one FRF formula
def vestibular_frf(
    omega: ArrayLike, tau_v1: ArrayLike, tau_v2: ArrayLike
) -> NDArray[np.complex128]:
    """Semicircular-canal dynamics ``Hv = (1 + tau_v1 j omega) / (1 + tau_v2 j omega)``, Eq. (19).

    Parameters
    ----------
    omega : array_like
        Frequencies [rad/s].
    tau_v1, tau_v2 : float or array_like
        Lead and lag time constants [s] (broadcast against ``omega``).

    Returns
    -------
    ndarray of complex
        ``Hv`` [-], the broadcast shape of the arguments.
    """
    jw = 1j * np.asarray(omega, dtype=float)
    return (1 + tau_v1 * jw) / (1 + tau_v2 * jw)


def neuromuscular_frf(
    omega: ArrayLike, zeta_nm: ArrayLike, omega_nm: ArrayLike
) -> NDArray[np.complex128]:
    """Neuromuscular dynamics ``omega_nm^2 / (omega_nm^2 + 2 zeta omega_nm s + s^2)``, Eq. (20).

    Parameters
    ----------
    omega : array_like
        Frequencies [rad/s].
    zeta_nm : float or array_like
        Damping ratio [-] (broadcast against ``omega``).
    omega_nm : float or array_like
        Natural frequency [rad/s] (broadcast against ``omega``).

    Returns
    -------
    ndarray of complex
        ``Hnm`` [-], the broadcast shape of the arguments.
    """
    jw = 1j * np.asarray(omega, dtype=float)
    wn = omega_nm
    return wn**2 / (wn**2 + 2 * zeta_nm * wn * jw + jw**2)


def pilot_model_frf(
    theta: ArrayLike,
    omega: ArrayLike,
    tau_v1: float = PilotModelParameters.tau_v1,
    tau_v2: float = PilotModelParameters.tau_v2,
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    r"""``Hpe`` and ``Hpx`` of the multichannel pilot model (Fig. 5) for parameter sets ``theta``.

    The one implementation of the model's responses (the methods of
    :class:`PilotModelParameters` and the fit call it):

    .. math::

        H_{pe}(j\omega) &= K_v (1 + \tau_{vl} j\omega)\, e^{-j\omega\tau_v}\, H_{nm}(j\omega), \\
        H_{px}(j\omega) &= K_m (j\omega)^2 H_v(j\omega)\, e^{-j\omega\tau_m}\, H_{nm}(j\omega),

    the visual path on the error, and ``j omega`` times the vestibular path
    ``Km s Hv e^{-s tau_m} Hnm`` on the roll rate (``Hpx`` acts on the roll angle ``x``), with
    ``Hv`` of Eq. (19) and ``Hnm`` of Eq. (20).

    Parameters
    ----------
    theta : array_like, shape (..., 7)
        Parameter sets in :data:`FIT_PARAMETER_NAMES` order, ``(Kv [-], tau_vl [s],
        tau_v [s], Km [-], tau_m [s], zeta_nm [-], omega_nm [rad/s])``.
    omega : array_like
        Frequencies [rad/s], any shape.
    tau_v1, tau_v2 : float
        Vestibular lead and lag time constants [s] of Eq. (19); default Table 1's (held in the
        fit, Sec. V.B.4).

    Returns
    -------
    Hpe, Hpx : ndarray of complex, shape ``theta.shape[:-1] + omega.shape``
        [control unit / rad].
    """
    th = np.asarray(theta, dtype=float)
    om = np.asarray(omega, dtype=float)
    if th.ndim == 0 or th.shape[-1] != len(FIT_PARAMETER_NAMES):
        raise InputError(
            f"theta must have shape (..., {len(FIT_PARAMETER_NAMES)}) with the parameters "
            f"{FIT_PARAMETER_NAMES}; got shape {th.shape}"
        )
    # each parameter as shape (..., 1, ..., 1): broadcast against omega
    Kv, tvl, tv, Km, tm, z, wn = (
        th[..., i].reshape(th.shape[:-1] + (1,) * om.ndim) for i in range(th.shape[-1])
    )
    jw = 1j * om
    hnm = neuromuscular_frf(om, z, wn)
    # The product order of each line is the one the study's Table 3 was computed with:
    # reordering changes the last bits of every fit.
    hpe = Kv * (1 + tvl * jw) * np.exp(-jw * tv) * hnm
    hpx = Km * jw**2 * vestibular_frf(om, tau_v1, tau_v2) * np.exp(-jw * tm) * hnm
    return hpe, hpx
