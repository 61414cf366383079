"""Write the numbers of docs/findings.md from a study run.

Usage::

    .venv/bin/python docs/gen_findings.py --snapshot results --note "make study at <commit>"
    .venv/bin/python docs/gen_findings.py          # re-render docs/findings.md from the snapshot

``--snapshot DIR`` copies the summaries of a ``helisym study`` output folder (``linear_summary.json``,
``response.json``) into ``docs/data/study_summary.json`` with a provenance note, then renders. The
page's sections between ``<!-- findings-linear:begin -->`` / ``end`` and ``<!-- findings-response:begin
-->`` / ``end`` are generated from that snapshot: the poles, damping changes, reduced orders,
unsteady-aerodynamic poles, roll-rate responses and Floquet exponents of the linear analysis, and
the responses' numbers with the seed paper's statements next to them
(:func:`helisym.study.response._against_the_paper`, the study report's own verdicts).
The trim sweep of the study (``trim_sweep.csv``: controls, attitudes and sideslip against airspeed,
both airfoil models) goes into the same snapshot and renders the tables of docs/trim.md section 5
between ``<!-- trim-sweep:begin -->`` / ``end``, with the unsteady-minus-quasi-steady ranges.
``tests/test_docs_findings.py`` checks that both pages equal the rendering of the committed snapshot.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
PAGE = DOCS / "findings.md"
TRIM_PAGE = DOCS / "trim.md"
SNAPSHOT = DOCS / "data" / "study_summary.json"
LINEAR = ("<!-- findings-linear:begin -->", "<!-- findings-linear:end -->")
RESPONSE = ("<!-- findings-response:begin -->", "<!-- findings-response:end -->")
TRIM = ("<!-- trim-sweep:begin -->", "<!-- trim-sweep:end -->")
PAPER = ("<!-- trim-paper:begin -->", "<!-- trim-paper:end -->")
#: a change below this [deg] is "negligible" in the comparison with the seed paper's statements
NEGLIGIBLE_DEG = 0.5
#: a change below this [deg] is not visible on a trim plot (the seed paper's Fig. 1)
VISIBLE_DEG = 0.05
#: the trim sweep's columns kept in the snapshot [deg], and the airspeeds of the page's tables [kn]
TRIM_COLUMNS = ("theta_0", "theta_1s", "theta_1c", "theta_t", "phi", "theta", "beta_F")
TRIM_TABLE_SPEEDS = (0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 160.0)
SETS = {"quasi_steady": "quasi-steady", "unsteady": "unsteady", "reduced_order": "Eq. 24 (reduced order)",
        "condensed_deficit": "deficit condensation", "condensed_ln_multiblade": "LN states condensed in MBC"}
TITLES = {"hover": "hover", "120kn": "120 kn"}


def snapshot(results: Path, note: str) -> dict:
    """The study summaries of ``results`` with a provenance note."""
    lin = json.loads((results / "linear_summary.json").read_text())
    resp = json.loads((results / "response.json").read_text())
    lin.pop("timings_s", None)
    resp.pop("wall_time_s", None)
    return {"provenance": {"note": note, "source": str(results)}, "linear": lin, "response": resp,
            "trim_sweep": _trim_rows(results / "trim_sweep.csv")}


def _trim_rows(path: Path) -> list:
    """The sweep's rows: aero, airspeed [kn], converged, lateral mode and :data:`TRIM_COLUMNS` [deg]."""
    rows = []
    with path.open(newline="") as fh:
        for r in csv.DictReader(fh):
            ok = r["converged"] == "True"
            rows.append({"aero": r["aero"], "airspeed_kn": float(r["airspeed_kn"]), "converged": ok,
                         "lateral_mode": r["lateral_mode"],
                         **{c: float(r[f"{c}_deg"]) if ok else None for c in TRIM_COLUMNS}})
    return rows


def _f(v, fmt="{:+.3f}"):
    return "n/a" if v is None else fmt.format(v)


