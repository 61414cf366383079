"""Rotor speed as a runtime parameter (issue #15): one built model trims, optimizes, linearizes and
simulates at any rotor speed, the same equations as a model rebuilt at that speed in the same
blade modes.

``build_model(design=("rotor_speed",))`` carries ``Omega = Omega_0 + d`` through everything the
speed touches: the azimuth ``psi = Omega t``, the blades' rotating frame (centrifugal stiffening,
Coriolis), the tip speed of the wind and of the inflow's units, the inflow's time scale, the
airframe's wake velocity ``lambda_0 Omega R`` and the tail rotor geared to the main rotor; the
trim's instants ``t_i = psi_i / Omega`` and rates ``Omega d/dpsi``. Its blade modes stay those of
the build's modal speed. The reference is a model built with the aircraft at the new speed
(``Aircraft.at_rotor_speed``) and its modes computed at the nominal speed
(``build_model(modal_rotor_speed=...)``): the same equations, so they agree to round-off.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import helisym.model.assembly as assembly
from helisym.model.assembly import build_model
from helisym.model.linearize import linearize
from helisym.trim import FlightCondition, trim

SMALL = dict(aero="quasi_steady", n_modes=3, n_elements=2, n_aero_stations=8)
SMALL_US = dict(aero="unsteady", n_modes=3, n_elements=2, n_aero_stations=8, n_unsteady_stations=2)
#: the speeds of the checks, fractions of the nominal one (the UH-60A governs 95-101 %)
FRACTIONS = (0.95, 1.04)


@pytest.fixture(scope="module")
def model():
    return build_model(design=("rotor_speed",), **SMALL)


def _rebuilt(model, fraction, **cfg):
    """The aircraft at ``fraction`` of its rotor speed, modes at the nominal speed."""
    ac = model.aircraft
    w0 = ac.main_rotor.rotor_speed
    return build_model(ac.at_rotor_speed(fraction * w0), modal_rotor_speed=w0, **cfg)


def _p(model, fraction):
    p = np.array(model.p0, float)
    p[model.parameter_names.index("rotor_speed")] = (fraction - 1.0) * model.rotor_speed()
    return p


def test_right_hand_side_equals_the_rebuilt_model():
    """``f_p``, its structured Jacobian and the outputs at ``Omega`` equal the rebuilt model's to
    1e-12 of their scale at random states (unsteady model: every speed-dependent term;
    measured 1e-19 relative in f, 6e-13 absolute in entries of order 1e3 in the Jacobian)."""
    m = build_model(design=("rotor_speed",), **SMALL_US)
    rng = np.random.default_rng(3)
    for frac in FRACTIONS:
        ref = _rebuilt(m, frac, **SMALL_US)
        p, p_ref = _p(m, frac), np.array(ref.p0, float)
        assert m.rotor_speed(p) == pytest.approx(ref.rotor_speed(), rel=1e-15)
        for _ in range(2):
            y = 0.05 * rng.normal(size=m.n_states)
            u, t = np.array([0.2, 0.01, -0.02, 0.1]), rng.uniform(0.0, 0.3)
            fa, fb = (np.array(f).ravel() for f in (m.f_p(y, u, t, p), ref.f_p(y, u, t, p_ref)))
            assert np.max(np.abs(fa - fb)) <= 1e-12 * np.max(np.abs(fb))
            # (the Jacobian Function's last input is the nominal output, which it reuses)
            ja, jb = m.f_p.jacobian()(y, u, t, p, fa), ref.f_p.jacobian()(y, u, t, p_ref, fb)
            for a, b in zip(ja[:3], jb[:3]):                      # y, u, t columns
                a, b = np.array(a), np.array(b)
                assert np.max(np.abs(a - b)) <= 1e-12 * max(np.max(np.abs(b)), 1.0)
            oa, ob = m.outputs_p(y, u, t, p), ref.outputs_p(y, u, t, p_ref)
            for a, b in zip(oa, ob):
                a, b = np.array(a), np.array(b)
                assert np.max(np.abs(a - b)) <= 1e-12 * max(np.max(np.abs(b)), 1.0)
        # the speed does change the model
        assert np.max(np.abs(np.array(m.f_p(y, u, t, p)) - np.array(m.f(y, u, t)))) > 1e-3


def test_rotor_speed_derivative_against_finite_differences():
    """The structured Jacobian's rotor-speed column against central differences of ``f_p``
    to 1e-6 of
    the column's scale (step 1e-4 rad/s: truncation ~1e-8 f''' and round-off ~1e-12 f / h; measured
    2e-8)."""
    m = build_model(design=("rotor_speed",), **SMALL_US)
    rng = np.random.default_rng(4)
    y = 0.05 * rng.normal(size=m.n_states)
    u, t = np.array([0.2, 0.01, -0.02, 0.1]), 0.11
    p = _p(m, 0.97)
    k = m.parameter_names.index("rotor_speed")
    jp = np.array(m.f_p.jacobian()(y, u, t, p, m.f_p(y, u, t, p))[3])[:, k]
    h = 1e-4
    pp, pm = p.copy(), p.copy()
    pp[k] += h
    pm[k] -= h
    fd = (np.array(m.f_p(y, u, t, pp)).ravel() - np.array(m.f_p(y, u, t, pm)).ravel()) / (2 * h)
    assert np.max(np.abs(jp - fd)) <= 1e-6 * np.max(np.abs(fd))


@pytest.fixture(scope="module")
def turns(model):
    """(condition, the rebuilt model, its trim) at each speed: a 3 deg/s turn at 90 kn, so the
    heading ``r t`` and the instants ``t_i = psi_i / Omega`` are in the equations."""
    out = []
    for frac in FRACTIONS:
        cond = FlightCondition.from_knots(90.0, turn_rate_deg_s=3.0, rotor_speed=frac * model.rotor_speed())
        ref = _rebuilt(model, frac, **SMALL)
        out.append((cond, ref, trim(ref, cond, solver="newton", tol=1e-12)))
    return out


def test_trims_on_one_model_equal_the_rebuilt_models(model, turns, monkeypatch):
    """Each speed is one trim of the same model (``build_model`` raises here), equal to the rebuilt
    model's to 1e-9 rad in controls and attitudes and 1e-9 relative in power and thrust
    (measured 1e-14)."""
    def no_build(*a, **k):
        raise AssertionError("a trim rebuilt the model")

    monkeypatch.setattr(assembly, "build_model", no_build)
    for cond, _, ref in turns:
        r = trim(model, cond, solver="newton", tol=1e-12)
        assert r.model is model and r.omega == pytest.approx(cond.rotor_speed, rel=1e-15)
        assert r.period == pytest.approx(2 * np.pi / cond.rotor_speed, rel=1e-15)
        assert np.max(np.abs(r.u - ref.u)) <= 1e-9
        for k in ("phi", "theta"):
            assert r.attitude[k] == pytest.approx(ref.attitude[k], abs=1e-9)
        for k in ("main_rotor_power", "tail_rotor_power", "main_rotor_thrust"):
            assert r.outputs[k] == pytest.approx(ref.outputs[k], rel=1e-9)
        assert max(r.galerkin_error().values()) == pytest.approx(max(ref.galerkin_error().values()), rel=1e-6)
    # the design route gives the same trim as the condition's
    cond = turns[0][0]
    by_design = trim(model, dataclasses.replace(cond, rotor_speed=None), solver="newton", tol=1e-12,
                     design={"rotor_speed": cond.rotor_speed - model.rotor_speed()})
    np.testing.assert_allclose(by_design.u, trim(model, cond, solver="newton", tol=1e-12).u, rtol=0, atol=1e-12)


def test_trim_jacobian_in_the_rotor_speed(model, turns):
    """The trim residual's structured Jacobian in ``c`` (the instants move with the speed) equals
    CasADi AD of its graph to 1e-9 of the column scale."""
    import casadi as ca

    cond, _, _ = turns[0]
    r = trim(model, cond, solver="newton", tol=1e-12)
    sys_ = r.system
    z, c = r.x[:sys_.unknowns.size], r.c
    zs, cs = ca.MX.sym("z", z.size), ca.MX.sym("c", c.size)
    exact = np.array(ca.Function("j", [zs, cs], [ca.jacobian(sys_.residual(zs, cs), cs)])(z, c))
    ref = np.array(ca.Function("j", [zs, cs], [ca.jacobian(sys_.reference_residual(zs, cs), cs)])(z, c))
    k = sys_.condition_layout.index("rotor_speed")
    assert np.max(np.abs(ref[:, k])) > 1e-6
    assert np.max(np.abs(exact - ref)) <= 1e-9 * max(np.max(np.abs(ref)), 1.0)


def test_modal_basis_of_the_build_is_a_small_approximation(model):
    """Against a model rebuilt with its modes at the new speed (the physics without the fixed
    basis), 5 % off the nominal speed moves the controls by under 0.01 deg (measured 0.001 deg at
    50 kn in a turn): the parameter's fixed modal basis is good across the governed range."""
    w0 = model.rotor_speed()
    cond = FlightCondition(airspeed=50.0, turn_rate=0.1, rotor_speed=0.95 * w0)
    plain = build_model(**SMALL)
    rebuilt = trim(plain, cond, solver="newton", tol=1e-12)
    assert rebuilt.model is not plain and rebuilt.model.aircraft.main_rotor.rotor_speed == pytest.approx(0.95 * w0)
    assert rebuilt.model.aircraft.tail_rotor.rotor_speed == pytest.approx(0.95 * plain.aircraft.tail_rotor.rotor_speed)
    r = trim(model, cond, solver="newton", tol=1e-12)
    assert np.max(np.abs(np.degrees(r.u - rebuilt.u))) < 0.01


