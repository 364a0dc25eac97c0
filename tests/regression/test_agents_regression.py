"""Regression guards of the pilots (``agents``): figures our code produced once, pinned.

These are not validation (the known-answer tests are in ``tests/agents``); they only say that a
change moved a figure that used to be what it was. Where each figure came from is given with
it: the pilot-model figures were printed at commit 8270251 and stood in ``tests/agents``
before they moved here.
"""

from __future__ import annotations

import numpy as np
import pytest

from agents.simulation import simulate_pilot_model
from identification import Episode, PilotModelParameters
from mlid_env import PAPER_DISTURBANCE, PAPER_TARGET

OMEGA = np.sort(np.r_[PAPER_TARGET.omega, PAPER_DISTURBANCE.omega])


def test_transient_after_the_papers_run_in() -> None:
    """From rest, the 8.08 s run-in leaves 13.6 % in ``e`` and ``x`` and 1.1 % in ``u`` at the
    lowest disturbance frequency (0.38 rad/s), against the steady-state start.

    Source: the docstring of ``tests/test_simulation.py`` at commit 2278a12 (13.6 %, 1.1 %;
    that test asserted 5-25 % and 0.5-5 %); printed at commit 8270251: 0.1358, 0.1358,
    0.0112. Pinned to those digits (5e-4).
    """
    from_rest = simulate_pilot_model(1, remnant_ratio=0.0, steady_state=False)
    steady = simulate_pilot_model(1, remnant_ratio=0.0, steady_state=True)
    k = PAPER_DISTURBANCE.k
    dev = {
        s: np.abs(
            np.fft.rfft(getattr(from_rest, s)[0])[k] / np.fft.rfft(getattr(steady, s)[0])[k] - 1
        )
        for s in ("e", "x", "u")
    }
    assert dev["e"].max() == pytest.approx(0.1358, abs=5e-4)
    assert dev["x"].max() == pytest.approx(0.1358, abs=5e-4)
    assert dev["u"].max() == pytest.approx(0.0112, abs=5e-4)
    assert np.argmax(dev["e"]) == 0  # at 0.38 rad/s


def test_pilot_relation_of_the_noise_free_run(noise_free_episode: Episode) -> None:
    """``U = Hpe E - Hpx X`` with the continuous Table 1 FRFs misses the recorded ``U`` by
    0.23 % at most (at 16.3 rad/s; the known-answer bound, 1 %, is in
    ``tests/agents/test_pilot_model.py``).

    Source: ``tests/test_pilot_model.py`` at commit 2278a12 (``approx(0.0023, abs=0.0005)``,
    kept); printed at commit 8270251: 0.002268.
    """
    p = PilotModelParameters()
    ep = noise_free_episode.stacked()
    k = np.round(OMEGA / (2 * np.pi / ep.duration)).astype(int)
    U, E, X = (np.fft.rfft(getattr(ep, s)[0])[k] for s in ("u", "e", "x"))
    rel = np.abs(U - (p.Hpe(OMEGA) * E - p.Hpx(OMEGA) * X)) / np.abs(U)
    assert rel.max() == pytest.approx(0.0023, abs=0.0005)
