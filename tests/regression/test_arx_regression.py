"""Regression guards of the ARX identification on the paper's condition: figures our code
produced.

These are not validation (the known-answer tests are in ``tests/identification/test_arx.py``,
``test_polynomial.py``, ``test_order_search.py`` and ``test_pem.py``); they only say that a
change moved a figure that used to be what it was. The bounds are those the tests carried
before they moved here (commit 2278a12, ``tests/test_arx.py``); the "measured" figures were
printed at commit 8270251 from the fixtures of ``tests/conftest.py`` (300 runs, r = 0.1,
seed 1) resampled to 10 Hz, with ``identification.paper.RECOMMENDED_ORDERS``.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification import Episode
from identification.arx import arx_fit, arx_identify
from identification.paper import RECOMMENDED_ORDERS, RECOMMENDED_RATE
from identification.pem import PemOrders, pem_identify
from identification.preprocessing import input_omega, resample_episode


@pytest.fixture(scope="module")
def paper_10hz(paper_runs: Episode) -> Episode:
    """The 300 paper runs at the recommended 10 Hz."""
    return resample_episode(paper_runs, RECOMMENDED_RATE)


def test_300_runs_bias_rmse_vaf_and_whiteness(paper_10hz, true_params) -> None:
    fre = arx_identify(paper_10hz, orders=RECOMMENDED_ORDERS)
    w = fre.omega
    for name in ("Hpe", "Hpx"):
        H = getattr(fre, name)
        h0 = getattr(true_params, name)(w)
        # Bias of |H| in standard deviations of one estimate: measured max 0.52 (Hpe) and
        # 0.54 (Hpx) (0.66 at 10,000 runs, identification.paper); bound 1.
        bias = np.abs(np.abs(H).mean(0) - np.abs(h0)) / np.abs(H).std(0)
        assert np.all(bias < 1.0)
    # RMSE (Eq. A1), mean over runs: measured 0.485 (Hpe) and 0.657 (Hpx).
    rmse_e = np.sqrt(np.mean(np.abs(fre.Hpe - true_params.Hpe(w)) ** 2, axis=1)).mean()
    rmse_x = np.sqrt(np.mean(np.abs(fre.Hpx - true_params.Hpx(w)) ** 2, axis=1)).mean()
    assert rmse_e < 0.6 and rmse_x < 0.8
    # VAF of the simulated output of single runs: measured 89.5-92.1 % (the paper reports
    # 85-90 % for single experimental runs, Sec. VI). Whiteness: measured all 300 white.
    s = fre.settings
    assert 85 < min(s["vaf_percent"]) and max(s["vaf_percent"]) < 95
    assert np.mean(s["whiteness"]["white"]) > 0.9


def test_recorded_rate_is_worse_than_resampled(paper_runs, true_params) -> None:
    # Sec. IV.D: at the recorded 100 Hz the ARX noise model fits the remnant's high-frequency
    # part and the estimate is biased. Same 40 runs; at 100 Hz the orders FPE picks on run 0
    # of the default grid, (8, 8, 8, 40, 37). Measured RMSE of Hpx: 1.62 at 100 Hz, 0.66 at
    # 10 Hz (ratio 0.40; 1,000 runs: 1.65 and 0.64); bound 0.6.
    w = input_omega(paper_runs)
    err = {}
    for rate, orders in ((None, (8, 8, 8, 40, 37)), (RECOMMENDED_RATE, RECOMMENDED_ORDERS)):
        ep = paper_runs if rate is None else resample_episode(paper_runs, rate)
        m = arx_fit(ep.u[:40], ep.e[:40], ep.x[:40], ep.dt, orders)
        Hpx = m.frf(w)[1]
        err[rate] = np.sqrt(np.mean(np.abs(Hpx - true_params.Hpx(w)) ** 2, axis=1)).mean()
    assert err[RECOMMENDED_RATE] < 0.6 * err[None]


def test_averaged_runs_keep_the_closed_loop_bias(paper_10hz, true_params) -> None:
    # Averaging removes the remnant's variance but hardly the closed-loop bias of the ARX
    # noise model (Eq. 15). Measured largest relative errors: 4.5 % (Hpe) and 11.4 % (Hpx);
    # bounds 12 % and 25 %. VAF on the averaged run: measured 99.96 % (Sec. VI reports ~95 %
    # for 10 averaged experimental runs); bound 93 %.
    fre = arx_identify(paper_10hz, orders=RECOMMENDED_ORDERS, average=True)
    assert_allclose(fre.Hpe, true_params.Hpe(fre.omega), rtol=0.12)
    assert_allclose(fre.Hpx, true_params.Hpx(fre.omega), rtol=0.25)
    assert fre.settings["vaf_percent"] > 93


def test_box_jenkins_vaf_of_one_run(paper_10hz) -> None:
    # BJ with (nb 8, nf 5, nc 1, nd 2, delays 3, 2) on run 0: measured VAF 91.3 %; bounds
    # 80-100 %.
    fre = pem_identify(
        paper_10hz.run(0),
        structure="bj",
        orders=PemOrders(nb_e=8, nb_x=8, nf=5, nc=1, nd=2, nk_e=3, nk_x=2),
    )
    assert np.all(np.isfinite(fre.std_mag_Hpx)) and np.all(fre.std_phase_Hpe > 0)
    assert 80 < fre.settings["vaf_percent"] < 100
