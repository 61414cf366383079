"""What a trim returns: :class:`TrimResult`, :class:`SolverStats` and :class:`TrimError`."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import casadi as ca
import numpy as np

from helisym.model.controls import pitch_to_stick
from helisym.trim.condition import FlightCondition


from helisym.trim.system import (AIRCRAFT_UNKNOWNS, CONDITION_LAYOUT, CONTROL_NAMES, INCH, STICK_NAMES,
                                  _LATERAL_SWITCH, TrimSystem)

__all__ = ["SolverStats", "TrimError", "TrimResult"]


@dataclass(frozen=True)
class SolverStats:
    """Cost and outcome of a trim solve.

    Attributes
    ----------
    method : str
        ``'simultaneous'`` or ``'inner_outer'``.
    solver : str
        ``'ipopt'`` or ``'newton'``.
    status : str
        The solver's return status.
    iterations : int or None
    n_unknowns : int
        Unknowns seen by the solver (outer only for inner/outer).
    n_residual, n_jacobian : int
        Residual and Jacobian evaluations.
    solve_s, setup_s, build_s, total_s : float
        Wall times [s]: the solve, the solver construction, the trim equations' construction
        (zero when a prebuilt :class:`TrimSystem` was reused), the whole call.
    """

    method: str
    solver: str
    status: str
    iterations: int | None
    n_unknowns: int
    n_residual: int
    n_jacobian: int
    solve_s: float
    setup_s: float
    build_s: float
    total_s: float


class TrimError(RuntimeError):
    """No trim found: carries the solver status, its iterations and the largest residual groups.

    Attributes
    ----------
    status : str
        The solver's return status (or ``'evaluation_error'``).
    iterations : int or None
    groups : dict
        ``max |scaled residual|`` of every equation group at the last iterate.
    worst : list of (str, float)
        The equation groups sorted by decreasing residual (NaN first).
    condition : FlightCondition
    x : numpy.ndarray
        The last iterate (NOT a trim).
    check : TrimCheck or None
        The failed acceptance check of a converged but rejected root (:mod:`helisym.trim.acceptance`).
    cause : str or None
        What stops the trim, where it was diagnosed (:func:`diagnose_failure`): ``'control_travel'``,
        ``'spurious_root'``, ``'solver'``.
    """

    def __init__(self, message: str, *, status: str, iterations: int | None, groups: Mapping[str, float],
                 condition: FlightCondition, x=None, solver: str = "", check=None, cause: str | None = None):
        self.status, self.iterations, self.solver = status, iterations, solver
        self.check = check
        self.cause = cause
        self.groups = dict(groups)
        self.worst = sorted(self.groups.items(), key=lambda kv: -(math.inf if not math.isfinite(kv[1]) else kv[1]))
        self.condition = condition
        self.x = None if x is None else np.asarray(x, float).ravel()
        top = ", ".join(f"{k} {v:.2e}" for k, v in self.worst[:3])
        its = "" if iterations is None else f" after {iterations} iterations"
        what = (f"{solver} converged{its} to a root rejected as {status!r}" if check is not None
                else f"{solver} returned {status!r}{its}")
        super().__init__(f"no trim at {condition.airspeed_kn:.1f} kn: {what}; "
                         f"largest scaled residual groups: {top}" + (f" ({message})" if message else ""))


@dataclass(frozen=True)
class TrimResult:
    """A converged trim (never returned unconverged; see :class:`TrimError`).

    Attributes
    ----------
    condition : FlightCondition
    controls : dict
        ``theta_0, theta_1s, theta_1c, theta_t`` [rad] (root collective in the model's twist
        reference; cyclic signs of ``docs/conventions.md``).
    attitude : dict
        ``phi, theta`` [rad].
    rates : dict
        ``p, q, r`` [rad/s].
    flow_angles : dict
        ``alpha_F, beta_F`` [rad]: the body velocity is
        ``V (cos a cos b, sin b, sin a cos b)``.
    blade_harmonics : dict
        Mode label -> Fourier coefficients of the reference blade's modal coordinate, ordered as
        :attr:`harmonic_labels` (Eq. 15) [modal units].
    inflow, tail : dict
        Constant wake states [-] and tail states (``lambda_t`` [-], ``eps_tail``, ``sigma_tail`` [rad]).
    unsteady_harmonics : numpy.ndarray or None
        Shape (R, 8, 2H+1): station, state, coefficient (Eqs. 18-20).
    residuals : dict
        ``max |scaled residual|`` of every equation group at the solution.
    max_residual : float
    stats : SolverStats
    x : numpy.ndarray
        All trim unknowns (names in :attr:`unknown_names`).
    p : numpy.ndarray
        ``[rho, a_sound]`` [kg/m^3, m/s] of the condition, followed by the design offsets of a
        model with design parameters: the model's ``f_p`` / ``residual`` input.
    harmonics, n_points : int
        ``H`` and the azimuth grid size ``N``.
    model : HelicopterModel
        The model trimmed (rebuilt if the condition overrides weight or CG).
    lateral_mode : str
        The lateral equation used.
    free : dict
        Condition parameters solved for (``trim(free=...)``), by name.
    """

    condition: FlightCondition
    controls: Mapping[str, float]
    attitude: Mapping[str, float]
    rates: Mapping[str, float]
    flow_angles: Mapping[str, float]
    blade_harmonics: Mapping[str, np.ndarray]
    harmonic_labels: tuple
    inflow: Mapping[str, float]
    tail: Mapping[str, float]
    unsteady_harmonics: np.ndarray | None
    residuals: Mapping[str, float]
    max_residual: float
    stats: SolverStats
    x: np.ndarray
    unknown_names: tuple
    p: np.ndarray
    harmonics: int
    n_points: int
    lateral_mode: str
    free: Mapping[str, float]
    model: Any = field(repr=False)
    system: TrimSystem = field(repr=False)
    c: np.ndarray = field(repr=False)
    #: ``(tag, J)``: the last Newton Jacobian of the solve (warm starts of neighbouring points).
    newton_jacobian: Any = field(default=None, repr=False, compare=False)
    #: The acceptance check (:class:`helisym.trim.acceptance.TrimCheck`), None if skipped.
    check: Any = field(default=None, repr=False, compare=False)
    #: Of an optimized trim: :class:`helisym.trim.optimize.OptimizationStats`, else None.
    optimization: Any = field(default=None, repr=False, compare=False)

    @property
    def u(self) -> np.ndarray:
        """Control vector ``[theta_0, theta_1s, theta_1c, theta_t]`` [rad] (the model's ``u``)."""
        return np.array([self.controls[n] for n in CONTROL_NAMES])

    @property
    def stick(self) -> dict[str, float]:
        """Pilot control positions [in] from the centre of their travel.

        ``delta_col`` (collective, up positive), ``delta_lon`` (longitudinal stick, aft
        positive), ``delta_lat`` (lateral stick, right positive), ``delta_ped`` (pedals, right
        positive): the inverse of the linear stick-to-blade-pitch mixing of
        ``aircraft.controls`` (:func:`helisym.model.controls.pitch_to_stick`, GenHel gearings and
        cross-couplings) applied to :attr:`u`.
        """
        d = pitch_to_stick(self.model.aircraft.controls, self.u) / INCH
        return dict(zip(STICK_NAMES, (float(v) for v in d)))

    @property
    def stick_percent(self) -> dict[str, float]:
        """Control positions in percent of full travel, the flight-test convention.

        Collective from full down, longitudinal stick from full forward, lateral stick from full
        left, pedals from full left: ``50 + 100 delta / travel`` with :attr:`stick` and
        ``aircraft.controls.stick_travel``. Values outside 0-100 are outside the travel.
        """
        travel = np.asarray(self.model.aircraft.controls.stick_travel, dtype=float) / INCH
        return {k: float(50.0 + 100.0 * v / t) for (k, v), t in zip(self.stick.items(), travel)}

    @property
    def outputs(self) -> dict[str, float]:
        """Named outputs at the trim [SI] (:mod:`helisym.trim.outputs`: powers, thrusts, hub loads,
        flapping, the largest section angle of attack and Mach number), and the control margins:
        ``margin_<control>_pitch_pct`` (blade pitch to the nearer end of its travel) and
        ``margin_<stick>_pct`` (stick position to the nearer end of its travel), in % of travel."""
        from helisym.trim.outputs import OUTPUT_LAYOUT, trim_outputs

        y = np.asarray(trim_outputs(self.system)(self.x[:self.system.unknowns.size], self.c), float).ravel()
        out = dict(zip(OUTPUT_LAYOUT.names, (float(v) for v in y)))
        ctl = self.model.aircraft.controls
        for j, n in enumerate(CONTROL_NAMES):
            lo, hi = float(ctl.pitch_min[j]), float(ctl.pitch_max[j])
            out[f"margin_{n}_pitch_pct"] = 100.0 * min(self.controls[n] - lo, hi - self.controls[n]) / (hi - lo)
        for k, v in self.stick_percent.items():
            out[f"margin_{k}_pct"] = min(v, 100.0 - v)
        return out

    @property
    def omega(self) -> float:
        """Rotor speed [rad/s] of the trim (the condition's, on a model with the rotor speed as a
        design parameter; the aircraft's nominal one otherwise)."""
        return self.system.rotor_speed(self.c)

    @property
    def period(self) -> float:
        """One revolution [s]."""
        return 2.0 * math.pi / self.omega

    def periodic_state(self, psi) -> np.ndarray:
        """The full model state on the trimmed orbit at blade-1 azimuth ``psi`` [rad].

        Rotor multiblade coordinates and unsteady states from the reference-blade series (blade k
        at ``psi + 2 pi (k-1) / N_b``), body, inflow and tail states constant, heading
        ``turn_rate psi / Omega``. ``model.residual(y, y_dot, u, psi / Omega, p)`` with
        :meth:`periodic_rate` is the Galerkin error; ``model.f_p(y, u, psi / Omega, p)`` starts a
        simulation from the trim.

        Returns
        -------
        numpy.ndarray
            ``(n_states,)`` for a scalar ``psi``, else ``(n_states, len(psi))``.
        """
        y, _ = self.system.states_at(self.x[:self.system.unknowns.size], self.c, psi)
        return y[:, 0] if np.ndim(psi) == 0 else y

    def periodic_rate(self, psi) -> np.ndarray:
        """Time derivative of :meth:`periodic_state` [state units/s] (from the series)."""
        _, yd = self.system.states_at(self.x[:self.system.unknowns.size], self.c, psi)
        return yd[:, 0] if np.ndim(psi) == 0 else yd

    def galerkin_error(self, n_points: int = 64) -> dict[str, float]:
        """Pointwise model residual on the orbit, on a grid of ``n_points`` azimuths.

        Returns ``max |residual| / scale`` by state block on a uniform grid of blade-1 azimuths,
        with the scales of the trim equations (blade: ``Omega^2`` times the modal mass; body
        force: weight; moment: weight times radius; inflow: the reference ``C_T``; unsteady and
        tail: ``Omega``). The blade and unsteady blocks measure the truncation of the series at
        ``H`` harmonics; the body blocks the ``N_b``/rev vibratory hub loads that a constant body
        state leaves unbalanced (their mean is zero in trim).
        """
        psi = 2.0 * np.pi * np.arange(n_points) / n_points
        y, yd = self.system.states_at(self.x[:self.system.unknowns.size], self.c, psi)
        t = psi / self.omega
        F = self.model.residual.map(n_points, "serial")
        r = np.asarray(F(y, yd, ca.DM(self.u), ca.DM(t.reshape(1, -1)), ca.DM(self.p)))
        sys_ = self.system
        lay = sys_.states
        W = self.model.aircraft.mass.gross_weight
        mm = float(np.max(np.diag(np.asarray(self.model.modes.modal_mass, float))))
        om = self.omega
        scales = {"velocity": W, "rates": W * sys_.radius, "attitude": 1.0, "rotor_q": 1.0,
                  "rotor_q_dot": mm * om ** 2, "inflow": sys_.ct_ref, "unsteady": om, "other": om}
        return {b.name: float(np.max(np.abs(r[lay.slice(b.name)]))) / scales[b.name] for b in lay.blocks}

    def as_dict(self) -> dict[str, Any]:
        """JSON-serializable summary (SI units, plus degrees for the angles)."""
        deg = {k: math.degrees(v) for k, v in {**self.controls, **self.attitude, **self.flow_angles}.items()}
        return {"condition": dataclasses.asdict(self.condition), "airspeed_kn": self.condition.airspeed_kn,
                "rotor_speed_rad_s": self.omega, "lateral_mode": self.lateral_mode, "controls_rad": dict(self.controls),
                "attitude_rad": dict(self.attitude), "rates_rad_s": dict(self.rates),
                "flow_angles_rad": dict(self.flow_angles), "angles_deg": deg,
                "stick_in": self.stick, "stick_percent": self.stick_percent,
                "blade_harmonics": {k: v.tolist() for k, v in self.blade_harmonics.items()},
                "harmonic_labels": list(self.harmonic_labels), "inflow": dict(self.inflow), "tail": dict(self.tail),
                "free": dict(self.free), "residuals": dict(self.residuals), "max_residual": self.max_residual,
                "harmonics": self.harmonics, "n_points": self.n_points, "stats": dataclasses.asdict(self.stats),
                "outputs": self.outputs,
                "optimization": None if self.optimization is None else {
                    k: v for k, v in dataclasses.asdict(self.optimization).items() if k != "history"}}




def build_result(system: TrimSystem, model, condition, z, c, res, stats, free, jacobian=None) -> TrimResult:
    """The :class:`TrimResult` of the unknowns ``z`` and trim parameters ``c`` of ``system``."""
    Z = system.unknowns.unpack(z)
    A = dict(zip(AIRCRAFT_UNKNOWNS, (float(v) for v in Z["aircraft"])))
    K = system.basis.n_coefficients
    Cb = Z["blade"].reshape(K, system.n_modes)                     # coefficient-major
    blade = {lab: Cb[:, j].copy() for j, lab in enumerate(system.mode_labels)}
    uh = None
    if system.unsteady:
        uh = Z["unsteady"].reshape(system.n_stations, K, 8).transpose(0, 2, 1).copy()
    groups = system.group_norms(res)
    lat = {v: k for k, v in _LATERAL_SWITCH.items()}[tuple(float(x) for x in c[CONDITION_LAYOUT.slice("lateral")])]
    return TrimResult(condition=condition, controls={n: A[n] for n in CONTROL_NAMES},
                      attitude={"phi": A["phi"], "theta": A["theta"]},
                      rates={"p": A["p"], "q": A["q"], "r": A["r"]},
                      flow_angles={"alpha_F": A["alpha_F"], "beta_F": A["beta_F"]},
                      blade_harmonics=blade, harmonic_labels=system.basis.labels,
                      inflow=dict(zip(system.unknowns.block("inflow").names, (float(v) for v in Z["inflow"]))),
                      tail=dict(zip(system.unknowns.block("other").names, (float(v) for v in Z["other"]))),
                      unsteady_harmonics=uh, residuals=groups, max_residual=float(np.max(np.abs(res))),
                      stats=stats, x=np.asarray(z, float).copy(), unknown_names=system.unknowns.names,
                      p=system.model_parameters(c),
                      harmonics=system.harmonics,
                      n_points=system.basis.n_points, lateral_mode=lat, free=free, model=model,
                      system=system, c=np.asarray(c, float).copy(), newton_jacobian=jacobian)

