"""One pilot identified by :func:`~mlid.compare.compare_pilots`: the result object and its rows.

:class:`PilotIdentification` holds every estimate of one pilot (FC, ARX, the fitted pilot
model), its crossovers, the ``Hpx`` significance test and the FC/ARX agreement, and turns
them into one flat table row (:meth:`~PilotIdentification.row`) or strict JSON
(:meth:`~PilotIdentification.to_json_dict`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.fit import FitSettings, PilotModelFit
from identification.frf import FrequencyResponseEstimate
from identification.jsonio import to_jsonable
from identification.metrics import Crossover
from identification.orders import ArxOrders
from identification.pilot_model import FIT_PARAMETER_NAMES, KC_DEFAULT

__all__ = [
    "AGREEMENT_Z",
    "RESPONSES",
    "SIGNIFICANCE_Z",
    "SOURCES",
    "PilotIdentification",
    "parameters_at_bounds",
]

#: Half-width of the FC/ARX agreement band in combined standard deviations (step 6).
AGREEMENT_Z = 2.0
#: ``|Hpx| / sigma_|Hpx|`` above which an input frequency counts as evidence of ``Hpx != 0``.
SIGNIFICANCE_Z = 2.0
#: The two responses of the multiloop pilot (Fig. 5): error and motion channel.
RESPONSES = ("Hpe", "Hpx")
#: Where a crossover comes from: the ARX dense grid, the fitted model, the FC points.
SOURCES = ("arx", "fit", "fc")


def parameters_at_bounds(fit: PilotModelFit) -> dict[str, str]:
    """The fitted parameters that lie on a bound of the fit: name -> ``"lower"``/``"upper"``.

    A parameter counts as on its bound within ``1e-6`` of the bound range.

    Parameters
    ----------
    fit : PilotModelFit
        A pilot-model fit; its bounds are ``fit.settings["bounds"]``, else the
        :class:`~identification.fit.FitSettings` defaults.
    """
    b = fit.settings.get("bounds")
    if b is None:
        s = FitSettings()
        lo, hi = s.lower, s.upper
    else:
        lo = np.array([b[n][0] for n in FIT_PARAMETER_NAMES])
        hi = np.array([b[n][1] for n in FIT_PARAMETER_NAMES])
    tol = 1e-6 * (hi - lo)
    out = {}
    for name, v, a, z, t in zip(FIT_PARAMETER_NAMES, fit.theta, lo, hi, tol, strict=True):
        if v <= a + t:
            out[name] = "lower"
        elif v >= z - t:
            out[name] = "upper"
    return out


@dataclass(frozen=True, eq=False)
class PilotIdentification:
    """One pilot identified by :func:`~mlid.compare.compare_pilots`.

    Attributes
    ----------
    label : str
        Name in tables and legends.
    source : str
        The episode file, or ``"in-memory"``.
    n_runs : int
        Runs recorded (averaged in the time domain before identification).
    rms_e : float
        RMS of the error ``e`` over all runs and samples [rad].
    rms_u : float
        RMS of the control ``u`` over all runs and samples [control unit].
    fc : FrequencyResponseEstimate or None
        FC estimate at the input frequencies (``None`` if it failed).
    arx : FrequencyResponseEstimate or None
        ARX estimate at the input frequencies (FC's), exactly
        ``identify(episode, recipe).arx.estimate``; NaN with flag ``"unstable"`` for an
        unstable model (:attr:`arx_stable`).
    arx_dense : FrequencyResponseEstimate or None
        The same ARX model on a dense grid [rad/s]: the recipe's (``frequencies="dense"``)
        or compare's own (``DENSE_POINTS`` log-spaced up to 0.99 of its Nyquist frequency);
        ``None`` for an unstable model.
    fit : PilotModelFit or None
        Pilot model fitted to :attr:`arx` (parameters with the CRLB std) with the recipe's
        fit settings.
    crossovers : dict
        ``{"arx" | "fit" | "fc": {"Hpe": Crossover, "Hpx": Crossover}}`` of ``H Hc``:
        crossover [rad/s] and phase margin [deg], ``nan`` where there is none.
    extrapolated : dict
        ``{"arx" | "fit": {"Hpe": bool, "Hpx": bool}}``: the crossover lies outside the band
        of the input frequencies.
    hpx_z : dict
        ``{"fc" | "arx": |Hpx| / sigma_|Hpx|}`` at the estimate's frequencies [-], for the
        estimates that exist.
    hpx_nonzero : bool or None
        ``hpx_z > SIGNIFICANCE_Z`` at at least half of the frequencies in every estimate of
        :attr:`hpx_z` (``None`` without one).
    agreement : dict
        ``{"Hpe": fraction, "Hpx": fraction}`` of input frequencies where FC and ARX agree
        within :data:`AGREEMENT_Z` combined standard deviations (``None`` if not computable).
    failures : dict
        Step name (``"average"``, ``"fc"``, ``"arx"``, ``"fit"``, ...) -> the message of the
        project error (:class:`~identification.errors.MlidError`) that stopped it.
    warnings : tuple of str
        Results that exist but should not be trusted, with their reason.
    Kc : float
        Gain of ``Hc = Kc / s^2`` used for the crossovers [rad/s^2 per control unit].
    metadata : dict
        The episode's metadata (pilot, seed, settings, ...), JSON-ready.
    """

    label: str
    source: str
    n_runs: int
    rms_e: float
    rms_u: float
    fc: FrequencyResponseEstimate | None
    arx: FrequencyResponseEstimate | None
    arx_dense: FrequencyResponseEstimate | None
    fit: PilotModelFit | None
    crossovers: dict[str, dict[str, Crossover]]
    extrapolated: dict[str, dict[str, bool]]
    hpx_z: dict[str, NDArray[np.float64]]
    hpx_nonzero: bool | None
    agreement: dict[str, float | None]
    failures: dict[str, str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    Kc: float = KC_DEFAULT
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> str:
        """``"failed"`` (a step could not be done, see :attr:`reason`), ``"warning"`` (see
        :attr:`warnings`) or ``"ok"``."""
        if self.failures:
            return "failed"
        return "warning" if self.warnings else "ok"

    @property
    def reason(self) -> str | None:
        """Why the pilot failed: ``"step: message"`` per failed step; ``None`` if none did."""
        if not self.failures:
            return None
        return "; ".join(f"{k}: {v}" for k, v in self.failures.items())

    @property
    def arx_stable(self) -> bool | None:
        """Whether the ARX model is stable (``False``: flag ``"unstable"``, its estimates are
        NaN and nothing is derived from them); ``None`` without an ARX estimate."""
        if self.arx is None:
            return None
        return not bool(np.any(self.arx.flags.get("unstable", False)))

    @property
    def arx_rate_hz(self) -> float | None:
        """The ARX working rate [Hz] the recipe chose for this pilot (``None`` without ARX)."""
        return None if self.arx is None else to_jsonable(self.arx.settings.get("rate_hz"))

    @property
    def arx_orders(self) -> tuple[int, ...] | None:
        """The ARX orders and delays ``(na, nb_e, nb_x, nk_e, nk_x)`` [samples at
        :attr:`arx_rate_hz`] (``None`` without ARX)."""
        orders = None if self.arx is None else self.arx.settings.get("orders")
        if isinstance(orders, dict):  # an ArxOrders record, by name
            orders = [orders[k] for k in ArxOrders._fields]
        return None if orders is None else tuple(int(v) for v in orders)

    @property
    def vaf_arx(self) -> float | None:
        """VAF of the ARX model's simulated output, Eq. (A3) [%] (``None`` if not finite or
        the model is unstable)."""
        if self.arx is None or not self.arx_stable:
            return None
        return to_jsonable(self.arx.settings.get("vaf_percent"))

    def _crossover_cells(self) -> dict[str, Any]:
        r: dict[str, Any] = {}
        for resp in RESPONSES:
            for src in SOURCES:
                c = self.crossovers.get(src, {}).get(resp)
                r[f"{resp}_crossover_{src}_rad_s"] = None if c is None else c.omega_c
                r[f"{resp}_phase_margin_{src}_deg"] = None if c is None else c.phase_margin_deg
                if src in self.extrapolated:
                    r[f"{resp}_crossover_{src}_extrapolated"] = self.extrapolated[src].get(resp)
        return r

    def row(self) -> dict[str, Any]:
        """One flat row of :meth:`PilotComparison.table` (units in the keys; ``None`` for a
        missing or non-finite value)."""
        fit = self.fit
        r: dict[str, Any] = {
            "pilot": self.label,
            "source": self.source,
            "runs": self.n_runs,
            "rms_e_rad": self.rms_e,
            "rms_u": self.rms_u,
            "arx_stable": self.arx_stable,
            "arx_rate_hz": self.arx_rate_hz,
            "arx_orders": None if self.arx_orders is None else list(self.arx_orders),
            "vaf_arx_percent": self.vaf_arx,
            "vaf_fit_Hpe_percent": None if fit is None else fit.vaf_Hpe,
            "vaf_fit_Hpx_percent": None if fit is None else fit.vaf_Hpx,
        }
        for name in FIT_PARAMETER_NAMES:
            r[name] = None if fit is None else getattr(fit.parameters, name)
            r[f"{name}_std"] = None if fit is None else fit.crlb_std[name]
        r.update(self._crossover_cells())
        r["Hpx_nonzero"] = self.hpx_nonzero
        for src in ("fc", "arx"):
            z = self.hpx_z.get(src)
            r[f"Hpx_significant_fraction_{src}"] = (
                None if z is None else float(np.mean(z > SIGNIFICANCE_Z))
            )
        r["agreement_Hpe"] = self.agreement.get("Hpe")
        r["agreement_Hpx"] = self.agreement.get("Hpx")
        r["status"] = self.status
        r["reason"] = self.reason
        r["warnings"] = "; ".join(self.warnings)
        return to_jsonable(r)

    def to_json_dict(self) -> dict[str, Any]:
        """Everything, estimates in the ``mlid identify`` RESULT.json layout (strict JSON)."""
        fit = None
        if self.fit is not None:
            fit = {**self.fit.to_json_dict(), "at_bounds": parameters_at_bounds(self.fit)}

        def estimate(est: FrequencyResponseEstimate | None) -> dict[str, Any] | None:
            return None if est is None else est.to_json_dict()

        d = {
            "label": self.label,
            "source": self.source,
            "n_runs": self.n_runs,
            "rms_e_rad": self.rms_e,
            "rms_u": self.rms_u,
            "Kc": self.Kc,
            "status": self.status,
            "reason": self.reason,
            "failures": dict(self.failures),
            "warnings": list(self.warnings),
            "fc": estimate(self.fc),
            "arx": estimate(self.arx),
            "arx_dense": estimate(self.arx_dense),
            "arx_stable": self.arx_stable,
            "vaf_arx_percent": self.vaf_arx,
            "fit": fit,
            "crossover": {
                src: {resp: c.to_json_dict() for resp, c in by_resp.items()}
                for src, by_resp in self.crossovers.items()
            },
            "crossover_extrapolated": self.extrapolated,
            "Hpx_significance": {
                "z": dict(self.hpx_z),
                "threshold_z": SIGNIFICANCE_Z,
                "nonzero": self.hpx_nonzero,
            },
            "agreement": {**self.agreement, "band_z": AGREEMENT_Z},
            "metadata": self.metadata,
        }
        return to_jsonable(d)
