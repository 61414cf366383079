"""Quasi-steady airfoil tables: exact reproduction, C1 continuity, periodicity, table facts, slopes."""
from __future__ import annotations

import csv
import math

import casadi as ca
import numpy as np
import pytest

from helisym.model import airfoil as af
from helisym.model.aircraft import data_file, load_aircraft

DEG = math.pi / 180.0
SECTIONS = af.SECTIONS
MACHS = [0.0, 0.15, 0.3, 0.35, 0.5, 0.65, 0.7, 0.85, 0.95]


@pytest.fixture(scope="module")
def derivative_functions():
    """Per section: Function (alpha, mach) -> [dcl/dalpha, dcd/dalpha, dcm/dalpha, dcl/dM, dcd/dM]."""
    out = {}
    for sec in SECTIONS:
        a, m = ca.SX.sym("a"), ca.SX.sym("m")
        cl, cd, cm = af.build_section_function(sec)(a, m)
        jac = ca.jacobian(ca.vertcat(cl, cd, cm), ca.vertcat(a, m))
        out[sec] = ca.Function("d", [a, m], [ca.vertcat(jac[:, 0], jac[0:2, 1])])
    return out


def _derivs(fn, alpha, mach):
    alpha = np.asarray(alpha, dtype=float).ravel()
    mach = np.broadcast_to(np.asarray(mach, dtype=float), alpha.shape).ravel()
    return np.array(fn.map(alpha.size)(alpha[None, :], mach[None, :]))


@pytest.mark.parametrize("sec", SECTIONS)
def test_reproduces_every_table_point(sec):
    # A tensor-product Hermite (PCHIP) B-spline interpolates by construction; tolerance 1e-12
    # (round-off of the B-spline evaluation, ~4e-16 observed).
    t = af.load_tables(sec)
    a, m = np.meshgrid(t.alpha, t.mach, indexing="ij")
    cl, cd, _ = af.coefficients(sec, a, m)
    assert np.abs(cl - t.cl).max() < 1e-12
    assert np.abs(cd - t.cd).max() < 1e-12
    # Raw BT points (all Mach) and raw UT points outside +/-32 deg (all Mach) ...
    ab, mb = np.meshgrid(t.bt_alpha, t.mach, indexing="ij")
    cl, cd, _ = af.coefficients(sec, ab, mb)
    assert np.abs(cl - t.bt_cl).max() < 1e-12 and np.abs(cd - t.bt_cd).max() < 1e-12
    outside = np.abs(t.ut_alpha) > af.BT_LIMIT + 1e-9
    for mach in t.mach:
        cl, cd, _ = af.coefficients(sec, t.ut_alpha[outside], mach)
        assert np.abs(cl - t.ut_cl[outside]).max() < 1e-12
        assert np.abs(cd - t.ut_cd[outside]).max() < 1e-12
    # ... and, inside, the UT points at M <= 0.3, where UT equals the BT rows exactly.
    inside = ~outside
    for mach in (0.0, 0.1, 0.2, 0.3):
        cl, cd, _ = af.coefficients(sec, t.ut_alpha[inside], mach)
        assert np.abs(cl - t.ut_cl[inside]).max() < 1e-12
        assert np.abs(cd - t.ut_cd[inside]).max() < 1e-12


@pytest.mark.parametrize("sec", SECTIONS)
def test_bt_ut_seam_facts(sec):
    # UT equals the BT rows for M <= 0.3 at +/-32 deg; above, BT wins and the UT value is superseded.
    # The mismatch is the documented one (docs/airfoil.md, Table A1).
    mis = af.seam_mismatch(sec)
    t = af.load_tables(sec)
    low = t.mach <= 0.3 + 1e-12
    for key in mis:
        assert np.all(mis[key][low] == 0.0)
    assert np.abs(mis["cl_plus"]).max() == pytest.approx(0.0525, abs=1e-9)
    assert np.abs(mis["cl_minus"]).max() == pytest.approx(0.0215, abs=1e-9)
    assert np.abs(mis["cd_plus"]).max() == pytest.approx(0.0417, abs=1e-9)
    assert np.abs(mis["cd_minus"]).max() == pytest.approx(0.0425, abs=1e-9)


