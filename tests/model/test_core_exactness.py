"""The model-core rearrangements of issue #13 compute the same values as the forms they replace.

- :meth:`ModalProjection.expand` (each product once, the foreshortening remainder's node terms
  shared between the blade's projections) equals the separate methods ``gq``, ``coords``,
  ``rates``, ``accelerations``, ``curvatures``, exactly;
- the point kernels are specialized to the per-point data that vanish at every point: the
  specialization follows the data (a blade whose mass-centre offset is not zero keeps it), and a
  specialized kernel equals the general one of the same data;
- :func:`block_diagonal` keeps the structural zeros of blocks that share a sparsity (the point
  inertia's 12 of 36), with the dense construction's values.
- the nodal foreshortening (:class:`ModalProjection`'s quadratic part from the remainder's node
  rule) equals the form with the matrices ``G`` to round-off, and an inexact rule is refused;
- the closed-form derivatives of the axial rows (``ModalProjection.rate_derivatives``, used by the
  blade Jacobian) equal AD of them;
- the remainder's node rule applied factored (a station's own element plus the whole elements'
  totals) equals the dense weights, exactly as factors and to round-off in every quantity;
- the station kinematics' rates in closed form (``alpha_u_dot``, its rate sensitivity ``g``, the
  pitch rate) equal their definitions by AD;
- the point kernel's section rates and virtual work in closed form (``C_dot``, ``C_ddot`` from the
  section's angular velocity, ``X6^T s`` by triple products) equal AD of the pose.
"""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from helisym.model.assembly import build_model
from helisym.model.blade_dynamics import ModalProjection, beam_points, block_diagonal, build_point_kernels
from helisym.model.rotor import aero_stations


@pytest.fixture(scope="module")
def parts():
    m = build_model(aero="quasi_steady", n_modes=4, n_elements=3, n_aero_stations=10)
    mr = m.aircraft.main_rotor
    pts = beam_points(m.modes, mr, n_gauss=4)
    st = aero_stations(mr, m.modes, 10, 3)
    shapes = np.stack([pts.W, pts.Wp, pts.Wpp, pts.V, pts.Vp, pts.Vpp, pts.F, pts.Fp])
    return m, pts, ModalProjection(shapes, pts.G, pts.remainder), ModalProjection(st.shapes, st.G, st.remainder)


def test_expand_equals_the_separate_methods(parts):
    _, _, pp, pa = parts
    rng = np.random.default_rng(5)
    q, qd, qdd = (ca.DM(0.05 * rng.normal(size=pp.m)) for _ in range(3))
    assert pp.same_nodes(pa) and pa.same_nodes(pp)
    nodes = pp.node_terms(q, qd)
    for proj, shared in ((pp, None), (pa, nodes)):
        ex = proj.expand(q, qd, qdd, shared)
        gq = proj.gq(q)
        ref = {"gq": gq, "xi": proj.coords(q, gq), "xi_dot": proj.rates(qd, gq),
               "xi_ddot": proj.accelerations(qd, qdd, gq, q), "kappa": proj.curvatures(q)}
        for k, v in ref.items():
            np.testing.assert_array_equal(np.array(ca.evalf(ex[k])), np.array(ca.evalf(v)), err_msg=k)


def _kernel_at(kern, data_col, rng):
    ins = {"xi": 0.02 * rng.normal(size=6), "xi_dot": 0.3 * rng.normal(size=6), "xi_ddot": np.r_[0.5, np.zeros(5)],
           "kappa": 0.01 * rng.normal(size=3), "theta": 0.2, "v0": [1.0, 200.0, 3.0], "w": [0.01, -0.02, 27.0],
           "a0": [0.5, -1.0, 9.0], "alpha": [0.1, 0.2, 0.0], "d": data_col}
    return [np.array(v) for v in kern.affine(**ins).values()]


def test_point_kernels_follow_the_data(parts):
    _, pts, _, _ = parts
    data = np.asarray(pts.packed(), float)
    i_eta = 2                                               # eta_cg: zero at every point of the UH-60A data
    assert not np.any(data[i_eta])
    plain = build_point_kernels(pts)
    offset = dataclasses.replace(pts, eta_cg=np.full_like(np.asarray(pts.eta_cg, float), 0.01))
    general = build_point_kernels(offset)
    col = data[:10, 3].copy()
    # the specialized kernel ignores the vanished datum ...
    bumped = col.copy()
    bumped[i_eta] = 0.01
    a = _kernel_at(plain, col, np.random.default_rng(1))
    b = _kernel_at(plain, bumped, np.random.default_rng(1))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    # ... which the general kernel of data that have it takes, and at a zero it equals the specialized one
    g0 = _kernel_at(general, col, np.random.default_rng(1))
    g1 = _kernel_at(general, bumped, np.random.default_rng(1))
    assert max(np.max(np.abs(x - y)) for x, y in zip(g0, g1)) > 1e-6
    for x, y in zip(a, g0):
        np.testing.assert_allclose(x, y, rtol=1e-14, atol=1e-12 * max(1.0, np.max(np.abs(y))))


