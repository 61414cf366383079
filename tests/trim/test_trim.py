"""Harmonic-balance trim of the helicopter (docs/trim.md).

Configurations (small, for test time): ``QS`` = quasi-steady, 2 modes (lag 1, flap 1), 8 aerodynamic
stations; ``US`` = unsteady, 2 modes, 8 aerodynamic and 5 unsteady stations. Solver tolerance
1e-9 on the scaled residual (forces / weight, moments / (weight R), blade generalized forces /
(Omega^2 modal mass), inflow / C_T, unsteady and tail rates / Omega).
"""
from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import helisym
from helisym.model.mbc import coleman
from helisym.trim import FlightCondition, TrimError, TrimResult, TrimSystem, trim, trim_sweep
from helisym.trim.harmonic import FourierBasis
from helisym.trim.trim import grid_points

TOL = 1e-9
DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def qs():
    return helisym.build_model(aero="quasi_steady", n_modes=2, n_aero_stations=8, n_unsteady_stations=3)


@pytest.fixture(scope="module")
def qs_systems(qs):
    return {H: TrimSystem(qs, H) for H in (1, 2, 3, 4)}


@pytest.fixture(scope="module")
def hover(qs, qs_systems):
    return trim(qs, FlightCondition(0.0), solver="newton", system=qs_systems[2])


@pytest.fixture(scope="module")
def cruise(qs, qs_systems):
    return trim(qs, FlightCondition.from_knots(120.0), solver="newton", system=qs_systems[2])


@pytest.fixture(scope="module")
def us():
    return helisym.build_model(aero="unsteady", n_modes=2, n_aero_stations=8, n_unsteady_stations=5)


# ---------------------------------------------------------------------------------------------
# Flight condition and grid
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, field", [
    ({"airspeed": -1.0}, "airspeed"), ({"airspeed": float("nan")}, "airspeed"),
    ({"altitude": 25000.0}, "altitude"), ({"altitude": -3000.0}, "altitude"),
    ({"weight": 0.0}, "weight"), ({"flight_path_angle": 2.0}, "flight_path_angle"),
    ({"turn_rate": float("inf")}, "turn_rate"), ({"cg_station": (1.0, 2.0)}, "cg_station"),
    ({"lateral": "wings_level"}, "lateral"),
])
def test_flight_condition_rejects_invalid_values(kwargs, field):
    with pytest.raises(ValueError, match=f"FlightCondition.{field}"):
        FlightCondition(**kwargs)


def test_flight_condition_units_and_lateral_rule():
    c = FlightCondition.from_knots(120.0, altitude_ft=5250.0, weight_lb=16000.0, climb_deg=2.0)
    assert c.airspeed == pytest.approx(120.0 * 1852.0 / 3600.0, rel=1e-12)
    assert c.altitude == pytest.approx(1600.2, abs=1e-9) and c.weight == pytest.approx(71171.5, rel=1e-5)
    assert c.flight_path_angle == pytest.approx(2.0 * DEG) and c.airspeed_kn == pytest.approx(120.0)
    # seed paper: zero sideslip below 50 kn, zero roll at and above; coordination in a turn
    assert FlightCondition.from_knots(49.9).lateral_mode == "zero_sideslip"
    assert FlightCondition.from_knots(50.0).lateral_mode == "zero_roll"
    assert FlightCondition.from_knots(80.0, turn_rate_deg_s=3.0).lateral_mode == "coordinated"
    assert FlightCondition.from_knots(80.0, lateral="zero_sideslip").lateral_mode == "zero_sideslip"
    with pytest.raises(dataclasses_frozen_error()):
        c.airspeed = 1.0


def dataclasses_frozen_error():
    import dataclasses
    return dataclasses.FrozenInstanceError


def test_grid_is_a_multiple_of_the_blade_count():
    assert grid_points(2, 4) == 12 and grid_points(3, 4) == 16 and grid_points(1, 4) == 8
    assert grid_points(4, 4) == 20 and grid_points(2, 4, n_points=13) == 16 and grid_points(2, 3) == 12
    assert grid_points(0, 4) == 4


