"""Recorded tracking runs: the :class:`Episode` record and its file formats.

An episode holds the measurement window of one or several runs of the same condition,
whoever flew them (the pilot model, an RL agent, a person in a simulator). Signals follow the
paper's vocabulary (Fig. 1):

=======  ======================================================  =============
name     meaning                                                 unit
=======  ======================================================  =============
``t``    time from the start of the measurement window           s
``ft``   target forcing function                                 rad
``fd``   disturbance forcing function (at the plant input)        control unit
``e``    tracking error ``ft - x`` on the compensatory display   rad
``u``    pilot control signal                                    control unit
``x``    controlled-element output (roll angle)                  rad
``n``    remnant (only when known, i.e. simulated)               control unit
=======  ======================================================  =============

Several runs stack as arrays of shape ``(runs, samples)``; ``t`` is ``(samples,)``.

File formats (chosen by suffix):

* ``.npz`` -- arrays ``t``, ``ft``, ``fd``, ``e``, ``u``, ``x`` (and ``n``), scalar ``dt`` and,
  when known, the forcing-function definitions as ``target_k``, ``target_amplitude``,
  ``target_phase`` (optional) and ``target_period`` [s] (same for ``disturbance_``), and the
  provenance as the JSON text ``metadata_json``. A file that defines a forcing function must
  give its period: there is no default (a recording's period is its own).
* ``.mat`` -- MATLAB file with the same variable names (``scipy.io``).
* ``.csv`` -- one run, header ``t,ft,fd,e,u,x[,n]``; ``dt`` from the ``t`` column.
"""

from __future__ import annotations

import csv
import json
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.atomic import atomic_path
from identification.checks import as_signal, check_dt, check_same_shape
from identification.errors import InputError
from identification.jsonio import dumps
from identification.multisine import Multisine

__all__ = ["SIGNALS", "Episode", "EpisodeFormatError"]

#: Signals every episode has, in file-column order.
SIGNALS: tuple[str, ...] = ("ft", "fd", "e", "u", "x")
_SUFFIXES = (".npz", ".csv", ".mat")


class EpisodeFormatError(InputError):
    """A recorded-episode file or array set does not have the expected content."""


