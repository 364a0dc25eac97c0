"""The one pilot-model FRF (Fig. 5, Eqs. (19)-(20)) against answers obtained another way."""

from __future__ import annotations

import cmath

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from identification.errors import MlidError
from identification.fit import pilot_model_jacobian
from identification.pilot_model import (
    PilotModelParameters,
    neuromuscular_frf,
    pilot_model_frf,
    vestibular_frf,
)

OMEGA = np.geomspace(0.05, 60.0, 300)


def control_reference(p: PilotModelParameters, omega: np.ndarray) -> tuple[np.ndarray, ...]:
    """``Hpe``, ``Hpx`` from python-control transfer functions built from the parameters.

    The rational parts are polynomials evaluated by python-control; the delays are exact
    (``exp(-j omega tau)`` multiplied in numerically, no Pade approximation).
    """
    s = control.tf("s")
    hnm = p.omega_nm**2 / (s**2 + 2 * p.zeta_nm * p.omega_nm * s + p.omega_nm**2)
    visual = p.Kv * (1 + p.tau_vl * s) * hnm
    vestibular = p.Km * s * (1 + p.tau_v1 * s) / (1 + p.tau_v2 * s) * hnm  # on the roll rate
    jw = 1j * omega
    hpe = visual(jw) * np.exp(-jw * p.tau_v)
    hpx = (s * vestibular)(jw) * np.exp(-jw * p.tau_m)  # Hpx acts on x: one more s
    return hpe, hpx


#: Table 1, and a pilot with another lead, delays, neuromuscular mode and vestibular constants.
PILOTS = [
    PilotModelParameters(),
    PilotModelParameters(tau_v1=0.3, tau_v2=2.0).with_fit_vector(
        [0.6, 1.1, 0.25, 0.9, 0.18, 0.45, 15.0]
    ),
]


@pytest.mark.parametrize("params", PILOTS)
def test_frf_equals_python_control_transfer_functions(params):
    hpe, hpx = pilot_model_frf(params.fit_vector(), OMEGA, params.tau_v1, params.tau_v2)
    ref_pe, ref_px = control_reference(params, OMEGA)
    # two evaluations of the same rational function (factored products here, expanded
    # polynomials in python-control): rounding only, amplified by at most the polynomial
    # cancellation near the neuromuscular resonance; 1e-11 is far above that and far below
    # any modelling error
    assert_allclose(hpe, ref_pe, rtol=1e-11)
    assert_allclose(hpx, ref_px, rtol=1e-11)
    # the methods are the same function
    assert_allclose(params.Hpe(OMEGA), ref_pe, rtol=1e-11)
    assert_allclose(params.Hpx(OMEGA), ref_px, rtol=1e-11)


def test_frf_by_hand_at_the_neuromuscular_frequency():
    """At ``omega = omega_nm`` Eq. (20) reduces to ``Hnm = 1 / (2 zeta j) = -j / (2 zeta)``."""
    p = PilotModelParameters()
    w = p.omega_nm  # 12 rad/s
    hnm = -1j / (2 * p.zeta_nm)
    hv = (1 + 1j * w * p.tau_v1) / (1 + 1j * w * p.tau_v2)
    hpe = p.Kv * (1 + 1j * w * p.tau_vl) * cmath.exp(-1j * w * p.tau_v) * hnm
    hpx = p.Km * (1j * w) ** 2 * hv * cmath.exp(-1j * w * p.tau_m) * hnm
    # a handful of complex operations on either side: rounding, a few ulp
    assert_allclose(neuromuscular_frf(w, p.zeta_nm, p.omega_nm), hnm, rtol=1e-14)
    assert_allclose(p.Hpe(w), hpe, rtol=1e-14)
    assert_allclose(p.Hpx(w), hpx, rtol=1e-14)


def test_frf_limits():
    """At zero frequency ``Hnm = Hv = 1``, ``Hpe = Kv``, ``Hpx = 0``; at high frequency
    ``Hv -> tau_v1 / tau_v2`` (Eq. (19))."""
    p = PilotModelParameters()
    hpe, hpx = pilot_model_frf(p.fit_vector(), 0.0)
    assert hpe == p.Kv and hpx == 0  # exact: every factor is 1 or 0 at s = 0
    assert_allclose(vestibular_frf(1e9, p.tau_v1, p.tau_v2), p.tau_v1 / p.tau_v2, rtol=1e-8)
    # (the 1e-8: the first-order remainder 1 / (tau_v1 omega) at omega = 1e9 rad/s)


def test_frf_is_vectorised_over_parameter_sets():
    base = PilotModelParameters()
    rng = np.random.default_rng(0)
    theta = base.fit_vector() * rng.uniform(0.5, 1.5, (2, 3, 7))
    hpe, hpx = pilot_model_frf(theta, OMEGA)
    assert hpe.shape == hpx.shape == (2, 3, OMEGA.size)
    for idx in np.ndindex(2, 3):
        p = base.with_fit_vector(theta[idx])
        # the same arithmetic for one set and for many: equal to the bit
        assert np.array_equal(hpe[idx], p.Hpe(OMEGA)) and np.array_equal(hpx[idx], p.Hpx(OMEGA))
    # the methods keep omega's shape: a scalar for a scalar, a grid for a grid
    assert np.ndim(base.Hpe(2.0)) == 0
    assert base.Hpx(np.ones((4, 5))).shape == (4, 5)


def test_jacobian_model_is_the_frf():
    """The Jacobian writes the model again as products of its derivatives' factors."""
    theta = PilotModelParameters().fit_vector() * np.array([[1.0] * 7, [0.7] * 7])
    hpe, hpx, _, _ = pilot_model_jacobian(theta, OMEGA)
    ref_pe, ref_px = pilot_model_frf(theta, OMEGA)
    # the same products in another order: rounding only
    assert_allclose(hpe, ref_pe, rtol=1e-14)
    assert_allclose(hpx, ref_px, rtol=1e-14)


def test_bad_parameter_sets_are_rejected():
    with pytest.raises(MlidError, match=r"theta must have shape \(\.\.\., 7\)"):
        pilot_model_frf(np.ones(6), OMEGA)
    with pytest.raises(MlidError, match="omega_nm must be > 0"):
        PilotModelParameters(omega_nm=0.0)
    with pytest.raises(MlidError, match="expected 7 parameters"):
        PilotModelParameters().with_fit_vector(np.ones(9))
