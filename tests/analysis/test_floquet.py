"""Floquet analysis: Mathieu equation, constant systems, known periodic similarity transformations.

The Mathieu equation x'' + (a - 2 q cos 2t) x = 0 has period pi; its characteristic values a_r(q)
(even solutions ce_r) and b_r(q) (odd, se_r) are the stability boundaries, where the solutions are
pi-periodic (r even: multipliers +1, trace of the monodromy matrix +2) or 2 pi-periodic (r odd:
multipliers -1, trace -2). Published values: Abramowitz & Stegun, Handbook of Mathematical
Functions, Table 20.1 (8 significant digits here); full-precision values from
scipy.special.mathieu_a / mathieu_b (Zhang & Jin's routines), an independent implementation.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment
from scipy.special import mathieu_a, mathieu_b

from helisym.model.floquet import exponents_from_multipliers, floquet, hill_exponents, match_exponents, monodromy


def mathieu(a, q):
    return lambda t: np.array([[0.0, 1.0], [-(a - 2.0 * q * np.cos(2.0 * t)), 0.0]])


def match_sets(a, b):
    cost = np.abs(np.asarray(a, complex)[:, None] - np.asarray(b, complex)[None, :])
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())


def branch_error(res, lam):
    """Pair the multipliers with exp(lam T) one to one, move each exponent to the branch of its
    partner, and return the largest distance (order-independent, conjugates kept apart)."""
    lam = np.asarray(lam, complex)
    r, c = linear_sum_assignment(np.abs(res.multipliers[:, None] - np.exp(lam * res.period)[None, :]))
    ref = np.empty_like(res.exponents)
    ref[r] = lam[c]
    return float(np.abs(res.exponents_near(ref) - ref).max())


# A&S Table 20.1: q -> (a_0, b_1, a_1, b_2, a_2)
AS_TABLE = {
    1.0: (-0.45513860, -0.11024882, 1.85910807, 3.91702477, 4.37130098),
    5.0: (-5.80004602, -5.79008060, 1.85818754, 2.09946045, 7.44910974),
}


@pytest.mark.parametrize("q", sorted(AS_TABLE))
def test_mathieu_stability_boundaries_published(q):
    values = AS_TABLE[q]
    exact = (mathieu_a(0, q), mathieu_b(1, q), mathieu_a(1, q), mathieu_b(2, q), mathieu_a(2, q))
    # the published 8 digits agree with the independent implementation to their last digit
    assert np.allclose(values, exact, rtol=0, atol=6e-9)
    signs = (+2.0, -2.0, -2.0, +2.0, +2.0)
    for a_pub, a_ex, tr in zip(values, exact, signs):
        # at the full-precision boundary: trace = +-2 to the integration accuracy (rtol 1e-12)
        phi, _ = monodromy(mathieu(a_ex, q), np.pi)
        assert np.trace(phi) == pytest.approx(tr, abs=1e-9)
        # Liouville: det Phi(T) = exp(int trace A) = 1
        assert np.linalg.det(phi) == pytest.approx(1.0, abs=1e-10)
        # at the published 8-digit value: off by at most |d trace / d a| * 5e-9 (rounding)
        h = 1e-6
        slope = (np.trace(monodromy(mathieu(a_ex + h, q), np.pi)[0])
                 - np.trace(monodromy(mathieu(a_ex - h, q), np.pi)[0])) / (2 * h)
        phi8, _ = monodromy(mathieu(a_pub, q), np.pi)
        assert abs(np.trace(phi8) - tr) <= abs(slope) * 5e-9 + 1e-9
    # the regions between: stable (a_0, b_1), unstable (b_1, a_1), stable (a_1, b_2), unstable (b_2, a_2)
    mids = [0.5 * (exact[i] + exact[i + 1]) for i in range(4)]
    for a_mid, stable in zip(mids, (True, False, True, False)):
        res = floquet(mathieu(a_mid, q), np.pi)
        assert (abs(np.trace(res.monodromy)) < 2.0) == stable
        assert np.isclose(np.abs(res.multipliers).max(), 1.0, atol=1e-9) == stable


def mathieu_a_of_nu(nu, q, r_max=40):
    """Characteristic value a(nu, q) for a non-integer exponent nu: x = e^(i nu t) sum c_r e^(2irt)
    gives (a - (nu + 2r)^2) c_r = q (c_(r-1) + c_(r+1)), a symmetric tridiagonal eigenproblem
    (McLachlan, Theory and Application of Mathieu Functions, 1947, Ch. IV); the branch through
    nu^2 as q -> 0 is the eigenvalue nearest nu^2 for the moderate q used here."""
    r = np.arange(-r_max, r_max + 1)
    d, e = (nu + 2 * r) ** 2, np.full(r.size - 1, q)
    ev = sla.eigvalsh_tridiagonal(d, e)
    return ev[np.argmin(np.abs(ev - nu ** 2))]


@pytest.mark.parametrize("nu,q", [(0.5, 1.0), (0.3, 0.5), (0.8, 2.0)])
def test_mathieu_characteristic_exponent(nu, q):
    a = mathieu_a_of_nu(nu, q)
    if q == 1.0:
        assert mathieu_a(0, q) < a < mathieu_b(1, q)  # inside the first stable region
    # stable: exponents +-i nu (mod 2i, the forcing frequency 2 pi / pi = 2)
    for method in ("integrate", "hill"):
        res = floquet(mathieu(a, q), np.pi, method=method, n_harmonics=20)
        # |nu| < 1 = pi / T: the principal branch is +-i nu itself
        assert match_sets(res.exponents, [1j * nu, -1j * nu]) < 1e-9
        assert res.frequency == pytest.approx(2.0)
        # moved to the branch nearest 2i: i nu + 2i and -i nu + 2i
        assert match_sets(res.exponents_near(2j), [1j * nu + 2j, -1j * nu + 2j]) < 1e-9
    # small-q expansion a = nu^2 + q^2 / (2 (nu^2 - 1)) + O(q^4): a loose, independent sanity check
    if q == 0.5:
        assert a == pytest.approx(nu ** 2 + q ** 2 / (2 * (nu ** 2 - 1)), abs=q ** 4)


@pytest.mark.parametrize("a,q", [(1.0, 0.3), (0.5, 1.0), (4.2, 1.0), (2.0, 5.0)])
def test_mathieu_cross_methods(a, q):
    # (1, 0.3), (4.2, 1): inside instability tongues (real multipliers), the others stable
    f = mathieu(a, q)
    ref = floquet(f, np.pi)
    hill = floquet(f, np.pi, method="hill", n_harmonics=25)
    mag = floquet(f, np.pi, method="magnus", n_steps=400)
    # integration at rtol 1e-12 against Hill with 25 harmonics (converged exponentially)
    assert match_sets(ref.multipliers, hill.multipliers) < 1e-9 * max(1.0, np.abs(ref.multipliers).max())
    # Magnus 4th order, 400 steps over pi: error ~ (h w_max)^4 / 100 ~ 1e-8 for these a, q
    assert match_sets(ref.multipliers, mag.multipliers) < 1e-6 * max(1.0, np.abs(ref.multipliers).max())
    assert hill.reliable.all() and ref.reliable.all()
    # the first tongue (a = 1): multipliers real negative, exponents on the line Im = 1
    if a == 1.0:
        assert np.all(ref.multipliers.real < 0) and np.abs(ref.multipliers.imag).max() < 1e-9
        assert np.allclose(np.abs(ref.exponents.imag), 1.0, atol=1e-9)
        # growth rate ~ q/2 for small q (first order in q)
        assert ref.exponents.real.max() == pytest.approx(q / 2, rel=0.05)


def test_constant_system_exponents_are_eigenvalues():
    rng = np.random.default_rng(3)
    lam = np.array([-0.3 + 2.0j, -0.3 - 2.0j, -1.0 + 0.5j, -1.0 - 0.5j, -0.8])
    blocks = sla.block_diag([[-0.3, 2.0], [-2.0, -0.3]], [[-1.0, 0.5], [-0.5, -1.0]], [[-0.8]])
    V = rng.standard_normal((5, 5)) + 3 * np.eye(5)
    A = V @ blocks @ np.linalg.inv(V)
    # a period short enough that every |Im lambda| < pi / T: the principal branch is the eigenvalue
    T = 0.9 * np.pi / np.abs(lam.imag).max()
    res = floquet(lambda t: A, T)
    assert match_sets(res.exponents, lam) < 1e-10
    assert np.allclose(res.monodromy, sla.expm(A * T), atol=1e-11)
    # with a long period the principal exponents wrap, the multipliers do not; Hill's centroid
    # branch returns the eigenvalues themselves (the Floquet modes are pure harmonic 0)
    T = 4.0
    res = floquet(lambda t: A, T)
    hill = hill_exponents(lambda t: A, T, n_harmonics=4)
    assert match_sets(res.multipliers, np.exp(lam * T)) < 1e-10
    assert match_sets(hill.info["hill_branch"], lam) < 1e-12
    assert branch_error(res, lam) < 1e-9
    assert np.all(np.abs(res.exponents.imag) <= np.pi / T + 1e-12)


def similarity_system(w=3.0):
    """x = P(t) z, z' = L z, P = expm(S sin wt) (period 2 pi / w, P(0) = P(T) = I):
    A(t) = P' P^-1 + P L P^-1 = w cos(wt) S + P L P^-1. Exponents: eig(L); Phi(T) = expm(L T)."""
    L = np.array([[-0.3, 2.0, 0.0], [-1.0, -0.5, 0.4], [0.0, 0.0, -1.5]])
    S = np.array([[0.2, -0.7, 0.3], [0.5, 0.1, -0.4], [0.3, 0.6, -0.2]])

    def A(t):
        P = sla.expm(S * np.sin(w * t))
        return w * np.cos(w * t) * S + P @ L @ np.linalg.inv(P)

    return A, L, 2 * np.pi / w


