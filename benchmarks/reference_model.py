"""A minimal helicopter right-hand side of the default model's size: the benchmark's reference.

Not a model for use: a same-size, same-structure yardstick for the cost of ``f`` and ``df/dy``
(issue #13). Its state vector has the default model's 218 states in the same groups -- 9 rigid-body
states, 5 blade modes in 4 multiblade coordinates with their rates (40), 6 inflow states,
8 unsteady airfoil states at 5 stations on each of 4 blades (160), 3 tail states -- and it does
the work every such model must do, written the cheapest way a careful author would write it:

- per blade (one SX Function, mapped over the blades): modal structure as precomputed modal
  tensors (linear stiffness and centrifugal terms, one quadratic coupling tensor, Coriolis),
  the blade-element kinematics at 32 stations from constant mode-shape matrices, attached-flow
  thin-airfoil lift with the unsteady states interpolated from 5 to 32 stations by a constant
  matrix, the eight-state attached-flow dynamics at the 5 stations, generalized forces, hub loads
  and the inflow forcing;
- around it: the multiblade transformation (cos/sin of the azimuth), a 6-state finite-state
  inflow, a rigid body in Euler angles, a first-order tail-rotor inflow and two tail lags.

The numbers are plausible for a UH-60A-class rotor but nothing is fitted: the reference answers
"what does a right-hand side of this size and structure cost", not "what does the helicopter do".
"""
from __future__ import annotations

import casadi as ca
import numpy as np

N_BLADES, N_MODES, N_STATIONS, N_UNSTEADY, N_INFLOW = 4, 5, 32, 5, 6
N_STATES = 9 + 2 * N_BLADES * N_MODES + N_INFLOW + 8 * N_UNSTEADY * N_BLADES + 3   # 218
OMEGA, RADIUS, CHORD, RHO = 27.0, 8.18, 0.53, 1.05


def _constants(seed: int = 0) -> dict:
    """Mode shapes, modal tensors and interpolation matrices (fixed, reproducible)."""
    rng = np.random.default_rng(seed)
    r = np.linspace(0.2, 1.0, N_STATIONS)
    ru = np.linspace(0.4, 0.95, N_UNSTEADY)
    shapes = np.stack([np.sin((k + 0.5) * np.pi * r / 2.0) * (1 + 0.1 * k) for k in range(N_MODES)], axis=1)
    interp = np.zeros((N_STATIONS, N_UNSTEADY))                 # piecewise-linear 5 -> 32 stations
    for i, x in enumerate(r):
        j = int(np.clip(np.searchsorted(ru, x) - 1, 0, N_UNSTEADY - 2))
        a = np.clip((x - ru[j]) / (ru[j + 1] - ru[j]), 0.0, 1.0)
        interp[i, j], interp[i, j + 1] = 1 - a, a
    return {"r": r, "shapes": shapes, "slopes": np.gradient(shapes, r, axis=0), "interp": interp,
            "k_lin": np.diag([0.7, 1.05, 2.8, 4.6, 5.2]) ** 2 * OMEGA ** 2,
            "k_quad": 0.05 * OMEGA ** 2 * rng.normal(size=(N_MODES, N_MODES * N_MODES)),
            "coriolis": 0.1 * OMEGA * rng.normal(size=(N_MODES, N_MODES)),
            "twist": np.radians(-18.0) * (r - 0.75), "dr": np.full(N_STATIONS, 0.8 * RADIUS / N_STATIONS),
            "ln_a": -np.array([0.0455, 0.3, 0.2, 0.5, 0.13, 0.7, 1.0, 1.3]) * 2.0,
            "ln_b": np.array([0.165, 0.335, 0.3, 0.7, 0.1, 0.2, 0.05, 0.01]),
            "inflow_l": np.diag([1.0, 0.8, 0.8, 0.6, 0.5, 0.5]),
            "inflow_forcing": rng.normal(size=(N_INFLOW, N_STATIONS)) / N_STATIONS}


