"""Periodic shooting: the time-domain baseline for harmonic-balance trim.

For ``y_dot = f(y, t, p)`` with period ``T`` [s] (``T = 2 pi / Omega`` for a rotor), find the
initial state ``y_0`` (and optionally some parameters ``u``, e.g. controls, with as many extra
conditions ``g(y_0, ybar, p) = 0``, ``ybar`` the mean of selected states over the period) such that::

    G(y_0, u) = [ (Phi_T(y_0; p(u)) - y_0 - s) / d ;  g(y_0, ybar, p(u)) ] = 0

where ``Phi_T`` is the flow over one period, integrated by SUNDIALS CVODES (BDF, Newton, sparse
direct linear solver), ``s`` a constant shift (the heading gained in a steady turn) and ``d`` row
scales. Newton's method uses the Jacobian

    dG/d(y_0, u) = [ (M - I) / d , dPhi/du / d ; dg/dy_0 , dg/du ],   M = dPhi_T/dy_0

by CVODES forward sensitivities (``sensitivities="cvodes"``, the default: ``n + n_u``
directions through CasADi's integrator derivatives, simultaneous corrector with the nominal
Newton matrix for every direction, sensitivities in the error control, WITHOUT CasADi's
second-order correction of the augmented Newton matrix, which differentiates the model's
Jacobian once more and made the first version of this baseline 9 times slower) or from the
**variational equations** integrated with the state (``sensitivities="variational"``,
:func:`build_variational_flow`): ``S_dot = df/dy S + [0, df/du]``, ``S(0) = [I, 0]``, one CVODES
run of the ``n (1 + n + n_u)`` states in which every right-hand side evaluates ``f`` and its
Jacobian once (the model's structured Jacobian when given) for all directions, with the
block-diagonal Newton matrix ``I - gamma kron(I, df/dy)`` (the simultaneous-corrector
approximation, Maly and Petzold 1996). Both give the same matrix; measured on the helicopter
(docs/performance.md, "Trim") they cost the same on the 58-state model and the variational route
is about 4 times slower on the 218-state one (most likely its sparse solver factorizing the 223
blocks as one matrix). The Newton matrix needs far less accuracy than the residual: ``jacobian_options``
integrates it at a looser tolerance, and ``reuse_jacobian`` keeps it while the residual
contracts (chord steps, Kelley 2003). The monodromy matrix ``M`` comes out as a by-product (its
eigenvalues are the Floquet multipliers of the orbit).

:func:`shooting_trim` poses the helicopter trim this way (the baseline of the harmonic-balance
trim, docs/trim.md section 7): free flight of the full model over one revolution, the controls
free, the body equations as periodicity (mean body accelerations zero) and the same aircraft-level
conditions as :func:`helisym.trim` on the revolution means (airspeed, flight path, lateral choice)
plus the heading.

References
----------
- D. A. Peters, A. P. Izadpanah, "Helicopter trim by periodic shooting with Newton-Raphson
  iteration", Proc. 37th AHS Forum, 1981.
- A. H. Nayfeh, B. Balachandran, *Applied Nonlinear Dynamics*, Wiley 1995, sec. 6.1 (shooting,
  monodromy matrix, Floquet multipliers).
- A. C. Hindmarsh et al., "SUNDIALS: Suite of nonlinear and differential/algebraic equation
  solvers", ACM TOMS 31(3), 2005 (CVODES forward sensitivities).
- T. Maly, L. R. Petzold, "Numerical methods and software for sensitivity analysis of
  differential-algebraic systems", Appl. Numer. Math. 20, 1996 (simultaneous corrector,
  block-diagonal Newton matrix of the sensitivity system).
- C. T. Kelley, *Solving Nonlinear Equations with Newton's Method*, SIAM 2003 (chord steps).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from helisym.model.interrupt import interruptible
from helisym.trim.harmonic import ConvergenceError

__all__ = ["ShootingResult", "ShootingTrim", "periodic_shooting", "shooting_trim", "build_flow",
           "build_variational_flow"]

_DEFAULT_INTEGRATOR = {"abstol": 1e-12, "reltol": 1e-11, "max_num_steps": 100000}
#: CasADi's own forward sensitivities (``sensitivities="cvodes"``): sensitivities in the error
#: control; no second-order correction of the augmented Newton matrix (with it, 9 times slower on
#: the helicopter model for the same answer).
_CVODES_SENS = {"fsens_err_con": True, "second_order_correction": False}


def _ode_function(ode: ca.Function, expand: bool) -> tuple[ca.Function, Any]:
    """``ode`` as SX when possible (and wanted), with the symbol class to build around it."""
    if ode.n_in() != 3:
        raise ValueError(f"ode {ode.name()!r} has {ode.n_in()} inputs; expected (y, t, p)")
    # SX right-hand side whenever possible: faster, and it avoids a CasADi 3.8 quirk seen with an
    # MX right-hand side (scalar state, state-independent ODE, xf and its Jacobian requested in
    # one Function: wrong sensitivity)
    try:
        if not expand and not ode.is_a("SXFunction"):
            raise RuntimeError("not expanded")
        return (ode if ode.is_a("SXFunction") else ode.expand()), ca.SX
    except RuntimeError:
        return ode, ca.MX


def build_flow(ode: ca.Function, period: float, *, grid: Sequence[float] | None = None,
               options: Mapping[str, Any] | None = None, expand: bool = True,
               mean: Sequence[int] = ()) -> ca.Function:
    """CVODES flow map of ``y_dot = ode(y, t, p)`` from ``t = 0``.

    Parameters
    ----------
    ode : casadi.Function
        ``(y[n], t[1] [s], p[n_p]) -> y_dot[n]`` [state units/s].
    period : float
        Final time ``T`` [s] (used when ``grid`` is None; also the averaging time of ``mean``).
    grid : sequence of float, optional
        Output times [s]; the flow then returns ``y`` at every time (n x len(grid)).
    options : dict, optional
        CVODES options (defaults: abstol 1e-12, reltol 1e-11).
    expand : bool
        Expand the right-hand side to SX when possible; ``False`` keeps an MX ``ode`` as it is
        (a large mapped model, whose expansion would be huge, with its structured Jacobian).
    mean : sequence of int
        States whose integral divided by ``T`` is returned as the quadrature ``qf`` (the mean
        over ``[0, T]`` at ``t = T``).

    Returns
    -------
    casadi.Function
        The CasADi integrator ``(x0, p) -> (xf, qf)``.
    """
    f, sym = _ode_function(ode, expand)
    y = sym.sym("y", ode.sparsity_in(0))
    t = sym.sym("t")
    p = sym.sym("p", ode.sparsity_in(2))
    dae = {"x": y, "t": t, "p": p, "ode": f(y, t, p)}
    mean = [int(i) for i in mean]
    if mean:
        dae["quad"] = y[mean] / float(period)
    opts = dict(_DEFAULT_INTEGRATOR)
    opts.update(options or {})
    tout = [float(period)] if grid is None else [float(g) for g in grid]
    return ca.integrator(f"{ode.name()}_flow", "cvodes", dae, 0.0, tout, opts)


def build_variational_flow(ode: ca.Function, period: float, *, free: Sequence[int] = (), mean: Sequence[int] = (),
                           jacobian: ca.Function | None = None, options: Mapping[str, Any] | None = None,
                           expand: bool = True) -> ca.Function:
    """Flow over one period with its derivatives from the variational equations (one CVODES run).

    Integrates ``Z = [[y, S], [q, S_q]]`` with::

        y_dot = f(y, t, p),        S_dot = J_y S + [0, J_p[:, free]],   S(0) = [I, 0],
        q_dot = y[mean] / T,       S_q_dot = S[mean, :] / T,

    ``J_y = df/dy`` and ``J_p = df/dp`` from ``jacobian`` evaluated once per right-hand side for
    all ``n + n_free`` directions. CVODES' Newton matrix is ``I - gamma kron(I, A)`` with ``A``
    the Jacobian of the ``(y, q)`` system (the sensitivity rows' dependence on ``y`` through
    ``J_y`` is left out: the simultaneous-corrector approximation, Maly and Petzold 1996); it
    changes the Newton iteration of the corrector, not the solution.

    Parameters
    ----------
    ode : casadi.Function
        ``(y[n], t[1] [s], p[n_p]) -> y_dot[n]``.
    period : float
        ``T`` [s].
    free : sequence of int
        Parameters ``p`` whose sensitivities are wanted (after the ``n`` initial-state ones).
    mean : sequence of int
        States averaged over ``[0, T]``.
    jacobian : casadi.Function, optional
        ``(y, t, p, out_y_dot) -> (df/dy, df/dt, df/dp)`` (CasADi's Jacobian layout); default
        ``ode.jacobian()``, which for a Function carrying a custom Jacobian (the model's
        ``f_p``) is that structured Jacobian.
    options : dict, optional
        CVODES options (defaults: abstol 1e-12, reltol 1e-11); the sensitivities are in the error
        control (they are states).
    expand : bool
        As in :func:`build_flow`.

    Returns
    -------
    casadi.Function
        ``(x0[n], p[n_p]) -> (xf[n], dxf[n, n + n_free], mf[m], dmf[m, n + n_free])``: the state
        at ``T``, its derivatives with respect to ``(x0, p[free])``, the means and their
        derivatives. Not to be differentiated (its right-hand side's custom Jacobian is the
        approximate Newton matrix only).
    """
    f, _ = _ode_function(ode, expand)
    n, n_p = ode.numel_in(0), ode.numel_in(2)
    free = [int(i) for i in free]
    mean = [int(i) for i in mean]
    nd, m = n + len(free), len(mean)
    T = float(period)
    if jacobian is None:
        jacobian = f.jacobian()
    if jacobian.n_out() < 3 or jacobian.size_out(0) != (n, n) or jacobian.size_out(2) != (n, n_p):
        raise ValueError(f"jacobian must give (df/dy, df/dt, df/dp) of shapes ({n}, {n}), ({n}, 1), ({n}, {n_p})")
    X = ca.MX.sym("X", (n + m) * (nd + 1))
    t = ca.MX.sym("t")
    p = ca.MX.sym("p", n_p)
    Z = ca.reshape(X, n + m, nd + 1)
    y, S = Z[:n, 0], Z[:n, 1:]
    fy = f(y, t, p)
    jy, _, jp = jacobian(y, t, p, fy)[:3]
    B = ca.horzcat(ca.MX(n, n), jp[:, free]) if free else ca.MX(n, nd)
    E = ca.DM(ca.Sparsity.triplet(m, n, list(range(m)), mean), 1.0) / T
    top = ca.horzcat(fy, ca.mtimes(jy, S) + B)
    rhs_expr = ca.vec(ca.vertcat(top, ca.mtimes(E, Z[:n, :]))) if m else ca.vec(top)
    out = ca.MX.sym("out_ode", X.sparsity())
    jy_n = jacobian(y, t, p, out[:n])[0]
    A = ca.vertcat(ca.horzcat(jy_n, ca.MX(n, m)), ca.horzcat(ca.MX(E), ca.MX(m, m))) if m else jy_n
    N = X.numel()
    cj = ca.Function("jac_variational_rhs", [X, t, p, out], [ca.diagcat(*([A] * (nd + 1))), ca.MX(N, 1), ca.MX(N, n_p)],
                     ["X", "t", "p", "out_ode"], ["jac_ode_X", "jac_ode_t", "jac_ode_p"])
    rhs = ca.Function("variational_rhs", [X, t, p], [rhs_expr], ["X", "t", "p"], ["ode"],
                      {"custom_jacobian": cj, "jac_penalty": 0, "never_inline": True,
                       "enable_forward": False, "enable_reverse": False})
    X2, t2, p2 = ca.MX.sym("X", X.sparsity()), ca.MX.sym("t"), ca.MX.sym("p", n_p)
    opts = dict(_DEFAULT_INTEGRATOR)
    opts.update(options or {})
    F = ca.integrator(f"{ode.name()}_variational_flow", "cvodes", {"x": X2, "t": t2, "p": p2, "ode": rhs(X2, t2, p2)},
                      0.0, [T], opts)
    x0, pp = ca.MX.sym("x0", n), ca.MX.sym("p", n_p)
    seed = np.zeros((n, nd))
    seed[:, :n] = np.eye(n)
    Z0 = ca.horzcat(x0, ca.DM(seed))
    if m:
        Z0 = ca.vertcat(Z0, ca.MX(m, nd + 1))
    Zf = ca.reshape(F(x0=ca.vec(Z0), p=pp)["xf"], n + m, nd + 1)
    return ca.Function(f"{ode.name()}_variational", [x0, pp], [Zf[:n, 0], Zf[:n, 1:], Zf[n:, 0], Zf[n:, 1:]],
                       ["x0", "p"], ["xf", "dxf", "mf", "dmf"])


@dataclass(frozen=True)
class ShootingResult:
    """Periodic orbit found by shooting.

    Attributes
    ----------
    y0 : numpy.ndarray
        Initial state of the periodic orbit [state units].
    p : numpy.ndarray
        Full parameter vector at the solution (free entries solved for).
    free : numpy.ndarray of int
        Indices of the parameters that were unknowns.
    period : float
        ``T`` [s].
    monodromy : numpy.ndarray
        ``M = dy(T)/dy(0)`` (n x n) from the last Newton matrix (at the solution, or at the last
        point where it was recomputed when ``reuse_jacobian``; integrated at the tolerance of
        ``jacobian_options``).
    multipliers : numpy.ndarray
        Floquet multipliers, the eigenvalues of ``monodromy`` (complex).
    mean : numpy.ndarray
        Means of the ``mean`` states over the period at the solution.
    max_residual : float
        ``max |G|`` (scaled) at the solution (periodicity defect and extra conditions).
    iterations : int
        Newton iterations.
    residual_history : tuple of float
        ``max |G|`` at every Newton iterate.
    n_integrations : int
        Integrations with sensitivities (one per Newton matrix).
    n_integrations_plain : int
        Integrations without sensitivities (residuals, line searches).
    time_s : float
        Wall time of the Newton loop [s].
    setup_s : float
        Wall time to build the integrators [s].
    time_jacobian_s : float
        Part of ``time_s`` spent in the integrations with sensitivities [s].
    """

    y0: np.ndarray
    p: np.ndarray
    free: np.ndarray
    period: float
    monodromy: np.ndarray
    multipliers: np.ndarray
    mean: np.ndarray
    max_residual: float
    iterations: int
    residual_history: tuple
    n_integrations: int
    n_integrations_plain: int
    time_s: float
    setup_s: float
    time_jacobian_s: float
    ode: ca.Function = field(repr=False)
    integrator_options: Mapping[str, Any] = field(default_factory=dict, repr=False)
    expand: bool = field(default=True, repr=False)

    def orbit(self, t) -> np.ndarray:
        """States on the periodic orbit at times ``t`` [s] (0 <= t <= T), shape (n, len(t))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        order = np.argsort(t)
        F = build_flow(self.ode, self.period, grid=t[order], options=self.integrator_options, expand=self.expand)
        out = np.asarray(F(x0=self.y0, p=self.p)["xf"]).reshape(self.y0.size, -1)
        res = np.empty_like(out)
        res[:, order] = out
        return res


@interruptible()
def periodic_shooting(ode: ca.Function, y0, period: float, p=(), *, free: Sequence[int] = (),
                      conditions: ca.Function | None = None, mean: Sequence[int] = (), shift=None, scale=None,
                      tol: float = 1e-10, max_iter: int = 30, integrator_options: Mapping[str, Any] | None = None,
                      jacobian_options: Mapping[str, Any] | None = None, sensitivities: str = "cvodes",
                      ode_jacobian: ca.Function | None = None, reuse_jacobian: bool = False,
                      final_monodromy: bool = True, labels: Sequence[str] | None = None,
                      expand: bool = True) -> ShootingResult:
    """Periodic orbit by Newton on the initial state (and free parameters) over one period.

    Parameters
    ----------
    ode : casadi.Function
        ``(y[n], t[1] [s], p[n_p]) -> y_dot[n]``; periodic in ``t`` with period ``period``.
    y0 : array_like
        Initial guess of the periodic initial state.
    period : float
        ``T`` [s].
    p : array_like
        Parameters; entries listed in ``free`` are initial guesses of unknowns.
    free : sequence of int
        Indices of ``p`` solved for (controls); needs ``conditions``.
    conditions : casadi.Function, optional
        ``(y0[n], p[n_p]) -> g[len(free)]`` extra conditions, or ``(y0[n], ybar[m], p[n_p]) -> g``
        when ``mean`` is given (``ybar`` the means of the ``mean`` states over the period).
    mean : sequence of int
        States averaged over the period for ``conditions``.
    shift : array_like, optional
        ``s`` of the periodicity condition ``y(T) - y(0) = s`` [state units] (default zero).
    scale : array_like, optional
        Row scales ``d`` of the periodicity defect (default one): ``tol`` applies to
        ``(y(T) - y(0) - s) / d`` and to the conditions as they are.
    tol : float
        Convergence tolerance on ``max |G|``; must sit above the integration error.
    max_iter : int
    integrator_options : dict, optional
        CVODES options of the residual integration (see :func:`build_flow`).
    jacobian_options : dict, optional
        CVODES options of the Newton-matrix integration (default: ``integrator_options``). A
        looser tolerance is enough: an approximate Newton matrix costs extra iterations, not accuracy.
    sensitivities : {"cvodes", "variational"}
        Newton matrix from CasADi's forward sensitivities of the integrator (``jtimes`` of the
        flow, ``n + n_free`` directions, CVODES' simultaneous corrector with the nominal Newton
        matrix for every direction, no second-order correction) or from
        :func:`build_variational_flow` (one augmented CVODES system; the same answer, as fast on
        the 58-state model, about 4 times slower on the 218-state one).
    ode_jacobian : casadi.Function, optional
        ``(y, t, p, out) -> (df/dy, df/dt, df/dp)`` for the variational equations (default
        ``ode.jacobian()``).
    reuse_jacobian : bool
        Keep the Newton matrix while the residual contracts by at least 4 per step (chord steps);
        a step that contracts less triggers a new one at the new iterate, a step that fails to
        decrease ``|G|`` is retried with a fresh one before any backtracking.
    final_monodromy : bool
        Integrate the sensitivities once more at the solution for :attr:`ShootingResult.monodromy`
        (otherwise it comes from the last Newton matrix).
    labels : sequence of str, optional
        Names of the residual components for error messages.
    expand : bool
        Passed to :func:`build_flow`.

    Returns
    -------
    ShootingResult

    Raises
    ------
    ConvergenceError
        No convergence in ``max_iter`` iterations, a singular Newton matrix, or an integration
        failure that the line search cannot avoid; carries the last iterate and residuals.

    Long by design: one Newton loop whose integrator, sensitivity and Jacobian-reuse state are shared by
    every iteration, read top to bottom.
    """
    t0 = time.perf_counter()
    n = ode.numel_in(0)
    p = np.atleast_1d(np.asarray(p, dtype=float)).ravel()
    if p.size != ode.numel_in(2):
        raise ValueError(f"p of size {p.size}; ode expects {ode.numel_in(2)}")
    free = np.asarray(free, dtype=int).ravel()
    mean = [int(i) for i in mean]
    if free.size and conditions is None:
        raise ValueError("free parameters need extra conditions")
    n_g = 0 if conditions is None else conditions.numel_out(0)
    if conditions is not None and conditions.n_in() != (3 if mean else 2):
        raise ValueError(f"conditions has {conditions.n_in()} inputs; expected (y0, ybar, p) with mean states, "
                         f"(y0, p) without")
    if sensitivities not in ("variational", "cvodes"):
        raise ValueError(f"sensitivities must be 'variational' or 'cvodes', got {sensitivities!r}")
    shift = np.zeros(n) if shift is None else np.asarray(shift, float).ravel()
    scale = np.ones(n) if scale is None else np.asarray(scale, float).ravel()
    if shift.size != n or scale.size != n or np.any(scale <= 0):
        raise ValueError(f"shift and scale must have {n} entries (scale > 0)")
    nw = n + free.size
    if n_g != free.size:
        raise ValueError(f"{n_g} conditions for {free.size} free parameters")
    opts = dict(_DEFAULT_INTEGRATOR)
    opts.update(integrator_options or {})
    jopts = dict(opts) if jacobian_options is None else {**_DEFAULT_INTEGRATOR, **jacobian_options}
    flow = build_flow(ode, period, options=opts, expand=expand, mean=mean)

    w = ca.MX.sym("w", nw)
    pfix = ca.MX.sym("p", p.size)
    keep = np.setdiff1d(np.arange(p.size), free)
    order = np.empty(p.size, dtype=int)
    order[keep] = np.arange(keep.size)
    order[free] = keep.size + np.arange(free.size)
    if free.size == 0:
        p_eff = pfix
    else:
        parts = ([pfix[keep.tolist()]] if keep.size else []) + [w[n:]]
        p_eff = ca.vertcat(*parts)[order.tolist()]
    dsc = ca.DM(scale)

    def residual_of(yT, ybar):
        G = (yT - w[:n] - ca.DM(shift)) / dsc
        if conditions is not None:
            G = ca.vertcat(G, conditions(w[:n], ybar, p_eff) if mean else conditions(w[:n], p_eff))
        return G

    sol = flow(x0=w[:n], p=p_eff)
    fG = ca.Function("shooting_residual", [w, pfix], [residual_of(sol["xf"], sol["qf"] if mean else ca.MX(0, 1))])
    if sensitivities == "variational":
        vf = build_variational_flow(ode, period, free=free, mean=mean, jacobian=ode_jacobian, options=jopts,
                                    expand=expand)
        vs = vf(x0=w[:n], p=p_eff)
        yT, ybar = ca.MX.sym("yT", n), ca.MX.sym("ybar", len(mean))
        Gs = residual_of(yT, ybar)
        # dG/dw = dG/dyT dxf + dG/dybar dmf + the explicit part (seeds of the Newton matrix)
        J = ca.jacobian(Gs, w) + ca.mtimes(ca.jacobian(Gs, yT), vs["dxf"])
        if mean:
            J = J + ca.mtimes(ca.jacobian(Gs, ybar), vs["dmf"])
        J = ca.substitute(J, ca.vertcat(yT, ybar), ca.vertcat(vs["xf"], vs["mf"]))
        fJ = ca.Function("shooting_jacobian", [w, pfix], [J, vs["xf"]])
    else:
        flow_j = build_flow(ode, period, options={**jopts, **_CVODES_SENS}, expand=expand, mean=mean)
        sj = flow_j(x0=w[:n], p=p_eff)
        Gj = residual_of(sj["xf"], sj["qf"] if mean else ca.MX(0, 1))
        fJ = ca.Function("shooting_jacobian", [w, pfix], [ca.jtimes(Gj, w, ca.DM.eye(nw)), Gj[:n]])
    t1 = time.perf_counter()

    wk = np.concatenate([np.asarray(y0, float).ravel(), p[free]])
    if wk.size != nw:
        raise ValueError(f"y0 of size {wk.size - free.size}; ode state has {n}")
    counts = {"sens": 0, "plain": 0, "t_sens": 0.0}
    history: list[float] = []

    def plain(wv):
        counts["plain"] += 1
        try:
            g = np.asarray(fG(wv, p)).ravel()
        except RuntimeError:
            return None
        return g if np.all(np.isfinite(g)) else None

    def fail(status, wv, g, detail=""):
        raise ConvergenceError("shooting", status, wv, g if g is not None else np.full(nw, np.nan), labels,
                               tol, detail=detail, iterations=len(history) - 1)

    def newton_matrix(wv):
        ts = time.perf_counter()
        counts["sens"] += 1
        try:
            Jv = np.asarray(fJ(wv, p)[0])
        except RuntimeError as exc:
            fail("integrator_failure", wv, None, str(exc).splitlines()[0])
        counts["t_sens"] += time.perf_counter() - ts
        if not np.all(np.isfinite(Jv)):
            fail("integrator_failure", wv, None, "non-finite sensitivities")
        # singular Newton matrix (e.g. a Floquet multiplier at 1 not fixed by a condition)
        sv = np.linalg.svd(Jv, compute_uv=False)
        if sv[-1] <= 1e-12 * max(1.0, sv[0]):
            fail("singular_jacobian", wv, None, f"the Newton matrix [M - I, ...] is singular "
                                                f"(smallest singular value {sv[-1]:.1e})")
        return Jv

    Gk = plain(wk)
    if Gk is None:
        fail("integrator_failure", wk, None, "at the initial guess")
    Jk, fresh = None, False
    for it in range(max_iter + 1):
        err = float(np.max(np.abs(Gk)))
        history.append(err)
        if err <= tol:
            break
        if it == max_iter:
            fail("max_iter", wk, Gk, f"{max_iter} iterations, history {['%.2e' % h for h in history[-4:]]}")
        if Jk is None or not reuse_jacobian:
            Jk, fresh = newton_matrix(wk), True
        while True:
            step = np.linalg.solve(Jk, -Gk)
            # backtracking on 0.5 |G|^2 (sufficient decrease; the Newton matrix may be approximate)
            phi0, alpha, ok = 0.5 * float(Gk @ Gk), 1.0, False
            while alpha >= 1e-6:
                wt = wk + alpha * step
                gt = plain(wt)
                if gt is not None and 0.5 * float(gt @ gt) <= (1.0 - 1e-4 * alpha) * phi0:
                    ok = True
                    break
                if not fresh:
                    break                      # stale matrix: refresh before backtracking
                alpha *= 0.5
            if ok:
                break
            if fresh:
                fail("line_search_failure", wk, Gk, "no decrease of |G| along the Newton step")
            Jk, fresh = newton_matrix(wk), True
        contraction = float(np.max(np.abs(gt))) / err
        wk, Gk = wt, gt
        fresh = False
        if contraction > 0.25:
            Jk = None                          # recompute at the next iterate
    t2 = time.perf_counter()

    if Jk is None or final_monodromy:
        Jk = newton_matrix(wk)
    M = Jk[:n, :n] * scale[:, None] + np.eye(n)          # rows of G are (y(T) - y(0) - s) / d
    p_sol = p.copy()
    p_sol[free] = wk[n:]
    ybar = (np.asarray(flow(x0=wk[:n], p=p_sol)["qf"]).ravel() if mean else np.zeros(0))
    return ShootingResult(y0=wk[:n].copy(), p=p_sol, free=free, period=float(period), monodromy=M,
                          multipliers=np.linalg.eigvals(M), mean=ybar, max_residual=history[-1],
                          iterations=len(history) - 1, residual_history=tuple(history),
                          n_integrations=counts["sens"], n_integrations_plain=counts["plain"], time_s=t2 - t1,
                          setup_s=t1 - t0, time_jacobian_s=counts["t_sens"], ode=ode, integrator_options=opts,
                          expand=expand)


# ---------------------------------------------------------------------------------------------
# The helicopter trim by periodic shooting (baseline of helisym.trim)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ShootingTrim:
    """Helicopter trim by periodic shooting (:func:`shooting_trim`).

    Attributes
    ----------
    model, condition
        The model trimmed and the flight condition.
    controls : dict
        ``theta_0, theta_1s, theta_1c, theta_t`` [rad].
    attitude : dict
        Revolution means of ``phi, theta`` [rad].
    rates : dict
        Revolution means of ``p, q, r`` [rad/s].
    flow_angles : dict
        ``alpha_F = atan2(w, u)``, ``beta_F = asin(v / |V|)`` of the mean body velocity [rad]
        (zero in hover).
    u : numpy.ndarray
        The controls as the model's input vector [rad].
    p : numpy.ndarray
        ``[rho, a]`` of the condition [kg/m^3, m/s].
    y0 : numpy.ndarray
        Full model state at ``t = 0`` (blade 1 at ``psi = 0``) on the periodic orbit.
    shooting : ShootingResult
        The Newton solve (iterations, integrations, timings, monodromy, Floquet multipliers).
    time_s : float
        Wall time of :func:`shooting_trim` [s] (setup included).
    """

    model: Any = field(repr=False)
    condition: Any
    controls: dict
    attitude: dict
    rates: dict
    flow_angles: dict
    u: np.ndarray
    p: np.ndarray
    y0: np.ndarray
    shooting: ShootingResult = field(repr=False)
    time_s: float

    @property
    def period(self) -> float:
        """One revolution [s]."""
        return self.shooting.period

    def orbit(self, psi) -> np.ndarray:
        """Full state on the orbit at blade-1 azimuths ``psi`` in ``[0, 2 pi]`` [rad], (n, len(psi))."""
        om = 2.0 * np.pi / self.shooting.period
        return self.shooting.orbit(np.asarray(psi, dtype=float) / om)


def _trim_ode(model):
    """``ode(y, t, P) = f_p(y, P[0:4], t, P[4:])`` and its Jacobian through ``f_p.jacobian()``
    (``P[4:]`` the model's parameters: density, speed of sound and any design offsets).

    The model's ``f_p`` carries its structured Jacobian (``custom_jacobian``, AD of its graph
    disabled); the Jacobian Function here calls ``f_p.jacobian()`` directly, so the variational
    equations use it whatever the wrapper.
    """
    f_p = model.f_p
    n = model.n_states
    n_p = int(np.asarray(model.p0).size)
    y, t, P, out = ca.MX.sym("y", n), ca.MX.sym("t"), ca.MX.sym("P", 4 + n_p), ca.MX.sym("out_y_dot", n)
    ode = ca.Function("helicopter_ode", [y, t, P], [f_p(y, P[0:4], t, P[4:])], ["y", "t", "p"], ["y_dot"])
    jy, ju, jt, jp = f_p.jacobian()(y, P[0:4], t, P[4:], out)
    jac = ca.Function("jac_helicopter_ode", [y, t, P, out], [jy, jt, ca.horzcat(ju, jp)],
                      ["y", "t", "p", "out_y_dot"], ["jac_y_dot_y", "jac_y_dot_t", "jac_y_dot_p"])
    return ode, jac


def _trim_conditions(model, condition, c):
    """The aircraft-level trim conditions on the revolution means (as :class:`TrimSystem`'s).

    ``(y0, ybar, P) -> g[4]`` with ``ybar`` the means of velocity, rates and attitude: in forward
    flight ``|V| / V - 1``, the flight path ``d_down + sin(gamma)`` (``d = V / |V|``), the lateral
    equation of the condition (``beta_F``, ``phi`` or turn coordination, docs/trim.md section 4)
    and the heading ``psi(0) = 0``; in hover (``V = 0``) the mean velocity ``= 0`` [m/s] and the
    heading.
    """
    from helisym.model.atmosphere import G0
    from helisym.trim.trim import CONDITION_LAYOUT

    lay = model.states
    n = model.n_states
    y0, yb, P = ca.MX.sym("y0", n), ca.MX.sym("ybar", 9), ca.MX.sym("P", 4 + int(np.asarray(model.p0).size))
    vel, rates, att = yb[0:3], yb[3:6], yb[6:9]
    psi0 = y0[lay.slice("attitude").start + 2]
    cv = dict(zip(CONDITION_LAYOUT.names, np.asarray(c, dtype=float)))
    V = cv["airspeed"]
    if V == 0.0:
        return ca.Function("trim_conditions", [y0, yb, P], [ca.vertcat(vel, psi0)])
    speed = ca.norm_2(vel)
    d = vel / speed
    phi, th = att[0], att[1]
    beta = ca.asin(d[1])
    coord = (rates[2] * vel[0] - rates[0] * vel[2]) / G0 - ca.cos(th) * ca.sin(phi)
    lateral = cv["lateral_beta"] * beta + cv["lateral_phi"] * phi + cv["lateral_coordination"] * coord
    d_down = -ca.sin(th) * d[0] + ca.sin(phi) * ca.cos(th) * d[1] + ca.cos(phi) * ca.cos(th) * d[2]
    g = ca.vertcat(speed / V - 1.0, d_down + np.sin(cv["flight_path_angle"]), lateral, psi0)
    return ca.Function("trim_conditions", [y0, yb, P], [g])


def shooting_trim(model, condition, start=None, *, tol: float = 1e-5, rtol: float = 1e-6, atol: float = 1e-6,
                  jacobian_rtol: float = 1e-4, max_iter: int = 25, reuse_jacobian: bool = True,
                  sensitivities: str = "cvodes", final_monodromy: bool = False,
                  max_num_steps: int = 200000, design=None) -> ShootingTrim:
    """Trim by periodic shooting of the free-flying model over one revolution (the baseline).

    Unknowns: the full state at ``t = 0`` (``n``) and the four controls. Equations: periodicity of
    every state over one revolution ``T = 2 pi / Omega`` (for the body states: the revolution
    means of the body accelerations and Euler-angle rates vanish, ``psi`` gains ``turn_rate T``),
    and the aircraft-level conditions of :func:`helisym.trim` on the revolution means (airspeed,
    flight path, lateral choice) plus ``psi(0) = 0``, which fixes the heading (a Floquet
    multiplier exactly 1). The harmonic-balance trim holds the body states constant and truncates
    the periodic states at ``H`` harmonics; shooting keeps every harmonic and the 4/rev body
    vibration, so the two agree as ``H`` grows (docs/trim.md section 7).

    Parameters
    ----------
    model : HelicopterModel
    condition : FlightCondition
        Its weight and CG must be the model's (trim them with :func:`helisym.trim` first).
    start : TrimResult or ShootingTrim, optional
        Initial guess (its orbit at ``t = 0`` and controls); default: the momentum-theory guess of
        the harmonic-balance trim (:meth:`TrimSystem.initial_guess`, ``H = 2``).
    design : dict, optional
        Design offsets by name for a model built with ``design=`` (as ``helisym.trim(design=...)``).
    tol : float
        Acceptance on ``max |G|``: scaled periodicity defect (revolution-mean rates in the units of
        the harmonic-balance equations, :meth:`TrimSystem.rate_scales`) and the conditions [1, rad].
    rtol, atol : float
        CVODES tolerances of the residual integration.
    jacobian_rtol : float
        CVODES tolerance (relative and absolute) of the Newton-matrix integration.
    max_iter : int
    reuse_jacobian : bool
        Chord steps (see :func:`periodic_shooting`).
    sensitivities : {"cvodes", "variational"}
        See :func:`periodic_shooting`.
    final_monodromy : bool
        Integrate the sensitivities once more at the solution (Floquet multipliers there).
    max_num_steps : int
        CVODES step limit per revolution.

    Returns
    -------
    ShootingTrim

    Raises
    ------
    ConvergenceError
        The shooting Newton did not converge (status, iterations, largest components).
    ValueError
        A condition whose weight or CG differs from the model's.
    """
    from helisym.trim.trim import CONTROL_NAMES, TrimSystem, _model_for

    t0 = time.perf_counter()
    if _model_for(model, condition) is not model:
        raise ValueError("shooting_trim: the condition's weight / CG differ from the model's; build the model "
                         "for them (or trim with helisym.trim, which rebuilds it)")
    system = TrimSystem(model, 2)
    c = system.parameters(condition, design)     # design offsets by name, as helisym.trim(design=...)
    omega = system.rotor_speed(c)
    T = 2.0 * np.pi / omega
    lay = model.states
    n = model.n_states
    if start is None:
        z0 = system.initial_guess(condition, c)
        y0, _ = system.states_at(z0, c, 0.0)
        y0, u0 = y0[:, 0], system.controls(z0)
    elif isinstance(start, ShootingTrim):
        y0, u0 = start.y0, start.u
    else:
        y0, u0 = start.periodic_state(0.0), start.u
    P0 = np.concatenate([np.asarray(u0, float), system.model_parameters(c)])   # controls, then the model's p
    ode, jac = _trim_ode(model)
    body = list(range(lay.slice("velocity").start, lay.slice("velocity").stop)) + \
        list(range(lay.slice("rates").start, lay.slice("rates").stop)) + \
        list(range(lay.slice("attitude").start, lay.slice("attitude").stop))
    shift = np.zeros(n)
    shift[lay.slice("attitude").start + 2] = condition.turn_rate * T
    cond = _trim_conditions(model, condition, c)
    # the periodicity defect (y(T) - y(0)) / scale is the revolution-mean rate in the units of the
    # harmonic-balance equations
    scale = T * system.rate_scales(omega)
    labels = [f"periodicity {nm}" for nm in lay.names] + [f"condition {i}" for i in range(4)] \
        + [f"control {nm}" for nm in CONTROL_NAMES]
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": max_num_steps}
    jopts = {"abstol": jacobian_rtol, "reltol": jacobian_rtol, "max_num_steps": max_num_steps}
    kw = {"conditions": cond, "mean": body}
    if sensitivities == "variational":
        kw["ode_jacobian"] = jac
    sh = periodic_shooting(ode, y0, T, P0, free=[0, 1, 2, 3], shift=shift, scale=scale, tol=tol, max_iter=max_iter,
                           integrator_options=opts, jacobian_options=jopts, sensitivities=sensitivities,
                           reuse_jacobian=reuse_jacobian, final_monodromy=final_monodromy, labels=labels[:n + 4],
                           expand=False, **kw)
    yb = sh.mean
    vel = yb[0:3]
    speed = float(np.linalg.norm(vel))
    alpha = math.atan2(vel[2], vel[0]) if speed > 0 and condition.airspeed > 0 else 0.0
    beta = math.asin(vel[1] / speed) if speed > 0 and condition.airspeed > 0 else 0.0
    u = sh.p[0:4].copy()
    return ShootingTrim(model=model, condition=condition, controls=dict(zip(CONTROL_NAMES, u.tolist())),
                        attitude={"phi": float(yb[6]), "theta": float(yb[7])},
                        rates={"p": float(yb[3]), "q": float(yb[4]), "r": float(yb[5])},
                        flow_angles={"alpha_F": alpha, "beta_F": beta}, u=u, p=sh.p[4:].copy(), y0=sh.y0,
                        shooting=sh, time_s=time.perf_counter() - t0)