def test_periodic_similarity_exact_exponents():
    A, L, T = similarity_system()
    assert np.abs(A(0.3) - A(1.1)).max() > 0.5  # genuinely time-varying
    res = floquet(A, T)
    assert np.allclose(res.monodromy, sla.expm(L * T), atol=1e-10)
    lam = np.linalg.eigvals(L)
    assert branch_error(res, lam) < 1e-10
    assert res.stable and res.method == "integrate"
    # start time does not matter (similar monodromy matrices)
    res2 = floquet(A, T, t0=0.77)
    assert match_sets(res2.multipliers, res.multipliers) < 1e-10
    # Hill: A has all harmonics (expm of a sine) but they decay fast
    hill = hill_exponents(A, T, n_harmonics=12, n_samples=64)
    assert match_sets(hill.multipliers, res.multipliers) < 1e-9
    # Magnus: fourth order -- halving the step divides the error by ~16
    err = []
    for n in (40, 80):
        phi, stats = monodromy(A, T, method="magnus", n_steps=n)
        err.append(np.abs(phi - sla.expm(L * T)).max())
        assert stats["n_steps"] == n
    assert 11 < err[0] / err[1] < 22
    # the steps on several threads: the same product, in the same order, bit for bit
    phi1, _ = monodromy(A, T, method="magnus", n_steps=40)
    phi3, stats3 = monodromy(A, T, method="magnus", n_steps=40, workers=3)
    assert np.array_equal(phi1, phi3) and stats3["workers"] == 3
    assert np.array_equal(floquet(A, T, method="magnus", n_steps=40, workers=2).multipliers,
                          floquet(A, T, method="magnus", n_steps=40).multipliers)
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        monodromy(A, T, method="magnus", n_steps=4, workers=0)


