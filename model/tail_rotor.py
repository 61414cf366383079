"""Tail rotor: closed-form (Bailey-type) thrust and torque with a first-order dynamic inflow state.

The model follows the tail rotor of GenHel (Howlett, NASA CR-166309, 1981) and of Talbot et al.
(NASA TM-84281, 1982), which use Bailey's closed-form integration of blade-element theory
(Bailey, NACA Rep. 716, 1941): a rotor of ``N`` blades with linear twist, uniform inflow,
tip loss (no lift outboard of ``B R``, profile drag over the whole blade), quasi-steady coning and
pitch-flap coupling ``delta_3``. Everything is azimuth-averaged in closed form, so the Function is
a handful of polynomial expressions (no loops, no quadrature). The derivation and the checks are in
``docs/airframe.md`` Sec. 1; the equation numbers below refer to it.

Frames. The hub (tail-rotor) axes are x_t = body x, z_t = minus the thrust direction, y_t = z_t x
x_t. The thrust points to starboard, tilted up by the cant angle ``Gamma``::

    n_T = (0, cos Gamma, -sin Gamma)                                           (T1)

The hub moves relative to the air with ``v_h = v_b + omega_b x r_h - v_air`` (``r_h`` from
``TailRotor.hub_station``; ``v_air`` is an optional interference/gust velocity). Its components in
hub axes over ``Omega R`` are ``(mu_x, mu_y, mu_z)``, ``mu^2 = mu_x^2 + mu_y^2``, and the inflow
ratio through the disk, positive against the thrust (GenHel sign), is ``lambda = mu_z - lambda_t``
with ``lambda_t`` the induced inflow (the state, positive along -n_T).

Blade element with ``U_T = r + mu sin psi``, ``U_P = -lambda + mu beta_0 cos psi``,
``theta(r) = theta_e + theta_tw r`` (root reference), lift slope ``a``, solidity ``sigma``:

- thrust (T2): ``C_T = (a sigma / 2) [lambda t_l + theta_e t_th + theta_tw t_tw]`` with
  ``t_l = B^2/2 + mu^2/4``, ``t_th = B^3/3 + B mu^2 / 2``, ``t_tw = B^4/4 + B^2 mu^2 / 4``; the
  ``mu^2/4`` of ``t_l`` is Bailey's reverse-flow term, the reverse-flow terms of order ``mu^3`` and
  ``mu^4`` are neglected as in GenHel;
- coning (T3), quasi-steady, flap frequency 1/rev:
  ``beta_0 = gamma [theta_e c_th + theta_tw c_tw + lambda c_l]``, ``c_th = B^4/8 + mu^2 B^2/8``,
  ``c_tw = B^5/10 + mu^2 B^3/12``, ``c_l = B^3/6``, Lock number ``gamma = rho a c R^4 / I_beta``;
- delta-3 (T4): ``theta_e = theta_t - tan(delta_3) beta_0``, solved in closed form
  ``theta_e = [theta_t - k gamma (theta_tw c_tw + lambda c_l)] / (1 + k gamma c_th)``, k = tan d3;
- torque (T5): ``C_Q = (sigma/2) { -a [lambda (theta_e B^3/3 + theta_tw B^4/4) + (lambda^2 +
  mu^2 beta_0^2 / 2) B^2 / 2] + D(theta_e, theta_tw, lambda, mu, beta_0) }`` with the profile term
  ``D`` from ``c_d = d0 + d1 alpha + d2 alpha^2`` over the whole blade (see :func:`torque_coefficient`);
- momentum inflow and dynamic inflow (T6):
  ``lambda_t_dot = (C_T / (2 V_T) - lambda_t) / tau``, ``V_T = sqrt(mu^2 + lambda^2 + eps^2)``,
  whose equilibrium is Glauert's momentum inflow ``C_T = 2 lambda_t V_T`` (hover:
  ``C_T = 2 lambda_t^2``). This is the Pitt-Peters first-order form; ``tau`` is
  ``TailRotor.inflow_time_constant`` (the Pitt-Peters apparent-mass value
  ``4 / (3 pi Omega V_T)`` is 0.045 s at the UH-60A hover thrust). ``eps`` = :data:`VT_FLOOR`
  keeps the hover/zero-thrust point finite;
- fin blockage (T7): the force on the airframe is ``k_b T n_T`` with
  ``k_b = 1 - b soft_floor(1 - (V_e / V_b)^2, 0, 0.1)`` (GenHel: ``1 - b (1 - (V/V_b)^2)`` below
  ``V_b`` = 30 kn, 1 above), ``V_e = mu Omega R`` the edgewise speed; the inflow is that of the
  unblocked rotor;
- loads (T8): ``F = k_b T n_T``, ``M = r_h x F - s Q n_T`` (torque reaction; ``s = +1`` for a rotor
  turning with the top blade aft, ``-1`` for top blade forward), ``P = Q Omega``.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from helisym.model.layout import Block, Layout
from helisym.model.symbolic import soft_floor

__all__ = [
    "LAYOUT", "VT_FLOOR", "tail_rotor_axes", "thrust_coefficients", "coning_coefficients",
    "effective_pitch", "thrust_coefficient", "torque_coefficient", "lock_number",
    "blockage_factor", "hover_inflow", "build_tail_rotor",
]

#: Layout of the tail-rotor inflow state (seed paper: one of the three "other" states of y_O).
LAYOUT = Layout([Block("tail_rotor_inflow", ("lambda_t",), "1", "other")])

#: Floor on the momentum mass-flow parameter V_T (nondimensional, ~0.2 m/s on the UH-60A).
VT_FLOOR = 1e-3

_BLOCKAGE_BAND = 0.1


def tail_rotor_axes(cant) -> np.ndarray:
    """Rows: hub axes ``(x_t, y_t, z_t)`` in body axes; the thrust is along ``-z_t`` (T1).

    ``cant`` [rad] a float (numpy array) or a CasADi symbol (SX matrix, the cant design offset)."""
    if isinstance(cant, (ca.SX, ca.MX)):
        c, s = ca.cos(cant), ca.sin(cant)
        return ca.vertcat(ca.horzcat(1.0, 0.0, 0.0), ca.horzcat(0.0, s, c), ca.horzcat(0.0, -c, s))
    c, s = math.cos(cant), math.sin(cant)
    return np.array([[1.0, 0.0, 0.0], [0.0, s, c], [0.0, -c, s]])


def thrust_coefficients(mu2, tip_loss: float):
    """Bailey's thrust integrals ``(t_l, t_th, t_tw)`` (T2) for advance ratio squared ``mu2``."""
    b = tip_loss
    return b**2 / 2 + mu2 / 4, b**3 / 3 + b * mu2 / 2, b**4 / 4 + b**2 * mu2 / 4


