"""Fly (or load) every subject x condition x trial of a protocol; resumable per cell.

A *cell* is one subject in one condition: ``protocol.trials`` trials of the same forcing
functions (Nieuwenhuizen et al. (2008), Sec. VI.A: 10 trials per condition). Simulated cells
(pilot-model and agent subjects) are written to ``OUT/cells/<subject>__<condition>.npz`` with a
``.json`` beside it that holds the cell's settings key (SHA-256 of everything that decides its
trials); an experiment started again with the same protocol loads them (``mlid reproduce``'s
resume), one whose cell settings changed is refused with the differing cell named. Recorded
cells are read from the subject's files every time.

Simulated pilot models fly :func:`agents.simulation.simulate_pilot_model` with the cell's
:class:`~mlid_env.task.TrackingTask` (scale factors, motion gain, washout, plant), every trial
its own remnant realisation with ``var(n) = r var(u)`` (Sec. V.A). Cells are flown in a
process pool (:func:`mlid.study.workers.process_pool`), one worker per core by default.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from identification.atomic import atomic_write_text
from identification.episode import Episode
from identification.pilot_model import PilotModelParameters
from mlid.experiment.protocol import Condition, ExperimentProtocol, ProtocolError, Subject

__all__ = [
    "CELL_FORMAT",
    "Cell",
    "build_task",
    "cell_key",
    "iter_cells",
    "run_cells",
    "true_parameters",
]

#: Version of the cell files; a change makes every stored cell stale.
CELL_FORMAT = 1


@dataclass(frozen=True, eq=False)
class Cell:
    """The trials of one subject in one condition.

    Attributes
    ----------
    subject, condition : str
    episode : Episode
        Signals ``(trials, samples)`` of the measurement windows.
    truth : PilotModelParameters or None
        The parameters an identification should find (pilot-model subjects without washout:
        the subject's, with ``Km`` times the motion gain, since ``Hpx`` refers to the
        aircraft's roll); ``None`` for people and agents.
    source : str
        ``"flown"``, ``"stored"`` (loaded from ``OUT/cells``) or ``"recorded"``.
    """

    subject: str
    condition: str
    episode: Episode
    truth: PilotModelParameters | None
    source: str


def _forcing(protocol: ExperimentProtocol) -> tuple[Any, Any]:
    """The unscaled target and disturbance: Table 2, or a forcing-design file."""
    from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

    spec = protocol.task.get("forcing", "paper")
    if spec == "paper":
        return PAPER_TARGET, PAPER_DISTURBANCE
    from identification.design import load_design

    design = load_design(spec)
    return design.target, design.disturbance


def build_task(protocol: ExperimentProtocol, condition: Condition) -> Any:
    """The :class:`~mlid_env.task.TrackingTask` of ``condition`` (``motion_cues=True``).

    Raises
    ------
    ProtocolError
        If the task refuses the condition (its message, with the condition named).
    """
    from mlid_env.task import TrackingTask

    target, disturbance = _forcing(protocol)
    t = protocol.task
    kw: dict[str, Any] = {
        "dt": t["dt"],
        "run_in": t["run_in"],
        "measurement_time": t["measurement_time"],
        "Kc": t["Kc"],
        "motion_cues": True,
        "target": target,
        "disturbance": disturbance,
        "target_scale": condition.target_scale,
        "disturbance_scale": condition.disturbance_scale,
        "motion_gain": condition.motion_gain,
    }
    try:
        if condition.washout is not None:
            from mlid_env.motion import Washout

            kw["washout"] = Washout(**condition.washout)
        if condition.plant is not None:
            kw["plant"] = _plant(condition.plant)
            kw.pop("Kc")
        return TrackingTask(**kw)
    except (ValueError, TypeError) as exc:
        raise ProtocolError(
            f"{protocol.source}: [conditions {condition.name!r}] cannot be flown: {exc}"
        ) from None


def _plant(spec: dict[str, Any]) -> Any:
    from mlid_env import plant

    kc = spec.get("Kc", 4.0)
    if spec["kind"] == "double-integrator":
        return plant.DoubleIntegrator(kc)
    if spec["kind"] == "integrator":
        return plant.Integrator(kc)
    return plant.IntegratorLag(kc, spec["a"])


def true_parameters(
    protocol: ExperimentProtocol, subject: Subject, condition: Condition
) -> PilotModelParameters | None:
    """What an identification of this cell should find, or ``None`` where nothing is known.

    ``Hpx`` refers to the aircraft's roll (the seed paper's ``x``), so a pilot model whose
    gain on the *felt* motion is ``Km`` shows ``motion_gain Km`` there; with a washout the
    identified ``Hpx`` lies outside the pilot-model family (no truth).
    """
    if subject.kind != "pilot-model" or condition.washout is not None:
        return None
    p = subject.parameters[condition.parameter_set]
    return dataclasses.replace(p, Km=p.Km * condition.motion_gain)


def cell_key(protocol: ExperimentProtocol, subject: Subject, condition: Condition) -> str:
    """SHA-256 of everything that decides a simulated cell's trials."""
    record = {
        "format": CELL_FORMAT,
        "trials": protocol.trials,
        "seed": protocol.seed,
        "remnant_ratio": protocol.remnant_ratio,
        "steady_state": protocol.steady_state,
        "task": protocol.task,
        "condition": dataclasses.asdict(condition),
        "subject": subject.kind,
        "parameters": (
            subject.parameters[condition.parameter_set].to_dict()
            if subject.kind == "pilot-model"
            else None
        ),
        "agent": None if subject.path is None else _file_digest(subject.path),
    }
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _seed(protocol: ExperimentProtocol, subject: Subject, condition: Condition) -> list[int]:
    """Independent, order-free remnant streams: the protocol seed and the two names."""
    return [protocol.seed, zlib.crc32(subject.name.encode()), zlib.crc32(condition.name.encode())]


