"""The azimuth-averaged maneuver model (issue #17) against the full periodic model.

The maneuver model is ``f`` averaged over 16 azimuths at fixed multiblade states: its steady
flights, poles and step responses differ from the full model's periodic orbit, linearization and
free flight by the periodic content the average removes. Measured on the small quasi-steady model
(3 modes, 8 stations), the figures in each test's docstring; docs/maneuver.md states them.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

import helisym
from helisym.analysis.inputs import step
from helisym.analysis.response import simulate
from helisym.maneuver import averaged_model, equilibrium, linear_model, response
from helisym.model.assembly import build_model
from helisym.model.linearize import linearize
from helisym.trim import FlightCondition

SMALL = dict(aero="quasi_steady", n_modes=3, n_elements=2, n_aero_stations=8)


@pytest.fixture(scope="module")
def setup():
    m = build_model(**SMALL)
    mm = averaged_model(m)
    out = {}
    for kn in (0.0, 120.0):
        c = FlightCondition.from_knots(kn)
        tr = helisym.trim(m, c, solver="newton")
        out[kn] = (c, tr, equilibrium(mm, c, start=tr))
    return m, mm, out


def test_the_average_and_the_position_rates(setup):
    """``f_avg`` is the mean of ``f`` over the 16 azimuths (1e-12 of its scale); the position rates
    are the body velocity in north-east-down axes; the Jacobian is exact (central differences)."""
    m, mm, cases = setup
    c, tr, eq = cases[120.0]
    rng = np.random.default_rng(2)
    x = eq.x + 0.01 * rng.normal(size=mm.n_states)
    x[m.states.index("psi")] = 0.7
    n = m.states.size
    om = m.aircraft.main_rotor.rotor_speed
    ref = np.mean([np.asarray(m.f_p(x[:n], eq.u, 2 * np.pi * k / 16 / om, eq.p), float).ravel() for k in range(16)],
                  axis=0)
    got = mm.evaluate(x, eq.u, eq.p)
    assert np.max(np.abs(got[:n] - ref)) <= 1e-12 * np.max(np.abs(ref))
    phi, th, psi = x[m.states.slice("attitude")]
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi), np.sin(psi)
    t_eb = np.array([[ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
                     [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp], [-st, sf * ct, cf * ct]])
    np.testing.assert_allclose(got[n:], t_eb @ x[m.states.slice("velocity")], rtol=1e-14, atol=1e-12)
    a, b = linear_model(mm, type(eq)(x=x, u=eq.u, p=eq.p, condition=c, residual=0.0, iterations=0), positions=True)
    h = 1e-6
    for j in (m.states.index("u"), m.states.index("q_flap1_1c"), n + 2):
        e = np.zeros(mm.n_states)
        e[j] = h
        fd = (mm.evaluate(x + e, eq.u, eq.p) - mm.evaluate(x - e, eq.u, eq.p)) / (2 * h)
        assert np.max(np.abs(a[:, j] - fd)) <= 1e-6 * max(np.max(np.abs(fd)), 1.0)
    with pytest.raises(ValueError, match="n_azimuth"):
        averaged_model(m, n_azimuth=2)


def test_steady_flight_against_the_harmonic_balance_trim(setup):
    """The averaged model's steady flight against the periodic trim: in hover the controls within
    0.005 deg (measured 0.001), at 120 kn within 0.5 deg (measured 0.27 deg, the tail rotor; pitch
    attitude 0.23 deg): the periodic content at 4/rev that the average leaves out."""
    m, _, cases = setup
    for kn, tol in ((0.0, 0.005), (120.0, 0.5)):
        _, tr, eq = cases[kn]
        assert eq.residual <= 1e-10
        assert np.max(np.abs(np.degrees(eq.u - tr.u))) < tol
        th = eq.x[m.states.index("theta")]
        assert abs(np.degrees(th - tr.attitude["theta"])) < tol
    # the 120 kn difference is real (the average is an approximation, not the orbit)
    assert np.max(np.abs(np.degrees(cases[120.0][2].u - cases[120.0][1].u))) > 0.05


def _paired(a, b):
    r, c = linear_sum_assignment(np.abs(a[:, None] - b[None, :]))
    return a[r], b[c]


def test_poles_against_the_averaged_linearization(setup):
    """Poles of the maneuver model at its steady flight against the averaged linearization of the
    periodic orbit (``linearize``): hover every pole within 0.5 % of max(|s|, 1) (measured 0.14 %);
    at 120 kn the rigid-body poles (|s| < 5 1/s) within 0.25 1/s (measured 0.18, the short period)."""
    m, mm, cases = setup
    for kn in (0.0, 120.0):
        _, tr, eq = cases[kn]
        a, _ = linear_model(mm, eq)
        ea, el = _paired(np.linalg.eigvals(a), np.linalg.eigvals(linearize(m, tr).A))
        if kn == 0.0:
            assert np.max(np.abs(ea - el) / np.maximum(np.abs(el), 1.0)) < 5e-3
        else:
            slow = np.abs(el) < 5.0
            assert slow.sum() >= 8 and np.max(np.abs(ea[slow] - el[slow])) < 0.25


def test_step_response_against_the_full_model(setup):
    """Half an inch of right lateral stick (ramped over 0.1 s at 0.1 s), 1 s: the roll rate of the
    maneuver model against the full model's free flight, within 1 % of the full model's peak in
    hover (measured 0.04 %) and 5 % at 120 kn (measured 3.4 %: the 4/rev the average removes)."""
    m, mm, cases = setup
    inp = step("delta_lat", 0.5, 0.1, ramp=0.1, units="in")
    ip = m.states.index("p")
    for kn, tol in ((0.0, 0.01), (120.0, 0.05)):
        _, tr, eq = cases[kn]
        t, x = response(mm, eq, inp, 1.0, t_out=np.arange(0.02, 1.0 + 1e-9, 0.02), rtol=1e-6, atol=1e-8)
        full = simulate(m, tr, inp, 1.0, t_out=t[1:], outputs=False, progress=False)
        peak = np.max(np.abs(full.y[:, ip]))
        assert peak > np.radians(2.0)
        assert np.max(np.abs(x[1:, ip] - full.y[:, ip])) < tol * peak


def test_an_equilibrium_that_does_not_converge_raises(setup):
    _, mm, cases = setup
    c, tr, _ = cases[120.0]
    with pytest.raises(RuntimeError, match="did not converge: largest scaled residual .* after 1 Newton"):
        equilibrium(mm, c, start=tr, max_iter=1, tol=1e-30)
