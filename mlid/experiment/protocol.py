"""The experiment protocol: a TOML file read with :mod:`tomllib` and checked once.

An experiment as Nieuwenhuizen et al. (2008), Sec. VI.A, runs it: subjects fly every
condition several times (trials); the trials of one subject and condition (a *cell*) are
averaged in the time domain before identification (Sec. III.D). A protocol file names all of
it:

.. code-block:: toml

    [experiment]
    name = "sec6"
    trials = 10              # per subject and condition
    seed = 0                 # remnant seeds of the simulated subjects
    recipe = "default"       # identification recipe: "default", "paper" or a .json path
    remnant_ratio = 0.1      # var(n) / var(u) of the simulated pilot models (Sec. V.A)
    bj_trials = 1            # single trials per cell also identified with Box-Jenkins
    figure_subject = "S1"    # Fig. 16: one subject, one condition
    figure_condition = "DR"

    [recipe]                 # optional: fields of the recipe replacing the named one's
    max_order = 12           # (identification.recipe.IdentificationSettings)

    [task]                   # shared by every condition
    dt = 0.01                # [s]
    run_in = 8.08            # [s]
    Kc = 4.0                 # gain of Hc = Kc / s^2
    forcing = "paper"        # Table 2, or a forcing-design file (identification.design)

    [[conditions]]
    name = "DR"                              # disturbance task, reduced motion
    target_scale = 0.5                       # ft x 0.5 (the disturbance task)
    disturbance_scale = 1.0
    motion_gain = 0.5                        # motion felt / aircraft roll
    parameter_set = "reduced"                # the subjects' parameters in this condition
    factors = { task = "disturbance", motion = "reduced" }

    [[subjects]]
    name = "S1"
    kind = "pilot-model"                     # or "recorded" (files), "agent" (an RL zip)
    [subjects.parameters.reduced]            # the seven fitted parameters of Fig. 5
    Kv = 0.24
    ...

Subjects of kind ``"recorded"`` give ``files = { DR = "data/S1/DR/*.npz", ... }``: a glob per
condition (relative to the protocol's folder), each file an :class:`~identification.episode.
Episode` of one or more trials. Kind ``"agent"`` gives ``path = "agent.zip"`` (a file of
:mod:`agents.rl`).

Every error is a :class:`ProtocolError` that names the file, the table and the key.
"""

from __future__ import annotations

import dataclasses
import glob
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from identification.errors import InputError
from identification.pilot_model import FIT_PARAMETER_NAMES, PilotModelParameters

__all__ = [
    "KINDS",
    "Condition",
    "ExperimentProtocol",
    "ProtocolError",
    "Subject",
    "load_protocol",
]

#: The kinds of subject a protocol may name.
KINDS = ("pilot-model", "recorded", "agent")

_EXPERIMENT_KEYS = {
    "name": str,
    "trials": int,
    "seed": int,
    "recipe": str,
    "remnant_ratio": float,
    "steady_state": bool,
    "bj_trials": int,
    "figure_subject": str,
    "figure_condition": str,
}
_TASK_KEYS = {"dt": float, "run_in": float, "measurement_time": float, "Kc": float, "forcing": str}
_CONDITION_KEYS = {
    "name": str,
    "target_scale": float,
    "disturbance_scale": float,
    "motion_gain": float,
    "washout": dict,
    "plant": dict,
    "parameter_set": str,
    "factors": dict,
}
_SUBJECT_KEYS = {"name": str, "kind": str, "parameters": dict, "files": dict, "path": str}
_PARAMETER_KEYS = (*FIT_PARAMETER_NAMES, "tau_v1", "tau_v2")
_WHAT = {int: "an integer", float: "a number", str: "a string", bool: "true or false",
         dict: "a table"}  # fmt: skip


class ProtocolError(InputError):
    """A protocol file that cannot be run (message: the file, the table, the key)."""


@dataclass(frozen=True)
class Condition:
    """One experimental condition (Sec. VI.A: task by motion).

    Attributes
    ----------
    name : str
    target_scale, disturbance_scale : float
        Factors on the forcing functions' amplitudes [-] (the disturbance task: target x 0.5).
    motion_gain : float
        Motion felt over the aircraft's roll [-] (1 full, 0.5 half, 0 none).
    washout : dict or None
        ``{order, gain, break_omega}`` of a high-pass motion filter (``break_omega`` [rad/s]).
    plant : dict or None
        ``{kind, Kc, a}``: ``"double-integrator"`` (default), ``"integrator"``,
        ``"integrator-lag"``.
    parameter_set : str
        The name of the subjects' parameter table used in this condition.
    factors : dict of str to str
        Levels of the experiment's factors (``{"task": "disturbance", "motion": "full"}``).
    """

    name: str
    target_scale: float = 1.0
    disturbance_scale: float = 1.0
    motion_gain: float = 1.0
    washout: dict[str, float] | None = None
    plant: dict[str, Any] | None = None
    parameter_set: str = ""
    factors: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Subject:
    """One subject: a pilot model, recorded trial files, or an RL agent.

    Attributes
    ----------
    name : str
    kind : {"pilot-model", "recorded", "agent"}
    parameters : dict of str to PilotModelParameters
        Per parameter set (pilot-model subjects).
    files : dict of str to list of Path
        Per condition, the trial files matched by its glob (recorded subjects).
    path : Path or None
        The agent zip (agent subjects).
    """

    name: str
    kind: str
    parameters: dict[str, PilotModelParameters] = field(default_factory=dict)
    files: dict[str, list[Path]] = field(default_factory=dict)
    path: Path | None = None


