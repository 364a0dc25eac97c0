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

Several runs stack as arrays of shape ``(runs, samples)``; ``t`` is ``(samples,)``; the forcing
functions ``ft``, ``fd`` may be given once, ``(samples,)``, for all runs. Signals
are real numbers: complex, boolean or text arrays, ragged lists and objects that are not
numbers are refused, naming the signal (a complex signal is not silently cut to its real
part).

File formats (chosen by suffix; read and written by :mod:`identification.episode_io`, whose
docstring says what each reader refuses and why):

* ``.npz`` -- arrays ``t``, ``ft``, ``fd``, ``e``, ``u``, ``x`` (and ``n``), scalar ``dt`` and,
  when known, the forcing-function definitions as ``target_k``, ``target_amplitude``,
  ``target_phase`` (optional) and ``target_period`` [s] (same for ``disturbance_``), and the
  provenance as the JSON text ``metadata_json``. A file that defines a forcing function must
  give its period: there is no default (a recording's period is its own).
* ``.mat`` -- MATLAB file with the same variable names (``scipy.io``); runs may be columns,
  ``(samples, runs)``, when ``t`` tells the samples (see :meth:`Episode.from_arrays`).
* ``.csv`` -- one run, header ``t,ft,fd,e,u,x[,n]``, delimiter ``,``, ``#`` comment lines
  skipped; ``dt`` from the ``t`` column.

In every format other column names can be mapped (``Episode.load(path, columns={"ft": "ref",
"x": "y"})``), upper-case names are read when unambiguous, and ``e`` may be left out: it is
computed as ``ft - x`` and ``metadata["derived"]`` says so. ``x`` cannot be left out (deriving
it needs a model of the plant). What was read under another name, transposed or derived is
stated in ``metadata`` (``"columns"``, ``"transposed"``, ``"derived"``).

Long module: the record and the checks of what its arrays mean (shapes, layout, derived
``e``, forcing definitions, metadata) are one concept; the file formats are
:mod:`identification.episode_io`'s.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.checks import (
    as_signal,
    check_dt,
    check_dt_plausible,
    check_same_shape,
    warn_if_degrees,
)
from identification.episode_io import EpisodeFormatError, read_named_arrays, write_arrays
from identification.jsonio import dumps
from identification.multisine import Multisine

__all__ = ["LAYOUTS", "SIGNALS", "Episode", "EpisodeFormatError"]

#: Signals every episode has, in file-column order.
SIGNALS: tuple[str, ...] = ("ft", "fd", "e", "u", "x")


def _as_float(name: str, value: Any) -> NDArray[np.float64]:
    """``value`` as a float array; refuses what is not real numbers, naming ``name``.

    Integers and floats of any width convert; ``None`` in a list of numbers reads as NaN
    (refused later as such). Complex values are refused, not cut to their real part.
    """
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise EpisodeFormatError(
            f"{name!r} must be an array of numbers; got a ragged or irregular "
            f"{type(value).__name__} (rows of different lengths?)"
        ) from exc
    kind = arr.dtype.kind
    if kind == "c":
        raise EpisodeFormatError(
            f"{name!r} is complex ({arr.dtype}); expected real samples (take .real yourself "
            "if the imaginary part is only rounding)"
        )
    if kind == "b":
        raise EpisodeFormatError(f"{name!r} holds booleans; expected numbers")
    if kind in "US":
        shown = f" {str(arr.reshape(-1)[0])[:40]!r}" if arr.size else ""
        raise EpisodeFormatError(f"{name!r} must be numeric; got text{shown} ({arr.dtype})")
    if kind not in "iufO":
        raise EpisodeFormatError(f"{name!r} must be numeric; got dtype {arr.dtype}")
    if kind == "O":
        try:
            return np.asarray(arr, dtype=float)
        except (TypeError, ValueError, OverflowError) as exc:
            raise EpisodeFormatError(
                f"{name!r} must be numeric; got Python objects that are not real numbers ({exc})"
            ) from exc
    return arr.astype(float, copy=False)


