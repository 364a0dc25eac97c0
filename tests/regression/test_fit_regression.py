"""Regression guards of the pilot-model and crossover-model fits: figures our code produced.

These are not validation (the known-answer tests are in ``tests/identification``); they only
say that a change moved a figure that used to be what it was.
"""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from identification.fit import fit_crossover_model
from identification.pilot_model import PilotModelParameters, hc_frf


def test_crossover_model_over_two_octaves_of_table1():
    """McRuer's model fitted to Table 1's ``Hpe Hc`` over one octave each side of its
    crossover (1.03-4.14 rad/s): the lead and neuromuscular dynamics bend the fit to 2.097
    rad/s and 38.19 deg (exact crossover 2.0695 rad/s, 36.60 deg).

    Source: the figures pinned in ``tests/test_fit.py`` since commit 9a4bc24 (the commit that
    added the crossover model), printed by ``fit_crossover_model`` on this input then.
    """
    p = PilotModelParameters()
    wc = brentq(lambda w: abs(p.Hpe(w) * hc_frf(w)) - 1, 0.5, 5, xtol=1e-14)
    omega = np.geomspace(0.1, 20, 2000)
    wide = fit_crossover_model(omega, p.Hpe(omega) * hc_frf(omega), band=(0.5 * wc, 2 * wc))
    # the pinned figures carry 4 significant digits: 2e-3 is their rounding with margin
    assert_allclose([wide.omega_c, wide.phase_margin_deg], [2.097, 38.19], rtol=2e-3)