@dataclass(frozen=True)
class ExperimentProtocol:
    """A checked protocol (see the module notes for the file).

    Attributes
    ----------
    source : Path
        The protocol file.
    name : str
    trials : int
        Trials per subject and condition.
    seed : int
    recipe : str
        ``"default"``, ``"paper"`` or the path of a recipe ``.json``.
    recipe_changes : dict
        Fields of :class:`~identification.recipe.IdentificationSettings` that replace the
        named recipe's (the ``[recipe]`` table); :meth:`identification_recipe` applies them.
    remnant_ratio : float
        ``var(n) / var(u)`` of the simulated pilot models [-].
    steady_state : bool
        Simulated trials start in the periodic steady state (else from rest after ``run_in``).
    bj_trials : int
        Single trials per cell identified with Box-Jenkins too (0: none).
    task : dict
        ``dt`` [s], ``run_in`` [s], ``measurement_time`` [s] or None, ``Kc``, ``forcing``.
    conditions : tuple of Condition
    subjects : tuple of Subject
    figure_subject, figure_condition : str
        The cell of Fig. 16.
    """

    source: Path
    name: str
    trials: int
    seed: int
    recipe: str
    remnant_ratio: float
    steady_state: bool
    bj_trials: int
    task: dict[str, Any]
    conditions: tuple[Condition, ...]
    subjects: tuple[Subject, ...]
    figure_subject: str
    figure_condition: str
    recipe_changes: dict[str, Any] = field(default_factory=dict)

    def identification_recipe(self) -> Any:
        """The recipe the cells are identified with: ``recipe`` with ``recipe_changes``.

        Raises
        ------
        ProtocolError
            If the named recipe cannot be loaded or a change is refused (its message).
        """
        from identification.recipe import IdentificationSettings, RecipeError, load_recipe

        try:
            base = load_recipe(self.recipe)
        except RecipeError as exc:
            raise ProtocolError(f"{self.source}: [experiment] recipe: {exc}") from None
        recipe = base
        if self.recipe_changes:
            record = base.to_dict()
            for key, value in self.recipe_changes.items():
                # A sub-table ([recipe.fit]) changes the named recipe's fields in it, not all.
                old = record.get(key)
                both = isinstance(old, dict) and isinstance(value, dict)
                record[key] = {**old, **value} if both else value
            try:
                recipe = IdentificationSettings.from_dict(record, source=f"{self.source}: [recipe]")
            except RecipeError as exc:
                raise ProtocolError(str(exc)) from None
        missing = [m for m in ("fc", "arx") if m not in recipe.methods]
        if missing:
            raise ProtocolError(
                f"{self.source}: the recipe's methods must include fc and arx (the experiment "
                f"identifies and fits both); missing {missing}"
            )
        return recipe

    def condition(self, name: str) -> Condition:
        """The condition called ``name``."""
        for c in self.conditions:
            if c.name == name:
                return c
        raise ProtocolError(f"{self.source}: no condition {name!r}")

    def subject(self, name: str) -> Subject:
        """The subject called ``name``."""
        for s in self.subjects:
            if s.name == name:
                return s
        raise ProtocolError(f"{self.source}: no subject {name!r}")

    def replace(self, **changes: Any) -> ExperimentProtocol:
        """A copy with ``changes`` (e.g. fewer ``trials`` for a quick look)."""
        return dataclasses.replace(self, **changes)


# ----------------------------------------------------------------------------- checks
def _fail(source: Path, where: str, message: str) -> ProtocolError:
    return ProtocolError(f"{source}: [{where}] {message}")