def _signal(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``value`` as numbers, checked by :func:`~identification.checks.as_signal`."""
    return as_signal(name, _as_float(name, value), min_samples=2, error=EpisodeFormatError)


#: The signals a recording may give once, shared by every run: the forcing functions.
_SHARED: tuple[str, ...] = ("ft", "fd")

#: How 2-D signals are laid out: decided from ``t`` ("auto") or given.
LAYOUTS: tuple[str, ...] = ("auto", "runs-samples", "samples-runs")


def _broadcast(name: str, arr: NDArray[np.float64], shape: tuple[int, ...]) -> NDArray[np.float64]:
    """A forcing function of shape ``(samples,)`` or ``(1, samples)`` over ``shape``'s runs."""
    if arr.shape == shape:
        return arr
    if len(shape) == 2 and arr.shape in ((shape[1],), (1, shape[1])):
        return np.broadcast_to(arr.reshape(-1), shape)  # one recording shared by every run
    shared = f" or ({shape[1]},) shared by every run" if len(shape) == 2 else ""
    raise EpisodeFormatError(
        f"signals must all have the same shape: {name!r} has shape {arr.shape}, but e, u, x "
        f"have {shape}; expected {shape}{shared}"
    )


def _dt(value: Any) -> float:
    """The sample time [s] given as a number or a one-element array, checked positive finite."""
    if value is None or isinstance(value, (bool, np.bool_, str, bytes)):
        raise EpisodeFormatError(f"dt must be a number of seconds; got {value!r}")
    arr = _as_float("dt", value)
    if arr.size != 1:
        raise EpisodeFormatError(f"dt must be one number of seconds; got shape {arr.shape}")
    return check_dt(float(arr.reshape(())), error=EpisodeFormatError)


#: Largest deviation of a recorded ``t`` from the uniform grid [samples] read as rounding of
#: the time stamps (e.g. to 1 ms at 60 Hz: 0.03 samples), not as missing or extra samples
#: (a dropped sample moves the stamps after it by a whole sample).
T_ROUNDING_TOL = 0.1


def _regular_time(
    t: NDArray[np.float64], dt: float, notes: dict[str, Any]
) -> tuple[NDArray[np.float64], float]:
    """``t`` on its uniform grid where its stamps are only rounded (:data:`T_ROUNDING_TOL`).

    A file's ``t`` written with few digits (milliseconds, 6 significant digits) is not
    uniformly spaced to the sample; the grid ``t0 + k dt`` with ``dt`` the mean step (or, where
    the mean rate is within 1e-4 of a whole number of Hz, that rate: the stamps' rounding
    moves the mean step too) is used instead, and the largest deviation is stated in
    ``metadata["t_regularised"]``. Larger deviations stay for the uniform-spacing check to
    refuse.
    """
    exact = np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-9 * max(1.0, abs(t[-1])))
    if exact:
        return t, dt
    fs = 1.0 / dt
    if abs(fs - round(fs)) < 1e-4 * fs:  # rounded stamps of a whole-Hz recording
        dt = 1.0 / round(fs)
    grid = t[0] + dt * np.arange(t.size)
    dev = float(np.max(np.abs(t - grid)))
    if dev > T_ROUNDING_TOL * dt:
        return t, dt
    notes["t_regularised"] = {"max_deviation_s": dev, "dt": dt, "rule": "t0 + k dt"}
    return grid, dt