def test_public_exports():
    import helisym.trim.harmonic  # noqa: F401  (rebinds helisym.trim to the subpackage)

    assert helisym.FlightCondition is FlightCondition and helisym.TrimResult is TrimResult
    assert helisym.TrimError is TrimError and callable(helisym.trim) and helisym.trim.trim is trim


# ---------------------------------------------------------------------------------------------
# The state on the orbit and the reference-blade route
# ---------------------------------------------------------------------------------------------
def test_periodic_state_is_consistent(qs, qs_systems):
    """Symbolic grid = numeric y(psi); y_dot = Omega dy/dpsi; blade k = reference at psi + 2 pi k / N_b."""
    S = qs_systems[2]
    cond = FlightCondition.from_knots(100.0)
    c = S.parameters(cond)
    z = S.initial_guess(cond) + 0.05 * np.random.default_rng(1).standard_normal(S.unknowns.size)
    Y, YD, u, p, t = (np.asarray(a) for a in S._grid(z, c))
    np.testing.assert_allclose(t.ravel(), S.t_instants, rtol=1e-15, atol=0)
    y, yd = S.states_at(z, c, S.basis.psi[:S.n_instants])
    assert np.abs(Y - y).max() < 1e-13 and np.abs(YD - yd).max() < 1e-13
    # rate consistency by central differences in psi (d/dt = Omega d/dpsi)
    psi, h = 0.37, 1e-5
    yp, _ = S.states_at(z, c, psi + h)
    ym, _ = S.states_at(z, c, psi - h)
    _, yd0 = S.states_at(z, c, psi)
    lay = qs.states
    fd = S.omega * (yp - ym)[:, 0] / (2 * h)
    for blk in ("rotor_q", "rotor_q_dot"):
        sl = lay.slice(blk)
        assert np.abs(fd[sl] - yd0[sl, 0]).max() < 1e-6 * max(1.0, np.abs(yd0[sl]).max())
    # blades from the multiblade coordinates: blade 2 at psi is the reference (blade 1) at psi + pi/2
    def blades(psi_):
        yy, _ = S.states_at(z, c, psi_)
        qm = yy[lay.slice("rotor_q"), 0].reshape(S.n_modes, S.n_blades)     # (mode, MBC)
        T, _ = coleman(psi_, S.n_blades)
        return qm @ T.T                                                        # (mode, blade)
    b0, b1 = blades(psi), blades(psi + 0.5 * np.pi)
    assert np.abs(b0[:, 1] - b1[:, 0]).max() < 1e-12
    # the kinematic rows of the model residual vanish identically on the orbit
    r = np.asarray(qs.residual.map(S.n_instants)(Y, YD, u, ca.DM(S.t_instants).T, p))
    assert np.abs(r[lay.slice("rotor_q")]).max() == 0.0


def test_reference_blade_route_equals_full_grid(qs, qs_systems):
    """Evaluating N / N_b instants gives exactly the Galerkin equations of the full N-point grid.

    Independent construction: the model residual at all N grid azimuths, blade 1's residual taken
    from the multiblade one (res_blade = res_mbc T^T), projected with FourierBasis.projection; the
    body, inflow and tail residuals averaged over the N points.
    """
    S = qs_systems[2]
    cond = FlightCondition.from_knots(120.0)
    c = S.parameters(cond)
    z = S.initial_guess(cond) + 0.03 * np.random.default_rng(2).standard_normal(S.unknowns.size)
    res = np.asarray(S.residual(z, c)).ravel() * S.equation_scale
    N = S.basis.n_points
    psi = S.basis.psi
    y, yd = S.states_at(z, c, psi)
    u = S.controls(z)
    r = np.asarray(qs.residual.map(N)(y, yd, u, ca.DM(psi / S.omega).T, c[3:5]))
    lay = qs.states
    rb = np.empty((S.n_modes, N))
    for i in range(N):
        T, _ = coleman(psi[i], S.n_blades)
        rb[:, i] = (r[lay.slice("rotor_q_dot"), i].reshape(S.n_modes, S.n_blades) @ T.T)[:, 0]
    blade = S.basis.project(rb)
    eq = S.equations
    assert np.abs(res[eq.slice("blade")] - blade).max() < 1e-9 * np.abs(blade).max()
    for blk, rows in (("force", "velocity"), ("moment", "rates"), ("inflow", "inflow"), ("other", "other")):
        full = r[lay.slice(rows)].mean(axis=1)
        assert np.abs(res[eq.slice(blk)] - full).max() <= 1e-9 * max(np.abs(full).max(), 1e-12), blk