def test_mach_characteristics_in_one_call_equal_the_three_tables():
    """The merged 3-output interpolant gives the values of the three 1-D Mach tables exactly
    (same knots and coefficients), symbolically and numerically, and its derivative to 1e-13."""
    from helisym.model import airfoil

    mach = np.linspace(0.0, 1.05, 23)
    ms = ca.SX.sym("M")
    for sec in airfoil.SECTIONS:
        sep = (airfoil.minimum_drag, airfoil.lift_curve_slope, airfoil.zero_lift_angle)
        one = ca.Function("one", [ms], [ca.vertcat(*airfoil.mach_characteristics(sec, ms))])
        three = ca.Function("three", [ms], [ca.vertcat(*[f(sec, ms) for f in sep])])
        np.testing.assert_array_equal(np.array(one.map(mach.size)(mach.reshape(1, -1))),
                                      np.array(three.map(mach.size)(mach.reshape(1, -1))))
        num = airfoil.mach_characteristics(sec, mach)
        for k, f in enumerate(sep):
            np.testing.assert_array_equal(num[k], f(sec, mach))
        j1, j3 = (ca.Function("j", [ms], [ca.jacobian(g(ms), ms)]) for g in (one, three))
        for m in (0.35, 0.62, 0.81):
            np.testing.assert_allclose(np.array(j1(m)), np.array(j3(m)), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("kind", [ca.SX, ca.MX])
def test_block_diagonal_keeps_the_blocks_zeros(kind):
    """``block_diagonal`` of blocks that share a sparsity (a mapped kernel's output) has that
    pattern on its diagonal, nothing more, and the values of the dense construction; blocks of
    different sparsities, or dense ones, are taken dense. Exact."""
    k, n, cols = 4, 3, 2
    block = ca.Sparsity.triplet(k, cols, [0, 2, 3, 1], [0, 0, 1, 1])
    sp = ca.horzcat(*[block] * n)
    x = kind.sym("x", sp)
    bd = block_diagonal(x, k, n, cols)
    assert bd.sparsity() == ca.diagcat(*[block] * n)
    vals = ca.DM(sp, np.arange(1.0, sp.nnz() + 1.0))
    got = np.array(ca.Function("f", [x], [ca.densify(bd)])(vals))
    full = np.array(ca.densify(vals))
    want = np.zeros((k * n, cols * n))
    for i in range(n):
        want[i * k:(i + 1) * k, i * cols:(i + 1) * cols] = full[:, i * cols:(i + 1) * cols]
    assert np.array_equal(got, want)
    mixed = ca.horzcat(block, ca.Sparsity.dense(k, cols), block)
    y = kind.sym("y", mixed)
    bm = block_diagonal(y, k, n, cols)
    assert bm.nnz() == n * k * cols
    vm = ca.DM(mixed, np.arange(1.0, mixed.nnz() + 1.0))
    got_m = np.array(ca.Function("g", [y], [ca.densify(bm)])(vm))
    full_m = np.array(ca.densify(vm))
    for i in range(n):
        assert np.array_equal(got_m[i * k:(i + 1) * k, i * cols:(i + 1) * cols], full_m[:, i * cols:(i + 1) * cols])
    assert np.count_nonzero(got_m) == np.count_nonzero(full_m)


def _forms(proj_args, q, qd, qdd):
    """(nodal, matrix-G) values of expand for the same projection data."""
    out = []
    for nodal in (True, False):
        proj = ModalProjection(*proj_args, nodal=nodal)
        ex = proj.expand(q, qd, qdd)
        out.append({k: np.array(ca.evalf(v)) for k, v in ex.items()})
    return out


@pytest.mark.parametrize("which", ["points", "stations"])
@pytest.mark.parametrize("size", [0.05, 2.0, 6.0])
def test_nodal_foreshortening_equals_the_matrix_form(parts, which, size):
    """The nodal form of the quadratic foreshortening (``G`` from the remainder's node rule, which
    integrates the quartic ``V'^T V' + W'^T W'`` exactly) gives the matrix form's ``D``, ``xi``,
    ``xi_dot``, ``xi_ddot`` to round-off: 1e-13 of each quantity's largest entry, with the largest node
    slope below 2 deg, between 18 and 60 deg, and beyond 60 deg (AXIAL_S_MAX)."""
    m, pts, _, _ = parts
    if which == "points":
        shapes = np.stack([pts.W, pts.Wp, pts.Wpp, pts.V, pts.Vp, pts.Vpp, pts.F, pts.Fp])
        args = (shapes, pts.G, pts.remainder)
    else:
        st = aero_stations(m.aircraft.main_rotor, m.modes, 10, 3)
        args = (st.shapes, st.G, st.remainder)
    rng = np.random.default_rng(11)
    q, qd, qdd = (ca.DM(size * rng.normal(size=m.modes.n_modes)) for _ in range(3))
    nodal, matrix = _forms(args, q, qd, qdd)
    s_max = float(np.max(np.array(ca.evalf(ModalProjection(*args).node_terms(q)["s"]))))
    assert {0.05: s_max < 1e-3, 2.0: 0.1 < s_max < 0.75, 6.0: s_max > 0.75}[size]   # the regime named
    for k in ("gq", "xi", "xi_dot", "xi_ddot", "kappa"):
        scale = max(np.max(np.abs(matrix[k])), 1e-300)
        assert np.max(np.abs(nodal[k] - matrix[k])) <= 1e-13 * scale, k
    assert ModalProjection(*args).nodal and not ModalProjection(*args, nodal=False).nodal


@pytest.mark.parametrize("which", [2, 3])
@pytest.mark.parametrize("size", [0.05, 2.0, 6.0])
def test_axial_rate_derivatives_equal_ad(parts, which, size):
    """``ModalProjection.rate_derivatives`` (the blade Jacobian's closed-form axial rows) equals AD
    of ``rates`` and ``accelerations``: ``d u_dot / d q`` and ``d u_ddot / d q`` (third derivatives
    of the exact foreshortening), and the identities ``d u_ddot / d q_dot = 2 d u_dot / d q``,
    ``d u / d q = -D^T``; ``load_hessian`` equals AD of ``-D l_u`` in ``q``; to 1e-13 of each
    matrix's largest entry, in the three regimes of the nodal test above (the beam points and the
    aerodynamic stations)."""
    proj = parts[which]
    rng = np.random.default_rng(12)
    m = proj.m
    q, qd, qdd = (ca.SX.sym(n, m) for n in ("q", "qd", "qdd"))
    nodes = proj.node_terms(q, qd)
    ex = proj.expand(q, qd, qdd, nodes)
    rd = proj.rate_derivatives(nodes, qdd)
    ud, udd, u = ex["xi_dot"][0, :], ex["xi_ddot"][0, :], ex["xi"][0, :]
    pairs = [(rd["ud_q"], ca.jacobian(ca.vec(ud), q).T), (rd["udd_q"], ca.jacobian(ca.vec(udd), q).T),
             (2.0 * rd["ud_q"], ca.jacobian(ca.vec(udd), qd).T), (-ex["gq"], ca.jacobian(ca.vec(u), q).T),
             (-ex["gq"], ca.jacobian(ca.vec(ud), qd).T), (-ex["gq"], ca.jacobian(ca.vec(udd), qdd).T)]
    lu = ca.SX.sym("lu", proj.n)            # axial loads held fixed: the modal loads' curvature term
    pairs.append((proj.load_hessian(nodes, lu), ca.jacobian(-ca.mtimes(ex["gq"], lu), q)))
    fn = ca.Function("pairs", [q, qd, qdd, lu], [v for p in pairs for v in p])
    vals = [np.array(ca.densify(v)) for v in fn(size * rng.normal(size=m), rng.normal(size=m), rng.normal(size=m),
                                                 rng.normal(size=proj.n))]
    for k in range(0, len(vals), 2):
        scale = np.max(np.abs(vals[k + 1]))
        assert scale > 0
        assert np.max(np.abs(vals[k] - vals[k + 1])) <= 1e-13 * scale, k // 2
    pts = parts[1]
    shapes = np.stack([pts.W, pts.Wp, pts.Wpp, pts.V, pts.Vp, pts.Vpp, pts.F, pts.Fp])
    quadratic = ModalProjection(shapes, pts.G, None)    # the quadratic foreshortening: left to AD
    with pytest.raises(ValueError, match="nodal"):
        quadratic.rate_derivatives({}, qdd)
    with pytest.raises(ValueError, match="nodal"):
        quadratic.load_hessian({}, lu)


@pytest.mark.parametrize("which", ["points", "stations"])
@pytest.mark.parametrize("size", [0.05, 2.0])
def test_factored_node_rule_equals_the_dense_weights(parts, which, size):
    """The factors of the remainder's rule (:func:`helisym.model.blade_dynamics._node_rule`:
    ``L^T = P + B S``) hold the weights exactly -- every entry a copy, no product -- with fewer
    nonzeros than ``L``; each station's row of ``P`` has one element's nodes. Every quantity of the
    projection (``expand``, the axial rate derivatives, the load curvature) equals the dense rule's
    (the same remainder without ``element_weights``) to 1e-14 of its largest entry: the sums run
    in another order."""
    from helisym.model.blade_dynamics import _node_rule

    m, pts, pp, pa = parts
    proj = pp if which == "points" else pa
    rem = proj.remainder
    n_e, g = rem.element_weights.shape
    part, blocks, full = _node_rule(np.asarray(rem.weights), rem.element_weights)
    rebuilt = np.array(ca.DM(part)) + np.array(ca.mtimes(blocks, full))
    np.testing.assert_array_equal(rebuilt, np.asarray(rem.weights).T)
    assert part.nnz() + blocks.nnz() + full.nnz() < np.count_nonzero(rem.weights)
    per_station = np.array(ca.DM(part) != 0).reshape(n_e, g, -1).any(axis=1).sum(axis=0)
    assert per_station.max() == 1
    shapes = np.stack([pts.W, pts.Wp, pts.Wpp, pts.V, pts.Vp, pts.Vpp, pts.F, pts.Fp]) if which == "points" else None
    if which == "stations":
        st = aero_stations(m.aircraft.main_rotor, m.modes, 10, 3)
        shapes, g_mat = st.shapes, st.G
    else:
        g_mat = pts.G
    dense = ModalProjection(shapes, g_mat, dataclasses.replace(rem, element_weights=None))
    assert dense._rule[1] is None
    rng = np.random.default_rng(11)
    q, qd, qdd = (ca.DM(size * 0.05 * rng.normal(size=proj.m)) for _ in range(3))
    lu = ca.DM(rng.normal(size=(proj.n, 1)))
    pairs = []
    for p in (proj, dense):
        nodes = p.node_terms(q, qd)
        ex = p.expand(q, qd, qdd, nodes)
        pairs.append({**ex, **p.rate_derivatives(nodes, qdd), "hessian": p.load_hessian(nodes, lu)})
    for k, v in pairs[1].items():
        ref, got = np.array(ca.evalf(v)), np.array(ca.evalf(pairs[0][k]))
        assert np.max(np.abs(got - ref)) <= 1e-14 * max(np.max(np.abs(ref)), 1e-300), k


def test_nodal_form_refuses_an_inexact_node_rule(parts):
    """With a node rule that does not integrate the quartic exactly (2 Gauss points per element:
    a partial element takes the linear interpolant) the nodal form is refused with the size of the
    miss; the matrix form still builds; and without a remainder there is no nodal form."""
    from helisym.model.blade_dynamics import axial_remainder

    m, pts, _, _ = parts
    shapes = np.stack([pts.W, pts.Wp, pts.Wpp, pts.V, pts.Vp, pts.Vpp, pts.F, pts.Fp])
    coarse = axial_remainder(m.modes, np.asarray(pts.r) / m.modes.radius, n_gauss=2)
    with pytest.raises(ValueError, match="nodal foreshortening.*use nodal=False"):
        ModalProjection(shapes, pts.G, coarse)
    assert not ModalProjection(shapes, pts.G, coarse, nodal=False).nodal
    assert not ModalProjection(shapes, pts.G, None).nodal
    with pytest.raises(ValueError, match="needs the foreshortening remainder"):
        ModalProjection(shapes, pts.G, None, nodal=True)


@pytest.mark.parametrize("offset", [False, True])
def test_modal_mass_equals_the_stacked_product(parts, offset):
    """:func:`modal_mass` (the translational inertia summed at build time, the rotational block by
    a constant tensor over the upper triangle) equals ``B^T blockdiag(D_ll) B`` at random poses and
    modal coordinates to 1e-13 of its largest entry, also for a blade whose mass-centre offset
    couples the translations to the rotations (other constant and varying entries, the cross
    terms of the ``u`` row); the result is symmetric."""
    from helisym.model.blade_dynamics import modal_mass

    m, pts, _, _ = parts
    if offset:
        pts = dataclasses.replace(pts, eta_cg=np.full_like(np.asarray(pts.eta_cg, float), 0.01))
    kern = build_point_kernels(pts)
    inertia, proj, n_p = kern.inertia, kern.projection, kern.n_points
    assert inertia is not None and inertia.constant.any() and not inertia.constant.all()
    rng = np.random.default_rng(3 + offset)
    aff = kern.affine
    args = [0.3 * rng.normal(size=(aff.size1_in(k), n_p)) for k in range(aff.n_in() - 1)] + [np.array(kern.data)]
    d_ll = aff.map(n_p)(*args)[list(aff.name_out()).index("D_ll")]
    q = ca.DM(0.5 * rng.normal(size=proj.m))
    gq = ca.evalf(proj.gq(q))
    g_s, d_s = ca.MX.sym("gq", gq.sparsity()), ca.MX.sym("d", d_ll.sparsity())
    got = np.array(ca.Function("mm", [g_s, d_s], [ca.densify(modal_mass(proj, inertia, g_s, d_s))])(gq, d_ll))
    bst = np.array(ca.evalf(ca.densify(proj.stacked(gq))))
    want = bst.T @ np.array(ca.densify(block_diagonal(d_ll, 6, n_p))) @ bst
    assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want))
    assert np.max(np.abs(got - got.T)) <= 1e-15 * np.max(np.abs(want))
    with pytest.raises(ValueError, match="modal_mass: D_ll has"):
        modal_mass(proj, inertia, g_s, ca.MX.sym("d", 6, 6 * n_p))    # dense blocks: not the kernel's pattern


