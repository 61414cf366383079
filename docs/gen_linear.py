"""Write the model numbers of docs/linear.md from a run of the public API.

Usage::

    .venv/bin/python docs/gen_linear.py --run --note "<why, on what>"   # compute (about 1 min), snapshot, render
    .venv/bin/python docs/gen_linear.py                                 # re-render docs/linear.md from the snapshot

``--run`` builds the paper's full models (``helisym.model.assembly.build_model(aero=...)``, default
configuration: 218-state unsteady, 58-state quasi-steady), trims them at hover and 120 kn
(``helisym.trim(model, FlightCondition.from_knots(kn))``, defaults) and computes

- the azimuth-average convergence: ``linearize(model, trim, n_psi=N)`` for N in :data:`N_PSI`; the
  rigid-body poles (``PoleResult.dominant_group == "rigid_body"``, the study's identification,
  ``helisym/study/linear.py``) of the finest grid, each paired (Hungarian, ``|s - s_ref|``) with a
  pole of every coarser grid; the largest change of a rigid-body pole and of any pole with
  ``Re s > -60 1/s`` (the study's half-grid measure) against the finest grid;
- Eq. 24 per azimuth against average-then-condense: the median share of the quasi-steady ->
  unsteady rotor-pole shift kept by ``PeriodicLinearModel.reduced_order()`` and by
  ``condense(<averaged Leishman-Nguyen model>, "unsteady_aero", frame="rotating")``, with the study's
  pairing (:func:`helisym.study.linear.match_modes`) and its rule (modes whose shift exceeds
  ``1e-3 max(|s_QS|, 1)``);
- the fastest pole of the full unsteady model in hover (default grid).

It writes ``docs/data/linear_model_numbers.json`` with a provenance note (the ``--note``, the commit,
whether the model sources had uncommitted changes, the library versions) and renders the page's
sections between ``<!-- linear-<name>:begin -->`` / ``<!-- linear-<name>:end -->`` (:data:`SECTIONS`).
``tests/test_docs_linear.py`` checks that the page equals the rendering of the committed snapshot.
"""
from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
PAGE = DOCS / "linear.md"
SNAPSHOT = DOCS / "data" / "linear_model_numbers.json"
#: Azimuth grids of the convergence table; the last one is the reference.
N_PSI = (16, 32, 64, 128, 256)
CONDITIONS = {"hover": 0.0, "120kn": 120.0}
AEROS = ("quasi_steady", "unsteady")
#: Poles slower than this [1/s] enter the "any pole" change (the study's half-grid measure).
SLOW_CUT = -60.0
#: A pole this close to zero [1/s] is the heading integrator: left out of the table.
INTEGRATOR = 1e-6


# ----------------------------------------------------------------------------------------------
# The run
# ----------------------------------------------------------------------------------------------
def _pair(ref, other):
    """Indices into ``other`` of the poles paired with ``ref`` (Hungarian on ``|s - s_ref|``) and
    the largest distance of a pair [1/s]."""
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    cost = np.abs(np.asarray(ref)[:, None] - np.asarray(other)[None, :])
    r, c = linear_sum_assignment(cost)
    order = np.argsort(r)
    return c[order], float(cost[r, c].max()) if r.size else 0.0


def convergence(model, trim) -> dict:
    """Rigid-body poles and largest pole changes on the grids of :data:`N_PSI`."""
    import numpy as np

    from helisym.model.linearize import linearize

    eig = {n: linearize(model, trim, n_psi=n).poles() for n in N_PSI}
    ref = eig[N_PSI[-1]]
    rb = np.array([s for s, g in zip(ref.eigenvalues, ref.dominant_group) if g == "rigid_body"])
    slow = ref.eigenvalues[ref.eigenvalues.real > SLOW_CUT]
    shown = np.array([s.imag >= 0 and abs(s) > INTEGRATOR for s in rb])
    out = {"n_states": int(ref.eigenvalues.size), "rigid_body_poles": {}, "rigid_body_change_1_s": {},
           "slow_change_1_s": {}}
    for n, p in eig.items():
        idx, d_rb = _pair(rb, p.eigenvalues)
        out["rigid_body_poles"][str(n)] = [[float(s.real), float(s.imag)] for s in p.eigenvalues[idx][shown]]
        out["rigid_body_change_1_s"][str(n)] = d_rb
        out["slow_change_1_s"][str(n)] = _pair(slow, p.eigenvalues)[1]
    order = np.argsort(-rb[shown].real)   # the table's rows: the finest grid's poles, least stable first
    out["rigid_body_poles"] = {n: [poles[i] for i in order] for n, poles in out["rigid_body_poles"].items()}
    return out


