"""The refinement of a reduced-model optimum on the averaged model (issue #17).

Small quasi-steady model (3 modes, 8 stations), the reduced model quasi-static on a 0-60 kn grid,
the minimum-time dash of ``test_ocp.py`` (hover to 20 kn, pitch within 15 deg). The refinement must
reach its own stopping test; its fixed point is checked independently: at every point of the
refined optimum the averaged model, its rotor states solved for their equilibrium by CasADi's
Newton rootfinder (not the refinement's Broyden iteration), has the body accelerations and the
shaft power of the corrected reduced model. Flown on the averaged model with the regulator, the
refined optimum is followed more closely than the coarse one.
"""
from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from helisym.maneuver import averaged_model
from helisym.maneuver.ocp import ManeuverProblem, limit_violations, solve
from helisym.maneuver.reduced import REDUCED_STATES, averaged_power, reduced_model
from helisym.maneuver.replay import (QUICK_TOLERANCES, REFINE_TOLERANCE, TRUST_THRESHOLDS, _defect, _moving_most,
                                     _remaining, _step, _trust_region, refine, replay)
from helisym.model.assembly import build_model
from helisym.trim.condition import KNOT

SMALL = dict(aero="quasi_steady", n_modes=3, n_elements=2, n_aero_stations=8)
DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def case():
    m = build_model(**SMALL)
    rm = reduced_model(averaged_model(m), grid_kn=(0.0, 20.0, 40.0, 60.0), rotor="quasi_static")
    path = {"theta": (-15 * DEG, 15 * DEG), "phi": (-10 * DEG, 10 * DEG), "height": (-2.0, 2.0),
            "psi": (-5 * DEG, 5 * DEG), "y_e": (-2.0, 2.0), "power": (0.0, 2.0e6)}
    pb = ManeuverProblem(rm, start=0.0, duration=(1.0, 20.0), objective="time", n_intervals=16,
                         final={"u": 20 * KNOT}, path=path)
    coarse = solve(pb)
    return rm, coarse, refine(coarse)