@pytest.mark.parametrize("aero", ["unsteady", "quasi_steady"])
@pytest.mark.parametrize("sections", [("SC1095",), ("SC1095", "SC1094R8")])
def test_station_kernels_call_each_table_once(aero, sections):
    """A station's kernel calls each airfoil interpolant once per section: the lift and drag
    tables and the one 3-row Mach table (:func:`helisym.model.airfoil.mach_characteristics`), whose
    zero-lift angle, lift slope and minimum drag the Leishman-Nguyen section, the deficit reference
    and the steady pitch damping share (they had separate 1-D calls; the values are the same, MC3).
    Quasi-steady: the two 2-D tables; unsteady: the 1-D high-angle table of both (MC8). The unsteady
    stations' kernel calls the Mach table alone."""
    from helisym.model import rotor

    def calls(k):
        return sum(1 for i in range(k.n_instructions()) if k.instruction_id(i) == ca.OP_CALL)

    for sens in (True, False):
        assert calls(rotor._aero_kernel(8.18, sections, aero, sens, 0.0)) == (2 if aero == "unsteady" else 3) * len(sections)
    if aero == "unsteady":
        assert calls(rotor._unsteady_kernel(8.18, sections, True)) == len(sections)


A_LOCAL = ("xi", "xi_dot", "xi_ddot", "lam", "lam_dot", "x")
A_SHARED = ("theta", "theta_dot", "v0", "w", "v0_dot", "w_dot", "Omega", "rho", "a_sound")