def _median_shift_kept(pq, pu, pk) -> float:
    """The study's measure: median over the rotor modes of ``|s_k - s_QS| / |s_US - s_QS|``."""
    import numpy as np

    from helisym.study.linear import match_modes

    m_us, m_k = dict(match_modes(pq, pu)), dict(match_modes(pq, pk))
    kept = []
    for i, j in m_us.items():
        shift = abs(pu.eigenvalues[j] - pq.eigenvalues[i])
        if i in m_k and shift > 1e-3 * max(abs(pq.eigenvalues[i]), 1.0):
            kept.append(abs(pk.eigenvalues[m_k[i]] - pq.eigenvalues[i]) / shift)
    return float(np.median(kept))


def eq24_against_average_then_condense(models: dict, trims: dict) -> dict:
    """Median shift kept by Eq. 24 per azimuth and by average-then-condense, at one condition."""
    from helisym.model.linear import condense
    from helisym.model.linearize import linearize, periodic_linearization

    plm = periodic_linearization(models["unsteady"], trims["unsteady"])
    pq = linearize(models["quasi_steady"], trims["quasi_steady"]).poles()
    pu = plm.averaged().poles()
    eq24 = plm.reduced_order().poles()
    avg = condense(plm.with_unsteady_coordinates("leishman_nguyen").averaged(), "unsteady_aero",
                   frame="rotating").poles()
    return {"eq24_per_azimuth": _median_shift_kept(pq, pu, eq24),
            "average_then_condense": _median_shift_kept(pq, pu, avg)}


def _git(*args) -> str:
    try:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _provenance(note: str) -> dict:
    import casadi
    import numpy
    import scipy

    import helisym

    return {"note": note, "commit": _git("rev-parse", "--short", "HEAD"),
            "uncommitted_model_sources": _git("status", "--porcelain", "--", "model", "trim", "analysis",
                                              "helisym").splitlines(),
            "date": datetime.date.today().isoformat(), "command": "docs/gen_linear.py --run",
            "versions": {"helisym": helisym.__version__, "casadi": casadi.__version__,
                         "numpy": numpy.__version__, "scipy": scipy.__version__}}


def run(note: str) -> dict:
    """The snapshot: every number of the page's generated sections."""
    import numpy as np

    import helisym
    from helisym.model.assembly import build_model
    from helisym.model.linearize import linearize

    prov = _provenance(note)
    models = {a: build_model(aero=a) for a in AEROS}
    snap = {"provenance": prov, "n_psi": list(N_PSI), "slow_cut_1_s": SLOW_CUT, "conditions": {}}
    for tag, kn in CONDITIONS.items():
        trims = {a: helisym.trim(models[a], helisym.trim.FlightCondition.from_knots(kn)) for a in AEROS}
        cond = {a: convergence(models[a], trims[a]) for a in AEROS}
        cond["shift_kept"] = eq24_against_average_then_condense(models, trims)
        cond["fastest_pole_unsteady_1_s"] = float(np.linalg.eigvals(
            linearize(models["unsteady"], trims["unsteady"]).A).real.min())
        snap["conditions"][tag] = cond
    after = _provenance(note)["uncommitted_model_sources"]
    if after != prov["uncommitted_model_sources"]:
        prov["uncommitted_model_sources_at_end"] = after
    return snap


# ----------------------------------------------------------------------------------------------
# Rendering
# ----------------------------------------------------------------------------------------------
def _pole(re_im) -> str:
    re, im = re_im
    return f"{re:+.4f}" if abs(im) < 1e-9 else f"{re:+.4f} +- {abs(im):.4f}i"


def _e(v: float) -> str:
    """``6.4e-3`` style (no exponent padding); an exact zero as ``0``."""
    if v == 0.0:
        return "0"
    mant, exp = f"{v:.1e}".split("e")
    return f"{mant}e{int(exp)}"