def _averaged_at(rm):
    """``(x, u, z0) -> (body accelerations (6), power)`` of the averaged model at the reduced state
    ``x``, its rotor states at their equilibrium by CasADi's Newton rootfinder from ``z0`` (built
    once, the state and pitch its parameters)."""
    mm = rm.source
    lay = mm.states
    body = [lay.index(n) for n in ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi")]
    rest = [i for i in range(lay.size - 3) if i not in body]
    p = ca.DM(rm.equilibria[0].p)
    z, xs, us = ca.MX.sym("z", len(rest)), ca.MX.sym("x", 12), ca.MX.sym("u", 4)
    parts = [None] * lay.size
    for k, i in enumerate(body):
        parts[i] = xs[k]
    for k, i in enumerate(rest):
        parts[i] = z[k]
    parts[lay.size - 3:] = [xs[9], xs[10], xs[11]]
    y = ca.vertcat(*parts)
    g = ca.Function("g", [z, ca.vertcat(xs, us)], [mm.f(y, us, p)[rest]])
    z0 = ca.MX.sym("z0", len(rest))
    zs = ca.rootfinder("rest", "newton", g, {"abstol": 1e-12})(z0, ca.vertcat(xs, us))
    y_s = ca.substitute(y, z, zs)
    return ca.Function("at", [xs, us, z0], [ca.vertcat(mm.f(y_s, us, p)[body[0:6]], averaged_power(mm)(y_s, us, p))])


def test_refinement_reaches_its_fixed_point(case):
    """The stopping test is met within the default 24 passes (on this dash in 12 on the machine
    of its writing), the limits hold, and the duration moved (the reduced model's error is not
    nothing here: the coarse optimum's defect is over ten times the tolerance)."""
    rm, coarse, R = case
    assert R.converged, R.passes
    assert len(R.passes) <= 25
    d = R.passes[-1]["defect"]
    assert d["velocity"] <= REFINE_TOLERANCE["velocity"] and d["rates"] <= REFINE_TOLERANCE["rates"]
    assert not limit_violations(R.result)
    assert abs(R.result.duration - coarse.duration) > 0.01
    assert R.passes[0]["defect"]["velocity"] > 10 * REFINE_TOLERANCE["velocity"]


def _hover_rotor(rm):
    """The grid's hover rotor states: where the independent Newton solve starts, away from the
    refinement's own solution."""
    lay = rm.source.states
    body = [lay.index(n) for n in ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi")]
    return rm.equilibria[0].x[[j for j in range(lay.size - 3) if j not in body]]


def test_refined_optimum_obeys_the_averaged_model(case):
    """At every point of the refined optimum the averaged model with its rotor in equilibrium
    (solved independently) gives body accelerations and a shaft power; their difference from the
    corrected reduced model's, integrated over the dash, is within 1.5 times the stopping
    tolerances (5e-3 m/s, 1e-3 rad/s; the margin for the independent solve), and the power's
    within 1.5 kW at every point."""
    rm, _, R = case
    res = R.result
    z0 = _hover_rotor(rm)
    at = _averaged_at(rm)
    err = []
    for i in range(len(res.t)):
        x, u = res.x[i], res.u[i]
        out = np.asarray(at(x, u, z0), float).ravel()
        acc, power = out[0:6], out[6]
        xdot = rm.evaluate(x, u, res.d[i])
        err.append(np.concatenate([np.abs(acc - xdot[0:6]), [abs(power - rm.output(x, u, res.d[i])["power"])]]))
    err = np.asarray(err)
    drift = np.trapezoid(err, res.t, axis=0)
    assert drift[0:3].max() < 1.5 * REFINE_TOLERANCE["velocity"], drift
    assert drift[3:6].max() < 1.5 * REFINE_TOLERANCE["rates"], drift
    assert err[:, 6].max() < 1.5 * REFINE_TOLERANCE["power"]


def test_refined_optimum_is_flown_more_closely(case):
    """On the averaged model with the regulator, the refined optimum's position deviation is at
    most half the coarse one's (on this dash 0.74 m coarse, 0.09 m refined), at the quick
    replays' tolerances."""
    _, coarse, R = case
    a = replay(coarse, "averaged", **QUICK_TOLERANCES).deviation
    b = replay(R.result, "averaged", **QUICK_TOLERANCES).deviation
    assert a["completed"] and b["completed"]
    assert b["position"] < 0.5 * a["position"], (a, b)


def test_unconverged_refinement_returns_its_best_pass(case):
    """Stopped after one pass (not converged, neither pass flying the averaged model), the result
    is the pass with the smaller integrated residual over its tolerance -- here the corrected one,
    not the coarse optimum."""
    rm, coarse, _ = case
    R = refine(coarse, iterations=1)
    assert not R.converged and len(R.passes) == 2
    score = [max(p["defect"]["velocity"] / REFINE_TOLERANCE["velocity"], p["defect"]["rates"] / REFINE_TOLERANCE["rates"])
             for p in R.passes]
    assert R.chosen == int(np.argmin(score)) == 1
    assert R.result.duration == R.passes[R.chosen]["duration"]
    assert R.result.problem.bias is not None


def test_refine_refuses_bad_input(case):
    rm, coarse, R = case
    with pytest.raises(ValueError, match="proximal"):
        refine(coarse, proximal=-1.0)
    with pytest.raises(ValueError, match="already carries a bias"):
        refine(R.result)
    with pytest.raises(ValueError, match="already carries a bias"):
        refine(replace(coarse, problem=R.result.problem))


def test_remaining_distance_of_a_linear_contraction():
    """Steps shrinking by a constant factor theta: the distance still to go is the geometric tail
    ``s theta / (1 - theta)``, exactly; an alternating component over two passes does not hide the
    trend; steps that do not shrink, or a proximal weight raised within the three steps, leave it
    infinite; fewer than three steps give none."""
    th = 0.6
    steps = [None] + [{"duration": 0.1 * th ** k, "state": 0.5 * th ** k} for k in range(4)]
    rem = _remaining(steps)
    assert rem["duration"] == pytest.approx(0.1 * th ** 3 * th / (1 - th), rel=1e-12)
    assert rem["state"] == pytest.approx(sum(0.5 * th ** k for k in range(4, 200)), rel=1e-9)
    zigzag = [None] + [{"duration": 0.1 * th ** k * (1.5 if k % 2 else 1.0), "state": 0.0} for k in range(4)]
    assert _remaining(zigzag)["duration"] == pytest.approx(0.15 * th ** 3 * th / (1 - th), rel=1e-12)
    assert _remaining(zigzag)["state"] == 0.0
    grow = [None, {"duration": 1e-3, "state": 1e-3}, {"duration": 1e-3, "state": 2e-3}, {"duration": 2e-3, "state": 1e-3}]
    assert _remaining(grow) == {"duration": math.inf, "state": math.inf}
    assert _remaining([None, {"duration": 1.0, "state": 1.0}]) is None
    # the proximal weight of each step: lowered, the estimate stands; raised within its three
    # steps (a shorter step that is no nearer the fixed point), it is infinite
    assert _remaining(steps, [None, 1.0, 0.5, 0.5, 0.25]) == rem
    assert _remaining(steps, [None, 2.0, 1.0, 1.0, 1.0]) == rem          # raised before the window
    for raised in ([None, 1.0, 1.0, 2.0, 2.0], [None, 1.0, 0.5, 0.5, 1.0]):
        assert _remaining(steps, raised) == {"duration": math.inf, "state": math.inf}


def test_state_step_is_the_rms_over_the_maneuver():
    """The states' step of the stopping test is the root mean square over the maneuver of the change
    over the scales (largest state): a uniform change of 0.02 of the scale of one state gives 0.02;
    a change of 0.03 at one point of 121 (equal spacing h, trapezoidal weight h) gives
    0.03 sqrt(h / T) = 0.03 / sqrt(120), far below the 0.01 tolerance, while its largest value is
    kept as ``state_max``; the duration's change is relative to the new one."""
    from helisym.maneuver.ocp import _STATE_SCALE

    t = np.linspace(0.0, 12.0, 121)
    rm = SimpleNamespace(n_states=12, states=REDUCED_STATES)
    x0, u_0 = np.zeros((121, 12)), np.zeros((121, 4))
    res = lambda x, T, u=u_0: SimpleNamespace(x=x, u=u, t=t, duration=T, problem=SimpleNamespace(model=rm))  # noqa: E731
    uniform = x0.copy()
    uniform[:, 4] = 0.02 * _STATE_SCALE[4]
    s = _step(res(x0, 12.0), res(uniform, 12.012))
    assert s["state"] == pytest.approx(0.02, rel=1e-12) and s["state_max"] == pytest.approx(0.02, rel=1e-12)
    assert s["duration"] == pytest.approx(0.012 / 12.012, rel=1e-12)
    spike = x0.copy()
    spike[70, 3:6] = 0.03 * _STATE_SCALE[3:6]
    s = _step(res(x0, 12.0), res(spike, 12.0))
    assert s["state"] == pytest.approx(0.03 / math.sqrt(120.0), rel=1e-12)
    assert s["state_max"] == pytest.approx(0.03, rel=1e-12) and s["duration"] == 0.0
    assert s["state"] < REFINE_TOLERANCE["state"] < s["state_max"]
    # the record of what moves: each state's and blade pitch's root mean square, by name
    assert set(s["by_state"]) == set(REDUCED_STATES.names) | {"theta_0", "theta_1s", "theta_1c", "theta_t"}
    assert s["by_state"]["p"] == pytest.approx(0.03 / math.sqrt(120.0), rel=1e-12) and s["by_state"]["u"] == 0.0
    assert s["by_state"]["theta_0"] == 0.0
    u1 = u_0.copy()
    u1[:, 0] = 0.001                                                     # 0.02 of the 0.05 rad scale
    s = _step(res(x0, 12.0), res(uniform, 12.0, u1))
    assert s["by_state"]["theta_0"] == pytest.approx(0.02, rel=1e-12) and s["by_state"]["theta_1s"] == 0.0
    assert s["by_state"]["q"] == pytest.approx(0.02, rel=1e-12) and s["state"] == pytest.approx(0.02, rel=1e-12)
    assert _moving_most(s["by_state"], 1, 1) == "moving most: states q 2.0e-02; pitch theta_0 2.0e-02"


def test_trust_region_rule():
    """The proximal weight doubles when the correction missed more than three quarters of the
    bias's change over the step. Judged on two steps at one weight, it stays while the states'
    step at least halves (the stopping test's estimate of the distance left is then within the
    step); else it doubles when the step undid part of the one before and halves when it went on
    along the same direction with the correction missing less than a quarter; else it stays (a
    weight of 0 stays 0)."""
    good, fair, poor = {"prediction": 0.1}, {"prediction": 0.5}, {"prediction": 0.9}
    before = {"state": 0.025}
    on, back = {"alignment": 0.9, "state": 0.02}, {"alignment": -0.2, "state": 0.02}
    assert TRUST_THRESHOLDS == {"shrink": 0.75, "enlarge": 0.25, "contracting": 0.5}
    assert _trust_region(1.0, poor, on, before, True) == 2.0
    assert _trust_region(1.0, poor, on, before, False) == 2.0          # whatever the weights of the steps
    assert _trust_region(1.0, good, on, before, True) == 0.5
    assert _trust_region(1.0, fair, on, before, True) == 1.0
    assert _trust_region(1.0, good, back, before, True) == 2.0
    assert _trust_region(1.0, fair, back, before, True) == 2.0
    # contracting by half or faster: kept, either way
    for step in ({"alignment": 0.9, "state": 0.0125}, {"alignment": -0.9, "state": 0.01}):
        assert _trust_region(1.0, good, step, before, True) == 1.0
        assert _trust_region(1.0, poor, step, before, True) == 2.0
    # not judged on steps of different weights, nor without the step before
    assert _trust_region(1.0, good, on, before, False) == 1.0 and _trust_region(1.0, good, back, before, False) == 1.0
    assert _trust_region(1.0, good, {"alignment": None, "state": 0.02}, before, True) == 1.0
    assert _trust_region(1.0, good, on, None, True) == 1.0
    assert _trust_region(1.0, good, None, before, True) == 1.0
    assert _trust_region(1.0, {"velocity": 1.0}, on, before, True) == 1.0   # the coarse optimum: no prediction
    assert _trust_region(0.0, poor, back, before, True) == 0.0


def _stub(x, u, t, d=None, bias=None):
    rm = SimpleNamespace(n_states=12, states=REDUCED_STATES)
    return SimpleNamespace(x=x, u=u, t=t, duration=float(t[-1]), d=d, problem=SimpleNamespace(model=rm, bias=bias))


def test_step_alignment():
    """The cosine between two successive steps in what the proximal term holds: 1 for a pass that
    goes on the same way, -1 for one that undoes it; the position and heading, which the term does
    not hold, do not count; None without the pass before or on another grid."""
    from helisym.maneuver.ocp import _STATE_SCALE

    t = np.linspace(0.0, 10.0, 11)
    z, u0 = np.zeros((11, 12)), np.zeros((11, 4))
    a = z.copy()
    a[:, 7] = 0.01 * _STATE_SCALE[7]                                   # theta
    b = 2 * a
    assert _step(_stub(a, u0, t), _stub(b, u0, t), _stub(z, u0, t))["alignment"] == pytest.approx(1.0, rel=1e-12)
    assert _step(_stub(a, u0, t), _stub(z, u0, t), _stub(z, u0, t))["alignment"] == pytest.approx(-1.0, rel=1e-12)
    assert _step(_stub(a, u0, t), _stub(b, u0, t), _stub(a, u0, t))["alignment"] is None     # no step before
    assert _step(_stub(a, u0, t), _stub(b, u0, t))["alignment"] is None
    c = b.copy()
    c[:, 8:12] = 5.0                                                   # psi and the position move: not held
    assert _step(_stub(a, u0, t), _stub(c, u0, t), _stub(z, u0, t))["alignment"] == pytest.approx(1.0, rel=1e-12)
    u1 = u0.copy()
    u1[:, 3] = 0.01 * 0.05                                             # a tail-rotor pitch step as large, orthogonal
    s = _step(_stub(a, u0, t), _stub(b, u1, t), _stub(z, u0, t))
    assert s["alignment"] == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-12)
    t2 = np.linspace(0.0, 10.0, 6)
    assert _step(_stub(a, u0, t), _stub(b, u0, t), _stub(z[:6], u0[:6], t2))["alignment"] is None


def test_prediction_of_the_correction():
    """``prediction`` is the residual the first-order correction left over the one its constant
    term alone would have left (integrated, each row over its tolerance): a finer model that is
    linear where the correction was taken is predicted exactly (0); one whose change the
    correction's linear term did not follow at all gives 1; the coarse optimum has none."""
    from helisym.maneuver.ocp import Bias

    t = np.linspace(0.0, 10.0, 11)
    n = len(t)
    z, u0 = np.zeros((n, 12)), np.zeros((n, 4))
    d0 = np.zeros((n, 7))
    bias = Bias(d0=d0, x=z, u=u0, dx=np.zeros((n, 7, 12)), du=np.zeros((n, 7, 4)))
    needed = np.zeros((n, 7))
    needed[:, 0], needed[:, 4] = 0.02, 0.003                          # what the finer model needs at the new points
    exact = _defect(needed, needed, _stub(z, u0, t, bias=bias))
    assert exact["prediction"] == 0.0 and exact["velocity"] == 0.0
    missed = _defect(needed, d0, _stub(z, u0, t, bias=bias))           # the linear term added nothing
    assert missed["prediction"] == pytest.approx(1.0, rel=1e-12)
    half = _defect(needed, 0.5 * needed, _stub(z, u0, t, bias=bias))
    assert half["prediction"] == pytest.approx(0.5, rel=1e-12)
    assert half["velocity"] == pytest.approx(0.01 * 10.0, rel=1e-12)   # the integral over the 10 s
    assert "prediction" not in _defect(needed, d0, _stub(z, u0, t))


def test_fine_model_derivatives_from_one_jacobian():
    """The refinement's averaged-model derivatives (``_QuasiStaticAveraged``) come from one
    Jacobian of the rates and one gradient of the power with respect to the state and pitch
    together; they equal the rows of ``a`` (body accelerations less the exact terms, kept rotor
    rates, power) differentiated on their own, at a grid flight and at a perturbed point, to 1e-12
    of each output's largest entry."""
    import importlib

    from helisym.maneuver.replay import _BODY_NAMES
    from helisym.maneuver.reduced import _exact_terms

    R = importlib.import_module("helisym.maneuver.replay")
    m = build_model(**SMALL)
    rm = reduced_model(averaged_model(m), grid_kn=(0.0, 20.0, 40.0, 60.0), rotor="quasi_static")
    p = rm.equilibria[0].p
    fine = R._QuasiStaticAveraged(rm, p, workers=1)
    mm = rm.source
    lay = mm.states
    y, u = ca.MX.sym("y", lay.size), ca.MX.sym("u", 4)
    yd = mm.f(y, u, ca.DM(p))
    body = [lay.index(n) for n in _BODY_NAMES]
    yb = y[body]
    a = ca.vertcat(yd[body[0:6]] - _exact_terms(yb[0:3], yb[3:6], yb[6:9], rm.inertia), yd[fine.kept],
                   averaged_power(mm)(y, u, ca.DM(p)))
    direct = ca.Function("direct", [y, u], [a, ca.jacobian(a, y), ca.jacobian(a, u), ca.jacobian(yd, y),
                                            ca.jacobian(yd, u)])
    rng = np.random.default_rng(3)
    eq = rm.equilibria[1]
    for x, uu in ((eq.x, eq.u), (eq.x + 0.01 * rng.normal(size=eq.x.size), eq.u + 0.01 * rng.normal(size=4))):
        for k, (got, want) in enumerate(zip(fine._j(x, uu), direct(x, uu))):
            got, want = np.asarray(got, float), np.asarray(want, float)
            assert got.shape == want.shape
            assert np.max(np.abs(got - want)) <= 1e-12 * max(1.0, np.max(np.abs(want))), fine._j.name_out(k)
