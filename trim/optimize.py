"""Trim as optimization: free some parameters of the flight or of the design by name, and minimize
or maximize a named output of the trim under named constraints, at the cost of a few trims.

``helisym.trim(model, condition, free=("lateral",), objective="main_rotor_power")`` calls
:func:`optimize_trim`. The problem::

    minimize_p   f(z(p), p)            (an output of :mod:`helisym.trim.outputs`, or a callable)
    subject to   R(z, p) = 0           (the square harmonic-balance trim: z(p) its solution)
                 lo <= g(z(p), p) <= hi (named outputs; the control travel when ``limits``)
                 p_lo <= p <= p_hi

with ``p`` the freed parameters: condition parameters (``airspeed``, ``turn_rate``,
``flight_path_angle``), design parameters the model was built with (``stabilator_incidence``,
``tail_rotor_cant``, ``cg_x``, ``cg_y``, ``cg_z``, ``weight``: ``build_model(design=...)``) and
``lateral``, which drops the lateral closure equation (zero sideslip, zero roll or coordination)
and makes the sideslip ``beta_F`` [rad] the free variable (roll and sideslip traded).

**Method: reduced-space SQP with exact first derivatives.** The trim is solved for ``z`` at every
``p`` (Newton, warm-started from the previous trim along the linear prediction ``z + dz/dp dp``),
so every iterate is a trim. With ``R_z`` factored once per iterate, the implicit-function theorem
gives ``dz/dp = -R_z^-1 R_p``, the reduced gradient ``f_p + f_z dz/dp`` and the reduced constraint
Jacobian; the reduced Hessian of the Lagrangian ``L = f - nu^T g + lambda^T R`` is
``S^T (d^2 L / dw^2) S`` with ``S = [dz/dp; I]`` and the adjoint ``R_z^T lambda = -(f_z - nu^T g_z)``,
at the first iterate from ``n_p`` directional differences of the exact first derivatives
(:func:`_reduced_hessian`), then by damped BFGS updates from the exact reduced gradients. The step is the solution of the small quadratic
program in ``p`` (:func:`scipy.optimize.minimize`, SLSQP, on the quadratic model: no trim inside),
inside a trust region (0.2 rad for angles, 5 % of the nominal rotor speed for its offset, a fifth of the
parameter's magnitude otherwise; doubled
after a full step that reached it, shrunk with the line search), accepted by a backtracking line
search on the l1 merit function. The quasi-Newton method in the ``n_p``-dimensional reduced space
converges superlinearly: a few iterations, each a warm trim and one Jacobian (``n_p`` more at
the first). Measured costs: docs/performance.md ("Trim as optimization").

References: Nocedal & Wright, *Numerical Optimization*, 2nd ed., 2006, Ch. 18 (SQP) and
Sec. 15.4 (reduced-space methods); Biegler, *Nonlinear Programming*, SIAM 2010, Ch. 5.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np
import scipy.linalg as sla

from helisym.model.assembly import DESIGN_PARAMETERS
from helisym.trim.condition import FlightCondition
from helisym.trim.outputs import OUTPUT_LAYOUT, trim_outputs
from helisym.trim.result import TrimError, TrimResult
from helisym.trim.system import AIRCRAFT_UNKNOWNS, CONTROL_NAMES, FREE_PARAMETERS, TrimSystem, _model_for

__all__ = ["OptimizationStats", "free_choices", "optimize_trim"]

#: Free parameters that are angles [rad] (trust region 0.2 rad).
_ANGLES = {"lateral", "flight_path_angle", "stabilator_incidence", "tail_rotor_cant"}
#: Free parameters with a trust region of their own: the rotor-speed offset, 5 % of the nominal speed.
_RADIUS_FRACTION = {"rotor_speed": 0.05}


@dataclass(frozen=True)
class OptimizationStats:
    """Cost and outcome of :func:`optimize_trim`.

    Attributes
    ----------
    iterations : int
        SQP iterations.
    n_trims : int
        Trims solved (line-search trials included).
    newton_steps : int
        Newton iterations over all the trims.
    time_s : float
        Wall time of the whole optimization [s].
    kkt : float
        Final stationarity: the largest reduced-gradient component of the Lagrangian, scaled by
        ``max(1, |f|)``.
    max_violation : float
        Largest constraint violation at the optimum (in the constraint's unit).
    history : tuple of dict
        Per iteration: ``p``, ``objective``, ``kkt``, ``step``, ``alpha``.
    active : tuple of str
        Constraints active at the optimum (``"name<="`` or ``"name>="``).
    """

    iterations: int
    n_trims: int
    newton_steps: int
    time_s: float
    kkt: float
    max_violation: float
    history: tuple = field(repr=False)
    active: tuple = ()


def free_choices(model) -> tuple[str, ...]:
    """The names that ``free=`` accepts for ``model``: the flight parameters, ``lateral`` and the
    design parameters the model was built with."""
    design = tuple(getattr(model.config, "design", None) or ())
    return FREE_PARAMETERS + ("lateral",) + design


class _Problem:
    """The reduced-space problem: parameters, the inner residual and the derivative Functions."""

    def __init__(self, system: TrimSystem, free: Sequence[str], objective, constraints, limits: bool):
        self.system = system
        self.free = tuple(free)
        self.lateral = "lateral" in self.free
        lay, names = system.condition_layout, system.unknowns.names
        self.c_index = [lay.index(f) for f in self.free if f != "lateral"]
        self.p_c = [j for j, f in enumerate(self.free) if f != "lateral"]       # p entries that go into c
        self.p_lat = self.free.index("lateral") if self.lateral else None
        self.i_beta = names.index("beta_F")
        self.lat_row = list(system.equations.names).index("lateral")
        nz, nc, n_p = system.unknowns.size, lay.size, len(self.free)
        self.nz, self.n_p = nz, n_p
        z, p, c0 = ca.MX.sym("z", nz), ca.MX.sym("p", n_p), ca.MX.sym("c", nc)
        c = self._c_of(p, c0)
        out = trim_outputs(system)(z, c)
        v = {n: out[i] for i, n in enumerate(OUTPUT_LAYOUT.names)}
        v.update({n: z[i] for i, n in enumerate(names) if system.unknowns.groups[i] in ("aircraft", "inflow", "other")})
        v.update({n: c[i] for i, n in enumerate(lay.names)})
        f = _named(objective, v, "objective")
        g_names, g_lo, g_hi, g_exprs = [], [], [], []
        for name, (lo, hi) in (constraints or {}).items():
            g_names.append(name)
            g_exprs.append(_named(name, v, "constraints"))
            g_lo.append(-np.inf if lo is None else float(lo))
            g_hi.append(np.inf if hi is None else float(hi))
        if limits:
            ctl = system.model.aircraft.controls
            for j, n in enumerate(CONTROL_NAMES):
                g_names.append(n)
                g_exprs.append(z[names.index(n)])
                g_lo.append(float(ctl.pitch_min[j]))
                g_hi.append(float(ctl.pitch_max[j]))
        self.g_names, self.g_lo, self.g_hi = g_names, np.array(g_lo), np.array(g_hi)
        g = ca.vertcat(*g_exprs) if g_exprs else ca.MX(0, 1)
        # the inner square residual: the trim's, the lateral row replaced by beta_F - p_lat
        R = system.residual(z, c)
        if self.lateral:
            R = ca.vertcat(R[:self.lat_row], z[self.i_beta] - p[self.p_lat], R[self.lat_row + 1:])
        self.eval_fn = ca.Function("opt_eval", [z, p, c0], [f, g])
        self.residual_fn = ca.Function("opt_residual", [z, p, c0], [R], ["z", "p", "c"], ["res"])
        self._newton = None
        lo, hi = np.full(nz, -np.inf), np.full(nz, np.inf)
        blade = system.unknowns.slice("blade")
        lo[blade], hi[blade] = -system.modal_bounds(), system.modal_bounds()
        self.z_lower, self.z_upper = lo, hi
        self.jac_fn = ca.Function("opt_jac", [z, p, c0], [ca.jacobian(R, z), ca.jacobian(R, p), ca.jacobian(f, z),
                                                          ca.jacobian(f, p), ca.jacobian(g, z), ca.jacobian(g, p)])

    @property
    def newton(self):
        """The Newton solver of the inner square system ``R(z; p, c) = 0`` (built once)."""
        from helisym.trim.harmonic import NewtonSolver

        if self._newton is None:
            self._newton = NewtonSolver(self.residual_fn)
        return self._newton

    def _c_of(self, p, c0):
        """``c`` with the freed entries from ``p`` (symbolic or numeric)."""
        if not self.c_index:
            return c0
        if isinstance(p, (ca.MX, ca.SX)):
            parts = [c0[i] for i in range(c0.numel())]
            for k, j in zip(self.c_index, self.p_c):
                parts[k] = p[j]
            return ca.vertcat(*parts)
        c = np.array(c0, float).copy()
        c[self.c_index] = np.asarray(p, float)[self.p_c]
        return c


def _problem(system: TrimSystem, free, objective, constraints, limits: bool) -> _Problem:
    """The :class:`_Problem`, built once per system for named objectives and constraints (the
    constraint bounds are part of the key: they are data of the problem)."""
    if callable(objective):
        return _Problem(system, free, objective, constraints, limits)
    key = (tuple(free), objective, tuple((k, tuple(v)) for k, v in (constraints or {}).items()), bool(limits))
    cache = system.__dict__.setdefault("_opt_problems", {})
    if key not in cache:
        cache[key] = _Problem(system, free, objective, constraints, limits)
    return cache[key]


def _named(obj, v: Mapping[str, Any], what: str):
    """The symbolic value of a named output or of a callable on the named variables."""
    if callable(obj):
        return obj(v)
    if isinstance(obj, str):
        if obj not in v:
            outs = ", ".join(OUTPUT_LAYOUT.names)
            raise ValueError(f"{what}: unknown output {obj!r}; expected one of the trim outputs ({outs}), a trim "
                             "unknown or a condition parameter, or a callable")
        return v[obj]
    raise TypeError(f"{what}: expected an output name or a callable, got {type(obj).__name__}")


def _check_free(model, free) -> tuple[str, ...]:
    free = tuple(free)
    if isinstance(free, str) or not free:
        raise ValueError("free: give the names of the parameters to optimize (a sequence, at least one)")
    choices = free_choices(model)
    for f in free:
        if f not in choices:
            hint = (f" (a design parameter: build the model with build_model(design=({f!r},)))"
                    if f in DESIGN_PARAMETERS else
                    f" ({f!r} is a trim unknown, fixed by the equilibrium equations: bound it with constraints="
                    f"{{{f!r}: (lower, upper)}} or optimize it as the objective; 'lateral' releases roll and sideslip)"
                    if f in AIRCRAFT_UNKNOWNS else "")
            raise ValueError(f"free: {f!r} cannot be freed{hint}; choose from {choices}")
    if len(set(free)) != len(free):
        raise ValueError(f"free: a name is repeated in {free}")
    return free


def optimize_trim(model, condition: FlightCondition, *, free: Sequence[str], objective, maximize: bool = False,
                  constraints: Mapping[str, tuple[float | None, float | None]] | None = None,
                  bounds: Mapping[str, tuple[float, float]] | None = None, limits: bool = True,
                  harmonics: int = 2, system: TrimSystem | None = None, x0=None,
                  design: Mapping[str, float] | None = None, tol: float = 1e-9, opt_tol: float = 1e-7,
                  max_iter: int = 30, check: bool = True) -> TrimResult:
    """The trim that minimizes (or maximizes) ``objective`` over the ``free`` parameters.

    Parameters
    ----------
    model : HelicopterModel
    condition : FlightCondition
        The flight; the freed parameters start from its values (the sideslip of ``lateral`` from
        the trim of the condition).
    free : sequence of str
        :func:`free_choices`: ``airspeed``, ``turn_rate``, ``flight_path_angle``, ``lateral`` and
        the model's design parameters.
    objective : str or callable
        A trim output (:mod:`helisym.trim.outputs`: ``"main_rotor_power"``, ``"total_power"``,
        ...), a trim unknown (``"theta_0"``), a condition parameter (``"airspeed"``), or
        ``objective(v) -> scalar`` on those by name (symbolic).
    maximize : bool
        Maximize instead of minimize.
    constraints : mapping, optional
        ``{name: (lower, upper)}`` on outputs, unknowns or parameters by name (``None`` for no
        bound), e.g. ``{"main_rotor_power": (None, 1.2e6)}``.
    bounds : mapping, optional
        ``{free name: (lower, upper)}`` on the free parameters [SI].
    limits : bool
        The blade-pitch controls inside the travel of ``aircraft.controls`` (constraints).
    harmonics, system, x0, design, tol
        As for :func:`helisym.trim` (``tol``: of every trim).
    opt_tol : float
        Stationarity tolerance: the reduced gradient of the Lagrangian below ``opt_tol max(1, |f|)``
        in the units of the free parameters, with the constraints satisfied to ``1e-8`` relative.
    max_iter : int
        SQP iterations.
    check : bool
        The acceptance check of :func:`helisym.trim` on the optimal trim.

    Returns
    -------
    TrimResult
        The optimal trim; ``free`` holds the optimal parameters by name (``lateral``: the sideslip
        [rad]), ``optimization`` an :class:`OptimizationStats`.

    Raises
    ------
    TrimError
        A trim along the way failed and no step could be taken, or the optimization did not
        converge in ``max_iter`` iterations (status ``'optimization_max_iter'``).
    ValueError
        Unknown names, bounds or options.
    """
    t0 = time.perf_counter()
    free = _check_free(model, free)
    model = _model_for(model, condition)
    if system is None or system.model is not model or system.harmonics != harmonics:
        system = TrimSystem(model, harmonics)
    prob = _problem(system, free, objective, constraints, limits)
    sign = -1.0 if maximize else 1.0
    bounds = dict(bounds or {})
    bad = [k for k in bounds if k not in free]
    if bad:
        raise ValueError(f"bounds: {bad} are not free parameters {free}")
    p_lo = np.array([float(bounds.get(f, (-np.inf, np.inf))[0]) for f in free])
    p_hi = np.array([float(bounds.get(f, (-np.inf, np.inf))[1]) for f in free])
    counter = {"trims": 0, "newton": 0}
    start, c0, p = _start(condition, system, free, x0, design, tol, counter)
    p = np.clip(p, p_lo, p_hi)
    tr = _inner(prob, p, c0, start, tol, counter, condition)
    history, rho, kkt, viol, active, secant = [], 0.0, math.inf, math.inf, (), None
    # trust region of the quadratic model: 0.2 rad for angles, 5 % of Omega_0, a fifth of the value otherwise
    radius = np.array([0.2 if f in _ANGLES else _RADIUS_FRACTION[f] * system.omega if f in _RADIUS_FRACTION
                       else 0.2 * max(1.0, abs(v)) for f, v in zip(free, p)])
    for it in range(max_iter):
        d = _derivatives(prob, tr, p, c0, sign)
        if _converged_unconstrained(d, p, p_lo, p_hi, prob, opt_tol):
            kkt, viol, active = _kkt_unconstrained(d, p, p_lo, p_hi), d["violation"], ()
            history.append({"p": p.tolist(), "objective": sign * d["f"], "kkt": kkt, "step": 0.0})
            break
        H_k = None
        if secant is not None:                   # BFGS update of the last Hessian from the step taken
            s_k = p - secant["p"]
            y_k = d["grad"] - (secant["nu"] @ d["G"] if secant["nu"].size else 0.0) - secant["lg"]
            H_k = _bfgs(secant["H"], s_k, y_k)
        try:
            try:
                qp = _qp_step(d, p, p_lo, p_hi, prob, radius, H_k)
            except _Infeasible:                  # perhaps only within the trust region: without it
                qp = _qp_step(d, p, p_lo, p_hi, prob, None, H_k)
        except _Infeasible as exc:
            raise TrimError(str(exc), status="optimization_infeasible", iterations=it, groups={},
                            condition=condition, x=tr.x, solver="sqp", cause="constraints") from None
        kkt = float(np.max(np.abs(qp["stationarity"]))) / max(1.0, abs(d["f"]))
        viol = d["violation"]
        active = qp["active"]
        history.append({"p": p.tolist(), "objective": sign * d["f"], "kkt": kkt, "step": float(np.max(np.abs(qp["d"]))
                                                                                             if qp["d"].size else 0.0)})
        # the multipliers come from the QP's active set: they hold at this point only if its step is nil
        small_step = not qp["d"].size or float(np.max(np.abs(qp["d"]) / np.maximum(1.0, np.abs(p)))) <= 1e-6
        if kkt <= opt_tol and small_step and viol <= 1e-8 * max(1.0, float(np.max(np.abs(d["g"])) if d["g"].size
                                                                            else 1.0)):
            break
        rho = max(rho, 2.0 * float(np.max(np.abs(qp["mu"]))) if qp["mu"].size else 0.0)
        secant = {"p": p.copy(), "nu": qp["mu"], "lg": qp["lagrangian_gradient"], "H": qp["H"]}
        tr, p, alpha = _line_search(prob, tr, p, c0, d, qp, rho, sign, tol, counter, condition)
        history[-1]["alpha"] = alpha
        # the trust region grows after a full step that reached it, shrinks with the line search
        at_edge = np.abs(qp["d"]) >= 0.99 * radius
        radius = np.where(alpha >= 1.0, np.where(at_edge, 2.0 * radius, radius), np.maximum(alpha, 0.25) * radius)
    else:
        raise TrimError(f"trim optimization did not converge in {max_iter} iterations (KKT {kkt:.2e}, "
                        f"violation {viol:.2e})", status="optimization_max_iter", iterations=max_iter,
                        groups={}, condition=condition, x=tr.x, solver="sqp", cause="solver")
    final = _result_at(condition, system, prob, p, tr, design, tol, counter)
    stats = OptimizationStats(iterations=len(history), n_trims=counter["trims"], newton_steps=counter["newton"],
                              time_s=time.perf_counter() - t0, kkt=kkt, max_violation=viol, history=tuple(history),
                              active=tuple(active))
    return _checked(dataclasses.replace(final, free={f: float(p[j]) for j, f in enumerate(free)},
                                        optimization=stats), condition, check)


def _checked(result: TrimResult, condition, check: bool) -> TrimResult:
    """The optimal trim with the acceptance check of :func:`helisym.trim` (``check``)."""
    if not check:
        return result
    from helisym.trim.acceptance import check_trim

    verdict = check_trim(result)
    if not verdict.ok:
        raise TrimError(verdict.message, status=verdict.status, iterations=result.optimization.iterations,
                        groups=result.residuals, condition=condition, x=result.x, solver="sqp", check=verdict)
    return dataclasses.replace(result, check=verdict)


def _start(condition, system, free, x0, design, tol, counter):
    """The trim of the condition (``x0`` itself when it is that trim), its parameters ``c`` and the
    free parameters' starting values (the sideslip of ``lateral`` from that trim)."""
    if (isinstance(x0, TrimResult) and x0.system is system and x0.condition == condition and not x0.free
            and x0.max_residual <= tol and not design):
        start = x0                                  # already the trim of the condition: no solve
    else:
        start = _plain_trim(condition, system, x0, design, tol, counter)
    c0 = start.c.copy()
    p = np.array([c0[system.condition_layout.index(f)] if f != "lateral" else start.flow_angles["beta_F"]
                  for f in free])
    return start, c0, p


def _solve(system, cond, spec, x0, design, tol, counter) -> TrimResult:
    """One trim on the pieces of :mod:`helisym.trim` (problem, Newton, unchecked result)."""
    from helisym.trim.problem import TrimProblem
    from helisym.trim.solvers import solve
    from helisym.trim.spec import SolveOptions

    problem = TrimProblem(system, spec, cond, design=design or None, x0=x0)
    sol = solve(problem, SolveOptions(solver="newton", tol=tol), x0)
    counter["trims"] += 1
    counter["newton"] += sol.record.iterations or 0
    return problem.accept(sol, tol=tol, check_controls=False, check=False)


def _plain_trim(condition, system, x0, design, tol, counter) -> TrimResult:
    """The trim of the condition as given: the start of the optimization."""
    from helisym.trim.spec import TrimSpec

    return _solve(system, condition, TrimSpec(limits=False), x0, design, tol, counter)


@dataclass(frozen=True)
class _Point:
    """An iterate: the trim unknowns ``x`` (= z) solved at the parameters of the iterate."""

    x: np.ndarray
    jacobian: Any = None


def _inner(prob: _Problem, p, c0, start, tol, counter, condition) -> _Point:
    """The square trim at the parameters ``p``: Newton on the problem's own residual (built once,
    no per-trim construction) from ``start`` (a trim, a point or unknowns); the Jacobian of the
    previous point starts the chord steps."""
    from helisym.trim.harmonic import ConvergenceError

    x0 = np.asarray(start.x if isinstance(start, (TrimResult, _Point)) else start, float)[:prob.nz]
    x0 = np.clip(x0, prob.z_lower, prob.z_upper)
    J0 = start.jacobian if isinstance(start, _Point) else None
    try:
        sol = prob.newton.solve(x0, np.asarray(p, float), c0, tol=tol, max_iter=50, reuse=True, jacobian=J0,
                                lower=prob.z_lower, upper=prob.z_upper)
    except (ConvergenceError, RuntimeError) as exc:
        counter["trims"] += 1
        raise TrimError(f"no trim at the parameters {np.asarray(p).tolist()} ({str(exc).splitlines()[0]})",
                        status=getattr(exc, "status", "evaluation_error"), iterations=getattr(exc, "iterations", None),
                        groups={}, condition=condition, x=x0, solver="newton", cause="solver") from exc
    counter["trims"] += 1
    counter["newton"] += sol.iterations or 0
    return _Point(np.asarray(sol.x, float), sol.stats.get("jacobian"))


def _result_at(condition, system, prob: _Problem, p, point: _Point, design, tol, counter) -> TrimResult:
    """The :class:`TrimResult` of an iterate (one Newton check on the trim's own problem)."""
    from helisym.trim.spec import TrimSpec

    cond = condition
    des = dict(design or {})
    for j, f in enumerate(prob.free):
        if f == "lateral":
            continue
        if f in FREE_PARAMETERS:
            cond = dataclasses.replace(cond, **{f: float(p[j])})
        else:
            des[f] = float(p[j])
    if cond.weight is not None and "weight" in prob.free:      # the free offset carries it
        cond = dataclasses.replace(cond, weight=None)
    if cond.cg_station is not None and any(f in prob.free for f in ("cg_x", "cg_y", "cg_z")):
        cond = dataclasses.replace(cond, cg_station=None)
    spec = (TrimSpec(free=("lateral",), fixed={"beta_F": float(p[prob.p_lat])}, limits=False) if prob.lateral
            else TrimSpec(limits=False))
    return _solve(system, cond, spec, point.x, des, tol, counter)


def _derivatives(prob: _Problem, tr: TrimResult, p, c0, sign: float) -> dict:
    """Values and reduced first derivatives (the implicit-function theorem) at an iterate."""
    z = np.asarray(tr.x, float)[:prob.nz]
    f, g = (np.asarray(v, float).ravel() for v in prob.eval_fn(z, p, c0))
    Rz, Rp, fz, fp, gz, gp = (np.asarray(ca.DM(v).full(), float) for v in prob.jac_fn(z, p, c0))
    f, fz, fp = sign * float(f[0]), sign * fz.ravel(), sign * fp.ravel()
    lu = sla.lu_factor(Rz)
    dzdp = -sla.lu_solve(lu, Rp)
    grad = fp + fz @ dzdp
    G = gp + gz @ dzdp if g.size else np.zeros((0, p.size))
    viol = float(np.max(np.concatenate([[0.0], prob.g_lo - g, g - prob.g_hi]))) if g.size else 0.0
    return {"z": z, "f": f, "g": g, "fz": fz, "fp": fp, "gz": gz, "gp": gp, "Rz": Rz, "Rp": Rp, "grad": grad,
            "G": G, "dzdp": dzdp, "lu": lu, "violation": viol, "c0": c0, "p": p, "sign": sign}


def _bfgs(H: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Damped BFGS update of the reduced Hessian ``H`` by the step ``s`` and the change ``y`` of the
    reduced Lagrangian gradient (Powell's damping keeps it positive definite; Nocedal & Wright,
    Procedure 18.2)."""
    Hs = H @ s
    sHs = float(s @ Hs)
    if sHs <= 0.0 or not np.all(np.isfinite(y)):
        return H
    sy = float(s @ y)
    theta = 1.0 if sy >= 0.2 * sHs else 0.8 * sHs / (sHs - sy)
    r = theta * y + (1.0 - theta) * Hs
    return H - np.outer(Hs, Hs) / sHs + np.outer(r, r) / float(s @ r)


class _Infeasible(RuntimeError):
    """The linearized constraints of the SQP step have no solution."""


def _kkt_unconstrained(d: dict, p, p_lo, p_hi) -> float:
    """Stationarity with no constraint active (the bounds' multipliers take what they hold)."""
    g = d["grad"]
    g = np.where(np.isclose(p, p_lo) & (g > 0), 0.0, np.where(np.isclose(p, p_hi) & (g < 0), 0.0, g))
    return float(np.max(np.abs(g))) / max(1.0, abs(d["f"])) if g.size else 0.0


def _converged_unconstrained(d: dict, p, p_lo, p_hi, prob: _Problem, opt_tol: float) -> bool:
    """Stationary with every constraint strictly inside its bounds: the optimum (no QP needed)."""
    g = d["g"]
    inside = not g.size or bool(np.all((g - prob.g_lo > 1e-8 * np.maximum(1.0, np.abs(g)))
                                       & (prob.g_hi - g > 1e-8 * np.maximum(1.0, np.abs(g)))))
    return inside and _kkt_unconstrained(d, p, p_lo, p_hi) <= opt_tol


def _reduced_hessian(prob: _Problem, d: dict, nu: np.ndarray) -> np.ndarray:
    """``S^T (d^2 L / dw^2) S``, ``L = f - nu^T g + lambda^T R`` with the adjoint ``lambda``.

    Column ``j`` is the directional derivative of the exact (AD, structured) gradient ``S^T dL/dw``
    along ``s_j = (dz/dp e_j, e_j)``, by a forward difference of that exact first derivative (the
    base point's Jacobians are at hand) with a step of ``1e-7`` in the largest component of ``w``:
    an error of order ``1e-7`` relative, which leaves Newton's convergence quadratic down to the
    optimization tolerance (measured against forward-over-forward AD of the plain residual, which
    agrees with central differences to ``3e-11`` but costs ~7 Jacobians per direction: forward AD
    through the model's mapped graph is slow; a difference costs one).
    """
    rhs = d["fz"] - (nu @ d["gz"] if nu.size else 0.0)
    lam = -sla.lu_solve(d["lu"], rhs, trans=1)
    S = np.vstack([d["dzdp"], np.eye(prob.n_p)])
    nz, sign = prob.nz, d["sign"]

    def grad_l(Rz, Rp, fz, fp, gz, gp, signed=False):
        f_w = np.concatenate([np.ravel(fz), np.ravel(fp)]) * (1.0 if signed else sign)
        gw = f_w + lam @ np.hstack([Rz, Rp])
        if nu.size:
            gw -= nu @ np.hstack([gz, gp])
        return S.T @ gw

    g0 = grad_l(d["Rz"], d["Rp"], d["fz"], d["fp"], d["gz"], d["gp"], signed=True)
    w0 = np.concatenate([d["z"], d["p"]])
    H = np.zeros((prob.n_p, prob.n_p))
    for j in range(prob.n_p):
        h = 1e-7 / max(float(np.max(np.abs(S[:, j]))), 1e-12)
        w = w0 + h * S[:, j]
        mats = (np.asarray(ca.DM(v).full(), float) for v in prob.jac_fn(w[:nz], w[nz:], d["c0"]))
        H[:, j] = (grad_l(*mats) - g0) / h
    return 0.5 * (H + H.T)


def _qp_step(d: dict, p, p_lo, p_hi, prob: _Problem, radius=None, hessian=None) -> dict:
    """The SQP step: the quadratic model's minimizer under the linearized constraints and bounds.

    ``hessian``: the reduced Hessian to use (a secant update of an earlier exact one); default the
    exact one at this iterate (:func:`_reduced_hessian`)."""
    from scipy.optimize import minimize

    n = p.size
    g, G = d["g"], d["G"]
    lo_rows, hi_rows = np.isfinite(prob.g_lo), np.isfinite(prob.g_hi)
    nu0 = np.zeros(g.size)
    exact = hessian is None
    H = _reduced_hessian(prob, d, nu0) if exact else np.asarray(hessian, float)
    for _ in range(2):                         # the multipliers enter the Hessian: one refinement if active
        w, V = np.linalg.eigh(H)
        Hpd = (V * np.maximum(w, 1e-8 * max(1.0, np.max(np.abs(w))))) @ V.T   # convexified model
        cons = []
        if g.size:
            if np.any(lo_rows):
                cons.append({"type": "ineq", "fun": lambda x: (g + G @ x - prob.g_lo)[lo_rows],
                             "jac": lambda x: G[lo_rows]})
            if np.any(hi_rows):
                cons.append({"type": "ineq", "fun": lambda x: (prob.g_hi - g - G @ x)[hi_rows],
                             "jac": lambda x: -G[hi_rows]})
        lo_b, hi_b = p_lo - p, p_hi - p
        if radius is not None:                         # the trust region of the quadratic model
            lo_b, hi_b = np.maximum(lo_b, -radius), np.minimum(hi_b, radius)
        bnds = list(zip(lo_b, hi_b))
        x0 = -np.linalg.solve(Hpd, d["grad"])
        x0 = np.clip(x0, lo_b, hi_b)
        # in scaled variables y = step / scale (the trust region's size): a well-conditioned small QP
        scale = np.asarray(radius if radius is not None else np.maximum(np.abs(p), 0.1), float)
        gs, Hs = d["grad"] * scale, Hpd * np.outer(scale, scale)
        k = 1.0 / max(float(np.max(np.abs(gs))), float(np.max(np.abs(Hs))), 1e-300)
        cons_s = [{"type": c_["type"], "fun": (lambda f_: lambda y: f_(y * scale))(c_["fun"]),
                   "jac": (lambda j_: lambda y: j_(y * scale) * scale)(c_["jac"])} for c_ in cons]
        res = minimize(lambda y: k * (gs @ y + 0.5 * y @ Hs @ y), x0 / scale, jac=lambda y: k * (gs + Hs @ y),
                       bounds=[(lo_ / s_, hi_ / s_) for (lo_, hi_), s_ in zip(bnds, scale)], constraints=cons_s,
                       method="SLSQP", options={"ftol": 1e-15, "maxiter": 500})
        step = np.asarray(res.x, float) * scale
        lin = g + G @ step if g.size else g
        lin_viol = float(np.max(np.concatenate([[0.0], prob.g_lo - lin, lin - prob.g_hi]))) if g.size else 0.0
        if not res.success and (res.status == 4 or lin_viol > 1e-5 * max(1.0, float(np.max(np.abs(g))))):
            # SLSQP: the linearized constraints are incompatible (or it could not meet them)
            raise _Infeasible(f"the constraints cannot all be met near p = {p.tolist()} (their linearization "
                              f"is infeasible; largest violation {d['violation']:.3g})")
        nu = _multipliers(d, step, Hpd, prob, p, p_lo, p_hi)
        if not np.any(nu) or not exact:
            break
        H = _reduced_hessian(prob, d, nu)
    stat = d["grad"] - (nu @ G if nu.size else 0.0)
    # bound multipliers take what the bounds hold
    at_lo, at_hi = np.isclose(p, p_lo), np.isclose(p, p_hi)
    stat = np.where(at_lo & (stat > 0), 0.0, np.where(at_hi & (stat < 0), 0.0, stat))
    act = [f"{prob.g_names[i]}>=" for i in range(g.size) if abs(g[i] - prob.g_lo[i]) <= 1e-8 * max(1, abs(g[i]))] + \
          [f"{prob.g_names[i]}<=" for i in range(g.size) if abs(prob.g_hi[i] - g[i]) <= 1e-8 * max(1, abs(g[i]))]
    return {"d": step, "mu": nu, "H": H, "stationarity": stat if n else np.zeros(0), "active": act,
            "lagrangian_gradient": d["grad"] - (nu @ G if nu.size else 0.0)}


def _multipliers(d: dict, step, H, prob: _Problem, p, p_lo, p_hi) -> np.ndarray:
    """Signed multipliers ``nu`` of the constraints active at the QP solution (``L = f - nu^T g``):
    ``nu >= 0`` at a lower bound, ``<= 0`` at an upper one; least squares on stationarity."""
    g, G = d["g"], d["G"]
    if not g.size:
        return np.zeros(0)
    gl = g + G @ step
    scale = np.maximum(1.0, np.abs(g))
    lo_act = np.isfinite(prob.g_lo) & (gl - prob.g_lo <= 1e-7 * scale)
    hi_act = np.isfinite(prob.g_hi) & (prob.g_hi - gl <= 1e-7 * scale)
    act = np.flatnonzero(lo_act | hi_act)
    nu = np.zeros(g.size)
    if act.size:
        r = d["grad"] + H @ step
        free_p = ~(np.isclose(p + step, p_lo) | np.isclose(p + step, p_hi))
        A = G[act][:, free_p].T
        sol = np.linalg.lstsq(A, r[free_p], rcond=None)[0] if A.size else np.zeros(act.size)
        for k, i in enumerate(act):
            nu[i] = max(sol[k], 0.0) if lo_act[i] else min(sol[k], 0.0)
    return nu


def _merit(f: float, g: np.ndarray, prob: _Problem, rho: float) -> float:
    viol = np.sum(np.maximum(0.0, prob.g_lo - g)) + np.sum(np.maximum(0.0, g - prob.g_hi)) if g.size else 0.0
    return f + rho * viol


def _line_search(prob: _Problem, tr, p, c0, d, qp, rho, sign, tol, counter, condition):
    """Backtracking on the l1 merit from the trim ``tr`` along the QP step (each trial a warm trim
    from the linear prediction ``z + dz/dp alpha dp``)."""
    step = qp["d"]
    phi0 = _merit(d["f"], d["g"], prob, rho)
    slope = float(d["grad"] @ step) - rho * (np.sum(np.maximum(0.0, prob.g_lo - d["g"]))
                                             + np.sum(np.maximum(0.0, d["g"] - prob.g_hi)) if d["g"].size else 0.0)
    alpha, last_err = 1.0, None
    for _ in range(12):
        p_try = p + alpha * step
        x_pred = _Point(d["z"] + d["dzdp"] @ (alpha * step), getattr(tr, "jacobian", None))
        try:
            t_try = _inner(prob, p_try, c0, x_pred, tol, counter, condition)
        except TrimError as exc:
            last_err, alpha = exc, 0.5 * alpha
            continue
        f_try, g_try = (np.asarray(v, float).ravel() for v in prob.eval_fn(
            np.asarray(t_try.x, float)[:prob.nz], p_try, c0))
        phi = _merit(sign * float(f_try[0]), g_try, prob, rho)
        if phi <= phi0 + 1e-4 * alpha * min(slope, 0.0) + 1e-12 * max(1.0, abs(phi0)):
            return t_try, p_try, alpha
        alpha *= 0.5
    if last_err is not None:
        raise last_err
    return t_try, p_try, alpha                   # no decrease found: the last trial (stationarity decides)

