"""One main-rotor blade: structural dynamics plus blade-element aerodynamics, as one residual.

:func:`build_blade` returns the CasADi Function of the reference blade that every use of the
model shares (``DESIGN.md``): the time-domain model maps it over the blades, the harmonic-balance
trim maps it over an azimuth grid, linearization differentiates it. It combines

- the nonlinear blade (inertia, gravity, elasticity, root springs and damper) of
  :mod:`helisym.model.blade_dynamics`;
- blade-element aerodynamics at ``n_aero`` stations (Gauss-Legendre points between the root
  cut-out and the tip): local velocity of the quarter-chord point from the body motion, the
  blade motion and the induced inflow, section angle of attack and Mach number in the deformed
  section's axes, loads from the quasi-steady tables (:mod:`helisym.model.airfoil`) or from the
  Leishman-Nguyen states (:mod:`helisym.model.unsteady_airfoil`), and their virtual work on the
  modal coordinates;
- the unsteady states at ``n_unsteady`` stations per blade (seed paper Eq. 11), interpolated to
  the aerodynamic stations by a natural cubic spline (a constant matrix, as in the seed paper).

Angle of attack and rates. In the deformed section axes (x along the span, y toward the leading
edge, z normal), the air velocity relative to the section has ``U_T = -w_y`` (from the leading
edge) and ``U_P = w_z``; ``alpha = atan2(U_P, U_T)`` over the full circle for the tables. The
unsteady model is driven by ``alpha_u = atan2(U_P, |U_T|)`` (plunge, inflow and body motion
included) and the pitch rate ``q = theta_dot_sec c / U``. The exact rate ``alpha_u_dot`` (the
directional derivative of ``alpha_u`` along the motion: blade accelerations, body accelerations,
inflow rates included; written in closed form from the section's angular velocity, checked
against AD) enters the deficit-state equations below, affinely; the
loads do not depend on it. The blade equations are therefore linear in ``q_ddot``, the body
accelerations and every state derivative, and the assembled model solves that linear system
exactly.

Steady limit: the same in both models. The quasi-steady and the Leishman-Nguyen stations share
their pitch-rate input ``q = s theta_dot_sec c / U``, the section's nose-up rotation rate (frame
rotation, control pitch and elastic torsion; ``_kinematics``) faded out in reverse flow with the
attached-flow weight ``s``, and the normal-force slope of the tables
(:func:`helisym.model.unsteady_airfoil.table_normal_force_slope`). The quasi-steady stations
evaluate the tables at the three-quarter-chord angle ``alpha + q/2`` and add the circulatory
pitch damping ``dC_M/dq = -C_N_alpha / 16``, which is what the Leishman-Nguyen model gives with
its states at their equilibrium (``docs/model.md``, blade-element aerodynamics;
tests/model/test_rotor_steady_limit.py). The pitch rate, not ``alpha_u_dot``, is the physical
input: the circulatory load follows the downwash at the three-quarter chord, ``U alpha + h_dot +
(c/2) theta_dot`` for a section pitching about its quarter chord (Theodorsen, NACA Report 496, 1935;
Leishman 2006, Ch. 8), and a plunge acceleration acts only through the noncirculatory response to the rate
of ``alpha``, which the Leishman-Nguyen lags of ``alpha`` carry (Leishman & Nguyen 1990). The
reported ``alpha`` stays the quarter-chord angle in both models.

Deficit states. The states carried at the unsteady stations are not the Leishman-Nguyen states
``x`` themselves but their deficits from the local attached-flow steady state,
``delta = x - P0 s (alpha_u - alpha_ref)`` (``P0`` = :data:`STEADY_PATTERN`, the states that are
lagged angles; ``s`` = :func:`attached_weight`; ``alpha_ref`` the zero-lift angle at
:data:`DEFICIT_REFERENCE_MACH`). Their equations follow from ``x_dot = -R x + R P u`` with the
inputs ``u = s (alpha_u - alpha_0(M), q)``: ``delta_dot = x_dot - P0 d(s (alpha_u - alpha_ref))/dt``,
affine in ``alpha_u_dot`` like every other rate here; outside attached flow the deficits relax to
zero at :data:`DEFICIT_RELAXATION`. At an aerodynamic station ``x = P0 s (alpha_u - alpha_ref) +
spline(delta)``: the steady part is exact locally and only the unsteady correction is
interpolated, so a station near reverse flow no longer spreads its (meaningless) states along the
span; tests/model/test_rotor_deficit_states.py checks the equivalence with the plain model.
The change of variables involves ``alpha_u`` and so the other states: setting ``delta_dot = 0``
(condensing the deficits) is not the quasi-static elimination ``x_dot = 0`` of the seed paper's
Eq. (24), it keeps the first-order lag terms ``-R^-1 P0 d(s alpha_u)/dt`` (``docs/linear.md``,
condensation).
The unsteady stations span ``[0.4 R, R]`` (:func:`aero_stations`).

Reverse flow. Where ``U_T < 0`` (retreating side inboard) the attached-flow model is meaningless;
its loads are blended smoothly into the quasi-steady full-range tables over
``36.9 < |alpha| < 60 deg`` (:func:`attached_weight`; reverse flow included), and the states'
inputs are weighted the same way. Tip loss: lift is faded out beyond ``B R`` by a smooth step (width 0.01 R); drag is kept.

Not modelled (documented simplifications): the tip sweep (20 deg from 0.93 R) and the
chordwise offset of the aerodynamic centre from the elastic axis (both at the quarter chord);
radial flow (yawed-flow independence, ``U`` excludes the spanwise component); pilot control
rates in the blade pitch rate.

Graph structure (what keeps ``f`` and its derivatives cheap). The blade is an MX Function over
SX kernels, each ``map``-ped over its stations: one structural point
(:func:`helisym.model.blade_dynamics.build_point_kernels`), one blade-element station and one
unsteady station per airfoil blend (stations are grouped by the sections that carry weight
there, so a station evaluates one section's tables, not both). The kernels work in the
rotating frame (the hub motion enters once per blade, :func:`~helisym.model.blade_dynamics.frame_terms`)
and in local section coordinates (the modal expansion is a set of constant matrices,
:class:`~helisym.model.blade_dynamics.ModalProjection`), so they depend neither on the azimuth
nor on the number of modes. Three Functions are built from the same kernels
(:func:`build_blade_functions`): the blade at given rates; its split into value at zero rates and
exact rate Jacobian, from the kernels' own sensitivities (mass blocks per point, the rank-one
``alpha_u_dot`` dependence per station) instead of differentiating the blade; and the blade's
Jacobian with respect to all its inputs by a structured chain rule over the kernels' Jacobians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from helisym.model import airfoil as _airfoil
from helisym.model import unsteady_airfoil as _ua
from helisym.model.blade_dynamics import (BeamPoints, ModalProjection, block_diagonal, build_point_kernels, modal_mass,
                                          axial_remainder, foreshortening, frame_terms, hub_frame, hub_load_map, hub_loads,
                                          local_pose, root_loads, section_rates)
from helisym.model.symbolic import smooth_abs, smooth_step, smootherstep, sum_of_products

__all__ = ["AeroStations", "BladeFunctions", "aero_stations", "spline_matrix", "build_blade", "build_blade_functions",
           "affine_blade", "jacobian_split", "pitch_at_azimuth", "AERO_MODELS", "RATE_INPUTS", "AFFINE_OUTPUTS"]

AERO_MODELS = ("quasi_steady", "unsteady")
#: Which Leishman-Nguyen states are lagged angles of ``alpha`` (steady value ``alpha - alpha_0``):
#: 1 at :data:`helisym.model.unsteady_airfoil.ANGLE_STATES` of the section layout, 0 at the rate lags.
STEADY_PATTERN = ca.DM([1.0 if n in _ua.ANGLE_STATES else 0.0 for n in _ua.STATE_LAYOUT.names])
#: Mach number of the constant zero-lift angle ``alpha_ref`` in the deficit states [-].
DEFICIT_REFERENCE_MACH = 0.5


#: Inner end of the unsteady stations' span [r/R] (:func:`aero_stations`).
UNSTEADY_SPAN_START = 0.4
#: Relaxation rate of the deficit states outside attached flow [1/s] (about 4 Omega for the UH-60A).
DEFICIT_RELAXATION = 100.0
#: ``cos(alpha)`` band of the attached-flow weight: 1 above the upper value (|alpha| < 36.9 deg),
#: 0 below the lower (|alpha| > 60 deg, reverse flow included).
ATTACHED_BAND = (0.5, 0.8)


def attached_weight(alpha):
    """Weight of the attached-flow (Leishman-Nguyen) model against the full-range tables, from
    the full-circle angle of attack ``alpha`` [rad]: exactly 1 for ``|alpha| < 36.9 deg``, exactly 0
    for ``|alpha| > 60 deg`` (reverse flow included), C2 between (``smootherstep`` of ``cos alpha``)."""
    return smootherstep(ca.cos(alpha), *ATTACHED_BAND)


def _unsteady_tables(section: str, alpha, mach):
    """``(cl, cd, cm)`` of the section's tables at ``alpha`` [rad] where the unsteady model uses
    them, weighted by ``1 - attached_weight(alpha)``: there (``|alpha| > 36.9 deg``) the tables do
    not depend on Mach, so :func:`helisym.model.airfoil.build_high_angle_function` (one 1-D call)
    has the 2-D tables' values at any ``mach`` (unused). Refused (ValueError) if the weight is not
    exactly 1 wherever the tables still depend on Mach: ``cos`` of
    :func:`helisym.model.airfoil.mach_independent_limit` must be at least the band's upper end."""
    limit = _airfoil.mach_independent_limit(section)
    if math.cos(limit) < ATTACHED_BAND[1]:
        raise ValueError(f"{section}: the tables depend on Mach up to |alpha| = {math.degrees(limit):.2f} deg, "
                         f"beyond the attached-flow band's start {math.degrees(math.acos(ATTACHED_BAND[1])):.2f} deg; "
                         "the 1-D high-angle tables would not have their values there")
    return _airfoil.build_high_angle_function(section)(alpha)


@dataclass(frozen=True)
class AeroStations:
    """Blade-element stations of one blade.

    Attributes
    ----------
    r_over_R : (n,) station radii [-]; weight : (n,) quadrature weights [m]
    chord : (n,) [m]; twist : (n,) built-in twist [rad]
    shapes : (8, n, M) mode shapes W, W', W'', V, V', V'', F, F' at the stations
    G : (n, M, M) foreshortening matrices (quadratic part)
    remainder, unsteady_remainder : AxialRemainder, higher-order foreshortening at the stations
    section_weight : dict section -> (n,) blending weights of the airfoil sections (sum 1)
    tip_factor : (n,) lift tip-loss factor
    unsteady_r_over_R : (n_u,) unsteady stations [-]; interp : (n, n_u) spline matrix
    unsteady_shapes, unsteady_G, unsteady_twist, unsteady_chord, unsteady_section_weight: the same at
    the unsteady stations.
    """

    r_over_R: np.ndarray
    weight: np.ndarray
    chord: np.ndarray
    twist: np.ndarray
    shapes: np.ndarray
    G: np.ndarray
    section_weight: dict
    tip_factor: np.ndarray
    unsteady_r_over_R: np.ndarray
    interp: np.ndarray
    unsteady_shapes: np.ndarray
    unsteady_G: np.ndarray
    unsteady_twist: np.ndarray
    unsteady_chord: np.ndarray
    unsteady_section_weight: dict
    remainder: object = None
    unsteady_remainder: object = None


