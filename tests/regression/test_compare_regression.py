"""Regression guards of ``compare_pilots``: figures our code produced once, not validation.

The known-answer tests are in ``tests/mlid/test_compare.py`` (the Table 1 pilot's analytic
crossovers, the shipped agent's linearised policy); these only say that a change moved a
figure that used to be what it was.

Source: printed after commit 01dd0be (compare identifies with the recipe) by

    compare_pilots([simulate_pilot_model(20, remnant_ratio=0.1),
                    simulate_agent("pretrained", runs=5)], ["pilot model", "agent"])

with the default recipe (seed 0): the pilot model at 10 Hz with ARX (8, 7, 6, 3, 3); the
agent's ARX model unstable (no stable structure on its noise-free runs), so only its FC
crossovers exist. The figures pinned before (ARX (8, 8, 8, 3, 2) at 10 Hz, commit 2278a12)
belonged to compare's own recipe of that time.
"""

from __future__ import annotations

import pytest
from numpy.testing import assert_allclose

from agents.rl.agent import simulate_agent
from agents.simulation import simulate_pilot_model
from mlid.compare import PilotComparison, compare_pilots

#: The pinned figures carry 4 significant digits: 5e-4 bounds the rounding of such a figure.
RTOL = 5e-4

#: label -> (RMS e [rad], RMS u, {source: {response: (crossover [rad/s], phase margin [deg])}},
#: FC/ARX agreement (Hpe, Hpx) [fraction of the 24 input frequencies]).
PINNED = {
    "pilot model": (
        0.07048,
        0.1201,
        {
            "arx": {"Hpe": (2.083, 36.92), "Hpx": (1.013, 85.86)},
            "fit": {"Hpe": (2.088, 33.71), "Hpx": (1.062, 84.32)},
            "fc": {"Hpe": (2.190, 34.98), "Hpx": (1.149, 92.35)},
        },
        (17 / 24, 18 / 24),
    ),
    "agent": (
        1.952e-4,
        0.1471,
        {"fc": {"Hpx": (0.5482, 82.94)}},  # Hpe: no crossing among the input frequencies
        (None, None),  # the ARX model is unstable: no agreement to count
    ),
}


@pytest.fixture(scope="module")
def comparison() -> PilotComparison:
    runs = [simulate_pilot_model(20, remnant_ratio=0.1), simulate_agent("pretrained", runs=5)]
    return compare_pilots(runs, ["pilot model", "agent"])


@pytest.mark.slow
@pytest.mark.parametrize("label", sorted(PINNED))
def test_compare_figures_unchanged(comparison: PilotComparison, label: str) -> None:
    p = comparison[label]
    rms_e, rms_u, crossovers, agreement = PINNED[label]
    assert_allclose([p.rms_e, p.rms_u], [rms_e, rms_u], rtol=RTOL)
    for src, by_resp in crossovers.items():
        for resp, (wc, pm) in by_resp.items():
            c = p.crossovers[src][resp]
            assert_allclose([c.omega_c, c.phase_margin_deg], [wc, pm], rtol=RTOL, err_msg=src)
    assert sorted(p.crossovers) == sorted(crossovers)
    # Fractions of 24 frequencies: exact counts.
    if agreement[0] is None:
        assert p.agreement == {"Hpe": None, "Hpx": None} and p.arx_stable is False
    else:
        assert (p.agreement["Hpe"], p.agreement["Hpx"]) == pytest.approx(agreement, abs=1e-12)
