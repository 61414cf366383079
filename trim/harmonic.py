"""Harmonic balance (Galerkin) machinery, model-independent.

A periodic motion ``x(psi)`` of period ``2 pi`` in the azimuth ``psi = Omega t`` [rad] is
approximated by the truncated Fourier series of the seed paper, Eq. (14)::

    x(psi) ~ x_0 + sum_{k=1..H} (x_kc cos k psi + x_ks sin k psi)

and the unknowns are its coefficients, ordered as Eq. (15)::

    c = [x_0, x_1c, ..., x_Hc, x_1s, ..., x_Hs]          (K = 2H + 1 coefficients)

For a vector of ``M`` components the ordering is *coefficient-major* exactly as Eq. (15) with
vectors: the first ``M`` entries are the mean vector ``x_0``, the next ``M`` are ``x_1c``, and so on.
Equivalently the flat vector is ``vec(C)`` (column-major) of the matrix ``C`` of shape ``(M, K)``
whose column ``j`` is the coefficient vector of basis function ``j``; that is what
``ca.reshape(c, M, K)`` returns, so no index bookkeeping is needed in the graph.

The residual ``r(x, x_dot, x_ddot, psi, p)`` of one azimuth is evaluated on a uniform grid with
ONE ``map`` call, the grid values being constant matrices times the coefficients, and projected on
``1, cos k psi, sin k psi`` (Galerkin, Eq. 17) with exact trapezoidal weights. The inner/outer
elimination of Eqs. (12)-(22) is :func:`eliminate_linear`; the solvers are :func:`solve_newton`
(CasADi ``rootfinder``) and :func:`solve_ipopt` (CasADi ``nlpsol``). Formulas, the aliasing rule
and the verification are in ``docs/harmonic_balance.md``.

References
----------
- Seed paper: "Effects of unsteady aerodynamics on the flight dynamics of an articulated rotor
  helicopter", section "Calculation of Trim State", Eqs. (12)-(22).
- J. P. Boyd, *Chebyshev and Fourier Spectral Methods*, 2nd ed., Dover 2001, ch. 4 and 11
  (trapezoidal rule on periodic grids, aliasing, the "3/2 rule" for quadratic nonlinearities).
- D. A. Peters, A. P. Izadpanah, "Helicopter trim by periodic shooting with Newton-Raphson
  iteration", Proc. 37th AHS Forum, 1981; D. A. Peters, J. Barwey, "A general theory of rotorcraft
  trim", Math. Problems in Engineering 2, 1996 (harmonic balance against shooting).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from helisym.model.interrupt import interruptible
from helisym.model.layout import Block, Layout

__all__ = [
    "default_n_points", "FourierBasis", "coefficient_layout", "HarmonicBalance",
    "build_harmonic_balance", "free_parameters", "LinearElimination", "eliminate_linear",
    "SolveResult", "ConvergenceError", "solve_newton", "solve_ipopt", "largest_components",
    "NewtonSolver",
]


# ---------------------------------------------------------------------------------------------
# Fourier basis
# ---------------------------------------------------------------------------------------------
def default_n_points(n_harmonics: int, degree: int = 3, explicit_harmonics: int = 3) -> int:
    """Number of azimuth points for which the discrete Galerkin projection is exact.

    If the residual ``r`` is a polynomial of degree ``degree`` in ``x, x', x''`` (each a
    trigonometric polynomial of degree ``H``) whose coefficients are trigonometric polynomials of
    degree ``explicit_harmonics`` in ``psi`` (e.g. ``mu sin psi``), then ``r cos k psi`` with
    ``k <= H`` has degree at most ``degree*H + explicit_harmonics + H``. The ``N``-point trapezoidal
    rule integrates ``exp(i j psi)`` exactly for ``|j| <= N - 1``, hence the rule::

        N >= (degree + 1) H + explicit_harmonics + 1

    With the defaults (cubic nonlinearity, explicit forcing up to 3/rev) ``N = 4H + 4``. For a
    non-polynomial residual (sines of pitch angles, square roots, tables) no finite ``N`` is exact;
    the aliasing error then decays with the spectral tail of ``r`` beyond harmonic ``N - H`` and
    the default leaves a margin of ``3H + 3`` harmonics (Boyd 2001, sec. 11.4).

    Parameters
    ----------
    n_harmonics : int
        Highest harmonic ``H`` of the unknown series (>= 0).
    degree : int, optional
        Polynomial degree of the nonlinearity to de-alias exactly (>= 1).
    explicit_harmonics : int, optional
        Highest harmonic of the explicit ``psi`` dependence of the residual (>= 0).

    Returns
    -------
    int
        ``(degree + 1) * H + explicit_harmonics + 1``, never less than ``2H + 1``.
    """
    if n_harmonics < 0 or degree < 1 or explicit_harmonics < 0:
        raise ValueError(f"default_n_points: need H >= 0, degree >= 1, explicit_harmonics >= 0; got "
                         f"H={n_harmonics}, degree={degree}, explicit_harmonics={explicit_harmonics}")
    return max((degree + 1) * n_harmonics + explicit_harmonics + 1, 2 * n_harmonics + 1)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class FourierBasis:
    """Truncated Fourier basis on a uniform azimuth grid (seed paper Eqs. 14-15, 17).

    Parameters
    ----------
    n_harmonics : int
        Highest harmonic ``H``; the series has ``K = 2H + 1`` coefficients per component.
    n_points : int, optional
        Number ``N`` of azimuth points ``psi_i = 2 pi i / N``, ``i = 0..N-1`` [rad]. Default
        :func:`default_n_points` ``(H) = 4H + 4`` (exact Galerkin projection of cubic residuals
        with explicit forcing up to 3/rev). Must be ``>= 2H + 1``, the least for which the
        projection of a synthesized series returns its coefficients.

    Notes
    -----
    Basis functions, in the order of Eq. (15): ``phi_0 = 1``, ``phi_k = cos k psi``,
    ``phi_{H+k} = sin k psi`` (``k = 1..H``). Matrices (numpy, read-only):

    - ``synthesis`` ``E`` (N, K): ``E[i, j] = phi_j(psi_i)``; grid values ``x = E c``.
    - ``derivative`` ``D`` (K, K): coefficients of ``d/dpsi``; ``D[k, H+k] = k``,
      ``D[H+k, k] = -k``. ``derivative2 = D @ D = diag(0, -k^2, -k^2)``.
    - ``projection`` ``P`` (K, N): ``P = diag(1/(2 pi), 1/pi, ..., 1/pi) E^T W`` with
      ``W = diag(2 pi / N)`` the trapezoidal weights, i.e. ``P[0] = 1/N``,
      ``P[k] = (2/N) cos k psi_i``, ``P[H+k] = (2/N) sin k psi_i``: the discrete form of
      ``(1/2pi) int r``, ``(1/pi) int r cos k psi``, ``(1/pi) int r sin k psi`` (Eq. 17 scaled so
      that the Galerkin residual is the Fourier coefficient of ``r``, in the units of ``r``).
      ``P @ E = I`` exactly for ``N >= 2H + 1``.
    """

    n_harmonics: int
    n_points: int | None = None

    def __post_init__(self):
        H = int(self.n_harmonics)
        if H < 0 or H != self.n_harmonics:
            raise ValueError(f"FourierBasis: n_harmonics must be an integer >= 0, got {self.n_harmonics!r}")
        object.__setattr__(self, "n_harmonics", H)
        N = default_n_points(H) if self.n_points is None else int(self.n_points)
        if N < 2 * H + 1:
            raise ValueError(f"FourierBasis: n_points={N} < 2H+1={2 * H + 1}; the grid cannot represent "
                             f"{H} harmonics (projection of a synthesized series would not be exact)")
        object.__setattr__(self, "n_points", N)

    # -- sizes and grid ----------------------------------------------------------------------
    @property
    def n_coefficients(self) -> int:
        """``K = 2H + 1``."""
        return 2 * self.n_harmonics + 1

    @cached_property
    def psi(self) -> np.ndarray:
        """Azimuth grid ``psi_i = 2 pi i / N`` [rad], shape (N,)."""
        return _frozen(2.0 * np.pi * np.arange(self.n_points) / self.n_points)

    @cached_property
    def weights(self) -> np.ndarray:
        """Trapezoidal quadrature weights ``2 pi / N`` [rad], shape (N,).

        Exact for ``int_0^{2pi} exp(i j psi) dpsi`` with ``|j| <= N - 1``.
        """
        return _frozen(np.full(self.n_points, 2.0 * np.pi / self.n_points))

    @cached_property
    def labels(self) -> tuple[str, ...]:
        """Coefficient tags in Eq. (15) order: ``('0', '1c', ..., 'Hc', '1s', ..., 'Hs')``."""
        H = self.n_harmonics
        return ("0",) + tuple(f"{k}c" for k in range(1, H + 1)) + tuple(f"{k}s" for k in range(1, H + 1))

    # -- matrices ----------------------------------------------------------------------------
    def matrix_at(self, psi, derivative: int = 0) -> np.ndarray:
        """Basis (or its ``d^m/dpsi^m``) evaluated at arbitrary azimuths.

        Parameters
        ----------
        psi : array_like
            Azimuths [rad].
        derivative : int, optional
            Order ``m >= 0`` of the azimuth derivative.

        Returns
        -------
        numpy.ndarray
            Shape ``(len(psi), K)``; ``values = matrix_at(psi, m) @ c``.
        """
        psi = np.atleast_1d(np.asarray(psi, dtype=float))
        H = self.n_harmonics
        k = np.arange(1, H + 1)
        E = np.empty((psi.size, self.n_coefficients))
        E[:, 0] = 1.0
        E[:, 1:H + 1] = np.cos(np.outer(psi, k))
        E[:, H + 1:] = np.sin(np.outer(psi, k))
        if derivative:
            E = E @ np.linalg.matrix_power(self.derivative, int(derivative))
        return E

    @cached_property
    def synthesis(self) -> np.ndarray:
        """``E`` (N, K): grid values from coefficients, ``x(psi_i) = (E c)_i``."""
        return _frozen(self.matrix_at(self.psi))

    @cached_property
    def derivative(self) -> np.ndarray:
        """``D`` (K, K): coefficients of ``dx/dpsi`` are ``D c`` [1/rad]."""
        H = self.n_harmonics
        D = np.zeros((self.n_coefficients, self.n_coefficients))
        for k in range(1, H + 1):          # constant-matrix construction, not a graph loop
            D[k, H + k] = k                # (a cos + b sin)' = k b cos - k a sin
            D[H + k, k] = -k
        return _frozen(D)

    @cached_property
    def derivative2(self) -> np.ndarray:
        """``D^2`` (K, K) = ``diag(0, -k^2, -k^2)``: coefficients of ``d2x/dpsi2`` [1/rad^2]."""
        return _frozen(self.derivative @ self.derivative)

    @cached_property
    def synthesis_d(self) -> np.ndarray:
        """``E D`` (N, K): grid values of ``dx/dpsi``."""
        return _frozen(self.synthesis @ self.derivative)

    @cached_property
    def synthesis_dd(self) -> np.ndarray:
        """``E D^2`` (N, K): grid values of ``d2x/dpsi2``."""
        return _frozen(self.synthesis @ self.derivative2)

    @cached_property
    def projection(self) -> np.ndarray:
        """``P`` (K, N): Galerkin projection, the discrete Eq. (17) normalized to Fourier coefficients."""
        scale = np.full(self.n_coefficients, 1.0 / np.pi)
        scale[0] = 1.0 / (2.0 * np.pi)
        return _frozen(scale[:, None] * self.synthesis.T * self.weights[None, :])

    # -- numpy / CasADi helpers ----------------------------------------------------------------
    def as_matrix(self, c, n_components: int | None = None):
        """Flat coefficient-major vector (Eq. 15) -> matrix ``C`` (M, K), numpy or CasADi."""
        K = self.n_coefficients
        if isinstance(c, (ca.SX, ca.MX, ca.DM)):
            if c.shape[1] != 1:
                return c
            M = c.numel() // K if n_components is None else n_components
            return ca.reshape(c, M, K)
        c = np.asarray(c, dtype=float)
        if c.ndim == 2:
            return c
        M = c.size // K if n_components is None else n_components
        if M * K != c.size:
            raise ValueError(f"coefficient vector of size {c.size} is not a multiple of K={K}")
        return c.reshape((M, K), order="F")

    def as_flat(self, C):
        """Matrix ``C`` (M, K) -> flat coefficient-major vector (Eq. 15)."""
        if isinstance(C, (ca.SX, ca.MX, ca.DM)):
            return ca.vec(C)
        return np.asarray(C, dtype=float).ravel(order="F")

    def grid_values(self, c, derivative: int = 0, n_components: int | None = None):
        """Values on the grid, ``C E^T`` (M, N), of ``x`` or of ``d^m x/dpsi^m``.

        Works on numpy arrays and on CasADi expressions (the matrices enter as ``DM`` constants).
        """
        mats = {0: self.synthesis, 1: self.synthesis_d, 2: self.synthesis_dd}
        E = mats[derivative] if derivative in mats else self.matrix_at(self.psi, derivative)
        C = self.as_matrix(c, n_components)
        if isinstance(C, (ca.SX, ca.MX, ca.DM)):
            return ca.mtimes(C, ca.DM(E.T))
        return C @ E.T

    def galerkin(self, values):
        """Galerkin projection of grid values ``R`` (M, N) -> coefficient matrix ``R P^T`` (M, K)."""
        if isinstance(values, (ca.SX, ca.MX, ca.DM)):
            return ca.mtimes(values, ca.DM(self.projection.T))
        R = np.asarray(values, dtype=float)
        return (R.reshape(1, -1) if R.ndim == 1 else R) @ self.projection.T

    def project(self, values) -> np.ndarray:
        """Galerkin projection returned as the flat coefficient-major vector (numpy)."""
        return self.as_flat(np.asarray(self.galerkin(values)))

    def evaluate(self, c, psi, derivative: int = 0, n_components: int | None = None) -> np.ndarray:
        """Series (or its azimuth derivative) at arbitrary azimuths, shape (M, len(psi))."""
        C = self.as_matrix(np.asarray(c, dtype=float), n_components)
        return C @ self.matrix_at(psi, derivative).T


def coefficient_layout(basis: FourierBasis, names: Sequence[str], unit: str | Sequence[str] = "1",
                       group: str = "") -> Layout:
    """Named :class:`~helisym.model.layout.Layout` of the Fourier unknowns (Eq. 15 order).

    One block per coefficient (``'0'``, ``'1c'``, ..., ``'Hs'``), each holding all components;
    element names are ``f"{name}_{tag}"`` (e.g. ``beta_1c``).

    Parameters
    ----------
    basis : FourierBasis
    names : sequence of str
        Component names (the ``M`` states).
    unit : str or sequence of str
        Units of the components (the coefficients share them).
    group : str
        Group label of every element.
    """
    units = unit if isinstance(unit, str) else tuple(unit)
    return Layout([Block(tag, tuple(f"{n}_{tag}" for n in names), units, group) for tag in basis.labels])


# ---------------------------------------------------------------------------------------------
# Harmonic-balance residual
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HarmonicBalance:
    """Galerkin residual of the Fourier coefficients of a periodic motion.

    Attributes
    ----------
    basis : FourierBasis
    n_states : int
        ``n``, size of ``x`` at one azimuth.
    n_params : int
        Size of the parameter vector ``p``.
    n_equations : int
        Size of the residual at one azimuth (``n`` for a square system).
    residual : casadi.Function
        ``(c[n K], p, omega) -> (res[m K], r_grid[m x N])``; ``res`` is the flat coefficient-major
        Galerkin residual (units of ``r``), ``r_grid`` the residual at the grid points.
    pointwise : casadi.Function
        The one-azimuth residual ``r`` it was built from.
    """

    basis: FourierBasis
    n_states: int
    n_params: int
    n_equations: int
    residual: ca.Function
    pointwise: ca.Function = field(repr=False)

    @property
    def n_unknowns(self) -> int:
        """Number of Fourier unknowns: states times ``2H + 1`` coefficients."""
        return self.n_states * self.basis.n_coefficients

    def __call__(self, c, p=(), omega: float = 1.0) -> np.ndarray:
        """Numeric Galerkin residual (flat, coefficient-major)."""
        args = [ca.DM(np.asarray(c, float)), _dm(p, self.n_params), ca.DM(omega)]
        return np.asarray(self.residual.call(args)[0]).ravel()

    def states_on_grid(self, c, omega: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``x``, ``x_dot = Omega x'`` and ``x_ddot = Omega^2 x''`` on the grid, each (n, N).

        Parameters
        ----------
        c : array_like
            Flat coefficients (Eq. 15 order).
        omega : float
            Rotor speed ``Omega`` [rad/s].
        """
        b = self.basis
        return (b.grid_values(c, 0, self.n_states), omega * b.grid_values(c, 1, self.n_states),
                omega ** 2 * b.grid_values(c, 2, self.n_states))

    def coefficient_indices(self, components) -> np.ndarray:
        """Flat indices (Eq. 15 order) of all coefficients of the given state components.

        Parameters
        ----------
        components : array_like of int, shape (S, L) or (L,)
            State indices, one row per decoupled block (e.g. the 8 unsteady states of a station).

        Returns
        -------
        numpy.ndarray of int, shape (S, L*K)
            Row ``s`` lists index ``h*n + j`` for every harmonic ``h`` and component ``j`` of row
            ``s``, ordered by harmonic then component (the block layout of Eq. 20).
        """
        comp = np.atleast_2d(np.asarray(components, dtype=int))
        h = np.arange(self.basis.n_coefficients)
        return (h[None, :, None] * self.n_states + comp[:, None, :]).reshape(comp.shape[0], -1)

    def eliminate(self, components, **kwargs) -> "LinearElimination":
        """Inner/outer split with the given state components as inner unknowns (Eqs. 12, 18-22).

        The residual rows of those components must be linear in their values and derivatives for
        fixed other states (checked structurally on the one-azimuth residual, which is cheap and
        exact, then :func:`eliminate_linear` is called without its own check).

        Parameters
        ----------
        components : array_like of int, shape (S, L)
            State indices of the inner unknowns, one row per decoupled block (airfoil station).
        **kwargs
            Passed to :func:`eliminate_linear` (``linear_solver``, ``derivatives``, ``name``).
        """
        comp = np.atleast_2d(np.asarray(components, dtype=int))
        if self.n_equations != self.n_states:
            raise ValueError("eliminate: the system is not square")
        r = self.pointwise
        try:
            re = r.expand() if r.is_a("MXFunction") else r
        except RuntimeError as exc:
            raise ValueError(f"eliminate: cannot expand {r.name()!r} for the linearity check; call "
                             "eliminate_linear(..., check_linearity=False) and use linearity_defect()") from exc
        args = [ca.SX.sym(f"a{i}", r.sparsity_in(i)) for i in range(5)]
        idx = comp.ravel().tolist()
        wrt = ca.vertcat(args[0][idx], args[1][idx], args[2][idx])
        A = ca.jacobian(re.call(args)[0][idx], wrt)
        if ca.jacobian_sparsity(ca.vec(A), wrt).nnz():
            raise ValueError("eliminate: the residual of the inner components is not linear in their "
                             "values and derivatives")
        blocks = self.coefficient_indices(comp)
        return eliminate_linear(self.residual, blocks, check_linearity=False, **kwargs)

    def solve(self, c0, p=(), omega: float = 1.0, method: str = "newton", **kwargs) -> "SolveResult":
        """Solve ``res(c) = 0`` by ``'newton'``/``'kinsol'`` (:func:`solve_newton`) or ``'ipopt'``."""
        args = (_dm(p, self.n_params), float(omega))
        if method == "ipopt":
            return solve_ipopt(self.residual, c0, *args, **kwargs)
        return solve_newton(self.residual, c0, *args, method=method, **kwargs)