def _station_inputs(kern: ca.Function, n: int, n_sections: int, rng) -> list:
    """Random station inputs (one column per station) whose angles of attack span the circle: a
    hub velocity of 60 m/s in any direction against the rotation's 27 rad/s at 1-8 m."""
    size = {kern.name_in(i): kern.size1_in(i) for i in range(kern.n_in())}
    val = {k: 0.02 * rng.normal(size=(s, n)) for k, s in size.items()}
    val["v0"] = 60.0 * rng.normal(size=(3, n))
    val["w"] = np.vstack([0.05 * rng.normal(size=(2, n)), 27.0 + 0.1 * rng.normal(size=(1, n))])
    val["Omega"] = np.full((1, n), 27.0)
    val["theta"] = rng.uniform(0.0, 0.4, (1, n))
    val["lam"] = rng.uniform(-2.0, 12.0, (1, n))
    val["rho"], val["a_sound"] = np.full((1, n), 1.1), np.full((1, n), 335.0)
    w = rng.uniform(0.0, 1.0, (1, n))
    val["d"] = np.vstack([rng.uniform(1.0, 8.0, (1, n)), rng.uniform(-0.3, 0.1, (1, n)), np.full((1, n), 0.53),
                          np.ones((1, n))] + ([np.ones((1, n))] if n_sections == 1 else [w, 1.0 - w]))
    return [val[kern.name_in(i)] for i in range(kern.n_in())]


