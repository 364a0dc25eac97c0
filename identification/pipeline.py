"""The recipe applied: FC and ARX estimates of one condition, at the same frequencies.

:func:`identify` is the one path every entry point takes (``mlid identify``, ``mlid compare``,
the study's chunks, the notebooks): an :class:`~identification.recipe.IdentificationSettings`
in, an :class:`Identification` out that records the recipe. Steps, each stated in the result:

1. the window (the record as given, or its last whole number of forcing periods);
2. time-domain averaging of the runs if the recipe asks (Nieuwenhuizen et al. (2008),
   Sec. III.D);
3. the input frequencies, detected in ``ft`` and ``fd`` (Sec. III.A) -- both methods answer
   there (ARX also on a dense grid when the recipe asks);
4. FC (Sec. III, :func:`identification.fourier.fc_identify`);
5. ARX (Sec. IV): the working rate by the rate rule, the anti-aliasing filter, the structure
   (:func:`identification.structure.select_structure`: pooled FPE, stable models only), one
   batched least-squares fit, FRFs with Eqs. (16)-(17), the VAF of the simulated output
   (Eq. A3) and a flag ``"unstable"``: a run whose model is unstable gets NaN estimates, never
   a silent number.

:func:`arx_frf_covariance` gives the ARX estimate's joint covariance over its frequencies and
both responses (Eq. (18)'s sensitivity; Eqs. (16)-(17) are its diagonal).

:func:`cross_validation_vaf` gives the VAF of every run's model on other runs (fit one trial,
predict another of the same pilot).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from identification.episode import Episode
from identification.errors import InputError
from identification.frf import FrequencyResponseEstimate
from identification.jsonio import to_jsonable
from identification.orders import ArxOrders
from identification.recipe import IdentificationSettings, load_recipe
from identification.structure import StructureChoice, select_structure

__all__ = [
    "ArxResult",
    "Identification",
    "arx_estimate",
    "arx_frf_covariance",
    "choose_structure",
    "cross_validation_vaf",
    "fc_estimate",
    "identify",
    "select_recipe_window",
    "working_rate",
]


@dataclass(frozen=True, eq=False)
class ArxResult:
    """The ARX part of an identification: the estimate and what it was made from.

    Attributes
    ----------
    estimate : FrequencyResponseEstimate
        At the identification's frequencies; ``flags["unstable"]`` per run.
    dense : FrequencyResponseEstimate or None
        On the dense grid when the recipe asks.
    model : ArxModel
        The (batch) model at the working rate.
    signals : dict of str to ndarray
        ``u``, ``e``, ``x`` (runs, samples) the model was fitted to (at the working rate).
    dt : float
        The working sample time [s].
    structure : StructureChoice or None
        How the orders were chosen (``None`` when fixed or given).
    stable : ndarray of bool
        Per run.
    vaf_percent : ndarray
        VAF of the simulated output per run (Eq. A3), ``-inf`` where it diverged.
    source : Episode or None
        The episode identified (at the recorded rate); :attr:`episode` resamples it.
    """

    estimate: FrequencyResponseEstimate
    dense: FrequencyResponseEstimate | None
    model: Any
    signals: dict[str, NDArray[np.float64]]
    dt: float
    structure: StructureChoice | None
    stable: NDArray[np.bool_]
    vaf_percent: NDArray[np.float64]
    source: Episode | None = None

    @property
    def episode(self) -> Episode:
        """The whole identified episode at the working rate, through the recipe's filter
        (computed on demand: the ARX step itself resamples only ``u``, ``e``, ``x``)."""
        from identification.preprocessing import resample_episode

        if self.source is None:
            raise InputError("this ARX result keeps no source episode")
        if abs(self.source.dt - self.dt) < 1e-12:
            return self.source
        return resample_episode(
            self.source,
            1.0 / self.dt,
            max_input_omega=float(self.estimate.omega.max()),
            cutoff=self.estimate.settings["recipe"]["anti_alias_cutoff"],
        )


@dataclass(frozen=True, eq=False)
class Identification:
    """Result of :func:`identify`: the recipe, the frequencies and each method's estimate.

    Attributes
    ----------
    recipe : IdentificationSettings
    omega : ndarray
        The frequencies both methods answer at [rad/s].
    fc : FrequencyResponseEstimate or None
    arx : ArxResult or None
    window : dict or None
        The window selection (start [s], period [s], periods), when the recipe selects one.
    notes : list of str
        What the pipeline decided on the way (rate, frequencies' source, ...).
    """

    recipe: IdentificationSettings
    omega: NDArray[np.float64]
    fc: FrequencyResponseEstimate | None = None
    arx: ArxResult | None = None
    window: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)

    def estimate(self, method: str) -> FrequencyResponseEstimate:
        """The estimate of ``method`` (``"fc"`` or ``"arx"``)."""
        est = self.fc if method == "fc" else (self.arx.estimate if self.arx else None)
        if est is None:
            raise InputError(f"the recipe {self.recipe.name!r} did not run {method!r}")
        return est

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (recipe, window, notes and both estimates)."""
        return to_jsonable(
            {
                "recipe": self.recipe.to_dict(),
                "recipe_key": self.recipe.key(),
                "omega": self.omega,
                "window": self.window,
                "notes": self.notes,
                "fc": None if self.fc is None else self.fc.to_json_dict(),
                "arx": None if self.arx is None else self.arx.estimate.to_json_dict(),
            }
        )


def working_rate(episode: Episode, band: float, recipe: IdentificationSettings) -> float:
    """The ARX working rate [Hz] for ``episode`` under ``recipe``
    (:meth:`IdentificationSettings.rate_for` at the episode's rate and length)."""
    return recipe.rate_for(1.0 / episode.dt, episode.n_samples, band)


def _frequencies(episode: Episode, recipe: IdentificationSettings) -> tuple[NDArray, str, Any]:
    """The input frequencies [rad/s], where they came from, and the FC bins (or None)."""
    from identification.input_lines import input_frequencies

    freqs = input_frequencies(episode.ft, episode.fd, episode.dt)
    return freqs.omega, "detected in ft and fd (Sec. III.A)", freqs


def arx_estimate(
    episode: Episode,
    omega: ArrayLike,
    recipe: IdentificationSettings,
    *,
    band: float,
    orders: ArxOrders | tuple[int, ...] | None = None,
    vaf: bool = True,
) -> ArxResult:
    """The recipe's ARX path on ``episode`` (steps 5 of the module notes).

    Parameters
    ----------
    episode : Episode
        The window (averaged if the recipe averages), at the recorded rate.
    omega : array_like
        Frequencies of the estimate [rad/s].
    recipe : IdentificationSettings
    band : float
        Highest input frequency [rad/s] (the rate rule and the resampling check).
    orders : ArxOrders, optional
        A structure chosen beforehand (the study chooses it once for all its chunks); else
        the recipe's fixed orders, else :func:`select_structure`.
    vaf : bool
        Simulate every run's model for the VAF of Eq. (A3) (default). ``False`` skips the
        simulation (a fifth of the step's time for 1000 runs; the Monte Carlo study does not
        report the VAF): ``vaf_percent`` is then NaN and the estimate's settings say so. The
        FRFs, their std and the stability flags do not depend on it.
    """
    from identification.arx import arx_fit, simulated_vaf

    w = np.asarray(omega, dtype=float)
    rate = working_rate(episode, band, recipe)
    sig, dt = _working_signals(episode, rate, band, recipe.anti_alias_cutoff)
    u, e, x = sig["u"], sig["e"], sig["x"]
    structure, orders = _structure(u, e, x, dt, recipe, orders)
    if structure is not None and structure.pooling == "per-run" and u.shape[0] > 1:
        models = [arx_fit(u[i], e[i], x[i], dt, structure.orders[i]) for i in range(u.shape[0])]
        parts = [_one_fit(m, w, u[i], e[i], x[i], vaf) for i, m in enumerate(models)]
        fits = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        model: Any = models
        order_record: Any = [ArxOrders(*o).to_dict() for o in structure.orders]
    else:
        chosen = tuple(orders) if orders is not None else tuple(structure.pooled_orders)
        model = arx_fit(u, e, x, dt, chosen)
        fits = _one_fit(model, w, u, e, x, vaf)
        order_record = ArxOrders(*chosen).to_dict()
    stable = np.atleast_1d(fits.pop("stable"))
    if vaf:
        vaf_percent = np.atleast_1d(simulated_vaf(u, fits.pop("u_sim")))
    else:
        vaf_percent = np.full(stable.shape, np.nan)
    one = episode.u.ndim == 1 or recipe.average
    squeeze = (lambda a: a[0]) if one else (lambda a: a)
    settings = {
        "recipe": recipe.to_dict(),
        "recipe_key": recipe.key(),
        "rate_hz": rate,
        "dt": dt,
        "dt_original": episode.dt,
        "anti_alias_cutoff": recipe.anti_alias_cutoff if dt != episode.dt else None,
        "orders": order_record,
        "structure": None if structure is None else structure.to_dict(),
        "stable": squeeze(stable).tolist() if not one else bool(stable[0]),
        "vaf_percent": to_jsonable(squeeze(vaf_percent)) if vaf else None,
        "vaf_of": "simulated output u_sim = Be/A e + Bx/A x' (Eq. A3) with least-squares "
        "initial conditions, not the one-step prediction"
        if vaf
        else "not computed (vaf=False)",
        "x_input": "x' = -x, so Bx/A is Hpx of Eq. (1) with its sign",
    }
    est = FrequencyResponseEstimate(
        omega=w,
        Hpe=squeeze(fits["Hpe"]),
        Hpx=squeeze(fits["Hpx"]),
        method="arx",
        settings=settings,
        **{k: squeeze(fits[k]) for k in fits if k.startswith("std_")},
    )
    est = est.mark_runs("unstable", ~stable)
    dense = None
    if recipe.frequencies == "dense":
        hi = 0.95 * np.pi / dt
        wd = np.logspace(np.log10(recipe.dense_low), np.log10(hi), recipe.dense_points)
        dense = _dense(model, wd, est, squeeze, stable)
    return ArxResult(
        estimate=est,
        dense=dense,
        model=model,
        signals=sig,
        dt=dt,
        structure=structure,
        stable=stable,
        vaf_percent=vaf_percent,
        source=episode,
    )


def arx_frf_covariance(arx: ArxResult, run: int = 0) -> NDArray[np.float64]:
    r"""Joint covariance of the ARX estimate at its frequencies, from the parameter covariance.

    The first-order propagation of the ARX coefficients' covariance ``P`` through the
    sensitivity of Eq. (18), :math:`C = G P G^T` with ``G`` the derivatives of
    ``[Re Hpe, Im Hpe, Re Hpx, Im Hpx]`` with respect to the coefficients. Its diagonal
    holds the variances of Eqs. (16)-(18) (along ``H``: ``Var|H|``); its off-diagonal
    blocks the covariances between frequencies and between ``Hpe`` and ``Hpx``, which are
    large: the ``2 nf`` complex values are functions of only ``na + nb_e + nb_x``
    coefficients fitted to the same data.

    Parameters
    ----------
    arx : ArxResult
        :func:`identify`'s ``arx`` (one structure for all runs).
    run : int
        The run of a batch model (the averaged data's model has one).

    Returns
    -------
    ndarray, shape (4 nf, 4 nf)
        Real covariance of ``[Re Hpe, Im Hpe, Re Hpx, Im Hpx]`` (blocks of ``nf``)
        [(control unit / rad)^2], ``nf`` the estimate's frequencies.
    """
    if isinstance(arx.model, list):
        raise InputError("arx_frf_covariance needs one model structure (pooled, not per-run)")
    model = arx.model if arx.model.n_runs is None else arx.model.run(run)
    w = np.asarray(arx.estimate.omega, dtype=float)
    _, _, ge, gx = model._frf_and_gradient(w)  # (p, nf) each: the sensitivity of Eq. (18)
    g = np.concatenate([ge.real, ge.imag, gx.real, gx.imag], axis=-1)  # (p, 4 nf)
    c = g.T @ model.P @ g
    return 0.5 * (c + c.T)  # symmetric exactly (the products' rounding is not)


def _working_signals(
    episode: Episode, rate: float, band: float, cutoff: float
) -> tuple[dict[str, NDArray[np.float64]], float]:
    """``u``, ``e``, ``x`` as (runs, samples) at ``rate`` [Hz] (only these are resampled)."""
    from identification.preprocessing import resample_named

    st = episode.stacked()
    sig = {"u": st.u, "e": st.e, "x": st.x}
    if abs(rate * episode.dt - 1.0) <= 1e-9:
        return sig, episode.dt
    low, dt, _ = resample_named(episode, rate, sig, max_input_omega=band, cutoff=cutoff)
    return low, dt


def _structure(
    u: NDArray, e: NDArray, x: NDArray, dt: float, recipe: IdentificationSettings, orders: Any
) -> tuple[StructureChoice | None, Any]:
    """The structure: given, the recipe's fixed orders, or searched (pooled or per run)."""
    if orders is None and recipe.fixed_orders is not None:
        orders = recipe.fixed_orders
    if orders is not None:
        return None, orders
    # Pooled: over the first selection_runs runs; per run: every run has its own search.
    n_sel = min(recipe.selection_runs, u.shape[0]) if recipe.pooling == "pooled" else u.shape[0]
    structure = select_structure(
        u[:n_sel],
        e[:n_sel],
        x[:n_sel],
        dt,
        grid=recipe.grid(dt),
        criterion=recipe.criterion,
        pooling=recipe.pooling,
        stability=recipe.stability,
        tries=recipe.stability_tries,
    )
    return structure, None


def fc_estimate(
    episode: Episode, recipe: IdentificationSettings, freqs: Any = None
) -> FrequencyResponseEstimate:
    """The recipe's FC step (Sec. III) on ``episode``, the recipe recorded in its settings.

    Parameters
    ----------
    episode : Episode
        The window (averaged if the recipe averages).
    recipe : IdentificationSettings
    freqs : InputFrequencies, optional
        The input frequencies already detected (else detected here).
    """
    from identification.fourier import fc_identify

    fc = fc_identify(
        episode,
        interpolation=recipe.fc_interpolation,
        epsilon=recipe.fc_epsilon,
        magnitude_variance=recipe.fc_magnitude_variance,
        Kc=recipe.Kc,
        plant=recipe.hc,
        target_k=None if freqs is None else freqs.target_k,
        disturbance_k=None if freqs is None else freqs.disturbance_k,
    )
    return dataclasses.replace(
        fc, settings={**fc.settings, "recipe": recipe.to_dict(), "recipe_key": recipe.key()}
    )


def choose_structure(episode: Episode, recipe: IdentificationSettings) -> StructureChoice:
    """The recipe's ARX structure search on ``episode`` alone (a study's selection runs).

    The same resampling and search as :func:`arx_estimate`, without the fit of every run.

    Parameters
    ----------
    episode : Episode
        Runs of the condition at the recorded rate, with their forcing functions.
    recipe : IdentificationSettings
    """
    from identification.input_lines import input_frequencies

    band = float(input_frequencies(episode.ft, episode.fd, episode.dt).omega.max())
    rate = working_rate(episode, band, recipe)
    sig, dt = _working_signals(episode, rate, band, recipe.anti_alias_cutoff)
    structure, _ = _structure(
        sig["u"], sig["e"], sig["x"], dt, recipe.replace(arx_orders=None), None
    )
    assert structure is not None
    return structure


def _one_fit(
    model: Any, w: NDArray, u: NDArray, e: NDArray, x: NDArray, vaf: bool = True
) -> dict[str, Any]:
    Hpe, Hpx = model.frf(w)
    out = {
        "Hpe": np.atleast_2d(Hpe),
        "Hpx": np.atleast_2d(Hpx),
        **{k: np.atleast_2d(v) for k, v in model.frf_std(w).items()},
        "stable": np.atleast_1d(model.is_stable()),
    }
    if vaf:
        out["u_sim"] = np.atleast_2d(model.simulate(e, x, u))
    return out


def _dense(
    model: Any, wd: NDArray, est: FrequencyResponseEstimate, squeeze: Any, stable: NDArray
) -> FrequencyResponseEstimate:
    models = model if isinstance(model, list) else [model]
    parts = [(m.frf(wd), m.frf_std(wd)) for m in models]
    Hpe = np.concatenate([np.atleast_2d(p[0][0]) for p in parts])
    Hpx = np.concatenate([np.atleast_2d(p[0][1]) for p in parts])
    stds = {k: np.concatenate([np.atleast_2d(p[1][k]) for p in parts]) for k in parts[0][1]}
    dense = FrequencyResponseEstimate(
        omega=wd,
        Hpe=squeeze(Hpe),
        Hpx=squeeze(Hpx),
        method="arx",
        settings={**est.settings, "grid_of_frequencies": "dense (on request)"},
        **{k: squeeze(v) for k, v in stds.items()},
    )
    return dense.mark_runs("unstable", ~stable)


def identify(
    episode: Episode,
    recipe: IdentificationSettings | str | None = None,
    *,
    arx_orders: ArxOrders | tuple[int, ...] | None = None,
    omega: ArrayLike | None = None,
    period: float | None = None,
) -> Identification:
    """Identify ``Hpe`` and ``Hpx`` of one condition with ``recipe`` (see the module notes).

    Parameters
    ----------
    episode : Episode
        One or more runs of one condition (signals ``(samples,)`` or ``(runs, samples)``).
    recipe : IdentificationSettings or str, optional
        The recipe, a name (``"default"``, ``"paper"``) or a recipe ``.json``; the default
        recipe when left out.
    arx_orders : ArxOrders, optional
        A structure chosen beforehand for this condition (skips the search).
    omega : array_like, optional
        Frequencies [rad/s] of the ARX estimate instead of the input frequencies (FC stays
        at the input frequencies); must lie below the working Nyquist frequency.
    period : float, optional
        The forcing period [s] for the window selection, for a record without definitions.

    Returns
    -------
    Identification

    Raises
    ------
    InputError
        Its subclasses, for data that cannot support the recipe (no input frequencies, a
        record too short for the orders, ...), each naming what was expected.
    """
    if not isinstance(episode, Episode):
        raise TypeError(f"episode must be an Episode; got {type(episode).__name__}")
    recipe = load_recipe(recipe)
    notes: list[str] = []
    episode, window = select_recipe_window(episode, recipe, period, notes)
    if recipe.average and episode.u.ndim == 2:
        from identification.fourier import _average_runs

        notes.append(f"averaged {episode.n_runs} runs in the time domain (Sec. III.D)")
        episode = _average_runs(episode)
    arx_w = None if omega is None else _checked_omega(omega)
    omega, source, freqs = _frequencies(episode, recipe)
    notes.append(f"frequencies: {omega.size} input frequencies {source}")
    fc = fc_estimate(episode, recipe, freqs) if "fc" in recipe.methods else None
    arx = None
    if "arx" in recipe.methods:
        w_arx = omega if arx_w is None else arx_w
        arx = arx_estimate(episode, w_arx, recipe, band=float(omega.max()), orders=arx_orders)
        st = arx.estimate.settings
        notes.append(f"ARX at {st['rate_hz']:g} Hz, orders {st['orders']}")
        n_bad = int((~arx.stable).sum())
        if n_bad:
            notes.append(
                f"{n_bad} of {arx.stable.size} ARX models unstable: flagged, estimates NaN"
            )
    return Identification(recipe=recipe, omega=omega, fc=fc, arx=arx, window=window, notes=notes)


def _checked_omega(omega: ArrayLike) -> NDArray[np.float64]:
    w = np.asarray(omega, dtype=float)
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise InputError(f"omega must be a 1-D array of positive frequencies [rad/s]; got {w}")
    return np.sort(w)


def select_recipe_window(
    episode: Episode, recipe: IdentificationSettings, period: float | None, notes: list[str]
) -> tuple[Episode, dict[str, Any] | None]:
    """The recipe's window of ``episode`` and its record (``None``: the record as given).

    Appends what was decided to ``notes``; raises the window's error only where the recipe
    asks for ``"last-periods"``.
    """
    from identification.window import WindowError, select_window

    if recipe.window == "all":
        return episode, None
    try:
        ep, info = select_window(episode, period=period)
    except WindowError as exc:
        known = period is not None or episode.target is not None or episode.disturbance is not None
        if recipe.window == "last-periods" or known:
            raise  # the period is known: a record that cannot hold it is the user's to fix
        notes.append(f"window: the record as given, {episode.n_samples} samples ({exc})")
        return episode, None
    notes.append(
        f"window: the last {info.periods} period(s) of {info.period:.6g} s from "
        f"t = {info.start:.6g} s (period {info.source})"
    )
    return ep, info.to_dict()


def cross_validation_vaf(
    arx: ArxResult, other: Episode | None = None, *, max_pairs: int = 10
) -> NDArray[np.float64]:
    """VAF [%] of each run's model predicting other runs (fit one trial, predict another).

    Parameters
    ----------
    arx : ArxResult
        Models of ``n`` runs (:func:`identify`'s ``arx``).
    other : Episode, optional
        Held-out runs of the same pilot and condition, at any rate (resampled to the model's
        with the recipe's filter). If left out, each model predicts the model's own other
        runs (leave-one-out over runs, cyclic partners).
    max_pairs : int
        Partners per model (the ``max_pairs`` next runs, cyclically).

    Returns
    -------
    ndarray, shape (n_models, partners)
        VAF of the simulated output (Eq. A3) with least-squares initial conditions;
        ``-inf`` where the simulation diverged, NaN for an unstable model.
    """
    from identification.arx import simulated_vaf

    st = _Signals(**(arx.signals if other is None else _like(other, arx)))
    models = arx.model if isinstance(arx.model, list) else None
    n = arx.stable.size
    m = st.u.shape[0]
    shifts = range(1, min(max_pairs, m - 1) + 1) if other is None else range(min(max_pairs, m))
    out = np.full((n, len(shifts)), np.nan)
    for c, s in enumerate(shifts):
        j = (np.arange(n) + s) % m
        if models is None:  # one batch model (fitted to (runs, samples) signals)
            sim = arx.model.simulate(st.e[j], st.x[j], st.u[j])
        else:
            sim = np.array(
                [models[i].simulate(st.e[j[i]], st.x[j[i]], st.u[j[i]]) for i in range(n)]
            )
        out[:, c] = np.atleast_1d(simulated_vaf(st.u[j], sim))
    out[~arx.stable] = np.nan
    return out


class _Signals(NamedTuple):
    u: NDArray[np.float64]
    e: NDArray[np.float64]
    x: NDArray[np.float64]


def _like(other: Episode, arx: ArxResult) -> dict[str, NDArray[np.float64]]:
    """``other``'s ``u``, ``e``, ``x`` at the model's rate, through the recipe's filter."""
    rec = arx.estimate.settings["recipe"]
    band = float(arx.estimate.omega.max())
    return _working_signals(other, 1.0 / arx.dt, band, rec["anti_alias_cutoff"])[0]


def save_identification(result: Identification, path: str | Path) -> Path:
    """Write :meth:`Identification.to_dict` as strict JSON (atomically)."""
    from identification.atomic import atomic_write_text
    from identification.jsonio import dumps

    return atomic_write_text(Path(path), dumps(result.to_dict()))
