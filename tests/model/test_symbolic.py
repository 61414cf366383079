"""Smooth CasADi helpers: limits, continuity of first derivatives, table interpolants."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from helisym.model import symbolic as s


def _f(expr_fn):
    x = ca.SX.sym("x")
    e = expr_fn(x)
    return ca.Function("f", [x], [e, ca.jacobian(e, x)])


@pytest.mark.parametrize("fn, exact", [
    (lambda x: s.smooth_abs(x, 1e-3), np.abs),
    (lambda x: s.smooth_sign(x, 1e-3), np.sign),
    (lambda x: s.smooth_max(x, 0.5, 1e-3), lambda x: np.maximum(x, 0.5)),
    (lambda x: s.smooth_min(x, 0.5, 1e-3), lambda x: np.minimum(x, 0.5)),
])
def test_smooth_functions_approach_exact_away_from_kink(fn, exact):
    f = _f(fn)
    for x in (-2.0, -0.3, 0.9, 3.0):
        # Away from the kink by >= 0.3 >> eps = 1e-3, the error is O(eps^2 / |x|) < 1e-5.
        assert float(f(x)[0]) == pytest.approx(exact(x), abs=1e-5)


def test_derivatives_finite_at_kinks():
    for fn in (s.smooth_abs, s.smooth_sign, lambda x: s.safe_sqrt(x * x), lambda x: s.safe_atan2(x, 0 * x)):
        val, der = _f(fn)(0.0)
        assert np.isfinite(float(val)) and np.isfinite(float(der))


def test_blend_limits():
    f = _f(lambda x: s.blend(x, 0.0, 0.01, 2.0, 5.0))
    assert float(f(-1.0)[0]) == pytest.approx(2.0, abs=1e-12)
    assert float(f(1.0)[0]) == pytest.approx(5.0, abs=1e-12)
    assert float(f(0.0)[0]) == pytest.approx(3.5)


def test_table_1d_reproduces_points_and_is_c1():
    x = np.linspace(-1.0, 2.0, 13)
    y = np.sin(2 * x) + 0.3 * x**2
    t = s.table_1d("t", x, y)
    assert np.allclose([float(t(xi)) for xi in x], y, atol=1e-12)
    xs = ca.SX.sym("x")
    d = ca.Function("d", [xs], [ca.jacobian(t(xs), xs)])
    # Derivative on both sides of every interior breakpoint: continuous to O(h) with h = 1e-9.
    for xb in x[1:-1]:
        assert float(d(xb - 1e-9)) == pytest.approx(float(d(xb + 1e-9)), abs=1e-6)


def test_table_2d_orientation():
    x1 = np.arange(5.0)
    x2 = np.arange(6.0) * 10
    v = np.add.outer(2 * x1, x2 / 10)
    t = s.table_2d("t", x1, x2, v)
    for i in range(5):
        for j in range(6):
            assert float(t(ca.vertcat(x1[i], x2[j]))) == pytest.approx(v[i, j], abs=1e-12)
    with pytest.raises(ValueError, match="shape"):
        s.table_2d("t", x1, x2, v.T)


@pytest.mark.parametrize("kind", [ca.SX, ca.MX])
def test_sum_of_products_equals_the_plain_sum(kind):
    """``sum_of_products(base, [(a_k, b_k)])`` equals ``base + sum_k a_k b_k`` to round-off, with
    the union of the terms' patterns (no more, no less), for sparse factors whose products reach
    outside ``base``'s pattern and for a product inside it; and without ``base``."""
    from helisym.model.symbolic import sum_of_products

    rng = np.random.default_rng(4)

    def sparse(m, n, density):
        return ca.DM(ca.Sparsity.triplet(m, n, *np.nonzero(rng.random((m, n)) < density)), 1.0)

    pats = [sparse(7, 6, 0.3), sparse(7, 4, 0.4), sparse(4, 6, 0.4), sparse(7, 3, 0.5), sparse(3, 6, 0.5)]
    syms = [kind.sym(f"x{i}", p.sparsity()) for i, p in enumerate(pats)]
    base, a1, b1, a2, b2 = syms
    got = sum_of_products(base, [(a1, b1), (a2, b2), (a1, ca.DM(ca.Sparsity.triplet(4, 6, [0], [0]), 2.0))])
    ref = base + ca.mtimes(a1, b1) + ca.mtimes(a2, b2) + 2.0 * ca.mtimes(a1[:, 0], ca.DM(ca.Sparsity.triplet(1, 6, [0], [0]), 1.0))
    assert got.sparsity() == ref.sparsity()
    # without a first term: the sum starts from zeros of the products' union
    got0 = sum_of_products(None, [(a1, b1), (a2, b2)])
    ref0 = ca.mtimes(a1, b1) + ca.mtimes(a2, b2)
    assert got0.sparsity() == ref0.sparsity()
    fn = ca.Function("f", syms, [got, ref, got0, ref0])
    vals = [rng.normal(size=p.nnz()) for p in pats]
    g, r, g0, r0 = (np.array(ca.DM(v)) for v in fn(*[ca.DM(p.sparsity(), v) for p, v in zip(pats, vals)]))
    np.testing.assert_allclose(g, r, rtol=0, atol=1e-14 * np.max(np.abs(r)))
    np.testing.assert_allclose(g0, r0, rtol=0, atol=1e-14 * np.max(np.abs(r0)))
