r"""Identify several pilots exactly alike and compare them (``mlid compare``).

Whoever flew the runs -- the multichannel pilot model, an RL agent, a person in a simulator --
every pilot goes through the same steps (:func:`~mlid.compare.identify.identify_pilot`):

1. RMS of the error ``e`` [rad] and of the control ``u`` [control unit] over all runs and
   samples (the runs as flown, before averaging).
2. The runs are averaged in the time domain (Sec. III.D; :meth:`Episode.average`) and
   identified with Fourier coefficients (FC, Sec. III, :func:`fc_identify`) and with a MISO
   ARX model (Sec. IV, :func:`arx_identify`) at ``arx_rate`` [Hz] with ``arx_orders``: at the
   input frequencies and on a dense grid up to 0.99 times the ARX model's Nyquist frequency.
3. The pilot model (Fig. 5) is fitted to the ARX estimate at the input frequencies, weighted
   by its standard deviations (:func:`fit_pilot_model`), with the CRLB of Eq. (A4).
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

The ARX defaults (orders ``(8, 8, 8, 3, 2)`` at 10 Hz) are the recipe this project validated
for the seed paper's data (the paper gives neither orders nor a rate;
:data:`identification.paper.RECOMMENDED_ORDERS`, :data:`~identification.paper.RECOMMENDED_RATE`),
applied to every pilot alike.

Failures. A pilot whose data cannot be identified as asked -- a step that raises one of the
project's errors (:class:`~identification.errors.MlidError`), such as runs with different
forcing functions (:class:`ForcingMismatchError`) -- is marked ``status: failed`` with the
``reason`` in the table, ``compare.json`` and ``compare.md``; the later steps that need the
failed step's result are skipped and the other pilots are still compared. Any other exception
is a bug and propagates. Results that exist but should not be trusted (fitted parameters on
their bounds, a singular CRLB, no crossover, an extrapolated crossover, a diverging ARX
simulation) are listed in ``warnings``.

Modules: :mod:`~mlid.compare.identify` (one pilot's steps), :mod:`~mlid.compare.pilot` (its
result), :mod:`~mlid.compare.comparison` (all pilots: table, Markdown, JSON, Bode overlay).
``mlid compare A.npz B.npz ... --out DIR [--labels a,b]`` (:mod:`mlid.cli.compare`) writes
``DIR/compare.md``, ``DIR/compare.json`` and ``DIR/bode.png``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from identification.episode import Episode
from identification.fit import FitSettings
from identification.paper import RECOMMENDED_ORDERS, RECOMMENDED_RATE
from identification.pilot_model import KC_DEFAULT
from mlid.compare.comparison import FILES, PilotComparison, format_value
from mlid.compare.identify import (
    DENSE_POINTS,
    CompareError,
    ForcingMismatchError,
    check_Kc,
    check_orders,
    check_rate,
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
    "format_value",
    "identify_pilot",
]


def _load(item: Any, index: int) -> tuple[Episode, str]:
    if isinstance(item, Episode):
        return item, "in-memory"
    if isinstance(item, (str, os.PathLike)):
        return Episode.load(item), str(item)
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


def compare_pilots(
    episodes: Sequence[Episode | str | os.PathLike[str]],
    labels: Sequence[str] | None = None,
    *,
    arx_orders: Sequence[int] | None = RECOMMENDED_ORDERS,
    arx_rate: float | None = RECOMMENDED_RATE,
    Kc: float = KC_DEFAULT,
    fit_settings: FitSettings | None = None,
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
    arx_orders : (na, nb_e, nb_x, nk_e, nk_x) or None
        ARX orders and delays [samples at ``arx_rate``]; ``None`` searches them by FPE per
        pilot. By default the orders validated for the seed paper's data
        (:data:`~identification.paper.RECOMMENDED_ORDERS`).
    arx_rate : float or None
        Sample rate [Hz] of the ARX identification (anti-aliased and resampled first,
        Sec. IV.D); ``None`` keeps the recorded rate. By default the rate validated for the
        seed paper's data (10 Hz, :data:`~identification.paper.RECOMMENDED_RATE`).
    Kc : float
        Gain of the controlled element ``Hc = Kc / s^2`` [rad/s^2 per control unit].
    fit_settings : FitSettings, optional
        Bounds and starts of the pilot-model fit.

    Returns
    -------
    PilotComparison
        One :class:`PilotIdentification` per pilot, in order; a pilot whose data could not
        be identified has ``status == "failed"`` and its ``reason``.

    Raises
    ------
    CompareError
        For no episodes, a label count that does not match, empty or repeated labels, or bad
        ``arx_orders``/``arx_rate``/``Kc``.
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
    # Long by its docstring only (six documented arguments); the body is about 35 lines.
    if isinstance(episodes, (str, os.PathLike, Episode)):
        raise TypeError("episodes must be a sequence of episodes or paths, not a single one")
    items = list(episodes)
    if not items:
        raise CompareError("compare_pilots needs at least 1 episode (or episode file); got none")
    orders, rate, Kc = check_orders(arx_orders), check_rate(arx_rate), check_Kc(Kc)
    names = _check_labels(labels, len(items))
    loaded = [_load(item, i) for i, item in enumerate(items)]
    if names is None:
        names = _unique(
            [
                _default_label(it, ep, i)
                for i, (it, (ep, _)) in enumerate(zip(items, loaded, strict=True))
            ]
        )
    pilots = tuple(
        identify_pilot(
            ep, lab, source=src, arx_orders=orders, arx_rate=rate, Kc=Kc, fit_settings=fit_settings
        )
        for (ep, src), lab in zip(loaded, names, strict=True)
    )
    settings = {
        "arx_orders": None if orders is None else orders.to_dict(),
        "arx_rate_hz": rate,
        "Kc": Kc,
        "agreement_z": AGREEMENT_Z,
        "significance_z": SIGNIFICANCE_Z,
        "dense_points": DENSE_POINTS,
        "averaged": "runs averaged in the time domain before FC and ARX (Sec. III.D)",
    }
    return PilotComparison(pilots=pilots, settings=settings)