# ---------------------------------------------------------------------------------------------
# Converged trims: residual, Galerkin error, simulation
# ---------------------------------------------------------------------------------------------
def test_trim_residual_small_by_construction(hover, cruise):
    for res in (hover, cruise):
        assert res.max_residual <= TOL
        assert all(v <= TOL for v in res.residuals.values())
        r = np.asarray(res.system.residual(res.x, res.c)).ravel()
        assert np.abs(r).max() <= TOL
        assert res.stats.status == "success" and res.stats.n_jacobian <= 10  # Jacobian reuse: chord steps between
        # straight flight: no rates; lateral closure as the paper's rule
        assert max(abs(v) for v in res.rates.values()) < 1e-12
    assert hover.lateral_mode == "zero_sideslip" and abs(hover.flow_angles["beta_F"]) < 1e-12
    assert cruise.lateral_mode == "zero_roll" and abs(cruise.attitude["phi"]) < 1e-12


def test_galerkin_error_on_a_finer_grid(qs, qs_systems, hover, cruise):
    """Pointwise model residual on 64 azimuths (the solve's grid has 12 at H = 2).

    Blade rows in units of q_ddot / Omega^2 (modal coordinates are O(1)). Measured: hover 2.0e-4
    (H = 2), 1.7e-6 (H = 4); 120 kn 0.215 (H = 2), 1.8e-2 (H = 4), levelling off at 1.7e-2 (H = 6:
    the tables' stall and reverse-flow corners are not smooth). The projection of the fine-grid
    residual on the harmonics kept, i.e. the aliasing error of the solve's grid, is 9.7e-3 at
    120 kn and 8e-8 in hover (H = 2).
    """
    eh, ec = hover.galerkin_error(64), cruise.galerkin_error(64)
    assert eh["rotor_q_dot"] < 1e-3 and ec["rotor_q_dot"] < 0.5
    assert eh["rotor_q"] == 0.0 and eh["attitude"] < 1e-12
    c4 = trim(qs, cruise.condition, solver="newton", system=qs_systems[4], harmonics=4, x0=cruise)
    e4 = c4.galerkin_error(64)
    assert e4["rotor_q_dot"] < ec["rotor_q_dot"] / 8.0
    psi = 2 * np.pi * np.arange(64) / 64
    lay = qs.states
    for res, bound in ((hover, 1e-6), (cruise, 0.02)):
        y, yd = res.periodic_state(psi), res.periodic_rate(psi)
        r = np.asarray(qs.residual.map(64)(y, yd, res.u, ca.DM(psi / res.omega).T, res.p))
        rb = np.empty((2, 64))
        for i in range(64):
            T, _ = coleman(psi[i], 4)
            rb[:, i] = (r[lay.slice("rotor_q_dot"), i].reshape(2, 4) @ T.T)[:, 0]
        fine = FourierBasis(2, 64).project(rb) / res.omega ** 2
        assert np.abs(fine).max() < bound