def spline_matrix(x_from: np.ndarray, x_to: np.ndarray) -> np.ndarray:
    """Matrix of natural cubic-spline interpolation from nodes ``x_from`` to points ``x_to``.

    ``values(x_to) = P @ values(x_from)``; linear in the data, so it is a constant matrix
    (columns = splines through unit vectors). Outside the nodes the end cubics extrapolate.
    With fewer than 3 nodes, linear interpolation.
    """
    x_from = np.asarray(x_from, float)
    x_to = np.asarray(x_to, float)
    n = x_from.size
    if n == 1:
        return np.ones((x_to.size, 1))
    if n == 2:
        t = (x_to - x_from[0]) / (x_from[1] - x_from[0])
        return np.column_stack([1 - t, t])
    eye = np.eye(n)
    return np.column_stack([CubicSpline(x_from, eye[:, j], bc_type="natural")(x_to) for j in range(n)])


def _shape_stack(modes, rr):
    f = modes.shapes(rr)
    return np.stack([f.w, f.w_r, f.w_rr, f.v, f.v_r, f.v_rr, f.phi, f.phi_r])


def aero_stations(rotor, modes, n_aero: int = 32, n_unsteady: int = 5, *,
                  exact_foreshortening: bool = True) -> AeroStations:
    """Stations for the blade-element aerodynamics and the unsteady states.

    Aerodynamic stations are the ``n_aero`` Gauss-Legendre points of ``[r_cut, R]``; the unsteady
    stations are the Chebyshev-Gauss-Lobatto points of ``[r_u, R]``, ``r_u`` =
    :data:`UNSTEADY_SPAN_START` ``R`` (ends included: the tip, where the loads peak, has its own
    states). The states are deficits from the local attached-flow steady state (module
    docstring): the natural cubic spline interpolates them between the unsteady stations, and
    inboard of ``r_u`` the first station's deficit tapers linearly to zero at the first
    aerodynamic station (quasi-steady attached flow at the root). Stations inboard of ``r_u``
    would sit in reverse flow at the study's speeds (``mu`` up to 0.37 at 160 kn), where the
    pitch-rate input ``q = alpha_dot c / U`` is large and meaningless and the spline would spread
    it outboard.
    """
    if n_aero < 2:
        raise ValueError(f"n_aero_stations must be >= 2, got {n_aero}")
    if n_unsteady < 1:
        raise ValueError(f"n_unsteady_stations must be >= 1, got {n_unsteady}")
    big_r = rotor.radius
    r0 = max(rotor.root_cutout, modes.root_radius) / big_r
    xg, wg = np.polynomial.legendre.leggauss(n_aero)
    rr = r0 + (xg + 1) / 2 * (1 - r0)
    w = wg * (1 - r0) / 2 * big_r
    r_u = max(rr[0], UNSTEADY_SPAN_START)
    if n_unsteady == 1:
        ru = np.array([0.75])
        interp = np.ones((n_aero, 1))
    else:
        k = np.arange(n_unsteady)
        ru = r_u + (1 - np.cos(np.pi * k / (n_unsteady - 1))) / 2 * (1 - r_u)
        interp = spline_matrix(ru, rr)
        inboard = rr < ru[0]
        interp[inboard, :] = 0.0
        interp[inboard, 0] = (rr[inboard] - rr[0]) / (ru[0] - rr[0])
    tw = lambda x: np.interp(x, rotor.twist_r_over_R, rotor.twist)  # noqa: E731
    tip = 1.0 - np.array(smooth_step(ca.DM(rr), rotor.tip_loss, 0.005)).ravel()
    segs = rotor.airfoil_sections
    return AeroStations(
        r_over_R=rr, weight=w, chord=np.full(n_aero, rotor.chord), twist=tw(rr), shapes=_shape_stack(modes, rr),
        G=foreshortening(modes, rr), section_weight=_section_weights(segs, rr), tip_factor=tip,
        unsteady_r_over_R=ru, interp=interp, unsteady_shapes=_shape_stack(modes, ru),
        unsteady_G=foreshortening(modes, ru), unsteady_twist=tw(ru), unsteady_chord=np.full(ru.size, rotor.chord),
        unsteady_section_weight=_section_weights(segs, ru), remainder=axial_remainder(modes, rr) if exact_foreshortening else None,
        unsteady_remainder=axial_remainder(modes, ru) if exact_foreshortening else None)


def _section_weights(segs, rr):
    w = _airfoil.section_weights(segs, rr)
    return {k: np.asarray(ca.DM(v) if not isinstance(v, np.ndarray) else v, float).ravel() for k, v in w.items()}


def pitch_at_azimuth(u, psi, swashplate_phase: float = 0.0):
    """Root pitch of a blade at azimuth ``psi`` from ``u = [theta_0, theta_1s, theta_1c, theta_t]``.

    ``theta = theta_0 + theta_1c cos(psi + dpsi) + theta_1s sin(psi + dpsi)`` with ``dpsi`` the
    swashplate phase in GenHel's convention (Howlett, NASA CR-166309, 1981: ``DELSP``; the UH-60A's
    -9.7 deg makes the cyclic act 9.7 deg *later* in azimuth, which compensates the flapping
    response's phase lag of less than 90 deg of an offset-hinge rotor, ``docs/model.md``); returns
    ``(theta, dtheta/dpsi)``.
    """
    a = psi + swashplate_phase
    th = u[0] + u[2] * ca.cos(a) + u[1] * ca.sin(a)
    dth = -u[2] * ca.sin(a) + u[1] * ca.cos(a)
    return th, dth


# ------------------------------------------------------------------------------------------------
# Station kernels (SX): one aerodynamic or unsteady station in local coordinates
# ------------------------------------------------------------------------------------------------

#: Inputs of the station kinematics: local deflections and their rates (``xi``, :func:`local_pose`),
#: blade pitch and its rate, the rotating frame's motion (:func:`frame_terms`: hub-centre velocity
#: ``v0`` and frame angular velocity ``w``, and the rates of their rotating-axis components),
#: the induced inflow and its rate, the rotor speed.
_KIN_INPUTS = ("xi", "xi_dot", "xi_ddot", "theta", "theta_dot", "v0", "w", "v0_dot", "w_dot", "lam", "lam_dot",
               "Omega")
_KIN_SIZES = {"xi": 6, "xi_dot": 6, "xi_ddot": 6, "v0": 3, "w": 3, "v0_dot": 3, "w_dot": 3}
#: Rows of the rate sensitivity ``g`` of a station's ``alpha_u_dot``: with respect to the rates of
#: ``[u_dot, v_dot, w_dot]`` (that is ``xi_ddot[0:3]``), ``v0_dot``, ``w_dot`` and ``lam_dot``.
N_RATE_SENS = 10


#: Smoothing of ``|U_T|`` in the unsteady model's ``alpha_u`` [m/s] (:func:`_flow_angles`).
_ALPHA_U_EPS = 1e-3


def _flow_angles(u_t, u_p) -> dict:
    """Section speed, full-circle angle of attack and the unsteady model's ``alpha_u`` from the
    tangential and normal velocities (module docstring), and the smoothed ``|U_T|`` of ``alpha_u``."""
    abs_u_t = smooth_abs(u_t, _ALPHA_U_EPS)
    return {"speed": ca.sqrt(u_t**2 + u_p**2 + 1e-6), "alpha": ca.atan2(u_p, u_t),
            "alpha_u": ca.atan2(u_p, abs_u_t), "abs_u_t": abs_u_t}


def _kinematics(big_r: float, syms: dict, r, tw, cut: bool = False):
    """Angle of attack, speed and section frame at one station (rotating frame; module docstring).

    ``alpha_u_dot`` is the exact rate of ``alpha_u`` along the motion (every dependency moving at
    its rate input: blade, frame and inflow); ``g`` its sensitivity to the acceleration-level rates
    (rows as :data:`N_RATE_SENS`): ``alpha_u_dot`` is affine in them. Both in closed form (issue
    #13; validation MC17): with the air velocity ``V = v_air - v_pt`` in rotating axes, ``w_s = C^T
    V`` in section axes and the section's angular velocity ``omega``
    (:func:`helisym.model.blade_dynamics.section_rates`), ``w_s_dot = -omega x w_s + C^T V_dot``; with ``gamma = d
    alpha_u / d w_s`` and ``Gamma = C gamma``,

        alpha_u_dot = g . [rho_ddot; v0_dot; w_dot; lam_dot] - gamma . (omega x w_s) - Gamma . (w x rho_dot),
        g = [-Gamma; -Gamma; Gamma x rho; -Omega R Gamma_z]     (V = v_air - v0 - w x rho - rho_dot).

    The pitch rate is ``omega_x`` plus the frame's rate about the section's spanwise axis,
    ``C[:, 0] . w``.

    ``cut``: the station's loads depend on most inputs through four scalars, ``z = [u_t, u_p,
    pitch_rate, alpha_u_dot]``; the returned flow quantities are then functions of symbols ``z``
    (``"cut": (z, their expressions)``), so that a kernel's Jacobian can go through them
    (:func:`_placeholder_jacobian`). The section frame and position stay expressions.
    """
    xi, xid, xidd = syms["xi"], syms["xi_dot"], syms["xi_ddot"]
    theta_total = syms["theta"] + tw
    rho_r, c_sec = local_pose(xi, r, theta_total)
    rho_dot = xid[0:3]
    w = syms["w"]
    v_pt = syms["v0"] + ca.cross(w, rho_r) + rho_dot
    # Induced inflow down the shaft: -e_z of the rotating frame (the hub's z axis points down).
    inflow_scale = syms["Omega"] * big_r
    v_air = ca.vertcat(0, 0, -(syms["lam"] * inflow_scale))
    w_s = ca.mtimes(c_sec.T, v_air - v_pt)                     # air velocity in section axes
    u_t, u_p = -w_s[1], w_s[2]
    flow = _flow_angles(u_t, u_p)
    speed, alpha, alpha_u = flow["speed"], flow["alpha"], flow["alpha_u"]
    # d alpha_u / d w_s for alpha_u = atan2(u_p, S), S the smoothed |u_t| (_flow_angles)
    s_abs = flow["abs_u_t"]
    den = s_abs * s_abs + u_p * u_p
    gamma = ca.vertcat(0, u_p * (u_t / s_abs) / den, s_abs / den)
    big_gamma = ca.mtimes(c_sec, gamma)                           # d alpha_u / d V
    g = ca.vertcat(-big_gamma, -big_gamma, ca.cross(big_gamma, rho_r), -inflow_scale * big_gamma[2])
    omega = section_rates(xi, xid, theta_total, c_sec, syms["theta_dot"])[0]
    rates = ca.vertcat(xidd[0:3], syms["v0_dot"], syms["w_dot"], syms["lam_dot"])
    alpha_u_dot = (ca.dot(g, rates) - ca.dot(gamma, ca.cross(omega, w_s))
                   - ca.dot(big_gamma, ca.cross(w, rho_dot)))
    # Pitch rate of the section (nose up positive): the spanwise component, in section axes, of
    # the section's angular velocity, frame rotation plus the elastic motion and pitch.
    omega_sec = ca.dot(c_sec[:, 0], w) + omega[0]
    out = {"rho": rho_r, "C": c_sec, "speed": speed, "alpha": alpha, "alpha_u": alpha_u,
           "alpha_u_dot": alpha_u_dot, "g": g, "u_t": u_t, "u_p": u_p, "pitch_rate": omega_sec}
    if cut:
        z = ca.SX.sym("z_flow", 4)
        out.update(_flow_angles(z[0], z[1]), u_t=z[0], u_p=z[1], pitch_rate=z[2], alpha_u_dot=z[3],
                   cut=(z, ca.vertcat(u_t, u_p, omega_sec, alpha_u_dot)))
    return out