@pytest.mark.parametrize("sections", [("SC1095",), ("SC1095", "SC1094R8")])
def test_unsteady_stations_use_the_1d_high_angle_tables_with_the_same_values(sections, monkeypatch):
    """The unsteady station kernels call the 1-D high-angle tables (issue #13) where they used the
    2-D tables, with the same values: kernels built with the 2-D tables (``rotor._unsteady_tables``
    replaced) agree with today's -- the loads, angles, coefficients and rate sensitivities of the
    direct, switched and Jacobian kernels -- to 1e-12 of each output's largest entry over 600
    random stations in attached flow (5 % or more), separated flow (37-60 deg, where the weight
    blends; 5 % or more) and reverse flow (beyond 60 deg; a fifth or more); a limit inside the
    attached-flow band is refused."""
    from helisym.model import airfoil as af
    from helisym.model import rotor

    cached = (rotor._aero_kernel, rotor._aero_kernel_switched, rotor._aero_kernel_jacobian)

    def build():
        for c in cached:
            c.cache_clear()
        kerns = {"direct": rotor._aero_kernel(8.18, sections, "unsteady", True, 0.0),
                 "quick": rotor._aero_kernel(8.18, sections, "unsteady", False, 0.0),
                 "jac": rotor._aero_kernel_jacobian(8.18, sections, "unsteady", A_LOCAL, A_SHARED, 0.0)}
        return kerns, rotor._aero_kernel_switched(8.18, sections, 0.0)

    rng = np.random.default_rng(2027)
    n = 600
    now, switched_now = build()
    with monkeypatch.context() as mp:
        mp.setattr(rotor, "_unsteady_tables", lambda sec, a, m: af.build_section_function(sec)(a, m))
        before, switched_before = build()
    for c in cached:
        c.cache_clear()
    args = _station_inputs(now["direct"], n, len(sections), rng)
    alpha = np.abs(np.degrees(np.array(now["direct"].map(n)(*args)[1]).ravel()))
    assert np.mean(alpha < 36) > 0.05 and np.mean((alpha > 37) & (alpha < 60)) > 0.05 and np.mean(alpha > 60) > 0.2
    for key in now:
        a = [np.array(v) for v in now[key].map(n)(*args)]
        b = [np.array(v) for v in before[key].map(n)(*args)]
        for i, (x, y) in enumerate(zip(a, b)):
            assert np.max(np.abs(x - y)) <= 1e-12 * max(1.0, np.max(np.abs(y))), (key, now[key].name_out(i))
    kw = dict(zip(now["direct"].name_in(), args))
    sa, sb = switched_now.map(n)(**kw), switched_before.map(n)(**kw)
    for k in sa:
        x, y = np.array(ca.evalf(sa[k])), np.array(ca.evalf(sb[k]))
        assert np.max(np.abs(x - y)) <= 1e-12 * max(1.0, np.max(np.abs(y))), k
    monkeypatch.setattr(af, "mach_independent_limit", lambda sec: 40.0 * np.pi / 180.0)
    with pytest.raises(ValueError, match="depend on Mach up to"):
        rotor._unsteady_tables(sections[0], ca.SX.sym("a"), ca.SX.sym("m"))