@dataclass(frozen=True, eq=False)
class Episode:
    """The measurement window of one or more tracking runs.

    Parameters
    ----------
    t : ndarray, shape (samples,)
        Time [s], uniformly spaced by ``dt``.
    ft, fd, e, u, x : ndarray, shape (samples,) or (runs, samples)
        Signals of Fig. 1 (see the module table for units). ``ft`` and ``fd`` may be
        ``(samples,)`` while ``e``, ``u``, ``x`` are ``(runs, samples)``: forcing functions
        shared by every run, as experiments record them; they are broadcast over the runs
        (a read-only view, no copy).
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
        dt = check_dt_plausible(_dt(self.dt), error=EpisodeFormatError)
        if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-9 * max(1.0, abs(t[-1]))):
            raise EpisodeFormatError(
                f"t must be uniformly spaced by dt={dt} s; got steps between "
                f"{np.diff(t).min():.6g} and {np.diff(t).max():.6g} s"
            )
        names = (*SIGNALS, "n") if self.n is not None else SIGNALS
        arrays = {name: _signal(name, getattr(self, name)) for name in names}
        shape = check_same_shape(
            {k: v for k, v in arrays.items() if k not in _SHARED}, error=EpisodeFormatError
        )
        for name in _SHARED:
            arrays[name] = _broadcast(name, arrays[name], shape)
        if shape[-1] != t.size:
            transposed = len(shape) == 2 and shape[0] == t.size
            raise EpisodeFormatError(
                f"signals have {shape[-1]} samples but t has {t.size}; they must match"
                + (
                    f" (the signals look transposed: shape {shape} is (samples, runs); give "
                    "them as (runs, samples))"
                    if transposed
                    else ""
                )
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
        leaves a truncated file under ``path``; errors name ``path``, never the temporary
        name. The metadata go in as strict JSON (NaN and infinity as ``null``).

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
            For several runs to a ``.csv`` file; and as
            :func:`~identification.episode_io.write_arrays` raises it (an unknown suffix, a
            ``path`` that is a directory).
        OSError
            From :func:`~identification.episode_io.write_arrays`: ``FileNotFoundError`` if the
            directory does not exist, the error of a failed write (permission, disk full)
            naming ``path``.
        """
        if Path(path).suffix.lower() != ".csv":
            return write_arrays(path, self._to_arrays())
        if self.n_runs != 1:
            raise EpisodeFormatError(
                f"a .csv file holds one run; this episode has {self.n_runs}. "
                "Use .npz or .mat, or save episode.run(i)."
            )
        ep = self.run(0)
        return write_arrays(path, {"t": ep.t, **ep.signals()})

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
        arrays["layout"] = np.array("runs-samples")  # settles square (runs == samples) sets
        return arrays

    @classmethod
    def load(
        cls,
        path: str | Path,
        *,
        columns: Mapping[str, str] | None = None,
        layout: str = "auto",
    ) -> Episode:
        """Read an episode written by :meth:`save`, ``mlid simulate``, a lab or by hand.

        Parameters
        ----------
        path : str or Path
            A ``.npz``, ``.mat`` or ``.csv`` file in the formats of the module docstring.
        columns : mapping of str to str, optional
            The file's name of each canonical name that it names otherwise, e.g.
            ``{"ft": "ref", "fd": "dis", "u": "inp", "x": "y"}``; names not mapped are found
            as they are or, if only one column matches, ignoring case
            (:mod:`identification.episode_io`, "Column names"). Columns read under another
            name are listed in ``metadata["columns"]``.
        layout : {"auto", "runs-samples", "samples-runs"}
            How 2-D signals are laid out (see :meth:`from_arrays`).

        Returns
        -------
        Episode

        Raises
        ------
        FileNotFoundError
            If ``path`` does not exist.
        EpisodeFormatError
            For an unknown suffix, a file that is empty, truncated, corrupt or of another
            format than its suffix (:mod:`identification.episode_io`), a column mapping that
            does not fit the file, a missing signal or inconsistent arrays, a forcing-function
            definition without its period, or metadata that are not JSON text of an object;
            the message names the file and the key (or the line, in a CSV file).
        """
        read = read_named_arrays(path, ("t", *_REQUIRED), ("e", "n"), columns=columns)
        notes = {"columns": read.renamed} if read.renamed else {}
        return cls._checked(read.arrays, str(path), layout, notes)

    @classmethod
    def from_arrays(
        cls, data: Mapping[str, Any], source: str = "arrays", *, layout: str = "auto"
    ) -> Episode:
        """Build an episode from a mapping of arrays named as in the file formats.

        Parameters
        ----------
        data : mapping of str to array_like
            Arrays by the names of the module docstring. ``t`` [s] may be missing if ``dt``
            [s] is given (then ``t = dt * arange(samples)``) and ``dt`` may be missing if
            ``t`` is given. ``n`` may be missing or None. ``e`` may be missing or None: it is
            then computed as ``ft - x`` (its definition, Fig. 1) and ``metadata["derived"]``
            says so. ``ft`` and ``fd`` may be ``(samples,)`` when the other signals are
            ``(runs, samples)``: one recording shared by every run.
        source : str
            What the arrays came from (a file name), for messages.
        layout : {"auto", "runs-samples", "samples-runs"}
            How 2-D signals are laid out; see Notes.

        Returns
        -------
        Episode

        Raises
        ------
        EpisodeFormatError
            For missing or non-numeric signals (``x`` cannot be derived: that needs a model of
            the plant), no timing, 2-D signals whose layout cannot be told (see Notes), a
            forcing-function definition without its period, or unreadable
            ``metadata_json``; the message names ``source`` and the key. Also for a sample
            time above 1 s (``t`` in milliseconds?;
            :func:`~identification.checks.check_dt_plausible`).

        Warns
        -----
        SignalWarning
            For a sample time below 1e-4 s, or an angle (``ft``, ``e``, ``x``) whose RMS
            exceeds 2 rad (degrees?; :func:`~identification.checks.warn_if_degrees`).

        Notes
        -----
        Two-dimensional signals are ``(runs, samples)`` (numpy's layout) or ``(samples,
        runs)`` (MATLAB's columns). With ``layout="auto"`` the length of ``t`` decides: the
        axis of that length is the samples; signals of ``(samples, runs)`` are transposed and
        ``metadata["transposed"]`` says so. Square signals (as many runs as samples) cannot be
        told apart and are refused, unless ``layout`` is given (a file that
        :meth:`save` wrote states its ``layout``). Without ``t`` the shape alone decides, and
        a recording of more runs than samples is far likelier to be a ``(samples, runs)``
        array (8192 samples of 6 runs read as 8192 runs of 6 samples) than a real one, so it
        is refused with that hint.
        """
        return cls._checked(data, source, layout, {})

    @classmethod
    def _checked(
        cls, data: Mapping[str, Any], source: str, layout: str, notes: dict[str, Any]
    ) -> Episode:
        """:meth:`from_arrays` with ``notes`` merged into the metadata."""
        if not isinstance(data, Mapping):
            raise EpisodeFormatError(
                f"{source}: data must be a mapping of names to arrays (a dict); "
                f"got {type(data).__name__}"
            )
        missing = [s for s in _REQUIRED if s not in data]
        if missing:
            why = (
                " (x cannot be derived: that needs a model of the plant; e may be left out, "
                "it is then computed as ft - x)"
                if "x" in missing
                else ""
            )
            raise EpisodeFormatError(
                f"{source} lacks the signal(s) {missing}; expected {list(SIGNALS)} "
                f"(and t or dt){why}; found {sorted(map(str, data))}"
            )
        try:
            episode = cls._from_arrays(data, source, layout, notes)
        except EpisodeFormatError as exc:
            if str(exc).startswith(source):
                raise
            raise EpisodeFormatError(f"{source}: {exc}") from exc
        for name in ("ft", "e", "x"):  # the angles [rad]
            warn_if_degrees(name, getattr(episode, name), source)
        return episode

    @classmethod
    def _from_arrays(
        cls, data: Mapping[str, Any], source: str, layout: str, notes: dict[str, Any]
    ) -> Episode:
        arrays = {s: _as_float(s, data[s]) for s in _REQUIRED}
        if data.get("e") is not None:
            arrays["e"] = _as_float("e", data["e"])
        if data.get("n") is not None:
            arrays["n"] = _as_float("n", data["n"])
        t = _signal("t", _as_float("t", data["t"]).ravel()) if "t" in data else None
        notes = dict(notes)
        arrays = _oriented(arrays, t, _layout(data, layout), notes)
        if t is not None:
            if "dt" in data:
                dt = _dt(data["dt"])
            else:
                dt = float(np.mean(np.diff(t)))
                if not dt > 0:
                    raise EpisodeFormatError(
                        f"t must increase; its mean step is {dt:.6g} s (rows in reverse order?)"
                    )
                t, dt = _regular_time(t, dt, notes)
        elif "dt" in data:
            dt = _dt(data["dt"])
            # MATLAB squeezes (1, samples) to (samples,) -- that is the same one run.
            t = dt * np.arange(_signal("u", arrays["u"]).shape[-1])
        else:
            raise EpisodeFormatError(f"{source} has neither t nor dt; one is needed for timing")
        if "e" not in arrays:
            arrays["e"] = _error_signal(_signal("ft", arrays["ft"]), _signal("x", arrays["x"]))
            notes["derived"] = {"e": "ft - x"}
        target = _read_multisine(data, "target", source)
        disturbance = _read_multisine(data, "disturbance", source)
        metadata = _read_metadata(data, source)
        for key, value in notes.items():
            old = metadata.get(key)
            metadata[key] = {**old, **value} if isinstance(old, dict) else value
        return cls(
            t=t,
            dt=dt,
            target=target,
            disturbance=disturbance,
            metadata=metadata,
            **arrays,
        )