def _d_alpha_dot(expr, ad):
    """``d expr / d ad`` in reverse mode: forward mode would differentiate the airfoil-table calls
    (whose arguments do not depend on ``ad``) with zero seeds, and keep those calls."""
    return ca.jacobian(expr, ad, {"allow_forward": False})


def _kin_symbols():
    return {k: ca.SX.sym(k, _KIN_SIZES.get(k, 1)) for k in _KIN_INPUTS}


def _section_function(sec: str) -> ca.Function:
    """The Leishman-Nguyen section of the rotor's stations: driven by the angle ``alpha_u`` and the
    section pitch rate ``q = theta_dot_sec c / U`` (not ``alpha_u_dot``), with the table's
    normal-force slope (module docstring, "Steady limit")."""
    return _ua.build_section_function(sec, rate_input="q", lift_slope="table_normal")


def _aero_expressions(big_r: float, sections: tuple, aero: str, dcd: float = 0.0, cut: bool = False) -> dict:
    """Symbols and expressions of one blade-element station (see :func:`_aero_kernel`).

    The airfoil tables are called on placeholder arguments ``alpha_T``, ``mach_T`` (equal to the
    station's ``alpha`` and ``mach``, substituted by the users of these expressions): derivatives
    then go through the tables once per placeholder instead of once per AD sweep. ``dcd`` is the
    rotor's section drag increment over the tables (``MainRotor.drag_increment``, GenHel's DCDMR).
    ``cut``: the flow quantities as symbols (:func:`_kinematics`; ``"cut"`` in the result).
    """
    syms = _kin_symbols()
    unsteady = aero == "unsteady"
    x = ca.SX.sym("x", 8)
    rho, a_snd = ca.SX.sym("rho"), ca.SX.sym("a_sound")
    d = ca.SX.sym("d", 4 + len(sections))
    r, tw, chord, tip = d[0], d[1], d[2], d[3]
    kin = _kinematics(big_r, syms, r, tw, cut)
    alpha, speed = kin["alpha"], kin["speed"]
    mach = speed / a_snd
    alpha_t, mach_t = ca.SX.sym("alpha_T"), ca.SX.sym("mach_T")
    alpha_tab = alpha                    # argument of the quasi-steady tables
    cm_q = 0
    # Pitch-rate input of both models: q = s theta_dot_sec c / U, the section's nose-up rotation
    # rate (module docstring), faded out in reverse flow with the attached-flow weight.
    s_fwd = attached_weight(alpha)
    q_rate = s_fwd * chord * kin["pitch_rate"] / speed
    if not unsteady:
        # Steady limit of the Leishman-Nguyen model as used here (docs/model.md): lift at the
        # three-quarter-chord angle alpha + q/2 and the circulatory pitch-damping moment
        # dC_M/dq = -C_N_alpha A5 / 16 with the table's normal-force slope (Leishman & Nguyen
        # 1990; Leishman 2006, Ch. 8; -pi/8 in incompressible thin-airfoil theory).
        alpha_tab = ca.atan2(kin["u_p"] + 0.5 * q_rate * speed, kin["u_t"])
        slope_n = sum(d[4 + k] * _ua.table_normal_force_slope(sec, mach_t) for k, sec in enumerate(sections))
        cm_q = -slope_n * _ua.A5 / 16.0 * q_rate
    cl = cd = cm = 0
    for k, sec in enumerate(sections):  # the blend of at most two airfoil sections
        # Unsteady: the tables enter only weighted by 1 - s_att, which vanishes below the angle
        # from which they are Mach independent -- there one 1-D table in alpha has their values.
        c = _unsteady_tables(sec, alpha_t, mach_t) if unsteady else _airfoil.build_section_function(sec)(alpha_t, mach_t)
        cl, cd, cm = cl + d[4 + k] * c[0], cd + d[4 + k] * c[1], cm + d[4 + k] * c[2]
    cm = cm + cm_q
    c_qs = ca.vertcat(cl, cd, cm)
    ad = ca.SX.sym("alpha_dot")
    c_att, s_att = None, None
    if unsteady:
        # Reverse flow: blend into the quasi-steady full-range tables (module docstring).
        s_att = attached_weight(alpha)
        # The states carried are deficits from the attached-flow steady state (module docstring):
        # the lagged angles here are the spline of the deficits plus this station's own steady part.
        alpha_ref = sum(d[4 + k] * float(_airfoil.zero_lift_angle(sec, DEFICIT_REFERENCE_MACH))
                        for k, sec in enumerate(sections))
        x_full = x + STEADY_PATTERN * (s_att * (kin["alpha_u"] - alpha_ref))
        cl_u = cd_u = cm_u = 0
        for k, sec in enumerate(sections):
            fsec = _section_function(sec)
            a0 = _airfoil.mach_characteristics(sec, mach_t)[2]   # as at the unsteady stations; the same call as fsec's
            _, _, c_m, _, c_l, c_d = fsec(x_full, a0 + s_att * (kin["alpha_u"] - a0), q_rate, mach_t, speed, chord)
            cl_u, cd_u, cm_u = cl_u + d[4 + k] * c_l, cd_u + d[4 + k] * c_d, cm_u + d[4 + k] * c_m
        c_att = ca.vertcat(s_att * cl_u, s_att * cd_u, s_att * cm_u)
        cl = c_att[0] + (1 - s_att) * cl
        cd = c_att[1] + (1 - s_att) * cd
        cm = c_att[2] + (1 - s_att) * cm
    if dcd:
        cd = cd + dcd        # GenHel adds its DCDMR to the table drag at every angle
    qdyn = 0.5 * rho * speed**2 * chord

    def loads_of(cl, cd, cm):
        # Flow direction in section axes: (0, -cos a, sin a) for air coming from the leading edge.
        d_hat = ca.vertcat(0, -ca.cos(alpha), ca.sin(alpha))
        l_hat = ca.cross(d_hat, ca.vertcat(1, 0, 0))
        f_r = ca.mtimes(kin["C"], qdyn * (tip * cl * l_hat + cd * d_hat))
        m_pitch = qdyn * chord * cm
        m_r = ca.cross(kin["rho"], f_r) + m_pitch * kin["C"][:, 0]
        return ca.vertcat(f_r, m_pitch, m_r)

    names = list(_KIN_INPUTS) if unsteady else [k for k in _KIN_INPUTS if k not in
                                                ("xi_ddot", "v0_dot", "w_dot", "lam_dot")]
    ins = [syms[k] for k in names] + ([x] if unsteady else []) + [rho, a_snd, d]
    names = names + (["x"] if unsteady else []) + ["rho", "a_sound", "d"]
    return {"ins": ins, "names": names, "L": loads_of(cl, cd, cm), "alpha": alpha, "mach": mach,
            "cl": cl, "cd": cd, "cm": cm, "ad": ad, "alpha_u_dot": kin["alpha_u_dot"], "g": kin["g"],
            "table_args": (alpha_t, mach_t), "table_values": (alpha_tab, mach), "c_qs": c_qs, "c_att": c_att,
            "s_att": s_att, "loads_of": loads_of, "d": d, "cut": kin.get("cut")}


@lru_cache(maxsize=None)
def _aero_kernel(big_r: float, sections: tuple, aero: str, sensitivities: bool, dcd: float = 0.0) -> ca.Function:
    """Loads of one blade-element station whose airfoil blend involves ``sections``.

    Inputs: :data:`_KIN_INPUTS` (for ``"quasi_steady"`` without the rate inputs), ``x`` (8, the
    unsteady states interpolated to the station; unsteady only), ``rho``, ``a_sound``, ``d`` =
    ``[r, twist, chord, tip factor, weight of each section]``. Outputs: ``L`` = ``[f_r (3),
    m_pitch, m_r (3)]``: section force per unit span in rotating axes, pitching moment about the
    elastic axis and the moment of both about the hub centre [N/m, N m/m]; ``alpha`` (full-circle
    angle of attack), ``mach``, ``c = [cl, cd, cm]``. With ``sensitivities`` (unsteady) also
    ``L1``, the loads' derivative with respect to ``alpha_u_dot`` (they are affine in it:
    noncirculatory terms), ``g`` (:func:`_kinematics`) and ``c1 = dc / d alpha_u_dot``.
    """
    e = _aero_expressions(big_r, sections, aero, dcd)
    c = ca.vertcat(e["cl"], e["cd"], e["cm"])
    outs = [e["L"], e["alpha"], e["mach"], c]
    onames = ["L", "alpha", "mach", "c"]
    if aero == "unsteady" and sensitivities:
        sens = _d_alpha_dot(ca.vertcat(e["L"], c), e["ad"])
        outs += [sens[0:7], e["g"], sens[7:10]]
        onames += ["L1", "g", "c1"]
    outs = ca.substitute(outs, [e["ad"], *e["table_args"]], [e["alpha_u_dot"], *e["table_values"]])
    tag = "_".join(sections)
    return ca.Function(f"aero_station_{aero}_{tag}{'_sens' if sensitivities else ''}", e["ins"], ca.cse(outs),
                       e["names"], onames)


@lru_cache(maxsize=None)
def _aero_kernel_switched(big_r: float, sections: tuple, dcd: float = 0.0) -> "_SwitchedKernel":
    """:func:`_aero_kernel` (unsteady, with sensitivities) evaluating the quasi-steady tables only
    where they contribute: the reverse-flow blend weight ``1 - s_att`` is exactly zero in floating
    point for ``|alpha| < 36.9 deg`` (:func:`attached_weight`), where the tables' term is skipped (a
    ``Function.conditional``) -- the same values, without the tables' look-up (one 1-D call per section,
    :func:`_unsteady_tables`).

    Two SX stages: the station without the tables, and the tables under a conditional.
    """
    e = _aero_expressions(big_r, sections, "unsteady", dcd)
    ad, (alpha_t, mach_t) = e["ad"], e["table_args"]
    # the drag increment joins the attached part, which every station has (c = c_att + tables)
    c_att = e["c_att"] + ca.vertcat(0, dcd, 0) if dcd else e["c_att"]
    om_s = 1 - e["s_att"]
    cvec = ca.SX.sym("c", 3)
    a_l = ca.jacobian(e["loads_of"](cvec[0], cvec[1], cvec[2]), cvec)   # the loads are linear in (cl, cd, cm)
    outs = [a_l, om_s, e["alpha"], e["mach"], c_att, e["g"], _d_alpha_dot(e["c_att"], ad)]
    outs = ca.substitute(outs, [ad, alpha_t, mach_t], [e["alpha_u_dot"], *e["table_values"]])
    tag = "_".join(sections)
    stage = ca.Function(f"aero_station_attached_{tag}", e["ins"], ca.cse(outs), e["names"],
                        ["A_L", "om_s", "alpha", "mach", "c_att", "g", "c1"])
    al, ma, dd = ca.SX.sym("alpha"), ca.SX.sym("mach"), ca.SX.sym("d", e["d"].size1())
    w_qs = ca.SX.sym("om_s")
    c_qs = w_qs * ca.substitute(e["c_qs"], ca.vertcat(alpha_t, mach_t, e["d"]), ca.vertcat(al, ma, dd))
    tables = ca.Function(f"aero_station_tables_{tag}", [al, ma, dd, w_qs], [c_qs])
    skip = ca.Function(f"aero_station_no_tables_{tag}", [al, ma, dd, w_qs], [ca.SX.zeros(3)])
    # Index 0 (attached flow, om_s == 0): no tables; otherwise (the default) the tables.
    blend = ca.Function.conditional(f"aero_station_reverse_flow_{tag}", [skip], tables)
    return _SwitchedKernel(stage, blend)


