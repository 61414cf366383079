"""Maneuver by optimal control: inverse simulation of the ADS-33E-PRF slalom at 60 kn.

Run: ``.venv/bin/python docs/examples/maneuver_slalom.py [OUT_DIR] [--quick] [--overwrite]``.
The path is prescribed -- north at 60 kn, east a sine of 50 ft amplitude and 1,000 ft wavelength
(turns at 500 ft intervals), faded in and out over half a wavelength
(:func:`helisym.maneuver.cases.slalom_path`), height held -- and the blade-pitch histories that fly
it are solved for (tracking objective, fixed duration), within the power and pitch-attitude
limits, roll within +-45 deg. Replayed on the full periodic model; writes ``maneuver_slalom.json``
and ``.png`` (the largest distance from the path in the summary); exit status 1 if a check fails.

Default: the paper's 218-state model (about 3 minutes); ``--quick``: the small quasi-steady model and
two turns instead of four, replayed at the simulations' tolerances (``replay.QUICK_TOLERANCES``; the tests).
"""
from __future__ import annotations

import argparse
import sys

import helisym
from helisym.maneuver import averaged_model, reduced_model
from helisym.maneuver.cases import report, run_case, slalom
from helisym.maneuver.replay import QUICK_TOLERANCES

QUICK = {"aero": "quasi_steady", "n_modes": 3, "n_elements": 2, "n_aero_stations": 8}
TURNS = 4
QUICK_TURNS = 2


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="results/examples")
    ap.add_argument("--quick", action="store_true", help="small quasi-steady model, two turns (tests)")
    ap.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    args = ap.parse_args(argv)
    model = helisym.build_model(**QUICK) if args.quick else helisym.build_model()
    rm = reduced_model(averaged_model(model), rotor="quasi_static")
    problem = slalom(rm, turns=QUICK_TURNS if args.quick else TURNS)   # helisym/maneuver/cases.py: path, limits
    print(f"slalom: {len(problem.path)} path limits, objective {problem.objective!r}, {problem.duration:.1f} s, "
          f"{problem.n_intervals} intervals")
    res = run_case("slalom", rm, problem=problem, out=args.out, overwrite=args.overwrite,
                   replay_options=QUICK_TOLERANCES if args.quick else None)
    return report(res.summary)


if __name__ == "__main__":
    sys.exit(main())