#: The signals a file or mapping must hold (``e`` follows from ``ft - x`` when absent).
_REQUIRED: tuple[str, ...] = ("ft", "fd", "u", "x")


def _error_signal(ft: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """The tracking error ``e = ft - x`` (Fig. 1) of a recording that did not store it."""
    if ft.shape != x.shape and ft.shape != x.shape[-1:]:
        raise EpisodeFormatError(
            f"e is not in the data and cannot be computed as ft - x: ft has shape {ft.shape} "
            f"and x {x.shape}; expected ft of {x.shape} or {x.shape[-1:]}"
        )
    return ft - x


def _layout(data: Mapping[str, Any], layout: str) -> str:
    """The layout asked for, or the one a file written by :meth:`Episode.save` states."""
    if layout not in LAYOUTS:
        raise EpisodeFormatError(f"layout must be one of {', '.join(LAYOUTS)}; got {layout!r}")
    if layout == "auto" and "layout" in data:
        stated = str(np.asarray(data["layout"]).reshape(-1)[0]) if np.size(data["layout"]) else ""
        if stated not in LAYOUTS[1:]:
            raise EpisodeFormatError(
                f"'layout' must be one of {', '.join(LAYOUTS[1:])}; got {stated!r}"
            )
        return stated
    return layout


def _oriented(
    arrays: dict[str, NDArray[np.float64]],
    t: NDArray[np.float64] | None,
    layout: str,
    notes: dict[str, Any],
) -> dict[str, NDArray[np.float64]]:
    """``arrays`` with 2-D signals as ``(runs, samples)``; a transposition goes into ``notes``."""
    shape = _signal("u", arrays["u"]).shape
    if len(shape) != 2:
        return arrays
    a, b = shape
    if layout == "auto":
        if t is None:
            if a > b:
                raise EpisodeFormatError(
                    f"signals have shape {shape}, which reads as {a} runs of {b} samples: "
                    "they look transposed ((samples, runs)). Give them as (runs, samples), "
                    f"or give t (shape ({b},)) to confirm the shape, or layout='samples-runs'"
                )
            layout = "runs-samples" if a < b else ""
        elif a == t.size and b == t.size:
            layout = ""
        else:
            layout = "samples-runs" if a == t.size else "runs-samples"
        if not layout:
            raise EpisodeFormatError(
                f"signals have shape {shape} and there are {a} samples: rows could be runs or "
                "samples; give layout='runs-samples' or 'samples-runs' (mlid: record another "
                "number of runs)"
            )
    if layout == "runs-samples":
        return arrays
    notes["transposed"] = f"signals stored as (samples, runs) {shape}, read as (runs, samples)"
    return {k: v.T if v.ndim == 2 else v for k, v in arrays.items()}


def _numeric(data: Mapping[str, Any], key: str, source: str) -> NDArray[np.float64]:
    """``data[key]`` as a float array; a non-numeric entry names ``source`` and ``key``."""
    try:
        return _as_float(key, data[key])
    except EpisodeFormatError as exc:
        raise EpisodeFormatError(f"{source}: {exc}") from exc


def _read_multisine(data: Mapping[str, Any], name: str, source: str) -> Multisine | None:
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


def _read_metadata(data: Mapping[str, Any], source: str) -> dict[str, Any]:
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