class _SwitchedKernel:
    """The stage and the conditional tables of :func:`_aero_kernel_switched`, mapped together:
    ``map(n)`` returns a callable with the mapped kernel's keyword interface (outputs as
    :func:`_aero_kernel` with sensitivities). The tables' Switch and the loads ``L = A_L c`` act on
    whole maps, so the stations pay no per-station MX overhead."""

    def __init__(self, stage: ca.Function, blend: ca.Function):
        self.stage, self.blend = stage, blend

    def name_in(self):
        return self.stage.name_in()

    def map(self, n: int, parallelization: str = "serial", unroll: bool = False):
        stage = unrolled(self.stage, n) if unroll else self.stage.map(n, parallelization)
        blend = self.blend.map(n, parallelization)

        def call(**kw):
            o = stage(**kw)
            c = o["c_att"] + blend(o["om_s"] != 0, o["alpha"], o["mach"], kw["d"], o["om_s"])
            a_l = block_diagonal(o["A_L"], 7, n, 3)
            per_station = lambda v: ca.reshape(ca.mtimes(a_l, ca.vec(v)), 7, n)  # noqa: E731
            return {"L": per_station(c), "alpha": o["alpha"], "mach": o["mach"], "c": c,
                    "L1": per_station(o["c1"]), "g": o["g"], "c1": o["c1"]}
        return call


@lru_cache(maxsize=None)
def _aero_kernel_jacobian(big_r: float, sections: tuple, aero: str, local: tuple, shared: tuple,
                          dcd: float = 0.0) -> ca.Function:
    """``y = L`` of :func:`_aero_kernel` and its Jacobians (:func:`_kernel_jacobian` layout)."""
    e = _aero_expressions(big_r, sections, aero, dcd, cut=True)
    syms = dict(zip(e["names"], e["ins"]))
    y = e["L"]
    return _placeholder_jacobian(f"aero_station_{aero}_{'_'.join(sections)}_jac", e["ins"], e["names"], syms, y,
                                 local, shared, [e["ad"], *e["table_args"]],
                                 [e["alpha_u_dot"], *e["table_values"]], 1, cut=e["cut"])


def _placeholder_jacobian(name, ins, names, syms, y, local, shared, placeholders, values, n_rate, extra=(),
                          cut=None):
    """Kernel outputs ``y`` and their Jacobians with respect to the local and shared inputs.

    ``y`` depends on the inputs directly and through ``placeholders`` (the first ``n_rate`` of
    them, ``alpha_u_dot``, enter linearly; the others are the airfoil-table arguments):
    ``dy/dx = dy/dx|_p + dy/dp dp/dx``, the first term in reverse mode (no table derivatives), the
    second with one derivative per placeholder, then the placeholders substituted.

    ``extra``: ``(name, expression)`` pairs returned after the Jacobians; an expression None is
    ``dy / d alpha_u_dot`` (the first placeholder's column of ``dy/dp``).

    ``cut = (z, z_values)``: ``y`` and the placeholders' values depend on most inputs only through
    the few flow quantities ``z`` (:func:`_kinematics`), so ``dy/dx = dy/dx|_z + (dy/dz) dz/dx``
    with ``dy/dz`` in forward mode (four directions) and ``dz/dx`` in reverse (four rows), narrower
    than AD of ``y`` across all the inputs; then ``z`` substituted (issue #13; validation MC14).
    """
    x_loc = ca.vertcat(*[syms[n] for n in local])
    x_sh = ca.vertcat(*[syms[n] for n in shared])
    p = ca.vertcat(*placeholders)
    pv = ca.vertcat(*values)
    rev = {"allow_forward": False}
    fwd = {"allow_reverse": False}
    dy_dp = ca.horzcat(ca.jacobian(y, p[:n_rate], rev), ca.jacobian(y, p[n_rate:], fwd))
    jl = ca.jacobian(y, x_loc, rev) + ca.mtimes(dy_dp, ca.jacobian(pv, x_loc))
    js = ca.jacobian(y, x_sh, rev) + ca.mtimes(dy_dp, ca.jacobian(pv, x_sh))
    if cut is not None:
        z, zv = cut
        dy_dz = ca.jacobian(y, z, fwd) + ca.mtimes(dy_dp, ca.jacobian(pv, z))
        jl = jl + ca.mtimes(dy_dz, ca.jacobian(zv, x_loc, rev))
        js = js + ca.mtimes(dy_dz, ca.jacobian(zv, x_sh, rev))
    more = [dy_dp[:, 0] if ex is None else ex for _, ex in extra]
    outs = ca.substitute([y, jl, js.T] + more, placeholders, values)
    if cut is not None:
        outs = ca.substitute(outs, [cut[0]], [cut[1]])
    return ca.Function(name, ins, ca.cse(outs), names, ["y", "J_loc", "J_sh_T"] + [n for n, _ in extra])


def _unsteady_expressions(big_r: float, sections: tuple, cut: bool = False) -> dict:
    """Symbols and expressions of one unsteady station (see :func:`_unsteady_kernel`); the Mach
    number of the airfoil tables as a placeholder, as in :func:`_aero_expressions` (and ``cut`` as
    there)."""
    syms = _kin_symbols()
    x = ca.SX.sym("x", 8)
    a_snd = ca.SX.sym("a_sound")
    d = ca.SX.sym("d", 3 + len(sections))
    kin = _kinematics(big_r, syms, d[0], d[1], cut)
    ad = ca.SX.sym("alpha_dot")
    mach_t = ca.SX.sym("mach_T")
    # Deficit states (module docstring): x = delta + P0 u~, u~ = s (alpha_u - alpha_ref), with the
    # Leishman-Nguyen inputs (alpha - alpha_0(M), q) scaled by the attached-flow weight s.
    al = ca.SX.sym("al")
    s_of = attached_weight(al)
    s_att = ca.substitute(s_of, al, kin["alpha"])
    ds_att = ca.substitute(ca.jacobian(s_of, al), al, kin["alpha"])
    alpha_ref = sum(d[3 + k] * float(_airfoil.zero_lift_angle(sec, DEFICIT_REFERENCE_MACH))
                    for k, sec in enumerate(sections))
    a_u = kin["alpha_u"]
    u_til = s_att * (a_u - alpha_ref)
    # d u~/dt = (s + s'(alpha) (alpha_u - alpha_ref)) alpha_u_dot (alpha = alpha_u wherever s' is not
    # negligible: the blend band has U_T > 0).
    u_til_dot = (s_att + ds_att * (a_u - alpha_ref)) * ad
    x_full = x + STEADY_PATTERN * u_til
    q_rate = s_att * d[2] * kin["pitch_rate"] / kin["speed"]   # as in _aero_expressions
    xdot = 0
    for k, sec in enumerate(sections):
        fsec = _section_function(sec)
        a0 = _airfoil.mach_characteristics(sec, mach_t)[2]   # the same interpolant call as fsec's (one call)
        xd, *_ = fsec(x_full, a0 + s_att * (a_u - a0), q_rate, mach_t, kin["speed"], d[2])
        xdot = xdot + xd * d[3 + k]
    # Outside attached flow the deficits relax to zero (DEFICIT_RELAXATION): the Leishman-Nguyen
    # rates scale with the section speed, which vanishes at the reverse-flow boundary.
    xdot = xdot - STEADY_PATTERN * u_til_dot - DEFICIT_RELAXATION * (1 - s_att) * x
    names = list(_KIN_INPUTS) + ["x", "a_sound", "d"]
    return {"ins": [syms[k] for k in _KIN_INPUTS] + [x, a_snd, d], "names": names, "K": xdot, "ad": ad,
            "alpha_u_dot": kin["alpha_u_dot"], "g": kin["g"], "table_args": (mach_t,),
            "table_values": (kin["speed"] / a_snd,), "cut": kin.get("cut")}


@lru_cache(maxsize=None)
def _unsteady_kernel(big_r: float, sections: tuple, sensitivities: bool) -> ca.Function:
    """Leishman-Nguyen state rates ``K = f_U`` (8) at one unsteady station.

    Inputs :data:`_KIN_INPUTS`, ``x`` (8), ``a_sound``, ``d = [r, twist, chord, weight of each
    section]``; with ``sensitivities`` also ``K1 = dK / d alpha_u_dot`` and ``g``.
    """
    e = _unsteady_expressions(big_r, sections)
    outs, onames = [e["K"]], ["K"]
    if sensitivities:
        outs += [_d_alpha_dot(e["K"], e["ad"]), e["g"]]
        onames += ["K1", "g"]
    outs = ca.substitute(outs, [e["ad"], *e["table_args"]], [e["alpha_u_dot"], *e["table_values"]])
    tag = "_".join(sections)
    return ca.Function(f"unsteady_station_{tag}{'_sens' if sensitivities else ''}", e["ins"], ca.cse(outs),
                       e["names"], onames)


@lru_cache(maxsize=None)
def _unsteady_kernel_jacobian(big_r: float, sections: tuple, local: tuple, shared: tuple) -> ca.Function:
    """``y = K`` of :func:`_unsteady_kernel` and its Jacobians (:func:`_kernel_jacobian` layout),
    and the factors of their rate part: ``K1 = dK / d alpha_u_dot`` (8) and ``g`` (:func:`_kinematics`;
    ``K`` depends on the acceleration-level rates only through ``alpha_u_dot``, affinely)."""
    e = _unsteady_expressions(big_r, sections, cut=True)
    syms = dict(zip(e["names"], e["ins"]))
    return _placeholder_jacobian(f"unsteady_station_{'_'.join(sections)}_jac", e["ins"], e["names"], syms, e["K"],
                                 local, shared, [e["ad"], *e["table_args"]], [e["alpha_u_dot"], *e["table_values"]], 1,
                                 extra=(("K1", None), ("g", e["g"])), cut=e["cut"])


#: Inputs of :func:`ln_offset_kernel` (the station kinematics without any rate input).
LN_OFFSET_INPUTS = ("xi", "xi_dot", "theta", "v0", "w", "lam", "Omega")