@pytest.mark.parametrize("kind", ["unsteady", "quasi_steady", "unsteady_station"])
@pytest.mark.parametrize("sections", [("SC1095",), ("SC1095", "SC1094R8")])
def test_station_jacobians_through_the_flow_quantities_equal_ad(kind, sections):
    """The station kernels' Jacobians go through the four flow quantities ``u_t, u_p``, the pitch
    rate and ``alpha_u_dot`` (``rotor._kinematics(cut=True)``, issue #13): equal to CasADi's AD of
    the kernel across all its inputs (``rotor._kernel_jacobian``) -- loads and Jacobians to 1e-12 of
    each output's largest entry -- over 600 random stations that span the circle of angles of
    attack."""
    from helisym.model import rotor

    if kind == "unsteady_station":
        kern = rotor._unsteady_kernel(8.18, sections, False)
        local = ("xi", "xi_dot", "xi_ddot", "lam", "lam_dot", "x")
        shared = ("theta", "theta_dot", "v0", "w", "v0_dot", "w_dot", "Omega", "a_sound")
        cut = rotor._unsteady_kernel_jacobian(8.18, sections, local, shared)
        out = ("K",)
    else:
        kern = rotor._aero_kernel(8.18, sections, kind, False, 0.0)
        local, shared = (A_LOCAL, A_SHARED) if kind == "unsteady" else (("xi", "xi_dot", "lam"),
                                                                       ("theta", "theta_dot", "v0", "w", "Omega",
                                                                        "rho", "a_sound"))
        cut = rotor._aero_kernel_jacobian(8.18, sections, kind, local, shared, 0.0)
        out = ("L",)
    plain = rotor._kernel_jacobian(kern, local, shared, out)
    assert cut.n_instructions() < plain.n_instructions()
    n = 600
    probe = rotor._aero_kernel(8.18, sections, "unsteady", False, 0.0)
    inputs = _station_inputs(probe, n, len(sections), np.random.default_rng(2027))
    alpha = np.abs(np.degrees(np.array(probe.map(n)(*inputs)[1]).ravel()))
    assert np.mean(alpha < 36) > 0.05 and np.mean(alpha > 60) > 0.2
    args = dict(zip(probe.name_in(), inputs))
    if kind == "unsteady_station":
        args["d"] = np.delete(args["d"], 3, axis=0)            # [r, twist, chord, weights]: no tip factor
    a = plain.map(n)(**{k: args[k] for k in plain.name_in()})
    b = cut.map(n)(**{k: args[k] for k in cut.name_in()})
    for k in ("y", "J_loc", "J_sh_T"):
        x, y = np.array(ca.densify(b[k])), np.array(ca.densify(a[k]))
        assert np.max(np.abs(x - y)) <= 1e-12 * max(1.0, np.max(np.abs(y))), k


