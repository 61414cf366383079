"""``helisym maneuver``: solve a maneuver case (issue #17) and write its summary and figure.

``helisym maneuver accel-decel --out DIR`` builds the maneuver models of the embedded UH-60A (the
averaged model of the paper's configuration and the reduced model stitched from it,
:mod:`helisym.maneuver.reduced`), solves the case (:mod:`helisym.maneuver.cases`), replays it on the
full periodic model and writes ``DIR/maneuver_<case>.json`` and ``.png``; existing outputs are
refused unless ``--overwrite``, before any work. ``--quick`` uses the small quasi-steady model
(3 modes, 8 stations) throughout, replayed at the simulations' tolerances
(:data:`helisym.maneuver.replay.QUICK_TOLERANCES`).
"""
from __future__ import annotations

import argparse
import json
import sys

__all__ = ["add_parser", "run", "QUICK_MODEL"]

#: The small configuration of ``--quick`` (and of the tests).
QUICK_MODEL = dict(aero="quasi_steady", n_modes=3, n_elements=2, n_aero_stations=8)
QUICK_GRID_KN = (0.0, 20.0, 40.0, 60.0, 80.0)


def add_parser(sub) -> argparse.ArgumentParser:
    """Register ``maneuver`` on the ``helisym`` subcommand parsers."""
    from helisym.maneuver.cases import CASES

    p = sub.add_parser("maneuver", help="solve a maneuver (ADS-33E task or inverse simulation) by optimal control")
    p.add_argument("case", choices=sorted(CASES), help="the maneuver (docs/maneuver.md)")
    p.add_argument("--out", default=None, help="folder for maneuver_<case>.json and .png (default: print only)")
    p.add_argument("--quick", action="store_true", help="the small quasi-steady model (3 modes, 8 stations)")
    p.add_argument("--rotor", choices=("quasi_static", "dynamic"), default="quasi_static",
                   help="the reduced model's rotor states: condensed (default) or kept")
    p.add_argument("--intervals", type=int, default=None, help="collocation intervals (default the case's)")
    p.add_argument("--refine", type=int, default=0, metavar="N",
                   help="refine the optimum on the averaged model in at most N passes (default 0: none)")
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    p.add_argument("--progress", action="store_true", help="a line per IPOPT iteration on stderr")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Run ``helisym maneuver`` (module docstring); returns the exit status."""
    from helisym.cli_common import UserError
    from helisym.maneuver import averaged_model
    from helisym.maneuver.cases import run_case
    from helisym.maneuver.ocp import ManeuverError
    from helisym.maneuver.replay import QUICK_TOLERANCES, RefinementError
    from helisym.maneuver.reduced import DEFAULT_GRID_KN, reduced_model
    from helisym.model.assembly import build_model

    if args.intervals is not None and args.intervals < 4:
        raise UserError(f"--intervals: got {args.intervals}; expected at least 4")
    if args.refine < 0:
        raise UserError(f"--refine: got {args.refine}; expected a number of passes >= 0")
    model = build_model(**QUICK_MODEL) if args.quick else build_model()
    print(f"maneuver model: {model.states.size}-state model averaged over the azimuth, reduced ({args.rotor} "
          "rotor), stitched over airspeed", file=sys.stderr)
    mm = averaged_model(model)
    rm = reduced_model(mm, grid_kn=QUICK_GRID_KN if args.quick else DEFAULT_GRID_KN, rotor=args.rotor)
    try:
        res = run_case(args.case, rm, refine_iterations=args.refine, n_intervals=args.intervals, out=args.out,
                       overwrite=args.overwrite, progress=args.progress,
                       replay_options=QUICK_TOLERANCES if args.quick else None)
    except (ManeuverError, RefinementError) as exc:
        raise UserError(str(exc)) from None
    s = res.summary
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        c, fr = s["coarse"], s["full_replay"]
        print(f"{args.case}: {s['duration_s']:.2f} s, {c['iterations']} IPOPT iterations in {c['solve_s']:.1f} s; "
              f"max power {s['max_power_kW']:.0f} kW (limit {s['power_limit_kW']:.0f})")
        print(f"  active: {', '.join(sorted(c['active'])) or 'none'}")
        if s["refinement"] is not None:
            r = s["refinement"]
            last = r["per_pass"][r["chosen"]]["defect"]
            state = "converged" if r["converged"] else f"NOT converged, pass {r['chosen']} kept"
            print(f"  refined on the averaged model: {c['duration_s']:.2f} s -> {s['duration_s']:.2f} s in {r['passes']} "
                  f"passes ({r['wall_s']:.0f} s), {state}; the averaged "
                  f"model's residual along it {last['velocity']:.3g} m/s, {last['rates']:.3g} rad/s integrated")
        print(f"  full-model replay ({fr['states']} states, {fr['wall_s']:.1f} s): velocity {fr['velocity']:.2f} m/s, "
              f"rates {fr['rates']:.1f} deg/s, attitude {fr['attitude']:.1f} deg, position {fr['position']:.1f} m, "
              f"feedback {fr['feedback']:.1f} deg")
    return 0
