"""ARMAX, output-error and Box-Jenkins models by prediction-error minimisation, against known
answers.

Known answers: a simulated output-error process and an ARMAX process (noise model ``C/A``,
which ``1/A`` cannot make) of known FRFs. A consistent estimator with the right asymptotic
covariance puts the truth within a few of its own standard deviations (Eqs. 16-17); ARX,
whose noise model is wrong for these processes, is biased (Ljung 1999, Ch. 8), its errors
many standard deviations.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from identification.arx import arx_fit
from identification.checks import SignalError
from identification.errors import InputError
from identification.orders import OrderError
from identification.pem import PemOrders, pem_fit, pem_identify

DT = 0.1


def _oe_data(rng: np.random.Generator, noise: str) -> tuple[np.ndarray, ...]:
    """``u = Be/F q^-2 e + Bx/F q^-1 (-x) + v`` and the true FRFs at 40 frequencies."""
    F = np.poly([0.9, 0.7 * np.exp(0.6j), 0.7 * np.exp(-0.6j)]).real
    be, bx = np.array([0.3, 0.2]), np.array([-0.1, 0.25])
    n = 3000
    e = scipy.signal.lfilter([1.0], [1.0, -0.5], rng.standard_normal(n))
    x = scipy.signal.lfilter([1.0, 0.3], [1.0, -0.7], rng.standard_normal(n))
    if noise == "white":  # output error: noise model 1, not 1/A
        v = 0.3 * rng.standard_normal(n)
    else:  # ARMAX: noise model C/A with C = 1 - 0.8 q^-1 (a zero 1/A cannot make)
        v = scipy.signal.lfilter([1.0, -0.8], F, 0.2 * rng.standard_normal(n))
    u = (
        scipy.signal.lfilter(np.r_[0.0, 0.0, be], F, e)
        + scipy.signal.lfilter(np.r_[0.0, bx], F, -x)
        + v
    )
    w = np.linspace(0.05, 0.95 * np.pi / DT, 40)
    z = np.exp(-1j * w * DT)
    he = np.polyval(be[::-1], z) * z**2 / np.polyval(F[::-1], z)
    hx = np.polyval(bx[::-1], z) * z / np.polyval(F[::-1], z)
    return u, e, x, w, he, hx


def _z(m, w, he, hx) -> np.ndarray:
    """Errors of |H| and angle H in units of the model's own standard deviations (Eqs. 16-17)."""
    Hpe, Hpx = m.frf(w)
    s = m.frf_std(w)
    return np.concatenate(
        [
            (np.abs(Hpe) - np.abs(he)) / s["std_mag_Hpe"],
            (np.abs(Hpx) - np.abs(hx)) / s["std_mag_Hpx"],
            np.degrees(np.angle(Hpe / he)) / s["std_phase_Hpe"],
            np.degrees(np.angle(Hpx / hx)) / s["std_phase_Hpx"],
        ]
    )


@pytest.mark.parametrize(("noise", "structure"), [("white", "oe"), ("armax", "armax")])
def test_richer_model_is_consistent_where_arx_is_biased(noise, structure) -> None:
    rng = np.random.default_rng(2)
    arx_orders = (3, 2, 2, 2, 1)
    for _ in range(3):
        u, e, x, w, he, hx = _oe_data(rng, noise)
        models = {
            structure: pem_fit(
                u, e, x, DT, structure, PemOrders.for_structure(structure, arx_orders, nc=1)
            ),
            "bj": pem_fit(u, e, x, DT, "bj", PemOrders.for_structure("bj", arx_orders, nc=1, nd=1)),
        }
        for m in models.values():
            assert m.success
            # Consistent, with the right covariance: z ~ N(0, 1) at each of the 160 values;
            # P(|z| > 4.5) = 7e-6 each, and they are strongly correlated (measured max 2.7).
            assert np.abs(_z(m, w, he, hx)).max() < 4.5
        # ARX with the true orders is biased: its RMS z would be ~1 if it were consistent
        # (measured 4.5-13).
        z_arx = _z(arx_fit(u, e, x, DT, arx_orders), w, he, hx)
        assert np.sqrt(np.mean(z_arx**2)) > 3