@lru_cache(maxsize=None)
def ln_offset_kernel(big_r: float, sections: tuple) -> ca.Function:
    """Offset of the Leishman-Nguyen states from the deficit states at one unsteady station.

    ``x = delta + o`` with ``o = P0 s(alpha) (alpha_u - alpha_ref)`` (module docstring, "Deficit
    states"; ``P0`` = :data:`STEADY_PATTERN`, ``s`` = :func:`attached_weight` of the full-circle
    angle, ``alpha_ref`` the blend of the sections' zero-lift angles at
    :data:`DEFICIT_REFERENCE_MACH`): the same expression as the one the unsteady kernel
    (:func:`_unsteady_kernel`) adds to its deficit states, from the same kinematics
    (:func:`_kinematics`). It depends on the state (deflections and their rates, body motion,
    inflow) and, through the blade pitch, on the controls, but on no time derivative.

    Parameters
    ----------
    big_r : float
        Rotor radius [m].
    sections : tuple of str
        Airfoil sections blended at the station.

    Returns
    -------
    casadi.Function
        Inputs :data:`LN_OFFSET_INPUTS` (as :data:`_KIN_INPUTS`) and ``d = [r, twist, chord,
        weight of each section]`` (as the unsteady kernel); output ``offset`` (8) [rad for the
        lagged angles, zero for the other states].
    """
    syms = _kin_symbols()
    d = ca.SX.sym("d", 3 + len(sections))
    kin = _kinematics(big_r, syms, d[0], d[1])
    alpha_ref = sum(d[3 + k] * float(_airfoil.zero_lift_angle(sec, DEFICIT_REFERENCE_MACH))
                    for k, sec in enumerate(sections))
    offset = STEADY_PATTERN * (attached_weight(kin["alpha"]) * (kin["alpha_u"] - alpha_ref))
    return ca.Function(f"ln_offset_station_{'_'.join(sections)}", [syms[k] for k in LN_OFFSET_INPUTS] + [d],
                       [ca.cse(offset)], list(LN_OFFSET_INPUTS) + ["d"], ["offset"])


def jacobian_split(name: str, ins, exprs, wrts, substitute=None):
    """Jacobians ``d expr / d wrt`` (SX) as MX-callable pieces: ``J = C + F(ins)`` with ``C`` the
    constant nonzeros (a sparse DM) and ``F`` a Function computing only the others.

    Structural Jacobians of glue code are largely constant (mode shapes, interpolation weights,
    identities); kept as data instead of instructions they cost neither run time nor code size.
    Returns ``(F, [C...])``: ``F(ins) -> [J_var...]`` with the variable nonzeros only.
    ``substitute``: ``(symbols, expressions)`` replaced in the variable nonzeros after the
    differentiation (symbols standing for intermediate quantities whose derivatives the caller
    adds itself).
    """
    var_outs, consts = [], []
    for ex, wrt in zip(exprs, wrts):
        jac = ca.jacobian(ex, wrt)
        sp = jac.sparsity()
        rows, cols = sp.get_triplet()
        nz = jac.nonzeros()
        keep_c = [(r, c, float(ca.DM(v))) for r, c, v in zip(rows, cols, nz) if v.is_constant()]
        keep_v = [(r, c, v) for r, c, v in zip(rows, cols, nz) if not v.is_constant()]
        shape = jac.shape
        consts.append(ca.DM(ca.Sparsity.triplet(*shape, [k[0] for k in keep_c], [k[1] for k in keep_c]),
                            [k[2] for k in keep_c]) if keep_c else ca.DM(*shape))
        sp_v = ca.Sparsity.triplet(*shape, [k[0] for k in keep_v], [k[1] for k in keep_v])
        # Nonzeros of a triplet pattern are ordered column-major: sort accordingly.
        order = sorted(range(len(keep_v)), key=lambda i: (keep_v[i][1], keep_v[i][0]))
        var_outs.append(ca.SX(sp_v, ca.vertcat(*[keep_v[i][2] for i in order])) if keep_v else ca.SX(*shape))
    if substitute is not None:
        var_outs = ca.substitute(var_outs, [substitute[0]], [substitute[1]])
    return ca.Function(name, ins, ca.cse(var_outs)), consts


def _kernel_jacobian(kern: ca.Function, local: tuple, shared: tuple, outs: tuple) -> ca.Function:
    """A kernel's outputs ``y`` (``outs`` stacked) and their Jacobians with respect to its local
    inputs (``J_loc``) and, transposed, its shared ones (``J_sh_T``); same inputs as ``kern``."""
    syms = {n: kern.sx_in(i) for i, n in enumerate(kern.name_in())}
    res = kern.call(syms)
    y = ca.vertcat(*[res[o] for o in outs])
    x_loc = ca.vertcat(*[syms[n] for n in local])
    x_sh = ca.vertcat(*[syms[n] for n in shared])
    jl, js = ca.jacobian(y, x_loc), ca.jacobian(y, x_sh)
    return ca.Function(f"{kern.name()}_jac", [syms[n] for n in kern.name_in()], ca.cse([y, jl, js.T]),
                       kern.name_in(), ["y", "J_loc", "J_sh_T"])


def _groups(weights: dict, n: int):
    """Stations grouped by the airfoil sections that carry weight there: [(sections, indices)]."""
    out: dict = {}
    for s in range(n):
        key = tuple(sec for sec, w in weights.items() if w[s] != 0.0)
        out.setdefault(key, []).append(s)
    return list(out.items())


def unrolled(kern: ca.Function, n: int) -> ca.Function:
    """``kern.map(n)`` as one SX Function: the same inputs, outputs, names and values (bit for bit),
    the ``n`` evaluations as one straight list of SX instructions (a call of an opaque Function,
    an airfoil table, stays a call).

    In the CasADi VM a serial map calls the kernel once per station, each call setting up its
    arguments; the unrolled form runs the same instructions without those calls (0.78 of the
    map's time for 23 airfoil stations; docs/performance.md). For the VM only: generated C would
    hold ``n`` copies of the kernel, so the Jacobian's kernels keep their maps (the generated
    form of f expands the blade to SX anyway, :meth:`HelicopterModel.generation_functions`).
    """
    ins = [ca.SX.sym(kern.name_in(i), ca.repmat(kern.sparsity_in(i), 1, n)) for i in range(kern.n_in())]
    return ca.Function(f"unrolled{n}_{kern.name()}", ins, kern.map(n, "serial").call(ins), kern.name_in(),
                       kern.name_out())


def _mapped(kern, n: int, unroll: bool):
    """``kern`` over ``n`` stations: a serial map, or :func:`unrolled` (``unroll``)."""
    if isinstance(kern, _SwitchedKernel):
        return kern.map(n, "serial", unroll=unroll)
    return unrolled(kern, n) if unroll else kern.map(n, "serial")


class _StationSet:
    """Stations of one kind (aerodynamic or unsteady), grouped by airfoil blend, with their data.
    ``unroll``: evaluate each group's kernel :func:`unrolled` instead of as a map (the VM form of f)."""

    def __init__(self, weights: dict, n: int, data_rows, kernel, unroll: bool = False):
        self.n = n
        self.unroll = unroll
        self.groups = []
        for secs, idx in _groups(weights, n):
            cols = np.vstack([np.asarray(data_rows, float)[:, idx]] + [np.asarray(weights[s], float)[idx][None, :]
                                                                         for s in secs])
            self.groups.append((idx, ca.DM(cols), kernel(secs)))
        order = [s for idx, _, _ in self.groups for s in idx]
        self.perm = None if order == list(range(n)) else [order.index(s) for s in range(n)]

    def __call__(self, shared: dict, local: dict, names_out):
        """Evaluate the kernels; ``shared`` columns are broadcast, ``local`` (k, n) are per station."""
        outs = []
        for idx, data, kern in self.groups:
            args = dict(shared)
            args.update({k: (v if len(self.groups) == 1 else v[:, idx]) for k, v in local.items()})
            args["d"] = data
            res = _mapped(kern, len(idx), self.unroll)(**{k: args[k] for k in kern.name_in()})
            outs.append([res[k] for k in names_out])
        joined = [ca.horzcat(*[o[j] for o in outs]) for j in range(len(names_out))]
        if self.perm is not None:
            joined = [self._reorder(v) for v in joined]
        return dict(zip(names_out, joined))

    def _reorder(self, v):
        k = v.size2() // self.n  # matrix outputs are k columns per station
        cols = [self.perm[s] * k + j for s in range(self.n) for j in range(k)]
        return v[:, cols]


# ------------------------------------------------------------------------------------------------
# The blade: MX graph over mapped kernels
# ------------------------------------------------------------------------------------------------

#: Kernel inputs whose first row is the axial displacement ``u`` or its rates (the rows that the
#: blade Jacobian differentiates in closed form, :meth:`_Blade._axial_jacobian`).
_AXIAL_ROWS = ("xi", "xi_dot", "xi_ddot")
#: Rows per station of the kernels' local inputs that are not blade inputs.
_LOCAL_ROWS = {"xi": 6, "xi_dot": 6, "xi_ddot": 6, "kappa": 3, "lam": 1, "lam_dot": 1, "x": 8}


def _rate_sensitivity(proj: ModalProjection, gq, g):
    """``alpha_u_dot``'s sensitivity per station (columns) to ``[q_ddot; zeta]`` (M + 6 rows; ``zeta``
    the frame rates ``[v0_dot; w_dot]``) from the kernels' ``g`` (:data:`N_RATE_SENS` rows): the
    station's acceleration rows projected on the modes, then the frame rows as they are."""
    return ca.vertcat(proj.columns(gq, g[0, :], g[1, :], g[2, :], ca.DM.zeros(1, proj.n)), g[3:9, :])


def _without_axial(v):
    """``v`` (6, n) with its first (axial) row zero."""
    return ca.vertcat(type(v).zeros(1, v.size2()), v[1:, :])


_BLADE_INPUTS = ("q", "q_dot", "q_ddot", "x_u", "x_u_dot", "psi", "Omega", "theta", "theta_dot", "vel_b", "omega_b",
                 "acc_b", "omega_dot_b", "g_b", "lam", "lam_dot", "lam_u", "lam_u_dot", "rho", "a_sound")


def _beta_offsets(sizes: dict) -> dict:
    """Offset of each blade input in ``beta`` (the inputs stacked in :data:`_BLADE_INPUTS` order)."""
    return dict(zip(_BLADE_INPUTS, np.cumsum([0] + [sizes.get(k, 1) for k in _BLADE_INPUTS]).tolist()))


#: Inputs of the blade Function that are time derivatives of states at the acceleration level.
RATE_INPUTS = ("q_ddot", "acc_b", "omega_dot_b", "lam_dot", "lam_u_dot")
#: Outputs that depend on them (affinely).
AFFINE_OUTPUTS = ("residual", "force_b", "moment_b", "normal_load", "x_u_res")


@dataclass(frozen=True, eq=False)
class BladeFunctions:
    """The reference blade's Functions (:func:`build_blade_functions`).

    Attributes
    ----------
    blade : casadi.Function
        The blade residual and loads (:func:`build_blade`).
    affine : casadi.Function
        The same split into value at zero acceleration-level rates and exact rate Jacobian
        (:func:`affine_blade`), built from the kernels' own sensitivities.
    jacobian : casadi.Function
        ``(blade inputs) -> (B, dB)``: the affine outputs ``B`` (:data:`AFFINE_OUTPUTS` stacked) at
        the given inputs and their Jacobian with respect to all the inputs, stacked in the order
        of the blade's inputs (structured chain rule over the kernels' Jacobians).
    """

    blade: ca.Function
    affine: ca.Function
    jacobian: ca.Function
    #: ``(q, q_dot, psi, Omega, theta, vel_b, omega_b, lam_u) -> ln_offset`` (8 n_u), the offsets
    #: ``x - delta`` of the unsteady stations (:func:`ln_offset_kernel`, stacked like ``x_u``);
    #: None for quasi-steady aerodynamics or when the Functions were loaded from the cache.
    ln_offset: ca.Function | None = None


