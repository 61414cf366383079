"""Trim as optimization in one line (issue #15): ``helisym.trim(..., free=..., objective="...")``.

Small quasi-steady model (3 modes, 8 aerodynamic stations), 100 kn, 16,000 lb, 5,250 ft. Every
optimum is checked against a brute-force scan of its free variables: no scanned trim is better
than the optimum (to the scan's own trim tolerance), and the optimum lies within one scan step of
the scan's best point.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import helisym
from helisym.trim import FlightCondition, TrimError, TrimSystem, trim
from helisym.trim.outputs import OUTPUT_LAYOUT

SMALL = dict(aero="quasi_steady", n_modes=3, n_aero_stations=8)
DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def model():
    return helisym.build_model(**SMALL)


@pytest.fixture(scope="module")
def design_model():
    return helisym.build_model(design=("stabilator_incidence", "tail_rotor_cant"), **SMALL)


@pytest.fixture(scope="module")
def cruise():
    return FlightCondition.from_knots(100.0)


def test_outputs_of_a_trim(model, cruise):
    """``TrimResult.outputs``: the named outputs (power equal to the trim system's own power
    Function), thrust of the order of the weight, margins in % of travel."""
    r = trim(model, cruise, solver="newton")
    out = r.outputs
    assert set(OUTPUT_LAYOUT.names) <= set(out)
    assert out["main_rotor_power"] == pytest.approx(float(r.system.main_rotor_power()(r.x, r.c)), rel=1e-12)
    assert out["total_power"] == pytest.approx(out["main_rotor_power"] + out["tail_rotor_power"], rel=1e-12)
    w = model.aircraft.mass.gross_weight
    assert 0.85 * w < out["main_rotor_thrust"] < 1.1 * w
    assert out["main_rotor_torque"] * r.omega == pytest.approx(out["main_rotor_power"], rel=1e-12)
    assert 0.0 < out["coning"] < 0.1 and 0.0 < out["max_mach"] < 1.0 and 0.0 < out["max_alpha"] < 0.3
    for k in ("theta_0", "theta_1s", "theta_1c", "theta_t"):
        assert -100.0 < out[f"margin_{k}_pitch_pct"] <= 50.0
    assert r.as_dict()["outputs"]["total_power"] == out["total_power"]


def _scan(model, cond, system, betas, objective="main_rotor_power"):
    vals = []
    x0 = None
    for b in betas:
        t = trim(model, cond, system=system, solver="newton", free=("lateral",), fixed={"beta_F": b}, x0=x0,
                 check=False, limits=False)
        x0 = t
        vals.append(t.outputs[objective])
    return np.array(vals)


def test_minimum_power_over_roll_and_sideslip_matches_a_scan(model, cruise):
    """One free variable: the sideslip (``lateral``). The SQP optimum is below every point of a
    0.25 deg scan over -2..10 deg and within one step of the scan's best; a handful of trims."""
    system = TrimSystem(model, 2)
    r = trim(model, cruise, system=system, free=("lateral",), objective="main_rotor_power")
    st = r.optimization
    assert st.kkt <= 1e-7 and st.n_trims <= 12 and st.iterations <= 8
    beta = r.free["lateral"]
    assert r.flow_angles["beta_F"] == pytest.approx(beta, abs=1e-12)
    betas = np.arange(-2.0, 10.01, 0.25) * DEG
    p = _scan(model, cruise, system, betas)
    p_opt = r.outputs["main_rotor_power"]
    assert p_opt <= p.min() + 1e-6 * p_opt
    assert abs(beta - betas[np.argmin(p)]) <= 0.25 * DEG
    zero_roll = trim(model, cruise, system=system, solver="newton")
    assert p_opt < zero_roll.outputs["main_rotor_power"]                 # the trade does save power
    assert r.check is not None and r.check.ok