def fly_cell(protocol: ExperimentProtocol, subject_name: str, condition_name: str) -> Episode:
    """The trials of one simulated cell (pilot model or agent), flown now."""
    subject = protocol.subject(subject_name)
    condition = protocol.condition(condition_name)
    task = build_task(protocol, condition)
    seed = _seed(protocol, subject, condition)
    if subject.kind == "pilot-model":
        from agents.simulation import simulate_pilot_model

        return simulate_pilot_model(
            protocol.trials,
            params=subject.parameters[condition.parameter_set],
            task=task,
            remnant_ratio=protocol.remnant_ratio,
            seed=seed,
            steady_state=protocol.steady_state,
        )
    from agents.rl.pilot import simulate_agent

    agent_seed = int(np.random.SeedSequence(seed).generate_state(1)[0])
    return simulate_agent(subject.path, protocol.trials, seed=agent_seed, task=task)


def _recorded(protocol: ExperimentProtocol, subject: Subject, condition: Condition) -> Episode:
    """The subject's trial files of ``condition`` as one episode (trials stacked)."""
    parts = []
    for path in subject.files[condition.name]:
        try:
            parts.append(Episode.load(path).stacked())
        except (ValueError, OSError) as exc:
            raise ProtocolError(f"{protocol.source}: subject {subject.name!r}: {exc}") from None
    first = parts[0]
    for path, p in zip(subject.files[condition.name], parts, strict=True):
        if p.n_samples != first.n_samples or abs(p.dt - first.dt) > 1e-12:
            raise ProtocolError(
                f"{protocol.source}: subject {subject.name!r}, condition {condition.name!r}: "
                f"{path} has {p.n_samples} samples at dt={p.dt:g} s, the first file "
                f"{first.n_samples} at dt={first.dt:g} s; trials of a cell must match"
            )
    sig = {k: np.concatenate([getattr(p, k) for p in parts]) for k in first.signals()}
    return dataclasses.replace(first, **sig)


def _paths(out: Path, subject: str, condition: str) -> tuple[Path, Path]:
    stem = out / "cells" / f"{subject}__{condition}"
    return stem.with_suffix(".npz"), stem.with_suffix(".json")