def render_linear(snap: dict) -> str:
    """The generated part of "Linear analysis"."""
    lin = snap["linear"]
    tags = [t for t in TITLES if t in lin["conditions"]]
    out = [f"Numbers of the study run ({snap['provenance']['note']}; `linear_summary.json`):", ""]
    out += ["| | " + " | ".join(TITLES[t] for t in tags) + " |", "|---|" + "---|" * len(tags)]

    def row(label, fn):
        out.append(f"| {label} | " + " | ".join(fn(lin["conditions"][t]) for t in tags) + " |")

    row("states: quasi-steady / unsteady / Eq. 24", lambda c: " / ".join(
        str(c["n_states"][k]) for k in ("quasi_steady", "unsteady", "reduced_order")))
    row("largest real part [1/s]: QS / US / Eq. 24", lambda c: " / ".join(
        f"{c['max_real_part'][k]:+.3f}" for k in ("quasi_steady", "unsteady", "reduced_order")))
    row("largest real part of a rotor mode [1/s]: QS / US", lambda c: " / ".join(
        f"{max(r[k][0] for r in c['rotor_modes']):+.2f}" for k in ("quasi_steady", "unsteady")))
    row("torsion modes' real parts [1/s]: QS / US", lambda c: " / ".join(
        "..".join(f"{v:.1f}" for v in (min(vals), max(vals)))
        for vals in ([r[k][0] for r in c["rotor_modes"] if r["family"] == "torsion"] for k in ("quasi_steady",
                                                                                               "unsteady"))))
    row("rotor modes less damped with unsteady aerodynamics", lambda c: (
        f"{c['rotor_modes_less_damped_unsteady']} of "
        f"{c['rotor_modes_less_damped_unsteady'] + c['rotor_modes_more_damped_unsteady']} ("
        + ", ".join(f"{f} {a} of {a + b}" for f, (a, b) in c["rotor_modes_less_more_damped_by_family"].items()) + ")"))
    row("median change of zeta, US - QS", lambda c: _f(c["median_delta_zeta_unsteady_minus_qs"]))
    row("US less damped than its Eq. 24 limit", lambda c: (
        f"{c['unsteady_vs_reduced_order']['less_damped_than_reduced_order']} of "
        f"{c['unsteady_vs_reduced_order']['rotor_modes']} ("
        + ", ".join(f"{f} {a} of {b}" for f, (a, b) in c["unsteady_vs_reduced_order"]["by_family"].items()) + ")"))
    for k in ("reduced_order", "condensed_deficit", "condensed_ln_multiblade"):
        row(f"pole shift kept, median: {SETS[k]}", lambda c, k=k: _f(c["median_shift_retained"][k], "{:.0%}"))
    row("max abs(zeta - zeta_QS), Eq. 24", lambda c: _f(c["max_abs_delta_zeta_minus_qs"]["reduced_order"], "{:.3f}"))
    row("unsteady-aero poles (upper half plane / on the real axis)", lambda c: (
        f"{c['unsteady_aero_poles']['count_upper_half']} / {c['unsteady_aero_poles']['on_real_axis']}"
        if "unsteady_aero_poles" in c else "n/a"))
    row("their moduli [rad/s], smallest damping", lambda c: (
        f"{c['unsteady_aero_poles']['min_natural_frequency_rad_s']:.0f}-"
        f"{c['unsteady_aero_poles']['max_natural_frequency_rad_s']:.0f}, "
        f"{c['unsteady_aero_poles']['min_damping']:.2f}" if "unsteady_aero_poles" in c else "n/a"))
    for word in ("lateral", "longitudinal"):
        row(f"p / {word} stick at 1 and 10 rad/s [dB]: QS / US / Eq. 24", lambda c, w=word: " / ".join(
            f"{c['frf'][w][k]['gain_db_at_1_rad_s']:.1f}, {c['frf'][w][k]['gain_db_at_10_rad_s']:.1f}"
            for k in ("quasi_steady", "unsteady", "reduced_order")))
    row("half-grid change of the poles [1/s]: QS / US", lambda c: " / ".join(
        f"{c['half_grid_max_pole_change_1_s'][k]:.2g}" for k in ("quasi_steady", "unsteady")))
    fl = lin["floquet"]
    out.append("| Floquet against averaged, max real-part difference [1/s]: QS / US | " + " | ".join(
        " / ".join(f"{fl[t][a]['max_abs_real_difference_1_s']:.3g}" for a in ("quasi_steady", "unsteady"))
        for t in tags) + " |")
    out.append("| unstable modes, Floquet / averaged: QS; US | " + " | ".join(
        "; ".join(f"{fl[t][a]['n_unstable_floquet']} / {fl[t][a]['n_unstable_averaged']}"
                  for a in ("quasi_steady", "unsteady")) for t in tags) + " |")
    return "\n".join(out) + "\n"


def render_response(snap: dict) -> str:
    """The generated part of "Responses": the numbers and the paper's statements next to them."""
    from helisym.study.response import _against_the_paper

    r = snap["response"]
    hs, db = r["hover_step"]["peaks"], r["doublet_120kn"]["peaks"]
    out = [f"Numbers of the study run ({snap['provenance']['note']}; `response.json`; durations "
           f"{r['durations_s']['hover_step']:g} s and {r['durations_s']['doublet_120kn']:g} s):", "",
           "| run | model | peak dp [deg/s] | peak dq [deg/s] | peak dphi [deg] | peak dtheta [deg] |",
           "|---|---|---|---|---|---|"]
    for name, pk in (("hover step", hs), ("120 kn doublet", db)):
        for a in ("quasi_steady", "unsteady"):
            p = pk[a]
            out.append(f"| {name} | {SETS[a]} | {p['p']:+.2f} | {p['q']:+.2f} | {p['phi']:+.2f} | {p['theta']:+.2f} |")
    out.append("")
    out += _against_the_paper(r)[:-2]
    return "\n".join(out) + "\n"


