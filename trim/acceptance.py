"""Acceptance check of a converged trim: is it the physical periodic orbit?

A harmonic-balance trim is a root of a nonlinear system, and a root is not necessarily the flight
the user asked for. Two independent checks are applied to every converged trim
(:func:`helisym.trim.trim` with ``check=True``, the default), after a check that the trim flies
the requested flight (0. below), and a trim failing any raises
:class:`~helisym.trim.trim.TrimError` naming the cause:

1. **Mean lag against the rotor torque** (status ``'lag_torque_mismatch'``). The static lag moment
   balance of a rigid blade on an offset lag hinge: the in-plane loads that make the shaft torque
   ``Q`` put a lag moment ``-Q / N_b (1 - e / r_Q)`` on each hinge (drag centre ``r_Q = 0.75 R``),
   held by the centrifugal moment ``Omega^2 e S`` and the lag spring ``k``::

       zeta_expected = -(Q / N_b) (1 - e / (0.75 R)) / (Omega^2 e S + k)

   (Johnson, *Helicopter Theory*, Sec. 9.2; ``S`` the blade's first mass moment about the hinge,
   :func:`helisym.model.blade.mass_properties`). ``zeta`` of the trim is the mean hinge slope of
   the blade, ``sum_j V'_j(e) q_j^0``. On the UH-60A this closed form and the elastic-blade trims
   agree to 0.15 deg from hover to 160 kn (``tests/trim/test_trim_branches.py``); the check
   accepts ``|zeta - zeta_expected| <= LAG_TOLERANCE_DEG + LAG_TOLERANCE_REL |zeta_expected|``.
2. **Stable rotor** (status ``'unstable_rotor'``). The trim is linearized
   (:func:`helisym.model.linearize.linearize`, averaged over the ``N_b`` blade-passage
   instants, which resolves the rotor modes to a few hundredths of 1/s) and every mode that is not
   a rigid-body mode (flap, lag, torsion, inflow, unsteady aerodynamics, tail states: the
   identification of :meth:`~helisym.model.linear.LinearModel.poles`) must have a real part
   below :data:`ROTOR_MAX_REAL`. Rigid-body modes are left alone: the UH-60A with its flight
   control system off has an unstable phugoid and spiral, which are physical.

0. **The requested flight** (status ``'wrong_flight_path'``): the flight-path equation fixes
   only the vertical component of the flight direction, so a root may fly the requested climb
   angle backwards (a steep climb at 10 kn converged to ``alpha_F = -95 deg``, issue #16). In
   forward flight (``cos gamma > 0.05``) the horizontal velocity must point ahead of the heading.

The spurious trims of issue #18 (mean lag of 15-25 deg, rotor modes at +5 to +10 1/s) failed
both checks; the fold behind them is gone with the exact foreshortening of the blade kinematics
(:mod:`helisym.model.blade_dynamics`), and the checks stay as the guard that a trim is what it
claims to be.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["TrimCheck", "check_trim", "expected_lag", "ROTOR_MAX_REAL", "LAG_TOLERANCE_DEG", "LAG_TOLERANCE_REL"]

#: Largest real part [1/s] accepted for a non-rigid-body mode of the trim's linear model.
ROTOR_MAX_REAL = 0.0
#: Tolerance of the mean lag against the torque closed form: absolute [deg] plus relative part.
LAG_TOLERANCE_DEG = 1.5
LAG_TOLERANCE_REL = 0.25
#: Drag centre of the in-plane loads for the lag moment closed form [r/R].
_DRAG_CENTRE = 0.75


@dataclass(frozen=True)
class TrimCheck:
    """Outcome of :func:`check_trim`.

    Attributes
    ----------
    lag_deg : float
        Mean lag hinge slope of the trim (``sum_j V'_j(e) q_j^0``) [deg], negative lagging.
    lag_expected_deg : float
        The torque closed form of the module docstring [deg].
    torque : float
        Main-rotor shaft torque [N m].
    rotor_max_real : float or None
        Largest real part of the non-rigid-body modes [1/s] (None if not computed).
    rotor_mode : str
        Family of that mode (``"lag"``, ``"flap"``, ...).
    status : str
        ``"ok"``, ``"wrong_flight_path"``, ``"lag_torque_mismatch"`` or ``"unstable_rotor"``.
    message : str
        One line naming the cause (empty when ``ok``).
    """

    lag_deg: float
    lag_expected_deg: float
    torque: float
    rotor_max_real: float | None
    rotor_mode: str
    status: str
    message: str

    @property
    def ok(self) -> bool:
        """True if the trim passed both checks."""
        return self.status == "ok"


def expected_lag(model, torque: float, rotor_speed: float | None = None) -> float:
    """Mean lag hinge angle [rad] of the rigid-lag-hinge closed form for a shaft torque [N m] at a
    rotor speed [rad/s] (default the aircraft's nominal one)."""
    from helisym.model.blade import mass_properties

    mr = model.aircraft.main_rotor
    e = float(mr.hinge_offset)
    s1 = float(mass_properties(mr).first_moment)
    k = float(mr.blade.lag_spring) if mr.blade.root == "articulated" else 0.0
    omega = mr.rotor_speed if rotor_speed is None else float(rotor_speed)
    stiff = omega ** 2 * e * s1 + k
    if stiff <= 0.0:
        return math.nan
    return -(torque / mr.n_blades) * (1.0 - e / (_DRAG_CENTRE * mr.radius)) / stiff


def _mean_lag(result) -> float:
    modes = result.model.modes
    root = modes.shapes([modes.root_radius / modes.radius]).v_r[0]
    q0 = np.array([result.blade_harmonics[lab][0] for lab in modes.labels])
    return float(np.dot(root, q0))


def check_trim(result, *, stability: bool = True) -> TrimCheck:
    """Check that a converged trim is the physical orbit (module docstring).

    Parameters
    ----------
    result : TrimResult
    stability : bool
        Also compute the rotor modes (a linearization over ``N_b`` instants: about 0.05 s on the
        58-state and 0.2 s on the 218-state model).

    Returns
    -------
    TrimCheck
    """
    system = result.system
    cond = result.condition
    a, b = result.flow_angles["alpha_F"], result.flow_angles["beta_F"]
    phi, th = result.attitude["phi"], result.attitude["theta"]
    d = (math.cos(a) * math.cos(b), math.sin(b), math.sin(a) * math.cos(b))          # body axes
    forward = math.cos(th) * d[0] + math.sin(phi) * math.sin(th) * d[1] + math.cos(phi) * math.sin(th) * d[2]
    if cond.airspeed > 1.0 and math.cos(cond.flight_path_angle) > 0.05 and forward <= 0.0:
        return TrimCheck(lag_deg=math.nan, lag_expected_deg=math.nan, torque=math.nan, rotor_max_real=None,
                         rotor_mode="", status="wrong_flight_path",
                         message=(f"the trim flies backwards: its horizontal velocity points aft of the heading "
                                  f"(alpha_F {math.degrees(a):+.1f} deg, pitch {math.degrees(th):+.1f} deg), not "
                                  f"the requested flight at {math.degrees(cond.flight_path_angle):+.1f} deg of climb"))
    omega = system.rotor_speed(result.c)
    torque = float(system.main_rotor_power()(result.x, result.c)) / omega
    zeta = _mean_lag(result)
    zexp = expected_lag(result.model, torque, omega)
    lag_deg, exp_deg = math.degrees(zeta), math.degrees(zexp)
    status, message = "ok", ""
    if result.model.aircraft.main_rotor.blade.root == "articulated" and math.isfinite(exp_deg):
        tol = LAG_TOLERANCE_DEG + LAG_TOLERANCE_REL * abs(exp_deg)
        if abs(lag_deg - exp_deg) > tol:
            status = "lag_torque_mismatch"
            message = (f"mean lag {lag_deg:+.2f} deg where the rotor torque {torque / 1e3:.1f} kN m holds "
                       f"{exp_deg:+.2f} deg (rigid-hinge balance, tolerance {tol:.2f} deg): a spurious blade equilibrium")
    re_max, fam = None, ""
    if stability:
        from helisym.model.linearize import linearize   # run time: analysis builds on trim results

        nb = result.model.aircraft.main_rotor.n_blades
        poles = linearize(result.model, result, n_psi=nb).poles()
        groups = np.asarray(poles.dominant_group)
        keep = groups != "rigid_body"
        if np.any(keep):
            ev = poles.eigenvalues[keep]
            i = int(np.argmax(ev.real))
            re_max, fam = float(ev.real[i]), str(groups[keep][i])
            if re_max > ROTOR_MAX_REAL and status == "ok":
                status = "unstable_rotor"
                message = (f"unstable {fam} mode at {re_max:+.3f} {ev[i].imag:+.3f}j 1/s in the trim's linear model: "
                           "a spurious blade equilibrium, not a flyable trim")
    return TrimCheck(lag_deg=lag_deg, lag_expected_deg=exp_deg, torque=torque, rotor_max_real=re_max,
                     rotor_mode=fam, status=status, message=message)
