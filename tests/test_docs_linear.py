"""docs/linear.md quotes the full models' numbers (the azimuth-average convergence table, Eq. 24
against average-then-condense, the fastest hover pole) only through docs/gen_linear.py: its
generated sections equal the rendering of the committed snapshot of a run
(docs/data/linear_model_numbers.json), which carries its provenance. Reads the snapshot only."""
from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "linear.md"


def _gen():
    spec = importlib.util.spec_from_file_location("gen_linear", ROOT / "docs" / "gen_linear.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_snapshot_has_provenance_and_every_grid():
    gen = _gen()
    snap = gen.load()
    prov = snap["provenance"]
    assert prov["note"] and prov["commit"] and prov["date"] and prov["versions"]["casadi"]
    assert snap["n_psi"] == list(gen.N_PSI)
    assert set(snap["conditions"]) == set(gen.CONDITIONS)
    for cond in snap["conditions"].values():
        for aero in gen.AEROS:
            c = cond[aero]
            assert set(c["rigid_body_poles"]) == set(c["rigid_body_change_1_s"]) == {str(n) for n in gen.N_PSI}
            assert c["rigid_body_change_1_s"][str(gen.N_PSI[-1])] == 0.0   # the reference grid itself


def test_page_equals_the_regeneration():
    gen = _gen()
    page = PAGE.read_text()
    assert page == gen.render(page, gen.load()), "docs/linear.md numbers are stale: run docs/gen_linear.py"


def test_a_changed_number_is_seen():
    gen = _gen()
    page = PAGE.read_text()
    for change in (lambda s: s["conditions"]["120kn"]["unsteady"]["rigid_body_poles"]["16"][0].__setitem__(0, 9.0),
                   lambda s: s["conditions"]["120kn"]["shift_kept"].__setitem__("average_then_condense", 0.9),
                   lambda s: s["conditions"]["hover"].__setitem__("fastest_pole_unsteady_1_s", -1.0)):
        snap = gen.load()
        change(snap)
        assert gen.render(page, snap) != page


def test_the_old_hand_copied_table_is_gone():
    """The n_psi table sits between its markers only (a second, hand-kept copy would go stale)."""
    page = PAGE.read_text()
    a, b = page.index("<!-- linear-npsi:begin -->"), page.index("<!-- linear-npsi:end -->")
    assert page.count("| n_psi |") == 1 and a < page.index("| n_psi |") < b
