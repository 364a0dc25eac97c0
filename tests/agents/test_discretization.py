"""The delayed first-order-hold discretisation against a 40x finer simulation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from agents.discretization import foh_delay_discretize


def _run_filter(filt, v: np.ndarray) -> np.ndarray:
    """Run a DelayedFilter over samples v (zero history before the start)."""
    m = filt.m
    pad = np.r_[np.zeros(m + 2), v]
    s = np.zeros(filt.n_states)
    y = np.empty(v.size)
    for k in range(v.size):
        V = pad[[k + 2, k + 1, k]]  # v_{k-m}, v_{k-m-1}, v_{k-m-2}
        s = filt.Phi @ s + filt.G @ V
        y[k] = filt.C @ s + filt.D * ((1 - filt.alpha) * V[0] + filt.alpha * V[1])
    return y


@pytest.mark.parametrize("delay", [0.0, 0.013, 0.325, 0.29])
def test_foh_delay_discretisation_is_exact_for_piecewise_linear_input(delay: float) -> None:
    # Reference: lsim on a 40x finer grid of the delayed piecewise-linear interpolant.
    # lsim interpolates its input linearly, so it is exact where all kinks are grid points
    # (delays that are multiples of dt/40); 0.013 s is not, which bounds that error by the
    # fine grid's own interpolation error (1e-6 relative).
    dt, fine = 0.01, 40
    num, den = [0.17 * 144 * 2.93, 0.17 * 144], [1.0, 7.2, 144.0]
    rng = np.random.default_rng(0)
    v = np.cumsum(rng.standard_normal(300)) * 0.01
    v[:5] = 0.0  # start at rest: both conventions agree on the input before t = 0
    filt = foh_delay_discretize(num, den, delay, dt)
    y = _run_filter(filt, v)
    t_fine = np.arange(300 * fine) * dt / fine
    w = np.interp(t_fine - delay, dt * np.arange(300), v, left=0.0)
    _, y_ref, _ = scipy.signal.lsim((num, den), w, t_fine)
    tol = 1e-10 if delay * fine / dt == round(delay * fine / dt) else 1e-5
    assert_allclose(y, y_ref[::fine], atol=tol * np.abs(y_ref).max())


def test_frf_of_the_recursion_is_the_delayed_filter() -> None:
    # 1/(s + 1) behind a whole-sample delay (0.05 s = 5 samples): the recursion's FRF is
    # e^{-j w tau} / (j w + 1) up to the triangle hold's (w dt)^2 / 12 (8e-6 at 1 rad/s with
    # dt = 0.01 s); the tolerance is twice that bound at the highest frequency.
    filt = foh_delay_discretize([1.0], [1.0, 1.0], 0.05, 0.01)
    assert filt.m == 5 and filt.alpha == 0.0
    w = np.array([0.01, 0.1, 1.0])
    expected = np.exp(-1j * w * 0.05) / (1j * w + 1)
    assert_allclose(filt.frf(w, 0.01), expected, rtol=(1.0 * 0.01) ** 2 / 12 * 2)


def test_bad_delays_and_steps_are_refused() -> None:
    with pytest.raises(ValueError, match="delay must be"):
        foh_delay_discretize([1.0], [1.0, 1.0], -0.1, 0.01)
    with pytest.raises(ValueError, match="dt must be > 0"):
        foh_delay_discretize([1.0], [1.0, 1.0], 0.1, 0.0)
