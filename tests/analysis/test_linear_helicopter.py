"""The linear analysis on the helicopter model itself (small configurations, trimmed orbits):
families, hover sanity, Floquet against the averaged model, condensation, stick inputs.

Model: 4 blade modes (lag 1, flap 1, flap 2, torsion 1), 8 aerodynamic and 3 unsteady stations,
4 elements: about a second to build and trim, the same physics as the full 218-state model.
"""
from __future__ import annotations

import numpy as np
import pytest

import helisym
from helisym.model.floquet import floquet, match_exponents
from helisym.model.linear import condense, frequency_response
from helisym.model.linearize import linearize, periodic_linearization, state_jacobians
from helisym.model.controls import mixing_matrix
from helisym.trim import FlightCondition

OPTS = dict(n_modes=4, n_aero_stations=8, n_unsteady_stations=3)


@pytest.fixture(scope="module")
def hover_unsteady():
    m = helisym.build_model(aero="unsteady", **OPTS)
    tr = helisym.trim(m, FlightCondition(airspeed=0.0), solver="newton")
    return m, tr, periodic_linearization(m, tr)


@pytest.fixture(scope="module")
def hover_qs():
    m = helisym.build_model(aero="quasi_steady", **OPTS)
    tr = helisym.trim(m, FlightCondition(airspeed=0.0), solver="newton")
    return m, tr, periodic_linearization(m, tr)


def test_model_linearization_carries_families_units_and_mixing(hover_unsteady):
    m, tr, plm = hover_unsteady
    lm = plm.averaged()
    assert m.modes.labels == ("lag 1", "flap 1", "flap 2", "torsion 1")
    assert set(lm.families.values()) == {"flap", "lag", "torsion"}
    p = lm.poles()
    assert set(p.group_names) == {"rigid_body", "flap", "lag", "torsion", "inflow", "unsteady_aero", "tail"}
    assert lm.outputs.units[lm.outputs.names.index("p")] == "rad/s"
    assert lm.outputs.units[lm.outputs.names.index("phi")] == "rad"
    assert np.allclose(lm.operating_point["stick_mixing_rad_per_m"], mixing_matrix(m.aircraft.controls), rtol=0)
    assert lm.operating_point["airspeed_m_s"] == 0.0 and lm.operating_point["n_psi"] == 128
    # torsion 1 (about 4.3/rev in vacuum, rotating frame) appears at s, s +- i Omega in multiblade
    # coordinates; the unsteady aerodynamics lowers it in hover (measured 2.9-5.0/rev)
    tors = [s for s, g in zip(p.eigenvalues, p.dominant_group) if g == "torsion" and s.imag > 0]
    assert len(tors) == 4
    nu = np.sort(np.abs(np.array(tors).imag)) / plm.rotor_speed
    assert 2.5 < nu[0] and nu[-1] < 6.5


def test_hover_linear_model_is_sane(hover_unsteady, hover_qs):
    """Hover regression: the inflow wind axes were undefined at zero airspeed (eigenvalue -2e9 1/s
    before the fix); the quasi-steady torsion modes were unstable (zeta -0.5 %) before the
    three-quarter-chord pitch damping. Rotor modes must be damped and nothing absurdly fast."""
    for _, _, plm in (hover_unsteady, hover_qs):
        p = plm.averaged().poles()
        e = p.eigenvalues
        # fastest physics: the noncirculatory airfoil states, ~ 2 V / c ~ 1e4 1/s at the tip (below 2e4)
        assert np.abs(e).max() < 2e4
        rotor = np.array([g in ("flap", "lag", "torsion") for g in p.dominant_group])
        assert rotor.sum() >= 20
        assert p.damping[rotor].min() > 0.02, np.sort(p.damping[rotor])[:4]
        # only the rigid-body modes (hover: slow, weakly unstable) may be in the right half plane
        unstable = e.real > 1e-9
        assert all(p.dominant_group[i] == "rigid_body" for i in np.flatnonzero(unstable))
        assert e.real.max() < 0.5
    # the unsteady-aero poles are well damped, at |s| above about 1/rev (seed paper Fig. 8)
    _, _, plm = hover_unsteady
    p = plm.averaged().poles()
    ua = np.array([g == "unsteady_aero" for g in p.dominant_group])
    assert p.damping[ua].min() > 0.5
    assert np.abs(p.eigenvalues[ua]).min() > 0.8 * plm.rotor_speed