def test_three_free_variables_are_a_local_minimum(design_model, cruise):
    """Sideslip, stabilator incidence and tail-rotor cant against the total power: every neighbour
    of the optimum on a 3^3 grid (steps 0.5, 1, 1 deg) inside the bounds needs more power. Less
    cant always saves tail-rotor power here, so the cant sits on its bound (active, a bound's
    optimum) and the grid looks only inside."""
    system = TrimSystem(design_model, 2)
    free = ("lateral", "stabilator_incidence", "tail_rotor_cant")
    bounds = {"stabilator_incidence": (-10 * DEG, 10 * DEG), "tail_rotor_cant": (-10 * DEG, 10 * DEG)}
    r = trim(design_model, cruise, system=system, free=free, objective="total_power", bounds=bounds)
    assert r.optimization.kkt <= 1e-7
    p_opt = r.outputs["total_power"]
    steps = np.array([0.5, 1.0, 1.0]) * DEG
    worse = []
    for i in (-1, 0, 1):
        for j in (-1, 0, 1):
            for k in (-1, 0, 1):
                if i == j == k == 0:
                    continue
                v = np.array([r.free[f] for f in free]) + steps * np.array([i, j, k])
                if not all(bounds[f][0] - 1e-12 <= v[n] <= bounds[f][1] + 1e-12 for n, f in enumerate(free) if f in bounds):
                    continue
                t = trim(design_model, cruise, system=system, solver="newton", free=("lateral",),
                         fixed={"beta_F": v[0]}, design={"stabilator_incidence": v[1], "tail_rotor_cant": v[2]},
                         x0=r, check=False, limits=False)
                worse.append(t.outputs["total_power"] - p_opt)
    assert len(worse) == 17 and min(worse) > 0.0
    assert r.free["tail_rotor_cant"] == pytest.approx(-10 * DEG, abs=1e-9)


def test_maximum_airspeed_at_a_power_limit(model):
    """A constraint by name: the largest airspeed [m/s] with the main-rotor power at most P_lim is
    the root of P(V) = P_lim on the back side of the power curve (bisection over level trims)."""
    system = TrimSystem(model, 2)
    p_lim = 0.9e6
    start = FlightCondition.from_knots(100.0)
    r = trim(model, start, system=system, free=("airspeed",), objective="airspeed", maximize=True,
             constraints={"main_rotor_power": (None, p_lim)}, bounds={"airspeed": (30.0, 75.0)})
    assert "main_rotor_power<=" in r.optimization.active
    assert r.outputs["main_rotor_power"] == pytest.approx(p_lim, rel=1e-7)

    def power(v):
        return trim(model, FlightCondition(v), system=system, solver="newton").outputs["main_rotor_power"]

    lo, hi = 50.0, 75.0
    assert power(lo) < p_lim < power(hi)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if power(mid) < p_lim else (lo, mid)
    assert r.free["airspeed"] == pytest.approx(0.5 * (lo + hi), abs=1e-6)


def test_clear_errors(model, design_model, cruise):
    with pytest.raises(ValueError, match="cannot be freed.*build_model\\(design=\\('stabilator_incidence',\\)\\)"):
        trim(model, cruise, free=("stabilator_incidence",), objective="total_power")
    with pytest.raises(ValueError, match="cannot be freed.*build_model\\(design=\\('rotor_speed',\\)\\)"):
        trim(model, cruise, free=("rotor_speed",), objective="total_power")
    with pytest.raises(ValueError, match="'theta' is a trim unknown, fixed by the equilibrium.*constraints"):
        trim(model, cruise, free=("theta",), objective="total_power")
    with pytest.raises(ValueError, match="unknown output 'power'"):
        trim(model, cruise, free=("lateral",), objective="power")
    with pytest.raises(ValueError, match="bounds: \\['airspeed'\\] are not free"):
        trim(model, cruise, free=("lateral",), objective="total_power", bounds={"airspeed": (0, 1)})
    with pytest.raises(ValueError, match="fixed: with a named objective"):
        trim(model, cruise, free=("lateral",), objective="total_power", fixed={"theta_0": 0.3})
    with pytest.raises(TrimError) as err:
        trim(model, cruise, free=("lateral",), objective="total_power", constraints={"total_power": (None, 1e4)})
    assert err.value.status == "optimization_infeasible" and "cannot all be met" in str(err.value)