def _dm(p, n: int) -> ca.DM:
    arr = np.atleast_1d(np.asarray(p, dtype=float)).ravel()
    if arr.size != n:
        raise ValueError(f"parameter vector of size {arr.size}; expected {n}")
    return ca.DM(arr)


def build_harmonic_balance(r: ca.Function, basis: FourierBasis, *, name: str = "hb_residual",
                           expand: bool = False, parallelization: str = "serial") -> HarmonicBalance:
    """Galerkin residual of Fourier coefficients from a one-azimuth residual (Eqs. 14-17).

    With ``C = reshape(c, n, K)`` and ``psi = Omega t``::

        X   = C E^T                     (n, N)  x(psi_i)
        Xd  = Omega   C (E D)^T         (n, N)  dx/dt = Omega dx/dpsi          [x units/s]
        Xdd = Omega^2 C (E D^2)^T       (n, N)  d2x/dt2 = Omega^2 d2x/dpsi2     [x units/s^2]
        Rg  = r.map(N)(X, Xd, Xdd, psi_row, p)  (m, N)  ONE mapped call
        res = vec(Rg P^T)               (m K)   Galerkin coefficients of r

    Parameters
    ----------
    r : casadi.Function
        ``r(x[n], x_dot[n], x_ddot[n], psi[1], p[n_p]) -> residual[m]`` at one azimuth, time
        derivatives with respect to ``t`` [s]; further outputs are ignored. A first-order
        system simply ignores ``x_ddot``.
    basis : FourierBasis
    name : str
        Name of the built Function.
    expand : bool
        Expand the result to SX (faster evaluation for small residuals; needs an SX-expandable ``r``).
    parallelization : {'serial', 'openmp', 'thread'}
        Passed to ``Function.map``.

    Returns
    -------
    HarmonicBalance
        Holding the Function ``(c, p, omega [rad/s]) -> (res, r_grid)``.
    """
    if r.n_in() != 5:
        raise ValueError(f"residual {r.name()!r} has {r.n_in()} inputs; expected "
                         "(x, x_dot, x_ddot, psi, p)")
    n = r.size1_in(0)
    for i, what in ((1, "x_dot"), (2, "x_ddot")):
        if r.size1_in(i) != n or r.size2_in(i) != 1:
            raise ValueError(f"residual {r.name()!r}: input {what} has shape {r.size_in(i)}, expected ({n}, 1)")
    if r.numel_in(3) != 1:
        raise ValueError(f"residual {r.name()!r}: psi must be scalar, got shape {r.size_in(3)}")
    n_p = r.numel_in(4)
    m = r.numel_out(0)
    K, N = basis.n_coefficients, basis.n_points

    c = ca.MX.sym("c", n * K)
    p = ca.MX.sym("p", n_p)
    omega = ca.MX.sym("omega")
    C = ca.reshape(c, n, K)
    X = ca.mtimes(C, ca.DM(basis.synthesis.T))
    Xd = omega * ca.mtimes(C, ca.DM(basis.synthesis_d.T))
    Xdd = omega ** 2 * ca.mtimes(C, ca.DM(basis.synthesis_dd.T))
    psi_row = ca.DM(basis.psi.reshape(1, -1))
    r1 = r if r.n_out() == 1 else ca.Function(f"{r.name()}_r", r.mx_in(), [r.call(r.mx_in())[0]])
    Rg = r1.map(N, parallelization)(X, Xd, Xdd, psi_row, p)
    res = ca.vec(ca.mtimes(Rg, ca.DM(basis.projection.T)))
    F = ca.Function(name, [c, p, omega], [res, Rg], ["c", "p", "omega"], ["res", "r_grid"])
    if expand:
        F = F.expand()
    return HarmonicBalance(basis=basis, n_states=n, n_params=n_p, n_equations=m, residual=F, pointwise=r1)


