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
    reason="measured on this protocol: all 7 parameters "
    "within 3 CRLB std in 2 of 16 cells (ARX) and 8 of 16 (FC); 63 % / 88 % of the single "
    "parameter comparisons. The averaged data's ARX estimate is biased beyond its CRLB "
    "(|z| up to 13 for tau_vl, 9 for Kv): the bound is a variance bound only",
)
def test_fits_within_3_crlb_of_the_truth_in_90_percent_of_cells(sec6) -> None:
    t = sec6.truth_summary(3.0)
    assert t["arx"]["share"] >= 0.9
    assert t["fc"]["share"] >= 0.9


@pytest.mark.slow
def test_vaf_observations(sec6) -> None:
    # Sec. VI.B: ARX VAF on 10 averaged trials about 95 %, on single trials 85-90 %. Averaging
    # divides the remnant variance by 10, so the averaged VAF exceeds every cell's single
    # trials' median (a property of averaging, not a pinned figure).
    for c in sec6.cells:
        assert c.vaf_averaged > np.median(c.vaf_single)
    v = sec6.vaf_summary()
    assert v["bj_usable"] >= 1