def test_linear_model_equals_the_rebuilt_model(model, turns):
    """``linearize`` at an off-nominal speed (azimuths ``psi = Omega t`` at the trim's speed)
    equals the rebuilt model's ``A, B`` to 1e-9 of the largest entry, and records the speed."""
    for cond, ref_model, ref in turns[:1]:
        r = trim(model, cond, solver="newton", tol=1e-12)
        a, b = linearize(model, r), linearize(ref_model, ref)
        assert a.operating_point["rotor_speed_rad_s"] == pytest.approx(cond.rotor_speed, rel=1e-15)
        assert np.max(np.abs(a.A - b.A)) <= 1e-9 * np.max(np.abs(b.A))
        assert np.max(np.abs(a.B - b.B)) <= 1e-9 * np.max(np.abs(b.B))


def test_simulation_equals_the_rebuilt_model(model, turns):
    """Half a revolution of free flight from the trim at 95 % speed, started at ``t0 = 0.05 s``
    (the start's azimuth ``Omega t0`` and the output grid at the trim's speed), equals the rebuilt
    model's run from its trim to 1e-6 of each state's range over the run (integrated to 1e-10:
    the same equations, the runs differ by the integrators' round-off; measured 1.4e-7)."""
    from helisym.analysis.response import simulate

    cond, ref_model, ref = turns[0]
    r = trim(model, cond, solver="newton", tol=1e-12)
    t0, t1 = 0.05, 0.05 + np.pi / r.omega
    kw = dict(t0=t0, progress=False, outputs=False, rtol=1e-10, atol=1e-10)
    a, b = simulate(model, r, [], t1, **kw), simulate(ref_model, ref, [], t1, **kw)
    assert a.rotor_speed == pytest.approx(cond.rotor_speed, rel=1e-15)
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=1e-12)
    span = np.maximum(np.ptp(b.y, axis=0), 1e-6)
    assert np.max(np.abs(a.y - b.y) / span) < 1e-6