def test_resolution_floor_of_the_monodromy_route():
    # A fast decaying mode (-500 1/s, like a noncirculatory aerodynamic state) over one rotor
    # revolution (T = 2 pi / 27 s): its multiplier exp(-116) ~ 1e-51 is below eps ||Phi||, so the
    # monodromy route cannot resolve it -- flagged; harmonic balance gets it.
    T = 2 * np.pi / 27.0
    A = np.diag([-0.5, -2.0, -500.0])
    A[0, 1] = 3.0
    res = floquet(lambda t: A, T)
    assert res.reliable.tolist() == [True, True, False]
    # an implicit integrator (exact sparse Jacobian) agrees on what it resolves
    rad = floquet(lambda t: A, T, integrator="Radau", rtol=1e-10, atol=1e-12)
    assert np.allclose(rad.multipliers[:2], res.multipliers[:2], rtol=1e-8)
    assert res.info["floor"] < -100.0  # ~ ln(eps) / T = -36 / 0.233
    assert np.allclose(np.sort(res.exponents.real)[1:], [-2.0, -0.5], rtol=1e-9)
    hill = hill_exponents(lambda t: A, T, n_harmonics=3)
    assert np.allclose(np.sort(hill.info["hill_branch"].real), [-500.0, -2.0, -0.5], rtol=1e-12)