class _Blade:
    """Constants and kernels of one blade, and the MX graph from its inputs to its outputs."""

    def __init__(self, rotor, modes, points: BeamPoints, stations: AeroStations, r_hub_b, aero: str, name: str):
        self.aero = aero
        self.unsteady = aero == "unsteady"
        self.m = modes.n_modes
        self.n_a = stations.r_over_R.size
        self.n_u = stations.unsteady_r_over_R.size
        self.big_r = float(rotor.radius)
        self.t_bh = hub_frame(rotor.shaft_tilt)
        self.r_hub = np.asarray(r_hub_b, float).reshape(3)
        self.points = points
        self.pk = build_point_kernels(points, name=f"{name}_structure")
        self.proj_a = ModalProjection(stations.shapes, stations.G, stations.remainder)
        self.weight = ca.DM(stations.weight)
        big_r = self.big_r
        dcd = float(getattr(rotor, "drag_increment", 0.0))
        rows_a = np.vstack([stations.r_over_R * big_r, stations.twist, stations.chord, stations.tip_factor])
        # the affine path (f, the residual) evaluates its kernels unrolled; the others as maps
        self.aero_set = _StationSet(stations.section_weight, self.n_a, rows_a,
                                    lambda secs: (_aero_kernel_switched(big_r, secs, dcd) if self.unsteady else
                                                  _aero_kernel(big_r, secs, aero, True, dcd)), unroll=True)
        self.aero_set_direct = _StationSet(stations.section_weight, self.n_a, rows_a,
                                           lambda secs: _aero_kernel(big_r, secs, aero, False, dcd))
        fams = {f[0]: f[1:] for f in self.families()}
        self.point_jac = _kernel_jacobian(self.pk.loads, *fams["P"])
        self.aero_jac = _StationSet(stations.section_weight, self.n_a, rows_a,
                                    lambda secs: _aero_kernel_jacobian(big_r, secs, aero, *fams["A"][:2], dcd))
        if self.unsteady:
            self.proj_u = ModalProjection(stations.unsteady_shapes, stations.unsteady_G, stations.unsteady_remainder)
            self.interp_t = ca.DM(stations.interp).T                      # (n_u, n_a)
            rows_u = np.vstack([stations.unsteady_r_over_R * big_r, stations.unsteady_twist,
                                stations.unsteady_chord])
            self.unst_set = _StationSet(stations.unsteady_section_weight, self.n_u, rows_u,
                                        lambda secs: _unsteady_kernel(big_r, secs, True), unroll=True)
            self.unst_set_direct = _StationSet(stations.unsteady_section_weight, self.n_u, rows_u,
                                               lambda secs: _unsteady_kernel(big_r, secs, False))
            self.unst_jac = _StationSet(stations.unsteady_section_weight, self.n_u, rows_u,
                                        lambda secs: _unsteady_kernel_jacobian(big_r, secs, *fams["U"][:2]))
            self.offset_set = _StationSet(stations.unsteady_section_weight, self.n_u, rows_u,
                                          lambda secs: ln_offset_kernel(big_r, secs))

    # -- the graph: kernel inputs (pre), kernels, blade outputs (post) -----------------------------
    def families(self):
        """Kernel families: (key, local inputs, shared inputs, outputs entering the residual)."""
        if self.unsteady:
            a_loc = ("xi", "xi_dot", "xi_ddot", "lam", "lam_dot", "x")
            a_sh = ("theta", "theta_dot", "v0", "w", "v0_dot", "w_dot", "Omega", "rho", "a_sound")
        else:
            a_loc, a_sh = ("xi", "xi_dot", "lam"), ("theta", "theta_dot", "v0", "w", "Omega", "rho", "a_sound")
        fams = [("P", ("xi", "xi_dot", "xi_ddot", "kappa"), ("theta", "v0", "w", "a0", "alpha"),
                 ("l9", "force", "moment")), ("A", a_loc, a_sh, ("L",))]
        if self.unsteady:
            fams.append(("U", ("xi", "xi_dot", "xi_ddot", "lam", "lam_dot", "x"),
                         ("theta", "theta_dot", "v0", "w", "v0_dot", "w_dot", "Omega", "a_sound"), ("K",)))
        return fams

    def pre(self, a: dict, affine: bool) -> dict:
        """Kernel inputs from the blade inputs ``a`` (SX or MX): per family, the per-station
        ("local", (k, n) matrices) and the broadcast ("shared", columns) inputs. ``affine``: at
        zero acceleration-level rates."""
        n_a, n_u = self.n_a, self.n_u
        q, qd = a["q"], a["q_dot"]
        zero3 = ca.DM.zeros(3)
        acc, omgd = (zero3, zero3) if affine else (a["acc_b"], a["omega_dot_b"])
        qdd = None if affine else a["q_ddot"]
        fr = frame_terms(a["psi"], a["Omega"], a["vel_b"], a["omega_b"], acc, omgd, a["g_b"], t_bh=self.t_bh,
                         r_hub_b=self.r_hub)
        pp, pa = self.pk.projection, self.proj_a
        # the foreshortening remainder's node quantities once per blade, for every projection
        # with the same nodes (the beam points' and the stations' integrate over the same nodes)
        nodes = pp.node_terms(q, qd)
        share = lambda proj: nodes if pp.same_nodes(proj) else proj.node_terms(q, qd)  # noqa: E731
        node_of = {"P": nodes, "A": share(pa)}
        ex = {"P": pp.expand(q, qd, qdd, nodes), "A": pa.expand(q, qd, qdd, node_of["A"])}
        gq = {"P": ex["P"]["gq"], "A": ex["A"]["gq"]}
        out = {"fr": fr, "gq": gq, "nodes": node_of}
        out["P"] = {"local": {k: ex["P"][k] for k in ("xi", "xi_dot", "xi_ddot", "kappa")},
                    "shared": {"theta": a["theta"], "v0": fr["v0"], "w": fr["w"], "a0": fr["a0"],
                               "alpha": fr["alpha"]}}
        shared = {"theta": a["theta"], "theta_dot": a["theta_dot"], "v0": fr["v0"], "w": fr["w"],
                  "v0_dot": fr["v0_dot"], "w_dot": fr["alpha"], "Omega": a["Omega"], "rho": a["rho"],
                  "a_sound": a["a_sound"]}
        local = {"xi": ex["A"]["xi"], "xi_dot": ex["A"]["xi_dot"], "xi_ddot": ex["A"]["xi_ddot"], "lam": a["lam"].T,
                 "lam_dot": ca.DM.zeros(1, n_a) if affine else a["lam_dot"].T}
        if self.unsteady:
            x_mat = ca.reshape(a["x_u"], 8, n_u)
            local["x"] = ca.mtimes(x_mat, self.interp_t)                   # spline to the aero stations
            pu = self.proj_u
            node_of["U"] = share(pu)
            ex["U"] = pu.expand(q, qd, qdd, node_of["U"])
            gq["U"] = ex["U"]["gq"]
            out["U"] = {"local": {"xi": ex["U"]["xi"], "xi_dot": ex["U"]["xi_dot"],
                                  "xi_ddot": ex["U"]["xi_ddot"], "lam": a["lam_u"].T,
                                  "lam_dot": ca.DM.zeros(1, n_u) if affine else a["lam_u_dot"].T, "x": x_mat},
                        "shared": shared}
        out["A"] = {"local": local, "shared": shared}
        return out

    def kernels(self, pre: dict, affine: bool) -> dict:
        """Mapped kernels on the kernel inputs (MX)."""
        pk = self.pk
        kern = pk.affine if affine else pk.loads
        # (pk.affine is specialized to zero xi_ddot rows v..phi: pre() gives them at q_ddot = 0)
        res = {"P": _mapped(kern, pk.n_points, unroll=affine)(**pre["P"]["local"], **pre["P"]["shared"], d=pk.data)}
        sens = affine and self.unsteady
        names = ["L", "alpha", "mach", "c"] + (["L1", "g", "c1"] if sens else [])
        res["A"] = (self.aero_set if affine else self.aero_set_direct)(pre["A"]["shared"], pre["A"]["local"], names)
        if self.unsteady:
            res["U"] = (self.unst_set if affine else self.unst_set_direct)(
                pre["U"]["shared"], pre["U"]["local"], ["K", "K1", "g"] if affine else ["K"])
        return res

    def post(self, a: dict, pre: dict, k: dict, affine: bool) -> dict:
        """Blade outputs from the kernels' outputs ``k`` (SX or MX)."""
        n_a, n_u = self.n_a, self.n_u
        pp, pa = self.pk.projection, self.proj_a
        gq, pout, ao = pre["gq"], k["P"], k["A"]
        ones_p = ca.DM.ones(self.pk.n_points, 1)
        residual = (pp.project(pout["l9"][0:6, :], gq["P"], pout["l9"][6:9, :])
                    + root_loads(self.points, a["q"], a["q_dot"])[0])
        f_r = ca.mtimes(pout["force"], ones_p)
        m_r = ca.mtimes(pout["moment"], ones_p)
        lw = ao["L"] * ca.repmat(self.weight.T, 7, 1)
        residual = residual + pa.project(ca.vertcat(lw[0:3, :], ca.DM.zeros(2, n_a), lw[3, :]), gq["A"])
        f_r = f_r + ca.mtimes(ao["L"][0:3, :], self.weight)
        m_r = m_r + ca.mtimes(ao["L"][4:7, :], self.weight)
        force_b, moment_b = hub_loads(pre["fr"]["T_br"], self.r_hub, f_r, m_r)
        out = {"residual": residual, "force_b": force_b, "moment_b": moment_b, "normal_load": ao["L"][2, :].T}
        if "alpha" in ao:
            out.update(alpha=ao["alpha"].T, mach=ao["mach"].T, cl=ao["c"][0, :].T, cd=ao["c"][1, :].T,
                       cm=ao["c"][2, :].T)
        if self.unsteady:
            x_res = -ca.vec(k["U"]["K"])
            out["x_u_res"] = x_res if affine else a["x_u_dot"] + x_res
        else:
            out["x_u_res"] = ca.DM.zeros(8 * n_u) if affine else a["x_u_dot"] * 0
        return out

    def evaluate(self, a: dict, affine: bool) -> dict:
        """Blade outputs from the inputs ``a`` (MX). ``affine``: at zero acceleration-level rates,
        with the rate Jacobian ``"J"`` (:func:`affine_blade`) from the kernels' sensitivities."""
        pre = self.pre(a, affine)
        k = self.kernels(pre, affine)
        out = self.post(a, pre, k, affine)
        if affine:
            out["J"] = self._rate_jacobian(pre["fr"], k["P"], pre["gq"]["P"], k["A"], pre["gq"]["A"],
                                           k.get("U"), pre["gq"].get("U"))
        return out

    def ln_offset(self, a: dict):
        """Offsets ``x - delta`` (8 n_u, stacked like ``x_u``) of the unsteady stations from the
        blade inputs ``a`` (MX; :func:`ln_offset_kernel`): the station kinematics of :meth:`pre`."""
        zero3 = ca.DM.zeros(3)
        fr = frame_terms(a["psi"], a["Omega"], a["vel_b"], a["omega_b"], zero3, zero3, zero3, t_bh=self.t_bh,
                         r_hub_b=self.r_hub)
        pu = self.proj_u
        gq = pu.gq(a["q"])
        local = {"xi": pu.coords(a["q"], gq), "xi_dot": pu.rates(a["q_dot"], gq), "lam": a["lam_u"].T}
        shared = {"theta": a["theta"], "v0": fr["v0"], "w": fr["w"], "Omega": a["Omega"]}
        return ca.vec(self.offset_set(shared, local, ["offset"])["offset"])

    def jacobian_function(self, sizes: dict, name: str) -> ca.Function:
        """``(blade inputs) -> (B, dB/d beta)``: the affine outputs ``B`` (:data:`AFFINE_OUTPUTS`
        stacked) of the blade at the given rates and their Jacobian with respect to all the
        blade's inputs ``beta`` (stacked in :data:`_BLADE_INPUTS` order).

        Structured chain rule: per station, the Jacobian of the kernel with respect to its local
        and shared inputs (SX, mapped); the glue on either side (kernel inputs from the blade
        inputs, blade outputs from the kernel outputs) differentiated symbolically (SX, sparse) --
        ``dB/dbeta = dpost/dbeta + sum_families dpost/dY (BD(J_loc) dX_loc/dbeta + VS(J_sh) dX_sh/dbeta)``.
        """
        fams = self.families()
        sx = {k: ca.SX.sym(k, sizes.get(k, 1)) for k in _BLADE_INPUTS}
        beta = ca.vertcat(*[ca.vec(sx[k]) for k in _BLADE_INPUTS])
        pre = self.pre(sx, affine=False)
        # The axial rows (u, u_dot, u_ddot) of the nodal projections' kernel inputs are
        # differentiated in closed form (_axial_jacobian), the rest by AD
        structured = {key for key, *_ in fams if self._projection(key).nodal}
        xs = []
        for key, loc, sh, _ in fams:
            xs += [ca.vec(ca.vertcat(*[_without_axial(pre[key]["local"][n]) if key in structured and n in _AXIAL_ROWS
                                       else pre[key]["local"][n] for n in loc])),
                   ca.vertcat(*[pre[key]["shared"][n] for n in sh])]
        pre_jac, pre_c = jacobian_split(f"{name}_pre_jacobian", [beta], xs, [beta] * len(xs))
        # Kernel outputs as symbols (the outputs that do not enter B as dummies).
        ysym, yvec = {}, []
        kern_sizes = {"l9": 9, "force": 3, "moment": 3, "L": 7, "K": 8}
        n_of = {"P": self.pk.n_points, "A": self.n_a, "U": self.n_u}
        for key, _, _, outs in fams:
            ysym[key] = {o: ca.SX.sym(f"{key}_{o}", kern_sizes[o], n_of[key]) for o in outs}
            yvec.append(ca.vec(ca.vertcat(*[ysym[key][o] for o in outs])))
        # The modal loads' dependence on q through D (-D l_u, the axial loads) is left to the closed
        # form (ModalProjection.load_hessian): AD sees D as a symbol, substituted afterwards
        post_keys = [key for key in ("P", "A") if key in structured]
        d_sym = {key: ca.SX.sym(f"D_{key}", *pre["gq"][key].shape) for key in post_keys}
        out = self.post(sx, dict(pre, gq={**pre["gq"], **d_sym}), ysym, affine=False)
        b_vec = ca.vertcat(*[out[k] for k in AFFINE_OUTPUTS])
        subst = (ca.vertcat(*[ca.vec(d_sym[key]) for key in post_keys]),
                 ca.vertcat(*[ca.vec(pre["gq"][key]) for key in post_keys])) if post_keys else None
        post_jac, post_c = jacobian_split(f"{name}_post_jacobian", [beta] + yvec, [b_vec] * (1 + len(yvec)),
                                          [beta] + yvec, substitute=subst)
        # The MX graph.
        mx = {k: ca.MX.sym(k, sizes.get(k, 1)) for k in _BLADE_INPUTS}
        beta_mx = ca.vertcat(*[ca.vec(mx[k]) for k in _BLADE_INPUTS])
        pre_mx = self.pre(mx, affine=False)
        jx_mx = [c + v for c, v in zip(pre_c, pre_jac(beta_mx))]
        for i, (key, loc, _, _) in enumerate(fams):
            if key in structured:
                jx_mx[2 * i] = jx_mx[2 * i] + self._axial_jacobian(key, loc, pre_mx, mx["q_ddot"], sizes)
        kj = {"P": self.point_jac, "A": self.aero_jac}
        if self.unsteady:
            kj["U"] = self.unst_jac
        yvals, parts = [], []
        for i, (key, loc, sh, outs) in enumerate(fams):
            n = n_of[key]
            if key == "P":
                res = self.point_jac.map(n, "serial")(**pre_mx["P"]["local"], **pre_mx["P"]["shared"],
                                                       d=self.pk.data)
            else:
                res = kj[key](pre_mx[key]["shared"], pre_mx[key]["local"],
                              ["y", "J_loc", "J_sh_T"] + (["K1", "g"] if key == "U" else []))
                if key == "U":
                    factors = self._unsteady_rate_factors(pre_mx, res["K1"], res["g"], sizes)
            k_out = res["y"].size1()
            k_loc = res["J_loc"].size2() // n
            yvals.append(ca.vec(res["y"]))
            parts.append((block_diagonal(res["J_loc"], k_out, n, k_loc), res["J_sh_T"].T, jx_mx[2 * i],
                          jx_mx[2 * i + 1]))
        pj = [c + v for c, v in zip(post_c, post_jac(beta_mx, *yvals))]
        kernel_out = {key: self._unstack(key, yvals[i], fams[i][3], n_of[key]) for i, (key, *_r) in enumerate(fams)}
        b_val = self.post(mx, pre_mx, kernel_out, affine=False)
        products = []
        if post_keys:
            # the axial loads, as in post()
            axial = {"P": kernel_out["P"]["l9"][0, :], "A": kernel_out["A"]["L"][0, :] * self.weight.T}
            hess = sum(self._projection(key).load_hessian(pre_mx["nodes"][key], axial[key].T) for key in post_keys)
            m, n_b, n_beta = self.m, b_vec.size1(), beta.size1()
            q0 = _beta_offsets(sizes)["q"]
            rows = ca.DM(ca.Sparsity.triplet(n_b, m, list(range(m)), list(range(m))), 1.0)      # the residual rows
            cols = ca.DM(ca.Sparsity.triplet(m, n_beta, list(range(m)), list(range(q0, q0 + m))), 1.0)  # q
            products.append((rows, ca.mtimes(hess, cols)))
        for (bd, vs, jxl, jxs), jby in zip(parts, pj[1:]):
            products += [(ca.mtimes(jby, bd), jxl), (ca.mtimes(jby, vs), jxs)]
        # the terms accumulated into the pattern of the whole sum (no projections per "+")
        jac = sum_of_products(pj[0], products)
        outs, onames = [ca.vertcat(*[b_val[k] for k in AFFINE_OUTPUTS]), jac], ["B", "dB"]
        if self.unsteady:
            outs, onames = outs + list(factors), onames + ["K1", "dalpha_u_dot"]
        return ca.Function(name, [mx[k] for k in _BLADE_INPUTS], outs, list(_BLADE_INPUTS), onames)

    def _projection(self, key: str):
        return {"P": self.pk.projection, "A": self.proj_a, "U": getattr(self, "proj_u", None)}[key]

    def _axial_jacobian(self, key: str, loc: tuple, pre: dict, qdd, sizes: dict):
        """The axial rows of ``d vec(X_loc) / d beta`` of family ``key`` (MX, sparse): the
        derivatives of ``u, u_dot, u_ddot`` at each station with respect to ``q, q_dot, q_ddot``
        (:meth:`helisym.model.blade_dynamics.ModalProjection.rate_derivatives`); zero elsewhere."""
        proj = self._projection(key)
        m, n = proj.m, proj.n
        rd = proj.rate_derivatives(pre["nodes"][key], qdd)
        src = ca.vertcat(ca.vec(-pre["gq"][key]), ca.vec(rd["ud_q"]), ca.vec(rd["udd_q"]), ca.vec(2.0 * rd["ud_q"]))
        off = dict(zip(loc, np.cumsum([0] + [_LOCAL_ROWS[name] for name in loc]).tolist()))
        k_loc = sum(_LOCAL_ROWS[name] for name in loc)
        start = _beta_offsets(sizes)
        # (row in the station's block, beta column start, source block): -D^T = -gq^T (block 0),
        # d u_dot / d q (1), d u_ddot / d q (2), d u_ddot / d q_dot = 2 d u_dot / d q (3)
        entries = [("xi", "q", 0), ("xi_dot", "q", 1), ("xi_dot", "q_dot", 0),
                   ("xi_ddot", "q", 2), ("xi_ddot", "q_dot", 3), ("xi_ddot", "q_ddot", 0)]
        trip = [(s * k_loc + off[r], start[c] + j, blk * m * n + j + m * s)
                for r, c, blk in entries if r in off for s in range(n) for j in range(m)]
        trip.sort(key=lambda t: (t[1], t[0]))                      # column-major nonzero order
        n_beta = start[_BLADE_INPUTS[-1]] + sizes.get(_BLADE_INPUTS[-1], 1)
        sp = ca.Sparsity.triplet(k_loc * n, n_beta, [t[0] for t in trip], [t[1] for t in trip])
        return ca.MX(sp, src[[t[2] for t in trip]])

    def _unsteady_rate_factors(self, pre: dict, k1, g, sizes: dict):
        """The rate part of the unsteady rows of ``dB`` as factors (MX): ``K1`` (8, n_u), the
        stations' ``dK / d alpha_u_dot``, and ``d alpha_u_dot / d beta`` (n_u, n_beta), nonzero in
        the acceleration-level rate inputs' columns only. Their product, per station the outer
        product ``-K1_s (d alpha_u_dot_s / d beta)``, is the rate columns of the ``x_u_res`` rows of
        ``dB`` (rank one per station): the assembly's implicit-function step multiplies by the
        narrow factor instead of the 8 n_u rows (issue #13)."""
        m, n_u = self.m, self.n_u
        # alpha_u_dot per station against [q_ddot; zeta] (zeta = P [V_dot; omega_dot] + const), as
        # in _rate_jacobian, then against [q_ddot; V_dot; omega_dot]
        gzu = _rate_sensitivity(self.proj_u, pre["gq"]["U"], g)
        s_rates = ca.mtimes(gzu.T, ca.diagcat(ca.DM.eye(m), pre["fr"]["P"]))          # (n_u, M + 6)
        cols = {"q_ddot": s_rates[:, 0:m], "acc_b": s_rates[:, m:m + 3], "omega_dot_b": s_rates[:, m + 3:m + 6],
                "lam_u_dot": ca.diag(g[9, :])}
        blocks = [cols[k] if k in cols else ca.MX(n_u, sizes.get(k, 1)) for k in _BLADE_INPUTS]
        return k1, ca.horzcat(*blocks)

    @staticmethod
    def _unstack(key, yvec, outs, n):
        sizes = {"l9": 9, "force": 3, "moment": 3, "L": 7, "K": 8}
        k_out = sum(sizes[o] for o in outs)
        y = ca.reshape(yvec, k_out, n)
        res, i = {}, 0
        for o in outs:
            res[o] = y[i:i + sizes[o], :]
            i += sizes[o]
        return res

    def _rate_jacobian(self, fr, pout, gq_p, ao, gq_a, uo, gq_u):
        """Exact Jacobian of the affine outputs with respect to the rates (:func:`affine_blade`).

        Rotating-frame loads ``[Q; F_r; M_r]`` depend on ``[q_ddot; zeta]``, ``zeta`` the rates of the
        frame (``[a0 | v0_dot; alpha | w_dot]``, ``P [V_dot; omega_dot]`` plus a constant,
        :func:`frame_terms`): through the points (``sum_p B_p^T D_p B_p`` and the like) and through
        the stations' ``alpha_u_dot`` (rank one per station: load sensitivity times ``g``).
        """
        m, n_a, n_u = self.m, self.n_a, self.n_u
        pp, n_p = self.pk.projection, self.pk.n_points
        bst = pp.stacked(gq_p)                                                       # (6 n_p, M)
        if self.pk.inertia is not None:                                 # sum_p B_p^T D_p B_p, structured
            j_qq = modal_mass(pp, self.pk.inertia, gq_p, pout["D_ll"])
        else:
            j_qq = ca.mtimes(bst.T, ca.mtimes(block_diagonal(pout["D_ll"], 6, n_p), bst))
        j_zq = ca.mtimes(pout["D_lr_T"], bst)                           # (6, M): D_fl = D_lr^T (symmetric inertia)
        j_qz = j_zq.T                                                   # (M, 6) = bst^T D_lr_T^T, the same product
        j_zz = ca.mtimes(pout["D_fr"], ca.sparsify(ca.DM(np.tile(np.eye(6), (n_p, 1)))))  # (6, 6): sum over points
        j_r = ca.vertcat(ca.horzcat(j_qq, j_qz), ca.horzcat(j_zq, j_zz))               # (M + 6, M + 6)
        p6, q6 = fr["P"], hub_load_map(fr["T_br"], self.r_hub)
        n_r = m + 6
        right = ca.diagcat(ca.DM.eye(m), p6)
        left = ca.diagcat(ca.DM.eye(m), q6)
        if not self.unsteady:
            top = ca.mtimes(left, ca.mtimes(j_r, right))
            return ca.diagcat(top, ca.MX(n_a + 8 * n_u, n_a + n_u))
        pa = self.proj_a
        w_row = self.weight.T
        l1, g = ao["L1"], ao["g"]
        # alpha_u_dot sensitivity per station to [q_ddot; zeta] and the loads' per unit alpha_u_dot.
        gz = _rate_sensitivity(pa, gq_a, g)
        lz = ca.vertcat(pa.columns(gq_a, l1[0, :], l1[1, :], l1[2, :], l1[3, :]), l1[0:3, :], l1[4:7, :])
        lzw = lz * ca.repmat(w_row, n_r, 1)
        j_r = j_r + ca.mtimes(lzw, gz.T)
        j_lam = lzw * ca.repmat(g[9, :], n_r, 1)                                        # (M + 6, n_a)
        f1z = l1[2, :]
        j_n = gz.T * ca.repmat(f1z.T, 1, n_r)                                           # (n_a, M + 6)
        j_n_lam = ca.diag(f1z * g[9, :])
        pu = self.proj_u
        gu = uo["g"]
        gzu = _rate_sensitivity(pu, gq_u, gu)
        k1 = uo["K1"]
        # (8 n_u, M + 6) already times the frame map: the station sensitivities (M + 6 rows, n_u
        # columns) take it before the per-station gains spread them to 8 rows each
        j_x_right = -ca.mtimes(block_diagonal(k1, 8, n_u, 1), ca.mtimes(gzu.T, right))
        j_x_lam = -block_diagonal(k1 * ca.repmat(gu[9, :], 8, 1), 8, n_u, 1)             # (8 n_u, n_u)
        rows_top = ca.horzcat(ca.mtimes(left, ca.mtimes(j_r, right)), ca.mtimes(left, j_lam), ca.MX(n_r, n_u))
        rows_n = ca.horzcat(ca.mtimes(j_n, right), j_n_lam, ca.MX(n_a, n_u))
        rows_x = ca.horzcat(j_x_right, ca.MX(8 * n_u, n_a), j_x_lam)
        return ca.vertcat(rows_top, rows_n, rows_x)