def free_parameters(F: ca.Function, free: Sequence[int], conditions: ca.Function, *,
                    name: str | None = None) -> ca.Function:
    """Turn some parameters of a residual into unknowns, with extra conditions (e.g. controls).

    Given ``F(z, p, *rest) -> (res, ...)`` and ``conditions(z, p, *rest) -> g`` with
    ``len(g) == len(free)``, returns ``G(w, p, *rest) -> vertcat(res, g)`` with
    ``w = [z; p[free]]``; the entries ``p[free]`` of the input ``p`` are ignored (overridden by
    ``w``). This is how trim controls enter a harmonic-balance system with their equilibrium
    conditions (seed paper, outer loop: ``x_A`` with the 11 aircraft equations).
    """
    free = np.asarray(free, dtype=int).ravel()
    nz, n_p = F.numel_in(0), F.numel_in(1)
    if conditions.numel_out(0) != free.size:
        raise ValueError(f"conditions give {conditions.numel_out(0)} equations for {free.size} free parameters")
    w = ca.MX.sym("w", nz + free.size)
    ins = F.mx_in()
    p = ins[1]
    keep = np.setdiff1d(np.arange(n_p), free)
    # p_eff[free] = w[nz:], p_eff[keep] = p[keep], by one permutation of vertcat(p[keep], w_free)
    order = np.empty(n_p, dtype=int)
    order[keep] = np.arange(keep.size)
    order[free] = keep.size + np.arange(free.size)
    parts = ([p[keep.tolist()]] if keep.size else []) + [w[nz:]]
    p_eff = ca.vertcat(*parts)[order.tolist()]
    args = [w[:nz], p_eff] + ins[2:]
    out = ca.vertcat(F.call(args)[0], conditions.call(args)[0])
    return ca.Function(name or f"{F.name()}_free", [w] + ins[1:], [out],
                       ["w"] + [F.name_in(i) for i in range(1, F.n_in())], ["res"])


