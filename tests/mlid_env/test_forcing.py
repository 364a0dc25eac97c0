"""The paper's forcing functions against Table 2 and the shaping filter of Eq. (22)."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from mlid_env import PAPER_DISTURBANCE, PAPER_TARGET, TM_PAPER, shaped_multisine
from mlid_env.forcing import random_phases, shaping_filter_gain

#: The omega columns of Table 2 [rad/s], as printed.
OMEGA_1 = [0.3835, 0.6136, 0.8437, 1.3039, 2.1476, 3.5282, 4.5252, 6.2893, 8.1301, 10.507,
           13.652, 16.183]  # fmt: skip
OMEGA_2 = [0.4602, 0.6903, 0.9971, 1.4573, 2.2243, 3.6049, 4.6786, 6.3660, 8.2068, 10.661,
           13.729, 16.336]  # fmt: skip


def test_table_2_frequencies() -> None:
    # omega = k 2 pi / 81.92 s against Table 2's printed columns. The table prints 4 decimals
    # (5 digits above 10 rad/s) and truncates some (16.3369 as 16.336), hence 1e-3 rad/s.
    assert PAPER_TARGET.period == PAPER_DISTURBANCE.period == TM_PAPER
    assert_allclose(PAPER_DISTURBANCE.omega, OMEGA_1, rtol=0, atol=1e-3)
    assert_allclose(PAPER_TARGET.omega, OMEGA_2, rtol=0, atol=1e-3)
    assert np.all(PAPER_TARGET.phase == 0) and np.all(PAPER_DISTURBANCE.phase == 0)


def test_shaping_filter_reproduces_table_2() -> None:
    # Table 2 amplitudes follow |Hf| (Eq. 22), disturbance also with 1/|Hc|. The printed
    # amplitudes have 2-3 significant digits, so they match the filter shape within 6 %.
    ft = shaped_multisine(PAPER_TARGET.k, gain=1.0)
    fd = shaped_multisine(PAPER_DISTURBANCE.k, gain=1.0, inverse_plant=True)
    for table, shaped in ((PAPER_TARGET, ft), (PAPER_DISTURBANCE, fd)):
        ratio = table.amplitude / shaped.amplitude
        assert_allclose(ratio / ratio.mean(), 1.0, atol=0.06)


def test_shaping_filter_gain_limits() -> None:
    # |Hf(0)| = 10^2 / 1.25^2 = 64 and |Hf| -> 1 at high frequency (Eq. 22).
    assert_allclose(shaping_filter_gain([0.0, 1e6]), [64.0, 1.0], rtol=1e-9)


def test_random_phases_keep_the_spectrum() -> None:
    ms = random_phases(PAPER_TARGET, np.random.default_rng(0))
    assert_allclose(ms.amplitude, PAPER_TARGET.amplitude, rtol=0)
    assert np.all((ms.phase >= 0) & (ms.phase < 2 * np.pi)) and np.ptp(ms.phase) > 0
