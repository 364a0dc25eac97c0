r"""Identify several pilots exactly alike and compare them (``mlid compare``).

Whoever flew the runs -- the multichannel pilot model, an RL agent, a person in a simulator --
every pilot goes through the same steps (:func:`~mlid.compare.identify.identify_pilot`):

1. RMS of the error ``e`` [rad] and of the control ``u`` [control unit] over all runs and
   samples (the runs as flown, before averaging).
2. The runs are averaged in the time domain (Sec. III.D) and identified by
   :func:`identification.pipeline.identify` with the comparison's recipe
   (:class:`~identification.recipe.IdentificationSettings`; the default recipe unless one is
   given, used with ``average=True``, :func:`~mlid.compare.identify.compare_recipe`): Fourier
   coefficients (FC, Sec. III) and a MISO ARX model (Sec. IV) at the same detected input
   frequencies, the ARX working rate, anti-aliasing filter and structure (orders and
   delays, stable models only by default) chosen by the recipe for each pilot. The ARX
   estimate compare reports is exactly ``identify(episode, recipe).arx.estimate``. For the
   crossover and the Bode plot the same ARX model is also evaluated on a dense grid: the
   recipe's when it asks for one (``frequencies="dense"``), else compare's own
   (:data:`DENSE_POINTS` log-spaced points up to 0.99 times the model's Nyquist frequency,
   Eqs. 13-17 of the model's parameters; no second fit).
3. The pilot model (Fig. 5) is fitted to the ARX estimate at the input frequencies, weighted
   by its standard deviations, with the recipe's fit settings (:func:`fit_pilot_model`) and
   the CRLB of Eq. (A4).
4. Crossover frequency and phase margin of ``Hpe Hc`` and ``Hpx Hc`` (``Hc = Kc / s^2``) from
   the ARX estimate on the dense grid, from the fitted model and from the FC points
   (:func:`crossover`, :func:`crossover_of`). A crossover outside the band of the input
   frequencies is flagged *extrapolated*: no data constrain the estimate there.
5. Is ``Hpx`` significantly non-zero? With ``z_k = |Hpx(omega_k)| / sigma_|Hpx|(omega_k)`` at
   the input frequencies (Eqs. 7 and 16), ``Hpx`` counts as non-zero when ``z_k > 2`` at at
   least half of them in the FC *and* in the ARX estimate (in either, if only one exists).
   Both are asked because the ARX estimate's errors are correlated over frequency: for a
   pilot without motion feedback (the pilot model with ``Km = 0``, 20 runs, r = 0.1, seeds
   0-14) its closed-loop bias at the lowest frequencies put ``z_k > 2`` at 0-62 % of the
   frequencies, FC at 8-42 %, the two together at most 42 %; with motion feedback (Table 1,
   seeds 0-4) both gave 83-100 %.
6. Do FC and ARX agree within their confidence bands? The fraction of input frequencies with

   .. math::

       |\hat H_{FC}(\omega_k) - \hat H_{ARX}(\omega_k)| \le
       2 \sqrt{\sigma^2_{|H|, FC}(\omega_k) + \sigma^2_{|H|, ARX}(\omega_k)},

   per response, with the magnitude standard deviations of Eqs. (5), (7) and (16).

The comparison records its recipe (``to_dict`` and ``key``) in ``settings`` and at the top
of ``compare.json`` (which :func:`~identification.recipe.load_recipe` reads back, so
``mlid compare --recipe DIR/compare.json`` repeats a comparison's recipe). Orders or a rate
of one's own go into the recipe: ``recipe=IdentificationSettings.default().replace(
arx_orders=(8, 8, 8, 3, 2), arx_rate=10.0)``.

Failures. A pilot whose data cannot be identified as asked -- a step that raises one of the
project's errors (:class:`~identification.errors.MlidError`), such as runs with different
forcing functions (:class:`ForcingMismatchError`), or an unstable ARX model (flag
``"unstable"``: its estimates are NaN, shown as ``unstable``, never as numbers, and no fit
or ARX crossover is derived from it) -- is marked ``status: failed`` with the
``reason`` in the table, ``compare.json`` and ``compare.md``; the later steps that need the
failed step's result are skipped and the other pilots are still compared. Any other exception
is a bug and propagates. Results that exist but should not be trusted (fitted parameters on
their bounds, a singular CRLB, no crossover, an extrapolated crossover) are listed in
``warnings``.

Modules: :mod:`~mlid.compare.identify` (one pilot's steps), :mod:`~mlid.compare.pilot` (its
result), :mod:`~mlid.compare.comparison` (all pilots: table, Markdown, JSON, Bode overlay).
``mlid compare A.npz B.npz ... --out DIR [--labels a,b] [--recipe NAME|FILE.json]``
(:mod:`mlid.cli.compare`) writes
``DIR/compare.md``, ``DIR/compare.json`` and ``DIR/bode.png``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from identification.episode import Episode
from identification.pilot_model import KC_DEFAULT
from identification.recipe import IdentificationSettings
from mlid.compare.comparison import FILES, PilotComparison, format_value
from mlid.compare.identify import (
    DENSE_POINTS,
    CompareError,
    ForcingMismatchError,
    check_Kc,
    compare_recipe,
    identify_pilot,
)
from mlid.compare.pilot import AGREEMENT_Z, SIGNIFICANCE_Z, PilotIdentification

__all__ = [
    "AGREEMENT_Z",
    "DENSE_POINTS",
    "FILES",
    "SIGNIFICANCE_Z",
    "CompareError",
    "ForcingMismatchError",
    "PilotComparison",
    "PilotIdentification",
    "compare_pilots",
    "compare_recipe",
    "format_value",
    "identify_pilot",
]


def _load(item: Any, index: int, columns: Any = None) -> tuple[Episode, str]:
    if isinstance(item, Episode):
        return item, "in-memory"
    if isinstance(item, (str, os.PathLike)):
        return Episode.load(item, columns=columns), str(item)
    raise TypeError(
        f"episodes[{index}] must be an Episode or a path to an episode file; "
        f"got {type(item).__name__}"
    )


def _default_label(item: Any, episode: Episode, index: int) -> str:
    if isinstance(item, (str, os.PathLike)):
        return Path(item).stem
    pilot = episode.metadata.get("pilot")
    return str(pilot) if pilot else f"pilot {index + 1}"


def _unique(defaults: list[str]) -> list[str]:
    """Equal default labels told apart: ``"rl_agent"``, ``"rl_agent #2"``."""
    out: list[str] = []
    for lab in defaults:
        n = sum(1 for o in out if o == lab or o.startswith(lab + " #"))
        out.append(lab if n == 0 else f"{lab} #{n + 1}")
    return out


def _check_labels(given: Sequence[str] | None, n_pilots: int) -> list[str] | None:
    if given is None:
        return None
    if isinstance(given, str):
        raise CompareError("labels must be a sequence of strings, not one string")
    labels = list(given)
    if len(labels) != n_pilots:
        raise CompareError(
            f"{len(labels)} label(s) for {n_pilots} pilot(s); give one label per pilot"
        )
    bad = [lab for lab in labels if not isinstance(lab, str) or not lab.strip()]
    if bad:
        raise CompareError(f"labels must be non-empty strings; got {bad!r}")
    labels = [lab.strip() for lab in labels]
    dup = sorted({lab for lab in labels if labels.count(lab) > 1})
    if dup:
        raise CompareError(f"labels must be unique; {dup} appear more than once")
    return labels


#: Keyword arguments of earlier versions, now fields of the recipe.
_REMOVED = {
    "arx_orders": "recipe=IdentificationSettings.default().replace(arx_orders=...)",
    "arx_rate": "recipe=IdentificationSettings.default().replace(arx_rate=...)",
    "fit_settings": "recipe=IdentificationSettings.default().replace(fit=...)",
}


def _refuse_removed(removed: dict[str, Any]) -> None:
    for name in removed:
        if name in _REMOVED:
            raise CompareError(
                f"compare_pilots no longer takes {name}=: the recipe decides it; use "
                f"{_REMOVED[name]}"
            )
        raise TypeError(f"compare_pilots() got an unexpected keyword argument {name!r}")


def compare_pilots(
    episodes: Sequence[Episode | str | os.PathLike[str]],
    labels: Sequence[str] | None = None,
    *,
    recipe: IdentificationSettings | str | None = None,
    Kc: float = KC_DEFAULT,
    columns: dict[str, str] | None = None,
    **removed: Any,
) -> PilotComparison:
    """Identify every pilot the same way and compare (see the module docstring for the steps).

    Every argument is checked before any identification starts.

    Parameters
    ----------
    episodes : sequence of Episode or path
        Recorded runs of each pilot (one condition per pilot; runs with identical forcing
        functions), or episode files (``.npz``, ``.mat``, ``.csv``, :meth:`Episode.load`).
    labels : sequence of str, optional
        One unique, non-empty label per pilot; by default the file stem, else the episode's
        ``metadata["pilot"]``, else ``"pilot i"``.
    recipe : IdentificationSettings, str or None
        The identification recipe of every pilot: a recipe, a name (``"default"``,
        ``"paper"``) or a recipe ``.json``; the default recipe when left out. The runs are
        averaged whatever it says (:func:`compare_recipe`); its ``fit`` settings are the
        pilot-model fit's.
    columns : dict, optional
        The files' column names for the signals (``{"ft": "ref", ...}``, as
        :meth:`identification.episode.Episode.load` takes them), for every file.
    Kc : float
        Gain of the controlled element ``Hc = Kc / s^2`` [rad/s^2 per control unit], for the
        crossovers.

    Returns
    -------
    PilotComparison
        One :class:`PilotIdentification` per pilot, in order; a pilot whose data could not
        be identified (or whose ARX model is unstable) has ``status == "failed"`` and its
        ``reason``. ``settings`` records the recipe and its key.

    Raises
    ------
    CompareError
        For no episodes, a label count that does not match, empty or repeated labels, a bad
        ``Kc``, or a keyword of earlier versions (``arx_orders``, ``arx_rate``,
        ``fit_settings``: the message says which recipe field replaces it).
    RecipeError
        For an unknown recipe name or a bad recipe file.
    FileNotFoundError
        For a path with no file (from :meth:`Episode.load`).
    EpisodeFormatError
        For a file that is not an episode.
    TypeError
        For an item that is neither an Episode nor a path.

    Examples
    --------
    >>> from agents.simulation import simulate_pilot_model  # doctest: +SKIP
    >>> from agents.rl.agent import simulate_agent  # doctest: +SKIP
    >>> result = compare_pilots(  # doctest: +SKIP
    ...     [simulate_pilot_model(20), simulate_agent("pretrained", 5)], ["model", "agent"]
    ... )
    >>> print(result.to_markdown())  # doctest: +SKIP
    """
    # Long by its docstring only (five documented arguments); the body is about 35 lines.
    _refuse_removed(removed)
    if isinstance(episodes, (str, os.PathLike, Episode)):
        raise TypeError("episodes must be a sequence of episodes or paths, not a single one")
    items = list(episodes)
    if not items:
        raise CompareError("compare_pilots needs at least 1 episode (or episode file); got none")
    used, Kc = compare_recipe(recipe), check_Kc(Kc)
    if Kc != KC_DEFAULT and used.Kc == KC_DEFAULT:
        used = used.replace(Kc=Kc)  # one controlled element: the recipe's, recorded with it
    Kc = used.Kc
    names = _check_labels(labels, len(items))
    loaded = [_load(item, i, columns) for i, item in enumerate(items)]
    if names is None:
        names = _unique(
            [
                _default_label(it, ep, i)
                for i, (it, (ep, _)) in enumerate(zip(items, loaded, strict=True))
            ]
        )
    pilots = tuple(
        identify_pilot(ep, lab, source=src, recipe=used, Kc=Kc)
        for (ep, src), lab in zip(loaded, names, strict=True)
    )
    settings = {
        "recipe_name": used.name,
        "recipe": used.to_dict(),
        "recipe_key": used.key(),
        "Kc": Kc,
        "agreement_z": AGREEMENT_Z,
        "significance_z": SIGNIFICANCE_Z,
        "dense_grid": "the recipe's dense grid"
        if used.frequencies == "dense"
        else f"{DENSE_POINTS} log-spaced points up to 0.99 of the ARX Nyquist frequency",
        "averaged": "runs averaged in the time domain before FC and ARX (Sec. III.D)",
    }
    return PilotComparison(pilots=pilots, settings=settings)
