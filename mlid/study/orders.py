"""The ARX structure held for a whole study, chosen once by Akaike's FPE.

One order/delay choice is made on the first runs and then held for every run. Reasons: (i)
the analytic variance of Eqs. (16)-(17) is that of a fixed model structure, and Fig. 9
compares it with the spread over runs, which per-run order changes would inflate with
model-selection variance; (ii) fixed orders let every chunk be fitted in one batched QR.
"""

from __future__ import annotations

import numpy as np

from mlid.study.settings import STUDY_TASK, StudySettings

__all__ = ["choose_arx_orders"]


def choose_arx_orders(settings: StudySettings) -> tuple[int, ...]:
    """The ARX structure held for the study, by Akaike's FPE pooled over the first runs.

    Every run of the first ``order_selection_runs`` is searched over the default grid
    (:meth:`identification.arx.ArxGrid.default` at ``arx_rate``); the structure with the
    smallest mean ``log FPE`` over those runs is held. Pooling makes the choice stable: the
    per-run minima scatter over near-equivalent structures.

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
    from identification.arx import arx_order_search, resample_episode

    if settings.arx_orders is not None:
        return settings.arx_orders
    n = min(settings.order_selection_runs, settings.runs)
    ep = simulate_pilot_model(
        n,
        remnant_ratio=settings.remnant_ratio,
        seed=[settings.seed, 0],
        remnant_definition=settings.remnant_definition,
        steady_state=settings.steady_state,
        task=STUDY_TASK,
    )
    ep = resample_episode(ep, settings.arx_rate).stacked()
    total = None
    candidates = None
    for i in range(ep.n_runs):
        search = arx_order_search(ep.u[i], ep.e[i], ep.x[i], ep.dt, criterion="fpe")
        v = np.log(search.values())
        total = v if total is None else total + v
        candidates = search.candidates
    assert total is not None and candidates is not None
    return tuple(int(k) for k in candidates[int(np.argmin(total))])