def test_exponent_helpers_and_errors():
    lam = exponents_from_multipliers([np.exp(-0.2 + 0.5j), -1.0], 1.0)
    assert lam[0] == pytest.approx(-0.2 + 0.5j) and lam[1] == pytest.approx(1j * np.pi)
    with pytest.raises(ValueError, match="period"):
        floquet(lambda t: np.eye(2), -1.0)
    with pytest.raises(ValueError, match="square"):
        floquet(lambda t: np.ones((2, 3)), 1.0)
    with pytest.raises(ValueError, match="method"):
        floquet(lambda t: np.eye(2), 1.0, method="shooting")


def test_match_exponents_modulo_the_branch_spacing():
    # exponents = poles shifted by i k Omega (k up to +-3), shuffled, with a small real offset:
    # the pairing undoes the shuffle and the shifts, and keeps the real offset exactly
    w = 27.0
    poles = np.array([-0.1 + 0.3j, -0.1 - 0.3j, -5.0, -2.0 + 40.0j, -2.0 - 40.0j, -60.0 + 0.0j])
    k = np.array([1, -2, 3, 0, -1, 2])
    offset = np.array([1e-3, 1e-3, -2e-3, 5e-4, 5e-4, 0.0])
    lam = poles + offset + 1j * k * w
    perm = np.array([4, 0, 5, 2, 1, 3])
    mt = match_exponents(lam[perm], poles, w)
    assert np.array_equal(perm[mt.index], np.arange(poles.size))
    assert np.allclose(mt.difference, offset, atol=1e-12)
    assert mt.max_real_difference == pytest.approx(2e-3, rel=1e-9)
    assert np.allclose(mt.exponents, poles + offset, atol=1e-12)
    # select restricts the pool; too few exponents is an error
    sel = np.ones(6, bool)
    sel[np.flatnonzero(perm == 5)] = False
    part = match_exponents(lam[perm], poles[:5], w, select=sel)
    assert 5 not in perm[part.index] and part.max_difference < 3e-3
    with pytest.raises(ValueError, match="only 5"):
        match_exponents(lam[perm], poles, w, select=sel)
    with pytest.raises(ValueError, match="frequency"):
        match_exponents(lam, poles, 0.0)
    # against a Floquet result of a constant system: exponents are its eigenvalues modulo i Omega
    A = np.array([[-0.5, 20.0], [-20.0, -0.5]])
    res = floquet(lambda t: A, 2 * np.pi / w)
    assert match_exponents(res.exponents, np.linalg.eigvals(A), res.frequency).max_difference < 1e-9
