"""Optimal control of maneuvers on the reduced model (issue #17): transcription, limits, failure.

Small quasi-steady model (3 modes, 8 stations), the reduced model quasi-static on a 0-60 kn grid:
each solve takes seconds. The checks are the optimum's own (every limit held at every point; the
transcription's error by integrating each interval; a tighter limit never shortening a minimum
time), the failure of an infeasible problem (an error naming what is violated), tracking
(inverse simulation) and the replay on the averaged model.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from helisym.maneuver import averaged_model
from helisym.maneuver.ocp import Bias, ManeuverError, ManeuverProblem, Obstacle, solve
from helisym.maneuver.reduced import reduced_model
from helisym.maneuver.replay import QUICK_TOLERANCES, replay
from helisym.model.assembly import build_model
from helisym.trim.condition import KNOT

SMALL = dict(aero="quasi_steady", n_modes=3, n_elements=2, n_aero_stations=8)
DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def rm():
    m = build_model(**SMALL)
    return reduced_model(averaged_model(m), grid_kn=(0.0, 20.0, 40.0, 60.0), rotor="quasi_static")


def _dash(rm, theta_max, **kw):
    """From hover to 20 kn forward speed in minimum time, height within 2 m, heading within 5 deg."""
    path = {"theta": (-theta_max, theta_max), "phi": (-10 * DEG, 10 * DEG), "height": (-2.0, 2.0),
            "psi": (-5 * DEG, 5 * DEG), "y_e": (-2.0, 2.0), "power": (0.0, 2.0e6)}
    return ManeuverProblem(rm, start=0.0, duration=(1.0, 20.0), objective="time", n_intervals=16,
                           final={"u": 20 * KNOT}, path=path, **kw)


def test_minimum_time_dash_holds_its_limits(rm):
    """Every path limit, the control travel and the control-rate limit hold at every point (within
    1e-6 of their scale); the transcription error (CVODES across each interval) is below 1e-3 m/s;
    the final speed is reached."""
    pb = _dash(rm, 15 * DEG)
    res = solve(pb)
    assert 1.0 < res.duration < 20.0
    assert abs(res.state("u")[-1] - 20 * KNOT) < 1e-6
    for name, (lo, hi) in pb.path.items():
        v = res.output(name) if name in ("height", "power") else res.state(name)
        scale = 1e5 if name == "power" else 1.0
        assert np.all(v >= lo - 1e-6 * scale) and np.all(v <= hi + 1e-6 * scale), name
    ctl = rm.source.source.aircraft.controls
    assert np.all(res.u >= np.asarray(ctl.pitch_min) - 1e-9) and np.all(res.u <= np.asarray(ctl.pitch_max) + 1e-9)
    assert np.all(np.abs(res.w) <= pb.rate_limit * (1 + 1e-6))
    assert res.transcription_error["velocity"] < 1e-3
    assert "theta lower" in res.active                   # nose down as far as allowed
    # a tighter attitude limit cannot make the dash shorter
    slow = solve(_dash(rm, 8 * DEG))
    assert slow.duration > res.duration + 0.1


def test_infeasible_problem_names_its_constraints(rm):
    """60 kn within 1 s with the nose held within 5 deg cannot be flown: the error carries IPOPT's
    status and names the path constraints violated or active at the last iterate."""
    pb = replace(_dash(rm, 5 * DEG), duration=(0.5, 1.0), final={"u": 60 * KNOT})
    with pytest.raises(ManeuverError) as err:
        solve(pb, max_iter=200)
    assert err.value.status != "Solve_Succeeded"
    assert "IPOPT" in str(err.value) and err.value.violated


def test_problem_validation(rm):
    """Bad problems are refused by name before any solve."""
    with pytest.raises(ValueError, match="not names"):
        ManeuverProblem(rm, start=0.0, path={"altitude": (0, 1)})
    with pytest.raises(ValueError, match="objective"):
        ManeuverProblem(rm, start=0.0, objective="fuel")
    with pytest.raises(ValueError, match="free final time"):
        ManeuverProblem(rm, start=0.0, objective="time", duration=5.0)
    with pytest.raises(ValueError, match="tracking"):
        ManeuverProblem(rm, start=0.0, objective="tracking", duration=(1.0, 2.0))
    with pytest.raises(ValueError, match="multiple"):
        ManeuverProblem(rm, start=0.0, duration=(1.0, 5.0), n_intervals=5, via=[{"u": (1.0, None)}])
    with pytest.raises(ValueError, match="Obstacle"):
        Obstacle(10.0, 5.0, 3.0)


def test_tracking_a_sidestep(rm):
    """Inverse simulation: a 3 m sidestep from hover in 6 s (a smooth step of the east position),
    height and heading held: tracked within 0.05 m at every point, ending at rest."""
    T = 6.0
    ref = lambda t: 3.0 * (10 * (t / T) ** 3 - 15 * (t / T) ** 4 + 6 * (t / T) ** 5)  # noqa: E731
    pb = ManeuverProblem(rm, start=0.0, end=0.0, duration=T, objective="tracking", n_intervals=20,
                         reference={"y_e": (ref, 0.05), "z_d": (lambda t: 0.0, 0.1), "psi": (lambda t: 0.0, 0.01),
                                    "x_n": (lambda t: 0.0, 0.1)})
    res = solve(pb)
    err = np.abs(res.state("y_e") - np.array([ref(t) for t in res.t]))
    assert np.max(err) < 0.05
    assert abs(res.state("v")[-1]) < 1e-6


def test_obstacle_is_cleared(rm):
    """A 5 m obstacle 40-50 m ahead of a 20 kn level flight: the height clears its smoothed profile
    at every point."""
    ob = Obstacle(40.0, 50.0, 5.0)
    pb = ManeuverProblem(rm, start=20 * KNOT, end=20 * KNOT, duration=(3.0, 20.0), objective="time",
                         n_intervals=20, final={"x_n": 90.0}, obstacles=[ob],
                         path={"theta": (-20 * DEG, 20 * DEG), "phi": (-10 * DEG, 10 * DEG),
                               "height": (-1.0, 20.0)})
    res = solve(pb)
    clear = res.output("height") - ob.profile(res.state("x_n"))
    assert np.min(clear) > -1e-6
    assert np.max(res.output("height")) > 4.5


def test_bias_enters_as_a_first_order_correction(rm):
    """A constant bias of the forward acceleration equal to +0.5 m/s^2 shortens the dash; its
    first-order form with zero Jacobians is the same problem."""
    base = solve(_dash(rm, 15 * DEG))
    n = len(base.t)
    d0 = np.zeros((n, rm.n_bias))
    d0[:, 0] = 0.5
    pb = replace(_dash(rm, 15 * DEG), bias=d0)
    a = solve(pb)
    b = solve(replace(pb, bias=Bias(d0=d0, x=base.x, u=base.u, dx=np.zeros((n, rm.n_bias, rm.n_states)),
                                    du=np.zeros((n, rm.n_bias, 4)))))
    assert a.duration < base.duration - 0.05
    assert abs(a.duration - b.duration) < 1e-6


def test_replay_on_the_averaged_model(rm):
    """The dash flown on the averaged model with the regulator: it completes, and the deviation
    from the optimum is reported by group (velocity below 2 m/s here). At the quick replays'
    tolerances (the deviations within 2e-5 of those at replay's own, in 30 s instead of 76)."""
    res = solve(_dash(rm, 10 * DEG))
    rp = replay(res, "averaged", **QUICK_TOLERANCES)
    assert rp.deviation["completed"]
    assert set(rp.deviation) >= {"velocity", "rates", "attitude", "position", "feedback"}
    assert rp.deviation["velocity"] < 2.0
    assert rp.x.shape == (len(res.t), 12)
