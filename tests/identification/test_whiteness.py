"""Ljung-Box whiteness test of residuals, against the distribution of white noise."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal

from identification.errors import InputError
from identification.jsonio import dumps
from identification.whiteness import whiteness_test


def test_whiteness_test_separates_white_from_coloured() -> None:
    rng = np.random.default_rng(5)
    white = rng.standard_normal((50, 2000))
    wt = whiteness_test(white)
    # Under H0 the p-values are uniform: about 1 % of 50 below 0.01 (binomial, at most 4
    # with probability 0.9998).
    assert np.count_nonzero(~wt.white) <= 4
    # The 99 % band of a white sequence, z_0.995 / sqrt(N) with z_0.995 = 2.5758.
    assert wt.bound == pytest.approx(2.5758 / np.sqrt(2000), rel=1e-4)
    # AR(1) with pole 0.3: r(k) = 0.3^k, so Q ~ N sum r(k)^2 = 2000 * 0.099 = 198 on 25
    # degrees of freedom, p ~ 1e-28; 1e-6 is far above that.
    coloured = scipy.signal.lfilter([1.0], [1.0, -0.3], white, axis=-1)
    assert np.all(whiteness_test(coloured).p_value < 1e-6)


def test_whiteness_summary_is_strict_json() -> None:
    eps = np.random.default_rng(0).standard_normal((3, 500))
    d = whiteness_test(eps, max_lag=10).to_dict()
    back = json.loads(dumps(d), parse_constant=lambda c: pytest.fail(f"non-strict {c}"))
    assert back["max_lag"] == 10 and len(back["p_value"]) == 3
    assert all(isinstance(v, bool) for v in back["white"])
    single = whiteness_test(eps[0], max_lag=10).to_dict()
    assert isinstance(single["q"], float) and isinstance(single["white"], bool)
    with pytest.raises(InputError, match="max_lag must be below the number of residuals 500"):
        whiteness_test(eps, max_lag=500)