def _signal(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``value`` checked by :func:`~identification.checks.as_signal`, errors as this module's."""
    return as_signal(name, value, min_samples=2, error=EpisodeFormatError)


@dataclass(frozen=True, eq=False)
class Episode:
    """The measurement window of one or more tracking runs.

    Parameters
    ----------
    t : ndarray, shape (samples,)
        Time [s], uniformly spaced by ``dt``.
    ft, fd, e, u, x : ndarray, shape (samples,) or (runs, samples)
        Signals of Fig. 1 (see the module table for units).
    dt : float
        Sample time [s].
    n : ndarray or None
        Remnant, where known (simulations).
    target, disturbance : Multisine or None
        Forcing-function definitions, where known.
    metadata : dict
        Free-form JSON-serialisable provenance (pilot, seed, remnant ratio, ...).
    """

    t: NDArray[np.float64]
    ft: NDArray[np.float64]
    fd: NDArray[np.float64]
    e: NDArray[np.float64]
    u: NDArray[np.float64]
    x: NDArray[np.float64]
    dt: float
    n: NDArray[np.float64] | None = None
    target: Multisine | None = None
    disturbance: Multisine | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = _signal("t", self.t)
        if t.ndim != 1:
            raise EpisodeFormatError(f"t must have shape (samples,); got {t.shape}")
        dt_in = self.dt
        if isinstance(dt_in, np.ndarray) and dt_in.ndim == 0:
            dt_in = dt_in.item()  # a scalar read from a file
        dt = check_dt(dt_in, error=EpisodeFormatError)
        if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-9 * max(1.0, abs(t[-1]))):
            raise EpisodeFormatError(
                f"t must be uniformly spaced by dt={dt} s; got steps between "
                f"{np.diff(t).min():.6g} and {np.diff(t).max():.6g} s"
            )
        names = (*SIGNALS, "n") if self.n is not None else SIGNALS
        arrays = {name: _signal(name, getattr(self, name)) for name in names}
        shape = check_same_shape(arrays, error=EpisodeFormatError)
        if shape[-1] != t.size:
            raise EpisodeFormatError(
                f"signals have {shape[-1]} samples but t has {t.size}; they must match"
            )
        for name, arr in {"t": t, **arrays}.items():
            # A read-only view, not a copy: Monte Carlo episodes are large (10,000 x 8192).
            view = arr.view()
            view.setflags(write=False)
            object.__setattr__(self, name, view)
        object.__setattr__(self, "dt", dt)
        for name in ("target", "disturbance"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Multisine):
                raise EpisodeFormatError(f"{name} must be a Multisine or None; got {value!r}")

    # ------------------------------------------------------------ structure
    @property
    def n_runs(self) -> int:
        """Number of runs (1 for one-dimensional signals)."""
        return 1 if self.u.ndim == 1 else int(self.u.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of samples in the window."""
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """Window length ``n_samples * dt`` [s]."""
        return self.n_samples * self.dt

    def signals(self) -> dict[str, NDArray[np.float64]]:
        """The signal arrays by name (``n`` included when present)."""
        out = {name: getattr(self, name) for name in SIGNALS}
        if self.n is not None:
            out["n"] = self.n
        return out

    def stacked(self) -> Episode:
        """This episode with every signal as ``(runs, samples)``."""
        if self.u.ndim == 2:
            return self
        return replace(self, **{k: v[None, :] for k, v in self.signals().items()})

    def run(self, i: int) -> Episode:
        """Run ``i`` as a one-run episode with ``(samples,)`` signals.

        Parameters
        ----------
        i : int
            Run index (negative counts from the end); 0 or -1 for a one-run episode.
        """
        if self.u.ndim == 1:
            if i not in (0, -1):
                raise IndexError(f"episode has 1 run; asked for run {i}")
            return self
        if not -self.n_runs <= i < self.n_runs:
            raise IndexError(f"episode has {self.n_runs} runs; asked for run {i}")
        return replace(self, **{k: v[i] for k, v in self.signals().items()})

    def forcing_mismatch(self, rtol: float = 1e-9) -> dict[str, float]:
        """The forcing functions that differ between runs, with how much.

        Averaging runs in the time domain (Sec. III.D) needs the same ``ft`` and ``fd`` in
        every run.

        Parameters
        ----------
        rtol : float
            Runs agree when, at every sample, they differ by at most ``rtol`` times the
            signal's peak magnitude (runs written from one Multisine agree to rounding).

        Returns
        -------
        dict of str to float
            ``{"ft": spread, ...}`` for each of ``ft``, ``fd`` whose runs differ, the spread
            being the largest ``max - min`` over runs at one sample [the signal's unit]; empty
            when they agree (always for one run).
        """
        if self.u.ndim == 1:
            return {}
        out = {}
        for name in ("ft", "fd"):
            f = getattr(self, name)
            spread = float(np.max(np.ptp(f, axis=0)))
            if spread > rtol * max(float(np.max(np.abs(f))), np.finfo(float).tiny):
                out[name] = spread
        return out

    def average(self) -> Episode:
        """Time-domain average over runs (Sec. III.D): one run with the mean signals.

        Averaging runs with identical forcing functions keeps the deterministic part and
        divides the remnant variance by the number of runs.
        """
        if self.u.ndim == 1:
            return self
        meta = {**self.metadata, "averaged_runs": self.n_runs}
        return replace(
            self, metadata=meta, **{k: v.mean(axis=0) for k, v in self.signals().items()}
        )

    # ------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write the episode; the format follows the suffix (``.npz``, ``.mat`` or ``.csv``).

        The file is written to a temporary name and renamed, so an interrupted write never
        leaves a truncated file under ``path``. The metadata go in as strict JSON (NaN and
        infinity as ``null``).

        Parameters
        ----------
        path : str or Path
            Destination; its directory must exist. ``.csv`` holds one run only.

        Returns
        -------
        Path
            ``path``.

        Raises
        ------
        EpisodeFormatError
            For an unknown suffix, or several runs to a ``.csv`` file.
        FileNotFoundError
            If the directory does not exist.
        """
        path = Path(path)
        suffix = _check_suffix(path)
        if not path.parent.exists():
            raise FileNotFoundError(f"directory {str(path.parent)!r} does not exist")
        with atomic_path(path) as tmp:
            if suffix == ".csv":
                self._write_csv(tmp)
            elif suffix == ".npz":
                with open(tmp, "wb") as fh:
                    np.savez(fh, **self._to_arrays())  # noisy floats do not compress
            else:
                import scipy.io

                scipy.io.savemat(tmp, self._to_arrays(), do_compression=True)
        return path

    def _to_arrays(self) -> dict[str, Any]:
        arrays: dict[str, Any] = {"t": self.t, **self.signals(), "dt": np.float64(self.dt)}
        for name in ("target", "disturbance"):
            ms: Multisine | None = getattr(self, name)
            if ms is not None:
                arrays[f"{name}_k"] = ms.k
                arrays[f"{name}_amplitude"] = ms.amplitude
                arrays[f"{name}_phase"] = ms.phase
                arrays[f"{name}_period"] = np.float64(ms.period)
        arrays["metadata_json"] = np.array(dumps(self.metadata, indent=None))
        return arrays

    def _write_csv(self, path: Path) -> None:
        if self.n_runs != 1:
            raise EpisodeFormatError(
                f"a .csv file holds one run; this episode has {self.n_runs}. "
                "Use .npz or .mat, or save episode.run(i)."
            )
        ep = self.run(0)
        cols = ["t", *SIGNALS] + (["n"] if ep.n is not None else [])
        data = np.column_stack([getattr(ep, c) for c in cols])
        with open(path, "w", newline="") as fh:
            fh.write(",".join(cols) + "\n")
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")

    @classmethod
    def load(cls, path: str | Path) -> Episode:
        """Read an episode written by :meth:`save`, ``mlid simulate`` or by hand.

        Parameters
        ----------
        path : str or Path
            A ``.npz``, ``.mat`` or ``.csv`` file in the formats of the module docstring.

        Returns
        -------
        Episode

        Raises
        ------
        FileNotFoundError
            If ``path`` does not exist.
        EpisodeFormatError
            For an unknown suffix, a missing signal or inconsistent arrays, a forcing-function
            definition without its period, or metadata that are not JSON text of an object;
            the message names the file and the key.
        """
        path = Path(path)
        suffix = _check_suffix(path)
        if not path.is_file():
            raise FileNotFoundError(f"no episode file at {str(path)!r}")
        if suffix == ".csv":
            return cls._read_csv(path)
        if suffix == ".npz":
            try:
                with np.load(path, allow_pickle=False) as npz:
                    data = {k: npz[k] for k in npz.files}
            except (ValueError, OSError) as exc:
                raise EpisodeFormatError(f"{path} is not a readable .npz file: {exc}") from exc
        else:
            import scipy.io

            try:
                raw = scipy.io.loadmat(path, squeeze_me=True)
            except (ValueError, OSError, NotImplementedError) as exc:
                raise EpisodeFormatError(f"{path} is not a readable .mat file: {exc}") from exc
            data = {k: v for k, v in raw.items() if not k.startswith("__")}
        return cls.from_arrays(data, source=str(path))

    @classmethod
    def from_arrays(cls, data: dict[str, Any], source: str = "arrays") -> Episode:
        """Build an episode from a mapping of arrays named as in the file formats.

        Parameters
        ----------
        data : dict
            Arrays by the names of the module docstring. ``t`` may be missing if ``dt`` [s]
            is given (then ``t = dt * arange(samples)``) and ``dt`` may be missing if ``t``
            [s] is given.
        source : str
            What the arrays came from (a file name), for messages.

        Returns
        -------
        Episode

        Raises
        ------
        EpisodeFormatError
            For missing or non-numeric signals, no timing, a forcing-function definition
            without its period, or unreadable ``metadata_json``; the message names ``source``
            and the key.
        """
        missing = [s for s in SIGNALS if s not in data]
        if missing:
            raise EpisodeFormatError(
                f"{source} lacks the signal(s) {missing}; expected {list(SIGNALS)} "
                f"(and t or dt); found {sorted(data)}"
            )
        arrays = {s: _numeric(data, s, source) for s in SIGNALS}
        n = _numeric(data, "n", source) if "n" in data else None
        # MATLAB squeezes (1, samples) to (samples,) -- that is the same one run.
        samples = arrays["u"].shape[-1] if arrays["u"].ndim else 0
        if "dt" in data:
            dt_arr = _numeric(data, "dt", source)
            if dt_arr.size != 1:
                raise EpisodeFormatError(
                    f"{source}: dt must be one number of seconds; got shape {dt_arr.shape}"
                )
            dt = float(dt_arr.reshape(()))
        elif "t" in data:
            t_arr = _numeric(data, "t", source).ravel()
            if t_arr.size < 2:
                raise EpisodeFormatError(f"{source}: t needs at least 2 samples")
            dt = float(np.mean(np.diff(t_arr)))
        else:
            raise EpisodeFormatError(f"{source} has neither t nor dt; one is needed for timing")
        t = _numeric(data, "t", source).ravel() if "t" in data else dt * np.arange(samples)
        u_shape = arrays["u"].shape
        if len(u_shape) == 2 and u_shape[0] > u_shape[1]:
            warnings.warn(
                f"{source}: signals have shape {u_shape}, read as (runs, samples) = "
                f"({u_shape[0]} runs, {u_shape[1]} samples); if they are (samples, runs), "
                "transpose them before loading",
                UserWarning,
                stacklevel=3,
            )
        target = _read_multisine(data, "target", source)
        disturbance = _read_multisine(data, "disturbance", source)
        metadata = _read_metadata(data, source)
        return cls(
            t=t, dt=dt, n=n, target=target, disturbance=disturbance, metadata=metadata, **arrays
        )

    @classmethod
    def _read_csv(cls, path: Path) -> Episode:
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            try:
                header = [h.strip() for h in next(reader)]
            except StopIteration:
                raise EpisodeFormatError(
                    f"{path} is empty; expected a header t,ft,fd,e,u,x[,n]"
                ) from None
        missing = [c for c in ("t", *SIGNALS) if c not in header]
        if missing:
            raise EpisodeFormatError(
                f"{path} lacks the column(s) {missing}; expected header t,ft,fd,e,u,x[,n], "
                f"found {','.join(header)}"
            )
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as exc:
            raise EpisodeFormatError(f"{path} has non-numeric or ragged rows: {exc}") from exc
        if data.shape[1] != len(header):
            raise EpisodeFormatError(
                f"{path}: {data.shape[1]} columns but {len(header)} header names"
            )
        cols = {name: data[:, i] for i, name in enumerate(header)}
        return cls.from_arrays(cols, source=str(path))


def _check_suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in _SUFFIXES:
        raise EpisodeFormatError(
            f"unknown episode file suffix {path.suffix!r} for {str(path)!r}; "
            f"expected one of {', '.join(_SUFFIXES)}"
        )
    return suffix


def _numeric(data: dict[str, Any], key: str, source: str) -> NDArray[np.float64]:
    """``data[key]`` as a float array; a non-numeric entry names ``source`` and ``key``."""
    try:
        return np.asarray(data[key], dtype=float)
    except (TypeError, ValueError) as exc:
        raise EpisodeFormatError(
            f"{source}: {key!r} must be numeric; got {type(data[key]).__name__}"
        ) from exc


def _read_multisine(data: dict[str, Any], name: str, source: str) -> Multisine | None:
    """The ``name`` (target, disturbance) forcing function defined in ``data``, if any."""
    keys = [f"{name}_{p}" for p in ("k", "amplitude", "phase", "period")]
    if not any(k in data for k in keys):
        return None
    missing = [k for k in (keys[0], keys[1], keys[3]) if k not in data]
    if missing:
        raise EpisodeFormatError(
            f"{source} defines the {name} forcing function but lacks {missing}; expected "
            f"{keys[0]}, {keys[1]}, {keys[3]} [s] (and optionally {keys[2]} [rad]). The period "
            f"has no default: give the recording's own"
        )
    try:
        period = _numeric(data, keys[3], source)
        if period.size != 1:
            raise EpisodeFormatError(
                f"{source}: {keys[3]} must be one number of seconds; got shape {period.shape}"
            )
        return Multisine(
            np.atleast_1d(data[keys[0]]),
            np.atleast_1d(data[keys[1]]),
            np.atleast_1d(data[keys[2]]) if keys[2] in data else None,
            float(period.reshape(())),
        )
    except (TypeError, ValueError) as exc:
        if isinstance(exc, EpisodeFormatError):
            raise
        raise EpisodeFormatError(
            f"{source}: bad {name} forcing-function definition: {exc}"
        ) from exc


def _read_metadata(data: dict[str, Any], source: str) -> dict[str, Any]:
    """The provenance stored as JSON text under ``metadata_json`` ({} when there is none)."""
    if "metadata_json" not in data:
        return {}
    raw = np.asarray(data["metadata_json"])
    try:
        metadata = json.loads(str(raw.reshape(())))
    except (ValueError, TypeError) as exc:
        raise EpisodeFormatError(
            f"{source}: 'metadata_json' is not readable JSON text ({exc}); expected the JSON "
            f"object that Episode.save writes. Remove the key or repair it"
        ) from exc
    if not isinstance(metadata, dict):
        raise EpisodeFormatError(
            f"{source}: 'metadata_json' holds a JSON {type(metadata).__name__}; expected an "
            f"object (a dict of provenance)"
        )
    return metadata
