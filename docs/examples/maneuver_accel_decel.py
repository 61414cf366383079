"""Maneuver by optimal control: the ADS-33E-PRF acceleration-deceleration in minimum time.

Run: ``.venv/bin/python docs/examples/maneuver_accel_decel.py [OUT_DIR] [--quick] [--overwrite]``.
From a hover at 25 ft, reach at least 50 kn and come back to a hover as fast as the aircraft
allows: height -15..+25 ft about the start, lateral track +-10 ft, heading +-10 deg (the standard's
desired performance), shaft power within 0..2,828 shp, pitch attitude +-30 deg, roll +-15 deg.
The problem (``helisym.maneuver.cases.accel_decel``, printed) is posed on the reduced model (the averaged model stitched over 0-80 kn, the rotor
quasi-static) as two phases of free length, the 50 kn condition at their junction; solved by
Radau collocation and IPOPT; replayed on the full periodic model with the regulator. Writes
``maneuver_accel-decel.json`` and ``.png``; exit status 1 if the optimum breaks a limit, the replay
does not complete or the transcription error exceeds 1e-2 m/s.

Default: the paper's 218-state model (about 2 minutes); ``--quick``: the small quasi-steady model,
replayed at the simulations' tolerances (``replay.QUICK_TOLERANCES``).
"""
from __future__ import annotations

import argparse
import sys

import helisym
from helisym.maneuver import averaged_model, reduced_model
from helisym.maneuver.cases import accel_decel, report, run_case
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
    problem = accel_decel(rm)                  # helisym/maneuver/cases.py: the task and its limits
    print(f"accel-decel: {len(problem.path)} path limits, objective {problem.objective!r}, "
          f"{problem.n_intervals} intervals, {rm.n_states} states")
    print(f"  path {dict(problem.path)}; via {list(problem.via)}")
    res = run_case("accel-decel", rm, problem=problem, out=args.out, overwrite=args.overwrite,
                   replay_options=QUICK_TOLERANCES if args.quick else None)
    return report(res.summary)


if __name__ == "__main__":
    sys.exit(main())