def test_exact_matches_finite_differences_on_the_trimmed_orbit(hover_unsteady):
    """Central differences (relative step h = 1e-6) carry a truncation error ~h^2 |f'''| and a
    round-off ~eps |f| / h ~ 2e-10 of a row's scale; the exact Jacobian must match them to 1e-6
    of each row's largest entry -- three orders above the measured 1e-9, and far below any
    wrong or missing term."""
    m, tr, _ = hover_unsteady
    for psi in (0.0, 1.1):
        y = tr.periodic_state(psi)
        t = psi / m.aircraft.main_rotor.rotor_speed
        a, b = state_jacobians(m, y, tr.u, t, p=tr.p)
        a_fd, b_fd = state_jacobians(m, y, tr.u, t, p=tr.p, method="finite_difference")
        sa = np.maximum(np.abs(a).max(axis=1, keepdims=True), 1e-3)
        sb = np.maximum(np.abs(b).max(axis=1, keepdims=True), 1e-3)
        assert np.max(np.abs(a - a_fd) / sa) < 1e-6
        assert np.max(np.abs(b - b_fd) / sb) < 1e-6
    # the averaged models of both methods agree as well (same grid, same transformation)
    lm_e = linearize(m, tr, n_psi=8)
    lm_f = linearize(m, tr, n_psi=8, method="finite_difference")
    s = np.maximum(np.abs(lm_e.A).max(axis=1, keepdims=True), 1e-3)
    assert np.max(np.abs(lm_e.A - lm_f.A) / s) < 1e-6
    assert lm_f.operating_point["method"] == "finite_difference"


def test_hover_averaged_poles_are_floquet_exponents(hover_qs):
    """In hover the multiblade matrices are nearly constant: only the small trim cyclic and the
    fuselage and tail asymmetry make them periodic, and the averaging error is second order in
    that periodic part. The Floquet exponents (Magnus monodromy over the period pi / Omega,
    exact Jacobians) must equal the averaged poles modulo the branch spacing 2 Omega: to
    4e-3 max(|s|, 1 1/s) (measured on this model: 2.0e-3, 2.6e-3 1/s on the slow real mode at
    -1.29 1/s, 0.02 1/s on the 109 rad/s flap 2 mode; the slow mode's averaging error was 1.99e-3
    already before the quasi-steady pitch damping took the table's slope, -C_N_alpha / 16, and
    2.007e-3 after, so the former bound 2e-3 had no margin). Integration error: the step-halving
    change is below 1e-4 1/s."""
    m, tr, plm = hover_qs
    avg = plm.averaged().poles().eigenvalues
    assert plm.period() == pytest.approx(np.pi / plm.rotor_speed, rel=1e-12)   # N/2 per rev
    res = plm.floquet(n_steps=24)
    half = plm.floquet(n_steps=12)
    assert res.reliable.all()
    # the Magnus steps on several threads (the model's Jacobians evaluated at once, each periodic
    # model fresh: no cached Jacobian): the same monodromy matrix bit for bit as one thread
    one, three = (periodic_linearization(m, tr).floquet(n_steps=24, workers=w) for w in (1, 3))
    assert np.array_equal(one.monodromy, three.monodromy) and np.array_equal(one.monodromy, res.monodromy)
    mt = match_exponents(res.exponents, avg, res.frequency)
    scale = np.maximum(np.abs(avg), 1.0)
    assert np.max(np.abs(mt.difference) / scale) < 4e-3
    assert match_exponents(half.exponents, mt.exponents, half.frequency).max_difference < 1e-4
    # the comparison can fail: the model frozen at one azimuth has other poles (rate terms of the
    # transformation are there, but the frozen matrix is not the average)
    frozen = np.linalg.eigvals(plm.frozen(0.3).A)
    assert match_exponents(res.exponents, frozen, res.frequency).max_difference > 1e-2