def render_trim(snap: dict) -> str:
    """The generated part of docs/trim.md section 5: the sweep's tables and the unsteady-minus-
    quasi-steady ranges."""
    rows = snap["trim_sweep"]
    by = {(r["aero"], r["airspeed_kn"]): r for r in rows}
    speeds = sorted({r["airspeed_kn"] for r in rows})
    out = []
    head = "| V [kn] | " + " | ".join(TRIM_COLUMNS) + " |"
    for aero, what in (("quasi_steady", "Paper configuration, quasi-steady** (5 modes: lag 1, flap 1, flap 2, "
                                        "torsion 1, lag 2; 32 stations; 58 states; 45 trim unknowns)"),
                       ("unsteady", "Paper configuration, unsteady** (218 states; 245 trim unknowns)")):
        mine = [r for r in rows if r["aero"] == aero]
        failed = [r["airspeed_kn"] for r in mine if not r["converged"]]
        conv = "all converged" if not failed else "not converged at " + ", ".join(f"{v:g}" for v in failed) + " kn"
        out += [f"**{what}; `trim_sweep`, Newton, {speeds[0]:g}-{speeds[-1]:g} kn every "
                f"{speeds[1] - speeds[0]:g} kn, {conv}; deg:", "", head, "|---" * (len(TRIM_COLUMNS) + 1) + "|"]
        for v in TRIM_TABLE_SPEEDS:
            r = by.get((aero, v))
            if r is None:
                continue
            cells = ["n/a" if r[c] is None else ("0" if c in ("phi", "beta_F") and r[c] == 0.0 else f"{r[c]:.2f}")
                     for c in TRIM_COLUMNS]
            out.append(f"| {v:g} | " + " | ".join(cells) + " |")
        out.append("")
    diff = {c: [(v, by[("unsteady", v)][c] - by[("quasi_steady", v)][c]) for v in speeds
                if ("unsteady", v) in by and ("quasi_steady", v) in by
                and None not in (by[("unsteady", v)][c], by[("quasi_steady", v)][c])] for c in TRIM_COLUMNS}

    def span(c, label):
        d = diff[c]
        lo, hi = min(d, key=lambda e: e[1]), max(d, key=lambda e: e[1])
        return f"{label} {lo[1]:+.2f} ({lo[0]:g} kn) to {hi[1]:+.2f} deg ({hi[0]:g} kn)"

    out.append(f"Unsteady minus quasi-steady over {speeds[0]:g}-{speeds[-1]:g} kn (every {speeds[1] - speeds[0]:g} kn): "
               + "; ".join(span(c, lab) for c, lab in (("theta_0", "collective"), ("theta_1s", "longitudinal cyclic"),
                                                       ("theta_1c", "lateral cyclic"), ("theta_t", "tail rotor"),
                                                       ("theta", "pitch attitude")))
               + f" (study run: {snap['provenance']['note']}).")
    return "\n".join(out) + "\n"


def _trim_by(snap: dict) -> tuple[dict, list]:
    rows = [r for r in snap["trim_sweep"] if r["converged"]]
    by = {(r["aero"], r["airspeed_kn"]): r for r in rows}
    speeds = sorted(v for (a, v) in by if a == "unsteady" and ("quasi_steady", v) in by)
    return by, speeds


