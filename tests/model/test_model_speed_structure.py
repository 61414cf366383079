"""Structure of the assembled model's graphs (what makes it fast), checked without timing:
blades evaluated once per f, mapped kernels independent of the number of modes, the structured
affine split and Jacobians equal to CasADi's plain AD, the reverse-flow switch equal to the
unswitched kernel, code generation without non-generatable nodes."""
from __future__ import annotations

from collections import Counter

import casadi as ca
import numpy as np
import pytest

from helisym.model import rotor
from helisym.model.assembly import build_model
from helisym.model.blade_dynamics import build_point_kernels

U0 = np.radians([17.0, 1.0, -0.5, 14.0])


@pytest.fixture(scope="module", params=["quasi_steady", "unsteady"])
def small(request):
    return build_model(aero=request.param, n_modes=3, n_aero_stations=10, n_unsteady_stations=3)


def state(model, seed=0):
    rng = np.random.default_rng(seed)
    y = np.zeros(model.n_states)
    y[model.states.index("a_1^0")] = 0.05
    y[0] = 35.0  # forward flight: reverse flow on the retreating side
    groups = np.array(model.states.groups)
    return y + 0.2 * rng.normal(size=y.size) * np.where(groups == "rigid_body", 1.0, 0.05)


def calls(fn: ca.Function) -> Counter:
    return Counter(fn.instruction_MX(k).which_function().name() for k in range(fn.n_instructions())
                   if fn.instruction_id(k) == ca.OP_CALL)


def inlined(fn: ca.Function, args):
    """fn's expression graph on ``args``, inlined one level (plain CasADi AD, no custom Jacobian)."""
    return fn.call(args, True, False)


def test_f_evaluates_the_blades_once(small):
    assert calls(small.f_p) == {"f_p_core": 1}   # f_p: the graph plus its structured Jacobian
    c = calls(small.reference_functions["f_p"])
    blade_maps = {k: v for k, v in c.items() if "blade" in k and k.startswith("map")}
    assert blade_maps == {"map4_blade_affine": 1, "map4_blade_inflow": 1}
    assert c["blade_coupling_map"] == 1
    assert not small.f_p.has_free() and not small.residual.has_free()


def test_kernels_do_not_depend_on_the_number_of_modes():
    # Kernels work in local coordinates; the modal expansion is held in constant matrices.
    from helisym.model.aircraft import load_aircraft
    from helisym.model.blade import modal_analysis
    from helisym.model.blade_dynamics import beam_points

    mr = load_aircraft().main_rotor
    sizes = []
    for n_modes in (3, 5):
        modes = modal_analysis(mr, mr.rotor_speed, n_elements=4, n_modes=n_modes)
        kern = build_point_kernels(beam_points(modes, mr, n_gauss=4))
        sizes.append((kern.loads.n_instructions(), kern.affine.n_instructions()))
    assert sizes[0] == sizes[1]


def test_structured_affine_split_equals_plain_ad(small):
    bf = small.blade_functions
    generic = rotor.affine_blade(bf.blade)
    rng = np.random.default_rng(3)
    args = {n: 0.05 * rng.normal(size=generic.sparsity_in(n).shape) for n in generic.name_in()}
    args.update(Omega=27.0, rho=1.05, a_sound=334.0, vel_b=np.array([[60.0], [1.0], [2.0]]), psi=2.2)
    a, b = bf.affine(**args), generic(**args)
    for k in ("out0", "J"):
        x, y = np.array(ca.densify(a[k])), np.array(ca.densify(b[k]))
        assert np.max(np.abs(x - y)) <= 1e-12 * np.max(np.abs(y))


def test_blade_jacobian_equals_plain_ad(small):
    _check_blade_jacobian(small)


def test_blade_jacobian_of_the_quadratic_foreshortening_equals_plain_ad():
    # the closed-form axial derivatives apply to the nodal (exact) foreshortening; the quadratic
    # one keeps AD of the kernel inputs and outputs
    model = build_model(aero="unsteady", n_modes=3, n_aero_stations=10, n_unsteady_stations=3,
                        foreshortening="quadratic")
    _check_blade_jacobian(model)


