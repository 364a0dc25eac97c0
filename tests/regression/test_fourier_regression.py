"""Regression guards of the Fourier-coefficient method: figures our code produced.

These are not validation (the known answers are in ``tests/identification/test_fourier.py``,
which checks FC against Eq. (3) on independently interpolated closed-loop responses); they
only say that a change moved a figure that used to be what it was. The same figures are quoted
in the module docstring of :mod:`identification.fourier_interpolation`.

Source of every figure: ``fc_identify`` on these inputs, printed by the tests of commit
159ed3b (which added the FC method; ``pytest tests/test_fourier.py -s`` there) and pinned in
``tests/test_fourier.py`` since.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification import Episode, PilotModelParameters
from identification.fourier import INTERPOLATIONS, fc_identify
from mlid_env.forcing import PAPER_DISTURBANCE, PAPER_TARGET

#: Maximum relative error ``|H_hat / H - 1|`` of FC over the 24 input frequencies on exact
#: periodic signals of the continuous loop (Table 1 pilot, Table 2 forcing with random phases,
#: ``numpy.random.default_rng(2)``), by interpolation scheme: (Hpe, Hpx).
INTERPOLATION_ERROR = {
    "linear-complex": (0.2414, 0.4149),
    "magnitude-phase": (0.0797, 0.2103),
    "log-magnitude-phase": (0.0326, 0.0893),
    "nearest": (0.2544, 0.4594),
    "cubic": (0.1841, 0.3919),
}


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
def test_interpolation_error(periodic_loop: Callable[..., Episode], interpolation: str) -> None:
    p = PilotModelParameters()
    rng = np.random.default_rng(2)
    target = PAPER_TARGET.with_phase(rng.uniform(0, 2 * np.pi, 12))
    disturbance = PAPER_DISTURBANCE.with_phase(rng.uniform(0, 2 * np.pi, 12))
    est = fc_identify(periodic_loop(p, target, disturbance), interpolation=interpolation)
    err_pe = np.abs(est.Hpe / p.Hpe(est.omega) - 1).max()
    err_px = np.abs(est.Hpx / p.Hpx(est.omega) - 1).max()
    # The figures are rounded to 1e-4; the error itself is deterministic.
    assert_allclose([err_pe, err_px], INTERPOLATION_ERROR[interpolation], atol=1e-4)


def test_interpolation_error_on_the_simulated_loop(noise_free_episode: Episode) -> None:
    """The same for ``linear-complex`` on the discretely simulated noise-free loop."""
    p = PilotModelParameters()
    sim = fc_identify(noise_free_episode)
    err_pe = np.abs(sim.Hpe / p.Hpe(sim.omega) - 1).max()
    err_px = np.abs(sim.Hpx / p.Hpx(sim.omega) - 1).max()
    # 0.5 % margin: the figure depends on the simulator's sampled-data loop, not on FC.
    assert_allclose([err_pe, err_px], [0.2513, 0.4317], atol=5e-3)
