"""Maneuver by optimal control: a pop-up over a 50 ft obstacle at 60 kn in minimum time.

Run: ``.venv/bin/python docs/examples/maneuver_hurdle_hop.py [OUT_DIR] [--quick] [--overwrite]``.
From level flight at 60 kn, clear an obstacle 50 ft high over 480-520 ft of ground track and be
back in level flight at 60 kn and the entry height 1,300 ft ahead, as fast as possible; shaft
power within 0..2,828 shp, pitch attitude +-30 deg, roll +-15 deg, track +-10 ft. The obstacle is
a path constraint on the height over the ground track (``Obstacle``, its edges smoothed over
10 ft). Solved on the reduced model and replayed on the full periodic model as in
``maneuver_accel_decel.py``; writes ``maneuver_hurdle-hop.json`` and ``.png``; exit status 1 if a
check fails.

Default: the paper's 218-state model (about 2 minutes); ``--quick``: the small quasi-steady model,
replayed at the simulations' tolerances (``replay.QUICK_TOLERANCES``).
"""
from __future__ import annotations

import argparse
import sys

import helisym
from helisym.maneuver import averaged_model, reduced_model
from helisym.maneuver.cases import hurdle_hop, report, run_case
from helisym.maneuver.replay import QUICK_TOLERANCES

QUICK = {"aero": "quasi_steady", "n_modes": 3, "n_elements": 2, "n_aero_stations": 8}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="results/examples")
    ap.add_argument("--quick", action="store_true", help="small quasi-steady model (tests)")
    ap.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    args = ap.parse_args(argv)
    model = helisym.build_model(**QUICK) if args.quick else helisym.build_model()
    rm = reduced_model(averaged_model(model), rotor="quasi_static")
    problem = hurdle_hop(rm)                   # helisym/maneuver/cases.py: the task and its limits
    print(f"hurdle-hop: {len(problem.path)} path limits, {len(problem.obstacles)} obstacle, objective "
          f"{problem.objective!r}, {problem.n_intervals} intervals")
    print(f"  obstacle {problem.obstacles[0]}; final {dict(problem.final)}")
    res = run_case("hurdle-hop", rm, problem=problem, out=args.out, overwrite=args.overwrite,
                   replay_options=QUICK_TOLERANCES if args.quick else None)
    return report(res.summary)


if __name__ == "__main__":
    sys.exit(main())
