"""Replay of an optimal maneuver on a finer model, and its refinement there (issue #17).

The optimum of :func:`helisym.maneuver.ocp.solve` is a trajectory of the reduced model. It is
flown again on a finer model -- the azimuth-averaged model (every state of the helicopter model)
or the full periodic model (:class:`~helisym.model.assembly.HelicopterModel`, the blade azimuths
turning) -- under the optimal blade pitch plus a stabilizing feedback of the deviation from the
optimal body trajectory (the helicopter is unstable open loop: an open-loop replay diverges from
any model error, however small)::

    u(t) = u_opt(t) + K (x_opt(t) - x(t)),     x = [u v w p q r phi theta psi x_n y_e z_d],

``K`` the linear-quadratic regulator of the reduced model at the start's steady flight (weights in
:data:`FEEDBACK_WEIGHTS`: a hover-hold law of moderate bandwidth, documented in
``docs/maneuver.md``). The deviation of the replay from the optimum and the feedback's share of the
control are reported (:class:`Replay`): they measure the reduced model's error on that maneuver.

:func:`refine` removes the part of it that is the stitching's: the averaged model, its rotor
states that the reduced model condenses at their equilibrium, is evaluated at the optimum's
points; its error there and the error's derivatives become the first-order bias ``d`` of the
problem, which is solved again (warm) until the optimum stops moving and flies the averaged
model (modifier adaptation; :func:`refine`). What remains in a replay is then the rotor's
dynamics (the reduced model's rotor follows the body at once) and, on the full model, the
periodic blade passage.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np
from scipy.linalg import solve_continuous_are

from helisym.analysis.response import DEFAULT_ATOL, DEFAULT_RTOL
from helisym.maneuver.model import ManeuverModel, earth_velocity, equilibrium
from helisym.maneuver.ocp import (_CONTROL_SCALE, CONTROL_NAMES, Bias, ManeuverResult, _proximal_rows, _state_scales,
                                  rotor_state_scales, solve)
from helisym.maneuver.reduced import _exact_terms, averaged_power, quasi_static

__all__ = ["Replay", "Refinement", "RefinementError", "feedback_gain", "replay", "refine", "FEEDBACK_WEIGHTS",
           "REFINE_TOLERANCE", "QUICK_TOLERANCES"]

#: The regulator's weights: the deviation that costs as much as 0.02 rad of blade pitch on each
#: channel -- velocity 1 m/s, rates 0.1 rad/s, attitude 0.05 rad, position 3 m.
FEEDBACK_WEIGHTS = {"velocity": 1.0, "rates": 0.1, "attitude": 0.05, "position": 3.0, "pitch": 0.02}
_BODY_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi")


@dataclass(frozen=True)
class Replay:
    """An optimal maneuver flown on a finer model.

    Attributes
    ----------
    model : str
        ``"averaged"`` or ``"full"``.
    t : numpy.ndarray
        The optimum's point times [s].
    x : numpy.ndarray
        The finer model's states at ``t`` in the reduced model's layout (body, positions, and
        the rotor states the reduced model keeps) [SI].
    u : numpy.ndarray
        The blade pitch applied (optimum plus feedback) [rad].
    deviation : dict
        Largest ``|x - x_opt|``: ``velocity`` [m/s], ``rates`` [deg/s], ``attitude`` [deg],
        ``position`` [m]; ``feedback`` the largest feedback pitch [deg].
    wall_s : float
    """

    model: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    deviation: dict
    wall_s: float
    states: np.ndarray | None = None


def feedback_gain(res: ManeuverResult) -> np.ndarray:
    """``K`` (4, 12): the linear-quadratic regulator of the reduced model at the start of ``res``
    (:data:`FEEDBACK_WEIGHTS`)."""
    rm = res.problem.model
    x0, u0 = res.x[0], res.u[0]
    x, u = ca.SX.sym("x", rm.n_states), ca.SX.sym("u", 4)
    fx = rm.f(x, u, ca.DM.zeros(rm.n_bias))
    A_all, B_all = (np.asarray(v, float) for v in ca.Function("ab", [x, u], [ca.jacobian(fx, x), ca.jacobian(fx, u)])(x0, u0))
    # the body dynamics with the rotor states (if kept) condensed: the regulator feeds back the
    # 12 body states only
    A, B, _, _ = quasi_static(A_all, B_all, np.zeros((0, rm.n_states)), np.zeros((0, 4)), range(12, rm.n_states))
    w = FEEDBACK_WEIGHTS
    q = np.array([w["velocity"]] * 3 + [w["rates"]] * 3 + [w["attitude"]] * 3 + [w["position"]] * 3)
    Q, R = np.diag(1.0 / q ** 2), np.eye(4) / w["pitch"] ** 2
    P = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    K_all = np.hstack([K, np.zeros((4, rm.n_states - 12))])
    if np.max(np.linalg.eigvals(A_all - B_all @ K_all).real) >= 0:
        raise RuntimeError("feedback_gain: the regulator does not stabilize the reduced model at the start")
    return K


def _start_state(res: ManeuverResult):
    """The finer model's state at the start's steady flight, its parameters and (full) trim."""
    rm = res.problem.model
    eqs = rm.equilibria
    v0 = float(np.hypot(res.x[0, 0], res.x[0, 2]))
    match = [e for e in eqs if abs(e.condition.airspeed - v0) < 1e-3 and np.allclose(e.u, res.u[0], atol=1e-6)]
    if match:
        eq = match[0]
    else:
        from helisym.trim import FlightCondition

        eq = equilibrium(rm.source, FlightCondition(airspeed=v0, lateral="zero_sideslip"))
    return eq


#: CVODES tolerances of the quick replays (the tests, ``--quick``): those of helisym's simulations
#: (:data:`helisym.analysis.response.DEFAULT_RTOL`, ``DEFAULT_ATOL``; here on every state in its SI
#: unit) instead of :func:`replay`'s own ``1e-6`` / ``1e-8``. The replay measures deviations of
#: metres and degrees. Measured on 2026-12-25, these moved them by at most 1.2e-5 (m/s, deg, m) on
#: the quick slalom replayed on the small model (42 states), in 9.5 s instead of 45 s (11,383 CVODES
#: steps instead of 36,090), and by at most 1.8e-5 on the dash of ``tests/maneuver`` replayed on
#: its averaged model, in 30 s instead of 76.
QUICK_TOLERANCES = {"rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL}


def replay(res: ManeuverResult, target="averaged", *, gain: np.ndarray | None = None, rtol: float = 1e-6,
           atol: float = 1e-8) -> Replay:
    """Fly the optimum of ``res`` on a finer model with the feedback of the module docstring.

    Parameters
    ----------
    res : ManeuverResult
    target : "averaged", ManeuverModel or HelicopterModel
        The averaged model the reduced model was built from (``"averaged"``), another averaged
        model of the same source, or a full periodic model of the aircraft (a ``HelicopterModel``:
        the reduced model's source, whose trims start the replay, or another configuration, e.g.
        the paper's 218-state model, trimmed at the start's condition).
    gain : numpy.ndarray, optional
        ``K`` (4, 12); default :func:`feedback_gain`.
    rtol, atol : float
        CVODES tolerances.

    Returns
    -------
    Replay
    """
    rm = res.problem.model
    mm = rm.source if isinstance(target, str) else target
    full = not isinstance(mm, ManeuverModel)
    if isinstance(target, str) and target != "averaged":
        raise ValueError(f"target: got {target!r}; expected 'averaged', a ManeuverModel or a HelicopterModel")
    model = mm if full else mm.source
    K = feedback_gain(res) if gain is None else np.asarray(gain, float)
    eq = _start_state(res)
    lay = model.states
    body = [lay.index(n) for n in _BODY_NAMES]
    if full:
        if model is rm.source.source:
            tr = eq.trim
        else:                                          # another model of the aircraft: its own trim
            from helisym.trim.trim import trim as _trim

            tr = _trim(model, eq.condition)
        eq = replace(eq, p=np.asarray(tr.p, float))
        y0 = np.concatenate([np.asarray(tr.periodic_state(0.0), float), res.x[0, 9:12]])
        n_y = lay.size
        y = ca.MX.sym("y", n_y + 3)
    else:
        y0 = np.asarray(eq.x, float).copy()
        y0[-3:] = res.x[0, 9:12]
        n_y = mm.n_states - 3
        y = ca.MX.sym("y", mm.n_states)
    pos = list(range(n_y, n_y + 3))
    kept = list(rm.info["kept_index"]) if (not full or model is rm.source.source) else []
    # the optimum as functions of time, linear between its points
    tt = ca.MX.sym("t")
    grid = [np.asarray(res.t, float)]
    x_ref = ca.interpolant("x_ref", "linear", grid, np.asarray(res.x[:, :12], float).T.ravel(order="F"))(tt)
    u_ref = ca.interpolant("u_ref", "linear", grid, np.asarray(res.u, float).T.ravel(order="F"))(tt)
    xb12 = ca.vertcat(y[body], y[pos])
    u_cmd = u_ref + ca.mtimes(ca.DM(K), x_ref - xb12)
    if full:
        ydot = model.f_p(y[:n_y], u_cmd, tt, ca.DM(eq.p))
        Yb = y[body]
        rhs = ca.vertcat(ydot, earth_velocity(Yb[0:3], Yb[6:9]))
    else:
        rhs = mm.f(y, u_cmd, ca.DM(eq.p))
    F = ca.integrator("replay", "cvodes", {"x": y, "t": tt, "ode": rhs}, 0.0, list(res.t[1:]),
                      {"reltol": rtol, "abstol": atol, "max_num_steps": 20000})
    u_fn = ca.Function("u_cmd", [y, tt], [u_cmd])
    t0 = time.perf_counter()
    try:
        ys = np.column_stack([y0, np.asarray(F(x0=y0)["xf"], float)]).T
    except RuntimeError:                                # the flight diverged: integrate up to where it did
        ys = np.asarray([y0])
        for i in range(1, len(res.t)):
            Fi = ca.integrator("replay_piece", "cvodes", {"x": y, "t": tt, "ode": rhs}, float(res.t[i - 1]),
                               [float(res.t[i])], {"reltol": rtol, "abstol": atol, "max_num_steps": 20000})
            try:
                yi = np.asarray(Fi(x0=ys[-1])["xf"], float).ravel()
            except RuntimeError:
                break
            if not np.all(np.isfinite(yi)):
                break
            ys = np.vstack([ys, yi])
    xs = np.column_stack([ys[:, body], ys[:, pos], ys[:, kept]])
    us = np.asarray([np.asarray(u_fn(ys[i], res.t[i]), float).ravel() for i in range(len(ys))])
    wall = time.perf_counter() - t0
    xs, us = np.asarray(xs), np.asarray(us)
    n = len(xs)
    dx = np.abs(xs[:, :12] - res.x[:n, :12])
    dev = {"velocity": float(dx[:, 0:3].max()), "rates": float(np.degrees(dx[:, 3:6].max())),
           "attitude": float(np.degrees(dx[:, 6:9].max())), "position": float(dx[:, 9:12].max()),
           "feedback": float(np.degrees(np.abs(us - res.u[:n]).max())),
           "completed": n == len(res.t)}
    return Replay(model="full" if full else "averaged", t=res.t[:n], x=xs, u=us, deviation=dev, wall_s=wall,
                  states=np.asarray(ys))


class RefinementError(RuntimeError):
    """The refinement cannot evaluate the finer model at an optimum's points (its rotor has no
    equilibrium near them)."""


#: Stopping test of :func:`refine`. The finer model's residual along the optimum integrated over
#: the maneuver -- the velocity [m/s] and the body rates [rad/s] it would change and, with the rotor
#: states kept, their change over their scales -- and its largest shaft-power residual [W] (a limit
#: is on the power at every point): the optimum flies the finer
#: model. The last pass's change of the duration (relative to it: 1e-3, the 0.01 s to which the
#: docs quote a maneuver of 10 s) and of the states over their scales, root mean square over the
#: maneuver (0.01: 0.1 m/s, 0.1 deg, 0.5 m; :func:`_step`), and the distance still to go that the
#: iteration's contraction gives (:func:`_remaining`), within the same: it has stopped moving
#: towards the finer model's optimum. The states' change is measured over the maneuver, like the
#: residual, and not at its largest point: at a control switch of a bang-bang optimum the grid
#: resolves the switch to an interval, and the body rates at the one or two points beside it move
#: by a few per cent of their scale from pass to pass as the switch settles, for one interval: a
#: change of the attitudes along the maneuver far below the 0.1 deg above.
REFINE_TOLERANCE = {"velocity": 5e-3, "rates": 1e-3, "power": 1e3, "rotor": 1e-2, "duration": 1e-3, "state": 1e-2}


@dataclass(frozen=True)
class Refinement:
    """The passes of :func:`refine`.

    Attributes
    ----------
    result : ManeuverResult
        The refined optimum (the reduced model with its bias): the last pass's if the refinement
        converged, else the last pass whose optimum flies the finer model (integrated velocity and
        rate residuals within tolerance) or, if none does, the one with the smallest integrated
        residual over its tolerance (the coarse optimum, pass 0, if no pass improved on it).
    passes : list of dict
        Per pass ``k`` (0 the coarse optimum): ``defect`` -- the finer model's residual along that
        pass's optimum: its largest ``acceleration`` [m/s^2], ``angular`` [rad/s^2] and ``power``
        [kW], its integrals over the maneuver ``velocity`` [m/s] and ``rates`` [rad/s], with
        rotor states kept ``rotor`` (the integral of their rates over their scales) and, from
        pass 1 on, ``prediction`` (the fraction of the bias's change the correction missed,
        :func:`_defect`) --, ``step`` (the change from the pass before: ``duration`` relative to
        it, ``state`` over the states' scales, ``alignment`` with the step before, :func:`_step`),
        ``remaining`` (the same still to go, estimated from the contraction, :func:`_remaining`), ``proximal`` (the
        weight of the solve that gave it), ``duration`` [s], ``objective``, ``iterations`` (of
        IPOPT), ``newton`` and ``jacobians`` (the equilibria's iterations and exact point
        Jacobians) and ``wall_s`` (the finer model's evaluation and the next pass's solve).
    converged : bool
        The last pass's defect, step and remaining distance within :data:`REFINE_TOLERANCE`.
    states : numpy.ndarray
        The averaged model's states at the refined optimum's points (the rotor states not kept at
        their quasi-static equilibrium), ``(len(t), n)``.
    chosen : int
        The index in :attr:`passes` of :attr:`result`.
    """

    result: ManeuverResult
    passes: list
    converged: bool
    states: np.ndarray
    chosen: int = -1


class _QuasiStaticAveraged:
    """The averaged model seen from the reduced model: its rotor states that the reduced model
    condenses at their equilibrium for the given body state and blade pitch (solved by Broyden's
    method, :meth:`states`), its rotor-and-airframe acceleration, kept rotor rates and shaft power there
    and their derivatives with the rest eliminated (the implicit-function theorem, as
    :func:`~helisym.maneuver.reduced.quasi_static`)."""

    def __init__(self, rm, p, workers: int = 2):
        mm = rm.source
        lay = mm.states
        self.rm = rm
        self.body = [lay.index(n) for n in _BODY_NAMES]
        self.pos = list(range(lay.size - 3, lay.size))
        self.kept = list(rm.info["kept_index"])
        fast = [i for i in range(lay.size - 3) if i not in self.body]
        self.rest = [i for i in fast if i not in self.kept]
        left = [i for i in range(lay.size) if i not in self.rest]
        self.cols = [left.index(i) for i in self.body + self.pos + self.kept]   # the reduced model's order
        self.n_y = lay.size
        y, u = ca.MX.sym("y", lay.size), ca.MX.sym("u", 4)
        w = ca.vertcat(y, u)
        yd = mm.f(y, u, ca.DM(p))
        power = averaged_power(mm)(y, u, ca.DM(p))
        Yb = y[self.body]
        exact = _exact_terms(Yb[0:3], Yb[3:6], Yb[6:9], rm.inertia)
        a = ca.vertcat(yd[self.body[0:6]] - exact, yd[self.kept], power)
        # One Jacobian of the rates and one gradient of the power, each with respect to the state
        # and the pitch together: every derivative of the averaged model costs a structured
        # Jacobian of the full model at each azimuth (or a reverse sweep of the power through its
        # outputs), so the rows of ``a`` are taken from them instead of being differentiated again.
        j_f, j_p = ca.jacobian(yd, w), ca.jacobian(power, w)
        j_a = ca.vertcat(j_f[self.body[0:6], :] - ca.jacobian(exact, w), j_f[self.kept, :], j_p)
        n_y = self.n_y
        self.workers = workers
        self._grid_inv = None
        self._maps = {}
        self._g = ca.Function("rest_rates", [y, u], [yd[self.rest]])
        self._jrr = ca.Function("rest_jacobian", [y, u], [ca.jacobian(yd[self.rest], y)[:, self.rest]])
        self._j = ca.Function("fine", [y, u], [a, j_a[:, :n_y], j_a[:, n_y:], j_f[:, :n_y], j_f[:, n_y:]])
        xr, ur = ca.SX.sym("x", rm.n_states), ca.SX.sym("u", 4)
        ar = rm.accel(xr, ur)
        self._red = ca.Function("reduced", [xr, ur], [ar, ca.jacobian(ar, xr), ca.jacobian(ar, ur)])
        eqs = rm.equilibria
        self._u_grid = np.asarray([e.x[self.body[0]] for e in eqs])
        self._z_grid = np.asarray([e.x[self.rest] for e in eqs])
        self._scale = rotor_state_scales(rm, self.rest)

    def _mapped(self, fn, n):
        """``fn`` mapped over ``n`` points (threads), built once per Function and size."""
        key = (fn.name(), n)
        if key not in self._maps:
            self._maps[key] = fn.map(n, "thread", self.workers) if self.workers > 1 else fn.map(n)
        return self._maps[key]

    def _rest_inverse(self, Y, u):
        """The inverse of the rest block of the Jacobian at the points ``Y``, ``u``."""
        n, m = len(Y), len(self.rest)
        J = np.asarray(self._mapped(self._jrr, n)(Y.T, u.T), float)       # (m, n m)
        return np.linalg.inv(J.reshape(m, n, m).transpose(1, 0, 2))

    def grid_inverse(self, x) -> np.ndarray:
        """The inverse of the rest block of the Jacobian at the grid's steady flight nearest in
        forward speed to each point of ``x`` (the first Newton matrices where nothing better is known)."""
        if self._grid_inv is None:
            Y = np.asarray([e.x for e in self.rm.equilibria])
            U = np.asarray([e.u for e in self.rm.equilibria])
            self._grid_inv = self._rest_inverse(Y, U)
        near = np.argmin(np.abs(x[:, 0:1] - self._u_grid[None, :]), axis=1)
        return self._grid_inv[near]

    def states(self, x, u, z0=None, inverse=None, tol=1e-10, max_iter=80):
        """The averaged model's states at the reduced states ``x`` (n, n_x) and pitch ``u`` (n, 4):
        the rest solved point by point from ``z0`` (default the grid's steady flights interpolated
        in forward speed) by Broyden's method on the inverse of the rest block of the Jacobian,
        from ``inverse`` (n, n_rest, n_rest; default :meth:`grid_inverse`), the exact inverse taken
        at a point whose steps stop shrinking. Returns the states and the numbers of iterations and
        of point Jacobians."""
        n = len(x)
        Y = np.zeros((n, self.n_y))
        Y[:, self.body] = x[:, 0:9]
        Y[:, self.pos] = x[:, 9:12]
        Y[:, self.kept] = x[:, 12:]
        if not self.rest:
            return Y, (0, 0)
        if z0 is None:
            z0 = np.column_stack([np.interp(x[:, 0], self._u_grid, self._z_grid[:, j])
                                  for j in range(len(self.rest))])
        Y[:, self.rest] = z0
        H = (self.grid_inverse(x) if inverse is None else inverse).copy()
        rest = self.rest

        def residual(idx):
            return np.asarray(self._mapped(self._g, idx.size)(Y[idx].T, u[idx].T), float).T

        todo = np.arange(n)                                    # the points not converged
        r = residual(todo)
        best = np.full(n, np.inf)
        stall = np.zeros(n, int)
        n_jac = 0
        for it in range(1, max_iter + 1):
            stale = stall[todo] >= 4
            if np.any(stale):                                  # exact Jacobians where Broyden stalls
                k = todo[stale]
                H[k] = self._rest_inverse(Y[k], u[k])
                n_jac += k.size
                stall[k] = 0
            step = -np.einsum("kij,kj->ki", H[todo], r)
            Y[np.ix_(todo, rest)] += step
            size = np.max(np.abs(step) / self._scale, axis=1)
            if not np.all(np.isfinite(size)):
                break
            done = size < tol
            r_new = residual(todo[~done]) if not np.all(done) else np.zeros((0, len(rest)))
            keep = todo[~done]
            s_k, dr = step[~done], r_new - r[~done]
            Hdr = np.einsum("kij,kj->ki", H[keep], dr)
            sH = np.einsum("ki,kij->kj", s_k, H[keep])
            den = np.einsum("ki,ki->k", s_k, Hdr)
            ok = np.abs(den) > 1e-300
            H[keep[ok]] += np.einsum("ki,kj->kij", (s_k - Hdr)[ok] / den[ok, None], sH[ok])
            stall[keep] = np.where(size[~done] < 0.5 * best[keep], 0, stall[keep] + 1)
            best[keep] = np.minimum(best[keep], size[~done])
            todo, r = keep, r_new
            if todo.size == 0:
                return Y, (it, n_jac)
        raise RefinementError(f"refine: the rotor's quasi-static states did not converge in {max_iter} iterations at "
                           f"{todo.size} of {n} points (smallest step {np.max(best[todo]):.2e} of their scale): "
                           "no equilibrium of the rotor near the optimum's body states")

    def condensed(self, Y, x, u):
        """At the points: the finer model's rows (n, n_bias) less the reduced model's, and the
        Jacobians' difference in the reduced coordinates; the rest block's inverse (the next chord)."""
        n = len(Y)
        out = [np.asarray(v, float) for v in self._mapped(self._j, n)(Y.T, u.T)]
        a, ay, au, fy, fu = out
        ar, rx, ru = (np.asarray(v, float) for v in self._mapped(self._red, n)(x.T, u.T))
        ny, nx = self.n_y, x.shape[1]
        d0, dx, du, inv = [], [], [], []
        for k in range(n):
            A = fy[:, k * ny:(k + 1) * ny]
            Cy = ay[:, k * ny:(k + 1) * ny]
            _, _, jx, ju = quasi_static(A, fu[:, 4 * k:4 * k + 4], Cy, au[:, 4 * k:4 * k + 4], self.rest)
            d0.append(a[:, k] - ar[:, k])
            dx.append(jx[:, self.cols] - rx[:, k * nx:(k + 1) * nx])
            du.append(ju - ru[:, 4 * k:4 * k + 4])
            if self.rest:
                inv.append(np.linalg.inv(A[np.ix_(self.rest, self.rest)]))
        return np.asarray(d0), np.asarray(dx), np.asarray(du), (np.asarray(inv) if self.rest else None)


def _defect(d_new, d_applied, res):
    """The finer model's residual along the optimum ``res``: the bias it needs less the bias it
    had; its largest values and its integrals over the maneuver (trapezoidal over the points).

    For a corrected optimum, ``prediction``: how much of the change of the bias the first-order
    correction failed to predict -- the velocity and rate residuals integrated over the maneuver,
    each over its tolerance, summed, over the same of the residual the correction's constant term
    alone (``d0``, the bias at the points where it was taken) would have left. Near 0 the
    correction holds over the step; near 1 or above its first-order term is of no use there."""
    rm = res.problem.model
    tol = REFINE_TOLERANCE
    e = np.abs(d_new - d_applied)
    drift = np.trapezoid(e, res.t, axis=0)
    n_k = rm.n_states - 12
    out = {"acceleration": float(e[:, 0:3].max()), "angular": float(e[:, 3:6].max()),
           "velocity": float(drift[0:3].max()), "rates": float(drift[3:6].max()), "power": float(e[:, -1].max() / 1e3)}
    if n_k:
        out["rotor"] = float(np.max(drift[6:6 + n_k] / _state_scales(rm)[12:]))
    bias = res.problem.bias
    if bias is not None and bias.d0.shape == d_new.shape:
        zeroth = np.trapezoid(np.abs(d_new - bias.d0), res.t, axis=0)
        size = lambda d: d[0:3].max() / tol["velocity"] + d[3:6].max() / tol["rates"]  # noqa: E731
        out["prediction"] = float(size(drift) / size(zeroth)) if size(zeroth) > 0.0 else 0.0
    return out


def _held(rm, prev: ManeuverResult, cur: ManeuverResult) -> np.ndarray:
    """The change from ``prev`` to ``cur`` of what the proximal term holds (the states of
    :func:`~helisym.maneuver.ocp._proximal_rows` and the blade pitch, over their scales) at every
    point, flattened."""
    rows = _proximal_rows(rm)
    dx = ((cur.x - prev.x) / _state_scales(rm))[:, rows]
    return np.concatenate([dx.ravel(), ((cur.u - prev.u) / _CONTROL_SCALE).ravel()])


def _step(prev: ManeuverResult, cur: ManeuverResult, before: ManeuverResult | None = None) -> dict:
    """How far a pass moved the optimum: the duration's change relative to it; the states' change
    over their scales at the same points, measured as the root mean square over the maneuver
    (trapezoidal in time), the largest state's. That is over every state, the position and heading
    included, which the proximal term (:attr:`~helisym.maneuver.ocp.Bias.proximal`) does not hold,
    and not over the blade pitch, which it does. For the record: its largest value at any point
    (``state_max``), which at a switch of a bang-bang optimum is a change at one or two points as
    the switch settles; and each state's and blade pitch's root mean square by name (``by_state``,
    the pitch over its scale of 0.05 rad), which shows what moves.

    With ``before``, the pass before ``prev`` (on the same points), ``alignment``: the cosine of
    the angle between this step and the one before in what the proximal term holds
    (:func:`_held`), which :func:`_trust_region` reads -- near 1 when the passes move on along one
    direction, negative when a pass undoes the one before. None without ``before``."""
    rm = cur.problem.model
    T = float(cur.t[-1] - cur.t[0])
    rms = lambda d: np.sqrt(np.trapezoid(d ** 2, cur.t, axis=0) / T)  # noqa: E731
    dx = (cur.x - prev.x) / _state_scales(rm)
    r_x, r_u = rms(dx), rms((cur.u - prev.u) / _CONTROL_SCALE)
    by_state = dict(zip(rm.states.names + CONTROL_NAMES, map(float, np.concatenate([r_x, r_u]))))
    alignment = None
    if before is not None and before.x.shape == prev.x.shape == cur.x.shape:
        a, b = _held(rm, prev, cur), _held(rm, before, prev)
        na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
        alignment = float(a @ b / (na * nb)) if na > 0.0 and nb > 0.0 else None
    return {"duration": float(abs(cur.duration - prev.duration) / cur.duration),
            "state": float(r_x.max()), "state_max": float(np.max(np.abs(dx))), "by_state": by_state,
            "alignment": alignment}


def _moving_most(by_state: dict, n_states: int = 3, n_pitch: int = 2) -> str:
    """The states and blade pitches whose root mean square change (``by_state`` of :func:`_step`)
    is the largest, for the progress line: ``"moving most: states a 1.0e-02, ...; pitch ..."``."""
    def top(names, k):
        return ", ".join(f"{n} {by_state[n]:.1e}" for n in sorted(names, key=lambda n: -by_state[n])[:k])
    pitch = [n for n in CONTROL_NAMES if n in by_state]
    text = f"moving most: states {top([n for n in by_state if n not in pitch], n_states)}"
    return text + (f"; pitch {top(pitch, n_pitch)}" if pitch else "")


def _feasible(defect) -> bool:
    """The optimum flies the finer model (the residual's part of the stopping test)."""
    tol = REFINE_TOLERANCE
    return (defect["velocity"] <= tol["velocity"] and defect["rates"] <= tol["rates"]
            and defect["power"] <= tol["power"] / 1e3 and defect.get("rotor", 0.0) <= tol["rotor"])


def _remaining(steps, weights=None) -> dict | None:
    """How far the iteration still is from its fixed point, from its own contraction: with
    ``theta`` the mean ratio of successive steps over the last two passes, ``sqrt(s_k / s_{k-2})``
    (over two passes, so that an alternating component of the steps does not hide the trend),
    ``s_k theta / (1 - theta)`` for the duration and the states -- the error estimate of a linearly
    converging iteration, as in the stopping test of the simplified Newton iteration of implicit
    Runge-Kutta methods (Hairer and Wanner, Solving Ordinary Differential Equations II, 2nd ed.,
    Sec. IV.8) --; infinite while the steps do not shrink. None before three steps.

    ``weights``: the proximal weight each step was solved with (as ``steps``). The estimate holds
    for a fixed map; a larger weight shortens the steps without bringing the iteration nearer its
    fixed point, so a weight raised within the estimate's three steps makes it infinite (a smaller
    one lengthens them: the estimate stays on the safe side)."""
    if len(steps) < 3 or steps[-3] is None:
        return None
    if weights is not None:
        w = [v for v in weights[-3:] if v is not None]
        if any(b > a for a, b in zip(w, w[1:])):
            return {"duration": math.inf, "state": math.inf}
    out = {}
    for key in ("duration", "state"):
        now, before = steps[-1][key], steps[-3][key]
        theta = math.sqrt(now / before) if before > 0.0 else (0.0 if now == 0.0 else math.inf)
        out[key] = now * theta / (1.0 - theta) if theta < 1.0 else math.inf
    return out


def _converged(defect, step, remaining) -> bool:
    """The stopping test (:data:`REFINE_TOLERANCE`): the optimum flies the finer model, and the
    last step and the distance left to the fixed point estimated from the contraction are within
    tolerance."""
    tol = REFINE_TOLERANCE
    if step is None or remaining is None or not _feasible(defect):
        return False
    return all(step[k] <= tol[k] and remaining[k] <= tol[k] for k in ("duration", "state"))


#: Thresholds of :func:`_trust_region` on the correction's ``prediction`` (:func:`_defect`): the
#: acceptance ratios of the classical trust-region update (Nocedal and Wright, Numerical
#: Optimization, 2nd ed., Algorithm 4.1: the region is shrunk when the model predicts less than a
#: quarter of the actual change, enlarged when it predicts more than three quarters); the
#: fraction the correction missed is one less the fraction it predicted. ``"contracting"``: the
#: ratio of successive states' steps at one weight up to which the weight is kept (at most 1/2, the
#: stopping test's estimate of the distance still to go, ``step theta / (1 - theta)``, is at most
#: the step, :func:`_remaining`).
TRUST_THRESHOLDS = {"shrink": 0.75, "enlarge": 0.25, "contracting": 0.5}


def _trust_region(rho, defect, step, prev_step, held: bool) -> float:
    """The next proximal weight, from the pass just made (its ``defect`` and ``step``); ``held``:
    its step and the one before were both solved with the weight ``rho``.

    The proximal term is the refinement's trust region, and its weight is updated like one's
    radius, on how well the first-order correction predicted the finer model over the step just
    taken (``prediction`` of :func:`_defect`, the fraction of the bias's change it missed), not on
    the stopping tolerance (a step can miss the tolerance by a little and still be a good one: on
    a bang-bang optimum the residual of a step is of the second order in its length, and judged by
    the tolerance the weight was raised and lowered pass after pass while the passes crept along
    one direction by a length the weight set):

    - doubled if the correction missed more than ``TRUST_THRESHOLDS["shrink"]`` of the change;
    - else, judged on two steps solved with this weight (``held``; after a change, the next two
      passes are made with the new weight): kept if the states' step shrank to at most
      ``TRUST_THRESHOLDS["contracting"]`` of the one before (the stopping test is then met once
      the step is, and a change would restart its estimate); else doubled if the step undid part of the one before
      (``alignment`` of :func:`_step` negative: the passes overshoot, as a weakly determined axis
      does when the weight is too small); halved if it went on along the same direction
      (positive) and the correction missed less than ``TRUST_THRESHOLDS["enlarge"]``: the
      correction holds and the proximal term is what keeps the pass short;
    - else kept.

    ``prev_step``: the step before ``step``."""
    if rho <= 0.0 or step is None or "prediction" not in defect:
        return rho
    if defect["prediction"] > TRUST_THRESHOLDS["shrink"]:
        return rho * 2.0
    if not held or step.get("alignment") is None or prev_step is None:
        return rho
    if step["state"] <= TRUST_THRESHOLDS["contracting"] * prev_step["state"]:
        return rho
    if step["alignment"] < 0.0:
        return rho * 2.0
    if defect["prediction"] < TRUST_THRESHOLDS["enlarge"]:
        return rho / 2.0
    return rho


def refine(res: ManeuverResult, *, iterations: int = 24, proximal: float = 1.0,
           workers: int = 2, progress: bool = False, **solve_kw) -> Refinement:
    """Carry an optimum of the reduced model to the averaged model it was stitched from.

    Defect correction with first-order modifiers (modifier adaptation: Marchetti, Chachuat and
    Bonvin, "Modifier-adaptation methodology for real-time optimization", Ind. Eng. Chem. Res. 48,
    2009; in rotorcraft trajectory optimization, the correction of a coarse-model optimum on a finer
    model of Bottasso, Maisano and Scorcelletti, JAHS 55, 2010). At every point ``i`` of the current
    optimum ``(x_i, u_i)`` the averaged model is evaluated with the rotor states the reduced model
    condenses at their equilibrium (quasi-static; all of them kept with ``rotor="dynamic"``): its
    rotor-and-airframe acceleration, kept rotor rates and shaft power ``a_f`` and their derivatives
    in the reduced coordinates. The bias of the next pass is

        d_i(x, u) = a_f(x_i, u_i) - a_r(x_i, u_i) + (J_f - J_r)_i [x - x_i; u - u_i],

    and the same problem (objective, limits, free duration) is solved again from the current
    optimum. At a fixed point the bias is exact with its first derivatives, so the optimum's
    conditions are those of the problem posed on the averaged model with the rotor quasi-static:
    the refined optimum is that problem's, not an approximation of it. The stopping test is the
    defect -- the finer model's residual along the optimum, the bias it needs less the bias it had
    -- and the last pass's change of the optimum and the change still to go estimated from the
    iteration's contraction (:func:`_remaining`) within :data:`REFINE_TOLERANCE`. The iteration
    converges linearly; on a bang-bang optimum the duration creeps to its fixed point by a nearly
    constant fraction per pass once the residual is within tolerance.

    Parameters
    ----------
    res : ManeuverResult
        The coarse optimum (its problem without a bias).
    iterations : int
        Passes at most (solves of the corrected problem).
    proximal : float
        The first weight of the proximal term (:attr:`~helisym.maneuver.ocp.Bias.proximal`) that
        keeps each pass near the points where its correction was taken (a trust region); then
        updated on how well the correction predicted the finer model over each step and on the
        direction of successive steps (:func:`_trust_region`); 0 none.
        It vanishes at the fixed point, which it leaves where it is, and is kept to the end.
    workers : int
        Threads for the finer model's evaluation at the points.
    progress : bool
        A line per pass on standard error.
    solve_kw :
        Passed to :func:`~helisym.maneuver.ocp.solve`.

    Returns
    -------
    Refinement
    """
    if not proximal >= 0.0:
        raise ValueError(f"proximal: got {proximal!r}; expected a weight >= 0")
    if res.problem.bias is not None:
        raise ValueError("refine: the optimum already carries a bias; refine the coarse optimum")
    rm = res.problem.model
    fine = _QuasiStaticAveraged(rm, _start_state(res).p, workers=workers)
    cur, passes = res, []
    Y, inv = None, None
    converged, best = False, None
    rho, before, prev, steps, weights = proximal, None, None, [], []
    for k in range(iterations + 1):
        t0 = time.perf_counter()
        z0 = None if Y is None or len(Y) != len(cur.t) else Y[:, fine.rest]
        Y, (newton, jacobians) = fine.states(cur.x, cur.u, z0, inv if z0 is not None else None)
        d0, dx, du, inv = fine.condensed(Y, cur.x, cur.u)
        applied = cur.d if cur.d is not None else np.zeros_like(d0)
        defect = _defect(d0, applied, cur)
        step = None if prev is None else _step(prev, cur, before)
        row = {"defect": defect, "step": step, "duration": cur.duration, "objective": cur.objective,
               "iterations": cur.iterations, "proximal": cur.problem.bias.proximal if k else None, "newton": newton,
               "jacobians": jacobians}
        # converged: the optimum flies the finer model and its own contraction puts it near the fixed point
        steps.append(step)
        weights.append(row["proximal"])
        row["remaining"] = _remaining(steps, weights)
        converged = _converged(defect, step, row["remaining"])
        score = max(defect["velocity"] / REFINE_TOLERANCE["velocity"], defect["rates"] / REFINE_TOLERANCE["rates"])
        if best is None or score < best[0] or (score <= 1.0 and k):   # the last pass that flies it, else the closest
            best = (score, k, cur, Y)
        if progress:
            import sys

            shown = None if step is None else {key: v for key, v in step.items() if key != "by_state"}
            most = "" if step is None else ", " + _moving_most(step["by_state"])
            print(f"  refinement pass {k}: duration {cur.duration:.3f} s, proximal weight {row['proximal']}, "
                  f"defect {defect}, step {shown}, remaining {row['remaining']}{most}", file=sys.stderr)
        if converged or k == iterations:
            row["wall_s"] = time.perf_counter() - t0
            passes.append(row)
            break
        if k >= 1:                                     # held: this step and the one before made with rho
            rho = _trust_region(rho, defect, step, steps[-2], weights[-2] == weights[-1] == rho)
        bias = Bias(d0=d0, x=cur.x.copy(), u=cur.u.copy(), dx=dx, du=du, proximal=rho)
        before, prev, cur = prev, cur, solve(replace(res.problem, bias=bias, initial_guess=cur), **solve_kw)
        row["wall_s"] = time.perf_counter() - t0
        passes.append(row)
    if converged:
        return Refinement(result=cur, passes=passes, converged=True, states=Y, chosen=len(passes) - 1)
    _, k, cur, Y = best                                 # not converged: the last pass that flies the finer model
    return Refinement(result=cur, passes=passes, converged=False, states=Y, chosen=k)