# ---------------------------------------------------------------------------------------------
# Inner/outer elimination (seed paper Eqs. 12, 18-22)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LinearElimination:
    """A square system reduced to its outer unknowns by exact elimination of linear inner ones.

    Attributes
    ----------
    residual : casadi.Function
        ``(z_outer, *params) -> (res_outer, z_inner)``: the outer equations evaluated at the exact
        inner solution; its Jacobian (by AD through the linear solves) is the total derivative of
        the implicit-function theorem, ``dR_o/dz_o - dR_o/dz_i A^-1 dR_i/dz_o``.
    outer, inner : numpy.ndarray of int
        Indices of the outer unknowns and of the inner unknowns (block-major, shape (S, b)).
    outer_equations, inner_equations : numpy.ndarray of int
        Residual rows kept in the outer problem and rows solved for the inner unknowns (S, b).
    n_total : int
        Size of the full unknown vector.
    inner_system : casadi.Function
        ``(z_outer, z_inner, *params) -> (R_i, A)``: inner equations and their matrix.
    """

    residual: ca.Function
    outer: np.ndarray
    inner: np.ndarray
    outer_equations: np.ndarray
    inner_equations: np.ndarray
    n_total: int
    inner_system: ca.Function = field(repr=False)

    @property
    def n_blocks(self) -> int:
        """Number of independent inner blocks (e.g. unsteady stations)."""
        return self.inner.shape[0]

    @property
    def block_size(self) -> int:
        """Unknowns per inner block."""
        return self.inner.shape[1]

    def inner_solution(self, z_outer, *params) -> np.ndarray:
        """Exact inner unknowns (block-major flat) for given outer unknowns."""
        return np.asarray(self.residual(z_outer, *params)[1]).ravel()

    def assemble(self, z_outer, z_inner=None, *params) -> np.ndarray:
        """Full unknown vector from the outer part (inner part solved if not given)."""
        if z_inner is None:
            z_inner = self.inner_solution(z_outer, *params)
        z = np.empty(self.n_total)
        z[self.outer] = np.asarray(z_outer, dtype=float).ravel()
        z[self.inner.ravel()] = np.asarray(z_inner, dtype=float).ravel()
        return z

    def linearity_defect(self, z_outer, *params, scale: float = 1.0, seed: int = 0) -> float:
        """``max |R_i(z_o, z_i) - R_i(z_o, 0) - A z_i|`` at a random ``z_i`` of size ``scale``.

        Zero to rounding if the inner equations are linear in the inner unknowns (a numeric check
        for residuals that cannot be expanded to SX).
        """
        zi = scale * np.random.default_rng(seed).standard_normal(self.inner.size)
        r1, _ = self.inner_system(z_outer, zi, *params)
        r0, A0 = self.inner_system(z_outer, np.zeros(self.inner.size), *params)
        return float(np.max(np.abs(np.asarray(r1 - r0 - ca.mtimes(A0, ca.DM(zi))))))

    def split(self, z) -> tuple[np.ndarray, np.ndarray]:
        """Full vector -> (outer, inner block-major)."""
        z = np.asarray(z, dtype=float).ravel()
        return z[self.outer], z[self.inner.ravel()]