def _checked_table(
    source: Path, where: str, table: Any, keys: dict[str, type], required: tuple[str, ...] = ()
) -> dict[str, Any]:
    """``table`` with every key known and of its type (ints accepted for floats)."""
    if not isinstance(table, dict):
        raise _fail(source, where, f"must be a table; got {type(table).__name__}")
    for key, value in table.items():
        if key not in keys:
            raise _fail(source, where, f"unknown key {key!r}; expected one of {sorted(keys)}")
        want = keys[key]
        ok = isinstance(value, want) and not (want is int and isinstance(value, bool))
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            ok = True
        if not ok:
            raise _fail(source, where, f"{key} must be {_WHAT[want]}; got {value!r}")
        if want is float and not math.isfinite(value):
            raise _fail(source, where, f"{key} must be finite; got {value}")
    for key in required:
        if key not in table:
            raise _fail(source, where, f"missing key {key!r}")
    return {k: float(v) if keys[k] is float else v for k, v in table.items()}


def _in_range(source: Path, where: str, key: str, value: float, low: float, high: float) -> None:
    if not low <= value <= high:
        raise _fail(source, where, f"{key} must be in [{low:g}, {high:g}]; got {value:g}")


def _condition(source: Path, i: int, table: Any) -> Condition:
    where = f"conditions {i + 1}"
    t = _checked_table(source, where, table, _CONDITION_KEYS, ("name",))
    where = f"conditions {t['name']!r}"
    for key in ("target_scale", "disturbance_scale"):
        if key in t and not t[key] > 0:
            raise _fail(source, where, f"{key} must be > 0; got {t[key]:g}")
    _in_range(source, where, "motion_gain", t.get("motion_gain", 1.0), 0.0, 2.0)
    if "washout" in t:
        _checked_table(
            source,
            f"{where} washout",
            t["washout"],
            {"order": int, "gain": float, "break_omega": float},
            ("order", "gain", "break_omega"),
        )
        if t["washout"]["order"] not in (1, 2):
            raise _fail(source, where, f"washout order must be 1 or 2; got {t['washout']['order']}")
    if "plant" in t:
        p = _checked_table(
            source, f"{where} plant", t["plant"], {"kind": str, "Kc": float, "a": float}, ("kind",)
        )
        kinds = ("double-integrator", "integrator", "integrator-lag")
        if p["kind"] not in kinds:
            raise _fail(source, f"{where} plant", f"kind must be one of {kinds}; got {p['kind']!r}")
        if p["kind"] == "integrator-lag" and "a" not in p:
            raise _fail(source, f"{where} plant", "an integrator-lag needs 'a' [rad/s]")
        t["plant"] = p
    factors = t.get("factors", {})
    for k, v in factors.items():
        if not isinstance(v, str):
            raise _fail(source, f"{where} factors", f"level of {k!r} must be a string; got {v!r}")
    t.setdefault("parameter_set", t["name"])
    return Condition(**t)


def _parameters(source: Path, where: str, sets: Any) -> dict[str, PilotModelParameters]:
    if not isinstance(sets, dict) or not sets:
        raise _fail(source, where, "parameters must be a table of parameter sets")
    base = sets.get("all", {})
    out = {}
    for name, values in sets.items():
        if name == "all":
            continue
        w = f"{where} parameters.{name}"
        given = {**base, **values} if isinstance(values, dict) else values
        t = _checked_table(source, w, given, dict.fromkeys(_PARAMETER_KEYS, float))
        missing = [k for k in FIT_PARAMETER_NAMES if k not in t]
        if missing:
            raise _fail(source, w, f"missing the parameters {missing}")
        try:
            out[name] = PilotModelParameters(**t)
        except (ValueError, TypeError) as exc:
            raise _fail(source, w, str(exc)) from None
    return out


def _subject(source: Path, i: int, table: Any, conditions: tuple[Condition, ...]) -> Subject:
    t = _checked_table(source, f"subjects {i + 1}", table, _SUBJECT_KEYS, ("name", "kind"))
    where = f"subjects {t['name']!r}"
    if t["kind"] not in KINDS:
        raise _fail(source, where, f"kind must be one of {KINDS}; got {t['kind']!r}")
    base = source.parent
    if t["kind"] == "pilot-model":
        if "parameters" not in t:
            raise _fail(source, where, "a pilot-model subject needs [subjects.parameters.<set>]")
        params = _parameters(source, where, t["parameters"])
        for c in conditions:
            if c.parameter_set not in params:
                raise _fail(
                    source,
                    where,
                    f"no parameter set {c.parameter_set!r} (condition {c.name!r}); "
                    f"has {sorted(params)}",
                )
        return Subject(t["name"], "pilot-model", parameters=params)
    if t["kind"] == "recorded":
        files = t.get("files")
        if not isinstance(files, dict):
            raise _fail(source, where, "a recorded subject needs files = { CONDITION = 'glob' }")
        found = {}
        for c in conditions:
            pattern = files.get(c.name)
            if not isinstance(pattern, str):
                raise _fail(source, f"{where} files", f"no glob (string) for condition {c.name!r}")
            full = pattern if Path(pattern).is_absolute() else str(base / pattern)
            matched = sorted(Path(p) for p in glob.glob(full))
            if not matched:
                raise _fail(source, f"{where} files", f"{c.name} = {pattern!r} matches no file")
            found[c.name] = matched
        return Subject(t["name"], "recorded", files=found)
    if "path" not in t:
        raise _fail(source, where, "an agent subject needs path = 'agent.zip'")
    path = Path(t["path"]) if Path(t["path"]).is_absolute() else base / t["path"]
    if not path.is_file():
        raise _fail(source, where, f"path {t['path']!r}: no such file")
    return Subject(t["name"], "agent", path=path)