def _check_blade_jacobian(small):
    bf = small.blade_functions
    b = bf.blade
    syms = [ca.MX.sym(n, b.sparsity_in(n)) for n in b.name_in()]
    out = b(*syms)
    stacked = ca.vertcat(*[out[b.name_out().index(k)] for k in rotor.AFFINE_OUTPUTS])
    plain = ca.Function("plain", syms, [ca.horzcat(*[ca.jacobian(stacked, s) for s in syms])])
    rng = np.random.default_rng(4)
    args = [0.05 * rng.normal(size=b.sparsity_in(n).shape) for n in b.name_in()]
    for n, v in (("Omega", 27.0), ("rho", 1.05), ("a_sound", 334.0), ("vel_b", np.array([[60.0], [1.0], [2.0]]))):
        args[b.name_in().index(n)] = v
    j_ref = np.array(plain(*args))
    j = np.array(bf.jacobian(*args)[1])
    scale = np.maximum(np.max(np.abs(j_ref), axis=1, keepdims=True), 1e-12)
    assert np.max(np.abs(j - j_ref) / scale) < 1e-12


def test_blade_jacobian_factors_reproduce_its_unsteady_rate_columns(small):
    # The unsteady rows of dB depend on the acceleration-level rates through alpha_u_dot only (rank
    # one per station): -K1_s (d alpha_u_dot_s / d beta) equals those rows' rate columns, and the
    # factor vanishes off the rate columns. The assembly's implicit-function step uses the factors.
    bf = small.blade_functions
    b = bf.jacobian
    if small.config.aero != "unsteady":
        assert b.n_out() == 2
        return
    rng = np.random.default_rng(5)
    args = [0.05 * rng.normal(size=b.sparsity_in(n).shape) for n in b.name_in()]
    for n, v in (("Omega", 27.0), ("rho", 1.05), ("a_sound", 334.0), ("vel_b", np.array([[60.0], [1.0], [2.0]]))):
        args[b.name_in().index(n)] = v
    _, db, k1, da = (np.array(ca.densify(v)) for v in b(*args))
    sizes = [b.sparsity_in(i).numel() for i in range(b.n_in())]
    start = dict(zip(b.name_in(), np.cumsum([0] + sizes)))
    rate_cols = np.concatenate([np.arange(start[k], start[k] + b.sparsity_in(k).numel()) for k in rotor.RATE_INPUTS])
    n_u = k1.shape[1]
    x_rows = np.arange(db.shape[0] - 8 * n_u, db.shape[0])
    factored = -np.vstack([np.outer(k1[:, s], da[s, :]) for s in range(n_u)])
    ref = db[np.ix_(x_rows, rate_cols)]
    assert np.max(np.abs(ref)) > 0
    assert np.max(np.abs(factored[:, rate_cols] - ref)) <= 1e-12 * np.max(np.abs(ref))
    others = np.setdiff1d(np.arange(db.shape[1]), rate_cols)
    assert not np.any(da[:, others])


def test_f_and_residual_jacobians_equal_plain_ad(small):
    n = small.n_states
    y, u, t = ca.MX.sym("y", n), ca.MX.sym("u", 4), ca.MX.sym("t")
    graphs = small.reference_functions
    plain = ca.Function("plain", [y, u, t], [ca.jacobian(inlined(graphs["f_p"], [y, u, t, ca.DM(small.p0)])[0],
                                                         ca.vertcat(y, u, t))])
    y0, t0 = state(small), 0.021
    yd = np.array(small.f(y0, U0, t0))
    custom = np.hstack([np.array(v) for v in small.f.jacobian()(y0, U0, t0, yd)])
    ref = np.array(plain(y0, U0, t0))
    # the structured Jacobian's pattern holds every structural nonzero of plain AD's
    jf_sp = ca.horzcat(*[small.f.jacobian().sparsity_out(i) for i in range(3)])
    assert plain.sparsity_out(0).is_subset(jf_sp)
    scale = np.maximum(np.max(np.abs(ref), axis=1, keepdims=True), 1e-12)
    assert np.max(np.abs(custom - ref) / scale) < 1e-10
    # ca.jacobian of an expression containing f goes through the structured Jacobian, also when f is
    # mapped (CasADi's forward and reverse AD of f's graph are disabled).
    ys = ca.MX.sym("ys", n)
    jf = ca.Function("jf", [ys], [ca.cse(ca.jacobian(small.f(ys, U0, t0), ys))])
    assert calls(jf)["jac_f"] == 1
    assert np.allclose(np.array(jf(y0)), custom[:, :n], rtol=0, atol=1e-12 * np.max(np.abs(custom)))
    y2 = ca.MX.sym("y2", n, 2)
    jm = ca.Function("jm", [y2], [ca.jacobian(ca.vec(small.f.map(2)(y2, U0, t0)), ca.vec(y2))])
    jm_val = np.array(jm(np.column_stack([y0, y0])))
    assert np.allclose(jm_val[:n, :n], custom[:, :n], rtol=0, atol=1e-12 * np.max(np.abs(custom)))
    # The residual's Jacobian (y, y_dot, u, t, p) at a point off the motion.
    ydot = ca.MX.sym("ydot", n)
    p = ca.MX.sym("p", 2)
    r = inlined(graphs["residual"], [y, ydot, u, t, p])[0]
    plain_r = ca.Function("plain_r", [y, ydot, u, t, p], [ca.jacobian(r, ca.vertcat(y, ydot, u, t, p))])
    yd1 = yd.ravel() + 0.1
    ref_r = np.array(plain_r(y0, yd1, U0, t0, small.p0))
    r0 = small.residual(y0, yd1, U0, t0, small.p0)
    custom_r = np.hstack([np.array(ca.densify(v)) for v in small.residual.jacobian()(y0, yd1, U0, t0, small.p0, r0)])
    scale = np.maximum(np.max(np.abs(ref_r), axis=1, keepdims=True), 1e-12)
    assert np.max(np.abs(custom_r - ref_r) / scale) < 1e-10