def build_blade_functions(rotor, modes, points: BeamPoints, stations: AeroStations, *, r_hub_b,
                          aero: str = "unsteady", name: str = "blade") -> BladeFunctions:
    """The reference blade (:func:`build_blade`) and its affine split (:func:`affine_blade`).

    Both are MX Functions over the same SX kernels -- one structural point
    (:func:`helisym.model.blade_dynamics.build_point_kernels`), one aerodynamic station and one
    unsteady station per airfoil blend -- each ``map``-ped over its stations. The kernels work in
    the rotating frame and in local coordinates (the hub motion enters once per blade through
    :func:`helisym.model.blade_dynamics.frame_terms`, the modal expansion through constant matrices,
    :class:`helisym.model.blade_dynamics.ModalProjection`), so they do not depend on the azimuth or
    on the number of modes. The affine split uses the kernels' own exact sensitivities: the mass
    matrices of the points and, per station, the rank-one dependence of the noncirculatory loads on
    ``alpha_u_dot``.
    """
    if aero not in AERO_MODELS:
        raise ValueError(f"aero must be one of {AERO_MODELS}, got {aero!r}")
    bl = _Blade(rotor, modes, points, stations, r_hub_b, aero, name)
    m, n_a, n_u = bl.m, bl.n_a, bl.n_u
    sizes = {"q": m, "q_dot": m, "q_ddot": m, "x_u": 8 * n_u, "x_u_dot": 8 * n_u, "vel_b": 3, "omega_b": 3,
             "acc_b": 3, "omega_dot_b": 3, "g_b": 3, "lam": n_a, "lam_dot": n_a, "lam_u": n_u, "lam_u_dot": n_u}
    syms = {k: ca.MX.sym(k, sizes.get(k, 1)) for k in _BLADE_INPUTS}
    out = bl.evaluate(syms, affine=False)
    onames = ["residual", "x_u_res", "force_b", "moment_b", "normal_load", "alpha", "mach", "cl", "cd", "cm"]
    # ca.cse on the MX graphs: the families' glue repeats products (the same constant matrix times
    # the same input), which the MX graph otherwise evaluates each time
    blade = ca.Function(name, [syms[k] for k in _BLADE_INPUTS], ca.cse([out[k] for k in onames]), list(_BLADE_INPUTS),
                        onames)
    out0 = bl.evaluate(syms, affine=True)
    ins = [k for k in _BLADE_INPUTS if k not in RATE_INPUTS + ("x_u_dot",)]
    stacked = ca.vertcat(*[out0[k] for k in AFFINE_OUTPUTS])
    affine = ca.Function(f"{name}_affine", [syms[k] for k in ins],
                         ca.cse([stacked, out0["J"]] + [out0[k] for k in ("alpha", "mach", "cl", "cd", "cm")]), ins,
                         ["out0", "J", "alpha", "mach", "cl", "cd", "cm"])
    jacobian = bl.jacobian_function(sizes, f"{name}_jacobian")
    ln_offset = None
    if bl.unsteady:
        o_ins = ("q", "q_dot", "psi", "Omega", "theta", "vel_b", "omega_b", "lam_u")
        ln_offset = ca.Function(f"{name}_ln_offset", [syms[k] for k in o_ins], [bl.ln_offset(syms)], list(o_ins),
                                ["ln_offset"])
    return BladeFunctions(blade=blade, affine=affine, jacobian=jacobian, ln_offset=ln_offset)


