"""Regression guards of the Monte Carlo study: figures the code produced once, pinned.

These are not validation (the study's known answers are in ``tests/mlid/test_study.py`` and
the identification tests): they only catch a change. Every value below was produced by the
code at commit 8270251 (before the study and the report were split into packages), from a
clean checkout of that commit, and reproduced bit for bit by the packages:

* ``SMALL``: ``run_study(StudySettings(runs=24, chunk_size=12, seed=3,
  arx_orders=(4, 4, 4, 5, 4)), out, executor=ThreadPoolExecutor(1))``, then Table 3
  (``parameter_table``) and the mean coherence over the forcing functions' frequencies.
  Table 3's MAE over *every* fit is pinned: since Table 3's ``<method>_mae`` leaves out the
  fits with a parameter on a bound, that statistic is its ``<method>_mae_all_fits``
  column, the same numbers as before;
* the ARX orders: ``choose_arx_orders(StudySettings(runs=2000, seed=0))``, the orders of
  ``mlid reproduce --runs 2000 --seed 0``.
"""

from __future__ import annotations

import concurrent.futures as cf

import numpy as np
import pytest

from mlid.report.tables import parameter_table
from mlid.study import StudySettings, choose_arx_orders, run_study

SMALL = StudySettings(runs=24, chunk_size=12, seed=3, arx_orders=(4, 4, 4, 5, 4))

#: Table 3 of SMALL: parameter -> (FC MAE, ARX MAE), commit 8270251.
SMALL_TABLE3 = {
    "Kv": (0.09907021586061578, 0.15310799681575774),
    "tau_vl": (5.75904488847632, 12.636789749118082),
    "tau_v": (0.017817253699262278, 0.40892855065590245),
    "Km": (0.17603034297721362, 0.36295774320554114),
    "tau_m": (0.01042974110203528, 0.1718156664695787),
    "zeta_nm": (0.052596432770665634, 0.2063783044513642),
    "omega_nm": (0.5084946615578534, 16.163342359650027),
}

#: Mean coherence of Eq. (A2) of SMALL over each forcing function's frequencies, 8270251.
SMALL_COHERENCE = {"fd": 0.9584607212496506, "ft": 0.9379733478959746}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("small")
    return run_study(SMALL, out, executor=cf.ThreadPoolExecutor(1), progress=False).runs


def test_small_study_table3_unchanged(small) -> None:
    # The pinned MAE counts every fit: Table 3 now calls it <method>_mae_all_fits, its
    # <method>_mae leaving out the fits on a bound; the fits themselves are unchanged.
    rows = {
        r["parameter"]: (r["fc_mae_all_fits"], r["arx_mae_all_fits"])
        for r in parameter_table(small)
    }
    assert rows.keys() == SMALL_TABLE3.keys()
    # rtol 1e-6: the simulation and the FRFs are deterministic, and so is the batched fit
    # for the same input; a rounding-level change upstream (a sum formed in another order)
    # can still move where the fit stops on its 1e-10 cost tolerance in a flat direction
    # (tau_vl on its bound) by far less than this; a change of method moves it by far more.
    np.testing.assert_allclose(
        np.array(list(rows.values())), np.array(list(SMALL_TABLE3.values())), rtol=1e-6
    )


def test_small_study_coherence_unchanged(small) -> None:
    coh, on = small.spectra.coherence(), small.spectra.on_forcing()
    for key, pinned in SMALL_COHERENCE.items():
        # rtol 1e-12: the DFT at the input bins is now identification.fourier's (exact
        # twiddles, a real matrix product) instead of a complex exponential basis: the
        # spectra agree to rounding (1e-14 relative), the mean coherence to ~1e-16.
        np.testing.assert_allclose(float(np.mean(coh[key][on[key]])), pinned, rtol=1e-12)


@pytest.mark.slow
def test_arx_orders_of_the_2000_run_study_unchanged() -> None:
    assert choose_arx_orders(StudySettings(runs=2000, seed=0)) == (5, 8, 8, 4, 3)