@pytest.mark.parametrize("sec", SECTIONS)
def test_slope_continuous_across_breakpoints_and_seams(sec, derivative_functions):
    """One-sided slopes 1e-9 rad either side of every node (incl. the BT/UT seams and +/-180 deg).

    A C1 interpolant changes slope there by at most |f''| * 2e-9 (< 1e-5 here); a linear table
    would jump by up to ~10 /rad. Bound: 1e-5 per rad (per unit Mach for the Mach slope).
    """
    fn = derivative_functions[sec]
    t = af.load_tables(sec)
    eps = 1e-9
    nodes = t.alpha[1:-1]
    worst = 0.0
    for mach in MACHS:
        left = _derivs(fn, nodes - eps, mach)
        right = _derivs(fn, nodes + eps, mach)
        worst = max(worst, np.abs(left[:3] - right[:3]).max())
        # periodic seam: slope just above -pi equals slope just below +pi
        ends = _derivs(fn, np.array([-math.pi + eps, math.pi - eps]), mach)
        worst = max(worst, np.abs(ends[:3, 0] - ends[:3, 1]).max())
    assert worst < 1e-5
    # Mach slope across the Mach nodes, at off-node angles
    alphas = np.radians(np.arange(-31.0, 32.0, 2.0))
    for mach in t.mach[1:-1]:
        lo = _derivs(fn, alphas, mach - eps)
        hi = _derivs(fn, alphas, mach + eps)
        assert np.abs(lo[3:] - hi[3:]).max() < 1e-5


@pytest.mark.parametrize("sec", SECTIONS)
def test_slope_has_no_jumps_dense_sampling(sec, derivative_functions):
    """dC_l/dalpha sampled every 0.005 deg over the full circle: neighbouring samples differ by
    less than 0.3 /rad (the largest curvature of the data times the step; observed
    0.10 SC1095, 0.20 SC1094R8); a kink of the tables
    (e.g. 1.25 -> 1.10 at the SC1095 stall) would show as a jump of ~ 8 /rad."""
    fn = derivative_functions[sec]
    alpha = np.radians(np.arange(-180.0, 180.0 + 1e-9, 0.005))
    for mach in (0.3, 0.55, 0.7):
        dcl = _derivs(fn, alpha, mach)[0]
        assert np.abs(np.diff(dcl)).max() < 0.3


@pytest.mark.parametrize("sec", SECTIONS)
def test_periodic(sec, derivative_functions):
    fn = derivative_functions[sec]
    for mach in MACHS:
        lo = np.array(af.coefficients(sec, -math.pi, mach))
        hi = np.array(af.coefficients(sec, math.pi, mach))
        assert np.abs(lo - hi).max() < 1e-12
        d = _derivs(fn, np.array([-math.pi, math.pi]), mach)
        assert np.abs(d[:, 0] - d[:, 1]).max() < 1e-9
        alpha = np.radians(np.linspace(-179.0, 179.0, 37))
        base = np.array(af.coefficients(sec, alpha, mach))
        assert np.abs(np.array(af.coefficients(sec, alpha + 2.0 * math.pi, mach)) - base).max() < 1e-12
        assert np.abs(np.array(af.coefficients(sec, alpha - 4.0 * math.pi, mach)) - base).max() < 1e-12


@pytest.mark.parametrize("sec", SECTIONS)
def test_table_symmetry_facts(sec):
    dense = np.radians(np.arange(-180.0, 180.01, 0.25))
    # C_l = 0 and C_d = 0.02 at +/-180 deg (all Mach).
    for mach in MACHS:
        cl, cd, _ = af.coefficients(sec, np.array([-math.pi, math.pi]), mach)
        assert np.abs(cl).max() < 1e-12 and np.abs(cd - 0.02).max() < 1e-12
    # The tables are identical for M <= 0.3, so is the interpolant (Hermite slopes vanish there).
    ref = np.array(af.coefficients(sec, dense, 0.0))
    for mach in (0.05, 0.1, 0.17, 0.3):
        assert np.abs(np.array(af.coefficients(sec, dense, mach)) - ref).max() < 1e-12
    # C_l is odd in alpha in stall and reverse flow at M <= 0.3: the UT data are odd for
    # 32 <= |alpha| <= 150 and 158 <= |alpha| <= 180 deg (not at 152-156 deg), and the BT edge at
    # +/-32 deg is odd up to M = 0.3. Checked one 2-deg interval inside each odd range.
    odd = np.radians(np.concatenate([np.arange(34.0, 148.01, 0.25), np.arange(160.0, 180.0, 0.25)]))
    for mach in (0.0, 0.3):
        cl_p, _, _ = af.coefficients(sec, odd, mach)
        cl_m, _, _ = af.coefficients(sec, -odd, mach)
        assert np.abs(cl_p + cl_m).max() < 1e-12
    # C_d(+/-30 deg) = 0.63 at every Mach (table fact).
    t = af.load_tables(sec)
    for mach in t.mach:
        _, cd, _ = af.coefficients(sec, np.radians([-30.0, 30.0]), mach)
        assert np.abs(cd - 0.63).max() < 1e-12


