"""Optimal control of maneuvers: direct collocation on the reduced model, IPOPT, exact Hessians (issue #17).

The problem, on the reduced model ``x_dot = f_r(x, u, d(t))`` (:mod:`helisym.maneuver.reduced`), the
blade pitch ``u`` a state driven by its rate ``w = u_dot`` so that the control-rate limits are
bounds::

    minimize    J(T, x, u, w)
    subject to  x_dot = f_r(x, u, d(t)),  u_dot = w,
                x(0), u(0) = the start's steady flight,
                x(T), u(T) = the end's steady flight (body velocity, rates, roll and pitch
                             attitude, blade pitch), or free; final values of named states,
                u_min <= u <= u_max (control travel),  |w| <= w_max (control rate),
                lower <= y(t) <= upper for named states, controls and outputs (path),
                height >= the obstacles' heights over their ground track,
                T fixed, or free within bounds.

Objectives: ``"time"`` (``T`` plus a small control-rate penalty that makes the optimum unique),
``"effort"`` (``int sum (w_j / w_max_j)^2 dt / T``), ``"tracking"`` (``int sum_i ((y_i - r_i(t)) /
s_i)^2 dt / T`` over named quantities ``y_i`` with references ``r_i``, plus the small rate
penalty: inverse simulation), or a named output's integral ``("integral", name)``.

Transcription: ``N`` intervals of equal length ``T / N``, Radau IIA collocation of degree 3 on each
(stiffly accurate, order 5 at the interval ends; Biegler, *Nonlinear Programming*, SIAM 2010,
Ch. 10), the rate ``w`` constant on each interval (``u`` piecewise linear), path constraints at
every collocation point and the start. CasADi's ``Opti`` with IPOPT and the exact Hessian of the
Lagrangian (the reduced model is an SX expression: its second derivatives cost little), states
and constraints scaled in the body's natural units. The start's steady flight held is the initial
guess unless one is given.

Every solution is checked: the transcription's error by integrating the reduced model (CVODES)
over each interval from the collocation state under the optimal controls
(:attr:`ManeuverResult.transcription_error`); the model's error by replaying the controls on a
finer model (:func:`replay`: the averaged model, or the full periodic model) with a documented
stabilizing feedback. :func:`~helisym.maneuver.replay.refine` carries a solution to the averaged
model: the averaged model's error along the optimum, with its first derivatives, is added as the
bias ``d`` (:class:`Bias`) and the problem solved again until the optimum is the averaged model's
(the correction of a coarse-model optimum on a finer model, as in Bottasso, Maisano and
Scorcelletti, "Trajectory optimization procedures for rotorcraft vehicles, their software
implementation, and applicability to models of increasing complexity", JAHS 55, 2010).
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from helisym.maneuver.reduced import REDUCED_OUTPUTS, REDUCED_STATES, ReducedModel
from helisym.model.interrupt import interruptible

__all__ = ["ManeuverProblem", "ManeuverResult", "ManeuverError", "Obstacle", "Bias", "solve", "limit_violations",
           "transcription_error", "RADAU_3",
           "CONTROL_NAMES", "DEFAULT_RATE_LIMIT"]

#: Radau IIA collocation points of degree 3 on (0, 1] (Hairer and Wanner, *Solving ODEs II*, Table 5.5).
RADAU_3 = (0.155051025721682190, 0.644948974278317810, 1.0)
#: Blade-pitch channel names, the reduced model's control order.
CONTROL_NAMES = ("theta_0", "theta_1s", "theta_1c", "theta_t")
#: Default control-rate limit per channel [rad/s]: 20 deg/s of blade pitch. The UH-60A's primary
#: servos move the swashplate at about this rate (a full-travel stick input in about one second);
#: give the aircraft's own limits where known.
DEFAULT_RATE_LIMIT = math.radians(20.0)
#: Weight of the control-rate penalty added to the time and tracking objectives (per unit of the
#: rate limit, relative to the objective's unit).
RATE_PENALTY = 1e-2



class ManeuverError(RuntimeError):
    """A maneuver that was not solved: IPOPT's status and the constraints violated or active at
    the last iterate (:attr:`violated`, name -> amount in the constraint's scaled unit)."""

    def __init__(self, message: str, *, status: str, violated: Mapping[str, float]):
        super().__init__(message)
        self.status = status
        self.violated = dict(violated)


@dataclass(frozen=True)
class Obstacle:
    """A height the flight must clear over a stretch of ground track: ``height >= top`` while
    ``x_start <= x_n <= x_end`` (north, from the start) [m]. The stretch's edges are smoothed over
    ``edge`` [m] (a product of logistic steps) so that the constraint is differentiable."""

    x_start: float
    x_end: float
    top: float
    edge: float = 2.0

    def __post_init__(self):
        if not (self.x_end > self.x_start and self.top > 0 and self.edge > 0):
            raise ValueError(f"Obstacle: got x_start={self.x_start}, x_end={self.x_end}, top={self.top}, "
                             f"edge={self.edge}; expected x_end > x_start, top > 0, edge > 0 [m]")

    def profile(self, x_n):
        """The smoothed height of the obstacle at ``x_n`` [m] (numbers or CasADi)."""
        lib = ca if isinstance(x_n, (ca.SX, ca.MX)) else np
        k = 2.0 / self.edge                    # logistic steps as tanh: no overflow far from the edges
        up = 0.5 * (1.0 + lib.tanh(k * (x_n - self.x_start)))
        down = 0.5 * (1.0 - lib.tanh(k * (x_n - self.x_end)))
        return self.top * up * down


@dataclass(frozen=True)
class ManeuverProblem:
    """An optimal-control problem on the reduced model (module docstring).

    Parameters
    ----------
    model : ReducedModel
    start : float or (x, u)
        The steady flight at ``t = 0``: an airspeed [m/s] inside the model's grid (level, zero
        sideslip, :meth:`ReducedModel.trim_state`), or a state (12) and blade pitch (4).
    end : float or (x, u) or None
        The steady flight at ``t = T``: its body velocity, rates, roll and pitch attitude and
        blade pitch are imposed (heading and position free unless in ``final``); ``None``: free.
    duration : float or (float, float)
        ``T`` [s], or its bounds for a free final time.
    objective : str or tuple
        ``"time"``, ``"effort"``, ``"tracking"`` or ``("integral", output name)``.
    n_intervals : int
        Collocation intervals ``N``.
    rate_limit : float or sequence of 4 floats
        ``|u_dot|`` bound per channel [rad/s].
    travel : (sequence, sequence), optional
        Blade-pitch travel ``(lower, upper)`` [rad]; default the aircraft's
        (``Controls.pitch_min`` / ``pitch_max``).
    path : mapping
        ``{name: (lower, upper)}`` along the path (``None`` for no bound on one side), ``name`` a
        state (:data:`REDUCED_STATES`), a control (:data:`CONTROL_NAMES`) or an output
        (:data:`REDUCED_OUTPUTS`), SI units.
    final : mapping
        ``{state name: value}`` at ``t = T`` [SI].
    obstacles : sequence of Obstacle
    reference : mapping
        For ``"tracking"``: ``{name: (r, scale)}``, ``r`` a callable of ``t`` [s] returning the
        reference [SI] (numbers; ``T`` is fixed) or its values at the points (``N d + 1``), and
        ``scale`` the error that counts as one.
    bias : Bias, array or callable, optional
        The correction ``d`` of the reduced model's stitched rows (:attr:`ReducedModel.n_bias`):
        a :class:`Bias` (first order, set by :func:`helisym.maneuver.replay.refine`), its values
        per point ``(N d + 1, n_bias)``, or ``t -> d`` (a fixed duration).
    initial_guess : ManeuverResult, optional
        A solution to start from (interpolated onto this grid); default the start held.
    via : sequence of mappings
        Conditions ``{name: (lower, upper)}`` at intermediate instants: the maneuver is split into
        ``len(via) + 1`` phases of ``n_intervals / (len(via) + 1)`` intervals each, each phase with
        its own (free, if the duration is) length, and ``via[i]`` holds at the end of phase ``i``
        (e.g. ``[{"ground_speed": (50 kn, None)}]``: reach 50 kn somewhere on the way).
    phase_durations : sequence of float, optional
        Fixed lengths of the phases [s] (``duration`` is then their sum); default free (or, with
        one phase and a fixed ``duration``, that).
    """

    model: ReducedModel
    start: Any
    end: Any = None
    duration: Any = 10.0
    objective: Any = "effort"
    n_intervals: int = 40
    rate_limit: Any = DEFAULT_RATE_LIMIT
    travel: Any = None
    path: Mapping[str, tuple] = field(default_factory=dict)
    final: Mapping[str, float] = field(default_factory=dict)
    obstacles: Sequence[Obstacle] = ()
    reference: Mapping[str, tuple] = field(default_factory=dict)
    bias: Callable | None = None
    initial_guess: Any = None
    via: Sequence[Mapping[str, tuple]] = ()
    phase_durations: Sequence[float] | None = None

    def __post_init__(self):
        obj = self.objective
        ok = obj in ("time", "effort", "tracking") or (isinstance(obj, tuple) and len(obj) == 2 and obj[0] == "integral"
                                                        and obj[1] in REDUCED_OUTPUTS)
        if not ok:
            raise ValueError(f"objective: got {obj!r}; expected 'time', 'effort', 'tracking' or ('integral', name) "
                             f"with name one of {REDUCED_OUTPUTS}")
        if not (isinstance(self.n_intervals, int) and self.n_intervals >= 2):
            raise ValueError(f"n_intervals: got {self.n_intervals!r}; expected an integer >= 2")
        known = set(REDUCED_STATES.names) | set(CONTROL_NAMES) | set(REDUCED_OUTPUTS)
        if self.n_intervals % (len(self.via) + 1):
            raise ValueError(f"n_intervals: got {self.n_intervals}; expected a multiple of the {len(self.via) + 1} phases")
        bad = [k for v in self.via for k in v if k not in known]
        bad += [k for k in self.path if k not in known] + [k for k in self.final if k not in REDUCED_STATES.names]
        bad += [k for k in self.reference if k not in known]
        if bad:
            raise ValueError(f"path/final/reference: {bad} are not names of the reduced model; states "
                             f"{REDUCED_STATES.names}, controls {CONTROL_NAMES}, outputs {REDUCED_OUTPUTS}")
        for k, b in self.path.items():
            if not (isinstance(b, (tuple, list)) and len(b) == 2):
                raise ValueError(f"path[{k!r}]: got {b!r}; expected (lower, upper) with None for no bound")
            lo, hi = b
            if lo is not None and hi is not None and not lo <= hi:
                raise ValueError(f"path[{k!r}]: lower {lo} > upper {hi}")
        lo, hi = self.time_bounds
        if not (0.0 < lo <= hi and math.isfinite(hi)):
            raise ValueError(f"duration: got {self.duration!r}; expected T > 0 or (T_min, T_max) with 0 < T_min <= T_max [s]")
        if obj == "time" and lo == hi:
            raise ValueError("objective 'time' needs a free final time: duration=(T_min, T_max)")
        if self.phase_durations is not None:
            pd = np.asarray(self.phase_durations, float)
            if pd.shape != (len(self.via) + 1,) or np.any(pd <= 0) or abs(pd.sum() - lo) > 1e-9 * lo or lo != hi:
                raise ValueError(f"phase_durations: got {self.phase_durations!r}; expected {len(self.via) + 1} positive "
                                 f"lengths [s] summing to the fixed duration")
        elif self.via and lo == hi:
            raise ValueError("via: intermediate conditions need a free duration or fixed phase_durations")
        if obj == "tracking" and (lo != hi or not self.reference):
            raise ValueError("objective 'tracking' needs a fixed duration and a reference {name: (r(t), scale)}")
        w = np.broadcast_to(np.asarray(self.rate_limit, float), (4,))
        if np.any(~np.isfinite(w)) or np.any(w <= 0):
            raise ValueError(f"rate_limit: got {self.rate_limit!r}; expected positive rates [rad/s]")

    @property
    def time_bounds(self) -> tuple[float, float]:
        """``(T_min, T_max)`` [s]."""
        d = self.duration
        return (float(d[0]), float(d[1])) if isinstance(d, (tuple, list)) else (float(d), float(d))

    def flight(self, which: str):
        """The start's or end's ``(x, u)`` (``None`` for a free end)."""
        v = self.start if which == "start" else self.end
        if v is None:
            return None
        if isinstance(v, (int, float)):
            return self.model.trim_state(float(v))
        x, u = v
        return np.asarray(x, float), np.asarray(u, float)


@dataclass(frozen=True)
class ManeuverResult:
    """A solved :class:`ManeuverProblem`.

    Attributes
    ----------
    t : numpy.ndarray
        Times of the interval ends and collocation points, from 0 (``N d + 1``) [s].
    x : numpy.ndarray
        Reduced-model states at ``t`` (``N d + 1``, 12) [SI].
    u : numpy.ndarray
        Blade pitch at ``t`` (``N d + 1``, 4) [rad] (linear on each interval).
    w : numpy.ndarray
        Blade-pitch rates on each interval (``N``, 4) [rad/s].
    duration, objective : float
    iterations : int
    solve_s : float
        Wall time of IPOPT [s].
    transcription_error : dict
        The largest deviation, over the intervals, of the reduced model integrated by CVODES across
        one interval from the collocation states (velocity [m/s], rates [rad/s], attitude [rad],
        position [m]).
    active : dict
        Path constraints, obstacles, blade-pitch travel and rate limits active (within 1e-4 of
        their scale) somewhere, with the fraction of the points (intervals, for the rates) where
        they are.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    w: np.ndarray
    duration: float
    objective: float
    iterations: int
    solve_s: float
    transcription_error: dict
    active: dict
    problem: ManeuverProblem = field(repr=False)
    d: np.ndarray | None = field(default=None, repr=False)

    def state(self, name: str) -> np.ndarray:
        """A state along the maneuver [SI]."""
        return self.x[:, REDUCED_STATES.index(name)]

    @functools.cached_property
    def outputs(self) -> np.ndarray:
        """Every reduced-model output (:data:`REDUCED_OUTPUTS`) at the points, ``(6, len(t))``
        [SI] (evaluated once)."""
        fn = self.problem.model.outputs.map(len(self.t))
        d = np.zeros((len(self.t), self.problem.model.n_bias)) if self.d is None else self.d
        return np.asarray(fn(self.x.T, self.u.T, d.T), float)

    def output(self, name: str) -> np.ndarray:
        """A reduced-model output (:data:`REDUCED_OUTPUTS`) along the maneuver [SI]."""
        return self.outputs[REDUCED_OUTPUTS.index(name)]

    def control(self, t) -> np.ndarray:
        """The optimal blade pitch at times ``t`` [rad] (piecewise linear), ``(len(t), 4)``."""
        t = np.atleast_1d(np.asarray(t, float))
        return np.column_stack([np.interp(t, self.t, self.u[:, j]) for j in range(4)])

    def interval_ends(self) -> np.ndarray:
        """Indices into :attr:`t` of the interval boundaries (``N + 1``)."""
        d = len(RADAU_3)
        return np.arange(0, len(self.t), d)


@dataclass(frozen=True)
class Bias:
    """A first-order correction of the reduced model's stitched rows (the rotor-and-airframe
    acceleration, the kept rotor states' rates, the shaft power) at each point ``i`` of the grid:
    ``d_i(x, u) = d0_i + Dx_i (x - x_i) + Du_i (u - u_i)``, the finer model's rows less the reduced
    model's and their Jacobians' difference at the points of an optimum
    (:func:`helisym.maneuver.replay.refine`).

    Attributes
    ----------
    d0 : (n_pts, n_d)
        ``n_d`` the reduced model's :attr:`~helisym.maneuver.reduced.ReducedModel.n_bias`.
    x, u : (n_pts, n_x), (n_pts, 4)
        The states and controls where the correction was taken.
    dx, du : (n_pts, n_d, n_x), (n_pts, n_d, 4)
    proximal : float
        The weight of a proximal term added to the objective, ``proximal`` times the mean over
        the points of ``|(x - x_i) / s_x|^2 + |(u - u_i) / s_u|^2`` (the states' and blade pitch's
        scales; the states the rows depend on, not the position and heading): it keeps the solve
        near the points where the first-order correction holds (a trust region) and vanishes at a
        fixed point of :func:`~helisym.maneuver.replay.refine`; default 0.
    """

    d0: np.ndarray
    x: np.ndarray
    u: np.ndarray
    dx: np.ndarray
    du: np.ndarray
    proximal: float = 0.0

    def expression(self, X, U, n_pts: int):
        """The correction at the decision variables ``X`` (n_x, n_pts), ``U`` (4, n_pts)."""
        if self.d0.shape[0] != n_pts:
            raise ValueError(f"bias: got {self.d0.shape[0]} points; the problem has {n_pts}")
        n_x, n_d = self.x.shape[1], self.d0.shape[1]
        xs, us = ca.SX.sym("x", n_x), ca.SX.sym("u", 4)
        d0, xr, ur = ca.SX.sym("d0", n_d), ca.SX.sym("xr", n_x), ca.SX.sym("ur", 4)
        jx, ju = ca.SX.sym("jx", n_d * n_x), ca.SX.sym("ju", n_d * 4)
        out = d0 + ca.mtimes(ca.reshape(jx, n_d, n_x), xs - xr) + ca.mtimes(ca.reshape(ju, n_d, 4), us - ur)
        g = ca.Function("bias", [xs, us, d0, xr, ur, jx, ju], [out]).map(n_pts)
        flat = lambda a: ca.DM(a.reshape(n_pts, -1, order="C").T) if a.ndim == 2 else ca.DM(  # noqa: E731
            np.transpose(a, (0, 2, 1)).reshape(n_pts, -1).T)
        return g(X, U, ca.DM(self.d0.T), ca.DM(self.x.T), ca.DM(self.u.T), flat(self.dx), flat(self.du))


def _collocation_derivatives(tau):
    """``C`` (d+1, d): the derivative at ``tau_k`` of the Lagrange basis on ``[0, tau_1..tau_d]``."""
    pts = np.concatenate([[0.0], tau])
    d = len(tau)
    C = np.zeros((d + 1, d))
    for j in range(d + 1):
        coeff = np.array([1.0])
        for r in range(d + 1):
            if r != j:
                coeff = np.convolve(coeff, [1.0, -pts[r]]) / (pts[j] - pts[r])
        der = np.polyder(coeff)
        C[j] = np.polyval(der, tau)
    return C


#: Scales of the decision variables and defects, in the body's natural units: velocity 10 m/s,
#: rates 0.2 rad/s, attitude 0.2 rad, position 50 m; blade pitch 0.05 rad.
_STATE_SCALE = np.array([10.0, 10.0, 10.0, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 50.0, 50.0, 50.0])
_CONTROL_SCALE = 0.05


def _proximal_rows(rm: ReducedModel) -> list[int]:
    """The states of the proximal term (:attr:`Bias.proximal`): all but the position and the
    heading, on which the stitched rows of neither model depend (their correction holds at any
    position and heading, so a trust region there would hold the solve back for nothing)."""
    free = {REDUCED_STATES.index(n) for n in ("psi", "x_n", "y_e", "z_d")}
    return [i for i in range(rm.n_states) if i not in free]


def _state_scales(rm: ReducedModel) -> np.ndarray:
    """Scales of the states: :data:`_STATE_SCALE` for the body; for the rotor states kept,
    :func:`rotor_state_scales`."""
    if rm.n_states == 12:
        return _STATE_SCALE.copy()
    return np.concatenate([_STATE_SCALE, rotor_state_scales(rm, rm.info["kept_index"])])


def rotor_state_scales(rm: ReducedModel, index) -> np.ndarray:
    """Scales of the averaged model's states ``index`` (rotor, inflow, tail, airfoil): the largest
    magnitude of their block over the grid's steady flights, the blade-mode rates ``rotor_q_dot``
    the rotor speed times their modes' (they vanish in steady flight); at least 1e-3."""
    src = rm.source.source
    lay = src.states
    ys = np.abs(np.asarray([e.x[:lay.size] for e in rm.equilibria]))
    omega = float(src.aircraft.main_rotor.rotor_speed)
    block = {b.name: float(np.max(ys[:, lay.slice(b.name)])) for b in lay.blocks}
    if "rotor_q" in block:
        block["rotor_q_dot"] = max(block.get("rotor_q_dot", 0.0), omega * block["rotor_q"])
    return np.array([max(block[_block_of(lay, i)], 1e-3) for i in index])


def _block_of(lay, i):
    o = 0
    for b in lay.blocks:
        if o <= i < o + b.size:
            return b.name
        o += b.size
    raise IndexError(i)


class _Transcription:
    """The collocation NLP of a :class:`ManeuverProblem` in CasADi's ``Opti`` (built by parts:
    variables and times, collocation equations, boundary conditions, limits, objective)."""

    OUT_SCALE = {"power": 1e5, "load_factor": 0.1, "airspeed": 10.0, "height": 10.0, "ground_speed": 10.0,
                 "flight_path_angle": 0.1}

    def __init__(self, problem: ManeuverProblem):
        self.pb = pb = problem
        rm, N = pb.model, pb.n_intervals
        self.tau = tau = np.asarray(RADAU_3)
        self.d = d = tau.size
        ctl = rm.source.source.aircraft.controls
        lo_hi = (ctl.pitch_min, ctl.pitch_max) if pb.travel is None else pb.travel
        self.u_lo, self.u_hi = (np.asarray(v, float) for v in lo_hi)
        self.w_max = np.broadcast_to(np.asarray(pb.rate_limit, float), (4,)).copy()
        self.t_lo, self.t_hi = pb.time_bounds
        self.sx, self.su = _state_scales(rm), _CONTROL_SCALE
        self.n_pts = n_pts = N * d + 1                 # the start and every collocation point
        self.opti = opti = ca.Opti()
        self.Xs = opti.variable(rm.n_states, n_pts)     # scaled states at t_0 and the collocation points
        self.Us = opti.variable(4, n_pts)               # scaled blade pitch there
        self.W = opti.variable(4, N)                    # rates per unit of the limit
        self.free_T = self.t_lo < self.t_hi
        self.n_ph = len(pb.via) + 1
        self.n_per = N // self.n_ph
        if self.free_T:
            self.Tp = opti.variable(self.n_ph)          # the phases' lengths
            self.T = ca.sum1(self.Tp)
            opti.subject_to(self.Tp >= 0.02 * self.t_lo)
            self.h_of = [self.Tp[k // self.n_per] / self.n_per for k in range(N)]
        else:
            self.Tp, self.T = None, self.t_lo
            pd = [self.t_lo] if pb.phase_durations is None else [float(v) for v in pb.phase_durations]
            self.h_of = [pd[k // self.n_per] / self.n_per for k in range(N)]
        self.X = self.Xs * ca.repmat(ca.DM(self.sx), 1, n_pts)
        self.U = self.Us * self.su
        self.Wr = self.W * ca.repmat(ca.DM(self.w_max), 1, N)
        # the points' times as fractions of T (one phase, or phases of fixed lengths)
        self.frac = np.concatenate([[0.0], (np.arange(N)[:, None] + tau[None, :]).ravel() / N])
        if not self.free_T:
            hn = np.asarray(self.h_of, float)
            self.frac = np.concatenate([[0.0], (np.concatenate([[0.0], np.cumsum(hn)[:-1]])[:, None]
                                                + tau[None, :] * hn[:, None]).ravel()]) / self.t_lo
        self.D = self._bias()
        names = list(pb.path) + [n for v in pb.via for n in v] + list(pb.reference)
        need_out = any(k in REDUCED_OUTPUTS for k in names) or isinstance(pb.objective, tuple)
        self.Y = rm.outputs.map(n_pts)(self.X, self.U, self.D) if need_out else None
        self.path_rows: dict = {}

    def _bias(self):
        pb, n_pts = self.pb, self.n_pts
        n_d = pb.model.n_bias
        if pb.bias is None:
            return ca.DM.zeros(n_d, n_pts)
        if callable(pb.bias):
            if self.free_T:
                raise ValueError("bias: a bias in time needs a fixed duration; give it per point, (N d + 1, n_bias)")
            return ca.DM(np.column_stack([np.asarray(pb.bias(fr * self.t_lo), float).ravel() for fr in self.frac]))
        if isinstance(pb.bias, Bias):
            return pb.bias.expression(self.X, self.U, n_pts)
        bias = np.asarray(pb.bias, float)
        if bias.shape != (n_pts, n_d):
            raise ValueError(f"bias: got shape {bias.shape}; expected ({n_pts}, {n_d}), one row per point")
        return ca.DM(bias.T)

    def quantity(self, name):
        """A named state, control or output along the points, and its scale."""
        if name in REDUCED_STATES.names:
            i = REDUCED_STATES.index(name)
            return self.X[i, :], self.sx[i]
        if name in CONTROL_NAMES:
            return self.U[CONTROL_NAMES.index(name), :], self.su
        return self.Y[REDUCED_OUTPUTS.index(name), :], self.OUT_SCALE[name]

    def _bound(self, q, lo, hi, s, key=None):
        if lo is not None:
            self.opti.subject_to(q / s >= float(lo) / s)
            if key:
                self.path_rows[(key, "lower")] = (q, float(lo), s)
        if hi is not None:
            self.opti.subject_to(q / s <= float(hi) / s)
            if key:
                self.path_rows[(key, "upper")] = (q, float(hi), s)

    def collocation(self):
        """The collocation equations, the linear blade pitch on each interval, the via conditions."""
        pb, d, opti = self.pb, self.d, self.opti
        C, S = ca.DM(_collocation_derivatives(self.tau)), ca.DM(self.sx)
        F = pb.model.f.map(pb.n_intervals * d)(self.X[:, 1:], self.U[:, 1:], self.D[:, 1:])
        for k in range(pb.n_intervals):
            cols = slice(k * d, k * d + d + 1)          # the interval's start and its d points
            h = self.h_of[k]
            dx = ca.mtimes(self.Xs[:, cols], C)         # d/dtau of the scaled states at the points
            opti.subject_to(ca.vec(dx - h * F[:, k * d:(k + 1) * d] / ca.repmat(S, 1, d)) == 0)
            us = self.Us[:, cols]                       # u(tau_j) = u_k + tau_j h w_k
            opti.subject_to(ca.vec(us[:, 1:] - ca.repmat(us[:, 0], 1, d)
                                   - h * ca.mtimes(self.Wr[:, k], ca.DM(self.tau).T) / self.su) == 0)
            phase = (k + 1) // self.n_per
            if (k + 1) % self.n_per == 0 and phase < self.n_ph:          # the end of a phase
                for name, (lo, hi) in pb.via[phase - 1].items():
                    q, s_q = self.quantity(name)
                    self._bound(q[(k + 1) * d], lo, hi, s_q)

    def boundaries_and_limits(self):
        """The start and end flights, final values, travel and rate bounds, path limits, obstacles."""
        pb, opti, sx, su = self.pb, self.opti, self.sx, self.su
        x0, u0 = pb.flight("start")
        opti.subject_to(self.Xs[:, 0] == ca.DM(x0 / sx))
        opti.subject_to(self.Us[:, 0] == ca.DM(u0 / su))
        end = pb.flight("end")
        if end is not None:
            keep = [0, 1, 2, 3, 4, 5, 6, 7]            # body velocity, rates, roll and pitch
            opti.subject_to(self.Xs[keep, -1] == ca.DM(end[0][keep] / sx[keep]))
            opti.subject_to(self.Us[:, -1] == ca.DM(end[1] / su))
        for name, v in pb.final.items():
            i = REDUCED_STATES.index(name)
            opti.subject_to(self.Xs[i, -1] == float(v) / sx[i])
        for j in range(4):
            opti.subject_to(opti.bounded(self.u_lo[j] / su, self.Us[j, :], self.u_hi[j] / su))
        opti.subject_to(opti.bounded(-1.0, ca.vec(self.W), 1.0))
        for name, (lo, hi) in pb.path.items():
            q, s = self.quantity(name)
            self._bound(q, lo, hi, s, key=name)
        for i_ob, ob in enumerate(pb.obstacles):
            self._bound(-self.X[11, :] - ob.profile(self.X[9, :]), 0.0, None, 10.0, key=f"obstacle {i_ob}")
        return x0, u0

    def integral(self, row):
        """``int_0^T row dt / T`` by the Radau weights at the collocation points."""
        d, N = self.d, self.pb.n_intervals
        wq = np.linalg.solve(np.vander(self.tau, d, increasing=True).T, 1.0 / np.arange(1, d + 1))
        per = ca.mtimes(ca.DM(wq).T, ca.reshape(row[1:], d, N))   # (1, N): each interval's mean
        return ca.sum2(per * ca.horzcat(*self.h_of)) / self.T

    def objective(self):
        """The objective (module docstring) with its time bounds."""
        pb, opti, T = self.pb, self.opti, self.T
        effort = ca.sum2(ca.sum1(self.W ** 2) * ca.horzcat(*self.h_of)) / T   # mean |w / w_max|^2
        # the body rates' mean square per 0.2 rad/s: with the control rates, the regularization of
        # the time and tracking objectives (the lateral axes are otherwise free in a longitudinal task)
        ride = self.integral(ca.sum1(self.X[3:6, :] ** 2) / 0.04)
        J = self._objective(effort, ride)
        if isinstance(pb.bias, Bias) and pb.bias.proximal > 0.0:
            rows = _proximal_rows(pb.model)
            sx = ca.DM(_state_scales(pb.model)[rows])
            dev = ca.sum1(((self.X[rows, :] - ca.DM(pb.bias.x[:, rows].T)) / ca.repmat(sx, 1, self.n_pts)) ** 2)
            dev = dev + ca.sum1(((self.U - ca.DM(pb.bias.u.T)) / _CONTROL_SCALE) ** 2)
            J = J + pb.bias.proximal * ca.sum2(dev) / self.n_pts
        if self.free_T:
            opti.subject_to(opti.bounded(self.t_lo, T, self.t_hi))
        return J

    def _objective(self, effort, ride):
        """The problem's own objective (time, effort, tracking or an integral), regularized."""
        pb, T = self.pb, self.T
        obj = pb.objective
        if obj == "time":
            return T + RATE_PENALTY * self.t_hi * (effort + ride)
        if obj == "effort":
            return effort
        if obj == "tracking":
            J = RATE_PENALTY * effort
            for name, (ref, scale) in pb.reference.items():
                q, _ = self.quantity(name)
                if callable(ref):
                    rv = np.asarray([float(ref(t)) for t in self.frac * self.t_lo])
                else:
                    rv = np.asarray(ref, float).ravel()
                    if rv.size != self.n_pts:
                        raise ValueError(f"reference[{name!r}]: got {rv.size} values; expected a callable of t or one "
                                         f"value per point ({self.n_pts})")
                J = J + self.integral(((q - ca.DM(rv).T) / float(scale)) ** 2)
            return J
        q, s = self.quantity(obj[1])
        return self.integral(q / s) * (T / self.t_hi) + RATE_PENALTY * effort

    def active(self, sol, us, ws) -> dict:
        """The limits active at the optimum (within 1e-4 of their scale), with the fraction of the
        points (intervals, for the rates) where they are."""
        out = {}
        rows = [(f"{n} {side}", np.asarray(sol.value(q), float).ravel(), b, s)
                for (n, side), (q, b, s) in self.path_rows.items()]
        for j, name in enumerate(CONTROL_NAMES):
            rows += [(f"{name} travel lower", us[:, j], self.u_lo[j], self.su),
                     (f"{name} travel upper", us[:, j], self.u_hi[j], self.su),
                     (f"{name} rate lower", ws[:, j], -self.w_max[j], self.w_max[j]),
                     (f"{name} rate upper", ws[:, j], self.w_max[j], self.w_max[j])]
        for key, v, bound, s in rows:
            near = np.abs(v - bound) <= 1e-4 * s
            if np.any(near):
                out[key] = float(np.mean(near))
        return out


@interruptible()
def solve(problem: ManeuverProblem, *, max_iter: int = 1000, tol: float = 1e-8, print_level: int = 0,
          progress: bool = False) -> ManeuverResult:
    """Solve a :class:`ManeuverProblem` by Radau collocation and IPOPT (module docstring).

    Parameters
    ----------
    problem : ManeuverProblem
    max_iter, tol : IPOPT's iteration limit and tolerance.
    print_level : int
        IPOPT's print level (0 silent, 5 its iteration table).
    progress : bool
        A line per iteration (objective, infeasibility) on standard error.

    Raises
    ------
    ManeuverError
        IPOPT did not reach a (locally) optimal point: its status and the constraints violated or
        active at the last iterate; or its point breaks a limit by more than 1e-5 of the limit's
        scale (:func:`limit_violations`).
    """
    tr = _Transcription(problem)
    tr.collocation()
    x0, u0 = tr.boundaries_and_limits()
    J = tr.objective()
    opti = tr.opti
    opti.minimize(J)
    _initial_guess(tr, x0, u0)
    if progress:
        import sys

        def callback(i):
            st = opti.debug.stats()
            inf = st["iterations"]["inf_pr"][-1] if st.get("iterations") else float("nan")
            print(f"  iteration {i:4d}  objective {float(opti.debug.value(J)):.6g}  infeasibility {inf:.2e}",
                  file=sys.stderr)

        opti.callback(callback)
    opti.solver("ipopt", {"expand": True, "print_time": False},
                {"max_iter": max_iter, "tol": tol, "print_level": print_level, "sb": "yes",
                 "mu_strategy": "adaptive", "nlp_scaling_method": "gradient-based"})
    t0 = time.perf_counter()
    try:
        sol = opti.solve()
    except RuntimeError as exc:
        raise _failure(opti, problem, exc, tr.path_rows) from None
    solve_s = time.perf_counter() - t0
    h_num = np.array([float(sol.value(hk)) if tr.free_T else hk for hk in tr.h_of])
    t = np.concatenate([[0.0], (np.concatenate([[0.0], np.cumsum(h_num)[:-1]])[:, None]
                                + tr.tau[None, :] * h_num[:, None]).ravel()])
    n_pts, N = tr.n_pts, problem.n_intervals
    xs = np.asarray(sol.value(tr.X), float).reshape(problem.model.n_states, n_pts).T
    us = np.asarray(sol.value(tr.U), float).reshape(4, n_pts).T
    ws = np.asarray(sol.value(tr.Wr), float).reshape(4, N).T
    status = str(sol.stats().get("return_status"))
    res = ManeuverResult(t=t, x=xs, u=us, w=ws, duration=float(sol.value(tr.T)) if tr.free_T else tr.t_lo,
                         objective=float(sol.value(J)), iterations=int(sol.stats().get("iter_count", -1)),
                         solve_s=solve_s, transcription_error={}, active=tr.active(sol, us, ws), problem=problem,
                         d=np.asarray(sol.value(tr.D), float).reshape(problem.model.n_bias, n_pts).T.copy())
    broken = limit_violations(res, rtol=1e-5)
    if broken:                                         # never a trajectory that breaks its limits
        worst = "; ".join(f"{k} by {v:.3g}" for k, v in broken.items())
        raise ManeuverError(f"maneuver not solved: IPOPT {status} but the optimum breaks its limits: {worst}",
                            status=status, violated=broken)
    return replace(res, transcription_error=transcription_error(res))


def _initial_guess(tr: _Transcription, x0, u0):
    """The start held (positions advanced at its velocity), or a previous solution interpolated."""
    opti, problem, frac, sx, su, w_max = tr.opti, tr.pb, tr.frac, tr.sx, tr.su, tr.w_max
    Xs, Us, W, T = tr.Xs, tr.Us, tr.W, tr.Tp
    t_lo, t_hi = problem.time_bounds
    g = problem.initial_guess
    if g is not None and len(g.t) == len(frac):                      # the same grid
        T_g = float(np.clip(g.duration, t_lo, t_hi))
        xg, ug, wg = g.x, g.u, g.w
    elif g is not None:
        T_g = float(np.clip(g.duration, t_lo, t_hi))
        tt = frac * g.duration
        xg = np.column_stack([np.interp(tt, g.t, g.x[:, i]) for i in range(g.x.shape[1])])
        ug = g.control(tt)
        n = problem.n_intervals
        tw = (np.arange(n) + 0.5) / n * g.duration
        k = np.clip(np.searchsorted(g.t[g.interval_ends()], tw) - 1, 0, len(g.w) - 1)
        wg = g.w[k]
    else:
        T_g = 0.5 * (t_lo + t_hi)
        tt = frac * T_g
        xg = np.repeat(x0[None, :], len(frac), axis=0)
        from helisym.model.rigid_body import body_to_earth

        v_e = np.asarray(body_to_earth(x0[6], x0[7], x0[8]), float) @ x0[0:3]
        xg[:, 9:12] = x0[9:12] + np.outer(tt, v_e)
        ug = np.repeat(u0[None, :], len(frac), axis=0)
        wg = np.zeros((problem.n_intervals, 4))
    opti.set_initial(Xs, (xg / sx).T)
    opti.set_initial(Us, (ug / su).T)
    opti.set_initial(W, (wg / w_max).T)
    if T is not None:
        n_ph = len(problem.via) + 1
        if g is not None and g.problem.n_intervals == problem.n_intervals and len(g.problem.via) == len(problem.via):
            ends = g.t[g.interval_ends()]
            per = problem.n_intervals // n_ph
            opti.set_initial(T, np.diff(ends[::per]))
        else:
            opti.set_initial(T, np.full(n_ph, T_g / n_ph))


def _failure(opti, problem, exc, path_rows) -> ManeuverError:
    """The error of a failed solve: IPOPT's status and the named constraints violated or active."""
    try:
        status = str(opti.debug.stats().get("return_status", "unknown"))
    except Exception:  # noqa: BLE001 -- the stats may be unavailable after a failed solve
        status = "unknown"
    violated: dict = {}
    for (name, side), (q, bound, s) in path_rows.items():
        try:
            v = np.asarray(opti.debug.value(q), float).ravel()
        except Exception:  # noqa: BLE001
            continue
        amount = (bound - v if side == "lower" else v - bound) / s
        if np.max(amount) > -1e-4:
            violated[f"{name} {side} ({bound:g})"] = float(max(np.max(amount), 0.0))
    try:
        g = np.asarray(opti.debug.value(opti.g), float).ravel()
        lo = np.asarray(opti.debug.value(opti.lbg), float).ravel()
        hi = np.asarray(opti.debug.value(opti.ubg), float).ravel()
        viol = np.maximum(lo - g, g - hi)
        worst = float(np.max(viol)) if viol.size else 0.0
    except Exception:  # noqa: BLE001
        worst = math.nan
    lines = "; ".join(f"{k} by {v:.3g}" for k, v in sorted(violated.items(), key=lambda kv: -kv[1])[:6]) or "none"
    return ManeuverError(f"maneuver not solved: IPOPT {status}; largest constraint violation {worst:.3g} (scaled); "
                         f"path constraints violated or active at the last iterate: {lines}",
                         status=status, violated=violated)


def limit_violations(res: ManeuverResult, *, rtol: float = 1e-6) -> dict:
    """The limits of ``res``'s problem that its optimum breaks at some point, by more than ``rtol``
    of their scale: path bounds, obstacles, blade-pitch travel and rate (name -> amount in SI);
    empty when every limit holds."""
    pb, rm = res.problem, res.problem.model
    out: dict = {}
    scale = {"power": 1e5}

    def check(name, v, lo, hi, s):
        if lo is not None and np.min(v) < lo - rtol * s:
            out[f"{name} lower"] = float(lo - np.min(v))
        if hi is not None and np.max(v) > hi + rtol * s:
            out[f"{name} upper"] = float(np.max(v) - hi)

    for name, (lo, hi) in pb.path.items():
        if name in REDUCED_OUTPUTS:
            v = res.output(name)
        elif name in CONTROL_NAMES:
            v = res.u[:, CONTROL_NAMES.index(name)]
        else:
            v = res.state(name)
        check(name, v, lo, hi, scale.get(name, 1.0))
    for i, ob in enumerate(pb.obstacles):
        check(f"obstacle {i}", res.output("height") - ob.profile(res.state("x_n")), 0.0, None, 1.0)
    ctl = rm.source.source.aircraft.controls
    lo, hi = (ctl.pitch_min, ctl.pitch_max) if pb.travel is None else pb.travel
    w_max = np.broadcast_to(np.asarray(pb.rate_limit, float), (4,))
    for j, name in enumerate(CONTROL_NAMES):
        check(f"{name} travel", res.u[:, j], float(lo[j]), float(hi[j]), 0.01)
        check(f"{name} rate", res.w[:, j], -float(w_max[j]), float(w_max[j]), float(w_max[j]))
    return out


def transcription_error(res: ManeuverResult) -> dict:
    """The largest deviation of the reduced model integrated by CVODES across each interval, from
    the collocation state at its start under the optimal (linear) blade pitch, from the collocation
    state at its end: velocity [m/s], rates [rad/s], attitude [rad], position [m]."""
    rm = res.problem.model
    x, tt = ca.SX.sym("x", rm.n_states), ca.SX.sym("tau")
    nd = rm.n_bias
    par = ca.SX.sym("par", 9 + 2 * nd)     # u_a (4), w (4), h, d at the start and the end
    h = par[8]
    dd = par[9:9 + nd] + tt * (par[9 + nd:] - par[9:9 + nd])
    ode = h * rm.f(x, par[0:4] + par[4:8] * h * tt, dd)              # in tau = (t - t_a) / h
    F = ca.integrator("interval", "cvodes", {"x": x, "t": tt, "p": par, "ode": ode}, 0.0, 1.0,
                      {"reltol": 1e-10, "abstol": 1e-10})
    ends = res.interval_ends()
    worst = np.zeros(rm.n_states)
    dm = res.d if res.d is not None else np.zeros((len(res.t), rm.n_bias))
    for k in range(len(ends) - 1):
        a, b = ends[k], ends[k + 1]
        hk = res.t[b] - res.t[a]
        # the bias is known at the points; linear across the interval here
        out = np.asarray(F(x0=res.x[a], p=np.concatenate([res.u[a], res.w[k], [hk], dm[a], dm[b]]))["xf"],
                         float).ravel()
        worst = np.maximum(worst, np.abs(out - res.x[b]))
    return {"velocity": float(worst[0:3].max()), "rates": float(worst[3:6].max()),
            "attitude": float(worst[6:9].max()), "position": float(worst[9:12].max()),
            **({"rotor": float(np.max(worst[12:] / _state_scales(rm)[12:]))} if rm.n_states > 12 else {})}
