"""Result object shared by the identification methods: :class:`FrequencyResponseEstimate`.

Its file is strict JSON (:mod:`identification.jsonio`): complex arrays as ``{"re": [...],
"im": [...]}``, NaN and infinity as ``null``, read back as NaN, and the per-frequency flags
as arrays of ``true``/``false``. :meth:`FrequencyResponseEstimate.to_arrays` gives the same
content as name -> array (for ``numpy.savez``), :meth:`~FrequencyResponseEstimate.from_arrays`
reads it back.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.atomic import atomic_write_text
from identification.errors import InputError
from identification.jsonio import dumps, float_or_nan, to_jsonable

__all__ = [
    "ESTIMATE_ARRAYS",
    "EstimateFormatError",
    "FrequencyResponseEstimate",
    "as_omega",
    "as_response",
]


class EstimateFormatError(InputError):
    """A result file (``mlid identify``'s RESULT.json) that does not hold an FRF estimate."""


def as_response(name: str, value: ArrayLike) -> NDArray[np.complex128]:
    """``value`` as a finite complex array whose last axis runs over frequency.

    Parameters
    ----------
    name : str
        The response's name in messages (``"H_est"``, ``"L"``).
    value : array_like of complex, shape (..., N)
        A frequency response at ``N`` frequencies (leading axes: runs).

    Raises
    ------
    TypeError
        For values that are not numeric.
    InputError
        For a scalar, NaN or infinity.
    """
    try:
        arr = np.asarray(value, dtype=complex)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be numeric; got {type(value).__name__}") from exc
    if arr.ndim == 0:
        raise InputError(f"{name} must have at least one frequency; got a scalar")
    if not np.all(np.isfinite(arr)):
        bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
        raise InputError(f"{name} contains {bad} NaN or infinite values")
    return arr


def as_omega(value: ArrayLike, n: int | None = None) -> NDArray[np.float64]:
    """``value`` as a one-dimensional array of positive, finite frequencies.

    Parameters
    ----------
    value : array_like, shape (N,)
        Frequencies [rad/s].
    n : int, optional
        How many frequencies the response at them has.

    Raises
    ------
    InputError
        For another shape, a frequency that is not positive and finite, or not ``n`` of them.
    """
    omega = np.asarray(value, dtype=float)
    if omega.ndim != 1:
        raise InputError(f"omega must be one-dimensional [rad/s]; got shape {omega.shape}")
    if not np.all(np.isfinite(omega)) or np.any(omega <= 0):
        raise InputError(f"omega must be positive and finite [rad/s]; got {omega}")
    if n is not None and omega.size != n:
        raise InputError(f"omega has {omega.size} frequencies; the response has {n}")
    return omega


def _floats(v: Any, name: str) -> NDArray[np.float64]:
    """A JSON array (nested for runs) as floats, ``null`` read as NaN (:func:`float_or_nan`)."""
    try:
        return np.vectorize(float_or_nan, otypes=[float])(np.asarray(v, dtype=object))
    except (TypeError, ValueError) as exc:
        raise EstimateFormatError(f"{name} must be an array of numbers; got {v!r:.80}") from exc


def _from_complex_json(d: Any, name: str) -> NDArray[np.complex128]:
    if not isinstance(d, dict) or "re" not in d or "im" not in d:
        raise EstimateFormatError(
            f"{name} must be an object with 're' and 'im' arrays; got {type(d).__name__}"
        )
    return _floats(d["re"], f"{name}.re") + 1j * _floats(d["im"], f"{name}.im")


def _flags_from_json(d: Any) -> dict[str, NDArray[np.bool_]]:
    if not isinstance(d, dict):
        raise EstimateFormatError(f"flags must be an object of name -> booleans; got {d!r:.80}")
    out = {}
    for name, v in d.items():
        arr = np.asarray(v, dtype=object)
        if not all(isinstance(b, bool) for b in arr.ravel()):
            raise EstimateFormatError(f"flags.{name} must be an array of booleans; got {v!r:.80}")
        out[name] = arr.astype(bool)
    return out


_OPTIONAL = (
    "std_mag_Hpe",
    "std_mag_Hpx",
    "std_phase_Hpe",
    "std_phase_Hpx",
    "bias_Hpe",
    "bias_Hpx",
)


#: The per-frequency arrays of an estimate (each ``(nf,)`` or ``(runs, nf)``, or ``None``).
ESTIMATE_ARRAYS = ("Hpe", "Hpx", *_OPTIONAL)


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
    flags : dict of str to ndarray of bool
        Per-frequency flags, each of the shape of ``Hpe`` (``(nf,)`` or ``(runs, nf)``), True
        where the named condition holds; a method documents its own. FC: ``"singular"``
        (Eq. 3's determinant vanishes: NaN estimate, std and bias there) and ``"low_snr"``
        (:func:`identification.fourier_uncertainty.fc_uncertainty`). Empty by default.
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
    flags: dict[str, NDArray[np.bool_]] = field(default_factory=dict)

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
        object.__setattr__(self, "flags", self._checked_flags(self.flags))

    def _checked_flags(self, flags: Any) -> dict[str, NDArray[np.bool_]]:
        if not isinstance(flags, dict):
            raise ValueError(f"flags must be a dict of name -> bool array; got {flags!r:.80}")
        out = {}
        for name, v in flags.items():
            arr = np.asarray(v)
            if not isinstance(name, str) or arr.dtype != bool or arr.shape != self.Hpe.shape:
                raise ValueError(
                    f"flag {name!r} must be a bool array of the shape of Hpe {self.Hpe.shape}; "
                    f"got {arr.dtype} of shape {arr.shape}"
                )
            out[name] = arr
        return out

    @property
    def n_runs(self) -> int | None:
        """Number of runs on the leading axis, or ``None`` for a single estimate."""
        return None if self.Hpe.ndim == 1 else int(self.Hpe.shape[0])

    def mark_runs(self, flag: str, runs: ArrayLike) -> FrequencyResponseEstimate:
        """A copy with the runs ``runs`` not returned as estimates: NaN in every array of
        :data:`ESTIMATE_ARRAYS` at every frequency of those runs, and the flag ``flag`` set
        there (e.g. ``"unstable"``: a model whose simulation diverges).

        Parameters
        ----------
        flag : str
            Name of the flag (added to :attr:`flags`).
        runs : array_like of bool, shape (runs,)
            True for the runs to mark (one entry for an estimate without a runs axis).
        """
        bad = np.asarray(runs, dtype=bool).reshape(-1)
        per_run = bool(bad[0]) if self.Hpe.ndim == 1 else bad[:, None]
        bad_f = np.broadcast_to(per_run, self.Hpe.shape)
        changes = {
            name: np.where(bad_f, np.nan, v)
            for name in ESTIMATE_ARRAYS
            if (v := getattr(self, name)) is not None
        }
        flags = {**self.flags, flag: np.array(bad_f)}
        return dataclasses.replace(self, flags=flags, **changes)

    def run(self, i: int) -> FrequencyResponseEstimate:
        """The estimate of run ``i`` (for estimates with a runs axis).

        Parameters
        ----------
        i : int
            Index on the leading runs axis (negative counts from the end).
        """
        if self.Hpe.ndim == 1:
            raise IndexError("this estimate has no runs axis")
        vals = {}
        for name in ESTIMATE_ARRAYS:
            v = getattr(self, name)
            vals[name] = None if v is None else (v[i] if v.ndim > 1 else v)
        return FrequencyResponseEstimate(
            omega=self.omega,
            method=self.method,
            settings=self.settings,
            flags={name: f[i] for name, f in self.flags.items()},
            **vals,
        )

    def to_frd(self, which: str = "Hpe") -> Any:
        """One response as a ``control.FrequencyResponseData`` (:func:`metrics.to_frd`).

        Parameters
        ----------
        which : {"Hpe", "Hpx"}
            The response [control unit / rad]; the estimate must have no runs axis (pick one
            with :meth:`run`).
        """
        from identification.metrics import to_frd

        if which not in ("Hpe", "Hpx"):
            raise InputError(f"which must be 'Hpe' or 'Hpx'; got {which!r}")
        return to_frd(self.omega, getattr(self, which), name=f"{which} ({self.method})")

    # ------------------------------------------------------------------ JSON
    def to_json_dict(self) -> dict[str, Any]:
        """The ``mlid identify`` RESULT.json layout, as plain Python (NaN as ``None``)."""
        d: dict[str, Any] = {
            "method": self.method,
            "omega": self.omega,
            "Hpe": self.Hpe,
            "Hpx": self.Hpx,
            "std_mag": {"Hpe": self.std_mag_Hpe, "Hpx": self.std_mag_Hpx},
            "std_phase_deg": {"Hpe": self.std_phase_Hpe, "Hpx": self.std_phase_Hpx},
            "settings": self.settings,
        }
        if self.flags:
            d["flags"] = {name: f.tolist() for name, f in self.flags.items()}
        if self.bias_Hpe is not None and self.bias_Hpx is not None:
            d["bias"] = {"Hpe": self.bias_Hpe, "Hpx": self.bias_Hpx}
        return to_jsonable(d)

    @classmethod
    def from_json_dict(cls, d: dict[str, Any]) -> FrequencyResponseEstimate:
        """Inverse of :meth:`to_json_dict` (``null`` read as NaN).

        Parameters
        ----------
        d : dict
            The parsed RESULT.json: ``method``, ``omega`` [rad/s], ``Hpe``, ``Hpx``
            [control unit / rad] required; ``std_mag``, ``std_phase_deg`` [deg], ``bias``,
            ``settings``, ``flags`` (name -> nested lists of booleans) optional.

        Raises
        ------
        EstimateFormatError
            Naming what is missing or malformed.
        """
        if not isinstance(d, dict):
            raise EstimateFormatError(
                f"an identification result is a JSON object; got {type(d).__name__}"
            )
        missing = {"method", "omega", "Hpe", "Hpx"} - set(d)
        if missing:
            raise EstimateFormatError(
                f"identification result lacks {sorted(missing)}; found {sorted(d)}"
            )
        std_mag = d.get("std_mag") or {}
        std_ph = d.get("std_phase_deg") or {}
        bias = d.get("bias") or {}

        def opt(v: Any, name: str) -> NDArray | None:
            return None if v is None else _floats(v, name)

        return cls(
            omega=_floats(d["omega"], "omega"),
            Hpe=_from_complex_json(d["Hpe"], "Hpe"),
            Hpx=_from_complex_json(d["Hpx"], "Hpx"),
            std_mag_Hpe=opt(std_mag.get("Hpe"), "std_mag.Hpe"),
            std_mag_Hpx=opt(std_mag.get("Hpx"), "std_mag.Hpx"),
            std_phase_Hpe=opt(std_ph.get("Hpe"), "std_phase_deg.Hpe"),
            std_phase_Hpx=opt(std_ph.get("Hpx"), "std_phase_deg.Hpx"),
            bias_Hpe=_from_complex_json(bias["Hpe"], "bias.Hpe") if "Hpe" in bias else None,
            bias_Hpx=_from_complex_json(bias["Hpx"], "bias.Hpx") if "Hpx" in bias else None,
            method=str(d["method"]),
            settings=dict(d.get("settings") or {}),
            flags=_flags_from_json(d.get("flags") or {}),
        )

    # ------------------------------------------------------------------ arrays (.npz)
    def to_arrays(self) -> dict[str, NDArray]:
        """The estimate as name -> array, for ``numpy.savez`` (inverse :meth:`from_arrays`).

        Keys: ``omega``, ``Hpe``, ``Hpx``, each present ``std_mag_*``, ``std_phase_*``,
        ``bias_*``, ``flag_<name>`` for each flag, ``method`` and ``settings`` (its JSON text)
        as 0-d string arrays.
        """
        out: dict[str, NDArray] = {"omega": self.omega, "Hpe": self.Hpe, "Hpx": self.Hpx}
        for name in _OPTIONAL:
            v = getattr(self, name)
            if v is not None:
                out[name] = v
        for name, f in self.flags.items():
            out["flag_" + name] = f
        out["method"] = np.array(self.method)
        out["settings"] = np.array(dumps(to_jsonable(self.settings)))
        return out

    @classmethod
    def from_arrays(cls, arrays: Any) -> FrequencyResponseEstimate:
        """Inverse of :meth:`to_arrays` (a dict, or an ``NpzFile`` from ``numpy.load``).

        Raises
        ------
        EstimateFormatError
            If ``omega``, ``Hpe`` or ``Hpx`` is missing or the settings are not JSON.
        """
        keys = set(arrays.keys())
        missing = {"omega", "Hpe", "Hpx"} - keys
        if missing:
            raise EstimateFormatError(
                f"estimate arrays lack {sorted(missing)}; found {sorted(keys)}"
            )
        try:
            settings = json.loads(str(arrays["settings"])) if "settings" in keys else {}
        except json.JSONDecodeError as exc:
            raise EstimateFormatError(f"estimate settings are not JSON: {exc}") from exc
        return cls(
            omega=arrays["omega"],
            Hpe=arrays["Hpe"],
            Hpx=arrays["Hpx"],
            method=str(arrays["method"]) if "method" in keys else "",
            settings=settings,
            flags={k[5:]: np.asarray(arrays[k]) for k in keys if k.startswith("flag_")},
            **{name: arrays[name] for name in _OPTIONAL if name in keys},
        )

    def save_json(self, path: str | Path) -> Path:
        """Write :meth:`to_json_dict` to ``path`` atomically, as strict JSON.

        Parameters
        ----------
        path : str or Path
            Destination (its directory must exist).

        Returns
        -------
        Path
            ``path``.
        """
        return atomic_write_text(path, dumps(self.to_json_dict(), indent=1))

    @classmethod
    def load_json(cls, path: str | Path) -> FrequencyResponseEstimate:
        """Read a RESULT.json written by :meth:`save_json` / ``mlid identify``.

        Parameters
        ----------
        path : str or Path
            The file.

        Raises
        ------
        FileNotFoundError
            If there is no file at ``path``.
        EstimateFormatError
            If it is not JSON or does not hold an estimate (the message names the file).
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no identification result at {str(path)!r}")
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except UnicodeDecodeError:
            raise EstimateFormatError(
                f"{path} is not a text file (expected the RESULT.json of mlid identify; an "
                "episode file goes to mlid identify first)"
            ) from None
        except json.JSONDecodeError as exc:
            raise EstimateFormatError(f"{path} is not valid JSON: {exc}") from exc
        try:
            return cls.from_json_dict(d)
        except EstimateFormatError as exc:
            raise EstimateFormatError(f"{path}: {exc}") from exc