def _blade(c: dict) -> ca.Function:
    """One blade: modal accelerations, unsteady-state rates, hub loads and inflow forcing (SX)."""
    q, qd = ca.SX.sym("q", N_MODES), ca.SX.sym("qd", N_MODES)
    xu = ca.SX.sym("xu", 8 * N_UNSTEADY)
    psi, theta = ca.SX.sym("psi"), ca.SX.sym("theta")
    vel, omg, lam = ca.SX.sym("vel", 3), ca.SX.sym("omg", 3), ca.SX.sym("lam", N_INFLOW)
    r, sh, sl = ca.DM(c["r"]), ca.DM(c["shapes"]), ca.DM(c["slopes"])
    w, wd = ca.mtimes(sh, q), ca.mtimes(sh, qd)
    beta = ca.mtimes(sl, q)
    cs, sn = ca.cos(psi), ca.sin(psi)
    u_t = OMEGA * RADIUS * r + vel[0] * sn + vel[1] * cs + omg[2] * RADIUS * r
    lam_i = lam[0] + lam[1] * r * cs + lam[2] * r * sn
    u_p = (lam_i + 0.05) * OMEGA * RADIUS + wd + vel[0] * beta * cs - vel[2] + (omg[0] * sn - omg[1] * cs) * RADIUS * r
    alpha_qs = theta + ca.DM(c["twist"]) - ca.atan2(u_p, u_t)
    x = ca.reshape(xu, 8, N_UNSTEADY)
    x_st = ca.mtimes(x, ca.DM(c["interp"]).T)                   # (8, 32) at the aerodynamic stations
    alpha_e = alpha_qs * (1 - 0.165 - 0.335) + ca.sum1(x_st[0:2, :]).T
    speed2 = u_t ** 2 + u_p ** 2
    lift = 0.5 * RHO * CHORD * ca.DM(c["dr"]) * speed2 * (2 * np.pi * alpha_e + 0.1 * ca.sum1(x_st[2:8, :]).T)
    drag = 0.5 * RHO * CHORD * ca.DM(c["dr"]) * speed2 * (0.009 + 0.5 * alpha_e ** 2)
    f_z = lift * u_t / ca.sqrt(speed2) - drag * u_p / ca.sqrt(speed2)
    gen = ca.mtimes(sh.T, f_z)
    acc = (gen - ca.mtimes(ca.DM(c["k_lin"]), q) - ca.mtimes(ca.DM(c["k_quad"]), ca.kron(q, q))
           - ca.mtimes(ca.DM(c["coriolis"]), qd) * ca.dot(q, q))
    # eight attached-flow states per unsteady station, driven by the station's alpha and speed
    idx = [int(np.argmin(np.abs(c["r"] - x0))) for x0 in np.linspace(0.4, 0.95, N_UNSTEADY)]
    v_u = ca.sqrt(speed2[idx])
    a_u = alpha_qs[idx]
    xdot = (ca.repmat(ca.DM(c["ln_a"]), 1, N_UNSTEADY) * x * ca.repmat(2 * v_u.T / CHORD, 8, 1)
            + ca.mtimes(ca.DM(c["ln_b"]), (a_u * 2 * v_u / CHORD).T))
    hub = ca.vertcat(ca.sum1(f_z), ca.sum1(f_z * r) * RADIUS * cs, ca.sum1(f_z * r) * RADIUS * sn,
                     ca.sum1(drag * r) * RADIUS, ca.sum1(drag) * cs, ca.sum1(drag) * sn)
    tau = ca.mtimes(ca.DM(c["inflow_forcing"]), f_z) / (RHO * np.pi * RADIUS ** 2 * (OMEGA * RADIUS) ** 2)
    return ca.Function("reference_blade", [q, qd, xu, psi, theta, vel, omg, lam],
                       [acc, ca.vec(xdot), hub, tau], ["q", "qd", "xu", "psi", "theta", "vel", "omg", "lam"],
                       ["acc", "xu_dot", "hub", "tau"])


