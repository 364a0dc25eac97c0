"""The ARX structure held for a whole study, chosen once by Akaike's FPE.

One order/delay choice is made on the first runs and then held for every run. Reasons: (i)
the analytic variance of Eqs. (16)-(17) is that of a fixed model structure, and Fig. 9
compares it with the spread over runs, which per-run order changes would inflate with
model-selection variance; (ii) fixed orders let every chunk be fitted in one batched QR.
"""

from __future__ import annotations

from mlid.study.settings import STUDY_TASK, StudySettings

__all__ = ["choose_arx_orders"]


def choose_arx_orders(settings: StudySettings) -> tuple[int, ...]:
    """The ARX structure held for the study, chosen by the study's recipe on its first runs.

    The first ``order_selection_runs`` runs (those of chunk 0) are resampled and searched as
    :func:`identification.pipeline.arx_estimate` does for any recording
    (:func:`identification.structure.select_structure` with the recipe's grid, criterion,
    pooling and stability rule; for the ``paper`` recipe: the default grid at 10 Hz, the
    smallest mean ``log FPE`` over the runs). Pooling makes the choice stable: the per-run
    minima scatter over near-equivalent structures.

    Parameters
    ----------
    settings : StudySettings
        The study; its ``arx_orders`` are returned as they are when given.

    Returns
    -------
    tuple of int
        ``(na, nb_e, nb_x, nk_e, nk_x)`` at ``settings.arx_rate``.
    """
    from agents.simulation import simulate_pilot_model
    from identification.pipeline import choose_structure

    if settings.arx_orders is not None:
        return settings.arx_orders
    recipe = settings.identification_settings()
    n = min(settings.order_selection_runs, settings.runs)
    ep = simulate_pilot_model(
        n,
        remnant_ratio=settings.remnant_ratio,
        seed=[settings.seed, 0],
        remnant_definition=settings.remnant_definition,
        steady_state=settings.steady_state,
        task=STUDY_TASK,
    )
    structure = choose_structure(ep, recipe)
    return tuple(int(k) for k in structure.pooled_orders)