def test_sections_share_the_stall_and_reverse_flow_lift():
    # The two UT lift tables are identical for |alpha| >= 30 deg; the merged interpolants agree
    # from 36 deg on (their slopes at 34 deg still see the different BT edge).
    t0, t8 = af.load_tables("SC1095"), af.load_tables("SC1094R8")
    far = np.abs(t0.ut_alpha) >= math.radians(30.0) - 1e-9
    assert np.array_equal(t0.ut_cl[far], t8.ut_cl[far])
    alpha = np.radians(np.concatenate([np.arange(-180.0, -35.99, 0.5), np.arange(36.0, 180.01, 0.5)]))
    for mach in MACHS:
        assert np.abs(af.coefficients("SC1095", alpha, mach)[0]
                      - af.coefficients("SC1094R8", alpha, mach)[0]).max() < 1e-12


@pytest.mark.parametrize("sec", SECTIONS)
def test_shape_preserving(sec):
    # No drag below the table minimum, no lift beyond the table extremes, anywhere (also between
    # Mach rows): the B-spline coefficients lie inside the data range.
    t = af.load_tables(sec)
    alpha = np.radians(np.arange(-180.0, 180.01, 0.05))
    for mach in np.linspace(0.0, 1.0, 21):
        cl, cd, _ = af.coefficients(sec, alpha, mach)
        assert cd.min() >= t.cd.min() - 1e-12
        assert cl.max() <= t.cl.max() + 1e-12 and cl.min() >= t.cl.min() - 1e-12


@pytest.mark.parametrize("sec", SECTIONS)
def test_symbolic_jacobian_matches_central_differences(sec, derivative_functions):
    # Points at least 0.01 deg away from nodes, so the +/-h stencil does not straddle a node
    # (where f'' jumps). h = 1e-6; tolerance 1e-6 (1 + |J|); observed ~1e-9.
    rng = np.random.default_rng(7)
    alpha = rng.uniform(-math.pi, math.pi, 200)
    node = np.radians(2.0)
    alpha = alpha[np.abs(alpha / node - np.round(alpha / node)) * node > 1e-4]
    mach = rng.uniform(0.02, 0.93, alpha.size)
    mach = np.where(np.abs(mach * 10 - np.round(mach * 10)) < 1e-3, mach + 0.003, mach)
    d = _derivs(derivative_functions[sec], alpha, mach)
    h = 1e-6
    def coef(a, m):
        return np.array(af.coefficients(sec, a, m))

    fa = (coef(alpha + h, mach) - coef(alpha - h, mach)) / (2 * h)
    fm = (coef(alpha, mach + h) - coef(alpha, mach - h)) / (2 * h)
    assert np.all(np.abs(d[:3] - fa) <= 1e-6 * (1 + np.abs(d[:3])))
    assert np.all(np.abs(d[3:] - fm[:2]) <= 1e-6 * (1 + np.abs(d[3:])))