def test_oe_covariance_agrees_with_monte_carlo() -> None:
    rng = np.random.default_rng(4)
    thetas, stds = [], []
    for _ in range(40):
        u, e, x, *_ = _oe_data(rng, "white")
        m = pem_fit(u, e, x, DT, "oe", PemOrders(nb_e=2, nb_x=2, nf=3, nk_e=2, nk_x=1))
        thetas.append(m.theta)
        stds.append(m.std)
    # A sample std from 40 realisations has a relative error of 1/sqrt(2*39) = 11 %; 35 % is
    # 3.1 of them for each of the 7 parameters.
    assert_allclose(np.std(thetas, axis=0, ddof=1) / np.mean(stds, axis=0), 1.0, atol=0.35)


def test_pem_identify_is_pem_fit_of_the_run(paper_10hz) -> None:
    run = paper_10hz.run(0)
    orders = PemOrders(nb_e=8, nb_x=8, nf=5, nc=1, nd=2, nk_e=3, nk_x=2)
    fre = pem_identify(run, structure="bj", orders=orders)
    assert fre.method == "bj" and fre.Hpe.shape == (24,)
    # The episode entry is the fit of the run at its input frequencies (by construction).
    m = pem_fit(run.u, run.e, run.x, run.dt, "bj", orders)
    assert_allclose(fre.Hpx, m.frf(fre.omega)[1], rtol=1e-12)
    assert_allclose(fre.std_phase_Hpe, m.frf_std(fre.omega)["std_phase_Hpe"], rtol=1e-12)
    assert fre.settings["orders"] == orders.to_dict() and fre.settings["converged"] is m.success


def test_bad_pem_input_is_refused(paper_10hz) -> None:
    u, e, x, *_ = _oe_data(np.random.default_rng(4), "white")
    with pytest.raises(OrderError, match="a OE model has no nc"):
        pem_fit(u, e, x, DT, "oe", PemOrders(nb_e=2, nb_x=2, nf=3, nc=1))
    with pytest.raises(OrderError, match="more parameters than data"):
        pem_fit(u[:40], e[:40], x[:40], DT, "oe", PemOrders(nb_e=20, nb_x=20, nf=3))
    with pytest.raises(InputError, match="structure must be one of"):
        pem_identify(paper_10hz.run(0), structure="arx")
    with pytest.raises(SignalError, match="takes one run"):
        pem_fit(np.stack([u, u]), np.stack([e, e]), np.stack([x, x]), DT, "oe", PemOrders(nf=1))
    with pytest.raises(TypeError, match="orders must be PemOrders"):
        pem_fit(u, e, x, DT, "oe", (1, 1, 1, 0, 0))
    with pytest.raises(OrderError, match="nb_e must be >= 1"):
        PemOrders(nb_e=0)


def test_unusable_pem_runs_are_flagged_not_returned(paper_10hz) -> None:
    """A fit stopped at the evaluation limit is not a minimum: NaN and flagged, per run.

    Known by construction: with ``max_nfev=2`` no Box-Jenkins minimisation of 26+ parameters
    can end within the limit, so every run is flagged ``at_evaluation_limit``; with the default
    limit the runs that are usable carry finite estimates and no flag.
    """
    ep = paper_10hz.stacked()
    first = {s: getattr(ep, s)[:3] for s in ("ft", "fd", "e", "u", "x")}
    three = dataclasses.replace(ep, n=None, **first)
    est = pem_identify(three, structure="bj", arx_orders=(8, 8, 8, 3, 2), max_nfev=2)
    assert est.flags["at_evaluation_limit"].all()
    assert np.isnan(est.Hpe).all() and np.isnan(est.std_mag_Hpe).all()
    assert est.settings["usable"] == [False, False, False]
    est = pem_identify(three, structure="armax", arx_orders=(8, 8, 8, 3, 2))
    usable = np.array(est.settings["usable"])
    bad = est.flags["unstable"] | est.flags["at_evaluation_limit"]
    assert np.array_equal(bad[:, 0], ~usable)
    assert np.all(np.isfinite(est.Hpe[usable])) and np.all(np.isnan(est.Hpe[~usable]))