def _integrate(model, res, n_rev=1):
    y = ca.MX.sym("y", model.n_states)
    t = ca.MX.sym("t")
    ode = ca.Function("trim_ode", [y, t], [model.f_p(y, ca.DM(res.u), t, ca.DM(res.p))])
    y0 = res.periodic_state(0.0)
    sol = solve_ivp(lambda tt, yy: np.asarray(ode(yy, tt)).ravel(), (0.0, n_rev * res.period), y0,
                    method="RK45", rtol=1e-8, atol=1e-9)
    assert sol.status == 0
    return y0, sol.y[:, -1], ode


def test_simulation_from_the_trim_stays_on_it(qs, qs_systems, cruise):
    """f integrated over one revolution from y(0) at 120 kn returns near y(0); drift falls with H.

    Measured drift per revolution (max over the block), H = 2 -> H = 4: body velocity 1.8e-3 ->
    1.2e-3 m/s (floor: the N_b/rev body vibration and the free aircraft's instability), rates
    2.0e-3 -> 1.3e-4 rad/s, blade rates 1.76 -> 0.066 1/s. Mean body accelerations over the orbit
    (32 azimuths) below 2e-3 m/s^2 and rad/s^2. Hover is not simulated: the model's Jacobian has
    an eigenvalue near -2e9 1/s there (wind azimuth of the inflow undefined at zero hub speed,
    docs/trim.md).
    """
    lay = qs.states
    c4 = trim(qs, cruise.condition, solver="newton", system=qs_systems[4], harmonics=4, x0=cruise)
    drift = {}
    for H, res in ((2, cruise), (4, c4)):
        y0, y1, ode = _integrate(qs, res)
        d = np.abs(y1 - y0)
        drift[H] = {b.name: float(d[lay.slice(b.name)].max()) for b in lay.blocks}
        psi = 2 * np.pi * np.arange(32) / 32
        Y = res.periodic_state(psi)
        acc = np.array([np.asarray(ode(Y[:, i], psi[i] / res.omega)).ravel()[:6] for i in range(32)])
        assert np.abs(acc.mean(axis=0)).max() < 2e-3
    assert drift[4]["velocity"] < 5e-3 and drift[4]["rates"] < 1e-3 and drift[4]["rotor_q_dot"] < 0.15
    assert drift[4]["rotor_q_dot"] < drift[2]["rotor_q_dot"] / 5.0
    assert drift[4]["rates"] < drift[2]["rates"]


def test_convergence_with_harmonics(qs, qs_systems, cruise):
    """Controls at 120 kn for H = 1..4 against H = 6.

    Measured max difference over the four controls: 0.156, 4.7e-3, 1.6e-3, 8e-4 deg (H = 1..4):
    the first harmonic pair carries the trim, the rest is below 0.005 deg.
    """
    res = {2: cruise}
    prev = cruise
    for H in (3, 4, 6):
        res[H] = prev = trim(qs, cruise.condition, solver="newton", harmonics=H, x0=prev,
                             system=qs_systems.get(H))
    res[1] = trim(qs, cruise.condition, solver="newton", system=qs_systems[1], harmonics=1, x0=cruise)
    err = {H: np.abs(res[H].u - res[6].u).max() for H in (1, 2, 3, 4)}
    assert err[1] > 10 * err[2] and err[1] > 0.05 * DEG
    assert err[2] < 0.01 * DEG and err[3] < err[2] and err[4] < 0.005 * DEG


def test_ipopt_and_newton_reach_the_same_trim(qs, qs_systems, cruise):
    r = trim(qs, cruise.condition, solver="ipopt", system=qs_systems[2])
    assert r.stats.solver == "ipopt" and r.stats.status == "Solve_Succeeded"
    assert np.abs(r.x - cruise.x).max() < 1e-8