def build_reference(seed: int = 0) -> ca.Function:
    """``f(y, u, t) -> y_dot`` of the reference (SX, 218 states, 4 controls)."""
    c = _constants(seed)
    blade = _blade(c).map(N_BLADES)
    y, u, t = ca.SX.sym("y", N_STATES), ca.SX.sym("u", 4), ca.SX.sym("t")
    i = 0

    def take(n):
        nonlocal i
        i += n
        return y[i - n:i]

    vel, omg, att = take(3), take(3), take(3)
    qm, qmd = take(N_BLADES * N_MODES), take(N_BLADES * N_MODES)
    lam, xu, tail = take(N_INFLOW), take(8 * N_UNSTEADY * N_BLADES), take(3)
    ps = ca.SX(OMEGA * t) + ca.DM(2 * np.pi * np.arange(N_BLADES) / N_BLADES).T   # (1, N_b)
    cs, sn = ca.cos(ps), ca.sin(ps)
    T = ca.vertcat(ca.DM.ones(1, N_BLADES), cs, sn, ca.DM(np.array([[1.0, -1.0, 1.0, -1.0]])))   # MBC -> blades
    qb = ca.mtimes(ca.reshape(qm, N_MODES, N_BLADES), T)
    qbd = ca.mtimes(ca.reshape(qmd, N_MODES, N_BLADES), T)
    theta = u[0] + u[1] * sn + u[2] * cs
    out = blade(q=qb, qd=qbd, xu=ca.reshape(xu, 8 * N_UNSTEADY, N_BLADES), psi=ps, theta=theta,
                vel=ca.repmat(vel, 1, N_BLADES), omg=ca.repmat(omg, 1, N_BLADES), lam=ca.repmat(lam, 1, N_BLADES))
    # blades -> MBC: T^-1 = T^T diag(1/N, 2/N, 2/N, 1/N) for four blades
    acc_m = ca.mtimes(ca.mtimes(out["acc"], T.T), ca.diag(ca.DM([0.25, 0.5, 0.5, 0.25])))
    hub = ca.sum2(out["hub"])
    tau = ca.sum2(out["tau"])
    mass, inertia = 7500.0, ca.DM([5600.0, 46000.0, 41000.0])
    g = 9.81
    phi, th = att[0], att[1]
    f_b = ca.vertcat(hub[3] - 0.5 * RHO * 2.0 * vel[0] * ca.norm_2(vel), hub[4], -hub[0]) + mass * g * ca.vertcat(
        -ca.sin(th), ca.sin(phi) * ca.cos(th), ca.cos(phi) * ca.cos(th))
    vdot = f_b / mass - ca.cross(omg, vel)
    m_b = ca.vertcat(hub[1], hub[2], hub[5] + 9.5 * tail[0] * 1e4)
    wdot = (m_b - ca.cross(omg, inertia * omg)) / inertia
    attd = ca.vertcat(omg[0] + ca.tan(th) * (omg[1] * ca.sin(phi) + omg[2] * ca.cos(phi)),
                      omg[1] * ca.cos(phi) - omg[2] * ca.sin(phi),
                      (omg[1] * ca.sin(phi) + omg[2] * ca.cos(phi)) / ca.cos(th))
    v_m = ca.sqrt(ca.sumsqr(vel) / (OMEGA * RADIUS) ** 2 + lam[0] ** 2 + 1e-4)
    lamd = OMEGA * (tau - v_m * ca.mtimes(ca.DM(c["inflow_l"]), lam))
    taild = ca.vertcat(20.0 * (0.05 * u[3] - tail[0]), 5.0 * (lam[0] - tail[1]), 5.0 * (vel[1] / 60.0 - tail[2]))
    ydot = ca.vertcat(vdot, wdot, attd, qmd, ca.vec(acc_m), lamd,
                      ca.vec(out["xu_dot"]), taild)
    return ca.Function("reference_f", [y, u, t], [ydot], ["y", "u", "t"], ["y_dot"])