def _measured_sc1095():
    with open(data_file("sc1095_static_M03.csv"), newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")][1:]
    return np.array([[float(v) for v in r] for r in rows])


def test_lift_slope_and_zero_lift_vs_measured_sc1095():
    """SC1095 at M <= 0.3 (sc1095_static_M03.csv): least-squares C_N slope over -6..5 deg is
    6.36 /rad with zero lift at -1.03 deg. The GenHel R0 table gives 6.15 /rad (-3.3 %) and
    -0.27 deg; tolerances 5 % on the slope and 1 deg on the zero-lift angle (C_N vs C_l differ
    by O(alpha^2) here, < 0.5 %)."""
    data = _measured_sc1095()
    sel = (data[:, 0] >= -6.0) & (data[:, 0] <= 5.0)
    slope_meas, icpt = np.polyfit(np.radians(data[sel, 0]), data[sel, 1], 1)
    alpha0_meas = -icpt / slope_meas
    assert slope_meas == pytest.approx(6.36, abs=0.01)
    # slope of the interpolant itself at small angles (C_N = C_l cos a + C_d sin a)
    alpha = np.radians(np.linspace(-4.0, 4.0, 17))
    cl, cd, _ = af.coefficients("SC1095", alpha, 0.3)
    cn = cl * np.cos(alpha) + cd * np.sin(alpha)
    slope_tab, icpt_tab = np.polyfit(alpha, cn, 1)
    assert slope_tab == pytest.approx(slope_meas, rel=0.05)
    assert abs(-icpt_tab / slope_tab - alpha0_meas) < math.radians(1.0)
    assert af.lift_curve_slope("SC1095", 0.3) == pytest.approx(6.149, abs=1e-3)
    assert math.degrees(af.zero_lift_angle("SC1095", 0.3)) == pytest.approx(-0.273, abs=1e-3)


@pytest.mark.parametrize("sec", SECTIONS)
def test_table_lift_slope_follows_prandtl_glauert(sec):
    # A fact of the tables: slope(M) / slope(0) within 10 % of 1/beta up to M = 0.7 (max 8 % at 0.7).
    s0 = af.lift_curve_slope(sec, 0.0)
    for mach in (0.3, 0.4, 0.5, 0.6, 0.7):
        assert af.lift_curve_slope(sec, mach) / s0 == pytest.approx(1.0 / math.sqrt(1 - mach**2), rel=0.10)


@pytest.mark.parametrize("sec", SECTIONS)
def test_moment_model(sec):
    props = af.SECTION_PROPERTIES[sec]
    attached = np.linspace(-(props.stall_angle - props.half_width), props.stall_angle - props.half_width, 41)
    for mach in MACHS:
        _, _, cm = af.coefficients(sec, attached, mach)
        assert np.abs(cm - props.cm0).max() < 1e-12  # exactly C_m0 in attached flow
        _, _, cm180 = af.coefficients(sec, math.pi, mach)
        assert cm180 == pytest.approx(-props.cm0, abs=1e-12)  # camber moment reversed, C_N = 0
        cl90, cd90, cm90 = af.coefficients(sec, math.pi / 2, mach)
        assert cm90 == pytest.approx(-0.25 * cd90, abs=1e-12)  # x_cp = c/2, C_N = C_d(90 deg)


def test_moment_model_vs_measured_sc1095():
    """[E] model against the measured SC1095 C_m (M <= 0.3): within 0.01 in attached flow
    (-5..10 deg) and within 0.03 after stall (14-16 deg; the table stalls at 12 deg, the test
    airfoil at 13.3 deg, so 11.8-13.4 deg is not compared)."""
    data = _measured_sc1095()
    a, cm_meas = data[:, 2], data[:, 3]
    _, _, cm = af.coefficients("SC1095", np.radians(a), 0.3)
    att = (a > -6.0) & (a < 10.0)
    post = a > 13.9
    assert np.abs(cm[att] - cm_meas[att]).max() < 0.01
    assert np.abs(cm[post] - cm_meas[post]).max() < 0.03


def test_spanwise_blend_of_the_uh60a_segments():
    segs = load_aircraft().main_rotor.airfoil_sections
    r = np.linspace(0.0, 1.0, 2001)
    w = af.section_weights(segs, r)
    assert set(w) == {"SC1095", "SC1094R8"}
    assert np.abs(w["SC1095"] + w["SC1094R8"] - 1.0).max() < 1e-15
    in95 = ((r >= 0.13) & (r <= 0.47)) | (r >= 0.85) | (r <= 0.13)
    in94 = (r >= 0.50) & (r <= 0.82)
    assert np.all(w["SC1095"][in95] == 1.0) and np.all(w["SC1094R8"][in94] == 1.0)
    # C2 step across each gap: weight derivative continuous (zero) at the gap edges
    rs = ca.SX.sym("r")
    dw = ca.Function("dw", [rs], [ca.jacobian(af.section_weights(segs, rs)["SC1094R8"], rs)])
    for edge in (0.47, 0.50, 0.82, 0.85):
        assert abs(float(dw(edge - 1e-9))) < 1e-6 and abs(float(dw(edge + 1e-9))) < 1e-6
    assert float(dw(0.485)) == pytest.approx(1.875 / 0.03, rel=1e-9)  # quintic peak slope 15/8 / gap
    # The blended Function equals the section Function inside the segments
    alpha, mach = np.radians([-3.0, 5.0, 15.0, 170.0]), 0.55
    for rr, sec in ((0.3, "SC1095"), (0.66, "SC1094R8"), (0.95, "SC1095")):
        got = np.array(af.spanwise_coefficients(segs, rr, alpha, mach))
        assert np.abs(got - np.array(af.coefficients(sec, alpha, mach))).max() < 1e-15
    f = af.build_spanwise_function(segs)
    assert f is af.build_spanwise_function(segs)  # cached on the immutable segment tuple
    assert f.name_in() == ["alpha", "mach", "r_over_R"]


def test_functions_symbolic_cached_and_guarded():
    f = af.build_section_function("SC1095")
    assert f is af.build_section_function("SC1095") and f is af.build_section_function("R0")
    assert f.name_in() == ["alpha", "mach"] and f.name_out() == ["cl", "cd", "cm"]
    assert not f.has_free()
    for sym in (ca.SX.sym("a"), ca.MX.sym("a")):
        out = af.coefficients("SC1094R8", sym, 0.4)
        assert all(isinstance(o, type(sym)) for o in out)
    # vector symbol: mapped, shape kept
    v = ca.MX.sym("v", 3)
    assert af.coefficients("SC1095", v, 0.5)[0].shape == (3, 1)
    # a B-spline returns 0 outside its grid: the Mach argument is bounded smoothly instead
    cl_hi = af.coefficients("SC1095", math.radians(4.0), 1.3)[0]
    cl_1 = af.coefficients("SC1095", math.radians(4.0), 1.0)[0]
    assert cl_hi == pytest.approx(cl_1, abs=1e-12)
    assert af.coefficients("SC1095", math.radians(4.0), -0.2)[0] == pytest.approx(
        af.coefficients("SC1095", math.radians(4.0), 0.0)[0], abs=1e-12)
    with pytest.raises(ValueError, match="unknown airfoil section"):
        af.coefficients("NACA0012", 0.0, 0.3)


@pytest.mark.parametrize("sec", SECTIONS)
def test_mach_independent_limit_is_where_the_tables_stop_depending_on_mach(sec):
    """The limit found from the data is 36 deg on both GenHel sections (UT rows from 34 deg, one
    more node for the PCHIP slopes), and it is tight: on the cell below it the interpolated tables
    still move with Mach by more than 1e-4, from it on by no more than round-off (1e-14)."""
    lim = af.mach_independent_limit(sec)
    assert lim == pytest.approx(36.0 * DEG, abs=1e-12)
    fn = af.build_section_function(sec)
    machs = np.linspace(0.0, 1.0, 21)

    def spread(alpha):
        v = np.array([[float(c) for c in fn(alpha, m)[:2]] for m in machs])
        return np.abs(v - v[0]).max()

    for side in (1.0, -1.0):
        assert spread(side * (lim - 1.0 * DEG)) > 1e-4
        for a in np.linspace(lim, math.pi, 37):
            assert spread(side * a) < 1e-14


@pytest.mark.parametrize("sec", SECTIONS)
def test_high_angle_function_has_the_tables_values_beyond_the_limit(sec):
    """``build_high_angle_function`` (one 1-D periodic call) equals the 2-D section function for
    ``|alpha| >= mach_independent_limit`` at any Mach, values and alpha-slopes: cl, cd, cm to 1e-14
    (round-off of the Mach basis summing to 1), slopes to 1e-12, over 2,000 random angles, Mach
    0-1.2 (beyond the tables' ceiling), angles wrapped by a turn; below the limit it differs."""
    rng = np.random.default_rng(11)
    lim = af.mach_independent_limit(sec)
    n = 2000
    alpha = rng.choice([-1.0, 1.0], n) * rng.uniform(lim, math.pi, n) + 2 * math.pi * rng.integers(-1, 2, n)
    mach = rng.uniform(0.0, 1.2, n)
    a, m = ca.SX.sym("a"), ca.SX.sym("m")
    two = ca.vertcat(*af.build_section_function(sec)(a, m))
    one = ca.vertcat(*af.build_high_angle_function(sec)(a))
    f = ca.Function("f", [a, m], [two, one, ca.jacobian(two, a), ca.jacobian(one, a)]).map(n)
    v2, v1, d2, d1 = (np.array(o) for o in f(alpha[None], mach[None]))
    assert np.max(np.abs(v2 - v1)) < 1e-14
    assert np.max(np.abs(d2 - d1)) < 1e-12 * max(1.0, np.max(np.abs(d2)))
    below = np.array(ca.vertcat(*af.build_high_angle_function(sec)(20 * DEG))).ravel()
    assert np.max(np.abs(below - np.array(af.coefficients(sec, 20 * DEG, 0.6)))) > 1e-3
    assert af.build_high_angle_function("R0" if sec == "SC1095" else "R8") is af.build_high_angle_function(sec)
