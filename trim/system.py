"""The harmonic-balance trim problem: unknowns, equations and their Functions (seed paper,
"Calculation of Trim State", Eqs. 12-22), built once per model and number of harmonics.

Unknowns (seed paper Eqs. 12-16, 19-20), in this order:

- ``blade``: the reference blade's modal coordinates as Fourier series with ``H`` harmonics,
  Eqs. (14)-(15), coefficient-major (``M (2H+1)``);
- ``aircraft``: ``p q r phi theta alpha_F beta_F theta_0 theta_1s theta_1c theta_t``, Eq. (16);
- ``inflow``: constant wake states (Eq. 5 read as trim values);
- ``other``: constant tail-rotor inflow and tail downwash/sidewash lags (``x_O`` of Eq. 13 plus the
  tail-rotor inflow of this model);
- ``unsteady`` (unsteady aerodynamics only): the Fourier coefficients of the 8 states at each of
  the ``R`` unsteady stations of the reference blade, station-major, Eqs. (18)-(20) (``8R(2H+1)``).

Equations, all built from the model's public ``residual(y, y_dot, u, t, p)``:

- ``blade``: Galerkin projection of the reference blade's residual on ``1, cos k psi, sin k psi``,
  Eq. (17);
- ``force``, ``moment``: the body force and moment balance averaged over the revolution;
- ``kinematics``: the Euler-angle kinematics of a steady turn, ``(phi_dot, theta_dot, psi_dot) =
  (0, 0, turn rate)``;
- ``lateral``: turn coordination, or zero sideslip / zero roll (seed paper, "Trim");
- ``flight_path``: the vertical component of the flight direction equals ``-sin gamma``;
- ``inflow``, ``other``: the wake and tail residuals averaged over the revolution (constant
  averages of those states);
- ``unsteady``: Galerkin projection of each station's unsteady residual, Eqs. (21)-(22).

**The reference-blade route.** All blades are identical with phase ``2 pi k / N_b``. On a grid of
``N`` azimuths with ``N`` a multiple of ``N_b``, blade ``k`` at instant ``psi_i`` sits at grid
point ``i + k N / N_b``. The full model residual is therefore evaluated at the ``N / N_b`` instants
``psi_i = 2 pi i / N`` only: its four blades cover the reference blade at all ``N`` grid azimuths,
and every fixed-frame quantity (hub loads, inflow forcing) is ``2 pi / N_b`` periodic, so its mean
over those instants is its mean over the revolution, exactly. The cost is that of ``N`` reference
blade evaluations, with no duplicate of the assembly. The state ``y(psi_i)`` is built from the
reference series: blade ``k`` at ``psi_i + 2 pi k / N_b``, then multiblade coordinates with
:func:`helisym.model.mbc.coleman`; every map from unknowns to grid values and from grid residuals to
Galerkin coefficients is a constant sparse matrix (no Python loop in the graph).
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Mapping

import casadi as ca
import numpy as np

from helisym.model.atmosphere import G0, isa
from helisym.model.controls import STICK_LAYOUT
from helisym.model.layout import Block, Layout
from helisym.model.mbc import coleman, coleman_derivative
from helisym.trim.condition import ROTOR_SPEED_RANGE, FlightCondition
from helisym.trim.harmonic import FourierBasis, default_n_points, eliminate_linear


__all__ = ["AIRCRAFT_UNKNOWNS", "CONDITION_LAYOUT", "CONTROL_NAMES", "FREE_PARAMETERS", "STICK_NAMES", "TrimSystem",
           "condition_layout", "grid_points"]

#: Aircraft trim unknowns, seed paper Eq. (16) [rad/s x3, rad x4, rad x4].
AIRCRAFT_UNKNOWNS = ("p", "q", "r", "phi", "theta", "alpha_F", "beta_F", "theta_0", "theta_1s", "theta_1c", "theta_t")
_AIRCRAFT_UNITS = ("rad/s",) * 3 + ("rad",) * 8
CONTROL_NAMES = ("theta_0", "theta_1s", "theta_1c", "theta_t")
#: Pilot controls of :attr:`TrimResult.stick` (``helisym.model.controls.STICK_LAYOUT``).
STICK_NAMES = STICK_LAYOUT.names
INCH = 0.0254  #: one inch [m]
#: Parameters of the trim equations: the flight condition, the atmosphere and the lateral switch.
CONDITION_LAYOUT = Layout([Block("flight", ("airspeed", "turn_rate", "flight_path_angle"), ("m/s", "rad/s", "rad"),
                                 "condition"),
                           Block("atmosphere", ("rho", "a_sound"), ("kg/m^3", "m/s"), "condition"),
                           Block("lateral", ("lateral_beta", "lateral_phi", "lateral_coordination"), "1", "condition")])
#: Condition parameters that ``trim(free=...)`` may turn into unknowns.
#: The CG design offsets (:data:`helisym.model.assembly.DESIGN_PARAMETERS`), body axes [m].
CG_DESIGN = ("cg_x", "cg_y", "cg_z")
FREE_PARAMETERS = ("airspeed", "turn_rate", "flight_path_angle")
#: Largest blade slope ``|v'|, |w'|`` [rad] of a trim unknown's range (:meth:`TrimSystem.modal_bounds`).
MAX_BLADE_SLOPE = 0.35
#: Largest elastic twist [rad] of a trim unknown's range.
MAX_BLADE_TWIST = 0.35


def condition_layout(model) -> Layout:
    """The trim parameter layout of a model: :data:`CONDITION_LAYOUT`, followed by the model's
    design offsets (``model.config.design``, :data:`helisym.model.assembly.DESIGN_PARAMETERS`)
    when it has any (their units from :data:`~helisym.model.assembly.DESIGN_UNITS`)."""
    design = tuple(getattr(model.config, "design", None) or ())
    if not design:
        return CONDITION_LAYOUT
    from helisym.model.assembly import DESIGN_UNITS

    return Layout(list(CONDITION_LAYOUT.blocks)
                  + [Block("design", design, tuple(DESIGN_UNITS[d] for d in design), "design")])


_LATERAL_SWITCH = {"zero_sideslip": (1.0, 0.0, 0.0), "zero_roll": (0.0, 1.0, 0.0), "coordinated": (0.0, 0.0, 1.0)}


def _sparse_dm(a: np.ndarray) -> ca.DM:
    """Numeric matrix as a sparse DM (structural zeros dropped)."""
    rows, cols = np.nonzero(a)
    return ca.DM.triplet(rows.tolist(), cols.tolist(), ca.DM(a[rows, cols]), a.shape[0], a.shape[1])


def grid_points(harmonics: int, n_blades: int, n_points: int | None = None) -> int:
    """Azimuth grid size of the trim: a multiple of the number of blades.

    Parameters
    ----------
    harmonics : int
        ``H``.
    n_blades : int
        ``N_b``.
    n_points : int, optional
        Requested minimum; default :func:`helisym.trim.harmonic.default_n_points` ``(H) = 4H + 4``
        (exact Galerkin projection of cubic residuals with explicit forcing to 3/rev).

    Returns
    -------
    int
        The smallest multiple of ``N_b`` that is ``>= max(n_points, 2H + 1)``.
    """
    n = default_n_points(harmonics) if n_points is None else int(n_points)
    n = max(n, 2 * harmonics + 1, n_blades)
    return int(math.ceil(n / n_blades) * n_blades)


# ---------------------------------------------------------------------------------------------
# The trim equations of one model
# ---------------------------------------------------------------------------------------------
class TrimSystem:
    """The harmonic-balance trim equations of a model, built once and reused over conditions.

    Parameters
    ----------
    model : HelicopterModel
        From :func:`helisym.build_model`.
    harmonics : int
        ``H``, harmonics of the blade and unsteady series.
    n_points : int, optional
        Minimum azimuth grid size (see :func:`grid_points`).

    Attributes
    ----------
    basis : FourierBasis
        ``H`` harmonics on ``N`` points (``N`` a multiple of ``N_b``).
    n_instants : int
        ``N / N_b``: the instants at which the full model residual is evaluated.
    unknowns, equations : Layout
        Named trim unknowns and equations (blocks as in the module docstring).
    residual : casadi.Function
        ``(z, c) -> res``: scaled trim residual; ``c`` laid out by :attr:`condition_layout`.
    condition_layout : Layout
        :data:`CONDITION_LAYOUT`, followed by the model's design offsets if it has any
        (:func:`condition_layout`).
    equation_scale : numpy.ndarray
        The residual of equation ``i`` in the units of the model is ``res[i] * equation_scale[i]``.
    """

    def __init__(self, model, harmonics: int = 2, n_points: int | None = None):
        t0 = time.perf_counter()
        self.model = model
        self.condition_layout = condition_layout(model)
        self.design = tuple(getattr(model.config, "design", None) or ())
        ac = model.aircraft
        mr = ac.main_rotor
        self.n_blades = nb = mr.n_blades
        #: the nominal rotor speed [rad/s] (the scales of the equations); the condition's is
        #: :meth:`rotor_speed` (a model with ``design=("rotor_speed",)`` has it as a parameter)
        self.omega = float(mr.rotor_speed)
        self.speed_design = "rotor_speed" in self.design
        self.radius = float(mr.radius)
        self.harmonics = H = int(harmonics)
        if H < 0:
            raise ValueError(f"harmonics must be >= 0, got {harmonics}")
        N = grid_points(H, nb, n_points)
        self.basis = basis = FourierBasis(H, N)
        self.n_instants = ni = N // nb
        lay = model.states
        self.states = lay
        self.mode_labels = tuple(model.modes.labels)
        self.n_modes = len(self.mode_labels)
        self.unsteady = "unsteady" in [b.name for b in lay.blocks]
        self.n_stations = (lay.block("unsteady").size // (8 * nb)) if self.unsteady else 0
        self.unknowns, self.equations = self._layouts()
        psi_inst = basis.psi[:ni]
        self.t_instants = psi_inst / self.omega
        self._phase = 2.0 * np.pi * np.arange(nb) / nb
        maps = self._state_maps(psi_inst)
        self._Pb, self._Pu = self._projections(psi_inst)
        rho0, area = float(model.p0[model.parameter_layout.index("rho")]), math.pi * self.radius ** 2
        self.ct_ref = ac.mass.gross_weight / (rho0 * area * (self.omega * self.radius) ** 2)
        self.equation_scale = self._scales()
        self._build_functions(maps["blade"], maps["unsteady"])
        self._solvers: dict = {}
        self.build_s = time.perf_counter() - t0

    def _layouts(self) -> tuple[Layout, Layout]:
        """The named unknowns (blade harmonics, aircraft, inflow, tail, unsteady harmonics) and
        equations of the trim (module docstring)."""
        lay, tags, R = self.states, self.basis.labels, self.n_stations
        slug = [lab.replace(" ", "") for lab in self.mode_labels]
        inflow_names = lay.block("inflow").names
        other_names = lay.block("other").names
        blocks = [Block("blade", tuple(f"{s}_{t}" for t in tags for s in slug), "1", "blade"),
                  Block("aircraft", AIRCRAFT_UNKNOWNS, _AIRCRAFT_UNITS, "aircraft"),
                  Block("inflow", inflow_names, "1", "inflow"),
                  Block("other", other_names, lay.block("other").unit, "other")]
        eqs = [Block("blade", tuple(f"r_{s}_{t}" for t in tags for s in slug), "1", "blade"),
               Block("force", ("X", "Y", "Z"), "1", "body"), Block("moment", ("L", "M", "N"), "1", "body"),
               Block("kinematics", ("phi_dot", "theta_dot", "psi_dot"), "rad/s", "kinematics"),
               Block("lateral", ("lateral",), "1", "lateral"), Block("flight_path", ("flight_path",), "1", "flight_path"),
               Block("inflow", tuple(f"r_{n}" for n in inflow_names), "1", "inflow"),
               Block("other", tuple(f"r_{n}" for n in other_names), "1", "other")]
        if self.unsteady:
            blocks.append(Block("unsteady", tuple(f"x{i + 1}_s{s + 1}_{t}" for s in range(R) for t in tags
                                                  for i in range(8)), "1", "unsteady"))
            eqs.append(Block("unsteady", tuple(f"r_x{i + 1}_s{s + 1}_{t}" for s in range(R) for t in tags
                                               for i in range(8)), "1", "unsteady"))
        return Layout(blocks), Layout(eqs)

    def _projections(self, psi_inst) -> tuple[np.ndarray, np.ndarray]:
        """Galerkin projections of the reference blade (and its unsteady states) from the residuals
        of the model at the instants, in multiblade coordinates (constant numpy matrices): blade
        ``k`` at instant ``i`` is grid point ``i + k n_i``, its residual ``res_mbc_i T_i[k, :]``."""
        nb, ni, R, M = self.n_blades, self.n_instants, self.n_stations, self.n_modes
        P = self.basis.projection                                     # (K, N)
        K = self.basis.n_coefficients
        Pb = np.zeros((M * K, ni * M * nb))
        Pu = np.zeros((8 * R * K, ni * 8 * R * nb))
        for i in range(ni):                                            # constant construction
            T, _ = coleman(psi_inst[i], nb)
            B = np.zeros((K, nb))
            for k in range(nb):
                B += np.outer(P[:, i + k * ni], T[k, :])
            # equation index h*M + j  <-  residual index (i, j*nb + c)
            Pb[:, i * M * nb:(i + 1) * M * nb] = np.einsum("hc,jJ->hjJc", B, np.eye(M)).reshape(M * K, M * nb)
            if self.unsteady:
                # equation index s*8K + h*8 + l  <-  residual index (i, k*8R + s*8 + l)
                Pk = P[:, [i + k * ni for k in range(nb)]]                 # (K, nb)
                blk = np.einsum("hk,sS,lL->shlkSL", Pk, np.eye(R), np.eye(8)).reshape(8 * R * K, nb * 8 * R)
                Pu[:, i * 8 * R * nb:(i + 1) * 8 * R * nb] = blk
        return Pb, Pu

    def _scales(self) -> np.ndarray:
        """The scale of every equation (module docstring of :meth:`group_norms`): blade generalized
        force per unit ``q_ddot / Omega^2``, weight, weight times radius, ``C_T``, ``Omega``."""
        W = self.model.aircraft.mass.gross_weight
        K = self.basis.n_coefficients
        lay = self.states
        modal_mass = np.diag(np.asarray(self.model.modes.modal_mass, dtype=float))
        scale = {
            "blade": np.tile(modal_mass * self.omega ** 2, K),
            "force": np.full(3, W), "moment": np.full(3, W * self.radius),
            "kinematics": np.ones(3), "lateral": np.ones(1), "flight_path": np.ones(1),
            "inflow": np.full(lay.block("inflow").size, self.ct_ref),
            "other": np.full(lay.block("other").size, self.omega),
        }
        if self.unsteady:
            scale["unsteady"] = np.full(8 * self.n_stations * K, self.omega)
        return self.equations.pack(scale)

    def _build_functions(self, Ab, Au) -> None:
        """The symbolic residual ``(z, c) -> res`` (one mapped call of the model's residual on the
        instants), its structured Jacobian and the grid Function."""
        z = ca.MX.sym("z", self.unknowns.size)
        c = ca.MX.sym("c", self.condition_layout.size)
        Z = self.unknowns.unpack(z)
        cv = {n: c[i] for i, n in enumerate(self.condition_layout.names)}
        Y, YD, u, pv, aux = self._grid_symbolic(Z, cv, Ab, Au)
        t_row = aux["t"]
        Rg = self.model.residual.map(self.n_instants, "serial")(Y, YD, u, t_row, pv)   # (n_states, ni), ONE call
        r = self._assemble(Rg, aux)
        #: The residual by plain CasADi AD of its graph (reference of the structured Jacobian).
        self.reference_residual = ca.Function("trim_residual_core", [z, c], [r], ["z", "c"], ["res"])
        jac = self._structured_jacobian(z, c, Y, YD, u, pv, aux, t_row)
        z2, c2 = ca.MX.sym("z", z.sparsity()), ca.MX.sym("c", c.sparsity())
        self.residual = ca.Function("trim_residual", [z2, c2], [self.reference_residual(z2, c2)], ["z", "c"], ["res"],
                                    {"custom_jacobian": jac, "jac_penalty": 0, "never_inline": True,
                                     "enable_forward": False, "enable_reverse": False})
        self._grid = ca.Function("trim_grid", [z, c], [Y, YD, u, pv, t_row], ["z", "c"], ["y", "y_dot", "u", "p", "t"])

    def _assemble(self, Rg, aux):
        """Scaled trim equations from the model residual on the instants ``Rg`` (n_states, ni)."""
        lay, ni = self.states, self.n_instants
        rows = {b.name: Rg[lay.slice(b.name), :] for b in lay.blocks}
        mean = 1.0 / ni
        res = {
            "blade": ca.mtimes(_sparse_dm(self._Pb), ca.vec(rows["rotor_q_dot"])),
            "force": mean * ca.sum2(rows["velocity"]), "moment": mean * ca.sum2(rows["rates"]),
            "kinematics": mean * ca.sum2(rows["attitude"]),
            "lateral": aux["lateral"], "flight_path": aux["flight_path"],
            "inflow": mean * ca.sum2(rows["inflow"]), "other": mean * ca.sum2(rows["other"]),
        }
        if self.unsteady:
            res["unsteady"] = ca.mtimes(_sparse_dm(self._Pu), ca.vec(rows["unsteady"]))
        return self.equations.pack(res) / ca.DM(self.equation_scale)

    def _structured_jacobian(self, z, c, Y, YD, u, pv, aux, t_row) -> ca.Function:
        """Jacobian of the trim residual by the chain rule through the model's structured Jacobian.

        ``res = S vec(R) + a(z, c)`` with ``R_i = r(y_i, y_dot_i, u, t_i, p)`` the model residual
        at instant ``i`` and ``S`` constant, so

            d res / dw = S blkdiag_i(dr/dy_i dy_i/dw + dr/dy_dot_i dy_dot_i/dw + dr/du du/dw
                                     + dr/dp dp/dw) + da/dw,   w = z or c,

        with ``dr/d(.)`` from ``model.residual.jacobian()`` (its implicit-function Jacobian, ONE
        mapped call over the instants) and the cheap maps ``y_i(z, c)`` differentiated by AD. Plain
        AD of the mapped graph would differentiate it in chunks of 64 directions, each calling the
        model's Jacobian again (about 2.5 times slower on the 245-unknown system, docs/trim.md).
        """
        ni, n = self.n_instants, self.states.size
        Rs = ca.MX.sym("R", n, ni)
        r_of_R = self._assemble(Rs, aux)
        S = ca.evalf(ca.jacobian(r_of_R, ca.vec(Rs)))                       # constant, sparse
        jm = self.model.residual.jacobian().map(ni, "serial")
        JY, JYD, JU, JT, JP = jm(Y, YD, u, t_row, pv, ca.MX.zeros(n, ni))    # each (n, ni * cols)

        def blk(J, cols):
            return ca.diagcat(*ca.horzsplit(J, list(range(0, ni * cols + 1, cols))))

        BY, BYD, BU, BP = blk(JY, n), blk(JYD, n), blk(JU, u.numel()), blk(JP, pv.numel())
        out = []
        for w in (z, c):
            dR = (ca.mtimes(BY, ca.jacobian(ca.vec(Y), w)) + ca.mtimes(BYD, ca.jacobian(ca.vec(YD), w))
                  + ca.mtimes(BU, ca.repmat(ca.jacobian(u, w), ni, 1))
                  + ca.mtimes(BP, ca.repmat(ca.jacobian(pv, w), ni, 1)))
            if self.speed_design and w is c:
                # the instants t_i = psi_i / Omega move with the rotor speed
                dR += ca.mtimes(blk(JT, 1), ca.jacobian(ca.vec(t_row), w))
            out.append(ca.mtimes(ca.DM(S), dR) + ca.jacobian(r_of_R, w))
        out_res = ca.MX.sym("out_res", r_of_R.sparsity())
        return ca.Function("jac_trim_residual", [z, c, out_res], out, ["z", "c", "out_res"],
                           ["jac_res_z", "jac_res_c"])

    # -- state construction -------------------------------------------------------------------
    def _state_maps(self, psi) -> dict[str, np.ndarray]:
        """Constant maps from the blade / unsteady unknowns to the model's state blocks at ``psi``.

        Returns a dict of arrays of shape ``(3, len(psi) * block size, n_unknowns)``: index 0 the
        values, 1 and 2 the first and second ``d/dpsi`` [1/rad, 1/rad^2]. Rows are instant-major,
        matching ``vec`` of the ``(block size, n_instants)`` grid matrix.
        """
        psi = np.atleast_1d(np.asarray(psi, dtype=float))
        nb, M, K, R = self.n_blades, self.n_modes, self.basis.n_coefficients, self.n_stations
        b = self.basis
        Ab = np.zeros((3, psi.size * M * nb, M * K))
        Au = np.zeros((3, psi.size * 8 * R * nb, 8 * R * K))
        k2 = np.array([0.0] + [float(n * n) for n in range(1, (nb - 1) // 2 + 1) for _ in (0, 1)]
                      + ([0.0] if nb % 2 == 0 and nb > 1 else []))
        for i, ps in enumerate(psi):                                       # constant construction
            a = ps + self._phase                                          # blade azimuths
            E = [b.matrix_at(a, d).T for d in range(3)]                   # (K, nb): basis at the blades
            T, Tinv = coleman(ps, nb)
            dT = coleman_derivative(ps, nb)
            # Tinv = (T * s)^T with s the scales of the inverse transformation; derivatives follow
            # from T's (d2T/dpsi2 = -n^2 T on the cyclic columns, zero on collective/differential).
            s = np.array([1.0 / nb] + [2.0 / nb] * (2 * ((nb - 1) // 2)) + ([1.0 / nb] if nb % 2 == 0 and nb > 1 else []))
            Ti = [(T * s).T, (dT * s).T, (-(T * k2) * s).T]               # Tinv, dTinv/dpsi, d2Tinv/dpsi2
            G = [E[0] @ Ti[0].T,
                 E[1] @ Ti[0].T + E[0] @ Ti[1].T,
                 E[2] @ Ti[0].T + 2.0 * E[1] @ Ti[1].T + E[0] @ Ti[2].T]  # (K, nb): q_mbc = C G
            for d in range(3):
                # row j*nb + c  <-  column h*M + j
                Ab[d, i * M * nb:(i + 1) * M * nb, :] = np.einsum("hc,jJ->jchJ", G[d], np.eye(M)).reshape(M * nb, M * K)
                if R:
                    # row k*8R + s*8 + l  <-  column s*8K + h*8 + l
                    Au[d, i * 8 * R * nb:(i + 1) * 8 * R * nb, :] = np.einsum(
                        "hk,sS,lL->kslShL", E[d], np.eye(R), np.eye(8)).reshape(nb * 8 * R, 8 * R * K)
        return {"blade": Ab, "unsteady": Au}

    def _omega(self, cv):
        """The rotor speed [rad/s] of the condition values ``cv`` (by name; symbolic or numbers)."""
        return self.omega + cv["rotor_speed"] if self.speed_design else self.omega

    def rate_scales(self, omega: float | None = None) -> np.ndarray:
        """Per state, the scale of its time rate in the units of the harmonic-balance equations:
        body accelerations ``g``, body and Euler rates 1, rotor ``Omega`` and ``Omega^2`` (``q_dot``,
        ``q_ddot``), inflow ``Omega C_T``, unsteady and tail states ``Omega`` (at ``omega`` [rad/s],
        default the nominal speed); used by the periodic shooting's defect and the maneuver model's
        steady flight."""
        om = self.omega if omega is None else float(omega)
        rate = {"velocity": G0, "rates": 1.0, "attitude": 1.0, "rotor_q": om, "rotor_q_dot": om ** 2,
                "inflow": om * self.ct_ref, "other": om, "unsteady": om}
        lay = self.states
        return lay.pack({b.name: np.full(b.size, rate[b.name]) for b in lay.blocks})

    def omega_of(self, c):
        """The main-rotor speed [rad/s] of the condition parameters ``c`` (numbers or symbolic): the
        nominal one plus the design offset ``rotor_speed`` of a model that has it."""
        return self.omega + c[self.condition_layout.index("rotor_speed")] if self.speed_design else self.omega

    def rotor_speed(self, c) -> float:
        """:meth:`omega_of` of numbers, as a float [rad/s]."""
        return float(self.omega_of(np.asarray(c, float).ravel()))

    def _grid_symbolic(self, Z, cv, Ab, Au):
        lay, ni, om = self.states, self.n_instants, self._omega(cv)
        M, nb, R = self.n_modes, self.n_blades, self.n_stations
        za = Z["aircraft"]
        A = {n: za[i] for i, n in enumerate(AIRCRAFT_UNKNOWNS)}
        V = cv["airspeed"]
        al, be = A["alpha_F"], A["beta_F"]
        d = ca.vertcat(ca.cos(al) * ca.cos(be), ca.sin(be), ca.sin(al) * ca.cos(be))  # flight direction, body axes
        vel = V * d
        rates = ca.vertcat(A["p"], A["q"], A["r"])
        one = ca.DM.ones(1, ni)
        # the instants t_i = psi_i / Omega [s] (the rotor speed may be a parameter)
        t_row = ca.DM(self.basis.psi[:ni].reshape(1, -1)) / om
        heading = cv["turn_rate"] * t_row
        blade = [ca.reshape(ca.mtimes(_sparse_dm(Ab[k]), Z["blade"]), M * nb, ni) for k in range(3)]
        vals = {"velocity": ca.repmat(vel, 1, ni), "rates": ca.repmat(rates, 1, ni),
                "attitude": ca.vertcat(A["phi"] * one, A["theta"] * one, heading),
                "rotor_q": blade[0], "rotor_q_dot": om * blade[1],
                "inflow": ca.repmat(Z["inflow"], 1, ni), "other": ca.repmat(Z["other"], 1, ni)}
        rates_ = {"velocity": ca.MX.zeros(3, ni), "rates": ca.MX.zeros(3, ni),
                  "attitude": ca.vertcat(ca.MX.zeros(2, ni), cv["turn_rate"] * one),
                  "rotor_q": om * blade[1], "rotor_q_dot": om ** 2 * blade[2],
                  "inflow": ca.MX.zeros(lay.block("inflow").size, ni), "other": ca.MX.zeros(3, ni)}
        if self.unsteady:
            vals["unsteady"] = ca.reshape(ca.mtimes(_sparse_dm(Au[0]), Z["unsteady"]), 8 * R * nb, ni)
            rates_["unsteady"] = om * ca.reshape(ca.mtimes(_sparse_dm(Au[1]), Z["unsteady"]), 8 * R * nb, ni)
        Y = ca.vertcat(*[vals[b.name] for b in lay.blocks])
        YD = ca.vertcat(*[rates_[b.name] for b in lay.blocks])
        u = ca.vertcat(*[A[n] for n in CONTROL_NAMES])
        pv = ca.vertcat(cv["rho"], cv["a_sound"], *[cv[d] for d in self.design])
        phi, th = A["phi"], A["theta"]
        # turn coordination: zero lateral specific force, (omega x V)_y - g_y = 0 (Chen & Jeske 1981)
        coord = (A["r"] * vel[0] - A["p"] * vel[2]) / G0 - ca.cos(th) * ca.sin(phi)
        lateral = cv["lateral_beta"] * be + cv["lateral_phi"] * phi + cv["lateral_coordination"] * coord
        # vertical (down) component of the flight direction in earth axes = -sin(gamma)
        d_down = -ca.sin(th) * d[0] + ca.sin(phi) * ca.cos(th) * d[1] + ca.cos(phi) * ca.cos(th) * d[2]
        flight_path = d_down + ca.sin(cv["flight_path_angle"])
        return Y, YD, u, pv, {"lateral": lateral, "flight_path": flight_path, "t": t_row}

    def main_rotor_power(self) -> ca.Function:
        """``(z, c) -> P`` [W]: main-rotor shaft power averaged over the revolution (symbolic).

        ``P = Omega <(M - r_hub x F) . z_h>``: the rotor's moment about the hub along the shaft
        axis ``z_h``, from the model's outputs at the trim's ``N / N_b`` instants (the reference
        blade route makes their mean the revolution's mean). Built once.
        """
        if getattr(self, "_power", None) is None:
            from helisym.trim.outputs import grid_outputs

            z, c = ca.MX.sym("z", self.unknowns.size), ca.MX.sym("c", self.condition_layout.size)
            # at the condition's density (the trim's p), not the model's configured altitude
            _, _, m_hub, z_h = grid_outputs(self, z, c)
            torque = ca.sum2(ca.mtimes(z_h.T, m_hub)) / self.n_instants
            self._power = ca.Function("main_rotor_power", [z, c], [self.omega_of(c) * torque], ["z", "c"], ["P"])
        return self._power

    # -- numeric helpers ----------------------------------------------------------------------
    def parameters(self, condition: FlightCondition, design: Mapping[str, float] | None = None) -> np.ndarray:
        """The parameter vector ``c`` (:attr:`condition_layout`) of a condition.

        ``design`` gives design offsets by name (SI, :data:`helisym.model.assembly.DESIGN_UNITS`);
        the others keep the model's nominal values (``model.p0``, zero)."""
        h = self.model.config.altitude if condition.altitude is None else condition.altitude
        atm = isa(h)
        lat = _LATERAL_SWITCH[condition.lateral_mode]
        d = dict(zip(self.design, self.model.parameter_layout.unpack(self.model.p0)["design"])) if self.design else {}
        bad = [k for k in (design or {}) if k not in d]
        if bad:
            raise ValueError(f"design: {bad} are not design parameters of this model; it has {list(self.design)} "
                             "(build_model(design=...))")
        if "weight" in d and condition.weight is not None:
            if "weight" in (design or {}):
                raise ValueError("give the weight once: FlightCondition(weight=...) or design={'weight': ...}, "
                                 "not both")
            # the condition's weight on a model with the weight as a parameter: no rebuild
            d["weight"] = float(condition.weight) - self.model.aircraft.mass.gross_weight
        if "rotor_speed" in d and condition.rotor_speed is not None:
            if "rotor_speed" in (design or {}):
                raise ValueError("give the rotor speed once: FlightCondition(rotor_speed=...) or "
                                 "design={'rotor_speed': ...}, not both")
            # the condition's rotor speed on a model with it as a parameter: no rebuild
            d["rotor_speed"] = float(condition.rotor_speed) - self.omega
        cg_names = [k for k in CG_DESIGN if k in d]
        if cg_names and condition.cg_station is not None:
            twice = [k for k in cg_names if k in (design or {})]
            if twice:
                raise ValueError(f"give the CG once: FlightCondition(cg_station=...) or design={twice}, not both")
            # the condition's CG on a model with the CG as a parameter: no rebuild
            shift = self.model.aircraft.body_position(condition.cg_station)
            for k, v in zip(CG_DESIGN, shift):
                if k in d:
                    d[k] = float(v)
        for k, v in (design or {}).items():
            v = float(v)
            if not math.isfinite(v):
                raise ValueError(f"design[{k!r}]: expected a finite offset, got {v!r}")
            d[k] = v
        if "rotor_speed" in d:
            lo, hi = ROTOR_SPEED_RANGE
            frac = (self.omega + d["rotor_speed"]) / self.omega
            if not lo <= frac <= hi:
                raise ValueError(f"rotor_speed: an offset of {d['rotor_speed']:+.6g} rad/s gives {100 * frac:.1f} % of "
                                 f"the nominal {self.omega:.6g} rad/s; expected {100 * lo:.0f}..{100 * hi:.0f} %")
        parts = {"flight": [condition.airspeed, condition.turn_rate, condition.flight_path_angle],
                 "atmosphere": [atm.density, atm.speed_of_sound], "lateral": lat}
        if self.design:
            parts["design"] = [d[k] for k in self.design]
        return self.condition_layout.pack(parts)

    def model_parameters(self, c) -> np.ndarray:
        """The model's parameter vector ``p`` (:attr:`HelicopterModel.parameter_layout`) from the trim
        parameters ``c``: the atmosphere and the design offsets, by name."""
        cv = self.condition_layout.unpack(np.asarray(c, dtype=float))
        parts = {"atmosphere": cv["atmosphere"]}
        if self.design:
            parts["design"] = cv["design"]
        return self.model.parameter_layout.pack(parts)

    def gross_weight(self, c) -> float:
        """The gross weight [N] of the parameter vector ``c``: the model's, plus the design offset
        ``weight`` of a model that has it."""
        w = self.model.aircraft.mass.gross_weight
        if "weight" in self.design:
            w += float(np.asarray(c, float)[self.condition_layout.index("weight")])
        return w

    def states_at(self, z, c, psi) -> tuple[np.ndarray, np.ndarray]:
        """Full model state ``y(psi)`` and its time derivative on the trimmed orbit.

        Parameters
        ----------
        z : array_like
            Trim unknowns.
        c : array_like
            Condition parameters.
        psi : array_like
            Azimuths of blade 1 [rad] (any values; ``t = psi / Omega``).

        Returns
        -------
        (y, y_dot) : numpy.ndarray, each (n_states, len(psi))
        """
        psi = np.atleast_1d(np.asarray(psi, dtype=float))
        z = np.asarray(z, dtype=float).ravel()
        Z = self.unknowns.unpack(z)
        cv = dict(zip(self.condition_layout.names, np.asarray(c, float).ravel()))
        maps = self._state_maps(psi)
        n = psi.size
        A = dict(zip(AIRCRAFT_UNKNOWNS, Z["aircraft"]))
        al, be = A["alpha_F"], A["beta_F"]
        vel = cv["airspeed"] * np.array([math.cos(al) * math.cos(be), math.sin(be), math.sin(al) * math.cos(be)])
        om = self._omega(cv)
        M, nb, R = self.n_modes, self.n_blades, self.n_stations
        bl = [(maps["blade"][k] @ Z["blade"]).reshape(M * nb, n, order="F") for k in range(3)]
        lay = self.states
        vals = {"velocity": np.repeat(vel[:, None], n, 1), "rates": np.repeat(np.array([A["p"], A["q"], A["r"]])[:, None], n, 1),
                "attitude": np.vstack([np.full(n, A["phi"]), np.full(n, A["theta"]), cv["turn_rate"] * psi / om]),
                "rotor_q": bl[0], "rotor_q_dot": om * bl[1],
                "inflow": np.repeat(Z["inflow"][:, None], n, 1), "other": np.repeat(Z["other"][:, None], n, 1)}
        rts = {"velocity": np.zeros((3, n)), "rates": np.zeros((3, n)),
               "attitude": np.vstack([np.zeros((2, n)), np.full(n, cv["turn_rate"])]),
               "rotor_q": om * bl[1], "rotor_q_dot": om ** 2 * bl[2],
               "inflow": np.zeros((lay.block("inflow").size, n)), "other": np.zeros((3, n))}
        if self.unsteady:
            uu = [(maps["unsteady"][k] @ Z["unsteady"]).reshape(8 * R * nb, n, order="F") for k in range(2)]
            vals["unsteady"], rts["unsteady"] = uu[0], om * uu[1]
        return (np.vstack([vals[b.name] for b in lay.blocks]), np.vstack([rts[b.name] for b in lay.blocks]))

    def controls(self, z) -> np.ndarray:
        """``u = [theta_0, theta_1s, theta_1c, theta_t]`` [rad] from the unknowns."""
        za = self.unknowns.unpack(np.asarray(z, float).ravel())["aircraft"]
        return np.array([za[AIRCRAFT_UNKNOWNS.index(n)] for n in CONTROL_NAMES])

    def inner_blocks(self) -> np.ndarray:
        """Unknown (= equation) indices of the unsteady harmonics, one row per station (Eq. 20)."""
        if not self.unsteady:
            raise ValueError("the model has no unsteady aerodynamic states (aero='quasi_steady')")
        s = self.unknowns.slice("unsteady")
        return np.arange(s.start, s.stop).reshape(self.n_stations, -1)

    def elimination(self):
        """The inner/outer split of :meth:`inner_blocks` (built once; ``derivatives='implicit'``)."""
        if getattr(self, "_elim", None) is None:
            self._elim = eliminate_linear(self.residual, self.inner_blocks(), check_linearity=False,
                                          name="trim_outer")
        return self._elim

    def group_norms(self, res) -> dict[str, float]:
        """``max |res|`` of every equation block (scaled residual)."""
        res = np.asarray(res, dtype=float).ravel()
        out = {}
        for b in self.equations.blocks:
            v = res[self.equations.slice(b.name)]
            out[b.name] = float(np.max(np.abs(v))) if np.all(np.isfinite(v)) else float("nan")
        return out

    def modal_bounds(self) -> np.ndarray:
        """Bounds ``|q_j^k| <= b_j`` on every blade unknown (both solvers; their physical range).

        ``b_j`` is the largest modal amplitude whose slope ``max(|v'|, |w'|)`` along the blade stays
        within :data:`MAX_BLADE_SLOPE` and elastic twist within :data:`MAX_BLADE_TWIST` (the
        moderately-large-deflection range; the UH-60A's steady trims reach 7 deg of lag and 4 deg
        of coning), applied to each Fourier coefficient.
        """
        if getattr(self, "_modal_bounds", None) is None:
            modes = self.model.modes
            rr = np.linspace(modes.root_radius / modes.radius, 1.0, 101)
            f = modes.shapes(rr)
            slope = np.maximum(np.max(np.abs(f.v_r), axis=0), np.max(np.abs(f.w_r), axis=0))
            twist = np.max(np.abs(f.phi), axis=0)
            with np.errstate(divide="ignore"):
                b = np.minimum(np.where(slope > 0, MAX_BLADE_SLOPE / slope, np.inf),
                               np.where(twist > 0, MAX_BLADE_TWIST / twist, np.inf))
            self._modal_bounds = np.tile(b, self.basis.n_coefficients)     # coefficient-major
        return self._modal_bounds

    # -- initial guess ------------------------------------------------------------------------
    def initial_guess(self, condition: FlightCondition, c=None) -> np.ndarray:
        """Unknowns from momentum and blade-element theory (uniform inflow, rigid flapping).

        Thrust equal to the weight with Glauert's inflow; collective of blade-element theory at
        0.75 R; coning of each flap mode from the thrust's generalized force over the modal
        stiffness; mean lag of the first lag mode from the torque of a momentum-theory power
        estimate (:func:`helisym.trim.acceptance.expected_lag`); pitch attitude and forward disk tilt from a parasite drag of ``0.012 pi R^2``
        (about the UH-60A's); tail-rotor pitch 15 deg in hover to 8 deg at high speed.
        """
        c = self.parameters(condition) if c is None else np.asarray(c, float)
        ac = self.model.aircraft
        mr = ac.main_rotor
        W = self.gross_weight(c)
        rho = c[self.condition_layout.index("rho")]
        area = math.pi * self.radius ** 2
        vt = self.rotor_speed(c) * self.radius
        V = condition.airspeed
        ct = W / (rho * area * vt ** 2)
        mu = V * math.cos(condition.flight_path_angle) / vt
        lam_c = V * math.sin(condition.flight_path_angle) / vt
        lam_i = math.sqrt(ct / 2.0)
        for _ in range(50):                                   # Glauert: lam_i = C_T / (2 sqrt(mu^2 + lam^2))
            lam_i = ct / (2.0 * math.sqrt(mu ** 2 + (lam_i + lam_c) ** 2))
        drag = 0.5 * rho * V ** 2 * 0.012 * area
        theta_f = -math.atan2(drag, W)
        lam = lam_i + lam_c - mu * math.tan(theta_f)          # disk tilted forward by about the drag angle
        a_lift = 5.73
        th75 = (6.0 * ct / (mr.solidity * a_lift) + 1.5 * lam) / (1.0 + 1.5 * mu ** 2)
        tw75 = float(np.interp(0.75, mr.twist_r_over_R, mr.twist))
        th0 = th75 - tw75
        a1 = (8.0 / 3.0 * mu * th75 - 2.0 * mu * lam) / (1.0 - 0.5 * mu ** 2)
        th1s = theta_f - a1
        tht = math.radians(15.0 - 7.0 * min(mu / 0.3, 1.0))
        z = np.zeros(self.unknowns.size)
        Z = self.unknowns.unpack(z)
        A = dict.fromkeys(AIRCRAFT_UNKNOWNS, 0.0)
        A.update(theta=theta_f, alpha_F=theta_f + condition.flight_path_angle, theta_0=th0, theta_1s=th1s, theta_t=tht)
        A["p"] = -condition.turn_rate * math.sin(theta_f)
        A["r"] = condition.turn_rate * math.cos(theta_f)
        Z["aircraft"] = np.array([A[n] for n in AIRCRAFT_UNKNOWNS])
        names = self.states.block("inflow").names
        zin = np.zeros(len(names))
        if "a_1^0" in names:
            zin[names.index("a_1^0")] = lam_i / math.sqrt(3.0)
        elif "lambda_0" in names:
            zin[names.index("lambda_0")] = lam_i
        Z["inflow"] = zin
        # coning of the flap modes: thrust per blade at 0.75 R over the modal stiffness
        modes = self.model.modes
        shp = modes.shapes([0.75]).w[0]
        kmod = np.diag(np.asarray(modes.modal_stiffness, float))
        qb = np.zeros(self.n_modes)
        for j, lab in enumerate(self.mode_labels):
            if lab.startswith("flap"):
                qb[j] = (W / self.n_blades) * shp[j] / kmod[j]
        # mean lag of the first lag mode from the rotor torque (trim/acceptance.py, rigid-hinge
        # balance): power from momentum theory (induced, kappa = 1.15), blade-element profile
        # power (C_d0 = 0.009, 1 + 4.65 mu^2), parasite and climb power
        lag = [j for j, lab in enumerate(self.mode_labels) if lab.startswith("lag")]
        if lag and mr.blade.root == "articulated":
            from helisym.trim.acceptance import expected_lag

            power = (1.15 * W * lam_i * vt + rho * area * vt ** 3 * mr.solidity * 0.009 / 8.0 * (1.0 + 4.65 * mu ** 2)
                     + drag * V + W * V * math.sin(condition.flight_path_angle))
            # clipped to +-10 deg: beyond any trim (the UH-60A reaches -6 deg at 160 kn)
            zeta = float(np.clip(expected_lag(self.model, max(power, 0.0) / self.rotor_speed(c), self.rotor_speed(c)),
                                 -0.175, 0.175))
            root_vp = modes.shapes([modes.root_radius / modes.radius]).v_r[0]
            j = lag[0]
            if math.isfinite(zeta) and abs(root_vp[j]) > 0:
                qb[j] = zeta / root_vp[j]
        Zb = Z["blade"].reshape(self.basis.n_coefficients, self.n_modes)
        Zb[0] = qb
        Z["blade"] = Zb.ravel()
        return self.unknowns.pack(Z)



def _model_for(model, condition: FlightCondition):
    """The model with the condition's weight / CG / rotor speed (rebuilt only if they differ).

    A model built with the weight, the CG or the rotor speed as parameters (``build_model(
    design=("weight", "cg_x", "cg_y", "cg_z", "rotor_speed"))``) is not rebuilt for them:
    :meth:`TrimSystem.parameters` sets their offsets from the condition. A CG that moves along an
    axis without its parameter rebuilds; so does another rotor speed without its parameter (main
    and tail rotor at the same fraction of their nominal speeds, blade modes at the new speed).
    """
    ac = model.aircraft
    mass = ac.mass
    changes = {}
    design = tuple(getattr(model.config, "design", None) or ())
    omega0 = float(ac.main_rotor.rotor_speed)
    condition.check_rotor_speed(omega0)
    speed = condition.rotor_speed
    new_speed = speed is not None and speed != omega0 and "rotor_speed" not in design
    if condition.weight is not None and condition.weight != mass.gross_weight and "weight" not in design:
        changes["gross_weight"] = condition.weight
    if condition.cg_station is not None:
        shift = ac.body_position(condition.cg_station)
        if any(s != 0.0 and k not in design for k, s in zip(CG_DESIGN, shift)):
            changes["cg_station"] = tuple(condition.cg_station)
    if not changes and not new_speed:
        return model
    from helisym.model.assembly import build_model

    new_ac = ac.replace(mass=dataclasses.replace(mass, **changes)) if changes else ac
    if new_speed:
        new_ac = new_ac.at_rotor_speed(speed)
    cfg = model.config
    return build_model(new_ac, aero=cfg.aero, inflow=cfg.inflow, n_modes=cfg.n_modes, n_elements=cfg.n_elements,
                       n_aero_stations=cfg.n_aero_stations, n_unsteady_stations=cfg.n_unsteady_stations,
                       altitude=cfg.altitude, stabilator=cfg.stabilator, design=cfg.design,
                       foreshortening=cfg.foreshortening, modal_rotor_speed=cfg.modal_rotor_speed)