# ---------------------------------------------------------------------------------------------
# Physics of the small model
# ---------------------------------------------------------------------------------------------
def test_hover_physics(qs, hover):
    """UH-60A-class hover at 16,000 lb, 5,250 ft (docs/trim.md derives the expected signs).

    - collective: C_T/sigma = 0.081 needs theta_0.75 ~ 6 C_T/(sigma a) + 1.5 lambda ~ 9 deg;
      the root pitch is that minus the twist at 0.75 R (-9.65 deg);
    - coning from the flap mode's mean: 2-5 deg;
    - tail rotor: large pitch (root reference, -18 deg twist) to balance the main-rotor torque;
    - lateral: the tail-rotor thrust (to starboard) is balanced by a left disk tilt (theta_1c > 0),
      but the hub stiffness keeps the disk tilt below the force balance's need, so the
      fuselage hangs left side down by a few degrees;
    - pitch: the hub 0.43 m ahead of the CG and the tail-rotor lift (cant 20 deg) at 9.5 m behind:
      nose up 3-7 deg.
    """
    c = hover.controls
    assert 15 * DEG < c["theta_0"] < 22 * DEG
    mr = qs.aircraft.main_rotor
    i_f = qs.modes.labels.index("flap 1")
    slope = float(qs.modes.shapes([1.0]).w[0, i_f]) / (mr.radius - qs.modes.root_radius)
    beta0 = hover.blade_harmonics["flap 1"][0] * slope
    assert 2 * DEG < beta0 < 5 * DEG
    assert 15 * DEG < c["theta_t"] < 29.9 * DEG
    assert c["theta_1c"] > 0.5 * DEG and -4 * DEG < hover.attitude["phi"] < -1 * DEG
    assert 3 * DEG < hover.attitude["theta"] < 7 * DEG
    assert abs(c["theta_1s"]) < 2 * DEG
    # the reference blade's mean lag is aft (negative lead) under the drag torque
    assert hover.blade_harmonics["lag 1"][0] < 0


def test_forward_flight_physics(qs, qs_systems, hover, cruise):
    """Speed sweep 0-150 kn: forward cyclic, nose-down trend, the power bucket in collective."""
    conds = [FlightCondition.from_knots(v) for v in (40.0, 80.0, 150.0)]
    sweep = trim_sweep(qs, conds, x0=hover, solver="newton")
    allr = [hover, sweep[0], sweep[1], cruise, sweep[2]]
    th1s = [r.controls["theta_1s"] for r in allr]
    pitch = [r.attitude["theta"] for r in allr]
    assert all(np.diff(th1s) < 0) and th1s[-1] < -6 * DEG          # forward stick with speed
    # nose down with speed above 40 kn (measured 4.6, 2.1, 2.5, 1.5, -0.4 deg at 0-150 kn: the
    # stabilator schedule and the wake on the tail make the low-speed part non-monotone)
    assert all(np.diff(pitch[2:]) < 0) and pitch[-1] < 0.0 and pitch[-1] < pitch[0] - 3 * DEG
    col = [r.controls["theta_0"] for r in allr]
    assert min(col) < col[0] - 1 * DEG and col[-1] > min(col)       # power bucket
    assert all(r.controls["theta_t"] < hover.controls["theta_t"] for r in allr[1:])
    assert sweep.ok and all(r.stats.n_jacobian <= 8 for r in sweep)  # warm starts


def test_coordinated_turn(qs, qs_systems):
    """Right turn at 3 deg/s, 80 kn: right bank near atan(V psi_dot / g), kinematics of the turn."""
    cond = FlightCondition.from_knots(80.0, turn_rate_deg_s=3.0)
    r = trim(qs, cond, solver="newton", system=qs_systems[2])
    assert r.lateral_mode == "coordinated"
    phi, th = r.attitude["phi"], r.attitude["theta"]
    w = cond.turn_rate
    # the turn kinematics are trim equations, met to Newton's tolerance (residuals ~1e-9; a rate
    # of 1e-8 rad/s is 6e-7 deg/s)
    assert r.rates["p"] == pytest.approx(-w * math.sin(th), abs=1e-8)
    assert r.rates["q"] == pytest.approx(w * math.sin(phi) * math.cos(th), abs=1e-8)
    assert r.rates["r"] == pytest.approx(w * math.cos(phi) * math.cos(th), abs=1e-8)
    assert phi == pytest.approx(math.atan(cond.airspeed * w / 9.80665), abs=1.5 * DEG)