def coning_coefficients(mu2, tip_loss: float):
    """Coning integrals ``(c_th, c_tw, c_l)`` (T3): ``beta_0 = gamma (theta c_th + theta_tw c_tw + lambda c_l)``."""
    b = tip_loss
    return b**4 / 8 + mu2 * b**2 / 8, b**5 / 10 + mu2 * b**3 / 12, b**3 / 6


def lock_number(rho, tail_rotor) -> float:
    """Lock number ``gamma = rho a c R^4 / I_beta`` [-]."""
    tr = tail_rotor
    return rho * tr.lift_slope * tr.chord * tr.radius**4 / tr.flap_inertia


def effective_pitch(theta_t, theta_tw, lam, mu2, tip_loss: float, gamma, tan_delta3):
    """Root pitch after delta-3 coupling and the coning it sees, ``(theta_e, beta_0)`` (T3, T4) [rad]."""
    c_th, c_tw, c_l = coning_coefficients(mu2, tip_loss)
    k = tan_delta3
    theta_e = (theta_t - k * gamma * (theta_tw * c_tw + lam * c_l)) / (1.0 + k * gamma * c_th)
    beta_0 = gamma * (theta_e * c_th + theta_tw * c_tw + lam * c_l)
    return theta_e, beta_0


def thrust_coefficient(theta_e, theta_tw, lam, mu2, tip_loss: float, lift_slope: float, solidity: float):
    """``C_T = T / (rho pi R^2 (Omega R)^2)`` (T2)."""
    t_l, t_th, t_tw = thrust_coefficients(mu2, tip_loss)
    return 0.5 * lift_slope * solidity * (lam * t_l + theta_e * t_th + theta_tw * t_tw)