def render_npsi(snap: dict) -> str:
    """The convergence table of "The helicopter's linear models", Average."""
    ns = [str(n) for n in snap["n_psi"]]
    fwd, hov = snap["conditions"]["120kn"], snap["conditions"]["hover"]
    us, qs = fwd["unsteady"], fwd["quasi_steady"]
    prov = snap["provenance"]
    dirty = ", model sources modified" if prov["uncommitted_model_sources"] else ""
    out = [f"Measured by `docs/gen_linear.py --run` ({prov['note']}; commit {prov['commit']}{dirty}, {prov['date']}): the "
           f"rigid-body poles of the {us['n_states']}-state unsteady model at 120 kn (heading integrator left out), "
           f"and the largest change of a pole against {ns[-1]} points, rigid-body or \"slow\" (every pole with "
           f"`Re s > {snap['slow_cut_1_s']:g} 1/s`), of both models ({qs['n_states']} states quasi-steady) at "
           f"120 kn and in hover:", "",
           "| n_psi | " + " | ".join(ns) + " |", "|---|" + "---|" * len(ns)]
    for k, s in enumerate(us["rigid_body_poles"][ns[-1]]):
        label = "real mode" if abs(s[1]) < 1e-9 else "oscillatory pair"
        out.append(f"| {label} [1/s] | " + " | ".join(_pole(us["rigid_body_poles"][n][k]) for n in ns) + " |")
    rows = (("unsteady, 120 kn, rigid body", us, "rigid_body_change_1_s"),
            ("unsteady, 120 kn, slow", us, "slow_change_1_s"),
            ("quasi-steady, 120 kn, rigid body", qs, "rigid_body_change_1_s"),
            ("quasi-steady, 120 kn, slow", qs, "slow_change_1_s"),
            ("unsteady, hover, rigid body", hov["unsteady"], "rigid_body_change_1_s"),
            ("quasi-steady, hover, rigid body", hov["quasi_steady"], "rigid_body_change_1_s"))
    for label, c, key in rows:
        out.append(f"| change [1/s]: {label} | " + " | ".join(_e(c[key][n]) for n in ns) + " |")
    return "\n".join(out) + "\n"


def render_eq24(snap: dict) -> str:
    """Inline: Eq. 24 per azimuth against average-then-condense at 120 kn (condensation section)."""
    k, h = snap["conditions"]["120kn"]["shift_kept"], snap["conditions"]["hover"]["shift_kept"]
    return (f"on the full models it keeps a median {k['eq24_per_azimuth']:.0%} of the pole shift at 120 kn "
            f"against {k['average_then_condense']:.0%} for average-then-condense, {h['eq24_per_azimuth']:.0%} and "
            f"{h['average_then_condense']:.0%} in hover; `docs/gen_linear.py`").replace("%", " %")


def render_fastest(snap: dict) -> str:
    """Inline: the fastest pole of the full unsteady model in hover (verification table)."""
    return f"fastest {snap['conditions']['hover']['fastest_pole_unsteady_1_s']:.0f} 1/s on the full model"


#: name -> (renderer, block): a block section sits on lines of its own, an inline one inside a line.
SECTIONS = {"npsi": (render_npsi, True), "eq24": (render_eq24, False), "fastest": (render_fastest, False)}


def render(page: str, snap: dict) -> str:
    """``page`` with its generated sections replaced from ``snap``."""
    for name, (fn, block) in SECTIONS.items():
        begin, end = f"<!-- linear-{name}:begin -->", f"<!-- linear-{name}:end -->"
        if page.count(begin) != 1 or page.count(end) != 1:
            raise ValueError(f"docs/linear.md needs the markers {begin} ... {end} once each")
        a, b = page.index(begin) + len(begin), page.index(end)
        if block:
            indent = page[page.rindex("\n", 0, b) + 1:b]
            text = "".join(indent + line if line.strip() else line for line in fn(snap).splitlines(keepends=True))
            page = page[:a] + "\n" + text + indent + page[b:]
        else:
            page = page[:a] + fn(snap) + page[b:]
    return page


def load() -> dict:
    return json.loads(SNAPSHOT.read_text())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="store_true", help="compute the numbers (about a minute) and write the snapshot")
    ap.add_argument("--note", default="", help="provenance of the run (why, on what)")
    args = ap.parse_args(argv)
    if args.run:
        if not args.note:
            print("gen_linear: --run needs --note (why, on what)", file=sys.stderr)
            return 2
        SNAPSHOT.write_text(json.dumps(run(args.note), indent=1, sort_keys=True) + "\n")
    PAGE.write_text(render(PAGE.read_text(), load()))
    print(f"wrote {PAGE} from {SNAPSHOT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