def render_paper(snap: dict) -> str:
    """The generated comparison of docs/trim.md section 9: the seed paper's statements on the
    effect of unsteady aerodynamics on the trim against the sweep's unsteady-minus-quasi-steady
    differences, with the verdicts by the rules written next to them."""
    by, speeds = _trim_by(snap)

    def d(c, v):
        return by[("unsteady", v)][c] - by[("quasi_steady", v)][c]

    def big(c):
        return max(abs(d(c, v)) for v in speeds)

    def rng(c):
        vals = [d(c, v) for v in speeds]
        return f"{min(vals):+.2f} to {max(vals):+.2f} deg"

    col, cyc = max(big("theta_0"), big("theta_t")), max(big("theta_1s"), big("theta_1c"))
    hov, v120 = d("theta_1c", 0.0), d("theta_1c", 120.0)
    lat120 = by[("quasi_steady", 120.0)]["theta_1c"], by[("unsteady", 120.0)]["theta_1c"]
    out = [f"Sweep of the study run ({snap['provenance']['note']}), {speeds[0]:g}-{speeds[-1]:g} kn; "
           f"\"negligible\" means below {NEGLIGIBLE_DEG:g} deg:", "",
           "| seed paper (text) | this model, US - QS | agreement |", "|---|---|---|",
           f"| \"negligible change in the main and tail rotor collective pitch\" | theta_0 {rng('theta_0')}; "
           f"theta_t {rng('theta_t')} | {'yes' if col < NEGLIGIBLE_DEG else 'no'} (largest {col:.2f} deg) |",
           f"| \"a slightly larger difference for the cyclic pitch\" | theta_1s {rng('theta_1s')}; theta_1c "
           f"{rng('theta_1c')} | {'larger, yes' if cyc > col else 'no'} (largest {cyc:.2f} deg"
           f"{'; not slight' if cyc >= 2 * NEGLIGIBLE_DEG else ''}) |",
           f"| hover: unsteady aerodynamics tilt the disk to the left, \"compensated with a slightly lower value of "
           f"lateral cyclic\" | hover theta_1c {hov:+.3f} deg | "
           + ("yes" if hov < -VISIBLE_DEG else "no visible change" if abs(hov) <= VISIBLE_DEG else "no (higher)")
           + f" (visible: beyond {VISIBLE_DEG:g} deg) |",
           f"| 120 kn: the disk tilts to the right, which \"require[s] more lateral cyclic\" | 120 kn theta_1c "
           f"{lat120[0]:.2f} (QS) and {lat120[1]:.2f} deg (US): {v120:+.2f} deg (theta_1c > 0 is left cyclic, "
           "docs/conventions.md) | " + ("yes, more left cyclic" if v120 > 0 else
                                       "**no** if \"more\" means more of the (left) trim cyclic; open") + " |"]
    hover_qs, fast_qs = by[("quasi_steady", 0.0)], by[("quasi_steady", speeds[-1])]
    bucket = min((by[("quasi_steady", v)]["theta_0"], v) for v in speeds)
    out += ["", f"**Physical sanity** (quasi-steady): hover pitch attitude {hover_qs['theta']:+.1f} deg and roll "
            f"{hover_qs['phi']:+.1f} deg (left side down: the tail-rotor side force balanced by a left disk tilt, "
            f"section 5); pitch attitude {fast_qs['theta']:+.1f} deg at {speeds[-1]:g} kn; collective bucket "
            f"{bucket[0]:.1f} deg at {bucket[1]:g} kn rising to {fast_qs['theta_0']:.1f} deg at {speeds[-1]:g} kn; "
            f"longitudinal cyclic {fast_qs['theta_1s']:+.1f} deg at {speeds[-1]:g} kn "
            f"({by[('unsteady', speeds[-1])]['theta_1s']:+.1f} deg unsteady); tail-rotor pitch "
            f"{hover_qs['theta_t']:.1f} deg in hover, {min(by[('quasi_steady', v)]['theta_t'] for v in speeds):.1f} "
            "deg at least."]
    return "\n".join(out) + "\n"


def render(page: str, snap: dict, sections=None) -> str:
    """``page`` with its generated sections replaced from ``snap`` (default those of docs/findings.md)."""
    for (begin, end), fn in sections or ((LINEAR, render_linear), (RESPONSE, render_response)):
        if begin not in page or end not in page:
            raise ValueError(f"the page lacks the markers {begin} ... {end}")
        a, b = page.index(begin) + len(begin), page.index(end)
        page = page[:a] + "\n" + fn(snap) + page[b:]
    return page


def render_trim_page(page: str, snap: dict) -> str:
    """docs/trim.md with its generated trim-sweep section replaced from ``snap``."""
    return render(page, snap, ((TRIM, render_trim), (PAPER, render_paper)))


def load() -> dict:
    return json.loads(SNAPSHOT.read_text())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--snapshot", type=Path, help="a helisym study output folder to copy the summaries from")
    ap.add_argument("--note", default="", help="provenance of the snapshot (what run, which commit)")
    args = ap.parse_args(argv)
    if args.snapshot is not None:
        if not args.note:
            print("gen_findings: --snapshot needs --note (what run, which commit)", file=sys.stderr)
            return 2
        SNAPSHOT.write_text(json.dumps(snapshot(args.snapshot, args.note), indent=1, sort_keys=True) + "\n")
    PAGE.write_text(render(PAGE.read_text(), load()))
    TRIM_PAGE.write_text(render_trim_page(TRIM_PAGE.read_text(), load()))
    print(f"wrote {PAGE} and {TRIM_PAGE} from {SNAPSHOT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