def torque_coefficient(theta_e, theta_tw, lam, mu2, beta_0, tip_loss: float, lift_slope: float,
                       solidity: float, drag_coefficients):
    """``C_Q = Q / (rho pi R^3 (Omega R)^2)`` (T5), induced plus profile.

    Azimuth averages of the blade-element integrand ``r (c_l U_P U_T + c_d U_T^2)`` with
    ``c_l = a alpha``, ``alpha = theta - U_P / U_T``, ``c_d = d0 + d1 alpha + d2 alpha^2``:
    ``<U_T^2> = r^2 + mu^2/2``, ``<U_P U_T> = -lambda r``, ``<U_P^2> = lambda^2 + mu^2 beta_0^2/2``.
    Lift from 0 to ``B``, profile drag from 0 to 1::

        C_Q = sigma/2 { -a [lambda (th B^3/3 + tw B^4/4) + P2 B^2/2]
                        + d0 (1 + mu^2)/4
                        + d1 [th (1 + mu^2)/4 + tw (1/5 + mu^2/6) + lambda/3]
                        + d2 [th^2 (1 + mu^2)/4 + 2 th tw (1/5 + mu^2/6) + tw^2 (1/6 + mu^2/8)
                              + 2 lambda (th/3 + tw/4) + P2/2] },   P2 = lambda^2 + mu^2 beta_0^2/2

    (``th = theta_e``, ``tw = theta_tw``). In hover the induced part is ``-lambda C_T``.
    """
    b, a = tip_loss, lift_slope
    d0, d1, d2 = drag_coefficients
    th, tw = theta_e, theta_tw
    p2 = lam * lam + 0.5 * mu2 * beta_0 * beta_0
    induced = -a * (lam * (th * b**3 / 3 + tw * b**4 / 4) + p2 * b**2 / 2)
    g1, g2, g3 = (1 + mu2) / 4, 1.0 / 5 + mu2 / 6, 1.0 / 6 + mu2 / 8
    profile = (d0 * g1 + d1 * (th * g1 + tw * g2 + lam / 3)
               + d2 * (th * th * g1 + 2 * th * tw * g2 + tw * tw * g3 + 2 * lam * (th / 3 + tw / 4) + p2 / 2))
    return 0.5 * solidity * (induced + profile)


def blockage_factor(mu2, tip_speed: float, blockage: float, fade_speed: float):
    """Fin-blockage factor ``k_b`` (T7): ``1 - b`` in hover, rising as ``V^2`` to exactly 1 at ``fade_speed``."""
    x2 = mu2 * (tip_speed / fade_speed) ** 2
    return 1.0 - blockage * soft_floor(1.0 - x2, 0.0, _BLOCKAGE_BAND)


def hover_inflow(theta_e, theta_tw, tip_loss: float, lift_slope: float, solidity: float) -> float:
    """Closed-form hover induced inflow of blade-element-momentum theory [-].

    With ``lambda = -lambda_t`` in (T2) and ``C_T = 2 lambda_t^2``:
    ``2 l^2 + G B^2/2 l - G (theta_e B^3/3 + theta_tw B^4/4) = 0``, ``G = a sigma / 2``.
    """
    g = 0.5 * lift_slope * solidity
    b = tip_loss
    c = g * (theta_e * b**3 / 3 + theta_tw * b**4 / 4)
    p = g * b**2 / 2
    return (-p + math.sqrt(p * p + 8.0 * c)) / 4.0


