"""Nonlinear blade dynamics in modal coordinates: moderately large flap-lag-torsion deflections.

The equations of one blade are not derived by hand. We write the **position of every material
point** of the deformed blade as a function of the modal coordinates ``q`` and the azimuth ``psi``,
and let CasADi's automatic differentiation produce velocities, accelerations and the virtual-work
terms (d'Alembert's principle, Kane's form):

    Q_inertial = - sum_p m_p (a_p - g)^T  d rho_p / d q,         (inertia and gravity)
    Q_elastic  = - dU / dq,                                       (strain energy, root springs)
    Q_aero     =   sum_s f_s^T d rho_s / d q,                     (section loads; see the rotor model)

Kinematics (rotating frame ``_r``: x outboard, y toward the leading edge, z up; conventions.md).
At a spanwise point of the elastic axis at radius ``r`` the modal expansion gives lag ``v``, flap
``w``, torsion ``phi`` and slopes ``v'``, ``w'``; the axial foreshortening of the inextensional beam
is ``u = int_e^r (sqrt(1 - v'^2 - w'^2) - 1) dx``: its quadratic part ``-1/2 q^T G q`` with exact
matrices, the rest from the slopes at fixed nodes (:class:`ModalProjection`, :class:`AxialRemainder`).
The centrifugal stiffening comes out of the kinetic energy of the inward motion, and with the exact
foreshortening a point of a rigidly lagging blade stays on its circle about the hinge: the
quadratic ``u`` alone put it on a parabola, whose extra inward motion ``u^2`` made the centrifugal
lag restoring moment ``Omega^2 (e S zeta - I zeta^3 / 2)`` fold at ``zeta = sqrt(2 e S / 3 I)``
(14 deg on the UH-60A) and gave the trim a second, unstable lag equilibrium near 20 deg
(issue #18; ``tests/model/test_blade_foreshortening.py``). The section's rotation is

    C = R_z(v') R_y(-w') R_x(theta + phi),

lag-like rotation, then flap-like, then pitch plus elastic twist (the Hodges-Dowell sequence with
angles equal to the slopes, NASA TN D-7818, 1974). A mass point at chordwise ``eta`` and normal
``zeta`` of the section sits at ``rho = [r + u, v, w] + C [0, eta, zeta]``. Each section's mass
distribution enters through its moments up to the second (mass, mass-centre offset, chordwise and
normal radii of gyration), exact for a rigid section, so the rotary inertia, the propeller moment
and the mass-offset couplings follow without further terms.

Strain energy: the curvatures of the deformed axis are ``kappa = axial(C^T dC/dx)`` (twist rate,
flap and lag bending in section principal axes), minus those of the undeformed blade (built-in
twist); ``U = 1/2 int [GJ dk1^2 + EI_flap dk2^2 + EI_lag dk3^2] dx + 1/2 k_lag v'(e)^2 +
1/2 k_pitch phi(e)^2``.

Ordering: the energies are correct to third order in the deflections and the equations to second
order -- the moderately large deflection theory of Hodges & Dowell -- while every term of that order
is produced by AD, not by an ordering scheme applied by hand (rotations exact for the chosen angles,
the axial displacement exact for the inextensional axis). Higher-order terms are not dropped: they
are those of the exact inextensional geometry, not of a truncated one, so the static restoring
moments stay monotonic at large deflections. The equations are linear in the
accelerations (``q_ddot``, and the hub's linear and angular accelerations), which the rotor model
uses to assemble an explicit ``y_dot = f(y, u, t)``.

Hub motion: the hub is carried by the body, whose reference point moves with body-axis velocity
``V`` and angular velocity ``omega`` (accelerations ``V_dot``, ``omega_dot``); ``rho_b = r_hub + T_bh
T_hr(psi) rho_r`` in body axes, with the shaft tilt in ``T_bh``. The acceleration of a point is

    a = V_dot + omega x V + omega_dot x rho + omega x (omega x rho) + 2 omega x rho' + rho'',

``rho' = (d rho / d(q, psi)) [q_dot, Omega]`` and ``rho''`` by a second forward AD pass, plus
``(d rho / dq) q_ddot``.

Evaluation (the same equations, arranged for speed). The per-point work is written in the
rotating frame: :func:`frame_terms` carries the hub motion to it once per blade (hub-centre
velocity and acceleration less gravity, angular velocity and acceleration of the frame), so a
point's acceleration is ``a0 + alpha x rho + w x (w x rho) + 2 w x rho' + rho''`` with ``rho`` and its
derivatives relative to the frame -- the formula above, rotated. The pose depends on the modal
coordinates only through the local deflections ``xi = [u, v, w, v', w', phi]`` and the curvature
terms ``[V'' q, W'' q, F' q]``; the point kernel (:func:`build_point_kernels`) is written in them
and the modal expansion is a set of constant matrices (:class:`ModalProjection`): ``xi = B q``
with ``B = d xi / dq`` (its ``u`` row ``-(G q)^T``), generalized forces ``B^T l``. AD of the
kernel with respect to ``xi`` (six variables, whatever the number of modes) replaces AD with
respect to ``q``; the strain energy uses the curvature of the rotation sequence written out, and
the rotation's time rates and the virtual work of the section's moments are written out from the
section's angular velocity (:func:`section_rates`; the same values as AD, issue #13).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

__all__ = ["AxialRemainder", "axial_eta", "axial_remainder", "BeamPoints", "PointKernels", "POINT_RATES", "beam_points", "foreshortening", "build_blade_dynamics",
           "build_point_kernels", "block_diagonal", "modal_mass", "PointInertia", "frame_terms", "hub_frame", "hub_load_map", "hub_loads",
           "local_pose", "ModalProjection", "root_loads", "rotating_to_hub", "section_pose", "section_rates"]


@dataclass(frozen=True)
class BeamPoints:
    """Spanwise points of one blade at which inertia and strain energy are evaluated.

    Distributed properties enter through quadrature weights; lumped masses are points with zero
    stiffness. Shapes are the modal matrices evaluated at the points (``n_points x n_modes``).

    Attributes
    ----------
    r : (n,) radial position of the elastic axis from the rotor centre [m]
    mass : (n,) mass of the point [kg] (distributed mass times quadrature weight, or lumped mass)
    eta_cg : (n,) chordwise offset of the mass centre ahead of the elastic axis [m]
    k_chord2, k_normal2 : (n,) squared mass radii of gyration about the section mass centre,
        along the chord and normal to it [m^2] (their sum is the polar value)
    ei_flap, ei_lag, gj : (n,) stiffness times quadrature weight [N m^3]
    twist, twist_rate : (n,) built-in twist [rad] and its spanwise derivative [rad/m]
    W, Wp, Wpp, V, Vp, Vpp, F, Fp : (n, M) flap, lag, torsion shapes and spanwise derivatives
    G : (n, M, M) foreshortening matrices of the quadratic part, ``-1/2 q^T G q``
    remainder : AxialRemainder or None, higher-order part of the foreshortening (:class:`ModalProjection`)
    root_Vp, root_F, root_Wp : (M,) lag slope, torsion and flap slope of the modes at the root
    flap_spring, lag_spring, lag_damper, pitch_link : root flap and lag springs [N m/rad], lag
        damper [N m s/rad], pitch-link torsional spring [N m/rad]
    """

    r: np.ndarray
    mass: np.ndarray
    eta_cg: np.ndarray
    k_chord2: np.ndarray
    k_normal2: np.ndarray
    ei_flap: np.ndarray
    ei_lag: np.ndarray
    gj: np.ndarray
    twist: np.ndarray
    twist_rate: np.ndarray
    W: np.ndarray
    Wp: np.ndarray
    Wpp: np.ndarray
    V: np.ndarray
    Vp: np.ndarray
    Vpp: np.ndarray
    F: np.ndarray
    Fp: np.ndarray
    G: np.ndarray
    root_Vp: np.ndarray
    root_F: np.ndarray
    root_Wp: np.ndarray | None = None
    remainder: "AxialRemainder | None" = None
    flap_spring: float = 0.0
    lag_spring: float = 0.0
    lag_damper: float = 0.0
    pitch_link: float = 0.0
    names: tuple[str, ...] = field(default=())

    @property
    def n_points(self) -> int:
        """Number of material points (quadrature points of the blade)."""
        return int(np.asarray(self.r).size)

    @property
    def n_modes(self) -> int:
        """Number of blade modes of the modal expansion (columns of ``W``)."""
        return int(np.asarray(self.W).shape[1])

    def packed(self) -> np.ndarray:
        """Per-point data stacked column-wise, one column per point (the map's data input)."""
        cols = [self.r, self.mass, self.eta_cg, self.k_chord2, self.k_normal2, self.ei_flap,
                self.ei_lag, self.gj, self.twist, self.twist_rate]
        scal = np.vstack([np.asarray(c, float).reshape(1, -1) for c in cols])
        shapes = np.vstack([np.asarray(s, float).T for s in
                            (self.W, self.Wp, self.Wpp, self.V, self.Vp, self.Vpp, self.F, self.Fp)])
        g = np.asarray(self.G, float).reshape(self.n_points, -1).T
        return np.vstack([scal, shapes, g])


def _rx(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def _ry(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _rz(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def rotating_to_hub(psi, rotation: str = "ccw"):
    """``T_hr(psi)``: columns are the rotating axes (outboard, lead, up) in hub axes.

    Hub axes: x forward, y starboard, z down along the shaft. ``psi = 0`` points aft. For a
    counter-clockwise rotor (seen from above) the blade at ``psi`` points along
    ``(-cos psi, sin psi, 0)`` and moves along ``(sin psi, cos psi, 0)``.

    Raises
    ------
    NotImplementedError
        For a clockwise rotor: its (outboard, lead, up) frame is left-handed and needs the mirrored
        formulation, not yet written.
    """
    if rotation != "ccw":
        raise NotImplementedError("clockwise main rotors are not supported yet by the blade dynamics")
    c, s = ca.cos(psi), ca.sin(psi)
    ex = ca.vertcat(-c, s, 0)
    ey = ca.vertcat(s, c, 0)
    ez = ca.vertcat(0, 0, -1)
    return ca.horzcat(ex, ey, ez)


def hub_frame(shaft_tilt: float) -> np.ndarray:
    """``T_bh``: hub axes in body axes for a shaft tilted forward by ``shaft_tilt`` [rad]."""
    g = shaft_tilt
    return np.array([[np.cos(g), 0.0, -np.sin(g)], [0.0, 1.0, 0.0], [np.sin(g), 0.0, np.cos(g)]])


def local_pose(xi, r, theta_total):
    """Elastic-axis point and section rotation from the local deflections ``xi``.

    ``xi = [u, v, w, v', w', phi]`` (axial, lag and flap displacements, lag and flap slopes,
    elastic torsion) of a point at radius ``r`` [m] with blade pitch plus built-in twist
    ``theta_total`` [rad]: ``rho = [r + u, v, w]`` and ``C = R_z(v') R_y(-w') R_x(theta + phi)``
    (module docstring), rotating frame. The modal expansion enters only through ``xi``.
    """
    u, vv, ww, a, b, ph = (xi[i] for i in range(6))
    c = ca.mtimes([_rz(a), _ry(-b), _rx(theta_total + ph)])
    return ca.vertcat(r + u, vv, ww), c


def section_pose(q, shapes, g_mat, r, theta_total):
    """Position of the elastic-axis point and rotation of the section, in the rotating frame.

    Parameters
    ----------
    q : (M,) modal coordinates
    shapes : sequence of 8 (M,) rows ``W, W', W'', V, V', V'', F, F'`` at the point
    g_mat : (M, M) foreshortening matrix at the point, ``u = -1/2 q^T G q``
    r : radius of the point on the undeformed elastic axis [m]
    theta_total : blade pitch plus built-in twist at the point [rad]

    Returns
    -------
    rho : (3,) position ``[r + u, v, w]`` [m]; ``C`` : (3, 3) section-to-rotating rotation;
    angles : ``[v', w', phi]``.
    """
    w_s, wp_s, _, v_s, vp_s, _, f_s, _ = shapes
    vv, ww = ca.dot(v_s, q), ca.dot(w_s, q)
    a, b = ca.dot(vp_s, q), ca.dot(wp_s, q)
    ph = ca.dot(f_s, q)
    u = -0.5 * ca.mtimes([q.T, g_mat, q])
    rho, c = local_pose(ca.vertcat(u, vv, ww, a, b, ph), r, theta_total)
    return rho, c, ca.vertcat(a, b, ph)


#: Acceleration-level inputs of the point kernel (the loads are linear in them): the local
#: accelerations, the hub centre's acceleration less gravity and the angular acceleration of the
#: rotating frame, both in rotating axes (:func:`frame_terms`).
POINT_RATES = ("xi_ddot", "a0", "alpha")
_POINT_INPUTS = ("xi", "xi_dot", "xi_ddot", "kappa", "theta", "v0", "w", "a0", "alpha", "d")
#: Per-point data of the kernel (the first rows of :meth:`BeamPoints.packed`).
N_POINT_DATA = 10
#: Largest difference, relative to the largest entry, between the foreshortening matrices ``G``
#: and their node-rule reconstruction for :class:`ModalProjection`'s nodal form (the UH-60A's:
#: 5e-16; a rule that were not exact would miss by the quadrature error, orders larger).
NODAL_G_TOL = 1e-12
_E_Z = ca.DM([0.0, 0.0, 1.0])


class ModalProjection:
    """The modal expansion at a set of spanwise stations, as constant matrices (SX or MX use).

    Kernels work in local coordinates ``xi = [u, v, w, v', w', phi]`` (:func:`local_pose`) and the
    curvature terms ``kappa = [V'' q, W'' q, F' q]``; this object carries the modal coordinates to
    them and the local generalized loads back, with the shapes and foreshortening matrices held as
    constants (a few matrix products per blade instead of modal algebra at every station).

    The axial displacement is the inextensional foreshortening (:class:`AxialRemainder`)

        u(r) = -1/2 q^T G(r) q + sum_k L(r, k) eta(s_k),   s = v'^2 + w'^2,
        eta(s) = sqrt(1 - s) - 1 + s / 2,

    the exact ``u' = sqrt(1 - v'^2 - w'^2) - 1`` split into its quadratic part (exact matrices
    ``G``) and the higher-order remainder ``eta`` integrated from the slopes at fixed nodes.
    ``d u / d q = -D^T`` with ``D = G q - 2 sum_k L(r, k) eta'(s_k) (V'_k^T v'_k + W'_k^T w'_k)``,
    the matrix every method below passes around as ``gq``.

    Nodal form (``nodal``, the default where it holds). The remainder's node rule integrates the
    quadratic part exactly as well: on each element the slopes of the cubic Hermite shapes are
    quadratic, ``V'^T V' + W'^T W'`` quartic, and the rule of :func:`axial_remainder` (6 nodes per
    element) is exact to degree 5 on a partial element, 11 on a whole one, so ``G(r) = sum_k L(r,
    k) (V'_k^T V'_k + W'_k^T W'_k)``. Then

        u = sum_k L(r, k) (eta(s_k) - s_k / 2),    D = sum_k L(r, k) c_k (V'_k^T v'_k + W'_k^T w'_k),
        c = 1 - 2 eta'(s) = 1 / sqrt(1 - s),

    and ``q_dot^T G q_dot = sum_k L(r, k) (v'_dot_k^2 + w'_dot_k^2)``: the same values (round-off
    apart) from the node slopes that the remainder computes anyway, without the ``n M x M``
    products with ``G`` (issue #13). The identity is checked at construction (largest difference
    of the two ``G`` within :data:`NODAL_G_TOL` of the largest entry, or ``ValueError``); shapes
    that are not piecewise polynomials of that degree must use ``nodal=False``.

    Parameters
    ----------
    shapes : (8, n, M) array
        ``W, W', W'', V, V', V'', F, F'`` at the stations.
    g : (n, M, M) array
        Foreshortening matrices of the quadratic part, ``-1/2 q^T G q``.
    remainder : AxialRemainder, optional
        Higher-order part at the same stations; ``None``: the quadratic foreshortening alone
        (second-order positions, whose centrifugal lag stiffness folds near 14 deg: docs/blade.md).
    nodal : bool, optional
        Compute the quadratic part from the remainder's nodes (nodal form above). Default: with
        a remainder. ``False``: from the matrices ``G`` (the form the nodal one is checked against).
    """

    def __init__(self, shapes, g, remainder: "AxialRemainder | None" = None, nodal: bool | None = None):
        shapes = np.asarray(shapes, float)
        g = np.asarray(g, float)
        w_, wp, wpp, v_, vp, vpp, f_, fp = shapes
        self.n, self.m = v_.shape
        # Rows (k + 5 s): v, w, v', w', phi of station s; (k + 3 s): V'', W'', F'.
        self.rows5 = np.stack([v_, w_, vp, wp, f_], axis=1)                 # (n, 5, M): rows v..phi of B_s
        self.sh5 = ca.DM(self.rows5.reshape(5 * self.n, self.m))
        self.k3 = ca.DM(np.stack([vpp, wpp, fp], axis=1).reshape(3 * self.n, self.m))
        self.g_stack = ca.DM(g.reshape(self.n * self.m, self.m))       # rows (i + M s) = G_s[i, :]
        # (M, n) shape columns for per-station projections.
        self.v_t, self.w_t, self.f_t = ca.DM(v_.T), ca.DM(w_.T), ca.DM(f_.T)
        self.remainder = remainder
        if remainder is not None:
            if remainder.weights.shape[0] != self.n or remainder.node_vp.shape[1] != self.m:
                raise ValueError(f"remainder: weights {remainder.weights.shape} and node slopes "
                                 f"{remainder.node_vp.shape} do not match {self.n} stations x {self.m} modes")
            self.node_vp, self.node_wp = ca.DM(remainder.node_vp), ca.DM(remainder.node_wp)
            self._rule = _node_rule(np.asarray(remainder.weights, float), remainder.element_weights)
        self.nodal = remainder is not None if nodal is None else bool(nodal)
        if self.nodal:
            if remainder is None:
                raise ValueError("nodal=True needs the foreshortening remainder (its nodes and weights)")
            g_nodes = (np.einsum("sk,ki,kj->sij", remainder.weights, remainder.node_vp, remainder.node_vp)
                       + np.einsum("sk,ki,kj->sij", remainder.weights, remainder.node_wp, remainder.node_wp))
            err, scale = float(np.max(np.abs(g_nodes - g), initial=0.0)), float(np.max(np.abs(g), initial=0.0))
            if err > NODAL_G_TOL * max(scale, 1e-300):
                raise ValueError(f"nodal foreshortening: the remainder's node rule gives G within {err:.1e} of "
                                 f"the exact matrices (largest entry {scale:.1e}; expected <= {NODAL_G_TOL:g} "
                                 "relative): the rule does not integrate v'^2 + w'^2 exactly (too few nodes per "
                                 "element, or slopes that are not piecewise quadratic); use nodal=False")

    def _g_lin(self, x):
        return ca.reshape(ca.mtimes(self.g_stack, x), self.m, self.n)

    def _node_slopes(self, x):
        """Lag and flap slopes ``(K, 1)`` each at the remainder's nodes."""
        return ca.mtimes(self.node_vp, x), ca.mtimes(self.node_wp, x)

    def _to_stations(self, rows):
        """``rows L^T`` (m, n): node quantities ``rows`` (m, K) integrated by the remainder's rule
        to every station (``L`` = ``weights``), factored as :func:`_node_rule`."""
        part, blocks, full = self._rule
        out = ca.mtimes(rows, part)
        return out if blocks is None else out + ca.mtimes(ca.mtimes(rows, blocks), full)

    def _to_nodes(self, lu):
        """``L^T lu`` (K, 1): station values ``lu`` (n, 1) carried to the nodes by the weights (the
        transpose of :meth:`_to_stations`)."""
        part, blocks, full = self._rule
        out = ca.mtimes(part, lu)
        return out if blocks is None else out + ca.mtimes(blocks, ca.mtimes(full, lu))

    def same_nodes(self, other: "ModalProjection") -> bool:
        """True if ``other``'s remainder has the same nodes and node slopes (its :meth:`node_terms`
        can be used here): the blade's projections at the beam points and at the aerodynamic and
        unsteady stations integrate the remainder over the same fixed nodes."""
        if self.remainder is None or other.remainder is None:
            return self.remainder is None and other.remainder is None
        return (np.array_equal(np.asarray(self.remainder.node_vp), np.asarray(other.remainder.node_vp))
                and np.array_equal(np.asarray(self.remainder.node_wp), np.asarray(other.remainder.node_wp)))

    def node_terms(self, q, qd=None) -> dict | None:
        """The remainder's quantities at its nodes, computed once per blade and shared by the
        projections with the same nodes (:meth:`same_nodes`): slopes ``a, b`` (K, 1) of ``q`` (and
        ``ad, bd`` of ``q_dot``), ``s = a^2 + b^2`` and ``eta(s), eta'(s), eta''(s)``. ``None``
        without a remainder."""
        if self.remainder is None:
            return None
        a, b = self._node_slopes(q)
        s = a ** 2 + b ** 2
        out = {"a": a, "b": b, "s": s, "eta": axial_eta(s), "eta1": axial_eta(s, 1), "eta2": axial_eta(s, 2)}
        if qd is not None:
            out["ad"], out["bd"] = self._node_slopes(qd)
        return out

    def expand(self, q, qd, qdd=None, nodes: dict | None = None) -> dict:
        """Everything the kernels take from the modal coordinates, each product once: ``gq``,
        ``xi``, ``xi_dot``, ``xi_ddot`` (zero ``q_ddot`` if None) and ``kappa``; the same values as
        :meth:`gq`, :meth:`coords`, :meth:`rates`, :meth:`accelerations` and :meth:`curvatures`.
        ``nodes``: :meth:`node_terms` of ``(q, q_dot)`` of a projection with the same nodes."""
        nodes = self.node_terms(q, qd) if nodes is None else nodes
        glq = None if self.nodal else self._g_lin(q)
        gq = self.gq(q, nodes=nodes, glq=glq)
        return {"gq": gq, "xi": self.coords(q, gq, nodes=nodes, glq=glq), "xi_dot": self.rates(qd, gq),
                "xi_ddot": self.accelerations(qd, qdd, gq, q, nodes=nodes), "kappa": self.curvatures(q)}

    def gq(self, q, nodes: dict | None = None, glq=None):
        """``D`` (M, n): minus the ``u`` row of ``B = d xi / dq`` for every station (``G_s q`` for
        the quadratic foreshortening). ``nodes``, ``glq``: :meth:`node_terms` and ``G q`` if known."""
        if self.remainder is None:
            return self._g_lin(q) if glq is None else glq
        t = self.node_terms(q) if nodes is None else nodes
        c = (1.0 if self.nodal else 0.0) - 2.0 * t["eta1"]               # (K, 1); nodal: 1 / sqrt(1 - s)
        rem = self._to_stations(ca.mtimes(self.node_vp.T, ca.diag(c * t["a"]))
                                + ca.mtimes(self.node_wp.T, ca.diag(c * t["b"])))
        if self.nodal:
            return rem
        return (self._g_lin(q) if glq is None else glq) + rem

    def rate_derivatives(self, nodes: dict, qdd) -> dict:
        """The variable columns of the Jacobian of the axial rows (nodal form, MX or SX): ``ud_q``
        = ``d u_dot / d q`` and ``udd_q`` = ``d u_ddot / d q``, (M, n) with column s for station s.

        With :meth:`gq`'s ``D``, the rest of the axial rows' Jacobian is ``d u / d q = d u_dot / d
        q_dot = d u_ddot / d q_ddot = -D^T`` and ``d u_ddot / d q_dot = 2 d u_dot / d q``. From
        ``u = sum_k L_k rho(s_k)``, ``rho(s) = sqrt(1 - s) - 1`` (its derivatives ``r1 = eta' -
        1/2``, ``r2 = eta''``, ``r3 = eta'''``, :func:`axial_eta`), ``s = a^2 + b^2`` of the node
        slopes ``a = V'_k q``, ``b = W'_k q``:

            u_dot  = sum_k L_k r1 s_dot,                    s_dot = 2 (a a_dot + b b_dot),
            u_ddot = sum_k L_k (r2 s_dot^2 + r1 s_ddot),    s_ddot = 2 (a_dot^2 + b_dot^2 + a a_ddot + b b_ddot),

        so ``d u_dot / d q = sum_k L_k (alpha_k V'_k + beta_k W'_k)`` with ``alpha = 2 (a r2 s_dot +
        a_dot r1)`` and, for ``u_ddot``, ``alpha = 2 a (r3 s_dot^2 + r2 s_ddot) + 4 r2 s_dot a_dot +
        2 r1 a_ddot`` (``beta`` the same in ``b``). The node matrices ``V'^T diag(alpha) + W'^T
        diag(beta)`` (M, K) are stored in ``nodes`` and shared by the projections on the same nodes
        (:meth:`same_nodes`); per projection one product by its weights. These are the exact
        derivatives of :meth:`rates` and :meth:`accelerations` (issue #13: the blade Jacobian's
        kernel inputs without AD through the node sums; validation MC13).
        """
        if not self.nodal:
            raise ValueError("rate_derivatives: only for the nodal foreshortening")
        if "n_ud" not in nodes:
            a, b, ad, bd, s = nodes["a"], nodes["b"], nodes["ad"], nodes["bd"], nodes["s"]
            add, bdd = self._node_slopes(qdd)
            r1, r2, r3 = nodes["eta1"] - 0.5, nodes["eta2"], axial_eta(s, 3)
            sd = 2.0 * (a * ad + b * bd)
            sdd = 2.0 * (ad ** 2 + bd ** 2 + a * add + b * bdd)

            def rows(al, be):
                return ca.mtimes(self.node_vp.T, ca.diag(al)) + ca.mtimes(self.node_wp.T, ca.diag(be))

            nodes["n_ud"] = rows(2.0 * (a * r2 * sd + ad * r1), 2.0 * (b * r2 * sd + bd * r1))
            c3 = r3 * sd ** 2 + r2 * sdd
            nodes["n_udd"] = rows(2.0 * a * c3 + 4.0 * r2 * sd * ad + 2.0 * r1 * add,
                                  2.0 * b * c3 + 4.0 * r2 * sd * bd + 2.0 * r1 * bdd)
        return {"ud_q": self._to_stations(nodes["n_ud"]), "udd_q": self._to_stations(nodes["n_udd"])}

    def load_hessian(self, nodes: dict, lu):
        """``d (-D lu) / d q`` (M, M) for station loads ``lu`` (n, 1) held fixed (nodal form, MX or
        SX): the part of the modal loads' Jacobian that the axial loads contribute through ``D`` (the
        foreshortening's curvature in ``q``).

        ``-D lu = -sum_k lambda_k c_k (V'_k^T a_k + W'_k^T b_k)`` with ``lambda = L^T lu`` (the loads
        carried to the nodes by the weights) and ``c = 1 / sqrt(1 - s) = 1 - 2 eta'``, so with
        ``c' = -2 eta''`` the Jacobian is ``-[V'; W']^T [[diag(lambda (c + 2 c' a^2)), diag(2 lambda
        c' a b)], [diag(2 lambda c' a b), diag(lambda (c + 2 c' b^2))]] [V'; W']`` (symmetric): the
        exact derivative of :meth:`project`'s first term without AD through the node sums (issue
        #13; validation MC13).
        """
        if not self.nodal:
            raise ValueError("load_hessian: only for the nodal foreshortening")
        a, b = nodes["a"], nodes["b"]
        lam = self._to_nodes(lu)                                                # (K, 1)
        c = 1.0 - 2.0 * nodes["eta1"]
        c1 = -2.0 * nodes["eta2"]
        ab = 2.0 * lam * c1 * a * b
        vp, wp = self.node_vp, self.node_wp
        hv = ca.mtimes(vp.T, ca.mtimes(ca.diag(lam * (c + 2.0 * c1 * a ** 2)), vp) + ca.mtimes(ca.diag(ab), wp))
        hw = ca.mtimes(wp.T, ca.mtimes(ca.diag(ab), vp) + ca.mtimes(ca.diag(lam * (c + 2.0 * c1 * b ** 2)), wp))
        return -(hv + hw)

    def _rest(self, q):
        return ca.reshape(ca.mtimes(self.sh5, q), 5, self.n)

    def coords(self, q, gq, nodes: dict | None = None, glq=None):
        """``xi`` (6, n) from ``q`` and ``gq = self.gq(q)`` (``nodes``, ``glq`` as for :meth:`gq`)."""
        if self.nodal:
            t = self.node_terms(q) if nodes is None else nodes
            u = self._to_stations((t["eta"] - 0.5 * t["s"]).T)          # sqrt(1 - s) - 1, no cancellation
            return ca.vertcat(u, self._rest(q))
        u = -0.5 * ca.mtimes(q.T, self._g_lin(q) if glq is None else glq)
        if self.remainder is not None:
            t = self.node_terms(q) if nodes is None else nodes
            u = u + self._to_stations(t["eta"].T)
        return ca.vertcat(u, self._rest(q))

    def rates(self, qd, gq):
        """``xi_dot`` (6, n) from ``q_dot`` (``u_dot = -q_dot^T D``)."""
        return ca.vertcat(-ca.mtimes(qd.T, gq), self._rest(qd))

    def accelerations(self, qd, qdd=None, gq=None, q=None, nodes: dict | None = None):
        """``xi_ddot`` (6, n): ``u_ddot = -q_ddot^T D - q_dot^T G q_dot + sum_k L_k (eta''(s_k)
        s_dot_k^2 + 2 eta'(s_k) (v'_dot_k^2 + w'_dot_k^2))``; zero ``q_ddot`` if None. ``q`` (or
        ``nodes``, :meth:`node_terms` of ``(q, q_dot)``) is needed with a remainder."""
        u = 0.0 if self.nodal else -ca.mtimes(qd.T, self._g_lin(qd))
        if self.remainder is not None:
            if nodes is None:
                if q is None:
                    raise ValueError("accelerations: q is needed for the higher-order foreshortening")
                nodes = self.node_terms(q, qd)
            a, b, ad, bd = nodes["a"], nodes["b"], nodes["ad"], nodes["bd"]
            s_dot = 2.0 * (a * ad + b * bd)
            # nodal: q_dot^T G q_dot = sum_k L_k (v'_dot_k^2 + w'_dot_k^2) joins the remainder's term
            extra = nodes["eta2"] * s_dot ** 2 + (2.0 * nodes["eta1"] - (1.0 if self.nodal else 0.0)) * (ad ** 2 + bd ** 2)
            u = u + self._to_stations(extra.T)
        if qdd is None:
            return ca.vertcat(u, ca.MX.zeros(5, self.n) if isinstance(qd, ca.MX) else ca.SX.zeros(5, self.n))
        return ca.vertcat(u - ca.mtimes(qdd.T, gq), self._rest(qdd))

    def curvatures(self, q):
        """``kappa`` (3, n): ``[V'' q, W'' q, F' q]``."""
        return ca.reshape(ca.mtimes(self.k3, q), 3, self.n)

    def project(self, l6, gq, l3=None):
        """``sum_s B_s^T l_s`` (M,): local loads (6, n) [and curvature loads (3, n)] to modal ones.

        ``B_s = d xi_s / d q = [-D_s^T; V_s; W_s; V'_s; W'_s; F_s]`` (``D`` = :meth:`gq`).
        """
        out = -ca.mtimes(gq, l6[0, :].T) + ca.mtimes(self.sh5.T, ca.vec(l6[1:6, :]))
        if l3 is not None:
            out = out + ca.mtimes(self.k3.T, ca.vec(l3))
        return out

    def columns(self, gq, lu, lv, lw, lphi):
        """Per-station projections ``B_s^T [lu, lv, lw, 0, 0, lphi]_s`` as the columns of (M, n)
        (rows (1, n) of loads; zero slope loads, as for section forces and pitching moments)."""
        rep = lambda x: ca.repmat(x, self.m, 1)  # noqa: E731
        return -gq * rep(lu) + self.v_t * rep(lv) + self.w_t * rep(lw) + self.f_t * rep(lphi)

    def stacked(self, gq):
        """``[B_0; B_1; ...]`` (6 n, M), block s = ``B_s``."""
        both = ca.vertcat(-gq.T, self.sh5)                 # rows: u of all stations, then rest
        perm = [s if k == 0 else self.n + 5 * s + (k - 1) for s in range(self.n) for k in range(6)]
        return both[perm, :]


def _node_rule(weights: np.ndarray, element_weights: np.ndarray | None):
    """The remainder's rule ``L`` (n stations x K nodes) as sparse factors ``(P, B, S)`` with ``L^T
    = P + B S``: ``P`` (K, n) the partial elements' weights (the element holding each station),
    ``B`` (K, E) each element's whole weights in its column, ``S`` (E, n) one where element ``e``
    lies wholly inboard of station ``s``. A station then sums its own element's ``g`` nodes and
    the whole elements' totals (computed once for all stations) instead of up to ``K`` nodes: the
    same values, the sums in another order (issue #13; validation MC16). ``(L^T, None, None)``
    without ``element_weights``."""
    if element_weights is None:
        return ca.DM(weights.T), None, None
    whole = np.asarray(element_weights, float)
    n_e, g = whole.shape
    n, k = weights.shape
    if k != n_e * g:
        raise ValueError(f"node rule: {k} nodes, expected {n_e} elements x {g}")
    blk = weights.reshape(n, n_e, g)
    full = np.all(blk == whole[None, :, :], axis=2)                       # exact copies (axial_remainder)
    part = np.where(full[:, :, None], 0.0, blk).reshape(n, k)
    if not full.any():
        return ca.sparsify(ca.DM(part.T)), None, None
    cols = np.repeat(np.arange(n_e), g)
    b = ca.DM(ca.Sparsity.triplet(k, n_e, list(range(k)), cols.tolist()), whole.ravel().tolist())
    return ca.sparsify(ca.DM(part.T)), b, ca.sparsify(ca.DM(full.T.astype(float)))


def block_diagonal(blocks, k: int, n: int, cols: int | None = None):
    """Block-diagonal matrix from ``blocks = [B_0, B_1, ...]`` (horizontally stacked, each ``k x
    cols``, ``cols = k`` by default) as a sparse matrix of the same type (SX or MX).

    The blocks keep their structural zeros: if every block has the same sparsity (a mapped
    kernel's output), the result has that pattern on its diagonal -- in column-major order its
    nonzeros are those of ``blocks``, reinterpreted (``sparsity_cast``), not copied -- and a
    product with it costs only the blocks' nonzeros (the point inertia ``D_ll`` has 12 of 36).
    Blocks of different sparsities are taken dense."""
    cols = k if cols is None else cols
    kind = ca.MX if isinstance(blocks, ca.MX) else ca.SX
    sp_all = blocks.sparsity()
    first = sp_all.sub(list(range(k)), list(range(cols)), False)[0]
    if sp_all != ca.horzcat(*[first] * n):
        dense = ca.sparsify(ca.DM(np.kron(np.eye(n), np.ones((k, cols))))).sparsity()
        return kind(dense, ca.vec(ca.densify(blocks)))
    return ca.sparsity_cast(blocks, ca.diagcat(*[first] * n))


def frame_terms(psi, omega_rot, vel_b, omega_b, acc_b, omega_dot_b, g_b, *, t_bh, r_hub_b, rotation: str = "ccw"):
    """Motion of the rotating frame of one blade, in rotating axes (SX or MX).

    The rotating frame (origin at the hub centre, axes outboard, lead, up) turns with the body at
    ``omega_b`` and relative to it at ``Omega`` about its z axis. With ``R = T_br^T`` (body to
    rotating axes, :func:`rotating_to_hub`, :func:`hub_frame`):

    - ``v0 = R (V + omega x r_hub)``: velocity of the hub centre;
    - ``w = R omega + Omega e_z``: angular velocity of the frame;
    - ``a0 = R (V_dot + omega x V - g + omega_dot x r_hub + omega x (omega x r_hub))``: acceleration of
      the hub centre less gravity;
    - ``alpha = R omega_dot + Omega (R omega) x e_z``: angular acceleration of the frame (also the
      rate of the rotating-axis components of ``w``);
    - ``v0_dot = R (V_dot + omega_dot x r_hub) - Omega e_z x v0``: rate of the rotating-axis
      components of ``v0``.

    A point at ``rho`` (rotating axes, from the hub centre) moving at ``rho'`` relative to the frame
    then has the velocity ``v0 + w x rho + rho'`` and the acceleration less gravity
    ``a0 + alpha x rho + w x (w x rho) + 2 w x rho' + rho''`` -- the body-axis kinematics of the
    module docstring, rotated (round-off apart, the same numbers). ``a0``, ``alpha`` and
    ``v0_dot`` are affine in ``(V_dot, omega_dot)`` with the matrix ``P`` returned.

    Returns
    -------
    dict
        ``T_br`` (3, 3) rotating to body axes, ``v0, w, a0, alpha, v0_dot`` (3,), ``P`` (6, 6):
        ``d[a0; alpha] / d[V_dot; omega_dot]`` (also ``d[v0_dot; alpha] / d[V_dot; omega_dot]``).
    """
    t_br = ca.mtimes(ca.DM(t_bh), rotating_to_hub(psi, rotation))
    rot = t_br.T
    r_hub = np.asarray(r_hub_b, float).reshape(3, 1)
    u = vel_b + ca.cross(omega_b, ca.DM(r_hub))
    v0 = ca.mtimes(rot, u)
    w_b = ca.mtimes(rot, omega_b)
    w = w_b + omega_rot * _E_Z
    a_hub = (acc_b + ca.cross(omega_b, vel_b) - g_b + ca.cross(omega_dot_b, ca.DM(r_hub))
             + ca.cross(omega_b, ca.cross(omega_b, ca.DM(r_hub))))
    a0 = ca.mtimes(rot, a_hub)
    alpha = ca.mtimes(rot, omega_dot_b) + omega_rot * ca.cross(w_b, _E_Z)
    v0_dot = ca.mtimes(rot, acc_b + ca.cross(omega_dot_b, ca.DM(r_hub))) - omega_rot * ca.cross(_E_Z, v0)
    zero = rot * 0
    p6 = ca.vertcat(ca.horzcat(rot, -ca.mtimes(rot, ca.DM(_skew(r_hub)))), ca.horzcat(zero, rot))
    return {"T_br": t_br, "v0": v0, "w": w, "a0": a0, "alpha": alpha, "v0_dot": v0_dot, "P": p6}


def _skew(v):
    v = np.asarray(v, float).ravel()
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def hub_load_map(t_br, r_hub_b):
    """``Q`` (6, 6): ``[F_b; M_b] = Q [F_r; M_r]``, loads about the hub centre in rotating axes to
    loads about the reference point in body axes (``F_b = T_br F_r``, ``M_b = r_hub x F_b + T_br M_r``)."""
    zero = t_br * 0
    s = ca.mtimes(ca.DM(_skew(r_hub_b)), t_br)
    return ca.vertcat(ca.horzcat(t_br, zero), ca.horzcat(s, t_br))


def hub_loads(t_br, r_hub_b, force_r, moment_r):
    """Loads ``force_r`` and ``moment_r`` (about the hub centre, rotating axes) moved to the
    reference point in body axes: ``(T_br F, r_hub x T_br F + T_br M)``."""
    r_hub = ca.DM(np.asarray(r_hub_b, float).reshape(3, 1))
    f_b = ca.mtimes(t_br, force_r)
    return f_b, ca.cross(r_hub, f_b) + ca.mtimes(t_br, moment_r)


_E = [ca.DM([1.0, 0.0, 0.0]), ca.DM([0.0, 1.0, 0.0]), ca.DM([0.0, 0.0, 1.0])]


def section_rates(xi, xi_dot, theta_total, c_sec, theta_dot=0.0, xi_ddot=None):
    """The section's angular velocity ``omega`` (3,) relative to the rotating frame, in section
    axes, and its rate ``omega_dot``, for ``C = R_z(a) R_y(-b) R_x(c)`` (:func:`local_pose`: ``a =
    v'``, ``b = w'``, ``c = theta_total + phi``): ``C^T C_dot = [omega]x`` with

        omega = (c_dot + a_dot sin b,  a_dot cos b sin c - b_dot cos c,  a_dot cos b cos c + b_dot sin c),

    the rates of the three rotations carried to section axes (the curvature of
    :func:`_point_model` is the same vector in span instead of time). ``C[2, :] = (sin b, cos b
    sin c, cos b cos c)`` supplies the products with ``cos b``.

    Parameters
    ----------
    xi, xi_dot : (6,) local deflections and their rates; theta_total : pitch plus twist [rad];
    c_sec : (3, 3) the section's rotation (:func:`local_pose` of ``xi``, ``theta_total``);
    theta_dot : rate of ``theta_total`` [rad/s] (the twist is fixed; 0: the pitch held, as in
    the point kernel); xi_ddot : (6,), optional: the accelerations, for ``omega_dot`` (with the
    pitch held).

    Returns
    -------
    (omega, omega_dot) : ``omega_dot`` None without ``xi_ddot``.
    """
    a_d, b_d, c_d = xi_dot[3], xi_dot[4], theta_dot + xi_dot[5]
    c_ang = theta_total + xi[5]
    sc, cc = ca.sin(c_ang), ca.cos(c_ang)
    sb, cbsc, cbcc = c_sec[2, 0], c_sec[2, 1], c_sec[2, 2]
    omega = ca.vertcat(c_d + a_d * sb, a_d * cbsc - b_d * cc, a_d * cbcc + b_d * sc)
    if xi_ddot is None:
        return omega, None
    a_dd, b_dd, c_dd = xi_ddot[3], xi_ddot[4], xi_ddot[5]
    cb = ca.cos(-xi[4])                                               # as in local_pose's R_y(-b)
    # d/dt (cos b sin c) = -sin b b_dot sin c + cos b cos c c_dot, and so on
    d_cbsc = -sb * b_d * sc + cbcc * c_d
    d_cbcc = -sb * b_d * cc - cbsc * c_d
    omega_dot = ca.vertcat(c_dd + a_dd * sb + a_d * b_d * cb,
                           a_dd * cbsc + a_d * d_cbsc - b_dd * cc + b_d * sc * c_d,
                           a_dd * cbcc + a_d * d_cbcc + b_dd * sc + b_d * cc * c_d)
    return omega, omega_dot


def _pose_virtual_work(xi, c_sec, s_blocks):
    """``X6^T [s_0; s_1; s_2; s_3]`` (6,) with ``X6 = d [rho0; C e_1; C e_2; C e_3] / d xi``: the
    generalized forces on ``xi = [u, v, w, v', w', phi]`` of the 3-vectors ``s_0`` (at the
    elastic-axis point) and ``s_i`` (on the section's axes ``C e_i``). With ``M = sum_i C e_i x
    s_i``, the rotations' derivatives ``dC/da = [e_z]x C``, ``dC/db = -[R_z(a) e_y]x C``, ``dC/dc
    = [C e_1]x C`` give ``(M_z, -(R_z(a) e_y) . M, (C e_1) . M)`` for the slopes and the torsion
    (a triple product per column, in place of the 12 x 6 Jacobian)."""
    a = xi[3]
    mom = sum(ca.cross(c_sec[:, i], s_blocks[i + 1]) for i in range(3))
    rz_ey = ca.vertcat(-ca.sin(a), ca.cos(a), 0)
    return ca.vertcat(s_blocks[0], mom[2], -ca.dot(rz_ey, mom), ca.dot(c_sec[:, 0], mom))


def _point_model():
    """Symbols and expressions of one spanwise point, in the rotating frame and local coordinates.

    Returns a dict with the SX symbols of :data:`_POINT_INPUTS` (``xi`` local deflections of
    :func:`local_pose`, ``kappa`` raw curvature terms ``[V'' q, W'' q, F' q]``, ``d`` the first
    :data:`N_POINT_DATA` rows of the point's column of :meth:`BeamPoints.packed`; ``v0, w, a0,
    alpha`` as in :func:`frame_terms`) and the expressions ``l9`` (generalized loads on ``[xi;
    kappa]``: ``Q = B^T l9[:6] + K^T l9[6:]``, :class:`ModalProjection`), ``force``, ``moment`` (3,
    rotating axes, moment about the hub centre), ``kinetic``, ``strain``.
    """
    xi = ca.SX.sym("xi", 6)
    xid = ca.SX.sym("xi_dot", 6)
    xidd = ca.SX.sym("xi_ddot", 6)
    kap = ca.SX.sym("kappa", 3)
    theta = ca.SX.sym("theta")
    v0 = ca.SX.sym("v0", 3)
    w = ca.SX.sym("w", 3)
    a0 = ca.SX.sym("a0", 3)
    alpha = ca.SX.sym("alpha", 3)
    d = ca.SX.sym("d", N_POINT_DATA)
    r, mass, eta, kc2, kn2, ei_f, ei_l, gj, tw, twr = (d[i] for i in range(N_POINT_DATA))

    theta_pt = theta + tw
    rho0, c_sec = local_pose(xi, r, theta_pt)
    # Section inertia through its moments: a material point at section coordinates s = (0, eta,
    # zeta) sits at rho0 + C s, so every point's position, velocity and acceleration are the same
    # linear combination of the 12-vector X = [rho0; C e_1; C e_2; C e_3] and its time
    # derivatives. Sums over the section's mass then need only the moment matrix
    # S = int [1, s]^T [1, s] dm (mass, first and second moments) -- exact for a rigid section,
    # and the same inertia the four-point representation of the modal analysis' split gives.
    # The rates of C from the section's angular velocity (rotation sequence written out, issue
    # #13; validation MC19): C_dot = C [omega]x, C_ddot = C ([omega_dot]x + [omega]x^2).
    omega, omega_dot = section_rates(xi, xid, theta_pt, c_sec, xi_ddot=xidd)
    xb = [rho0] + [c_sec[:, i] for i in range(3)]
    xdb = [xid[0:3]] + [ca.mtimes(c_sec, ca.cross(omega, _E[i])) for i in range(3)]
    xddb = [xidd[0:3]] + [ca.mtimes(c_sec, ca.cross(omega_dot, _E[i]) + ca.cross(omega, ca.cross(omega, _E[i])))
                          for i in range(3)]
    # Acceleration (less gravity) and velocity "12-vectors" in the rotating frame: the frame terms
    # act block by block; the hub centre's motion enters the position block only.
    acc_blk = [2.0 * ca.cross(w, xdb[i]) + xddb[i] + ca.cross(alpha, xb[i]) + ca.cross(w, ca.cross(w, xb[i]))
               for i in range(4)]
    acc_blk[0] = acc_blk[0] + a0
    vel_blk = [xdb[i] + ca.cross(w, xb[i]) for i in range(4)]
    vel_blk[0] = vel_blk[0] + v0
    # Moments of the section mass about the elastic axis, in section axes (1, x, eta, zeta): the
    # nonzero entries of S (no spanwise extent, principal axes along the chord and its normal).
    s_mom = {(0, 0): mass, (0, 2): mass * eta, (2, 0): mass * eta, (2, 2): mass * (eta * eta + kc2),
             (3, 3): mass * kn2}
    sa = [ca.SX.zeros(3) for _ in range(4)]
    kinetic = 0.0
    for (i, j), sij in s_mom.items():  # five section moments (not a loop over stations)
        sa[i] = sa[i] + sij * acc_blk[j]
        kinetic = kinetic + 0.5 * sij * ca.dot(vel_blk[i], vel_blk[j])
    # Generalized inertia-and-weight force -sum m J^T (a - g) = -J12^T (S kron I3) A with
    # J12 = X6 B: local loads -X6^T (S kron I3) A; the load on the hub -sum m (a - g) and its
    # moment about the hub centre.
    l6 = -_pose_virtual_work(xi, c_sec, sa)
    force = -sa[0]
    moment = -(ca.cross(xb[0], sa[0]) + ca.cross(xb[2], sa[2]) + ca.cross(xb[3], sa[3]))

    # Strain energy: curvature change of the elastic axis (in section axes). The curvature is the
    # axial vector of C^T dC/dx for C = R_z(a) R_y(-b) R_x(c), a = v', b = w', c = theta + phi,
    # written out: kappa = (c' + a' sin b, a' sin c cos b - b' cos c, a' cos c cos b + b' sin c),
    # with a' = V'' q, b' = W'' q, c' = F' q + twist rate.
    a_p, b_p, c_p = kap[0], kap[1], kap[2] + twr
    sb, cb = ca.sin(xi[4]), ca.cos(xi[4])
    sc, cc = ca.sin(theta_pt + xi[5]), ca.cos(theta_pt + xi[5])
    kappa = ca.vertcat(c_p + a_p * sb, a_p * sc * cb - b_p * cc, a_p * cc * cb + b_p * sc)
    kappa0 = ca.vertcat(twr, 0, 0)  # undeformed blade: twist rate only
    dk = kappa - kappa0
    strain = 0.5 * (gj * dk[0] ** 2 + ei_f * dk[1] ** 2 + ei_l * dk[2] ** 2)
    l9 = ca.vertcat(l6, ca.SX.zeros(3)) - ca.gradient(strain, ca.vertcat(xi, kap))
    return dict(xi=xi, xi_dot=xid, xi_ddot=xidd, kappa=kap, theta=theta, v0=v0, w=w, a0=a0, alpha=alpha, d=d,
                l9=l9, force=force, moment=moment, kinetic=kinetic, strain=strain)


def root_loads(points: BeamPoints, q, qd):
    """Root springs and lag damper: their generalized force (M) and the springs' energy [J].

    Lag angle ``zeta = -v'(e)``; torsion at the root through the pitch link; flap spring if any.
    Works on SX and MX ``q``, ``q_dot`` (M,).
    """
    vp_root = ca.DM(np.asarray(points.root_Vp, float).reshape(-1, 1))
    f_root = ca.DM(np.asarray(points.root_F, float).reshape(-1, 1))
    lag_slope = ca.dot(vp_root, q)
    lag_rate = ca.dot(vp_root, qd)
    root_twist = ca.dot(f_root, q)
    # Gradient of the spring energy written out (it is quadratic): k (s . q) s per spring.
    force = -(points.lag_spring * lag_slope) * vp_root - (points.pitch_link * root_twist) * f_root
    spring = 0.5 * points.lag_spring * lag_slope**2 + 0.5 * points.pitch_link * root_twist**2
    if points.root_Wp is not None and points.flap_spring:
        wp_root = ca.DM(np.asarray(points.root_Wp, float).reshape(-1, 1))
        flap_slope = ca.dot(wp_root, q)
        spring = spring + 0.5 * points.flap_spring * flap_slope**2
        force = force - (points.flap_spring * flap_slope) * wp_root
    force = force - points.lag_damper * lag_rate * vp_root
    return force, spring


@dataclass(frozen=True, eq=False)
class PointInertia:
    """What the modal mass matrix needs of the points' inertia ``D = d l6 / d xi_ddot`` (:func:`modal_mass`).

    ``D`` (6 x 6 per point, the local generalized inertia) is symmetric; on the UH-60A its
    translational entries are ``-m`` (functions of the point data alone) and only the rotational
    3 x 3 block depends on the pose.

    Attributes
    ----------
    upper : tuple of (i, j)
        The nonzeros of ``D``'s pattern with ``i <= j``.
    nz : tuple of int
        Index of each among the block's nonzeros (column-major), as the mapped kernel stacks them.
    constant : (n_upper,) bool
        The entry is a function of the point data alone (no kinematic input).
    values : (n_upper, n_points)
        The constant entries' values at the points (0 where not constant).
    nnz : int
        Nonzeros of one point's block.
    """

    upper: tuple
    nz: tuple
    constant: np.ndarray
    values: np.ndarray
    nnz: int


def _point_inertia(affine: ca.Function, d_ll, inputs: dict, data: np.ndarray) -> "PointInertia | None":
    """:class:`PointInertia` of the affine point kernel's ``D_ll`` (SX ``d_ll`` of the kernel's
    symbols ``inputs``), or None if ``D_ll`` is not symmetric (pattern, or values at random
    inputs at every point to 1e-12 of its largest entry): :func:`modal_mass` relies on it."""
    sp = d_ll.sparsity()
    if sp != sp.T:
        return None
    rng = np.random.default_rng(2026)
    n_p = data.shape[1]
    args = [rng.normal(size=(affine.size1_in(k), n_p)) for k in range(affine.n_in() - 1)] + [data]
    d_num = np.array(ca.densify(affine.map(n_p)(*args)[list(affine.name_out()).index("D_ll")]))
    blocks = d_num.reshape(6, n_p, 6).transpose(1, 0, 2)
    if np.max(np.abs(blocks - blocks.transpose(0, 2, 1))) > 1e-12 * max(np.max(np.abs(blocks)), 1e-300):
        return None
    rows, cols = sp.get_triplet()
    kin = ca.vertcat(*[ca.vec(v) for k, v in inputs.items() if k != "d"])
    entries = [(k, i, j) for k, (i, j) in enumerate(zip(rows, cols)) if i <= j]
    nz_expr = d_ll.nz[[k for k, _, _ in entries]]
    constant = np.array([not ca.depends_on(nz_expr[e], kin) for e in range(len(entries))])
    f_d = ca.Function("d_ll_of_data", [inputs["d"]], [ca.vertcat(*[nz_expr[e] if constant[e] else 0
                                                                  for e in range(len(entries))])])
    values = np.array(f_d.map(n_p)(data)).reshape(len(entries), n_p)
    return PointInertia(upper=tuple((i, j) for _, i, j in entries), nz=tuple(k for k, _, _ in entries),
                        constant=constant, values=values, nnz=sp.nnz())


def modal_mass(proj: ModalProjection, inertia: PointInertia, gq, d_ll):
    """``sum_p B_p^T D_p B_p`` (M, M): the blade's modal mass from the points' local inertia.

    ``B_p = [-D_p^T; S_p]`` (:class:`ModalProjection`: ``S_p`` the constant rows ``V, W, V', W',
    F`` of the point, ``D_p`` the column of ``gq``) and ``D_p`` symmetric, so with its upper
    entries ``D_ij``

        M = sum_p [ D_00 d d^T - (d r^T + r d^T) + sum_{1 <= i <= j} D_ij (S_i^T S_j + [i < j] S_j^T S_i) ],
        r = sum_{j >= 1} D_0j S_j:

    the last sum is linear in the entries with constant matrices -- computed at build time in
    numpy where the entry is constant (the translational ``-m``), a product with a constant
    tensor over the upper triangle of the (symmetric) result where it is not. The same values as
    ``B^T blockdiag(D) B`` (:meth:`ModalProjection.stacked`), round-off apart, with fewer
    operations (issue #13; validation MC6).

    Parameters
    ----------
    proj : ModalProjection at the points; inertia : :class:`PointInertia` of their kernel;
    gq : (M, n_p) ``D`` of the points (:meth:`ModalProjection.gq`); d_ll : (6, 6 n_p) the mapped
    kernel's ``D_ll`` output (its nonzeros block by block).
    """
    m, n_p = proj.m, proj.n
    if d_ll.nnz() != n_p * inertia.nnz:
        raise ValueError(f"modal_mass: D_ll has {d_ll.nnz()} nonzeros; expected {n_p} points x {inertia.nnz} "
                         "(the mapped kernel's blocks, each with the kernel's pattern)")
    s5 = proj.rows5                                                    # (n_p, 5, M)
    iu, ju = np.triu_indices(m)
    n_ut = iu.size
    tensor_cols, var_idx = [], []
    const = np.zeros((m, m))
    d00 = r = None
    kind = ca.MX if isinstance(gq, ca.MX) else ca.SX
    for e, (i, j) in enumerate(inertia.upper):
        idx = [p * inertia.nnz + inertia.nz[e] for p in range(n_p)]
        val = (ca.DM(inertia.values[e]).T if inertia.constant[e] else ca.reshape(d_ll.nz[idx], 1, n_p))
        if i == 0 and j == 0:
            d00 = val
        elif i == 0:
            term = ca.repmat(val.T, 1, m) * ca.DM(s5[:, j - 1, :])        # (n_p, M): D_0j S_j
            r = term if r is None else r + term
        else:
            outer = np.einsum("pa,pb->pab", s5[:, i - 1, :], s5[:, j - 1, :])   # (n_p, M, M)
            if i != j:
                outer = outer + outer.transpose(0, 2, 1)
            if inertia.constant[e]:
                const += np.einsum("p,pab->ab", inertia.values[e], outer)
            else:
                tensor_cols.append(outer[:, iu, ju].T)                    # (n_ut, n_p)
                var_idx += idx
    out = ca.DM(const)
    if tensor_cols:
        upper = ca.mtimes(ca.DM(np.hstack(tensor_cols)), d_ll.nz[var_idx])   # (n_ut,)
        full = np.zeros((m, m), int)
        full[iu, ju] = np.arange(n_ut)
        full[ju, iu] = np.arange(n_ut)
        out = out + ca.reshape(upper[full.T.ravel().tolist()], m, m)
    if d00 is not None:
        out = out + ca.mtimes(gq * ca.repmat(d00, m, 1), gq.T)
    if r is not None:
        cross = ca.mtimes(gq, r)
        out = out - cross - cross.T
    return out if isinstance(out, kind) else kind(out)


@dataclass(frozen=True, eq=False)
class PointKernels:
    """The spanwise point of the blade structure as SX Functions, to be mapped over the points.

    Attributes
    ----------
    direct : casadi.Function
        ``(xi, xi_dot, xi_ddot, kappa, theta, v0, w, a0, alpha, d) -> (l9, force, moment, kinetic,
        strain)`` of one point (:func:`_point_model`).
    loads : casadi.Function
        The same without the energies.
    affine : casadi.Function
        The same inputs (the acceleration-level ones :data:`POINT_RATES` at any reference value)
        ``-> (l9, force, moment, D_ll, D_lr_T, D_fr)``: the loads at the inputs and the blocks of
        their exact (constant) Jacobian ``d[l6; force; moment] / d[xi_ddot; a0; alpha]`` (6 x 6 each,
        ``D_lr`` transposed; the lower-left block ``d[force; moment] / d xi_ddot`` equals ``D_lr^T``,
        the inertia being symmetric); the loads are linear in those inputs.
    data : casadi.DM
        The points' kernel data, one column per point.
    projection : ModalProjection
        Modal expansion at the points.
    """

    direct: ca.Function
    loads: ca.Function
    affine: ca.Function
    data: ca.DM
    projection: ModalProjection
    #: the points' inertia for :func:`modal_mass` (None: not symmetric, use ``B^T blockdiag(D) B``)
    inertia: PointInertia | None = None

    @property
    def n_points(self) -> int:
        """Number of material points (columns of :attr:`data`)."""
        return int(self.data.size2())


def build_point_kernels(points: BeamPoints, *, name: str = "blade") -> PointKernels:
    """The point kernels of the blade structure (see :class:`PointKernels`).

    Specialized to the blade at build time, with the same values: a per-point datum that is zero
    at every point (on the UH-60A the mass-centre offset and the normal radius of gyration) is a
    zero of the kernels, not an input they multiply; the affine kernel, evaluated by the affine
    split at zero acceleration-level rates (``q_ddot = 0``: the rows ``v..phi`` of ``xi_ddot`` vanish,
    only the foreshortening's ``u_ddot`` is left), has those rows zero once its rate Jacobian is
    taken. Its inputs keep their sizes."""
    e = _point_model()
    data = np.asarray(points.packed()[:N_POINT_DATA], float)
    zero = [i for i in range(N_POINT_DATA) if not np.any(data[i])]
    if zero:
        dz = ca.vertcat(*[e["d"][i] for i in zero])
        for k in ("l9", "force", "moment", "kinetic", "strain"):
            e[k] = ca.substitute(e[k], dz, ca.DM.zeros(len(zero)))
    outs = ["l9", "force", "moment"]
    direct = ca.Function(f"{name}_point", [e[k] for k in _POINT_INPUTS],
                         ca.cse([e[k] for k in outs + ["kinetic", "strain"]]), list(_POINT_INPUTS),
                         outs + ["kinetic", "strain"])
    loads_only = ca.Function(f"{name}_point_loads", [e[k] for k in _POINT_INPUTS], ca.cse([e[k] for k in outs]),
                             list(_POINT_INPUTS), outs)
    loads = ca.vertcat(e["l9"][:6], e["force"], e["moment"])
    jac = ca.jacobian(loads, ca.vertcat(*[e[k] for k in POINT_RATES]))
    # The section's generalized inertia is symmetric: d[force; moment]/d xi_ddot = D_lr^T, so the
    # kernel returns D_ll, D_lr^T (which serves as D_fl) and D_fr.
    # D_ll's pattern made symmetric (its values are: the inertia is symmetric): with a mass-centre
    # offset the closed-form rates leave an entry whose terms cancel structurally on one side only
    d_ll = jac[0:6, 0:6]
    blocks = [ca.project(d_ll, d_ll.sparsity() + d_ll.sparsity().T), jac[0:6, 6:12].T, jac[6:12, 6:12]]
    at_zero_rates = ca.substitute([e[k] for k in outs] + blocks, [e["xi_ddot"][1:6]], [ca.SX.zeros(5)])
    affine = ca.Function(f"{name}_point_affine", [e[k] for k in _POINT_INPUTS], ca.cse(at_zero_rates),
                         list(_POINT_INPUTS), outs + ["D_ll", "D_lr_T", "D_fr"])
    shapes = np.stack([points.W, points.Wp, points.Wpp, points.V, points.Vp, points.Vpp, points.F, points.Fp])
    inertia = _point_inertia(affine, at_zero_rates[len(outs)], {k: e[k] for k in _POINT_INPUTS}, data)
    return PointKernels(direct=direct, loads=loads_only, affine=affine, data=ca.DM(points.packed()[:N_POINT_DATA]),
                        projection=ModalProjection(shapes, points.G, points.remainder), inertia=inertia)


def build_blade_dynamics(points: BeamPoints, *, r_hub_b, shaft_tilt: float, rotation: str = "ccw",
                         name: str = "blade") -> ca.Function:
    """Build the residual of one blade's equations of motion (inertia, gravity, elasticity).

    Parameters
    ----------
    points : BeamPoints
        Spanwise data of the blade.
    r_hub_b : (3,) array
        Hub centre in body axes relative to the reference point [m].
    shaft_tilt : float
        Forward shaft tilt [rad].
    rotation : {"ccw", "cw"}

    Returns
    -------
    casadi.Function
        Inputs ``q, q_dot, q_ddot`` (M), ``psi`` [rad], ``Omega`` [rad/s], ``theta`` (blade pitch at
        the root without built-in twist [rad]), ``vel_b, omega_b, acc_b, omega_dot_b`` (3 each,
        body-axis velocity, angular velocity and their body-axis time derivatives), ``g_b`` (3,
        gravity in body axes [m/s^2]). Outputs: ``residual`` (M) = ``Q_inertial + Q_gravity +
        Q_elastic + Q_damper`` [N m per unit modal coordinate]; ``force_b``, ``moment_b`` (3 each),
        the inertial-plus-gravity load the blade's mass exerts on the hub, ``-sum m (a - g)`` and
        ``-sum rho x m (a - g)`` about the reference point in body axes; ``kinetic``, ``strain``
        energies [J] (kinetic in the inertial frame) for checks.

    Notes
    -----
    Add the aerodynamic generalized forces to ``residual`` to obtain the blade equations
    ``residual + Q_aero = 0``; they are linear in ``q_ddot``, ``acc_b`` and ``omega_dot_b``.
    The points are written in the rotating frame (:func:`frame_terms` carries the hub motion to
    it once per blade); this is an SX Function with the point kernel inlined over the points,
    the rotor model maps the kernels of :func:`build_point_kernels` from an MX graph instead.
    """
    kern = build_point_kernels(points, name=name)
    proj = kern.projection
    names_in = ["q", "q_dot", "q_ddot", "psi", "Omega", "theta", "vel_b", "omega_b", "acc_b",
                "omega_dot_b", "g_b"]
    m_modes = points.n_modes
    sizes = {"q": m_modes, "q_dot": m_modes, "q_ddot": m_modes}
    syms = {k: ca.SX.sym(k, sizes.get(k, 3 if k.endswith("_b") else 1)) for k in names_in}
    q, qd, qdd = syms["q"], syms["q_dot"], syms["q_ddot"]
    fr = frame_terms(syms["psi"], syms["Omega"], syms["vel_b"], syms["omega_b"], syms["acc_b"],
                     syms["omega_dot_b"], syms["g_b"], t_bh=hub_frame(shaft_tilt), r_hub_b=r_hub_b,
                     rotation=rotation)
    gq = proj.gq(q)
    pt_map = kern.direct.map(kern.n_points, "serial")
    l9, fr_, mr_, ke, se = pt_map(proj.coords(q, gq), proj.rates(qd, gq), proj.accelerations(qd, qdd, gq, q),
                                  proj.curvatures(q), syms["theta"], fr["v0"], fr["w"], fr["a0"], fr["alpha"],
                                  kern.data)
    ones = ca.DM.ones(kern.n_points, 1)
    force_b, moment_b = hub_loads(fr["T_br"], r_hub_b, ca.mtimes(fr_, ones), ca.mtimes(mr_, ones))
    root_force, spring = root_loads(points, q, qd)
    residual = proj.project(l9[0:6, :], gq, l9[6:9, :]) + root_force
    strain_tot = ca.mtimes(se, ones) + spring
    return ca.Function(name, [syms[k] for k in names_in],
                       [residual, force_b, moment_b, ca.mtimes(ke, ones), strain_tot],
                       names_in, ["residual", "force_b", "moment_b", "kinetic", "strain"])


def foreshortening(modes, r_over_R: np.ndarray, n_gauss: int = 4) -> np.ndarray:
    """Foreshortening matrices ``G(r) = int_e^r (V'^T V' + W'^T W') dx`` at stations ``r_over_R``.

    Exact for the cubic Hermite shapes (the integrand is a polynomial of degree 4 on each element,
    integrated by ``n_gauss >= 3`` Gauss points per element piece). Vectorized over stations.

    Returns
    -------
    ndarray
        ``(n_stations, M, M)``.
    """
    r_over_R = np.atleast_1d(np.asarray(r_over_R, float))
    edges = np.asarray(modes.element_edges, float)
    big_r = modes.radius
    r = r_over_R * big_r
    xg, wg = np.polynomial.legendre.leggauss(n_gauss)
    lo = edges[:-1][None, :]                                      # (1, n_e)
    hi = np.minimum(edges[1:][None, :], r[:, None])               # (n_s, n_e)
    hi = np.maximum(hi, lo)
    nodes = 0.5 * (hi - lo)[..., None] * xg + 0.5 * (hi + lo)[..., None]   # (n_s, n_e, n_g)
    weights = 0.5 * (hi - lo)[..., None] * wg
    f = modes.shapes(np.clip(nodes.ravel() / big_r, edges[0] / big_r, 1.0))
    m = modes.n_modes
    vp = f.v_r.reshape(*nodes.shape, m)
    wp = f.w_r.reshape(*nodes.shape, m)
    return (np.einsum("seg,segi,segj->sij", weights, vp, vp)
            + np.einsum("seg,segi,segj->sij", weights, wp, wp))


@dataclass(frozen=True)
class AxialRemainder:
    """Higher-order part of the inextensional foreshortening at a set of stations.

    ``u(r) - (-1/2 q^T G(r) q) = int_e^r eta(s(x)) dx = sum_k weights[r, k] eta(s_k)``, ``s = v'^2 +
    w'^2`` at fixed nodes (Gauss points of the elements) and :func:`axial_eta`. The weights
    integrate, element by element, the polynomial through the element's nodes from the root to
    each station (Gauss weights for whole elements, so the integral is exact for polynomial
    integrands of degree ``2 n_gauss - 1`` there).

    Attributes
    ----------
    weights : (n, K) integration weights from the root to each station [m]
    node_vp, node_wp : (K, M) lag and flap slope shapes at the nodes
    element_weights : (E, g) array, optional
        The whole elements' weights (``K = E g`` nodes, ``g`` per element, in element order): a
        station's row of ``weights`` holds exactly these on every element wholly inboard of it.
        With them the rule is applied factored (:class:`ModalProjection`); ``None``: as the
        dense ``weights``.
    """

    weights: np.ndarray
    node_vp: np.ndarray
    node_wp: np.ndarray
    element_weights: np.ndarray | None = None


def axial_eta(s, derivative: int = 0):
    """``eta(s) = sqrt(1 - s) - 1 + s/2`` (higher-order foreshortening rate) or its derivatives.

    Written without cancellation (``eta = -s^2 / (2 (1 + sqrt(1 - s))^2)``, ``eta' = -s / (2 sqrt(1
    - s) (1 + sqrt(1 - s)))``, ``eta'' = -1 / (4 (1 - s)^{3/2})``). ``s = v'^2 + w'^2 = 1`` is a slope
    of 90 deg, where the inextensional axis turns back on itself; beyond :data:`AXIAL_S_MAX` (slope
    60 deg, never met in flight) ``eta`` continues as its second-order Taylor polynomial, so a
    solver's iterate there stays finite (C^2 at the junction).
    """
    sc = AXIAL_S_MAX
    t = ca.fmin(s, sc)
    d = s - t

    def e0(x):
        r = ca.sqrt(1.0 - x)
        return -x ** 2 / (2.0 * (1.0 + r) ** 2)

    def e1(x):
        r = ca.sqrt(1.0 - x)
        return -x / (2.0 * r * (1.0 + r))

    def e2(x):
        return -0.25 / (1.0 - x) ** 1.5

    e1c, e2c = -sc / (2.0 * math.sqrt(1 - sc) * (1 + math.sqrt(1 - sc))), -0.25 / (1 - sc) ** 1.5
    if derivative == 0:
        return e0(t) + e1c * d + 0.5 * e2c * d ** 2
    if derivative == 1:
        return e1(t) + e2c * d
    if derivative == 2:
        return e2(t)
    if derivative == 3:
        # d/ds of e2(min(s, s_max)): zero on the Taylor continuation
        return -0.375 / (1.0 - t) ** 2.5 * (s < sc)
    raise ValueError(f"derivative must be 0, 1, 2 or 3, got {derivative}")


#: Largest ``s = v'^2 + w'^2`` of the exact foreshortening rate (slope 60 deg), :func:`axial_eta`.
AXIAL_S_MAX = 0.75


def axial_remainder(modes, r_over_R, n_gauss: int = 6) -> AxialRemainder:
    """:class:`AxialRemainder` at stations ``r_over_R`` (nodes: ``n_gauss`` Gauss points per element).

    On each element the mode slopes are quadratic, ``s`` quartic and ``eta(s) ~ -s^2/8`` of degree
    8: six Gauss points integrate it exactly over whole elements; the partial element up to a
    station integrates the degree-5 interpolant through the same nodes.
    """
    r_over_R = np.atleast_1d(np.asarray(r_over_R, float))
    edges = np.asarray(modes.element_edges, float)
    big_r = modes.radius
    r = r_over_R * big_r
    xg, wg = np.polynomial.legendre.leggauss(n_gauss)
    # Integrals of the Lagrange basis through xg from -1 to x: coefficients by the Vandermonde inverse.
    coef = np.linalg.inv(np.vander(xg, increasing=True))            # column j: basis j, monomial rows
    n_e = edges.size - 1
    weights = np.zeros((r.size, n_e * n_gauss))
    for j in range(n_e):                                             # numpy, build time only
        lo, hi = edges[j], edges[j + 1]
        half = 0.5 * (hi - lo)
        x_end = np.clip((r - 0.5 * (hi + lo)) / half, -1.0, 1.0)       # station in element coordinates
        powers = np.arange(1, n_gauss + 1)
        prim = (x_end[:, None] ** powers - (-1.0) ** powers) / powers  # int_-1^x xi^k, k = 0..n-1
        w_part = half * prim @ coef
        full = r >= hi
        w_part[full] = half * wg
        weights[:, j * n_gauss:(j + 1) * n_gauss] = np.where((r > lo)[:, None], w_part, 0.0)
    nodes = (0.5 * (edges[1:, None] - edges[:-1, None]) * xg + 0.5 * (edges[1:, None] + edges[:-1, None])).ravel()
    f = modes.shapes(nodes / big_r)
    whole = 0.5 * (edges[1:, None] - edges[:-1, None]) * wg                # (n_e, n_gauss): the rows `full` above
    return AxialRemainder(weights=weights, node_vp=np.asarray(f.v_r, float), node_wp=np.asarray(f.w_r, float),
                          element_weights=whole)


def beam_points(modes, rotor, *, n_gauss: int | None = None, exact_foreshortening: bool = True) -> BeamPoints:
    """Spanwise points of the nonlinear blade from a modal analysis and the rotor data.

    The points are the modal analysis' own Gauss quadrature (split at the table, twist and lumped
    mass stations, so the piecewise-linear tables integrate exactly) plus one point per lumped
    mass; the section inertia is split between chordwise and normal spreads by
    ``BladeStructure.chordwise_inertia_fraction`` exactly as in the modal analysis, so that the
    small-motion limit of the nonlinear blade reproduces its mass and stiffness matrices (up to the
    rotary inertia of bending, which only the nonlinear blade carries).

    Parameters
    ----------
    modes : helisym.model.blade.BladeModes
        Modal analysis of the blade (its ``collective`` is only the linearization point of the
        modes; the nonlinear blade takes the pitch as an input).
    rotor : helisym.model.aircraft.MainRotor
    n_gauss : int, optional
        Gauss-Legendre points per element instead of the modal analysis' quadrature (which splits
        every element at the table and twist stations, exact for the tables but ~150 points on
        the UH-60A). The nonlinear model uses 4 per element: the kinks of the piecewise-linear
        tables inside an element then cost a small quadrature error (documented in
        ``docs/blade_dynamics.md``), against an eightfold cheaper blade.
    exact_foreshortening : bool
        Carry the higher-order foreshortening (:class:`AxialRemainder`); ``False``: quadratic only.
    """
    from helisym.model import blade as _blade  # local import: blade imports numpy/scipy only

    s = rotor.blade
    big_r = rotor.radius
    e = modes.root_radius
    edges = np.asarray(modes.element_edges)
    if n_gauss is None:
        _, r, wq = _blade._quadrature(edges, _blade._breakpoints(rotor, e))
    else:
        if n_gauss < 2:
            raise ValueError(f"n_gauss must be >= 2, got {n_gauss}")
        xg, wg = np.polynomial.legendre.leggauss(n_gauss)
        lo, hi = edges[:-1, None], edges[1:, None]
        r = (0.5 * (hi - lo) * xg + 0.5 * (hi + lo)).ravel()
        wq = (0.5 * (hi - lo) * wg).ravel()
    lm = s.lumped_masses
    r_l = np.array([x.r_over_R * big_r for x in lm])
    rr = np.concatenate([r, r_l]) / big_r
    n_d, n_l = r.size, r_l.size
    m_d = s.table("mass_per_length", r / big_r) * wq
    k_m2 = np.concatenate([s.table("polar_radius_of_gyration", r / big_r) ** 2,
                           np.array([x.polar_inertia / x.mass if x.mass > 0 else 0.0 for x in lm])])
    eta = np.concatenate([s.table("cg_offset", r / big_r), np.zeros(n_l)])
    k_cg2 = np.maximum(k_m2 - eta**2, 0.0)  # about the mass centre (parallel axes)
    f_c = s.chordwise_inertia_fraction
    tw = np.interp(rr, rotor.twist_r_over_R, rotor.twist)
    slopes = np.diff(rotor.twist) / (np.diff(rotor.twist_r_over_R) * big_r)
    seg = np.clip(np.searchsorted(rotor.twist_r_over_R, rr, side="right") - 1, 0, slopes.size - 1)
    tw_rate = slopes[seg]
    zeros_l = np.zeros(n_l)
    stiff = lambda name: np.concatenate([s.table(name, r / big_r) * wq, zeros_l])  # noqa: E731
    f = modes.shapes(rr)
    root = modes.shapes(np.array([e / big_r]))
    return BeamPoints(
        r=rr * big_r, mass=np.concatenate([m_d, np.array([x.mass for x in lm])]), eta_cg=eta,
        k_chord2=f_c * k_cg2, k_normal2=(1.0 - f_c) * k_cg2,
        ei_flap=stiff("ei_flap"), ei_lag=stiff("ei_lag"), gj=stiff("gj"),
        twist=tw, twist_rate=np.concatenate([tw_rate[:n_d], zeros_l]),
        W=f.w, Wp=f.w_r, Wpp=f.w_rr, V=f.v, Vp=f.v_r, Vpp=f.v_rr, F=f.phi, Fp=f.phi_r,
        G=foreshortening(modes, rr), remainder=axial_remainder(modes, rr) if exact_foreshortening else None, root_Vp=root.v_r[0], root_F=root.phi[0], root_Wp=root.w_r[0],
        flap_spring=s.flap_spring if s.root == "articulated" else 0.0,
        lag_spring=s.lag_spring if s.root == "articulated" else 0.0,
        lag_damper=s.lag_damper if s.root == "articulated" else 0.0,
        pitch_link=s.pitch_link_stiffness if np.isfinite(s.pitch_link_stiffness) else 0.0,
        names=tuple(modes.labels))