def test_floquet_is_invariant_under_the_multiblade_transformation(hover_unsteady):
    """The multiblade transformation of the per-blade unsteady states is a Lyapunov (periodic)
    transformation: the multipliers of the rotating-frame Jacobians and of the transformed
    equations are the same. Both monodromies over 2 pi / Omega by Magnus; the rotating-frame one
    is the less accurate (per-blade states with 1/rev coefficients): measured multiplier
    differences 3.8e-3, 2.3e-4, 1.4e-5 at 24, 48, 96 steps (fourth order), so 96 steps and a
    tolerance of 1e-4 on the resolved multipliers (|mu| > 1e-6)."""
    m, tr, plm = hover_unsteady
    om = plm.rotor_speed
    T = 2 * np.pi / om

    def a_rot(t):
        return state_jacobians(m, tr.periodic_state(om * t), tr.u, t, p=tr.p)[0]

    r_rot = floquet(a_rot, T, method="magnus", n_steps=96)
    r_mbc = plm.floquet(n_steps=48, period=T)
    big = np.abs(r_rot.multipliers) > 1e-6
    mu_r = np.sort_complex(r_rot.multipliers[big])
    mu_m = r_mbc.multipliers[np.abs(r_mbc.multipliers) > 1e-6]
    assert mu_r.size == mu_m.size
    cost = np.abs(mu_r[:, None] - mu_m[None, :])
    from scipy.optimize import linear_sum_assignment

    i, j = linear_sum_assignment(cost)
    assert cost[i, j].max() < 1e-4


def test_condensation_preserves_dc_gain_of_the_helicopter(hover_unsteady):
    """Eq. (24) with B, C, D keeps D - C A^-1 B exactly; numerically to cond(A) eps. The heading
    psi (a pure integrator nothing depends on) is dropped first to make A invertible."""
    _, _, plm = hover_unsteady
    lm = plm.averaged().subsystem(outputs=["p", "q", "phi", "theta", "u", "v", "w"]).drop_states("psi")
    red = condense(lm, "unsteady_aero")
    assert red.n_states == lm.n_states - sum(g == "unsteady_aero" for g in lm.states.groups)
    assert "unsteady_aero" not in red.poles().group_names
    g_full, g_red = lm.dc_gain(), red.dc_gain()
    kappa = np.linalg.cond(lm.A)
    tol = max(1e-10, 1e3 * np.finfo(float).eps * kappa)
    assert np.max(np.abs(g_full - g_red)) <= tol * np.abs(g_full).max()
    # ... and the low-frequency response; not the high-frequency one
    w = np.array([0.01, 200.0])
    hf = frequency_response(lm, "lateral_stick", "p", w).response
    hr = frequency_response(red, "lateral_stick", "p", w).response
    assert abs(hr[0] - hf[0]) < 1e-3 * abs(hf[0])
    assert abs(hr[1] - hf[1]) > 1e-3 * abs(hf[1])


def test_stick_response_of_the_helicopter_is_mixing_times_pitch_response(hover_unsteady):
    m, _, plm = hover_unsteady
    lm = plm.averaged()
    G = mixing_matrix(m.aircraft.controls) * 0.0254           # rad per inch
    w = np.logspace(-1, 2, 25)
    for j, stick in enumerate(("collective_stick", "longitudinal_stick", "lateral_stick", "pedal")):
        h = frequency_response(lm, stick, "p", w).response
        expect = sum(G[i, j] * frequency_response(lm, name, "p", w, angle_unit="rad").response * 180 / np.pi
                     for i, name in enumerate(lm.inputs.names))
        assert np.allclose(h, expect, rtol=1e-10, atol=0)