def test_minimum_power_rotor_speed_against_a_scan(model):
    """``free=("rotor_speed",)``: the minimum power with the section angle of attack held to a
    limit is where the constraint binds (lower speed, less profile power, more incidence). The
    optimum equals a scan's crossing of the limit (bisection on trims) to 1e-4 of the speed."""
    cond = FlightCondition.from_knots(110.0)
    w0 = model.rotor_speed()
    alpha_nominal = trim(model, cond, solver="newton").outputs["max_alpha"]
    limit = alpha_nominal + 0.01                      # 0.6 deg above the nominal-speed trim's
    r = trim(model, cond, free=("rotor_speed",), objective="main_rotor_power",
             constraints={"max_alpha": (None, limit)}, bounds={"rotor_speed": (-0.1 * w0, 0.1 * w0)})
    assert r.optimization.kkt < 1e-6
    assert r.outputs["max_alpha"] == pytest.approx(limit, abs=1e-8)

    def alpha(d):
        return trim(model, cond, solver="newton", design={"rotor_speed": d}).outputs["max_alpha"] - limit

    lo, hi = -0.1 * w0, 0.0                            # alpha(lo) > 0 > alpha(hi)
    assert alpha(lo) > 0 > alpha(hi)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if alpha(mid) > 0 else (lo, mid)
    assert r.omega == pytest.approx(w0 + 0.5 * (lo + hi), rel=1e-4)
    # and it is a minimum of the power along the constraint's feasible side
    p_opt = r.outputs["main_rotor_power"]
    for d in (0.5 * (lo + hi) + 0.01 * w0, 0.0):
        assert trim(model, cond, solver="newton", design={"rotor_speed": d}).outputs["main_rotor_power"] > p_opt


def test_bad_rotor_speeds_are_refused(model):
    w0 = model.rotor_speed()
    with pytest.raises(ValueError, match="FlightCondition.rotor_speed: got -1 rad/s; expected > 0"):
        FlightCondition(airspeed=10.0, rotor_speed=-1.0)
    with pytest.raises(ValueError, match="rotor_speed: got 5 rad/s, 18.5 % of the nominal"):
        trim(model, FlightCondition(airspeed=10.0, rotor_speed=5.0))
    with pytest.raises(ValueError, match="give the rotor speed once"):
        trim(model, FlightCondition(airspeed=10.0, rotor_speed=w0), design={"rotor_speed": 0.1})
    with pytest.raises(ValueError, match="an offset of -20 rad/s gives 25.9 %"):
        trim(model, FlightCondition(airspeed=10.0), design={"rotor_speed": -20.0})
    with pytest.raises(ValueError, match="modal_rotor_speed"):
        build_model(modal_rotor_speed=0.0, **SMALL)


def test_sweep_over_the_rotor_speed(model):
    """A sweep over the rotor speed (90-110 % at 100 kn) on one model converges at every point,
    each trim equal to the point's own cold trim (1e-9 rad), the collective falling with the speed."""
    from helisym.trim.trim import trim_sweep

    w0 = model.rotor_speed()
    conds = [FlightCondition.from_knots(100.0, rotor_speed=f * w0) for f in (0.9, 1.0, 1.1)]
    sw = trim_sweep(model, conds)
    assert sw.ok
    for c, r in zip(conds, sw):
        assert r.omega == pytest.approx(c.rotor_speed, rel=1e-15)
        np.testing.assert_allclose(r.u, trim(model, c, solver="newton").u, rtol=0, atol=1e-9)
    assert sw[0].u[0] > sw[1].u[0] > sw[2].u[0]