def build_blade(rotor, modes, points: BeamPoints, stations: AeroStations, *, r_hub_b, aero: str = "unsteady",
                name: str = "blade") -> ca.Function:
    """The residual Function of one blade (structure + aerodynamics).

    Parameters
    ----------
    rotor : MainRotor
    modes : BladeModes
    points : BeamPoints
        Structural points (:func:`helisym.model.blade_dynamics.beam_points`).
    stations : AeroStations
    r_hub_b : (3,) hub position in body axes relative to the reference point [m]
    aero : {"unsteady", "quasi_steady"}

    Returns
    -------
    casadi.Function
        Inputs: ``q, q_dot, q_ddot`` (M); ``x_u, x_u_dot`` (8 n_u, unused for quasi-steady);
        ``psi`` [rad], ``Omega`` [rad/s], ``theta, theta_dot`` (root pitch [rad] and its time rate);
        ``vel_b, omega_b, acc_b, omega_dot_b, g_b`` (3 each); ``lam, lam_dot`` (n_aero induced
        inflow at the stations, positive down, units of Omega R, and its time rate [1/s]);
        ``lam_u, lam_u_dot`` (the same at the n_u unsteady stations);
        ``rho`` [kg/m^3], ``a_sound`` [m/s].
        Outputs: ``residual`` (M) blade equations, zero on the motion; ``x_u_res`` (8 n_u)
        unsteady-state residual ``x_u_dot - f_U`` (zero vector for quasi-steady); ``force_b``,
        ``moment_b`` (3 each) total load of the blade on the airframe (inertia, weight,
        aerodynamics) about the reference point, body axes [N, N m]; ``normal_load`` (n_aero)
        section load along the rotor thrust axis [N/m] (inflow forcing); ``alpha`` (n_aero) [rad],
        ``mach`` (n_aero), ``cl, cd, cm`` (n_aero).
        An MX Function over mapped SX kernels (:func:`build_blade_functions`).
    """
    return build_blade_functions(rotor, modes, points, stations, r_hub_b=r_hub_b, aero=aero, name=name).blade


def affine_blade(blade: ca.Function) -> ca.Function:
    """A blade Function split into its value at zero rates and its (exact) rate Jacobian.

    Every output of :func:`build_blade` is affine in the acceleration-level inputs
    :data:`RATE_INPUTS` (blade and body accelerations, inflow rates): inertia is linear in them and
    the noncirculatory unsteady loads are linear in ``alpha_dot``, itself linear in them. So

        out = out_0 + J [q_ddot; acc_b; omega_dot_b; lam_dot; lam_u_dot],

    with ``out`` the stack of :data:`AFFINE_OUTPUTS` (and ``x_u_res`` also carrying ``+ x_u_dot``).
    This generic version differentiates any blade Function (MX AD); the model uses the structured
    split of :func:`build_blade_functions`, which is the same to round-off and much cheaper.

    Returns
    -------
    casadi.Function
        Inputs: the blade's, without the rate inputs and ``x_u_dot``; outputs: ``out0`` (stacked
        affine outputs at zero rates), ``J`` (their Jacobian with respect to the stacked rates),
        and the blade's other outputs (alpha, mach, cl, cd, cm at zero rates).
    """
    syms = {n: ca.MX.sym(n, blade.sparsity_in(n)) for n in blade.name_in()}
    out = blade(**syms)
    stacked = ca.vertcat(*[out[n] if out[n].size2() == 1 else out[n].T for n in AFFINE_OUTPUTS])
    rates = ca.vertcat(*[syms[n] for n in RATE_INPUTS])
    jac = ca.jacobian(stacked, rates)
    keys = [syms[n] for n in RATE_INPUTS + ("x_u_dot",)]
    vals = [ca.DM.zeros(k.sparsity()) for k in keys]
    outs0 = ca.graph_substitute([stacked, jac] + [out[n] for n in ("alpha", "mach", "cl", "cd", "cm")], keys, vals)
    ins = [n for n in blade.name_in() if n not in RATE_INPUTS + ("x_u_dot",)]
    return ca.Function(f"{blade.name()}_affine", [syms[n] for n in ins], outs0, ins,
                       ["out0", "J", "alpha", "mach", "cl", "cd", "cm"])