def _stored(out: Path, protocol: ExperimentProtocol, s: Subject, c: Condition) -> Episode | None:
    """The stored cell if its key matches; ``None`` if absent; refused if it differs."""
    npz, meta = _paths(out, s.name, c.name)
    if not meta.is_file() or not npz.is_file():
        return None
    try:
        record = json.loads(meta.read_text())
    except (OSError, json.JSONDecodeError):
        return None  # a killed writer's leftover: fly it again
    if record.get("key") != cell_key(protocol, s, c):
        raise ProtocolError(
            f"{out}: cell {s.name}/{c.name} was flown with other settings (key "
            f"{str(record.get('key'))[:12]}...); use another --out or remove {out / 'cells'}"
        )
    return Episode.load(npz)


def _store(out: Path, protocol: ExperimentProtocol, s: Subject, c: Condition, ep: Episode) -> None:
    npz, meta = _paths(out, s.name, c.name)
    npz.parent.mkdir(parents=True, exist_ok=True)
    ep.save(npz)
    record = {"key": cell_key(protocol, s, c), "subject": s.name, "condition": c.name}
    atomic_write_text(meta, json.dumps(record, indent=1))  # last: the cell is complete


def run_cells(
    protocol: ExperimentProtocol,
    out: str | Path | None = None,
    *,
    workers: int | None = None,
    progress: bool = False,
) -> list[Cell]:
    """Every cell of ``protocol``, flown, loaded from ``out/cells`` or read from files.

    Parameters
    ----------
    protocol : ExperimentProtocol
    out : path, optional
        The experiment's folder; simulated cells are stored in ``out/cells`` and loaded from
        there when their key matches. Without it nothing is stored.
    workers : int, optional
        Processes flying cells (default: one per core, at most the cells to fly; 1 flies
        in this process).
    progress : bool
        A tqdm bar over the cells to fly.

    Returns
    -------
    list of Cell
        Subject-major, in the protocol's order.
    """
    out_dir = None if out is None else Path(out)
    cells: dict[tuple[str, str], tuple[Episode, str]] = {}
    todo = []
    for s, c in _pairs(protocol):
        if s.kind == "recorded":
            cells[(s.name, c.name)] = (_recorded(protocol, s, c), "recorded")
            continue
        stored = None if out_dir is None else _stored(out_dir, protocol, s, c)
        if stored is not None:
            cells[(s.name, c.name)] = (stored, "stored")
        else:
            todo.append((s, c))
    for (s, c), ep in _fly_all(protocol, todo, workers, progress):
        if out_dir is not None:
            _store(out_dir, protocol, s, c, ep)
        cells[(s.name, c.name)] = (ep, "flown")
    result = []
    for s, c in _pairs(protocol):
        ep, source = cells[(s.name, c.name)]
        result.append(Cell(s.name, c.name, ep, true_parameters(protocol, s, c), source))
    return result


def iter_cells(protocol: ExperimentProtocol) -> Iterator[tuple[Subject, Condition]]:
    """Subject x condition pairs in the protocol's order."""
    yield from _pairs(protocol)


def _pairs(protocol: ExperimentProtocol) -> list[tuple[Subject, Condition]]:
    return [(s, c) for s in protocol.subjects for c in protocol.conditions]


def _fly_all(
    protocol: ExperimentProtocol,
    todo: list[tuple[Subject, Condition]],
    workers: int | None,
    progress: bool,
) -> Iterator[tuple[tuple[Subject, Condition], Episode]]:
    """Fly ``todo`` (serially or in a process pool), yielding each cell as it lands."""
    import os

    if not todo:
        return
    for _, c in todo:
        build_task(protocol, c)  # refuse a bad condition before any work
    n = min(len(todo), workers if workers is not None else (os.cpu_count() or 1))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc="experiment cells", unit="cell")
    try:
        if n <= 1:
            for s, c in todo:
                yield (s, c), fly_cell(protocol, s.name, c.name)
                if bar is not None:
                    bar.update(1)
            return
        import concurrent.futures as cf

        from mlid.study.workers import process_pool

        with process_pool(n) as pool:
            futures = {pool.submit(fly_cell, protocol, s.name, c.name): (s, c) for s, c in todo}
            for fut in cf.as_completed(futures):
                yield futures[fut], fut.result()
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