def build_tail_rotor(aircraft, *, name: str = "tail_rotor", cant_offset: bool = False,
                     speed_ratio: bool = False) -> ca.Function:
    """Build the tail-rotor Function (equations T1-T8 of the module docstring).

    Parameters
    ----------
    aircraft : Aircraft
        Uses ``tail_rotor`` (geometry, aerodynamics, delta-3, cant, blockage, inflow time
        constant, rotation sense) and the CG (``mass.cg_station``).
    name : str
        Name of the Function.
    cant_offset : bool
        Add the last input ``d_cant`` [rad], an offset added to ``tail_rotor.cant`` (thrust axis
        tilted further up for positive values): a design parameter of
        :func:`helisym.model.assembly.build_model` (``design=("tail_rotor_cant",)``). Default
        ``False``: the Function has exactly the inputs below.
    speed_ratio : bool
        Add the last input ``speed_ratio`` [-]: the rotor turns at ``speed_ratio`` times
        ``tail_rotor.rotor_speed`` (geared to the main rotor, whose speed is then a design
        parameter, ``design=("rotor_speed",)``). Default ``False``.

    Returns
    -------
    casadi.Function
        Inputs:

        - ``v_b`` (3): CG velocity relative to the air mass, body axes [m/s];
        - ``omega_b`` (3): body angular rates [rad/s];
        - ``rho``: air density [kg/m^3];
        - ``theta_t``: the controls' tail-rotor pitch [rad]; the blade root pitch is
          ``theta_t + TailRotor.pitch_bias`` (GenHel's rigging bias BIASTR, 5 deg on the UH-60A);
        - ``lambda_t``: induced-inflow state, over ``Omega R``, positive against the thrust [-]
          (:data:`LAYOUT`);
        - ``v_air_b`` (3): extra air velocity at the hub (wake interference, gusts), body axes [m/s].

        Outputs: ``thrust`` (rotor thrust T [N], before fin blockage), ``torque`` [N m],
        ``power`` [W], ``force_b`` (3, [N]) and ``moment_b`` (3, about the CG [N m]) in body axes,
        ``lambda_t_dot`` [1/s]; diagnostics ``C_T``, ``C_Q``, ``mu`` (edgewise advance ratio,
        ``sqrt(mu^2 + 1e-12)`` so that its derivative is finite in hover), ``lambda`` (total inflow
        ratio), ``theta_e`` (effective root pitch [rad]), ``beta_0`` (coning [rad]),
        ``k_block`` (blockage factor), ``v_hub_b`` (hub velocity relative to the air [m/s]).
    """
    tr = aircraft.tail_rotor
    r_h = aircraft.body_position(tr.hub_station)
    d_cant = ca.SX.sym("d_cant") if cant_offset else None
    axes = tail_rotor_axes(tr.cant + d_cant) if cant_offset else tail_rotor_axes(tr.cant)
    n_t = -axes[2, :].T if cant_offset else -axes[2]
    ratio = ca.SX.sym("speed_ratio") if speed_ratio else 1.0
    omega_t = tr.rotor_speed * ratio
    omega_r = omega_t * tr.radius
    area = math.pi * tr.radius**2
    sigma = tr.solidity
    sense = 1.0 if tr.rotation == "top_aft" else -1.0

    v_b = ca.SX.sym("v_b", 3)
    om = ca.SX.sym("omega_b", 3)
    rho = ca.SX.sym("rho")
    theta_t = ca.SX.sym("theta_t")
    lam_t = ca.SX.sym("lambda_t")
    v_air = ca.SX.sym("v_air_b", 3)

    v_h = v_b + ca.cross(om, ca.DM(r_h)) - v_air
    mu_vec = ca.mtimes(axes if cant_offset else ca.DM(axes), v_h) / omega_r
    mu2 = mu_vec[0] ** 2 + mu_vec[1] ** 2
    lam = mu_vec[2] - lam_t
    gamma = lock_number(rho, tr)
    theta_e, beta_0 = effective_pitch(theta_t + tr.pitch_bias, tr.twist, lam, mu2, tr.tip_loss, gamma,
                                      math.tan(tr.delta3))
    c_t = thrust_coefficient(theta_e, tr.twist, lam, mu2, tr.tip_loss, tr.lift_slope, sigma)
    c_q = torque_coefficient(theta_e, tr.twist, lam, mu2, beta_0, tr.tip_loss, tr.lift_slope, sigma,
                             tr.drag_coefficients)
    v_t = ca.sqrt(mu2 + lam * lam + VT_FLOOR**2)
    lam_dot = (c_t / (2.0 * v_t) - lam_t) / tr.inflow_time_constant
    thrust = rho * area * omega_r**2 * c_t
    torque = rho * area * omega_r**2 * tr.radius * c_q
    power = torque * omega_t
    k_b = blockage_factor(mu2, omega_r, tr.blockage, tr.blockage_fade_speed)
    n_t = n_t if cant_offset else ca.DM(n_t)
    force = k_b * thrust * n_t
    moment = ca.cross(ca.DM(r_h), force) - sense * torque * n_t
    return ca.Function(
        name, [v_b, om, rho, theta_t, lam_t, v_air] + ([d_cant] if cant_offset else [])
        + ([ratio] if speed_ratio else []),
        [thrust, torque, power, force, moment, lam_dot, c_t, c_q, ca.sqrt(mu2 + 1e-12), lam, theta_e, beta_0, k_b, v_h],
        ["v_b", "omega_b", "rho", "theta_t", "lambda_t", "v_air_b"] + (["d_cant"] if cant_offset else [])
        + (["speed_ratio"] if speed_ratio else []),
        ["thrust", "torque", "power", "force_b", "moment_b", "lambda_t_dot", "C_T", "C_Q", "mu",
         "lambda", "theta_e", "beta_0", "k_block", "v_hub_b"])