@pytest.mark.parametrize("dcd", [0.0, 0.002])      # without and with the section drag increment (GenHel DCDMR)
def test_reverse_flow_switch_equals_the_unswitched_kernel(dcd):
    switched = rotor._aero_kernel_switched(8.18, ("SC1095",), dcd)
    plain = rotor._aero_kernel(8.18, ("SC1095",), "unsteady", True, dcd)
    n = 200
    rng = np.random.default_rng(1)
    args = {k: 0.05 * rng.normal(size=(plain.sparsity_in(k).size1(), n)) for k in plain.name_in()}
    args.update(v0=np.vstack([rng.normal(size=n), rng.uniform(-150, 150, n), 10 * rng.normal(size=n)]),
                w=np.tile([[0.0], [0.0], [27.0]], (1, n)), Omega=np.full((1, n), 27.0), rho=np.ones((1, n)),
                a_sound=np.full((1, n), 330.0), d=np.tile([[4.0], [0.1], [0.53], [1.0], [1.0]], (1, n)))
    a = plain.map(n)(**args)
    b = switched.map(n)(**{k: ca.DM(v) for k, v in args.items()})
    reverse = np.abs(np.array(a["alpha"])) > np.radians(54.0)
    assert 0 < np.count_nonzero(reverse) < n  # both branches exercised
    for k in a:
        x, y = np.array(a[k]), np.array(ca.evalf(b[k]))
        assert np.max(np.abs(x - y)) <= 1e-14 * max(np.max(np.abs(x)), 1.0)


def test_f_and_its_jacobian_generate_c(small, tmp_path):
    ys = ca.MX.sym("y", small.n_states)
    fy = ca.Function("f_y", [ys], [small.f(ys, U0, 0.01)])
    jf = ca.Function("jac_y", [ys], [ca.cse(ca.jacobian(small.f(ys, U0, 0.01), ys))])
    for fun in (fy, jf):
        cg = ca.CodeGenerator(f"{fun.name()}.c", {"with_header": False})
        cg.add(fun)
        src = cg.dump()
        assert "does not support code generation" not in src


def test_unrolled_kernels_equal_their_maps(small):
    # rotor.unrolled: the kernel over n stations as one SX Function, the same names and values
    # bit for bit as the serial map; the affine blade (f, the residual) uses it, the Jacobian keeps
    # its maps (their C would hold n copies)
    affine = small.blade_functions.affine
    called = calls(affine)
    assert any(k.startswith("unrolled") and "aero_station" in k for k in called)
    assert any(k.startswith("unrolled") and "structure_point" in k for k in called)
    assert not any(k.startswith("map") and ("aero_station_attached" in k or "point_affine" in k) for k in called)
    assert not any(k.startswith("unrolled") for k in calls(small.blade_functions.jacobian))
    kern = rotor._unsteady_kernel(8.18, ("SC1095",), True)
    n = 5
    mapped, unr = kern.map(n, "serial"), rotor.unrolled(kern, n)
    assert unr.name_in() == kern.name_in() and unr.name_out() == kern.name_out()
    rng = np.random.default_rng(8)
    args = [rng.normal(size=mapped.sparsity_in(i).shape) for i in range(mapped.n_in())]
    for a, b in zip(mapped(*args), unr(*args)):
        assert np.array_equal(np.array(ca.densify(a)), np.array(ca.densify(b)))
