"""docs/findings.md quotes the study's linear and response numbers only through docs/gen_findings.py:
its generated sections equal the rendering of the committed snapshot of a study run
(docs/data/study_summary.json), which carries its provenance."""
from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _gen():
    spec = importlib.util.spec_from_file_location("gen_findings", ROOT / "docs" / "gen_findings.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_snapshot_has_provenance_and_both_steps():
    gen = _gen()
    snap = gen.load()
    assert snap["provenance"]["note"]
    assert set(snap["linear"]["conditions"]) == {"hover", "120kn"}
    assert {"hover_step", "doublet_120kn", "disk_trim", "fig11", "fig12", "fig14"} <= set(snap["response"])


def test_page_equals_the_regeneration():
    gen = _gen()
    page = (ROOT / "docs" / "findings.md").read_text()
    assert page == gen.render(page, gen.load()), "docs/findings.md numbers are stale: run docs/gen_findings.py"


def test_a_changed_number_is_seen():
    gen = _gen()
    snap = gen.load()
    page = (ROOT / "docs" / "findings.md").read_text()
    snap["response"]["hover_step"]["peaks"]["unsteady"]["p"] += 1.0
    assert gen.render(page, snap) != page


def test_trim_page_equals_the_regeneration():
    """docs/trim.md sections 5 and 9 (the sweep's tables, the comparison with the seed paper's
    statements) are the rendering of the same snapshot's trim sweep."""
    gen = _gen()
    page = (ROOT / "docs" / "trim.md").read_text()
    assert gen.TRIM[0] in page and gen.PAPER[0] in page
    assert page == gen.render_trim_page(page, gen.load()), "docs/trim.md numbers are stale: run docs/gen_findings.py"


def test_trim_snapshot_has_both_sweeps_and_a_change_is_seen():
    gen = _gen()
    snap = gen.load()
    speeds = {a: sorted(r["airspeed_kn"] for r in snap["trim_sweep"] if r["aero"] == a)
              for a in ("quasi_steady", "unsteady")}
    assert speeds["quasi_steady"] == speeds["unsteady"] and set(gen.TRIM_TABLE_SPEEDS) <= set(speeds["unsteady"])
    page = (ROOT / "docs" / "trim.md").read_text()
    hover = next(r for r in snap["trim_sweep"] if r["aero"] == "unsteady" and r["airspeed_kn"] == 0.0)
    hover["theta_1c"] += 0.01
    assert gen.render_trim_page(page, snap) != page