def _unique(source: Path, what: str, names: list[str]) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise _fail(source, what, f"the name {n!r} is used twice")
        if not n or any(ch in n for ch in "/\\ ") or n.startswith("."):
            raise _fail(source, what, f"name {n!r}: use letters, digits, '-' or '_'")
        seen.add(n)


def load_protocol(path: str | Path) -> ExperimentProtocol:
    """Read and check an experiment protocol (TOML; see the module notes).

    Parameters
    ----------
    path : str or Path
        The ``.toml`` file. Relative paths inside it (recipe, forcing design, trial globs,
        agent) are taken from its folder.

    Returns
    -------
    ExperimentProtocol

    Raises
    ------
    ProtocolError
        For a missing or unreadable file, invalid TOML, an unknown key, a value of the wrong
        type or range, duplicate names, a subject without what its kind needs.
    """
    source = Path(path)
    if not source.is_file():
        raise ProtocolError(f"{source}: no such protocol file")
    try:
        data = tomllib.loads(source.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ProtocolError(f"{source}: not a valid TOML file ({exc})") from None
    unknown = set(data) - {"experiment", "recipe", "task", "conditions", "subjects"}
    if unknown:
        raise _fail(source, "top level", f"unknown tables {sorted(unknown)}")
    exp = _checked_table(source, "experiment", data.get("experiment", {}), _EXPERIMENT_KEYS)
    task = _checked_table(source, "task", data.get("task", {}), _TASK_KEYS)
    if exp.get("trials", 10) < 1:
        raise _fail(source, "experiment", f"trials must be >= 1; got {exp['trials']}")
    if exp.get("bj_trials", 0) < 0:
        raise _fail(source, "experiment", f"bj_trials must be >= 0; got {exp['bj_trials']}")
    _in_range(source, "experiment", "remnant_ratio", exp.get("remnant_ratio", 0.1), 0.0, 0.9)
    for key in ("dt", "Kc"):
        if key in task and not task[key] > 0:
            raise _fail(source, "task", f"{key} must be > 0; got {task[key]:g}")
    conds = data.get("conditions")
    if not isinstance(conds, list) or not conds:
        raise _fail(source, "conditions", "the protocol needs at least one [[conditions]]")
    conditions = tuple(_condition(source, i, c) for i, c in enumerate(conds))
    _unique(source, "conditions", [c.name for c in conditions])
    subs = data.get("subjects")
    if not isinstance(subs, list) or not subs:
        raise _fail(source, "subjects", "the protocol needs at least one [[subjects]]")
    subjects = tuple(_subject(source, i, s, conditions) for i, s in enumerate(subs))
    _unique(source, "subjects", [s.name for s in subjects])
    recipe = exp.get("recipe", "default")
    if recipe not in ("default", "paper") and not Path(recipe).is_absolute():
        recipe = str(source.parent / recipe)
    forcing = task.get("forcing", "paper")
    if forcing != "paper" and not Path(forcing).is_absolute():
        task["forcing"] = str(source.parent / forcing)
    changes = data.get("recipe", {})
    if not isinstance(changes, dict):
        raise _fail(source, "recipe", f"must be a table; got {type(changes).__name__}")
    fig_s = exp.get("figure_subject", subjects[0].name)
    fig_c = exp.get("figure_condition", conditions[0].name)
    if fig_s not in [s.name for s in subjects]:
        raise _fail(source, "experiment", f"figure_subject {fig_s!r} is not a subject")
    if fig_c not in [c.name for c in conditions]:
        raise _fail(source, "experiment", f"figure_condition {fig_c!r} is not a condition")
    protocol = ExperimentProtocol(
        source=source,
        name=exp.get("name", source.stem),
        trials=exp.get("trials", 10),
        seed=exp.get("seed", 0),
        recipe=recipe,
        remnant_ratio=exp.get("remnant_ratio", 0.1),
        steady_state=exp.get("steady_state", True),
        bj_trials=exp.get("bj_trials", 0),
        task={"dt": 0.01, "run_in": 8.08, "measurement_time": None, "Kc": 4.0, **task},
        conditions=conditions,
        subjects=subjects,
        figure_subject=fig_s,
        figure_condition=fig_c,
        recipe_changes=dict(changes),
    )
    protocol.identification_recipe()  # refuse a bad recipe or change now, not after the flights
    return protocol
