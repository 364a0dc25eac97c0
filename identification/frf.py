"""Result object shared by the identification methods: :class:`FrequencyResponseEstimate`."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from identification.atomic import atomic_write_text

__all__ = ["FrequencyResponseEstimate"]


def _complex_json(h: NDArray[np.complex128]) -> dict[str, Any]:
    return {"re": np.real(h).tolist(), "im": np.imag(h).tolist()}


def _from_complex_json(d: Any, name: str) -> NDArray[np.complex128]:
    if not isinstance(d, dict) or "re" not in d or "im" not in d:
        raise ValueError(
            f"{name} must be an object with 're' and 'im' arrays; got {type(d).__name__}"
        )
    return np.asarray(d["re"], dtype=float) + 1j * np.asarray(d["im"], dtype=float)


@dataclass(frozen=True, eq=False)
class FrequencyResponseEstimate:
    """Estimates of the pilot's error and state responses ``Hpe`` and ``Hpx``.

    Arrays may carry a leading runs axis: ``Hpe`` of shape ``(nf,)`` for one run or averaged
    data, ``(runs, nf)`` for several runs identified separately.

    Attributes
    ----------
    omega : ndarray, shape (nf,)
        Frequencies [rad/s], ascending.
    Hpe, Hpx : ndarray of complex
        Estimated responses [control unit / rad].
    std_mag_Hpe, std_mag_Hpx : ndarray or None
        Analytic standard deviation of ``|Hpe|``, ``|Hpx|`` (Eqs. 5, 7 for FC; Eq. 16 for ARX).
    std_phase_Hpe, std_phase_Hpx : ndarray or None
        Analytic standard deviation of the phase [deg] (Eq. 11 for FC; Eq. 17 for ARX).
    bias_Hpe, bias_Hpx : ndarray of complex or None
        Analytic bias where the method defines one (Eqs. 4, 6 for FC).
    method : str
        ``"fc"``, ``"arx"``, ... .
    settings : dict
        The settings used (JSON-serialisable), e.g. the ARX orders and delays.
    """

    omega: NDArray[np.float64]
    Hpe: NDArray[np.complex128]
    Hpx: NDArray[np.complex128]
    std_mag_Hpe: NDArray[np.float64] | None = None
    std_mag_Hpx: NDArray[np.float64] | None = None
    std_phase_Hpe: NDArray[np.float64] | None = None
    std_phase_Hpx: NDArray[np.float64] | None = None
    bias_Hpe: NDArray[np.complex128] | None = None
    bias_Hpx: NDArray[np.complex128] | None = None
    method: str = ""
    settings: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        omega = np.asarray(self.omega, dtype=float)
        if omega.ndim != 1:
            raise ValueError(f"omega must be one-dimensional; got shape {omega.shape}")
        object.__setattr__(self, "omega", omega)
        for name in ("Hpe", "Hpx", "bias_Hpe", "bias_Hpx"):
            v = getattr(self, name)
            if v is not None:
                v = np.asarray(v, dtype=complex)
                if v.shape[-1] != omega.size:
                    raise ValueError(
                        f"{name} has {v.shape[-1]} frequencies; omega has {omega.size}"
                    )
                object.__setattr__(self, name, v)
        for name in ("std_mag_Hpe", "std_mag_Hpx", "std_phase_Hpe", "std_phase_Hpx"):
            v = getattr(self, name)
            if v is not None:
                v = np.asarray(v, dtype=float)
                if v.shape[-1] != omega.size:
                    raise ValueError(
                        f"{name} has {v.shape[-1]} frequencies; omega has {omega.size}"
                    )
                object.__setattr__(self, name, v)

    @property
    def n_runs(self) -> int | None:
        """Number of runs on the leading axis, or ``None`` for a single estimate."""
        return None if self.Hpe.ndim == 1 else int(self.Hpe.shape[0])

    def run(self, i: int) -> FrequencyResponseEstimate:
        """The estimate of run ``i`` (for estimates with a runs axis)."""
        if self.Hpe.ndim == 1:
            raise IndexError("this estimate has no runs axis")
        vals = {}
        for name in (
            "Hpe",
            "Hpx",
            "std_mag_Hpe",
            "std_mag_Hpx",
            "std_phase_Hpe",
            "std_phase_Hpx",
            "bias_Hpe",
            "bias_Hpx",
        ):
            v = getattr(self, name)
            vals[name] = None if v is None else (v[i] if v.ndim > 1 else v)
        return FrequencyResponseEstimate(
            omega=self.omega, method=self.method, settings=self.settings, **vals
        )

    def to_frd(self, which: str = "Hpe") -> Any:
        """``which`` (``"Hpe"`` or ``"Hpx"``) as a ``control.FrequencyResponseData``."""
        import control

        if which not in ("Hpe", "Hpx"):
            raise ValueError(f"which must be 'Hpe' or 'Hpx'; got {which!r}")
        h = getattr(self, which)
        if h.ndim != 1:
            raise ValueError("to_frd needs a single estimate; select a run with .run(i) first")
        return control.FrequencyResponseData(h, self.omega, name=f"{which} ({self.method})")

    # ------------------------------------------------------------------ JSON
    def to_json_dict(self) -> dict[str, Any]:
        """The ``mlid identify`` RESULT.json layout."""
        d: dict[str, Any] = {
            "method": self.method,
            "omega": self.omega.tolist(),
            "Hpe": _complex_json(self.Hpe),
            "Hpx": _complex_json(self.Hpx),
            "std_mag": {
                "Hpe": None if self.std_mag_Hpe is None else self.std_mag_Hpe.tolist(),
                "Hpx": None if self.std_mag_Hpx is None else self.std_mag_Hpx.tolist(),
            },
            "std_phase_deg": {
                "Hpe": None if self.std_phase_Hpe is None else self.std_phase_Hpe.tolist(),
                "Hpx": None if self.std_phase_Hpx is None else self.std_phase_Hpx.tolist(),
            },
            "settings": self.settings,
        }
        if self.bias_Hpe is not None and self.bias_Hpx is not None:
            d["bias"] = {"Hpe": _complex_json(self.bias_Hpe), "Hpx": _complex_json(self.bias_Hpx)}
        return d

    @classmethod
    def from_json_dict(cls, d: dict[str, Any]) -> FrequencyResponseEstimate:
        """Inverse of :meth:`to_json_dict`."""
        missing = {"method", "omega", "Hpe", "Hpx"} - set(d)
        if missing:
            raise ValueError(f"identification result lacks {sorted(missing)}; found {sorted(d)}")
        std_mag = d.get("std_mag") or {}
        std_ph = d.get("std_phase_deg") or {}
        bias = d.get("bias") or {}

        def opt(v: Any) -> NDArray | None:
            return None if v is None else np.asarray(v, dtype=float)

        return cls(
            omega=np.asarray(d["omega"], dtype=float),
            Hpe=_from_complex_json(d["Hpe"], "Hpe"),
            Hpx=_from_complex_json(d["Hpx"], "Hpx"),
            std_mag_Hpe=opt(std_mag.get("Hpe")),
            std_mag_Hpx=opt(std_mag.get("Hpx")),
            std_phase_Hpe=opt(std_ph.get("Hpe")),
            std_phase_Hpx=opt(std_ph.get("Hpx")),
            bias_Hpe=_from_complex_json(bias["Hpe"], "bias.Hpe") if "Hpe" in bias else None,
            bias_Hpx=_from_complex_json(bias["Hpx"], "bias.Hpx") if "Hpx" in bias else None,
            method=str(d["method"]),
            settings=dict(d.get("settings") or {}),
        )

    def save_json(self, path: str | Path) -> Path:
        """Write :meth:`to_json_dict` to ``path`` atomically."""
        return atomic_write_text(path, json.dumps(self.to_json_dict(), indent=1))

    @classmethod
    def load_json(cls, path: str | Path) -> FrequencyResponseEstimate:
        """Read a RESULT.json written by :meth:`save_json` / ``mlid identify``."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no identification result at {str(path)!r}")
        try:
            d = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path} is not valid JSON: {exc}") from exc
        return cls.from_json_dict(d)