def test_free_and_fixed(qs, qs_systems, cruise):
    """One more degree of collective at 120 kn, flight-path angle free: a climb."""
    th0 = cruise.controls["theta_0"] + 1 * DEG
    r = trim(qs, cruise.condition, solver="newton", system=qs_systems[2], fixed={"theta_0": th0},
             free=("flight_path_angle",), x0=cruise)
    assert r.controls["theta_0"] == pytest.approx(th0, abs=1e-12)
    assert 0.5 * DEG < r.free["flight_path_angle"] < 10 * DEG
    with pytest.raises(ValueError, match="unknown trim variables"):
        trim(qs, cruise.condition, fixed={"theta_9": 0.1}, free=("airspeed",), system=qs_systems[2])
    with pytest.raises(ValueError, match="overdetermined"):
        trim(qs, cruise.condition, fixed={"theta_0": 0.3}, system=qs_systems[2])
    with pytest.raises(ValueError, match="objective"):
        trim(qs, cruise.condition, free=("airspeed",), system=qs_systems[2])
    with pytest.raises(ValueError, match="cannot be freed"):
        trim(qs, cruise.condition, free=("weight",), fixed={"theta_0": 0.3}, system=qs_systems[2])


def test_weight_override_rebuilds_the_model(qs, hover):
    cond = FlightCondition(0.0, weight=0.85 * qs.aircraft.mass.gross_weight)
    r = trim(qs, cond, solver="newton", x0=hover)
    assert r.model is not qs and r.model.aircraft.mass.gross_weight == pytest.approx(cond.weight)
    assert r.controls["theta_0"] < hover.controls["theta_0"] - 0.5 * DEG


@pytest.mark.parametrize("solver", ["newton", "ipopt"])
def test_impossible_conditions_raise(qs, qs_systems, solver):
    """290 kn (accepted: below MAX_AIRSPEED, far beyond the aircraft), and three times the gross weight
    in hover: TrimError with status and residual groups."""
    conds = [FlightCondition.from_knots(290.0)]
    if solver == "newton":
        conds.append(FlightCondition(0.0, weight=3.0 * qs.aircraft.mass.gross_weight))
    for cond in conds:
        with pytest.raises(TrimError) as info:
            trim(qs, cond, solver=solver, max_iter=12, system=qs_systems[2] if cond.weight is None else None)
        e = info.value
        assert e.status and e.iterations is not None and e.iterations > 0
        assert set(e.groups) >= {"blade", "force", "moment", "inflow"}
        assert e.worst[0][1] > 1e-3 and e.condition is cond
        assert "no trim" in str(e) and e.worst[0][0] in str(e)


def test_result_serializes(hover):
    d = hover.as_dict()
    text = json.dumps(d)
    assert "theta_0" in text and d["lateral_mode"] == "zero_sideslip"
    y = hover.periodic_state(np.array([0.0, 1.0]))
    assert y.shape == (hover.model.n_states, 2) and hover.periodic_state(0.3).shape == (hover.model.n_states,)


# ---------------------------------------------------------------------------------------------
# Unsteady aerodynamics: simultaneous against inner/outer (seed paper Eqs. 18-22)
# ---------------------------------------------------------------------------------------------
def _unsteady_error_by_station(model, res, n=48):
    """max |unsteady residual| / Omega on n azimuths, per unsteady station (all blades, states)."""
    psi = 2 * np.pi * np.arange(n) / n
    y, yd = res.periodic_state(psi), res.periodic_rate(psi)
    r = np.asarray(model.residual.map(n)(y, yd, res.u, ca.DM(psi / res.omega).T, res.p))
    R = res.unsteady_harmonics.shape[0]
    ru = r[model.states.slice("unsteady")].reshape(4, R, 8, n)       # blade, station, state, azimuth
    return np.abs(ru).max(axis=(0, 2, 3)) / res.omega


