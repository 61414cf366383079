"""The helicopter trim, :func:`trim`: one call that poses, solves, checks and diagnoses a trim.

The pieces live in their own modules: the problem (:mod:`helisym.trim.system`), the result
(:mod:`helisym.trim.result`) and sweeps (:mod:`helisym.trim.sweep`); this module re-exports their
names so that ``from helisym.trim.trim import TrimSystem`` keeps working.
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from helisym.model.interrupt import interruptible
from helisym.trim.condition import FlightCondition


from helisym.trim.problem import TrimProblem, _principal_flow_angles, start_unknowns  # noqa: F401
from helisym.trim.result import SolverStats, TrimError, TrimResult
from helisym.trim.solvers import solve
from helisym.trim.spec import SolveOptions, TrimSpec
from helisym.trim.sweep import CONTINUATION_FIELDS, SweepResult, _between, sweep_with  # noqa: F401
from helisym.trim.system import (AIRCRAFT_UNKNOWNS, CONDITION_LAYOUT, CONTROL_NAMES, FREE_PARAMETERS,  # noqa: F401
                                  INCH, STICK_NAMES, TrimSystem, _model_for, condition_layout, grid_points)

__all__ = ["AIRCRAFT_UNKNOWNS", "CONDITION_LAYOUT", "FREE_PARAMETERS", "STICK_NAMES", "TrimSystem", "TrimResult",
           "TrimError", "SolverStats", "SweepResult", "trim", "trim_sweep", "grid_points"]




_SPEC_DEFAULTS = dict(free=(), fixed={}, bounds={}, objective=None, limits=True)
_OPTION_DEFAULTS = SolveOptions()


@interruptible()
def trim(model, condition: FlightCondition, *, harmonics: int = 2, method: str = "simultaneous",
         solver: str = "ipopt", objective: Callable[[Mapping[str, Any]], Any] | None = None,
         free: Sequence[str] = (), fixed: Mapping[str, float] | None = None, x0=None,
         n_points: int | None = None, tol: float = 1e-9, max_iter: int = 50, limits: bool = True,
         system: TrimSystem | None = None, derivatives: str = "implicit",
         hessian: str | None = None, reuse_jacobian: bool = True,
         bounds: Mapping[str, tuple[float, float]] | None = None,
         design: Mapping[str, float] | None = None, check: bool = True, diagnose: bool = True,
         spec: TrimSpec | None = None, options: SolveOptions | None = None,
         constraints: Mapping[str, tuple[float | None, float | None]] | None = None,
         maximize: bool = False) -> TrimResult:
    """Trim the helicopter by harmonic balance (seed paper Eqs. 12-22).

    The trim is posed by a :class:`~helisym.trim.spec.TrimSpec` (what is free, fixed, bounded
    and optimized: ``free``, ``fixed``, ``bounds``, ``objective``, ``limits``, or ``spec=``),
    solved as :class:`~helisym.trim.spec.SolveOptions` say (``method``, ``solver``, ``tol``,
    ``max_iter``, ``hessian``, ``reuse_jacobian``, ``derivatives``, or ``options=``) on the
    harmonic-balance problem of the model (:class:`TrimSystem`, ``system=`` to reuse one), then
    checked and, on failure, diagnosed.

    Parameters
    ----------
    model : HelicopterModel
        From :func:`helisym.build_model`.
    condition : FlightCondition
    harmonics : int
        ``H``, harmonics of the reference blade's (and unsteady states') Fourier series.
    method : {'simultaneous', 'inner_outer'}
        All unknowns together, or the paper's inner/outer loop: the unsteady harmonics eliminated
        exactly station by station (:func:`helisym.trim.harmonic.eliminate_linear`), the solver
        seeing only the outer unknowns ``x_OL`` (Eq. 13).
    solver : {'ipopt', 'newton', 'rootfinder'}
        IPOPT with exact derivatives (:func:`~helisym.trim.harmonic.solve_ipopt`); Newton
        (:class:`~helisym.trim.harmonic.NewtonSolver`, built once per :class:`TrimSystem` and
        method, square systems only); or CasADi's Newton ``rootfinder``
        (:func:`~helisym.trim.harmonic.solve_newton`, rebuilt for every trim; kept as a reference).
        With ``'newton'`` and ``method='inner_outer'`` the unsteady harmonics are solved exactly
        block by block at every outer iterate and the step is the outer (Schur-complement) Newton
        step (see ``NewtonSolver``).
    objective : str or callable, optional
        A name -- a trim output (:mod:`helisym.trim.outputs`: ``"main_rotor_power"``,
        ``"total_power"``, ``"tail_rotor_power"``, ``"coning"``, ...), a trim unknown or a
        condition parameter -- minimized (``maximize=True``: maximized) over the ``free``
        parameters by the reduced-space SQP of :func:`helisym.trim.optimize.optimize_trim`
        (every iterate a trim; a few trims in all), with ``constraints`` and ``bounds``. Or a
        callable ``objective(v) -> scalar`` on a mapping ``v`` of symbolic trim variables by name
        (the aircraft unknowns, inflow and tail states, the condition parameters, and
        ``main_rotor_power`` [W]), solved by IPOPT on all the unknowns (the first round's route;
        ``constraints`` or ``maximize`` send it to the SQP as well). Needed when ``free`` has
        more entries than ``fixed``.
    constraints : dict, optional
        ``{name: (lower, upper)}`` on trim outputs, unknowns or parameters by name (``None``: no
        bound; equal bounds: an equality), e.g. ``{"main_rotor_power": (None, 1.5e6)}``; with an
        objective (SQP).
    maximize : bool
        Maximize the objective (SQP).
    bounds : dict, optional
        ``{unknown: (lower, upper)}`` bounds on trim unknowns (e.g. ``{"phi": (-0.17, 0.17)}``),
        in addition to the control travel.
    check : bool
        Accept a converged trim only if it is the physical orbit (:mod:`helisym.trim.acceptance`):
        the mean lag agrees with the rotor torque and no rotor, inflow or aerodynamic mode of its
        linear model is unstable; otherwise :class:`TrimError` with status
        ``'lag_torque_mismatch'`` or ``'unstable_rotor'``. The outcome is ``result.check``.
        ``False`` skips it (about 0.05 s on the 58-state and 0.2 s on the 218-state model).
    design : dict, optional
        Design offsets by name for a model built with ``build_model(design=...)``
        (:data:`helisym.model.assembly.DESIGN_PARAMETERS`, SI units): entries of the trim
        parameters ``c`` (:attr:`TrimSystem.condition_layout`); unnamed ones stay zero.
    free : sequence of str
        Condition parameters solved for (:data:`FREE_PARAMETERS`: ``airspeed``, ``turn_rate``,
        ``flight_path_angle``); the condition's value is the initial guess. ``"lateral"`` drops
        the lateral closure equation (zero sideslip, zero roll or coordination): roll and
        sideslip are then traded by the ``objective`` (e.g. minimum power; see
        ``docs/examples/trim_optimization.py``), its value at the optimum in ``result.free``.
    fixed : dict, optional
        Trim unknowns held at given values (e.g. ``{"theta_0": 0.26}`` with
        ``free=("flight_path_angle",)`` finds the climb angle for a collective).
    x0 : TrimResult or array_like, optional
        Initial guess: a previous trim (matched by unknown name; other harmonics allowed) or the
        unknown vector. Default: :meth:`TrimSystem.initial_guess`.
    n_points : int, optional
        Minimum azimuth grid (default ``4H + 4`` rounded up to a multiple of ``N_b``).
    tol : float
        Acceptance tolerance on the largest scaled residual.
    max_iter : int
    limits : bool
        Keep the controls inside the travel of ``aircraft.controls`` (IPOPT bounds; for Newton a
        trim outside the travel raises :class:`TrimError` with status ``'control_limits'``).
    system : TrimSystem, optional
        Prebuilt equations (reuse over a sweep); must match ``model`` and ``harmonics``.
    derivatives : {'implicit', 'through_solve'}
        Derivatives of the eliminated inner solution (inner/outer only, see ``eliminate_linear``).
    reuse_jacobian : bool
        Newton only: keep a Jacobian while it contracts the residual by 4 per step (chord steps,
        refreshed otherwise), and start from the last Jacobian of ``x0`` when ``x0`` is a
        :class:`TrimResult` of the same equations and method (a warm start then often needs no
        new Jacobian). ``False``: a new Jacobian at every step (classic Newton).
    hessian : {'exact', 'limited-memory'}, optional
        IPOPT's Hessian of the Lagrangian. Default: ``'limited-memory'`` for a square trim without
        objective, ``'exact'`` otherwise. For a square system with a nonsingular Jacobian the
        primal Newton step of IPOPT is ``J dz = -res`` whatever the Hessian, so the iterates are
        the same (measured: same iterations) at a tenth of the cost; the constraint Jacobian is
        always exact.

    spec : TrimSpec, optional
        The specification as one object (then ``free``, ``fixed``, ``bounds``, ``objective`` and
        ``limits`` must be left at their defaults).
    options : SolveOptions, optional
        The solver options as one object (then ``method``, ``solver``, ``tol``, ``max_iter``,
        ``hessian``, ``reuse_jacobian`` and ``derivatives`` must be left at their defaults).
    diagnose : bool
        When a square trim with ``limits=True`` fails, find out why before raising: the trim is
        solved again by IPOPT (after Newton: first inside the travel, which is then the answer,
        ``result.stats.solver == 'ipopt'``), from the physics guess if ``x0`` was given, then
        without the control travel. If that trim lies inside the travel it is the answer; if it needs a control beyond its travel, :class:`TrimError` has
        ``cause='control_travel'`` and names the control, the pitch it needs and its travel;
        otherwise ``cause='solver'`` (no trim found by either), or ``'spurious_root'`` when the
        only root found fails the acceptance check. ``False``: raise the first failure as is.

    Returns
    -------
    TrimResult

    Raises
    ------
    TrimError
        No trim: solver failure, a residual above ``tol`` or a root rejected by the acceptance
        check (with status, iterations, groups and the diagnosed ``cause``).
    ValueError
        Invalid options (unknown names, non-square system without objective, ...).
    """
    if isinstance(objective, str) or constraints or maximize:
        if fixed:
            raise ValueError("fixed: with a named objective, hold a quantity by constraints={name: (value, value)}")
        if spec is not None or options is not None:
            raise ValueError("spec= and options= describe the IPOPT/Newton trims; give free, objective, constraints "
                             "and bounds by keyword for an optimized trim")
        from helisym.trim.optimize import optimize_trim

        return optimize_trim(model, condition, free=free, objective=objective, maximize=maximize,
                             constraints=constraints, bounds=bounds, limits=limits, harmonics=harmonics, system=system,
                             x0=x0, design=design, tol=tol, max_iter=max(max_iter, 30), check=check)
    spec, options = _spec_and_options(spec, options, dict(free=free, fixed=fixed, bounds=bounds, objective=objective,
                                                          limits=limits),
                                      dict(method=method, solver=solver, tol=tol, max_iter=max_iter, hessian=hessian,
                                           reuse_jacobian=reuse_jacobian, derivatives=derivatives))
    args = dict(harmonics=harmonics, method=options.method, solver=options.solver, objective=spec.objective,
                free=spec.free, fixed=dict(spec.fixed), x0=x0, n_points=n_points, tol=options.tol,
                max_iter=options.max_iter, limits=spec.limits, system=system, derivatives=options.derivatives,
                hessian=options.hessian, reuse_jacobian=options.reuse_jacobian, bounds=dict(spec.bounds),
                design=design, check=check)
    try:
        res = _solve_trim(model, condition, **args)
    except TrimError as exc:
        res = _recover(model, condition, exc, args, spec, diagnose)
    if (check and x0 is None and spec.plain
            and (condition.turn_rate != 0.0 or condition.flight_path_angle != 0.0)):
        res = _on_connected_branch(model, condition, res, args)
    return res


def _spec_and_options(spec: TrimSpec | None, options: SolveOptions | None, spec_kw: dict,
                      option_kw: dict) -> tuple[TrimSpec, SolveOptions]:
    """The :class:`TrimSpec` and :class:`SolveOptions` of :func:`trim`: given as objects, or by keyword."""
    if spec is None:
        spec = TrimSpec(**spec_kw)
    else:
        normal = dict(spec_kw, free=tuple(spec_kw["free"]), fixed=dict(spec_kw["fixed"] or {}),
                      bounds=dict(spec_kw["bounds"] or {}))
        given = [k for k, v in normal.items() if v != _SPEC_DEFAULTS[k]]
        if given:
            raise ValueError(f"give the trim specification either as spec= or as {given}, not both")
    if options is None:
        options = SolveOptions(**option_kw)
    else:
        given = [k for k, v in option_kw.items() if v != getattr(_OPTION_DEFAULTS, k)]
        if given:
            raise ValueError(f"give the solver options either as options= or as {given}, not both")
    return spec, options


def _recover(model, condition: FlightCondition, exc: TrimError, args: dict, spec: TrimSpec,
             diagnose: bool) -> TrimResult:
    """After the first solve of :func:`trim` failed with ``exc``: try again or diagnose, or re-raise.

    A rejected root (``exc.check``) is tried again from the physics guess and with the other
    solver; a square trim inside the travel that still fails is diagnosed (:func:`_diagnose`).
    """
    square = spec.square
    if exc.check is None:
        if not (diagnose and spec.limits and square):
            raise exc
        return _diagnose(model, condition, exc, args)
    exc.cause = "spurious_root"
    if not diagnose:
        raise exc
    other = "ipopt" if args["solver"] != "ipopt" else "newton"
    tries = [dict(args, x0=None, solver=other)] if square or other == "ipopt" else []
    if args["x0"] is not None:
        tries.insert(0, dict(args, x0=None))
    for kw in tries:
        try:
            return _solve_trim(model, condition, **kw)
        except TrimError:
            continue
    if not (spec.limits and square):
        raise exc
    return _diagnose(model, condition, exc, args)


def _diagnose(model, condition: FlightCondition, first: TrimError, args: dict) -> TrimResult:
    """The second look of :func:`trim` (``diagnose=True``) after ``first`` failed."""
    retry = dict(args, solver="ipopt", method="simultaneous", check=True)
    if retry["system"] is not None and retry["system"].model is not _model_for(model, condition):
        retry["system"] = None
    if args["solver"] != "ipopt":          # IPOPT inside the travel first: Newton may have lost its way
        try:
            return _solve_trim(model, condition, **retry)
        except TrimError:
            pass
    if args["x0"] is not None:             # the given start may be the trouble: the physics guess
        try:
            return _solve_trim(model, condition, **dict(args, x0=None))
        except TrimError:
            pass
    retry["limits"] = False
    try:
        try:
            res = _solve_trim(model, condition, **retry)
        except TrimError:
            res = _continue_from_level(model, condition, args)
            if res is None:
                raise
    except TrimError as exc:
        cause = "spurious_root" if exc.check is not None else "solver"
        if cause == "spurious_root":
            why = "the only root found without the travel limits is spurious: " + str(exc.args[0]).split("(", 1)[-1].rstrip(")")
        elif exc.status == "continuation_failed":
            why = "IPOPT without the travel limits also failed; " + str(exc.args[0]).split(" (", 1)[-1].rstrip(")")
        else:
            why = f"IPOPT without the travel limits also failed ({exc.status})"
        raise TrimError(why, status=first.status, iterations=first.iterations, groups=first.groups,
                        condition=condition, x=first.x, solver=first.solver, cause=cause) from first
    ctl = res.model.aircraft.controls
    u = res.u
    out = []
    for j, n in enumerate(CONTROL_NAMES):
        lo, hi = ctl.pitch_min[j], ctl.pitch_max[j]
        if not lo - 1e-9 <= u[j] <= hi + 1e-9:
            out.append(f"{n} needs {math.degrees(u[j]):+.2f} deg (travel {math.degrees(lo):+.2f}..{math.degrees(hi):+.2f} deg)")
    if out:
        raise TrimError("control travel: " + "; ".join(out), status="control_limits", iterations=first.iterations,
                        groups=first.groups, condition=condition, x=res.x, solver=first.solver,
                        cause="control_travel") from first
    return res


def _det_sign(system: TrimSystem, z, c) -> float:
    """Sign of the determinant of the square trim Jacobian ``d res / d z`` at ``(z, c)``."""
    if getattr(system, "_jac_fn", None) is None:
        system._jac_fn = system.residual.jacobian()
    jac = np.asarray(system._jac_fn(z, c, 0)[0], dtype=float)
    return float(np.linalg.slogdet(jac)[0])


def _on_connected_branch(model, condition: FlightCondition, res: "TrimResult", args: dict) -> "TrimResult":
    """A cold-start trim of a climb or turn, checked to lie on the branch connected to gentler flight.

    Near a thrust or power limit the trim curve folds and two trims exist at one condition (at
    140 kn and 45 deg of bank with the B1 loading: collective 24.4 and 25.6 deg, both with stable
    rotor modes); a cold start may land on either. The sign of the trim Jacobian's determinant
    changes across a fold, so a trim whose sign differs from that of the same equations at a
    quarter of the climb angle and turn rate lies beyond one: it is replaced by the trim reached by
    continuation from there, or refused (``cause='beyond_fold'``)."""
    system, model = res.system, res.model          # the model of the condition's weight and CG
    gentle = dataclasses.replace(condition, lateral=condition.lateral_mode,
                                 flight_path_angle=0.25 * condition.flight_path_angle,
                                 turn_rate=0.25 * condition.turn_rate)
    kw = dict(args, x0=None, system=system, solver="newton", check=False)
    try:
        ref = _solve_trim(model, gentle, **kw)
    except TrimError:
        return res                                    # nothing to compare with
    if _det_sign(system, ref.x, ref.c) == _det_sign(system, res.x, res.c):
        return res
    steps = [_between(gentle, dataclasses.replace(condition, lateral=condition.lateral_mode), t)
             for t in (1 / 3, 2 / 3, 1.0)]
    kws = {k: v for k, v in args.items() if k not in ("solver", "x0", "system", "diagnose", "check")}
    sweep = trim_sweep(model, steps, x0=ref, system=system, solver="newton", diagnose=False, cold_retry=False,
                       continuation=3, **kws)
    if sweep[-1] is not None and _det_sign(system, sweep[-1].x, sweep[-1].c) == _det_sign(system, ref.x, ref.c):
        return dataclasses.replace(sweep[-1], condition=condition)
    raise TrimError("the trim found lies beyond a fold of the trim curve (another branch: the sign of the trim "
                    "Jacobian's determinant differs from gentler flight) and continuation from gentler flight "
                    "does not reach this condition: a thrust or power limit lies in between",
                    status="beyond_fold", iterations=res.stats.iterations, groups=res.residuals, condition=condition,
                    x=res.x, solver=res.stats.solver, cause="beyond_fold")


def _continue_in_sideslip(model, condition: FlightCondition, args: dict) -> "TrimResult | None":
    """Newton continuation without the travel limits in the fixed sideslip of a steady-heading
    sideslip trim, from zero sideslip (eight steps, each halved up to three times)."""
    beta = float(args["fixed"]["beta_F"])
    kw = dict(args, solver="newton", limits=False, check=True)
    prev, done = None, 0.0
    targets = list(np.linspace(0.0, 1.0, 9))
    halvings = 0
    while targets:
        t = targets[0]
        try:
            prev = _solve_trim(model, condition, **dict(kw, x0=prev, fixed={"beta_F": t * beta}))
            done = t
            targets.pop(0)
        except TrimError:
            halvings += 1
            if prev is None or halvings > 3 * 8:
                break
            targets.insert(0, 0.5 * (done + t))
    if targets:
        if prev is None:
            return None
        power = float(prev.system.main_rotor_power()(prev.x, prev.c))
        raise TrimError(f"continuation in sideslip got to {math.degrees(done * beta):+.1f} deg (main-rotor power "
                        f"{power / 1e3:.0f} kW, tail-rotor pitch {math.degrees(prev.controls['theta_t']):.1f} deg "
                        "there), then no trim", status="continuation_failed", iterations=None,
                        groups=prev.residuals, condition=condition, x=prev.x, solver="newton")
    return prev


def _continue_from_level(model, condition: FlightCondition, args: dict) -> "TrimResult | None":
    """Last resort of the diagnosis: continuation without the travel limits from straight and
    level flight at the same airspeed to ``condition`` (climb angle and turn rate in four steps,
    each halved up to three times, Newton); None if it does not get there or there is nothing to
    continue (a level condition, fixed unknowns)."""
    fixed, free = dict(args.get("fixed") or {}), tuple(args.get("free") or ())
    if free == ("lateral",) and list(fixed) == ["beta_F"]:
        return _continue_in_sideslip(model, condition, args)
    if fixed or free:
        return None
    level = dataclasses.replace(condition, flight_path_angle=0.0, turn_rate=0.0)
    if level == condition:
        return None
    steps = [_between(level, condition, t) for t in (0.0, 0.25, 0.5, 0.75, 1.0)]
    kw = {k: v for k, v in args.items() if k not in ("solver", "limits", "x0", "system", "method", "diagnose")}
    sweep = trim_sweep(model, steps, solver="newton", limits=False, diagnose=False, cold_retry=False,
                       continuation=3, **kw)
    if sweep[-1] is None:
        done = [k for k, r in enumerate(sweep) if r is not None]
        if done:
            last = sweep[done[-1]]
            power = float(last.system.main_rotor_power()(last.x, last.c))
            raise TrimError(f"continuation from level flight got {25 * done[-1]} % of the way (main-rotor "
                            f"power {power / 1e3:.0f} kW, collective {math.degrees(last.controls['theta_0']):.1f} deg "
                            "there), then no trim: the trim curve ends (a fold: thrust or power limit) or turns back",
                            status="continuation_failed", iterations=None, groups=sweep.errors[len(steps) - 1].groups,
                            condition=condition, x=sweep.errors[len(steps) - 1].x, solver="newton")
        return None
    return sweep[-1]


#: Keywords of :func:`trim` that make its :class:`TrimSpec` and its :class:`SolveOptions`.
_SPEC_KEYS = ("free", "fixed", "bounds", "objective", "limits")
_OPTION_KEYS = ("method", "solver", "tol", "max_iter", "hessian", "reuse_jacobian", "derivatives")


@interruptible()
def _solve_trim(model, condition: FlightCondition, *, harmonics: int = 2, x0=None, n_points: int | None = None,
                system: TrimSystem | None = None, design: Mapping[str, float] | None = None, check: bool = True,
                **spec_and_options) -> TrimResult:
    """One trim solve: :func:`trim` without the failure diagnosis (same parameters; the
    specification's and the options' by keyword, :data:`_SPEC_KEYS`, :data:`_OPTION_KEYS`).

    The three pieces in turn: the specification and options (:mod:`helisym.trim.spec`), the
    problem posed on the system of the model and harmonics (:class:`TrimProblem`), the solver
    (:func:`helisym.trim.solvers.solve`), then the checked result (:meth:`TrimProblem.accept`).
    """
    t_start = time.perf_counter()
    unknown = set(spec_and_options) - set(_SPEC_KEYS) - set(_OPTION_KEYS)
    if unknown:
        raise TypeError(f"trim: unexpected keywords {sorted(unknown)}")
    options = SolveOptions(**{k: v for k, v in spec_and_options.items() if k in _OPTION_KEYS})
    if not isinstance(condition, FlightCondition):
        raise TypeError(f"condition must be a FlightCondition, got {type(condition).__name__}")
    spec = TrimSpec(**{k: v for k, v in spec_and_options.items() if k in _SPEC_KEYS})
    method, tol = options.method, options.tol
    model = _model_for(model, condition)
    build_s = 0.0
    if system is None:
        system = TrimSystem(model, harmonics, n_points)
        build_s = system.build_s
    elif system.model is not model or system.harmonics != harmonics:
        raise ValueError("system was built for another model or number of harmonics")
    if method == "inner_outer" and not system.unsteady:
        raise ValueError("method='inner_outer' needs the unsteady aerodynamic model (aero='unsteady')")
    problem = TrimProblem(system, spec, condition, design=design, x0=x0)
    sol = solve(problem, options, x0)
    rec = sol.record
    stats = SolverStats(method=method, solver=rec.solver, status=rec.status, iterations=rec.iterations,
                        n_unknowns=sol.n_seen, n_residual=rec.n_residual, n_jacobian=rec.n_jacobian,
                        solve_s=rec.time_s, setup_s=rec.setup_s, build_s=build_s,
                        total_s=time.perf_counter() - t_start)
    return problem.accept(sol, tol=tol, stats=stats, check=check)


def trim_sweep(model, conditions: Sequence[FlightCondition], *, harmonics: int = 2, x0=None,
               continuation: int = 3, progress: bool = False, system: TrimSystem | None = None,
               cold_retry: bool = True, branch_tol: float = math.radians(6.0), **kwargs) -> SweepResult:
    """Trims over a sequence of conditions with warm starts and continuation; failures recorded.

    The trim equations are built once (:class:`TrimSystem`; the condition is a parameter vector)
    and each point starts from the last converged one (its unknowns and, for Newton, its last
    Jacobian). A point that fails from that start is retried, in order:

    1. ``'lateral'``: if its lateral equation differs from the previous point's (the seed paper's
       switch from zero sideslip to zero roll at 50 kn), first re-trim the previous airspeed with
       the new lateral equation, then step in airspeed from there;
    2. ``'bisect'``: continuation from the last converged point in every parameter that changes
       (:data:`CONTINUATION_FIELDS`: airspeed, turn rate, flight-path angle, altitude; any mix),
       halving the step up to ``continuation`` times (the intermediate trims are in
       ``intermediate``);
    3. ``'cold'``: from the momentum-theory initial guess (``cold_retry``), the last attempt
       with the failure diagnosis of :func:`trim` (``diagnose=True``: a trim inside the travel found
       by IPOPT, or the cause: control travel, spurious root, solver).

    Every trim passes the acceptance check of :func:`trim` (``check=True``: no spurious blade
    root), and a warm-started point must stay on the branch of its neighbour: a control, attitude
    or flow angle that jumps by more than ``branch_tol`` from the previous point counts as a failed
    attempt, so the step is halved (a jump that survives the halvings is accepted from the cold
    start only if the acceptance check passes). Weight and CG are not continued: a condition
    that overrides them rebuilds the model and its equations and starts from the guess, unless
    the model has them as parameters (``build_model(design=("weight", "cg_x", ...))``).

    A point that still fails is recorded (``errors``) and the sweep goes on from the last
    converged point.

    Parameters
    ----------
    model : HelicopterModel
    conditions : sequence of FlightCondition
        Ordered so that neighbours are close (e.g. increasing airspeed).
    harmonics : int
    x0 : TrimResult or array_like, optional
        Start of the first point.
    continuation : int
        Largest number of step halvings of the continuation (0: none).
    branch_tol : float
        Largest change [rad] of a control, attitude or flow angle accepted between neighbours.
    progress : bool
        Show a ``tqdm`` progress bar (airspeed and status of the last point).
    system : TrimSystem, optional
        Prebuilt equations of ``model`` (e.g. shared with other trims).
    cold_retry : bool
        Finally retry a failed point from the initial guess.
    **kwargs
        Passed to :func:`trim` (``solver``, ``method``, ``tol``, ...).

    Returns
    -------
    SweepResult
        List-like; ``None`` at failed points, their errors in ``errors``.
    """
    return sweep_with(trim, model, conditions, harmonics=harmonics, x0=x0, continuation=continuation,
                      progress=progress, system=system, cold_retry=cold_retry, branch_tol=branch_tol, **kwargs)
