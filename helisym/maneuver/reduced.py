"""The reduced maneuver model: the rigid body with the rotor quasi-static, stitched over airspeed (issue #17).

The optimal-control grid of a maneuver needs a model whose second derivatives are cheap and whose
dynamics are not stiff. The azimuth-averaged model (:mod:`helisym.maneuver.model`) has every
state of the helicopter model, the blade modes and the inflow among them, fast compared with the
body (the regressing flap and lag modes at 10-20 rad/s against the body's 0.1-3 rad/s), and its
structured Jacobians carry no second derivatives. The reduced model keeps the body's 9 states and
the 3 positions and folds the rest in, from the same physics:

* **Quasi-static rotor.** At each steady flight ``V_i`` of a grid (level, zero sideslip) the
  averaged model's linear model is condensed onto the body states, the fast states (blade modes,
  inflow, tail-rotor and downwash states, airfoil states) following at once:
  ``A_r = A_ss - A_sf A_ff^-1 A_fs``, ``B_r = B_s - A_sf A_ff^-1 B_f`` (the quasi-static reduction,
  the nonlinear counterpart of the seed paper's condensation, Eq. 24; Tischler and Remple, *Aircraft
  and Rotorcraft System Identification*, 2012, Ch. 11 on quasi-steady rotor models of the body
  dynamics).
* **Stitched over airspeed.** The rotor-and-airframe acceleration (the specific force and the
  angular acceleration that are not gravity, Coriolis or gyroscopic) is its steady value at the
  scheduled flight plus the condensed derivatives times the perturbations from that flight, every
  coefficient a cubic Hermite spline in the body's forward speed ``u`` across the grid (the steady
  flight's slopes along ``u`` from the linear model, so that the speed derivatives are the
  linearization's); gravity, the
  Coriolis and gyroscopic terms, the Euler kinematics and the position rates are kept exact (the
  model-stitching architecture of Tobias and Tischler, "A model stitching architecture for
  continuous full flight-envelope simulation of fixed-wing aircraft and rotorcraft from discrete-
  point linear models", US Army AMRDEC SR RDMR-AF-16-01, 2016). Outside the grid the end flight is
  the expansion point (hover covers rearward flight to first order).
* **Power** is stitched the same way from the averaged model's main-rotor shaft power plus the
  tail rotor's, condensed.

At each grid speed the reduced model is exact to first order (its steady flight and linear model
are the averaged model's, condensed); between and away from them its error is measured against the
averaged model in ``tests/maneuver/test_reduced_model.py`` and stated in ``docs/maneuver.md``. A
bias ``d`` added to every stitched row (the rotor-and-airframe acceleration, the kept rotor
states' rates, the shaft power) is the correction by which a solution is carried to a finer model
(:func:`helisym.maneuver.replay.refine`).

The state is ``x = [u, v, w, p, q, r, phi, theta, psi, x_n, y_e, z_d]`` (body velocity [m/s], body
rates [rad/s], Euler angles [rad], north-east-down position [m]); the control the blade pitch
``[theta_0, theta_1s, theta_1c, theta_t]`` [rad].
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import casadi as ca
import numpy as np

from helisym.maneuver.model import ManeuverModel, earth_velocity, equilibrium, linear_model
from helisym.model.linear import LinearModel, condense
from helisym.model.atmosphere import G0
from helisym.model.layout import Block, Layout
from helisym.model.rigid_body import euler_rates, gravity_body
from helisym.trim import FlightCondition
from helisym.trim.condition import KNOT
from helisym.trim.outputs import hub_loads

__all__ = ["ReducedModel", "reduced_model", "REDUCED_STATES", "REDUCED_OUTPUTS", "DEFAULT_GRID_KN"]

#: The reduced model's states.
REDUCED_STATES = Layout([Block("velocity", ("u", "v", "w"), "m/s", "velocity"),
                         Block("rates", ("p", "q", "r"), "rad/s", "rates"),
                         Block("attitude", ("phi", "theta", "psi"), "rad", "attitude"),
                         Block("position", ("x_n", "y_e", "z_d"), "m", "position")])
#: Named outputs of :attr:`ReducedModel.outputs` (SI): total shaft power [W] (main and tail
#: rotor), load factor along the body z axis [1] (``-a_z / g`` of the specific force), airspeed
#: [m/s], height above the start [m] (``-z_d``), ground speed [m/s], flight-path angle [rad].
REDUCED_OUTPUTS = ("power", "load_factor", "airspeed", "height", "ground_speed", "flight_path_angle")
#: Default airspeed grid of the stitching [kn].
DEFAULT_GRID_KN = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0)

_BODY = 9                      # u v w p q r phi theta psi
_PERT = (0, 1, 2, 3, 4, 5, 6, 7)  # perturbation columns of the stitched part: velocity, rates, roll, pitch


@dataclass(frozen=True, eq=False)
class ReducedModel:
    """The quasi-static, airspeed-stitched body model (module docstring).

    Attributes
    ----------
    f : casadi.Function
        ``f(x, u, d) -> x_dot`` (SX): ``x`` :attr:`states`, ``u`` (4) blade pitch [rad], ``d``
        (:attr:`n_bias`) bias of the rotor-and-airframe acceleration ([m/s^2] and [rad/s^2]), of
        the kept rotor states' rates and, last, of the shaft power [W].
    outputs : casadi.Function
        ``outputs(x, u, d) -> y`` (6) :data:`REDUCED_OUTPUTS`.
    accel : casadi.Function
        ``accel(x, u) -> a`` (:attr:`n_bias`): the stitched rotor-and-airframe acceleration, the
        kept rotor states' rates and the shaft power, without the bias (the rows ``d`` corrects).
    grid_kn : tuple of float
        Airspeeds of the stitching [kn].
    states : Layout
        :data:`REDUCED_STATES` followed, with ``rotor="dynamic"``, by the averaged model's rotor,
        inflow, tail and airfoil states (block ``"rotor"``, the source model's names).
    equilibria : tuple of ManeuverEquilibrium
        The averaged model's steady flights at the grid speeds.
    source : ManeuverModel
    info : dict
        ``u_grid`` (forward speed [m/s] of each grid flight), ``schedule`` (the spline data).
    """

    f: ca.Function
    outputs: ca.Function
    accel: ca.Function
    grid_kn: tuple
    equilibria: tuple
    source: ManeuverModel
    inertia: np.ndarray
    info: dict = field(default_factory=dict, repr=False)
    states: Layout = REDUCED_STATES

    @property
    def n_bias(self) -> int:
        """The size of the bias ``d``: the 6 body accelerations, the rates of the rotor states kept
        and the shaft power."""
        return int(self.f.size1_in(2))

    @property
    def n_states(self) -> int:
        """12, and the rotor states kept (``rotor="dynamic"``)."""
        return self.states.size

    def trim_state(self, airspeed: float) -> tuple[np.ndarray, np.ndarray]:
        """The reduced model's level, zero-sideslip steady flight at ``airspeed`` [m/s] inside the
        grid: the scheduled reference state (12, heading and position zero) and blade pitch (4),
        from the splines (exact at the grid speeds)."""
        u0 = float(np.interp(airspeed, self.info["airspeed_grid"], self.info["u_grid"]))
        ref = np.asarray(self.info["reference"](u0), float).ravel()
        x = np.zeros(self.n_states)
        x[0:3] = ref[0:3]
        x[6:8] = ref[3:5]
        x[12:] = ref[9:]
        return x, ref[5:9].copy()

    def evaluate(self, x, u, d=None) -> np.ndarray:
        """``x_dot`` at numbers."""
        return np.asarray(self.f(x, u, np.zeros(self.n_bias) if d is None else d), float).ravel()

    def output(self, x, u, d=None) -> dict:
        """The named outputs at numbers (:data:`REDUCED_OUTPUTS`)."""
        y = np.asarray(self.outputs(x, u, np.zeros(self.n_bias) if d is None else d), float).ravel()
        return dict(zip(REDUCED_OUTPUTS, y))


def averaged_power(mm: ManeuverModel) -> ca.Function:
    """``P(x, u, p) -> [W]``: the main rotor's shaft power ``Omega <(M - r_hub x F) . z_h>`` and the
    tail rotor's, averaged over the maneuver model's azimuths (as
    :meth:`helisym.trim.system.TrimSystem.main_rotor_power` over the trim's instants)."""
    model = mm.source
    n = mm.n_azimuth
    x = ca.MX.sym("x", mm.n_states)
    u = ca.MX.sym("u", 4)
    p = ca.MX.sym("p", model.p0.size)
    y = x[:model.states.size]
    omega = mm.info["rotor_speed_rad_s"]
    if omega is None:
        from helisym.model.assembly import rotor_speed_of

        omega = rotor_speed_of(model, p)
    t_row = ca.DM(2.0 * np.pi * np.arange(n) / n).T / omega
    out = model.outputs_p.map(n, "serial")(y=ca.repmat(y, 1, n), u=ca.repmat(u, 1, n), t=t_row, p=ca.repmat(p, 1, n))
    _, m_hub, z_h = hub_loads(model, out)
    torque = ca.sum2(ca.mtimes(z_h.T, m_hub)) / n
    power = omega * torque + ca.sum2(out["tail_rotor_power"]) / n
    return ca.Function("averaged_power", [x, u, p], [power], ["x", "u", "p"], ["P"])


def _exact_terms(vel, om, att, inertia):
    """The body terms kept exact: gravity and Coriolis in the velocity rows, gyroscopic in the rate
    rows [m/s^2, rad/s^2]."""
    i_m = ca.DM(inertia)
    gyro = -ca.solve(i_m, ca.cross(om, ca.mtimes(i_m, om)))
    return ca.vertcat(gravity_body(att[0], att[1]) - ca.cross(om, vel), gyro)


def reduced_model(mm: ManeuverModel, *, grid_kn: Sequence[float] = DEFAULT_GRID_KN, rotor: str = "dynamic",
                  altitude: float | None = None, trims: Sequence[Any] | None = None) -> ReducedModel:
    """Build the reduced model of a maneuver model (module docstring).

    Parameters
    ----------
    mm : ManeuverModel
        The azimuth-averaged model whose physics is stitched.
    grid_kn : sequence of float
        Airspeeds of the stitching [kn], increasing, at least 4 (a cubic spline), from 0 (hover:
        the expansion point of low and rearward speeds).
    rotor : {"dynamic", "quasi_static"}
        ``"dynamic"``: the rotor, inflow, tail and airfoil states are kept as states of the
        reduced model, linear in their perturbations from the scheduled flight; ``"quasi_static"``:
        they are condensed (they follow the body at once), leaving the 12 body states.
    altitude : float, optional
        ISA altitude [m] of the steady flights (default the model's).
    trims : sequence of TrimResult, optional
        Harmonic-balance trims of ``mm.source`` at the grid speeds (level, zero sideslip) to start
        the equilibria from; default computed.

    Returns
    -------
    ReducedModel
    """
    grid = np.asarray(grid_kn, float)
    if grid.ndim != 1 or grid.size < 4 or np.any(np.diff(grid) <= 0) or grid[0] < 0:
        raise ValueError(f"grid_kn: got {list(grid_kn)!r}; expected at least 4 increasing airspeeds >= 0 kn")
    if rotor not in ("dynamic", "quasi_static"):
        raise ValueError(f"rotor: got {rotor!r}; expected 'dynamic' or 'quasi_static'")
    model = mm.source
    lay = model.states
    body_idx = [lay.index(n) for n in ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi")]
    n_y = lay.size
    fast = [i for i in range(n_y) if i not in body_idx]
    kept = fast if rotor == "dynamic" else []
    n_k = len(kept)
    inertia = np.asarray(model.aircraft.mass.inertia, float)
    power_fn = averaged_power(mm)
    sv, so, sa = ca.SX.sym("v", 3), ca.SX.sym("o", 3), ca.SX.sym("a", 3)
    ex = _exact_terms(sv, so, sa, inertia)
    s_all = ca.vertcat(sv, so, sa)
    ex_fn = ca.Function("exact", [s_all], [ex, ca.jacobian(ex, s_all)])
    pert = list(_PERT) + list(range(9, 9 + n_k))          # perturbation columns in [body, kept]
    rows = []
    for k, kn in enumerate(grid):
        cond = FlightCondition.from_knots(float(kn), lateral="zero_sideslip",
                                          **({} if altitude is None else {"altitude_ft": altitude / 0.3048}))
        eq = equilibrium(mm, cond, start=None if trims is None else trims[k])
        rows.append((*_grid_row(mm, eq, body_idx, kept, ex_fn, power_fn), eq))
    eqs = [r[2] for r in rows]
    data = np.asarray([r[0] for r in rows])
    n_exact = 9 + n_k + 1                                   # the steady flight and its power: exact slopes
    u_grid = data[:, 0]
    if np.any(np.diff(u_grid) <= 0):
        raise RuntimeError(f"reduced_model: the grid flights' forward speeds {u_grid} are not increasing")
    slopes = np.gradient(data, u_grid, axis=0)              # the derivative matrices: finite differences
    slopes[:, :n_exact] = np.asarray([r[1] for r in rows])
    sched = _hermite_schedule(u_grid, data, slopes)
    n_x = 12 + n_k
    n_r, n_p = 6 + n_k, len(pert)
    n_ref = 9 + n_k
    x = ca.SX.sym("x", n_x)
    u = ca.SX.sym("u", 4)
    d = ca.SX.sym("d", n_r + 1)                               # the bias of every stitched row
    vel, om, att, xk = x[0:3], x[3:6], x[6:9], x[12:]
    sigma = ca.fmin(ca.fmax(x[0], float(u_grid[0])), float(u_grid[-1]))
    c = sched(sigma)
    o = 0
    ref = c[o:o + n_ref]; o += n_ref
    P0 = c[o]; o += 1
    Ja = ca.reshape(c[o:o + n_r * n_p], n_p, n_r).T; o += n_r * n_p       # the data row-major
    Ju = ca.reshape(c[o:o + n_r * 4], 4, n_r).T; o += n_r * 4
    Jp = c[o:o + n_p]; o += n_p
    Jpu = c[o:o + 4]; o += 4
    ds = ca.vertcat(vel - ref[0:3], om, att[0] - ref[3], att[1] - ref[4], xk - ref[9:])
    # the steady flight's rotor-and-airframe acceleration balances gravity (its rates vanish)
    a0 = ca.vertcat(-_exact_terms(ref[0:3], ca.DM.zeros(3), ca.vertcat(ref[3], ref[4], 0.0), inertia), ca.DM.zeros(n_k))
    du = u - ref[5:9]
    a = a0 + ca.mtimes(Ja, ds) + ca.mtimes(Ju, du)            # (6 + n_k): body accelerations, fast rates
    body = _exact_terms(vel, om, att, inertia) + a[0:6] + d[0:6]
    v_e = earth_velocity(vel, att)
    xdot = ca.vertcat(body, euler_rates(att[0], att[1], om[0], om[1], om[2]), v_e, a[6:n_r] + d[6:n_r])
    power = P0 + ca.dot(Jp, ds) + ca.dot(Jpu, du)
    a = ca.vertcat(a, power)
    g_speed = ca.sqrt(v_e[0] ** 2 + v_e[1] ** 2 + 1e-12)
    speed = ca.sqrt(ca.sumsqr(vel) + 1e-12)                   # smooth at rest (its derivatives finite)
    outs = ca.vertcat(a[n_r] + d[n_r], -(a[2] + d[2]) / G0, speed, -x[11], g_speed, ca.atan2(-v_e[2], g_speed))
    f = ca.Function("reduced_f", [x, u, d], [xdot], ["x", "u", "d"], ["x_dot"])
    outputs = ca.Function("reduced_outputs", [x, u, d], [outs], ["x", "u", "d"], ["y"])
    accel = ca.Function("reduced_accel", [x, u], [a], ["x", "u"], ["a"])
    s_sym = ca.SX.sym("s")
    reference = ca.Function("reduced_reference", [s_sym], [sched(s_sym)[0:n_ref]])
    states = Layout(list(REDUCED_STATES.blocks) + ([Block("rotor", tuple(lay.names[i] for i in kept),
                                                                 tuple(lay.units[i] for i in kept), "rotor")]
                                                   if n_k else []))
    return ReducedModel(f=f, outputs=outputs, accel=accel, grid_kn=tuple(float(v) for v in grid),
                        equilibria=tuple(eqs), source=mm, inertia=inertia, states=states,
                        info={"u_grid": u_grid, "airspeed_grid": grid * KNOT, "reference": reference,
                              "data": data, "body_index": body_idx, "kept_index": kept, "rotor": rotor})


def quasi_static(A, B, C, D, rest):
    """``(A, B, C, D)`` with the states ``rest`` (indices) held quasi-static: the matrices of
    :func:`helisym.model.linear.condense` (the kept states in their order); unchanged if ``rest``
    is empty."""
    if len(rest) == 0:
        return A, B, C, D
    n, m = np.shape(B)
    lm = LinearModel.from_matrices(A, B, C, D, states=[f"x{i}" for i in range(n)], inputs=[f"u{j}" for j in range(m)])
    r = condense(lm, list(rest))
    return r.A, r.B, r.C, r.D


def _grid_row(mm, eq, body_idx, kept, ex_fn, power_fn):
    """The stitched model's data at one steady flight ``eq`` and their slopes along ``u``: the
    reference flight (body velocity, roll, pitch, blade pitch, kept rotor states), its power, the
    rotor-and-airframe derivatives (the rows of the body accelerations and the kept states; the
    rest condensed), the power derivatives."""
    lay = mm.source.states
    n_y = lay.size
    fast = [i for i in range(n_y) if i not in body_idx]
    A, B = linear_model(mm, eq)
    rest = [i for i in fast if i not in kept]
    pert = list(_PERT) + list(range(9, 9 + len(kept)))     # perturbation columns in [body, kept]
    xs, us = ca.MX.sym("x", mm.n_states), ca.MX.sym("u", 4)
    P = power_fn(xs, us, ca.DM(eq.p))
    P0, dPx, dPu = (np.asarray(v, float).ravel() for v in
                    ca.Function("pj", [xs, us], [P, ca.jacobian(P, xs), ca.jacobian(P, us)])(eq.x, eq.u))
    dPx = dPx[:n_y]
    # the rest condensed (quasi-static), the power its output
    Ar, Br, dPs, dPu_r = quasi_static(A, B, dPx[None, :], dPu[None, :], rest)
    dPs, dPu_r = dPs.ravel(), dPu_r.ravel()
    s0 = eq.x[body_idx]
    _, de0 = (np.asarray(v, float) for v in ex_fn(s0))
    J = Ar.copy()
    J[0:6, 0:9] -= de0                                      # the rotor-and-airframe part of the body rows
    J = np.delete(J, [6, 7, 8], axis=0)                     # the Euler rows are exact
    slope_y, slope_u = _steady_slope(A, B, eq.x[:n_y], lay)
    r0 = np.concatenate([s0[0:3], s0[6:8], eq.u, eq.x[kept]])
    slope_r = np.concatenate([slope_y[body_idx][0:3], slope_y[body_idx][6:8], slope_u, slope_y[kept]])
    slope_p = float(dPx @ slope_y + dPu @ slope_u)
    data = np.concatenate([r0, [float(P0[0])], J[:, pert].ravel(), np.delete(Br, [6, 7, 8], axis=0).ravel(),
                           dPs[pert], dPu_r])
    return data, np.concatenate([slope_r, [slope_p]])


def _steady_slope(A, B, y0, lay):
    """The derivative of the level, zero-sideslip steady flight along the forward speed ``u``:
    ``dy/du`` (the state, ``du = 1``, ``dv = 0``, no rates, heading fixed) and ``dtheta/du`` (blade
    pitch), from the linear model ``A``, ``B`` at the steady flight ``y0`` (implicit-function
    theorem on ``f(y, theta) = 0`` with the climb rate held at zero)."""
    n = lay.size
    iu, iv, iw = (lay.index(k) for k in ("u", "v", "w"))
    iphi, ith, ipsi = (lay.index(k) for k in ("phi", "theta", "psi"))
    rates = [lay.index(k) for k in ("p", "q", "r")]
    fixed = [iu, iv, ipsi] + rates
    free = [i for i in range(n) if i not in fixed]
    rows = [i for i in range(n) if i not in (iphi, ith, ipsi)]          # the Euler rows vanish with the rates
    phi, th = y0[iphi], y0[ith]
    vel = y0[[iu, iv, iw]]
    # the climb rate -v_down = sin(th) u - sin(phi) cos(th) v - cos(phi) cos(th) w, linearized
    climb = np.zeros(n)
    climb[iu], climb[iv], climb[iw] = np.sin(th), -np.sin(phi) * np.cos(th), -np.cos(phi) * np.cos(th)
    climb[ith] = np.cos(th) * vel[0] + np.sin(phi) * np.sin(th) * vel[1] + np.cos(phi) * np.sin(th) * vel[2]
    climb[iphi] = -np.cos(phi) * np.cos(th) * vel[1] + np.sin(phi) * np.cos(th) * vel[2]
    M = np.vstack([np.hstack([A[np.ix_(rows, free)], B[rows]]), np.concatenate([climb[free], np.zeros(4)])])
    rhs = -np.concatenate([A[rows, iu], [climb[iu]]])
    sol = np.linalg.solve(M, rhs)
    dy = np.zeros(n)
    dy[iu] = 1.0
    dy[free] = sol[:len(free)]
    return dy, sol[len(free):]


def _hermite_schedule(knots: np.ndarray, data: np.ndarray, slopes: np.ndarray) -> ca.Function:
    """``sigma -> c`` (m): the cubic Hermite spline through ``data`` (n_knots, m) with ``slopes``
    at ``knots``, as an SX expression (linear in the data: one cubic per interval, selected by
    comparisons), C1 in ``sigma``."""
    n = knots.size
    s = ca.SX.sym("s")
    bv, bm = ca.SX.zeros(n, 1), ca.SX.zeros(n, 1)
    for j in range(n - 1):                                          # n - 1 intervals (few)
        inside = (s >= knots[j]) if j > 0 else ca.SX(1)
        if j < n - 2:
            inside = inside * (s < knots[j + 1])
        dx = float(knots[j + 1] - knots[j])
        tt = (s - knots[j]) / dx
        h00, h10 = 2 * tt ** 3 - 3 * tt ** 2 + 1, tt ** 3 - 2 * tt ** 2 + tt
        h01, h11 = -2 * tt ** 3 + 3 * tt ** 2, tt ** 3 - tt ** 2
        bv[j] += inside * h00
        bv[j + 1] += inside * h01
        bm[j] += inside * h10 * dx
        bm[j + 1] += inside * h11 * dx
    c = ca.mtimes(ca.DM(data).T, bv) + ca.mtimes(ca.DM(slopes).T, bm)
    return ca.Function("schedule", [s], [c])
