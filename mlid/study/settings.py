"""What defines a Monte Carlo study (Sec. V of the seed paper), and its fixed references."""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from identification.errors import InputError
from identification.jsonio import dumps
from identification.pilot_model import PilotModelParameters
from identification.recipe import IdentificationSettings
from mlid_env.task import TrackingTask

__all__ = [
    "DENSE_OMEGA",
    "STUDY_TASK",
    "TRUE_THETA",
    "StudyError",
    "StudySettings",
    "StudyWarning",
]

#: Dense grid [rad/s] for the continuous estimates (crossover and phase margin of ARX and of
#: the fitted models).
DENSE_OMEGA = np.logspace(np.log10(0.2), np.log10(25.0), 240)

#: The paper's condition with ample control authority: the pilot model's control is the same
#: for any ``max_control`` (actions are ``u / max_control``), only the clipping bound moves,
#: so high remnant ratios of the sweep (``r`` up to 0.9) are never clipped.
STUDY_TASK = TrackingTask(motion_cues=True, max_control=10.0)

#: The simulated pilot's fitted parameters (Table 1 of the seed paper), in
#: :data:`identification.pilot_model.FIT_PARAMETER_NAMES` order.
TRUE_THETA = PilotModelParameters().fit_vector()


class StudyError(InputError):
    """A study cannot start or resume with the given settings or directory."""


class StudyWarning(UserWarning):
    """Something in a study's directory was repaired (an unreadable chunk computed again)."""


#: The settings that do not decide a chunk's numbers once the ARX orders are held (they only
#: choose the orders), left out of :meth:`StudySettings.key`.
_NOT_IN_KEY = ("order_selection_runs",)


@dataclass(frozen=True)
class StudySettings:
    """Everything that defines a Monte Carlo study (and is checked on resume).

    Attributes
    ----------
    runs : int
        Number of runs (>= 2; 10,000 in the paper).
    seed : int
        Seed of the study; chunk ``i`` draws its remnants from ``default_rng([seed, i])``.
    remnant_ratio : float
        ``r`` in [0, 0.9] (0.1 in the paper), see ``remnant_definition``.
    remnant_definition : str
        ``"n"`` (``var(n) = r var(u)``) or ``"contribution"`` (``var(u_n) = r var(u)``).
    chunk_size : int
        Runs per chunk.
    arx_orders : tuple of int or None
        ``(na, nb_e, nb_x, nk_e, nk_x)`` at ``arx_rate``; ``None`` chooses them by FPE pooled
        over the first ``order_selection_runs`` runs
        (:func:`mlid.study.orders.choose_arx_orders`).
    arx_rate : float
        Sample rate [Hz] the ARX identification resamples to (Sec. IV.D).
    order_selection_runs : int
        Runs searched for the ARX orders.
    steady_state : bool
        Start every run in the periodic steady state (default); ``False`` flies the
        experiment's 8.08 s run-in from rest, whose transient biases the low frequencies.
    recipe : str or mapping
        The identification recipe (:mod:`identification.recipe`): a name (``"paper"``, the
        default, or ``"default"``) or a recipe record (:meth:`IdentificationSettings.to_dict`).
        The study's ``arx_rate``, ``arx_orders`` and ``order_selection_runs`` replace the
        recipe's ``arx_rate``, ``arx_orders`` and ``selection_runs``
        (:meth:`identification_settings`), so that the recipe recorded is the one used.
    """

    runs: int = 10_000
    seed: int = 0
    remnant_ratio: float = 0.1
    remnant_definition: str = "n"
    chunk_size: int = 1000
    arx_orders: tuple[int, ...] | None = None
    arx_rate: float = 10.0
    order_selection_runs: int = 10
    steady_state: bool = True
    recipe: Any = "paper"

    def __post_init__(self) -> None:
        if isinstance(self.runs, bool) or not isinstance(self.runs, (int, np.integer)):
            raise StudyError(f"runs must be an integer; got {self.runs!r}")
        if self.runs < 2:
            raise StudyError(f"a Monte Carlo study needs runs >= 2; got {self.runs}")
        if not isinstance(self.remnant_ratio, (int, float)) or not 0 <= self.remnant_ratio <= 0.9:
            raise StudyError(f"remnant ratio must be in [0, 0.9]; got {self.remnant_ratio!r}")
        if self.remnant_definition not in ("n", "contribution"):
            raise StudyError(
                f"remnant_definition must be 'n' or 'contribution'; got {self.remnant_definition!r}"
            )
        if self.chunk_size < 1:
            raise StudyError(f"chunk_size must be >= 1; got {self.chunk_size}")
        if self.arx_orders is not None:
            object.__setattr__(self, "arx_orders", tuple(int(v) for v in self.arx_orders))
        self.identification_settings()  # a bad recipe is refused now, not in a worker

    def identification_settings(self) -> IdentificationSettings:
        """The recipe every run of the study is identified with (see ``recipe``).

        Raises
        ------
        StudyError
            For an unknown recipe name or a malformed record.
        """
        from identification.recipe import RecipeError, load_recipe

        try:
            if isinstance(self.recipe, str):
                base = load_recipe(self.recipe)
            else:
                base = IdentificationSettings.from_dict(self.recipe, source="study recipe")
            return base.replace(
                arx_rate=float(self.arx_rate),
                arx_orders=self.arx_orders,
                selection_runs=int(self.order_selection_runs),
            )
        except RecipeError as exc:
            raise StudyError(f"study recipe: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain JSON values (``arx_orders`` a list or ``None``)."""
        d = dataclasses.asdict(self)
        d["arx_orders"] = None if self.arx_orders is None else list(self.arx_orders)
        d["recipe"] = self.recipe if isinstance(self.recipe, str) else dict(self.recipe)
        return d

    def decisive(self, arx_orders: Sequence[int]) -> dict[str, Any]:
        """The settings that decide the study's numbers, with the ARX orders held for it.

        Plain JSON values in a canonical form (integers as ``int``, ratios and rates as
        ``float``), so equal studies give equal dicts whichever types they were given in.

        Parameters
        ----------
        arx_orders : sequence of int
            ``(na, nb_e, nb_x, nk_e, nk_x)`` held for every run (chosen or given).
        """
        d = {k: v for k, v in self.to_dict().items() if k not in _NOT_IN_KEY}
        d.update(
            runs=int(self.runs),
            seed=int(self.seed),
            chunk_size=int(self.chunk_size),
            remnant_ratio=float(self.remnant_ratio),
            arx_rate=float(self.arx_rate),
            steady_state=bool(self.steady_state),
            arx_orders=[int(v) for v in arx_orders],
            recipe=self.identification_settings().replace(arx_orders=None).to_dict(),
        )
        return dict(sorted(d.items()))

    def key(self, arx_orders: Sequence[int]) -> str:
        """The study's settings key: sha256 (hex) of :meth:`decisive` as canonical JSON.

        Every chunk file carries it; a chunk with another key belongs to another study.

        Parameters
        ----------
        arx_orders : sequence of int
            ``(na, nb_e, nb_x, nk_e, nk_x)`` held for every run.
        """
        canonical = dumps(self.decisive(arx_orders), indent=None)
        return hashlib.sha256(canonical.encode()).hexdigest()

    @property
    def n_chunks(self) -> int:
        """Number of chunks, the last one possibly shorter."""
        return -(-self.runs // self.chunk_size)

    def chunk_runs(self, i: int) -> int:
        """Runs in chunk ``i``.

        Parameters
        ----------
        i : int
            Chunk index, ``0 <= i < n_chunks``.
        """
        return min(self.chunk_size, self.runs - i * self.chunk_size)