def test_station_kinematics_rates_in_closed_form_equal_ad():
    """``rotor._kinematics`` gives ``alpha_u_dot``, ``g`` and the pitch rate in closed form (the
    section's angular velocity, ``w_s_dot = -omega x w_s + C^T V_dot``). They equal their
    definitions by AD -- the directional derivative of ``alpha_u`` along every rate input
    (``jtimes``), its Jacobian with respect to ``[rho_dot, v0, w, lam]``, and ``(C^T w)_x + (C^T
    C_dot)[2, 1]`` with ``C_dot`` by AD -- at 400 random stations whose angles of attack span the
    circle (forward and reverse flow, ``U_T`` near zero, slopes up to 0.6 rad) to 1e-12 of each
    quantity's scale. The cut form (``cut=True``) carries the same expressions."""
    from helisym.model import rotor

    big_r = 8.18
    syms = rotor._kin_symbols()
    r, tw = ca.SX.sym("r"), ca.SX.sym("tw")
    k = rotor._kinematics(big_r, syms, r, tw)
    xi, xid, xidd = syms["xi"], syms["xi_dot"], syms["xi_ddot"]
    deps = ca.vertcat(xi, xid[0:3], syms["theta"], syms["v0"], syms["w"], syms["lam"])
    rates = ca.vertcat(xid, xidd[0:3], syms["theta_dot"], syms["v0_dot"], syms["w_dot"], syms["lam_dot"])
    c_sec = k["C"]
    c_dot = ca.jtimes(c_sec, ca.vertcat(xi, syms["theta"]), ca.vertcat(xid, syms["theta_dot"]))
    ad = {"alpha_u_dot": ca.jtimes(k["alpha_u"], deps, rates),
          "g": ca.jacobian(k["alpha_u"], ca.vertcat(xid[0:3], syms["v0"], syms["w"], syms["lam"])).T,
          "pitch_rate": ca.mtimes(c_sec.T, syms["w"])[0] + ca.mtimes(c_sec.T, c_dot)[2, 1]}
    ins = [syms[n] for n in rotor._KIN_INPUTS] + [r, tw]
    names = list(ad)
    closed = ca.Function("closed", ins, [k[n] for n in names])
    by_ad = ca.Function("ad", ins, [ad[n] for n in names])
    cut = rotor._kinematics(big_r, rotor._kin_symbols(), r, tw, cut=True)
    assert cut["cut"][1].size1() == 4
    rng = np.random.default_rng(21)
    n = 400
    vals = {name: rng.normal(size=(sym.numel(), n)) for name, sym in syms.items()}
    vals["xi"][3:5] *= 0.3                                  # lag and flap slopes, up to ~0.6 rad
    heading = rng.uniform(-np.pi, np.pi, n)                 # the section's flow over the full circle
    vals["v0"] = np.vstack([rng.normal(size=n), 150.0 * np.cos(heading), 60.0 * np.sin(heading)])
    vals["v0"][1, :8] = 1e-4 * rng.normal(size=8)           # U_T near zero
    vals["w"] = np.vstack([0.1 * rng.normal(size=n), 0.1 * rng.normal(size=n), 27.0 + rng.normal(size=n)])
    vals["Omega"] = np.full((1, n), 27.0)
    args = [vals[name] for name in rotor._KIN_INPUTS] + [rng.uniform(1.0, 8.0, (1, n)), 0.3 * rng.normal(size=(1, n))]
    got = closed.map(n)(*args)
    ref = by_ad.map(n)(*args)
    for name, a, b in zip(names, got, ref):
        a, b = np.array(a), np.array(b)
        scale = np.maximum(np.max(np.abs(b), axis=0), 1.0)
        assert np.all(np.max(np.abs(a - b), axis=0) <= 1e-12 * scale), name


