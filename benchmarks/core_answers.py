"""The answers a model-core change may move (issue #13): trims, poles, a response, saved and compared.

Usage::

    .venv/bin/python benchmarks/core_answers.py --save DIR [--small] [--speeds 0 60 120]
    .venv/bin/python benchmarks/core_answers.py --baseline DIR [--tolerance exact|approximation]

Before and after a change of the model core, in the same way as ``model_core_bench.py --save`` /
``--baseline`` (which compares f and df/dy)::

    git stash && .venv/bin/python benchmarks/core_answers.py --save /tmp/answers && git stash pop
    .venv/bin/python benchmarks/core_answers.py --baseline /tmp/answers

What is compared, for the default 218-state model (``--small``: a 42-state quasi-steady model, for
the tests):

- the trims at ``--speeds`` [kn] (straight and level, the seed condition, Newton): the four blade
  pitch controls [deg];
- the poles of the linear model at each trim (all of them, matched one to one by the least
  total distance, :func:`match_poles`), relative to ``max(|lambda|, POLE_FLOOR)``;
- 2 s of free flight after a 1 in lateral stick step from the hover trim (the quick start's
  response): roll, pitch and yaw rates, bank and pitch [deg/s, deg], each output's largest
  difference relative to its largest magnitude.

The issue's two classes of change (``--tolerance``): an exact rearrangement moves nothing beyond
1e-9 relative (controls, poles, response); an approximation (fits of the airfoil tables, modal
tensors) moves the trim controls by at most 0.01 deg and the poles by at most 0.5 % (its
response is reported). The largest difference of each kind is printed with where it occurs;
exit status 1 if one is beyond the class's tolerance, 2 on bad input.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys

import numpy as np

#: Tolerances of the two classes of change (issue #13, "Nothing changes in the answers ...").
TOLERANCES = {"exact": {"controls_rel": 1e-9, "poles_rel": 1e-9, "response_rel": 1e-9},
              "approximation": {"controls_deg": 0.01, "poles_rel": 5e-3, "response_rel": None}}
#: Poles nearer the origin than this [1/s] are compared by their distance over this floor.
POLE_FLOOR = 0.05
RESPONSE_OUTPUTS = (("p", "deg/s"), ("q", "deg/s"), ("r", "deg/s"), ("phi", "deg"), ("theta", "deg"))
SMALL = dict(aero="quasi_steady", n_modes=3, n_aero_stations=8)


def _revision() -> str:
    """The git revision of the helisym tree that is imported (not of this script's), with
    ``+changes`` when its tracked files differ from that revision."""
    import helisym

    where = os.path.dirname(os.path.dirname(os.path.abspath(helisym.__file__)))
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=where,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, cwd=where, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return rev + ("+changes" if dirty else "")


def answers(small: bool = False, speeds=(0.0, 60.0, 120.0)) -> dict:
    """Trim controls [deg], poles and the hover step response of this tree's model (see module)."""
    import helisym
    from helisym import FlightCondition
    from helisym.analysis.inputs import step

    model = helisym.build_model(**(SMALL if small else {}))
    out = {"model": {"n_states": model.n_states, "small": small}, "revision": _revision(), "trims": {}}
    hover = None
    for kn in speeds:
        tr = helisym.trim(model, FlightCondition.from_knots(float(kn)), solver="newton")
        ev = np.asarray(helisym.linearize(model, tr).poles().eigenvalues)
        out["trims"][f"{float(kn):g}"] = {"controls_deg": {k: math.degrees(v) for k, v in tr.controls.items()},
                                          "poles": [[float(z.real), float(z.imag)] for z in ev]}
        if float(kn) == 0.0:
            hover = tr
    if hover is None:
        hover = helisym.trim(model, FlightCondition.from_knots(0.0), solver="newton")
    resp = helisym.simulate(model, hover, step("delta_lat", 1.0, 0.5, ramp=0.1, units="in"), 2.0, progress=False)
    out["response"] = {name: np.asarray(resp.state(name, unit), float).tolist() for name, unit in RESPONSE_OUTPUTS}
    return out


def match_poles(a, b) -> np.ndarray:
    """Permutation ``j`` such that ``b[j[i]]`` is ``a[i]``'s partner: the one-to-one matching of least
    total relative distance (``scipy.optimize.linear_sum_assignment``)."""
    from scipy.optimize import linear_sum_assignment

    a, b = np.asarray(a, complex), np.asarray(b, complex)
    cost = np.abs(a[:, None] - b[None, :]) / np.maximum(np.abs(a)[:, None], POLE_FLOOR)
    rows, cols = linear_sum_assignment(cost)
    perm = np.empty(a.size, int)
    perm[rows] = cols
    return perm


def compare(base: dict, now: dict) -> dict:
    """Largest differences of ``now`` from ``base``: per trim the controls (absolute [deg] and
    relative) and the poles (relative, :data:`POLE_FLOOR`), and the response (relative)."""
    if base["model"] != now["model"]:
        raise ValueError(f"the baseline is of another model ({base['model']}; this run: {now['model']})")
    missing = sorted(set(base["trims"]) - set(now["trims"]))
    if missing:
        raise ValueError(f"the baseline has trims at {missing} kn that this run has not (--speeds)")
    res = {"controls": [], "poles": [], "response": []}
    for kn, tb in base["trims"].items():
        tn = now["trims"][kn]
        for k, vb in tb["controls_deg"].items():
            vn = tn["controls_deg"][k]
            res["controls"].append((abs(vn - vb), abs(vn - vb) / max(abs(vb), 1e-300), f"{kn} kn {k}"))
        pb = np.array([complex(*z) for z in tb["poles"]])
        pn = np.array([complex(*z) for z in tn["poles"]])
        if pb.size != pn.size:
            raise ValueError(f"{kn} kn: {pn.size} poles against the baseline's {pb.size}")
        perm = match_poles(pb, pn)
        rel = np.abs(pn[perm] - pb) / np.maximum(np.abs(pb), POLE_FLOOR)
        i = int(np.argmax(rel))
        res["poles"].append((float(rel[i]), f"{kn} kn, pole {pb[i]:.5g}"))
    for name, vb in base["response"].items():
        vb, vn = np.asarray(vb), np.asarray(now["response"][name])
        if vb.shape != vn.shape:
            raise ValueError(f"response {name}: {vn.size} samples against the baseline's {vb.size}")
        d = np.abs(vn - vb)
        res["response"].append((float(d.max() / max(np.abs(vb).max(), 1e-300)), float(d.max()), name))
    return res


def verdict(res: dict, tolerance: str) -> tuple[list[str], bool]:
    """The report's lines (each largest difference, marked against the class's tolerance) and whether one is beyond it."""
    tol = TOLERANCES[tolerance]
    lines, failed = [], False
    c = max(res["controls"], key=lambda x: x[0])
    cr = max(res["controls"], key=lambda x: x[1])
    p = max(res["poles"])
    r = max(res["response"])
    checks = [("controls", c[0], tol.get("controls_deg"), f"{c[0]:.2e} deg ({c[2]})"),
              ("controls, relative", cr[1], tol.get("controls_rel"), f"{cr[1]:.2e} ({cr[2]})"),
              ("poles, relative", p[0], tol.get("poles_rel"), f"{p[0]:.2e} ({p[1]})"),
              ("response, relative", r[0], tol.get("response_rel"), f"{r[0]:.2e} ({r[2]}: {r[1]:.2e})")]
    for label, value, limit, text in checks:
        mark = "" if limit is None else ("  ok" if value <= limit else f"  BEYOND {limit:g}")
        failed = failed or (limit is not None and value > limit)
        lines.append(f"   {label:20s} {text}{mark}")
    return lines, failed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", metavar="DIR", help="write this tree's answers to DIR/answers.json")
    ap.add_argument("--baseline", metavar="DIR", help="compare this tree's answers with DIR/answers.json")
    ap.add_argument("--tolerance", choices=tuple(TOLERANCES), default="exact",
                    help="the class of the change (default exact: 1e-9 relative)")
    ap.add_argument("--small", action="store_true", help="the 42-state quasi-steady model (tests)")
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.0, 60.0, 120.0], help="trim speeds [kn]")
    args = ap.parse_args(argv)
    if bool(args.save) == bool(args.baseline):
        print("core_answers: give one of --save DIR or --baseline DIR", file=sys.stderr)
        return 2
    if args.baseline:
        path = os.path.join(args.baseline, "answers.json")
        try:
            with open(path) as fh:
                base = json.load(fh)
        except (OSError, ValueError) as exc:
            print(f"core_answers: cannot read the baseline {path}: {exc}", file=sys.stderr)
            return 2
    now = answers(args.small, tuple(args.speeds))
    if args.save:
        os.makedirs(args.save, exist_ok=True)
        path = os.path.join(args.save, "answers.json")
        tmp = path + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(now, fh)
        os.replace(tmp, path)
        print(f"saved the answers of {now['revision']} ({now['model']['n_states']} states) to {path}")
        return 0
    try:
        res = compare(base, now)
    except ValueError as exc:
        print(f"core_answers: {exc}", file=sys.stderr)
        return 2
    lines, failed = verdict(res, args.tolerance)
    print(f"answers of {now['revision']} against {base['revision']} ({now['model']['n_states']} states, "
          f"trims at {', '.join(base['trims'])} kn; tolerance class {args.tolerance}):")
    print("\n".join(lines))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
