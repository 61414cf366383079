"""The rotor speed of least power at cruise with the retreating blade's angle of attack limited.

Run: ``.venv/bin/python docs/examples/rotor_speed_for_min_power.py [OUT_DIR] [--quick] [--speed KN]``.
The model is built with the rotor speed as a runtime parameter (``build_model(design=
("rotor_speed",))``: an offset from the nominal speed; the tail rotor geared to it), and
``helisym.trim(model, condition, free=("rotor_speed",), objective="main_rotor_power",
constraints={"max_alpha": (None, limit)}, bounds=...)`` finds the speed of least main-rotor
power whose largest section angle of attack stays within one degree above the nominal-speed
trim's: a slower rotor needs less profile power but flies its retreating blade at a higher angle
of attack. A scan of the speed (90..105 %, trims at each) must find no feasible speed with less
power. Writes ``rotor_speed_for_min_power.png`` and ``.json``; exit status 1 if the check fails.

Default: the quasi-steady model of the paper configuration (58 states) at 120 kn; ``--quick``: 3
modes, 8 stations.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

import helisym
from helisym import FlightCondition
from helisym.trim import TrimSystem

QUICK = {"aero": "quasi_steady", "n_modes": 3, "n_aero_stations": 8}
FULL = {"aero": "quasi_steady"}
RANGE = (0.90, 1.05)                      # fractions of the nominal rotor speed
MARGIN = math.radians(1.0)                # the angle-of-attack limit above the nominal-speed trim's


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="results/examples")
    ap.add_argument("--quick", action="store_true", help="small quasi-steady model (tests)")
    ap.add_argument("--speed", type=float, default=120.0, help="airspeed [kn]")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = helisym.build_model(design=("rotor_speed",), **(QUICK if args.quick else FULL))
    w0 = model.rotor_speed()
    system = TrimSystem(model, 2)
    cond = FlightCondition.from_knots(args.speed)
    std = helisym.trim(model, cond, system=system, solver="newton")
    limit = std.outputs["max_alpha"] + MARGIN
    opt = helisym.trim(model, cond, system=system, x0=std, free=("rotor_speed",), objective="main_rotor_power",
                       constraints={"max_alpha": (None, limit)},
                       bounds={"rotor_speed": ((RANGE[0] - 1) * w0, (RANGE[1] - 1) * w0)})
    fractions = np.linspace(RANGE[0], RANGE[1], 7 if args.quick else 16)
    power, alpha, x0 = [], [], std
    for f in fractions:
        t = helisym.trim(model, cond, system=system, solver="newton", design={"rotor_speed": (f - 1) * w0}, x0=x0,
                         check=False, limits=False)
        x0 = t
        power.append(t.outputs["main_rotor_power"])
        alpha.append(t.outputs["max_alpha"])
    power, alpha = np.array(power), np.array(alpha)
    p_opt = opt.outputs["main_rotor_power"]
    feasible = alpha <= limit
    ok = bool(feasible.any() and p_opt <= power[feasible].min() + 1e-6 * p_opt and opt.outputs["max_alpha"]
              <= limit + 1e-6)
    frac = opt.omega / w0
    res = {"airspeed_kn": args.speed, "rotor_speed_fraction": frac, "rotor_speed_rad_s": opt.omega,
           "power_nominal_kW": std.outputs["main_rotor_power"] / 1e3, "power_minimum_kW": p_opt / 1e3,
           "max_alpha_limit_deg": math.degrees(limit), "max_alpha_deg": math.degrees(opt.outputs["max_alpha"]),
           "active": list(opt.optimization.active), "trims": opt.optimization.n_trims, "scan_check": ok}
    print(f"{args.speed:g} kn: main-rotor power {res['power_nominal_kW']:.1f} kW at the nominal rotor speed, "
          f"{p_opt / 1e3:.1f} kW at {100 * frac:.1f} % (largest angle of attack {res['max_alpha_deg']:.2f} deg, "
          f"limit {res['max_alpha_limit_deg']:.2f} deg); {opt.optimization.n_trims} trims; scan "
          f"{'confirms' if ok else 'REFUTES'} the optimum")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax.plot(100 * fractions, power / 1e3, "o-", ms=3, label="trims at fixed rotor speed (scan)")
    ax.plot([100 * frac], [p_opt / 1e3], "r*", ms=12, label="optimum (SQP)")
    ax.plot([100.0], [res["power_nominal_kW"]], "ks", label="nominal rotor speed")
    ax.set_ylabel("main-rotor power [kW]")
    ax.legend(fontsize="small")
    bx.plot(100 * fractions, np.degrees(alpha), "o-", ms=3, label="largest section angle of attack (scan)")
    bx.axhline(math.degrees(limit), color="r", ls="--", label="limit (nominal + 1 deg)")
    bx.plot([100 * frac], [res["max_alpha_deg"]], "r*", ms=12)
    bx.set_xlabel("rotor speed [% of nominal] (tail rotor geared)")
    bx.set_ylabel("angle of attack [deg]")
    bx.legend(fontsize="small")
    ax.set_title(f"{model.aircraft.name}, {args.speed:g} kn: rotor speed for minimum power", fontsize="medium")
    fig.tight_layout()
    fig.savefig(out / "rotor_speed_for_min_power.png", dpi=110)
    (out / "rotor_speed_for_min_power.json").write_text(json.dumps(res, indent=1))
    print(f"wrote {out / 'rotor_speed_for_min_power.png'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
