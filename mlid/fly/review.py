"""``mlid fly --review DIR``: a person's identified FRFs against the pilot model's.

The complete trials of each condition in a session folder (:mod:`mlid.fly.session`) are
averaged in the time domain (Nieuwenhuizen et al. (2008), Sec. III.D) and identified with FC
and ARX by the recipe (:func:`identification.pipeline.identify`); the result is drawn as a
Bode plot (:func:`identification.plotting.bode_plot`, as Fig. 8) with the pilot model of
Table 1 for reference, and summarised in ``review.json``. Desk trials have no motion, so the
person's ``Hpx`` is small; Table 1's model is the full-motion pilot.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from identification.episode import Episode
from identification.jsonio import dumps
from mlid.fly.display import FlyError

__all__ = ["ConditionReview", "review_session", "session_trials"]


def session_trials(folder: str | Path) -> dict[str, list[Path]]:
    """The complete trial files under ``folder``, by condition (``rejected/`` left out).

    Raises
    ------
    FlyError
        If ``folder`` holds no complete trial.
    """
    root = Path(folder)
    if not root.is_dir():
        raise FlyError(f"--review {str(root)!r}: no such folder")
    found: dict[str, list[Path]] = {}
    for path in sorted(root.rglob("*_t[0-9][0-9].npz")):
        if "rejected" in path.parts:
            continue
        try:
            meta = json.loads(str(np.load(path)["metadata_json"]))
        except (OSError, KeyError, ValueError):
            continue
        if meta.get("pilot") == "person" and meta.get("status") == "complete":
            found.setdefault(str(meta["condition"]), []).append(path)
    if not found:
        raise FlyError(f"--review {str(root)!r}: no complete trial files (*_tNN.npz) found")
    return found


@dataclass(frozen=True)
class ConditionReview:
    """One condition's identification.

    Attributes
    ----------
    condition : str
    trials : int
    omega : ndarray
        Input frequencies [rad/s].
    fc_hpe, arx_hpe : ndarray of complex
        ``Hpe`` by FC and ARX at ``omega``.
    arx_vaf : float
        ARX VAF [%] on the averaged data.
    figure : Path
    """

    condition: str
    trials: int
    omega: np.ndarray
    fc_hpe: np.ndarray
    arx_hpe: np.ndarray
    arx_vaf: float
    figure: Path

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (magnitudes and phases [deg])."""
        return {
            "condition": self.condition,
            "trials": self.trials,
            "omega": self.omega,
            "fc_hpe_mag": np.abs(self.fc_hpe),
            "fc_hpe_phase_deg": np.degrees(np.angle(self.fc_hpe)),
            "arx_hpe_mag": np.abs(self.arx_hpe),
            "arx_hpe_phase_deg": np.degrees(np.angle(self.arx_hpe)),
            "arx_vaf_percent": self.arx_vaf,
            "figure": self.figure.name,
        }


def _stack(paths: list[Path]) -> Episode:
    import dataclasses

    parts = [Episode.load(p).stacked() for p in paths]
    first = parts[0]
    for p, e in zip(paths, parts, strict=True):
        if e.n_samples != first.n_samples:
            raise FlyError(f"{p}: {e.n_samples} samples, the first trial {first.n_samples}")
    sig = {k: np.concatenate([getattr(p, k) for p in parts]) for k in first.signals()}
    return dataclasses.replace(first, **sig)


def review_session(
    folder: str | Path, recipe: str | None = None, out: str | Path | None = None
) -> list[ConditionReview]:
    """Identify every condition of a session folder and draw it against the pilot model.

    Parameters
    ----------
    folder : path
        A session folder (``mlid fly --out``) or a subject's folder in it.
    recipe : str, optional
        ``"default"`` (default), ``"paper"`` or a recipe ``.json``.
    out : path, optional
        Where ``review_<condition>.png`` and ``review.json`` go (``folder`` by default).

    Returns
    -------
    list of ConditionReview
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from identification.pilot_model import PilotModelParameters
    from identification.pipeline import identify
    from identification.plotting import bode_plot

    out_dir = Path(out) if out is not None else Path(folder)
    reviews = []
    for condition, paths in session_trials(folder).items():
        averaged = _stack(paths).average()
        ident = identify(averaged, recipe)
        fc, arx = ident.estimate("fc"), ident.estimate("arx")
        figure = out_dir / f"review_{condition}.png"
        fig = bode_plot(
            [fc, arx],
            labels=["FC", "ARX"],
            model=PilotModelParameters(),
            model_label="pilot model (Table 1, full motion)",
            title=f"{condition}: {len(paths)} trials averaged",
        )
        fig.savefig(figure, dpi=110)
        plt.close(fig)
        vaf = float(np.ravel(ident.arx.vaf_percent)[0])
        reviews.append(
            ConditionReview(
                condition, len(paths), ident.omega, np.ravel(fc.Hpe), np.ravel(arx.Hpe), vaf,
                figure,
            )
        )  # fmt: skip
    (out_dir / "review.json").write_text(dumps([r.to_dict() for r in reviews], indent=1))
    return reviews