@pytest.fixture(scope="module")
def us_system(us):
    return TrimSystem(us, 2)


def test_inner_outer_matches_simultaneous(us, us_system):
    """Same trim to 1e-8 in every unknown (of size 1-3; both solves stop at a scaled residual
    of 1e-10, and the Jacobian's condition number is ~1e2-1e3) at hover and 120 kn; the outer
    problem has 30 unknowns instead of 30 + 200 (8 states x 5 stations x 5 coefficients).

    (Before the unsteady stations were moved outboard of 0.4 R and their states became deficits
    from the attached-flow steady state, the two inboard stations sat in reverse flow at 120 kn
    with Galerkin errors of 450-790 in units of Omega; docs/model.md.)
    """
    S = us_system
    out = {}
    for cond in (FlightCondition(0.0), FlightCondition.from_knots(120.0)):
        a = trim(us, cond, solver="newton", system=S, method="simultaneous")
        b = trim(us, cond, solver="newton", system=S, method="inner_outer")
        assert np.abs(a.x - b.x).max() < 1e-8
        assert a.stats.n_unknowns == S.unknowns.size and b.stats.n_unknowns == S.unknowns.size - 8 * 5 * 5
        assert b.max_residual <= TOL and a.unsteady_harmonics.shape == (5, 8, 5)
        out[cond.airspeed] = _unsteady_error_by_station(us, b)
    hov, cru = out.values()
    assert hov.max() < 2e-3
    # 120 kn: 1.15, 0.33, 0.41, 0.10, 0.22 at r/R = 0.40, 0.49, 0.70, 0.91, 1.0 (H = 2 truncation)
    assert cru.max() < 1.5


def test_unsteady_inner_equations_are_linear(us, us_system):
    """The unsteady Galerkin rows are linear in their harmonics (what makes the inner loop exact)."""
    S = us_system
    cond = FlightCondition.from_knots(80.0)
    c = S.parameters(cond)
    el = S.elimination()
    zo = S.initial_guess(cond)[el.outer]
    assert el.linearity_defect(zo, c, scale=0.1) < 1e-10


def test_inner_outer_ipopt(us, us_system):
    """IPOPT on the reduced (outer) problem reaches the simultaneous Newton trim."""
    cond = FlightCondition.from_knots(100.0)
    n = trim(us, cond, solver="newton", method="simultaneous", system=us_system)
    r = trim(us, cond, solver="ipopt", method="inner_outer", system=us_system)
    assert r.stats.status == "Solve_Succeeded" and np.abs(r.x - n.x).max() < 1e-8


def test_inner_outer_needs_unsteady_states(qs, qs_systems):
    with pytest.raises(ValueError, match="unsteady"):
        trim(qs, FlightCondition(0.0), method="inner_outer", system=qs_systems[2])


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------
SMALL = ["--aero", "quasi_steady", "--n-modes", "2", "--n-aero-stations", "8"]


def test_cli_trim_json(capsys):
    from helisym.cli import main

    assert main(["trim", "--speed", "60", "--json", *SMALL]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["lateral_mode"] == "zero_roll" and d["airspeed_kn"] == pytest.approx(60.0)
    assert d["max_residual"] <= TOL and "theta_1s" in d["controls_rad"]


def test_cli_trim_table_and_errors(capsys):
    from helisym.cli import main

    assert main(["trim", "--speed", "0", "--weight-lb", "15000", *SMALL]) == 0
    out = capsys.readouterr().out
    assert "15,000 lb" in out and "collective theta_0" in out and "deg" in out
    assert main(["trim", "--speed", "-5", *SMALL]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "airspeed" in err[0]
    assert main(["trim", "--speed", "10", "--altitude-ft", "90000", *SMALL]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert main(["trim", "--speed", "290", *SMALL]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no trim" in err[0]
    assert main(["trim", "--speed", "1000", *SMALL]) == 2          # refused before any work (#16)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "FlightCondition.airspeed: got" in err[0] and "at most" in err[0]