def eliminate_linear(F: ca.Function, inner_blocks, *, equation_blocks=None, linear_solver: str | None = None,
                     derivatives: str = "implicit", check_linearity: bool = True,
                     name: str | None = None) -> LinearElimination:
    """Eliminate unknowns in which the residual is linear, inside the CasADi graph (Eqs. 12, 18-22).

    Partition ``z = (z_o, z_i)`` (Eq. 12). For fixed ``z_o`` the inner equations are linear,
    ``R_i(z_o, z_i) = A(z_o) z_i - b(z_o)``, with ``A = dR_i/dz_i`` and ``b = -R_i(z_o, 0)``
    (for unsteady airfoil states ``x_dot = A x + B u(z_o)``, Eq. 21). The exact inner solution
    ``z_i*(z_o) = A^-1 b`` is built as a linear-solve node, so the outer residual
    ``R_o(z_o, z_i*(z_o))`` is the paper's inner/outer residual (steps 1-3 of its trim procedure)
    and its AD Jacobian is exact. When the inner unknowns decouple in ``S`` blocks of size ``b``
    (one per airfoil station, Eq. 22: "R separate smaller systems"), ``A`` is block diagonal; the
    blocks are gathered into one ``b x S b`` matrix by a single constant (sparse) product and solved
    by ONE mapped ``b x b`` solve.

    Two ways to differentiate ``z_i*``:

    - ``'implicit'`` (default): implicit-function theorem,
      ``dz_i*/dz_o = -A^-1 dR_i/dz_o |_(z_o, z_i*)``, built as
      ``z_i* = zbar - Abar^-1 R_i(z_o, zbar)`` with ``zbar = A^-1 b`` and ``Abar = A`` frozen by
      ``ca.stop_diff`` (the value is ``zbar`` plus one step of iterative refinement). Only first
      derivatives of the residual are needed; second derivatives of ``z_i*`` are approximate
      (IPOPT then works with an inexact Hessian of the Lagrangian; Newton is unaffected).
    - ``'through_solve'``: AD through ``A(z_o)^-1 b(z_o)``; exact to every order but it needs
      ``dA/dz_o``, i.e. second derivatives of the residual (about 6 times the Jacobian cost on the
      coupled test problem of ``tests/trim/test_harmonic.py``).

    Parameters
    ----------
    F : casadi.Function
        ``F(z, *params) -> (res, ...)`` with ``len(res) == len(z)``.
    inner_blocks : array_like of int, shape (S, b) or (n_i,)
        Indices in ``z`` of the inner unknowns, one row per decoupled block (a 1-D array is one
        block, solved as a single sparse system).
    equation_blocks : array_like of int, optional
        Rows of ``res`` solved for each block, same shape; default ``inner_blocks`` (harmonic
        balance pairs equation and unknown of the same component and harmonic).
    linear_solver : str, optional
        CasADi linear solver plugin: default ``'lapacklu'`` (dense) for mapped blocks, ``'qr'``
        (sparse) for a single block.
    derivatives : {'implicit', 'through_solve'}
        How the derivatives of the inner solution are built (see above).
    check_linearity : bool
        Check structurally that ``dR_i/dz_i`` does not depend on ``z_i`` (raise otherwise); done
        on the SX expansion of ``F`` (:meth:`HarmonicBalance.eliminate` checks the one-azimuth
        residual instead, which is far cheaper).
    name : str, optional

    Returns
    -------
    LinearElimination

    Raises
    ------
    ValueError
        If the inner equations are not (structurally) linear in the inner unknowns, or a block is
        coupled to another block.
    """
    n = F.numel_in(0)
    if F.numel_out(0) != n:
        raise ValueError(f"eliminate_linear: residual of size {F.numel_out(0)} for {n} unknowns (not square)")
    inner = np.atleast_2d(np.asarray(inner_blocks, dtype=int))
    eqs = inner if equation_blocks is None else np.atleast_2d(np.asarray(equation_blocks, dtype=int))
    if eqs.shape != inner.shape:
        raise ValueError(f"equation_blocks shape {eqs.shape} differs from inner_blocks shape {inner.shape}")
    for what, idx in (("inner unknowns", inner), ("inner equations", eqs)):
        if np.unique(idx).size != idx.size or idx.min() < 0 or idx.max() >= n:
            raise ValueError(f"eliminate_linear: {what} must be distinct indices in [0, {n})")
    S, b = inner.shape
    outer = np.setdiff1d(np.arange(n), inner.ravel())
    outer_eq = np.setdiff1d(np.arange(n), eqs.ravel())

    zo = ca.MX.sym("z_outer", outer.size)
    zi = ca.MX.sym("z_inner", S * b)
    params = F.mx_in()[1:]
    pos = np.empty(n, dtype=int)                      # z = vertcat(zo, zi)[pos]
    pos[outer] = np.arange(outer.size)
    pos[inner.ravel()] = outer.size + np.arange(S * b)
    z = ca.vertcat(zo, zi)[pos.tolist()]
    res = F.call([z] + params)[0]
    Ri = res[eqs.ravel().tolist()]
    A = ca.jacobian(Ri, zi)
    if check_linearity and not _structurally_linear(F, eqs.ravel(), inner.ravel()):
        raise ValueError("eliminate_linear: the inner equations are not linear in the inner unknowns "
                         "(dR_i/dz_i depends on z_i)")
    rows, cols = A.sparsity().get_triplet()
    rows, cols = np.asarray(rows), np.asarray(cols)
    bad = np.flatnonzero(rows // b != cols // b)
    if bad.size:
        k = bad[0]
        raise ValueError(f"eliminate_linear: inner block {rows[k] // b} is coupled to block {cols[k] // b} "
                         f"(equation {eqs.ravel()[rows[k]]} depends on unknown {inner.ravel()[cols[k]]})")
    if linear_solver is None:   # dense LAPACK LU on small dense blocks, sparse QR on one big system
        linear_solver = "qr" if S == 1 else "lapacklu"
    fA = ca.Function("inner_linear", [zo, zi] + params, [Ri, A])
    fR = ca.Function("inner_residual", [zo, zi] + params, [Ri])
    Ri0, A0 = fA(zo, ca.DM.zeros(S * b), *params)
    if S == 1:
        def solve(Amat, rhs):
            return ca.solve(Amat, rhs, linear_solver)
        Ablk = A0
    else:
        gather = ca.repmat(ca.DM.eye(b), 1, S)          # (b, S b) sparse: stacks the diagonal blocks
        Ablk = ca.mtimes(gather, A0)                     # (b, S b), column s*b+j = block s column j
        As, bs = ca.MX.sym("A", b, b), ca.MX.sym("b", b)
        block_solve = ca.Function("block_solve", [As, bs], [ca.solve(As, bs, linear_solver)]).map(S)

        def solve(Amat, rhs):
            return ca.vec(block_solve(Amat, ca.reshape(rhs, b, S)))
    if derivatives == "through_solve":
        zi_star = solve(Ablk, -Ri0)
    elif derivatives == "implicit":
        # value: the linear solution, refined once; derivative: implicit-function theorem,
        # dz_i/dz_o = -A^-1 dR_i/dz_o at the solution (first order only, no d A/dz_o needed)
        zbar = ca.stop_diff(solve(Ablk, -Ri0), 1)
        Abar = ca.stop_diff(Ablk, 1)
        zi_star = zbar - solve(Abar, fR(zo, zbar, *params))
    else:
        raise ValueError(f"derivatives must be 'implicit' or 'through_solve', got {derivatives!r}")
    zfull = ca.vertcat(zo, zi_star)[pos.tolist()]
    Ro = F.call([zfull] + params)[0][outer_eq.tolist()]
    names_in = ["z_outer"] + [F.name_in(i) for i in range(1, F.n_in())]
    G = ca.Function(name or f"{F.name()}_outer", [zo] + params, [Ro, zi_star], names_in, ["res", "z_inner"])
    return LinearElimination(residual=G, outer=outer, inner=inner, outer_equations=outer_eq,
                             inner_equations=eqs, n_total=n, inner_system=fA)


def _structurally_linear(F: ca.Function, rows, cols) -> bool:
    """True if ``F(z)[0][rows]`` is structurally linear in ``z[cols]`` (checked on the SX expansion).

    MX sparsity propagation through calls of Jacobian functions is conservative, so the check is
    made on ``F.expand()``; a Function that cannot be expanded raises, asking for
    ``check_linearity=False`` (then use :meth:`LinearElimination.linearity_defect`).
    """
    try:
        Fe = F.expand() if F.is_a("MXFunction") else F
    except RuntimeError as exc:
        raise ValueError(f"eliminate_linear: cannot expand {F.name()!r} to SX for the structural linearity "
                         "check; pass check_linearity=False and verify with linearity_defect()") from exc
    z = ca.SX.sym("z", F.sparsity_in(0))
    args = [z] + [ca.SX.sym(f"a{i}", F.sparsity_in(i)) for i in range(1, F.n_in())]
    zc = z[[int(c) for c in cols]]
    A = ca.jacobian(Fe.call(args)[0][[int(r) for r in rows]], zc)
    return ca.jacobian_sparsity(ca.vec(A), zc).nnz() == 0


# ---------------------------------------------------------------------------------------------
# Solvers
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SolveResult:
    """Solution of a square (or feasibility) nonlinear system.

    Attributes
    ----------
    x : numpy.ndarray
        Unknowns at the solution.
    residual : numpy.ndarray
        Residual at ``x`` (re-evaluated after the solver returned, never taken from the solver).
    max_residual : float
        ``max |residual|``, <= the requested tolerance.
    solver : str
        ``'newton'``, ``'kinsol'`` or ``'ipopt'``.
    status : str
        The solver's return status.
    iterations : int or None
        Newton/IPOPT iterations (``None`` where the plugin does not report them: KINSOL).
    n_residual : int
        Residual evaluations (line searches included).
    n_jacobian : int
        Jacobian evaluations.
    time_s : float
        Wall time of the solve [s] (construction of the solver excluded, see ``setup_s``).
    setup_s : float
        Wall time to build the solver [s].
    stats : dict
        The raw solver statistics.
    """

    x: np.ndarray
    residual: np.ndarray
    max_residual: float
    solver: str
    status: str
    iterations: int | None
    n_residual: int
    n_jacobian: int
    time_s: float
    setup_s: float
    stats: Mapping[str, Any] = field(default_factory=dict, repr=False)


class ConvergenceError(RuntimeError):
    """A solver failed; carries the status and the largest residual components.

    Attributes
    ----------
    solver, status : str
    x : numpy.ndarray
        The last iterate (NOT a solution).
    residual : numpy.ndarray
    worst : list of (int, str, float)
        The largest residual components as (index, label, value).
    iterations : int or None
        Iterations the solver made (``None`` where the plugin does not report them).
    """

    def __init__(self, solver: str, status: str, x, residual, labels: Sequence[str] | None = None,
                 tol: float | None = None, n_worst: int = 5, detail: str = "", iterations: int | None = None):
        self.solver, self.status = solver, status
        self.iterations = iterations
        self.x = np.asarray(x, dtype=float).ravel()
        self.residual = np.asarray(residual, dtype=float).ravel()
        self.worst = largest_components(self.residual, labels, n_worst)
        if not self.residual.size:
            self.max_residual = 0.0
        elif np.all(np.isfinite(self.residual)):
            self.max_residual = float(np.max(np.abs(self.residual)))
        else:
            self.max_residual = float("nan")
        comps = ", ".join(f"{lab}[{i}]={v:+.3e}" for i, lab, v in self.worst)
        tol_txt = f" (tolerance {tol:.1e})" if tol is not None else ""
        super().__init__(f"{solver} failed with status {status!r}: max |residual| = "
                         f"{self.max_residual:.3e}{tol_txt}; largest components: {comps}"
                         + (f"; {detail}" if detail else ""))


def largest_components(residual, labels: Sequence[str] | None = None, n: int = 5):
    """The ``n`` largest |residual| components as (index, label, value); NaNs first."""
    r = np.asarray(residual, dtype=float).ravel()
    key = np.where(np.isfinite(r), np.abs(r), np.inf)
    idx = np.argsort(-key, kind="stable")[:n]
    labs = labels if labels is not None else [f"r{i}" for i in range(r.size)]
    return [(int(i), str(labs[i]), float(r[i])) for i in idx]


class _Counter:
    def __init__(self):
        self.residual = 0
        self.jacobian = 0


class _CountedJacobian(ca.Callback):
    """Numeric Jacobian ``(z, res_nominal) -> dres/dz`` that counts its calls."""

    def __init__(self, name, jac: ca.Function, counter: _Counter, opts=None):
        ca.Callback.__init__(self)
        self._jac, self._counter = jac, counter
        self.construct(name, opts or {})

    def get_n_in(self):
        return self._jac.n_in()

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return self._jac.sparsity_in(i)

    def get_sparsity_out(self, i):
        return self._jac.sparsity_out(0)

    def eval(self, args):
        self._counter.jacobian += 1
        return [self._jac.call(args)[0]]


class _CountedResidual(ca.Callback):
    """Numeric residual ``z -> res`` that counts its calls and supplies its exact Jacobian."""

    def __init__(self, name, f: ca.Function, counter: _Counter):
        ca.Callback.__init__(self)
        self._f, self._counter = f, counter
        self._jac_cb = None
        # CasADi builds the solver's Jacobian from this callback's Jacobian in chunks of
        # max_num_dir directions (default 64); one chunk = one Jacobian evaluation per request.
        self.construct(name, {"max_num_dir": max(64, f.numel_in(0))})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return self._f.sparsity_in(0)

    def get_sparsity_out(self, i):
        return self._f.sparsity_out(0)

    def eval(self, args):
        self._counter.residual += 1
        return [self._f.call(args)[0]]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac_cb = _CountedJacobian(name + "_cb", self._f.jacobian(), self._counter)
        zs = ca.MX.sym("z", self._f.sparsity_in(0))
        rs = ca.MX.sym("r", self._f.sparsity_out(0))
        return ca.Function(name, [zs, rs], [self._jac_cb(zs, rs)], inames, onames, opts)


def _bind(F: ca.Function, args) -> ca.Function:
    """``z -> F(z, *args)[0]`` with the numeric parameters embedded."""
    if len(args) != F.n_in() - 1:
        raise ValueError(f"{F.name()} takes {F.n_in() - 1} parameter inputs, got {len(args)}")
    z = ca.MX.sym("z", F.sparsity_in(0))
    return ca.Function(f"{F.name()}_bound", [z], [F.call([z] + [ca.DM(np.asarray(a, float)) for a in args])[0]])


def _check_and_pack(solver, status, ok, x, G, tol, labels, iterations, counter, t_solve, t_setup, stats,
                    detail=""):
    res = np.asarray(G(ca.DM(x))).ravel()
    finite = bool(np.all(np.isfinite(res))) and bool(np.all(np.isfinite(x)))
    worst = float(np.max(np.abs(res))) if res.size and finite else (0.0 if finite else float("nan"))
    if not (ok and finite and worst <= tol):
        why = "" if ok else "solver reported failure"
        if ok and not finite:
            why = "solver reported success but the re-evaluated residual is not finite"
        elif ok:
            why = "solver reported success but the re-evaluated residual exceeds the tolerance"
        raise ConvergenceError(solver, status, x, res, labels, tol,
                               detail="; ".join(s for s in (why, detail) if s), iterations=iterations)
    return SolveResult(x=x, residual=res, max_residual=worst, solver=solver, status=status,
                       iterations=iterations, n_residual=counter.residual, n_jacobian=counter.jacobian,
                       time_s=t_solve, setup_s=t_setup, stats=dict(stats))


@interruptible()
def solve_newton(F: ca.Function, z0, *args, method: str = "newton", tol: float = 1e-10,
                 max_iter: int = 50, labels: Sequence[str] | None = None, count: bool = True,
                 options: Mapping[str, Any] | None = None) -> SolveResult:
    """Newton's method on ``F(z, *args)[0] = 0`` through ``ca.rootfinder`` (exact Jacobian by AD).

    Parameters
    ----------
    F : casadi.Function
        ``F(z, *params) -> (res, ...)``, square in ``z``.
    z0 : array_like
        Initial guess.
    *args
        Numeric values of the remaining inputs of ``F``.
    method : {'newton', 'kinsol'}
        CasADi's Newton (with line search) or SUNDIALS KINSOL (line search globalization).
    tol : float
        Acceptance tolerance on ``max |res|`` [units of res]; the residual is re-evaluated after
        the solve, and a solution is returned only if it passes.
    max_iter : int
    labels : sequence of str, optional
        Names of the residual components for error messages.
    count : bool
        Count residual/Jacobian evaluations (wraps the numeric residual in a counting callback; the
        Jacobian stays CasADi's exact one). Set False for the leanest solve.
    options : dict, optional
        Extra rootfinder options (override the defaults).

    Returns
    -------
    SolveResult

    Raises
    ------
    ConvergenceError
        Solver failure, or a residual above ``tol`` at the returned point (CasADi's Newton can
        report success on a NaN iterate: the re-evaluation catches it).
    """
    if method not in ("newton", "kinsol"):
        raise ValueError(f"method must be 'newton' or 'kinsol', got {method!r}")
    t0 = time.perf_counter()
    G = _bind(F, args)
    if G.numel_out(0) != G.numel_in(0):
        raise ValueError(f"solve_newton: {G.numel_out(0)} equations for {G.numel_in(0)} unknowns (not square)")
    counter = _Counter()
    g = _CountedResidual(f"{F.name()}_counted", G, counter) if count else G
    opts: dict[str, Any] = {"error_on_fail": False, "max_iter": int(max_iter), "abstol": float(tol)}
    if method == "newton":
        opts["abstolStep"] = 0.0          # converge on the residual only
    else:
        opts.update({"disable_internal_warnings": True, "strategy": "linesearch"})
    opts.update(options or {})
    rf = ca.rootfinder(f"{F.name()}_{method}", method, g, opts)
    t1 = time.perf_counter()
    try:
        x = np.asarray(rf(ca.DM(np.asarray(z0, float).ravel()))).ravel()
        st = rf.stats()
        ok, status = bool(st.get("success", False)), str(st.get("return_status", "unknown"))
        detail = ""
    except RuntimeError as exc:           # evaluation error inside the solver
        x, st, ok, status, detail = np.asarray(z0, float).ravel(), {}, False, "exception", str(exc).splitlines()[0]
    t2 = time.perf_counter()
    it = st.get("iter_count", st.get("iter"))
    return _check_and_pack(method, status, ok, x, G, tol, labels, None if it is None else int(it), counter,
                           t2 - t1, t1 - t0, st, detail)


@interruptible()
def solve_ipopt(F: ca.Function, z0, *args, objective: Callable | ca.Function | None = None,
                lbx=None, ubx=None, tol: float = 1e-10, max_iter: int = 200,
                labels: Sequence[str] | None = None, options: Mapping[str, Any] | None = None,
                hessian: str = "exact") -> SolveResult:
    """Solve ``F(z, *args)[0] = 0`` as an IPOPT feasibility problem with exact derivatives.

    ``min f(z)  s.t.  res(z) = 0,  lbx <= z <= ubx`` with ``f = 0`` unless an objective is given
    (useful when there are more unknowns than equations). Exact first and second derivatives by
    CasADi AD.

    Parameters
    ----------
    F : casadi.Function
        ``F(z, *params) -> (res, ...)``.
    z0 : array_like
    *args
        Numeric values of the remaining inputs of ``F``.
    objective : casadi.Function or callable, optional
        ``objective(z, *params) -> scalar`` (CasADi Function, or Python callable on MX symbols).
    lbx, ubx : array_like, optional
        Bounds on ``z``.
    tol : float
        IPOPT ``tol`` and ``constr_viol_tol``; also the acceptance tolerance on ``max |res|``.
    max_iter : int
    labels : sequence of str, optional
    options : dict, optional
        Extra nlpsol options (``'ipopt.xxx'`` keys for IPOPT).
    hessian : {'exact', 'limited-memory'}

    Returns
    -------
    SolveResult

    Raises
    ------
    ConvergenceError
        If ``stats()['success']`` is False or the re-evaluated residual exceeds ``tol``.
    """
    t0 = time.perf_counter()
    z = ca.MX.sym("z", F.sparsity_in(0))
    pin = [ca.MX.sym(F.name_in(i), F.sparsity_in(i)) for i in range(1, F.n_in())]
    g = F.call([z] + pin)[0]
    f = 0 if objective is None else objective(z, *pin)
    nlp = {"x": z, "p": ca.vertcat(*[ca.vec(s) for s in pin]) if pin else ca.MX(0, 1),
           "f": f if isinstance(f, ca.MX) else ca.MX(f), "g": g}
    opts: dict[str, Any] = {"print_time": False, "error_on_fail": False, "ipopt.print_level": 0,
                            "show_eval_warnings": False,   # NaN trial points are IPOPT's to reject
                            "ipopt.sb": "yes", "ipopt.tol": float(tol), "ipopt.constr_viol_tol": float(tol),
                            "ipopt.max_iter": int(max_iter), "ipopt.hessian_approximation": hessian}
    opts.update(options or {})
    S = ca.nlpsol(f"{F.name()}_ipopt", "ipopt", nlp, opts)
    pval = np.concatenate([np.asarray(a, float).ravel() for a in args]) if args else np.zeros(0)
    n = z.numel()
    kw = {"x0": np.asarray(z0, float).ravel(), "p": pval, "lbg": 0.0, "ubg": 0.0,
          "lbx": -np.inf * np.ones(n) if lbx is None else lbx, "ubx": np.inf * np.ones(n) if ubx is None else ubx}
    t1 = time.perf_counter()
    sol = S(**kw)
    t2 = time.perf_counter()
    st = S.stats()
    counter = _Counter()
    counter.residual, counter.jacobian = int(st.get("n_call_nlp_g", 0)), int(st.get("n_call_nlp_jac_g", 0))
    x = np.asarray(sol["x"]).ravel()
    return _check_and_pack("ipopt", str(st.get("return_status")), bool(st.get("success")), x, _bind(F, args),
                           tol, labels, int(st.get("iter_count", 0)), counter, t2 - t1, t1 - t0,
                           {k: v for k, v in st.items() if k != "iterations"})


# ---------------------------------------------------------------------------------------------
# A reusable Newton solver (exact Jacobian, optional reuse, optional exact inner blocks)
# ---------------------------------------------------------------------------------------------
def _jacobian_function(F: ca.Function) -> ca.Function:
    """``(z, *params) -> dF[0]/dz`` as ONE call of the Jacobian (merged by ``ca.cse``).

    ``ca.jacobian`` of a call node differentiates in chunks of 64 directions; for a Function with
    a custom (structured) Jacobian each chunk would evaluate it again. ``ca.cse`` merges the
    identical calls, so the Jacobian is evaluated once per call.
    """
    z = ca.MX.sym("z", F.sparsity_in(0))
    pin = [ca.MX.sym(F.name_in(i), F.sparsity_in(i)) for i in range(1, F.n_in())]
    if F.n_out() == 1:           # F.jacobian(): (inputs, nominal outputs) -> d out / d inputs
        nominal = [ca.MX(F.sparsity_out(0).size1(), F.sparsity_out(0).size2())]
        return ca.Function(f"{F.name()}_jac", [z] + pin, [F.jacobian().call([z] + pin + nominal)[0]])
    r = F.call([z] + pin)[0]
    return ca.Function(f"{F.name()}_jac", [z] + pin, ca.cse([ca.jacobian(r, z)]))


class NewtonSolver:
    """Damped Newton on ``F(z, *params)[0] = 0`` with an exact Jacobian, built once per system.

    The CasADi ``rootfinder`` of :func:`solve_newton` is rebuilt (with its Jacobian graph) for
    every parameter value; here the residual and Jacobian Functions take the parameters as
    inputs, so one object serves a whole sweep. Each iteration solves ``J dz = -res`` by LU
    (dense LAPACK below ``dense_max`` unknowns, SuperLU above) and backtracks on ``|res|_2``
    (halving, Armijo constant 1e-4).

    **Jacobian reuse** (``reuse=True``; the chord or Shamanskii method, C. T. Kelley, *Solving
    Nonlinear Equations with Newton's Method*, SIAM 2003, sec. 2.3, 5.4): a factorized Jacobian is
    kept while it contracts the residual by at least ``contraction`` per step; it is refreshed at
    the current iterate when a step contracts less or fails to decrease the residual. A Jacobian
    from a neighbouring solution (``jacobian=``) starts a warm solve with no Jacobian evaluation at
    all if it is good enough. With ``reuse=False`` every step is a full Newton step.

    **Exact inner blocks** (``inner_blocks``): unknowns in which the equations of the same indices
    are linear and decoupled block by block (the unsteady-airfoil harmonics of the seed paper,
    Eqs. 18-22). After every fresh Jacobian the inner unknowns are replaced by the exact solution
    of their ``S`` small linear systems ``A_s dz_s = -R_s`` at the current outer unknowns
    (``A_s`` the diagonal blocks of the Jacobian, exact because of the linearity), so every outer
    iterate carries its exact inner solution (the paper's steps 1-3); the Newton step of the
    full system with ``R_i = 0`` is then the outer Newton step of the reduced problem
    ``dz_o = -(J_oo - J_oi A^-1 J_io)^-1 R_o`` (Schur complement = implicit-function theorem).

    Parameters
    ----------
    F : casadi.Function
        ``(z, *params) -> (res, ...)``, square in ``z``.
    inner_blocks : array_like of int, shape (S, b), optional
        Indices of the exactly solved inner unknowns (= their equations), one row per block.
    dense_max : int
        Largest system factorized densely.
    """

    def __init__(self, F: ca.Function, *, inner_blocks=None, dense_max: int = 2000):
        t0 = time.perf_counter()
        if F.numel_out(0) != F.numel_in(0):
            raise ValueError(f"NewtonSolver: {F.numel_out(0)} equations for {F.numel_in(0)} unknowns (not square)")
        self.F = F
        self.n = F.numel_in(0)
        self.jacobian = _jacobian_function(F)
        self.inner = None if inner_blocks is None else np.atleast_2d(np.asarray(inner_blocks, dtype=int))
        self.dense_max = int(dense_max)
        self.setup_s = time.perf_counter() - t0

    def _factor(self, J):
        import scipy.linalg as sla
        import scipy.sparse.linalg as spla

        if self.n <= self.dense_max:
            Jd = np.asarray(J.full() if isinstance(J, ca.DM) else J, dtype=float)
            if not np.all(np.isfinite(Jd)):
                return None, Jd
            import warnings

            with warnings.catch_warnings():             # a singular matrix is detected below
                warnings.simplefilter("ignore", sla.LinAlgWarning)
                lu, piv = sla.lu_factor(Jd, check_finite=False)
            d = np.abs(np.diag(lu))
            if d.min() <= 1e-13 * max(d.max(), 1e-300):
                return None, Jd
            return (lambda b: sla.lu_solve((lu, piv), b, check_finite=False)), Jd
        import scipy.sparse as sp

        Js = J if sp.issparse(J) else sp.csc_matrix(J.sparse() if isinstance(J, ca.DM) else J)
        try:
            f = spla.splu(Js.tocsc())
        except RuntimeError:
            return None, Js
        return f.solve, Js

    @interruptible()
    def solve(self, z0, *params, tol: float = 1e-10, max_iter: int = 50, labels: Sequence[str] | None = None,
              reuse: bool = False, contraction: float = 0.25, jacobian=None,
              max_halvings: int = 12, lower=None, upper=None) -> SolveResult:
        """Solve from ``z0``; see the class docstring.

        Parameters
        ----------
        z0 : array_like
        *params
            Numeric values of the remaining inputs of ``F``.
        tol : float
            Acceptance tolerance on ``max |res|``.
        max_iter : int
            Largest number of steps.
        labels : sequence of str, optional
            Names of the residual components (error messages).
        reuse : bool
            Keep a Jacobian while it contracts the residual by ``contraction`` per step.
        contraction : float
            Largest accepted ``|res_new|_2 / |res_old|_2`` of a step with a reused Jacobian.
        jacobian : array_like, optional
            A Jacobian (e.g. of a neighbouring solution) to start with; used only if ``reuse``.
        max_halvings : int
            Backtracking steps before a line-search failure.
        lower, upper : array_like, optional
            Bounds on ``z`` (``-inf``/``inf`` where none): every trial point is projected on them
            (projected Newton), so the iterates never leave them (e.g. the control travel: a
            root outside it is not wanted and the full Newton step can jump towards one).

        Returns
        -------
        SolveResult
            ``stats`` holds ``residual_history`` (``max |res|`` per iterate), ``jacobian`` (the
            last Jacobian evaluated, dense) and ``jacobian_at`` (the iterate it was evaluated at).

        Raises
        ------
        ConvergenceError
            ``max_iter``, ``line_search_failure``, ``singular_jacobian`` or ``evaluation_error``.

        Long by design: one damped Newton loop (chord steps, Jacobian refresh, bounds, inner block
        solves) over shared iteration state.
        """
        t0 = time.perf_counter()
        pv = [ca.DM(np.asarray(a, float)) for a in params]
        nres = njac = 0
        z = np.asarray(z0, dtype=float).ravel().copy()
        if z.size != self.n:
            raise ValueError(f"NewtonSolver: z0 of size {z.size}, expected {self.n}")

        def res(zv):
            nonlocal nres
            nres += 1
            try:
                out = np.asarray(self.F.call([ca.DM(zv)] + pv)[0]).ravel()
            except RuntimeError:
                return None
            return out if np.all(np.isfinite(out)) else None

        history: list[float] = []
        last_J, last_at = None, None
        it = 0

        def fail(status, zv, rv, detail=""):
            raise ConvergenceError("newton", status, zv, rv if rv is not None else np.full(self.n, np.nan), labels,
                                   tol, detail=detail, iterations=it)

        lo = -np.inf * np.ones(self.n) if lower is None else np.asarray(lower, float).ravel()
        hi = np.inf * np.ones(self.n) if upper is None else np.asarray(upper, float).ravel()
        z = np.clip(z, lo, hi)
        r = res(z)
        if r is None:
            fail("evaluation_error", z, None, "residual not finite at the initial guess")
        solve = None
        fresh = False
        if reuse and jacobian is not None:
            solve, _ = self._factor(jacobian)
        while True:
            err = float(np.max(np.abs(r))) if r.size else 0.0
            history.append(err)
            if err <= tol:
                break
            if it >= max_iter:
                fail("max_iter", z, r, f"{max_iter} steps, max |res| history "
                                       f"{['%.1e' % h for h in history[-4:]]}")
            if solve is None:
                try:
                    Jm = self.jacobian.call([ca.DM(z)] + pv)[0]
                except RuntimeError as exc:
                    fail("evaluation_error", z, r, str(exc).splitlines()[0])
                njac += 1
                solve, Jd = self._factor(Jm)
                last_J, last_at = Jd, z.copy()
                fresh = True
                if solve is None:
                    fail("singular_jacobian", z, r, "the Jacobian is singular or not finite")
                if self.inner is not None:
                    zc = self._inner_correction(z, r, Jd)
                    rc = res(zc)
                    if rc is not None:
                        z, r = zc, rc
                        err = float(np.max(np.abs(r)))
                        history[-1] = err
                        if err <= tol:
                            break
            dz = -solve(r)
            n0 = float(np.linalg.norm(r))
            alpha, accepted = 1.0, None
            for _ in range(max_halvings + 1):
                zt = np.clip(z + alpha * dz, lo, hi)
                rt = res(zt)
                if rt is not None and float(np.linalg.norm(rt)) <= (1.0 - 1e-4 * alpha) * n0:
                    accepted = rt
                    break
                if not fresh:
                    break                       # a stale Jacobian: refresh it before backtracking
                alpha *= 0.5
            if accepted is None:
                if not fresh:
                    solve = None
                    continue
                fail("line_search_failure", z, r, "no decrease of |res| along the Newton step")
            z = zt
            ratio = float(np.linalg.norm(accepted)) / max(n0, 1e-300)
            r = accepted
            it += 1
            if not reuse or ratio > contraction:
                solve = None
            fresh = False
        t1 = time.perf_counter()
        st = {"residual_history": tuple(history), "jacobian": last_J, "jacobian_at": last_at}
        counter = _Counter()
        counter.residual, counter.jacobian = nres, njac
        return SolveResult(x=z, residual=r, max_residual=history[-1], solver="newton", status="success",
                           iterations=it, n_residual=nres, n_jacobian=njac, time_s=t1 - t0, setup_s=0.0, stats=st)

    def _inner_correction(self, z, r, J) -> np.ndarray:
        """Exact inner unknowns at the outer ones of ``z``: one block solve per inner block."""
        idx = self.inner
        Jd = np.asarray(J)
        A = Jd[idx[:, :, None], idx[:, None, :]]                   # (S, b, b) diagonal blocks
        rhs = r[idx]                                               # (S, b)
        try:
            dzi = np.linalg.solve(A, -rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            return z
        out = z.copy()
        out[idx] += dzi
        return out
