"""Where a trim's forces and power go: component loads, an energy-method power breakdown, the
blades' elastic twist, and independent momentum-theory references (issue #12, trim offsets).

:func:`breakdown` averages the model's outputs over one revolution of a trim (``n_psi`` azimuths of
blade 1 on the trimmed orbit, :meth:`~helisym.trim.trim.TrimResult.periodic_state`) at the trim's
own density (``model.outputs_p``):

- **Forces and moments** about the CG in body axes [N, N m] of the main rotor (hub loads of the
  blades, their weight and inertia included), fuselage, stabilator, fin and tail rotor, with the
  airframe's weight; their sum is the trim's force balance (zero in straight steady flight; the
  centripetal force ``m V x omega`` in a turn).
- **Main-rotor power by the energy method** (Johnson, *Helicopter Theory*, 1980, Sec. 5-11;
  Leishman, *Principles of Helicopter Aerodynamics*, 2nd ed., 2006, Sec. 5.6):
  ``P = P_i + P_0 + P_p + P_c`` with

  - ``P_i = T v_0``, the induced power of the mean induced velocity ``v_0 = lambda_0 Omega R``
    (``induced_inflow`` output) and the rotor thrust ``T`` along the shaft (blade weight removed):
    the momentum-theory part, *without* the nonuniform-inflow factor kappa;
  - ``P_p = D V``, the parasite power of the airframe drag ``D`` (fuselage, stabilator and fin
    forces against the flight velocity; the tail rotor's drag is in its own power);
  - ``P_c = W V sin(gamma)``, the climb power;
  - ``P_0 = P - P_i - P_p - P_c``, the remainder: profile power plus the induced power's
    nonuniform-inflow excess (``(kappa - 1) T v_0``) and the rotor's own propulsive terms.

  ``P`` is the shaft power ``Omega <(M - r_hub x F) . z_shaft>`` of
  :meth:`~helisym.trim.trim.TrimSystem.main_rotor_power`, averaged the same way.
- **Equivalent flat-plate area** ``f = D / q`` [m^2] of the airframe (``q = rho V^2 / 2``).
- **Elastic twist** [rad] of the blades, mean over the revolution, at ``twist_stations`` (from
  the torsion of the mode shapes and the trim's mean modal coordinates).

References: :func:`momentum_induced_velocity` (Glauert) and :func:`hover_power` (ideal hover
power over a figure of merit) are closed forms, independent of the model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from helisym.model.assembly import airframe_mass_properties

__all__ = ["TrimBreakdown", "breakdown", "momentum_induced_velocity", "hover_power", "COMPONENTS"]

G0 = 9.80665
#: Airframe components of the model's outputs (``<name>_force_b``, ``<name>_moment_b``).
COMPONENTS = ("rotor", "fuselage", "stabilator", "fin", "tail_rotor")
_AIRFRAME_DRAG = ("fuselage", "stabilator", "fin")


@dataclass(frozen=True)
class TrimBreakdown:
    """Loads and power of one trim, averaged over a revolution (SI units; body axes about the CG).

    Attributes
    ----------
    forces, moments : dict of str to numpy.ndarray
        ``(3,)`` per component of :data:`COMPONENTS` and ``"weight"`` (the airframe's, at its mass
        centre; the blades' weight is part of the rotor's hub loads) [N], [N m].
    residual_force, residual_moment : numpy.ndarray
        Sum over the components and the weight [N], [N m].
    thrust : float
        Main-rotor thrust along the shaft, blade weight removed [N].
    weight : float
        Gross weight [N].
    airspeed : float
        True airspeed of the trim [m/s].
    drag : dict of str to float
        Drag of each airframe component and ``"airframe"`` (their sum), along minus the flight
        velocity [N].
    power : dict of str to float
        ``main_rotor``, ``induced`` (``T v_0``), ``parasite``, ``climb``, ``profile_and_other``
        (the remainder) and ``tail_rotor`` [W].
    induced_velocity : float
        Mean induced velocity ``v_0`` of the main rotor [m/s].
    flat_plate_area : float
        ``D / q`` of the airframe [m^2] (NaN below 1 m/s).
    elastic_twist : dict of float to float
        Mean elastic twist [rad] (nose up +) at each ``r/R`` of ``twist_stations``.
    tail_rotor_thrust : float
        [N], before the fin blockage.
    stabilator_incidence : float
        [rad], trailing edge down +.
    n_psi : int
        Azimuths of the average.
    """

    forces: Mapping[str, np.ndarray]
    moments: Mapping[str, np.ndarray]
    residual_force: np.ndarray
    residual_moment: np.ndarray
    thrust: float
    weight: float
    airspeed: float
    drag: Mapping[str, float]
    power: Mapping[str, float]
    induced_velocity: float
    flat_plate_area: float
    elastic_twist: Mapping[float, float]
    tail_rotor_thrust: float
    stabilator_incidence: float
    n_psi: int = field(default=0)

    def table(self) -> str:
        """A short markdown summary (kN, hp, deg)."""
        hp = 745.69987
        rows = [f"| thrust / weight | {self.thrust / self.weight:.4f} |",
                f"| main-rotor power [hp] | {self.power['main_rotor'] / hp:.0f} |"]
        rows += [f"| {k} power [hp] | {self.power[k] / hp:.0f} |" for k in ("induced", "profile_and_other", "parasite",
                                                                            "climb", "tail_rotor")]
        rows += [f"| airframe drag [kN] | {self.drag['airframe'] / 1e3:.3f} |",
                 f"| flat-plate area [m^2] | {self.flat_plate_area:.3f} |"]
        rows += [f"| elastic twist at {r:g} R [deg] | {math.degrees(v):+.2f} |" for r, v in self.elastic_twist.items()]
        return "| quantity | value |\n|---|---|\n" + "\n".join(rows)


def momentum_induced_velocity(thrust: float, rho: float, area: float, airspeed: float = 0.0,
                              climb_angle: float = 0.0) -> float:
    """Glauert's momentum induced velocity [m/s]: ``v = T / (2 rho A sqrt(V_x^2 + (V_z + v)^2))``.

    Solved by Newton's method on ``2 rho A v sqrt(V_x^2 + (V_z + v)^2) = T`` from the hover value
    ``sqrt(T / (2 rho A))`` (Johnson 1980, Eq. 4-4; Leishman 2006, Eq. 2.121), with ``V_x, V_z``
    the flight velocity along and normal to the disk (climb positive, disk taken level).
    """
    if thrust <= 0 or rho <= 0 or area <= 0:
        raise ValueError(f"thrust, rho and area must be positive (got {thrust}, {rho}, {area})")
    vx, vz = airspeed * math.cos(climb_angle), airspeed * math.sin(climb_angle)
    v = math.sqrt(thrust / (2.0 * rho * area))
    for _ in range(100):
        s = math.sqrt(vx * vx + (vz + v) ** 2)
        g = 2.0 * rho * area * v * s - thrust
        dg = 2.0 * rho * area * (s + v * (vz + v) / s)
        step = g / dg
        v -= step
        if abs(step) < 1e-12 * max(1.0, v):
            return v
    raise ArithmeticError("momentum induced velocity did not converge")  # pragma: no cover


def hover_power(thrust: float, rho: float, area: float, figure_of_merit: float) -> float:
    """Hover power [W] of a rotor of figure of merit ``FM``: ``T^1.5 / (sqrt(2 rho A) FM)``."""
    if not 0 < figure_of_merit <= 1:
        raise ValueError(f"figure_of_merit must lie in (0, 1], got {figure_of_merit}")
    return thrust ** 1.5 / math.sqrt(2.0 * rho * area) / figure_of_merit


def breakdown(trim, *, n_psi: int = 32, twist_stations: Sequence[float] = (0.75, 1.0)) -> TrimBreakdown:
    """Loads, power and elastic twist of a trim (module docstring).

    Parameters
    ----------
    trim : TrimResult
    n_psi : int
        Azimuths of blade 1 over the revolution for the averages (32 resolves the 4/rev loads of a
        4-bladed rotor exactly up to 28/rev).
    twist_stations : sequence of float
        ``r/R`` of the elastic twist, within the beam.

    Returns
    -------
    TrimBreakdown
    """
    model = trim.system.model
    if n_psi < 4:
        raise ValueError(f"n_psi must be at least 4, got {n_psi}")
    fo = model.outputs_p
    if fo is None:
        raise ValueError("the model has no outputs_p Function (rebuild it with this version of helisym)")
    psi = 2.0 * math.pi * np.arange(n_psi) / n_psi
    ys = np.atleast_2d(trim.periodic_state(psi))
    p = np.asarray(trim.p, dtype=float)
    res = fo.map(n_psi)(ys, np.repeat(np.asarray(trim.u, dtype=float).reshape(-1, 1), n_psi, axis=1),
                        (psi / trim.omega).reshape(1, -1), np.repeat(p.reshape(-1, 1), n_psi, axis=1))
    names = fo.name_out()
    mean = {k: np.array(res[i]).mean(axis=1) for i, k in enumerate(names)
            if k not in ("alpha", "mach", "cl", "tau", "ln_offset")}
    ac = model.aircraft
    mr = ac.main_rotor
    weight = trim.system.gross_weight(trim.c)
    att = trim.attitude
    phi, theta = att["phi"], att["theta"]
    g_b = G0 * np.array([-math.sin(theta), math.sin(phi) * math.cos(theta), math.cos(phi) * math.cos(theta)])
    forces = {c: mean[f"{c}_force_b"] for c in COMPONENTS}
    moments = {c: mean[f"{c}_moment_b"] for c in COMPONENTS}
    # the airframe's own weight at its mass centre (the blades' weight is in the rotor's hub loads)
    mass = airframe_mass_properties(model, p)          # the trim's weight and CG offsets applied
    m_f = mass["airframe_mass"]
    forces["weight"] = m_f * g_b
    moments["weight"] = np.cross(mass["airframe_cg_b"], m_f * g_b)
    res_f = sum(forces.values())
    res_m = sum(moments.values())
    # thrust along the shaft, blade weight removed (the hub loads carry the blades' weight)
    m_blades = weight / G0 - m_f
    z_h = np.array([-math.sin(mr.shaft_tilt), 0.0, math.cos(mr.shaft_tilt)])
    thrust = float(-(forces["rotor"] - m_blades * g_b) @ z_h)
    # flight velocity relative to the air (body axes) from the trimmed state
    lay = model.states
    y0 = ys[:, 0]
    v_b = y0[lay.slice("velocity")]
    v = float(np.linalg.norm(v_b))
    e_v = v_b / v if v > 1e-9 else np.zeros(3)
    drag = {c: float(-forces[c] @ e_v) for c in _AIRFRAME_DRAG}
    drag["airframe"] = sum(drag.values())
    omega, radius = trim.omega, mr.radius
    v0 = float(mean["induced_inflow"][0]) * omega * radius
    gamma = trim.condition.flight_path_angle
    r_hub = ac.body_position(mr.hub_station)
    p_main = float(omega * (moments["rotor"] - np.cross(r_hub, forces["rotor"])) @ z_h)
    power = {"main_rotor": p_main, "induced": thrust * v0, "parasite": drag["airframe"] * v,
             "climb": weight * v * math.sin(gamma), "tail_rotor": float(mean["tail_rotor_power"][0])}
    power["profile_and_other"] = p_main - power["induced"] - power["parasite"] - power["climb"]
    q = 0.5 * p[model.parameter_layout.index("rho")] * v * v
    f_area = drag["airframe"] / q if v > 1.0 else float("nan")
    labels = list(model.modes.labels)
    q0 = np.array([trim.blade_harmonics[lab][0] for lab in labels])
    tw = np.asarray(model.modes.shapes(np.asarray(twist_stations, dtype=float)).phi) @ q0
    return TrimBreakdown(forces=forces, moments=moments, residual_force=res_f, residual_moment=res_m, thrust=thrust,
                         weight=weight, airspeed=v, drag=drag, power=power, induced_velocity=v0, flat_plate_area=f_area,
                         elastic_twist={float(r): float(t) for r, t in zip(twist_stations, tw)},
                         tail_rotor_thrust=float(mean["tail_rotor_thrust"][0]),
                         stabilator_incidence=float(mean["stabilator_incidence"][0]), n_psi=n_psi)
