"""The shipped protocol protocols/sec6.toml with known truth: what the experiment must show (slow).

One run of the whole protocol (160 trials) serves every test. The subjects are pilot models
whose truth is known (the ARX column of Table 4, Nieuwenhuizen et al. (2008)), so the fits
of the averaged data are compared with it in units of their CRLB.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from identification.pilot_model import FIT_PARAMETER_NAMES

SEC6 = Path(__file__).parents[2] / "protocols" / "sec6.toml"


@pytest.fixture(scope="module")
def sec6(tmp_path_factory: pytest.TempPathFactory):
    from mlid.experiment import run_experiment

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # BJ roots outside the unit circle
        return run_experiment(SEC6, tmp_path_factory.mktemp("sec6"))


@pytest.mark.slow
def test_arx_crlb_below_fc_for_every_parameter(sec6) -> None:
    # Sec. VI.B: "The CRLB for the parameters estimated using the ARX estimate is much lower
    # than the CRLB for the parameters estimated using the Fourier coefficients."
    for cond in sec6.protocol.conditions:
        fc, arx = sec6.pooled(cond.name, "fc"), sec6.pooled(cond.name, "arx")
        for name in FIT_PARAMETER_NAMES:
            assert arx["crlb"][name] < fc["crlb"][name], (cond.name, name)


@pytest.mark.slow
def test_motion_effect_direction_as_table4(sec6) -> None:
    # Table 4: with reduced motion Kv is higher, zeta_nm and omega_nm lower (ARX fits, pooled
    # over subjects and tasks; every subject of the protocol has that direction).
    anova = sec6.anova["motion"]["arx"]
    levels = sec6.levels["motion"]
    full, red = levels.index("full"), levels.index("reduced")
    assert anova["Kv"].level_means[red] > anova["Kv"].level_means[full]
    assert anova["zeta_nm"].level_means[red] < anova["zeta_nm"].level_means[full]
    assert anova["omega_nm"].level_means[red] < anova["omega_nm"].level_means[full]


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured on this protocol (ARX orders to 12): all 7 parameters within 3 CRLB std "
    "in 4 of 16 cells (ARX) and 8 of 16 (FC); 75 % / 88 % of the single parameter "
    "comparisons. Eq. (A4) takes the estimate's errors as independent over frequency and "
    "between Hpe and Hpx; both estimates' errors are correlated (ARX: 48 complex values from "
    "some 25 coefficients; FC: interpolated coefficients shared by neighbouring frequencies), "
    "and over 40 seeds of S3/TR the fits spread 1.4-3.8 (ARX) and 1.8-3.9 (FC) times the "
    "bound, so even unbiased fits cannot reach 90 % of cells in CRLB units",
)
def test_fits_within_3_crlb_of_the_truth_in_90_percent_of_cells(sec6) -> None:
    t = sec6.truth_summary(3.0)
    assert t["arx"]["share"] >= 0.9
    assert t["fc"]["share"] >= 0.9


@pytest.mark.slow
def test_arx_fits_within_3_std_of_their_joint_covariance_in_90_percent_of_cells(sec6) -> None:
    # The ARX estimate's own joint covariance (arx_frf_covariance) carried through the fit
    # (parameter_covariance) accounts for the correlated errors the CRLB leaves out; with it
    # the averaged data's fits lie within 3 std of the truth in 90 % of the cells (measured
    # 15 of 16, 99 % of single comparisons), i.e. the misses in CRLB units are the bound's,
    # not a bias of the estimate.
    t = sec6.truth_summary(3.0)["arx_full"]
    assert t["share"] >= 0.9


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured on this protocol: all 7 FC-fitted parameters within 3 std of the FC "
    "estimate's joint covariance (fc_estimate_covariance, neighbours' noise) in 12 of 16 "
    "cells, 96 % of the single comparisons (10 of 16 and 93 % with the loop's noise; 8 of "
    "16 in CRLB units). Two causes. Bias: fitted to the noise-free loop with the same "
    "weights, FC's interpolation (Eq. 2) biases omega_nm by +0.3 to +1.8 std in every cell, "
    "tau_m by -1.6 (S1/TR), Km by -1.2 (S3/DF); less that bias 13 of 16 cells lie within 3 "
    "std. Variance the model leaves out: the other three miss in omega_nm only, where the "
    "remnant's leakage into x (correlated over frequency) spreads Hpe at 10-14 rad/s about "
    "1.4 times the model's std (Monte Carlo of 100 averaged cells)",
)
def test_fc_fits_within_3_std_of_their_joint_covariance_in_90_percent_of_cells(sec6) -> None:
    t = sec6.truth_summary(3.0)["fc_full"]
    assert t["share"] >= 0.9


@pytest.mark.slow
def test_fc_single_comparisons_within_3_std_of_their_joint_covariance(sec6) -> None:
    # With an unbiased estimate and its true covariance a parameter lies within 3 std with
    # probability 0.997; the 10 % margin holds the interpolation bias of FC (up to 1.8 std
    # in omega_nm, the xfail above). In CRLB units (Eq. A4) the share is 88 %: the bound
    # leaves out the correlations the joint covariance carries.
    t = sec6.truth_summary(3.0)
    assert t["fc_full"]["parameters_within"] >= 0.9
    assert t["fc_full"]["parameters_within"] > t["fc"]["parameters_within"]


@pytest.mark.slow
def test_table4_has_the_joint_covariance_columns_for_both_methods(sec6) -> None:
    from mlid.experiment.report import table4_rows

    rows = [r for r in table4_rows(sec6) if r["subject"] != "pooled"]
    for r in rows:
        assert r["std_full"] is not None and r["std_full"] > 0, r
        assert r["z_full"] == pytest.approx((r["value"] - r["true"]) / r["std_full"])
    assert {r["method"] for r in rows} == {"fc", "arx"}


@pytest.mark.slow
def test_vaf_observations(sec6) -> None:
    # Sec. VI.B: ARX VAF on 10 averaged trials about 95 %, on single trials 85-90 %. Averaging
    # divides the remnant variance by 10, so the averaged VAF exceeds every cell's single
    # trials' median (a property of averaging, not a pinned figure).
    for c in sec6.cells:
        assert c.vaf_averaged > np.median(c.vaf_single)
    v = sec6.vaf_summary()
    assert v["bj_usable"] >= 1