def test_point_rates_and_virtual_work_in_closed_form_equal_ad():
    """The point kernel's section kinematics (``blade_dynamics.section_rates``: ``C_dot = C
    [omega]x``, ``C_ddot = C ([omega_dot]x + [omega]x^2)``; ``_pose_virtual_work``: ``X6^T s``
    from ``M = sum_i C e_i x s_i``) equal AD of the pose ``X = [rho0; C e_1; C e_2; C e_3]``
    (``X_dot = X6 xi_dot``, ``X_ddot = d(X6 xi_dot)/d xi xi_dot + X6 xi_ddot``, ``X6^T s``) at
    300 random poses with slopes to 1 rad, to 1e-13 of each quantity's scale."""
    from helisym.model.blade_dynamics import _E, _pose_virtual_work, local_pose, section_rates

    xi, xid, xidd = (ca.SX.sym(n, 6) for n in ("xi", "xi_dot", "xi_ddot"))
    r, th = ca.SX.sym("r"), ca.SX.sym("theta")
    s_blocks = [ca.SX.sym(f"s{i}", 3) for i in range(4)]
    rho0, c_sec = local_pose(xi, r, th)
    x12 = ca.vertcat(rho0, c_sec[:, 0], c_sec[:, 1], c_sec[:, 2])
    x6 = ca.jacobian(x12, xi)
    x_dot = ca.mtimes(x6, xid)
    x_ddot = ca.jtimes(x_dot, xi, xid) + ca.mtimes(x6, xidd)
    vw_ad = ca.mtimes(x6.T, ca.vertcat(*s_blocks))
    omega, omega_dot = section_rates(xi, xid, th, c_sec, xi_ddot=xidd)
    c_dot = ca.vertcat(xid[0:3], *[ca.mtimes(c_sec, ca.cross(omega, _E[i])) for i in range(3)])
    c_ddot = ca.vertcat(xidd[0:3], *[ca.mtimes(c_sec, ca.cross(omega_dot, _E[i]) + ca.cross(omega, ca.cross(omega, _E[i])))
                                     for i in range(3)])
    ins = [xi, xid, xidd, r, th, *s_blocks]
    fn = ca.Function("f", ins, [x_dot, c_dot, x_ddot, c_ddot, vw_ad, _pose_virtual_work(xi, c_sec, s_blocks)])
    rng = np.random.default_rng(31)
    n = 300
    vals = [rng.normal(size=(6, n)), 3.0 * rng.normal(size=(6, n)), 10.0 * rng.normal(size=(6, n)),
            rng.uniform(1.0, 8.0, (1, n)), rng.uniform(-0.5, 0.5, (1, n))] + [rng.normal(size=(3, n)) for _ in range(4)]
    vals[0][3:5] = rng.uniform(-1.0, 1.0, (2, n))            # lag and flap slopes
    out = [np.array(v) for v in fn.map(n)(*vals)]
    for name, ad, closed in (("X_dot", out[0], out[1]), ("X_ddot", out[2], out[3]), ("X6^T s", out[4], out[5])):
        scale = np.maximum(np.max(np.abs(ad), axis=0), 1.0)
        assert np.all(np.max(np.abs(ad - closed), axis=0) <= 1e-13 * scale), name
