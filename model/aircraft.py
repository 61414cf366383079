"""The aircraft data layer: frozen, typed parameter dataclasses loaded from TOML.

The embedded default (``model/data/uh60a.toml``) is a UH-60A-class helicopter assembled from
public GenHel data (Howlett, NASA CR-166309, 1981) and Hilbert's model (NASA TM-85890, 1984); every
number in that file carries its source and confidence. Files store the sources' units with a unit
suffix (``radius_ft = 26.83``); :func:`load_aircraft` converts everything to SI once, so the
physics only ever sees SI.

Positions on the airframe are given as stations ``(FS, BL, WL)``: fuselage station growing aft,
butt line growing to starboard, water line growing up (all converted to metres).
:meth:`Aircraft.body_position` turns a station into body axes about the centre of gravity
(x forward, y starboard, z down).

Examples
--------
>>> import helisym
>>> ac = helisym.load_aircraft()
>>> round(ac.main_rotor.radius, 4)
8.1778
"""
from __future__ import annotations

import dataclasses
import functools
import math
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from helisym.model._params import AircraftDataError, build, deep_merge, param, to_mapping
from helisym.model.tables import data_file  # noqa: F401  (re-exported: the aircraft loader's table locator)

__all__ = [
    "Aircraft", "AircraftDataError", "MainRotor", "BladeStructure", "LumpedMass", "BladeTargets",
    "AirfoilSegment", "TailRotor", "Fuselage", "Stabilator", "Fin", "MassProperties", "Controls",
    "load_aircraft", "default_aircraft_path", "data_file",
]


def _increasing(values: tuple[float, ...], where: str) -> None:
    if any(b <= a for a, b in zip(values, values[1:])):
        raise AircraftDataError(f"{where}: got {list(values)}; expected strictly increasing values")


def _same_length(where: str, ref_name: str, n: int, **columns: tuple[float, ...]) -> None:
    for name, col in columns.items():
        if len(col) != n:
            raise AircraftDataError(f"{where}.{name}: got {len(col)} values; expected {n}, one per "
                                    f"entry of {where}.{ref_name}")


@dataclass(frozen=True, kw_only=True)
class LumpedMass:
    """A concentrated mass on the blade (balance weight, hub fitting, tip cap)."""

    r_over_R: float = param("1", doc="radial position as a fraction of the rotor radius", ge=0.0, le=1.0)
    mass: float = param("kg", plausible=(0, 1000), doc="mass", ge=0.0)
    polar_inertia: float = param("kg*m^2", plausible=(0, 1000), doc="pitch inertia about the elastic axis", ge=0.0, default=0.0)


@dataclass(frozen=True, kw_only=True)
class BladeTargets:
    """Published or estimated values the equivalent blade must reproduce (used by tests and docs)."""

    weight: float = param("N", plausible=(1, 20000.0), doc="blade weight", gt=0.0)
    first_moment: float = param("kg*m", plausible=(0.01, 100000.0), doc="first mass moment about the flap hinge", gt=0.0)
    flap_inertia: float = param("kg*m^2", plausible=(0.001, 1000000.0), doc="flap inertia about the flap hinge", gt=0.0)
    mode_labels: tuple[str, ...] = param("1", doc="labels of the target modes")
    frequencies_per_rev: tuple[float, ...] = param("1", plausible=(0.01, 20), doc="target frequencies at 100 % rotor speed [/rev]", gt=0.0)

    def _validate(self, path: str) -> None:
        _same_length(path, "mode_labels", len(self.mode_labels), frequencies_per_rev=self.frequencies_per_rev)


@dataclass(frozen=True, kw_only=True)
class BladeStructure:
    """Spanwise structural and inertial properties of one main-rotor blade.

    Tables are given at radial stations ``r_over_R`` (fractions of the rotor radius, measured from
    the rotor centre) spanning the elastic beam, from the hinge (articulated) or the clamp
    (cantilevered) to the tip, and are interpolated linearly in between.
    """

    root: str = param("1", doc="root condition", choices=("articulated", "cantilever"))
    r_over_R: tuple[float, ...] = param("1", doc="radial stations of the property tables", ge=0.0, le=1.0, min_length=2)
    mass_per_length: tuple[float, ...] = param("kg/m", plausible=(0.1, 1000), doc="mass per unit length", gt=0.0)
    ei_flap: tuple[float, ...] = param("N*m^2", plausible=(10, 1000000000.0), doc="flapwise bending stiffness", gt=0.0)
    ei_lag: tuple[float, ...] = param("N*m^2", plausible=(10, 10000000000.0), doc="chordwise (lag) bending stiffness", gt=0.0)
    gj: tuple[float, ...] = param("N*m^2", plausible=(10, 1000000000.0), doc="torsional stiffness", gt=0.0)
    polar_radius_of_gyration: tuple[float, ...] = param("m", plausible=(0.001, 2), doc="mass polar radius of gyration about the elastic axis", gt=0.0)
    cg_offset: tuple[float, ...] = param("m", plausible=(-2, 2), doc="chordwise offset of the section mass centre ahead of the elastic axis")
    lumped_masses: tuple[LumpedMass, ...] = param("1", doc="concentrated masses", default=())
    chordwise_inertia_fraction: float = param("1", doc="share of the polar mass inertia about the section mass centre due to the chordwise mass spread (propeller moment; 1 = thin section)", ge=0.0, le=1.0, default=1.0)
    flap_spring: float = param("N*m/rad", plausible=(0, 100000000.0), doc="flap hinge spring (articulated root)", ge=0.0, default=0.0)
    lag_spring: float = param("N*m/rad", plausible=(0, 100000000.0), doc="lag hinge spring (elastomeric bearing)", ge=0.0, default=0.0)
    lag_damper: float = param("N*m*s/rad", plausible=(0, 10000000.0), doc="linear-equivalent lag damper about the lag hinge", ge=0.0, default=0.0)
    pitch_link_stiffness: float = param("N*m/rad", plausible=(1, 1000000000.0), doc="torsional stiffness of the pitch link and control system at the root", gt=0.0)
    targets: BladeTargets | None = param("1", doc="mass and frequency targets", default=None)

    def _validate(self, path: str) -> None:
        _increasing(self.r_over_R, f"{path}.r_over_R")
        _same_length(path, "r_over_R", len(self.r_over_R), mass_per_length=self.mass_per_length,
                     ei_flap=self.ei_flap, ei_lag=self.ei_lag, gj=self.gj,
                     polar_radius_of_gyration=self.polar_radius_of_gyration, cg_offset=self.cg_offset)
        if self.r_over_R[-1] != 1.0:
            raise AircraftDataError(f"{path}.r_over_R: last station {self.r_over_R[-1]}; expected 1.0 (the tip)")

    def table(self, name: str, r_over_R: np.ndarray | float) -> np.ndarray:
        """Linear interpolation of a spanwise table ``name`` at ``r_over_R``."""
        return np.interp(r_over_R, self.r_over_R, getattr(self, name))


@dataclass(frozen=True, kw_only=True)
class AirfoilSegment:
    """A spanwise segment of the blade with one airfoil section."""

    r_start_over_R: float = param("1", doc="inboard end of the segment", ge=0.0, le=1.0)
    r_end_over_R: float = param("1", doc="outboard end of the segment", ge=0.0, le=1.0)
    section: str = param("1", doc="airfoil section name", choices=("SC1095", "SC1094R8"))

    def _validate(self, path: str) -> None:
        if self.r_end_over_R <= self.r_start_over_R:
            raise AircraftDataError(f"{path}.r_end_over_R: got {self.r_end_over_R}; expected > r_start_over_R = {self.r_start_over_R}")


@dataclass(frozen=True, kw_only=True)
class MainRotor:
    """Main-rotor geometry, kinematics and the blade."""

    n_blades: int = param("1", plausible=(1, 12), doc="number of blades", ge=1)
    radius: float = param("m", plausible=(0.5, 30), doc="rotor radius", gt=0.0)
    chord: float = param("m", plausible=(0.02, 3), doc="blade chord", gt=0.0)
    rotor_speed: float = param("rad/s", plausible=(1, 300), doc="nominal rotor speed", gt=0.0)
    rotation: str = param("1", doc="sense of rotation seen from above", choices=("ccw", "cw"))
    hinge_offset: float = param("m", doc="coincident flap and lag hinge offset from the centre", ge=0.0)
    root_cutout: float = param("m", doc="aerodynamic root cut-out from the centre", ge=0.0)
    tip_loss: float = param("1", plausible=(0.5, 1), doc="tip-loss factor B", gt=0.0, le=1.0)
    shaft_tilt: float = param("rad", doc="forward tilt of the shaft", ge=-0.5, le=0.5)
    precone: float = param("rad", doc="precone angle", ge=-0.2, le=0.2)
    delta3: float = param("rad", doc="pitch-flap coupling angle", ge=-1.0, le=1.0)
    swashplate_phase: float = param("rad", doc="swashplate phase angle, GenHel convention: theta = theta_0 + theta_1c cos(psi + phase) + theta_1s sin(psi + phase); negative = cyclic acts later in azimuth", ge=-math.pi, le=math.pi)
    twist_r_over_R: tuple[float, ...] = param("1", doc="radial stations of the built-in twist table", ge=0.0, le=1.0, min_length=2)
    twist: tuple[float, ...] = param("rad", plausible=(-1, 1), doc="built-in twist, nose up positive, zero at the root")
    tip_sweep: float = param("rad", doc="aft sweep of the tip", ge=0.0, lt=1.0)
    tip_sweep_start_r_over_R: float = param("1", doc="start of the swept tip", gt=0.0, le=1.0)
    airfoil_sections: tuple[AirfoilSegment, ...] = param("1", doc="spanwise airfoil segments", min_length=1)
    hub_station: tuple[float, ...] = param("m", plausible=(-100, 100), doc="hub centre (FS, BL, WL)", length=3)
    blade: BladeStructure = param("1", doc="blade structural properties")
    drag_increment: float = param("1", doc="section drag coefficient added to the airfoil tables at every angle (GenHel DCDMR)", ge=0.0, le=0.05, default=0.0)

    def _validate(self, path: str) -> None:
        if self.hinge_offset >= self.radius:
            raise AircraftDataError(f"{path}.hinge_offset: got {self.hinge_offset:.4g} m; expected less "
                                    f"than the radius {self.radius:.4g} m")
        if self.root_cutout >= self.radius:
            raise AircraftDataError(f"{path}.root_cutout: got {self.root_cutout:.4g} m; expected less "
                                    f"than the radius {self.radius:.4g} m")
        _check_tip_speed(path, self.rotor_speed, self.radius, self.n_blades, self.chord)
        if self.hinge_offset > MAX_HINGE_OFFSET * self.radius:
            raise AircraftDataError(f"{path}.hinge_offset: got {self.hinge_offset:.4g} m (e/R = "
                                    f"{self.hinge_offset / self.radius:.3g}); outside the plausible range e/R <= "
                                    f"{MAX_HINGE_OFFSET:g} (docs/aircraft.md, 'Plausible ranges')")
        _increasing(self.twist_r_over_R, f"{path}.twist_r_over_R")
        _same_length(path, "twist_r_over_R", len(self.twist_r_over_R), twist=self.twist)
        e = self.hinge_offset / self.radius
        if self.blade.r_over_R[0] > e + 1e-12:
            raise AircraftDataError(f"{path}.blade.r_over_R: first station {self.blade.r_over_R[0]:.4g} "
                                    f"lies outboard of the hinge (e/R = {e:.4g}); the tables must "
                                    f"cover the beam, expected a first station <= e/R")

    @property
    def solidity(self) -> float:
        """Rotor solidity N c / (pi R) [-]."""
        return self.n_blades * self.chord / (math.pi * self.radius)

    @property
    def tip_speed(self) -> float:
        """Omega R [m/s]."""
        return self.rotor_speed * self.radius


@dataclass(frozen=True, kw_only=True)
class TailRotor:
    """Tail-rotor data for a closed-form (Bailey-type) rotor model."""

    n_blades: int = param("1", plausible=(1, 20), doc="number of blades", ge=1)
    radius: float = param("m", plausible=(0.1, 10), doc="radius", gt=0.0)
    chord: float = param("m", plausible=(0.01, 2), doc="chord", gt=0.0)
    rotor_speed: float = param("rad/s", plausible=(1, 1000), doc="rotor speed", gt=0.0)
    cant: float = param("rad", doc="cant angle, thrust tilted up", ge=-1.0, le=1.0)
    delta3: float = param("rad", doc="pitch-flap coupling angle", ge=-1.2, le=1.2)
    twist: float = param("rad", doc="linear twist root to tip", ge=-1.0, le=1.0)
    lift_slope: float = param("1/rad", plausible=(1, 8), doc="blade section lift-curve slope", gt=0.0)
    tip_loss: float = param("1", plausible=(0.5, 1), doc="tip-loss factor", gt=0.0, le=1.0)
    drag_coefficients: tuple[float, ...] = param("1", plausible=(-10, 10), doc="profile drag Cd = d0 + d1 alpha + d2 alpha^2", length=3)
    flap_inertia: float = param("kg*m^2", plausible=(0.0001, 10000.0), doc="flap inertia of one blade", gt=0.0)
    hub_station: tuple[float, ...] = param("m", plausible=(-100, 100), doc="hub centre (FS, BL, WL)", length=3)
    blockage: float = param("1", doc="fraction of tail-rotor thrust lost to fin blockage in hover", ge=0.0, lt=1.0, default=0.0)
    blockage_fade_speed: float = param("m/s", plausible=(0.1, 100), doc="edgewise speed above which the fin blockage vanishes", gt=0.0, default=30.0 * 1852.0 / 3600.0)
    inflow_time_constant: float = param("1", plausible=(0.001, 10), doc="time constant of the tail-rotor dynamic inflow [s]", gt=0.0, default=0.05)
    rotation: str = param("1", doc="sense of rotation: top blade moving aft or forward", choices=("top_aft", "top_forward"), default="top_aft")
    pitch_bias: float = param("rad", doc="blade root pitch minus the control's tail-rotor pitch theta_t (rigging bias, GenHel BIASTR)", ge=-0.5, le=0.5, default=0.0)

    def _validate(self, path: str) -> None:
        _check_tip_speed(path, self.rotor_speed, self.radius, self.n_blades, self.chord)

    @property
    def solidity(self) -> float:
        """Solidity N c / (pi R) [-]."""
        return self.n_blades * self.chord / (math.pi * self.radius)

    @property
    def tip_speed(self) -> float:
        """Omega R [m/s]."""
        return self.rotor_speed * self.radius


@dataclass(frozen=True, kw_only=True)
class Fuselage:
    """Fuselage aerodynamic tables (force/q and moment/q) and their reference point."""

    reference_station: tuple[float, ...] = param("m", plausible=(-100, 100), doc="moment reference point (FS, BL, WL)", length=3)
    table_alpha: str = param("1", doc="CSV of D/q, L/q, M/q against angle of attack")
    table_psi: str = param("1", doc="CSV of Y/q, dL/q, roll/q, yaw/q against psi = -beta")
    table_abspsi: str = param("1", doc="CSV of dD/q, dM/q against |psi|")
    table_wake: str = param("1", doc="CSV of main-rotor wake interference factors")

    def _validate(self, path: str) -> None:
        _check_table(f"{path}.table_alpha", self.table_alpha, "csv", 4)
        _check_table(f"{path}.table_psi", self.table_psi, "csv", 5)
        _check_table(f"{path}.table_abspsi", self.table_abspsi, "csv", 3)
        _check_table(f"{path}.table_wake", self.table_wake, "wake", 0)


@dataclass(frozen=True, kw_only=True)
class Stabilator:
    """All-moving horizontal tail."""

    area: float = param("m^2", plausible=(0.01, 50), doc="planform area", gt=0.0)
    station: tuple[float, ...] = param("m", plausible=(-100, 100), doc="aerodynamic centre (FS, BL, WL)", length=3)
    incidence_min: float = param("rad", plausible=(-1.5708, 1.5708), doc="lowest incidence (trailing edge up)")
    incidence_max: float = param("rad", plausible=(-1.5708, 1.5708), doc="highest incidence (trailing edge down)")
    schedule: str = param("1", doc="incidence law", choices=("fixed", "genhel"), default="genhel")
    fixed_incidence: float = param("rad", plausible=(-1.5708, 1.5708), doc="incidence used when schedule = fixed", default=0.0)

    def _validate(self, path: str) -> None:
        if self.incidence_max <= self.incidence_min:
            raise AircraftDataError(f"{path}.incidence_max: got {self.incidence_max:.4g} rad; expected > incidence_min")


@dataclass(frozen=True, kw_only=True)
class Fin:
    """Vertical tail."""

    area: float = param("m^2", plausible=(0.01, 50), doc="planform area", gt=0.0)
    station: tuple[float, ...] = param("m", plausible=(-100, 100), doc="aerodynamic centre (FS, BL, WL)", length=3)


@dataclass(frozen=True, kw_only=True)
class Empennage:
    """Stabilator, fin and their tables."""

    stabilator: Stabilator = param("1", doc="horizontal tail")
    fin: Fin = param("1", doc="vertical tail")
    table_sections: str = param("1", doc="CSV of tail section coefficients, downwash and sidewash")
    table_qloss: str = param("1", doc="CSV of dynamic-pressure ratios at the tail")
    downwash_time_constant: float = param("1", plausible=(0.001, 10), doc="first-order lag of downwash at the tail [s]", gt=0.0, default=0.1)
    sidewash_time_constant: float = param("1", plausible=(0.001, 10), doc="first-order lag of sidewash at the tail [s]", gt=0.0, default=0.1)

    def _validate(self, path: str) -> None:
        _check_table(f"{path}.table_sections", self.table_sections, "csv", 7)
        _check_table(f"{path}.table_qloss", self.table_qloss, "qloss", 0)


@dataclass(frozen=True, kw_only=True)
class MassProperties:
    """Gross weight, centre of gravity and inertia of the whole aircraft."""

    gross_weight: float = param("N", plausible=(500, 1000000.0), doc="gross weight", gt=0.0)
    cg_station: tuple[float, ...] = param("m", plausible=(-100, 100), doc="centre of gravity (FS, BL, WL)", length=3)
    ixx: float = param("kg*m^2", plausible=(1, 10000000.0), doc="roll inertia", gt=0.0)
    iyy: float = param("kg*m^2", plausible=(1, 10000000.0), doc="pitch inertia", gt=0.0)
    izz: float = param("kg*m^2", plausible=(1, 10000000.0), doc="yaw inertia", gt=0.0)
    ixz: float = param("kg*m^2", plausible=(-10000000.0, 10000000.0), doc="roll-yaw product of inertia")

    def _validate(self, path: str) -> None:
        if self.ixx * self.izz <= self.ixz**2:
            raise AircraftDataError(f"{path}.ixz: got {self.ixz:.4g} kg m^2; the inertia matrix is not "
                                    f"positive definite (expected ixz^2 < ixx izz)")

    @property
    def mass(self) -> float:
        """Gross mass [kg] (standard gravity)."""
        return self.gross_weight / 9.80665

    @property
    def inertia(self) -> np.ndarray:
        """3x3 inertia matrix in body axes [kg m^2]."""
        return np.array([[self.ixx, 0.0, -self.ixz], [0.0, self.iyy, 0.0], [-self.ixz, 0.0, self.izz]])


@dataclass(frozen=True, kw_only=True)
class Controls:
    """Control travel at the blades and pilot stick gearing.

    Blade-pitch limits are given for ``[theta_0, theta_1s, theta_1c, theta_t]`` in that order.
    """

    pitch_min: tuple[float, ...] = param("rad", plausible=(-1, 1), doc="lower limits of [theta_0, theta_1s, theta_1c, theta_t]", length=4)
    pitch_max: tuple[float, ...] = param("rad", plausible=(-1, 1), doc="upper limits of [theta_0, theta_1s, theta_1c, theta_t]", length=4)
    stick_travel: tuple[float, ...] = param("m", plausible=(0.001, 1), doc="full travel of [collective, longitudinal, lateral, pedal]", length=4)
    gearing: tuple[float, ...] = param("rad/m", plausible=(-100, 100), doc="blade pitch per stick travel for [collective, longitudinal, lateral, pedal]", length=4)
    coupling_collective_to_longitudinal: float = param("rad/m", plausible=(-100, 100), doc="longitudinal cyclic per collective stick", default=0.0)
    coupling_pedal_to_longitudinal: float = param("rad/m", plausible=(-100, 100), doc="longitudinal cyclic per pedal", default=0.0)
    coupling_collective_to_lateral: float = param("rad/m", plausible=(-100, 100), doc="lateral cyclic theta_1c per collective stick", default=0.0)
    coupling_collective_to_tail: float = param("rad/m", plausible=(-100, 100), doc="tail-rotor pitch per collective stick", default=0.0)

    def _validate(self, path: str) -> None:
        for i, (lo, hi) in enumerate(zip(self.pitch_min, self.pitch_max)):
            if hi <= lo:
                raise AircraftDataError(f"{path}.pitch_max[{i}]: got {hi:.4g} rad; expected > pitch_min[{i}] = {lo:.4g} rad")
        for i, g in enumerate(self.gearing):
            if abs(g) < MIN_GEARING:
                raise AircraftDataError(f"{path}.gearing[{i}]: got {g:.4g} rad/m; expected |gearing| >= "
                                        f"{MIN_GEARING:g} rad/m (a stick that moves no blade has no position)")


@dataclass(frozen=True, kw_only=True)
class Aircraft:
    """A complete helicopter description in SI units."""

    name: str = param("1", doc="aircraft name")
    main_rotor: MainRotor = param("1", doc="main rotor")
    tail_rotor: TailRotor = param("1", doc="tail rotor")
    fuselage: Fuselage = param("1", doc="fuselage aerodynamics")
    empennage: Empennage = param("1", doc="horizontal and vertical tail")
    mass: MassProperties = param("1", doc="mass properties")
    controls: Controls = param("1", doc="control travel and gearing")
    source: Path | None = dataclasses.field(default=None, compare=False, metadata={"unit": "1"})

    def body_position(self, station: tuple[float, float, float] | np.ndarray) -> np.ndarray:
        """Position of an airframe station in body axes about the CG [m] (x fwd, y stbd, z down)."""
        fs, bl, wl = np.asarray(station, dtype=float)
        fs0, bl0, wl0 = self.mass.cg_station
        return np.array([-(fs - fs0), bl - bl0, -(wl - wl0)])

    def to_dict(self) -> dict[str, Any]:
        """SI mapping of every parameter (JSON-serializable)."""
        out = to_mapping(self)
        out.pop("source", None)
        return out

    def replace(self, **changes: Any) -> "Aircraft":
        """A copy with top-level fields replaced (use ``dataclasses.replace`` for nested ones)."""
        return dataclasses.replace(self, **changes)

    def at_rotor_speed(self, rotor_speed: float) -> "Aircraft":
        """A copy whose main rotor turns at ``rotor_speed`` [rad/s] and whose tail rotor, geared to
        it, at the same fraction of its own nominal speed (the same aircraft, re-governed)."""
        k = float(rotor_speed) / self.main_rotor.rotor_speed
        return self.replace(main_rotor=dataclasses.replace(self.main_rotor, rotor_speed=float(rotor_speed)),
                            tail_rotor=dataclasses.replace(self.tail_rotor, rotor_speed=self.tail_rotor.rotor_speed * k))


def default_aircraft_path() -> Path:
    """Path of the embedded UH-60A-class data file."""
    return Path(str(resources.files("helisym.model") / "data" / "uh60a.toml"))


#: Largest hinge offset as a fraction of the radius (articulated rotors: 0.02-0.05; the stiffest
#: hingeless rotors have an equivalent offset of 0.15-0.2).
MAX_HINGE_OFFSET = 0.25
#: Largest rotor tip speed Omega R [m/s] (Mach 0.88 at sea level): helicopter rotors run at
#: 190-230 m/s; a supersonic hover tip is no helicopter the model describes.
MAX_TIP_SPEED = 300.0


#: Largest rotor solidity N c / (pi R): main rotors 0.06-0.13, tail rotors and fans up to about 0.3.
MAX_SOLIDITY = 0.5


def _check_tip_speed(path: str, omega: float, radius: float, n_blades: int, chord: float) -> None:
    sigma = n_blades * chord / (math.pi * radius)
    if sigma > MAX_SOLIDITY:
        raise AircraftDataError(f"{path}.chord: got {chord:.4g} m with {n_blades} blades of radius {radius:.4g} m, a "
                                f"solidity of {sigma:.3g}; outside the plausible range N c / (pi R) <= {MAX_SOLIDITY:g} "
                                "(docs/aircraft.md, 'Plausible ranges')")
    if omega * radius > MAX_TIP_SPEED:
        raise AircraftDataError(f"{path}.rotor_speed: got {omega:.6g} rad/s with radius {radius:.4g} m, a tip speed of "
                                f"{omega * radius:.4g} m/s; outside the plausible range Omega R <= {MAX_TIP_SPEED:g} m/s "
                                "(docs/aircraft.md, 'Plausible ranges')")


#: Smallest |stick gearing| [rad/m] (0.01 rad/m = 0.015 deg/in; the UH-60A's are 1.6-5.5 deg/in).
MIN_GEARING = 0.01
#: Largest table file read [bytes] (the shipped tables are below 4 kB).
MAX_TABLE_BYTES = 10_000_000


def _check_table(where: str, name: str, kind: str, min_columns: int) -> None:
    """Read table ``name`` of field ``where`` as the model will, and check it (at load, not at build).

    ``kind`` is ``'csv'`` (a source line, a header, rows of at least ``min_columns``
    numbers, strictly increasing first column), ``'wake'`` or ``'qloss'`` (their own layouts).

    Raises
    ------
    AircraftDataError
        Naming the field, the file and what is wrong with it.
    """
    try:
        p = data_file(name)
    except AircraftDataError as exc:
        raise AircraftDataError(f"{where}: {exc}") from None
    try:
        st = p.stat()
    except OSError as exc:
        raise AircraftDataError(f"{where}: table {name!r} cannot be read: {exc.strerror or exc}") from None
    if not p.is_file():
        raise AircraftDataError(f"{where}: table {name!r} is not a regular file; expected a CSV table")
    if st.st_size > MAX_TABLE_BYTES:
        raise AircraftDataError(f"{where}: table {name!r} has {st.st_size} bytes; expected a CSV table of at most "
                                f"{MAX_TABLE_BYTES} bytes")
    problem = _table_problem(str(p), st.st_mtime_ns, st.st_size, kind, min_columns)
    if problem:
        label = "" if kind == "csv" else f"{kind} "
        raise AircraftDataError(f"{where}: table {name!r} is not a valid {label}table: {problem}")


@functools.lru_cache(maxsize=64)
def _table_problem(path: str, mtime_ns: int, size: int, kind: str, min_columns: int) -> str:
    """What is wrong with a table file ('' if nothing); cached per file version."""
    from helisym.model import empennage, fuselage

    try:
        if kind == "wake":
            wt = fuselage.read_wake_tables(path)
            need = {"FKXWFT", "FKZWFT", "FKXH1T", "FKZH1T"}
            if not need <= set(wt.values):
                return f"factors {sorted(need - set(wt.values))} missing"
            arrays = [wt.chi, wt.a1f, *wt.values.values()]
            if any(v.shape != (wt.chi.size, wt.a1f.size) for v in wt.values.values()):
                return "every factor needs one value per (chi, a1f) pair"
            grids = [wt.chi, wt.a1f]
        elif kind == "qloss":
            a, ea, q, eq = empennage._read_qloss(path)
            arrays, grids = [a, ea, q, eq], [a, q]
        else:
            _, data = fuselage.read_csv_table(path)
            if data.ndim != 2 or data.shape[0] < 2 or data.shape[1] < min_columns:
                return (f"{data.shape[0] if data.ndim == 2 else 0} rows of {data.shape[1] if data.ndim == 2 else 0} "
                        f"numbers; expected at least 2 rows of {min_columns}")
            arrays, grids = [data], [data[:, 0]]
    except (OSError, ValueError, IndexError, KeyError, StopIteration, UnicodeDecodeError) as exc:
        # what malformed text makes the readers raise: a word where a number is, a missing line or
        # column, an unreadable file
        return f"unreadable ({type(exc).__name__}: {' '.join(str(exc).split())[:120]})"
    if any(a.size == 0 for a in arrays):
        return "empty"
    if not all(np.isfinite(a).all() for a in arrays):
        return "non-finite values"
    if any(g.size < 2 or np.any(np.diff(g) <= 0) for g in grids):
        return "its grid (first column) is not strictly increasing with at least 2 values"
    return ""


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise AircraftDataError(f"aircraft file {str(path)!r} not found") from None
    except IsADirectoryError:
        raise AircraftDataError(f"aircraft file {str(path)!r} is a folder; expected a TOML file") from None
    except OSError as exc:           # permission denied, an unreadable device, ...
        raise AircraftDataError(f"aircraft file {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise AircraftDataError(f"aircraft file {str(path)!r}: not UTF-8 text (byte {exc.start}); "
                                "expected a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise AircraftDataError(f"aircraft file {str(path)!r}: invalid TOML ({exc})") from None


def load_aircraft(path: str | Path | None = None, *, overrides: Mapping[str, Any] | None = None) -> Aircraft:
    """Load the embedded UH-60A-class aircraft, optionally overridden by a user TOML file.

    Parameters
    ----------
    path : str or Path, optional
        A TOML file giving any subset of the default's keys; tables are merged key by key over the
        default (deep merge), so one changed number is one line. Set ``base = "none"`` at the top of
        the file to give a complete aircraft without the default underneath.
    overrides : mapping, optional
        Further overrides applied after the file, with the same nesting (useful in scripts).

    Returns
    -------
    Aircraft
        Frozen dataclasses in SI units.

    Raises
    ------
    AircraftDataError
        If a key is unknown, a value missing, mistyped or non-physical; the message names the
        dotted field path, the value and what was expected.
    """
    data = _read_toml(default_aircraft_path())
    source = None
    if path is not None:
        source = Path(path)
        user = _read_toml(source)
        base = user.pop("base", "uh60a")
        if base == "none":
            data = user
        elif base == "uh60a":
            data = deep_merge(data, user)
        else:
            raise AircraftDataError(f"base: got {base!r}; expected 'uh60a' or 'none'")
    if overrides:
        data = deep_merge(data, overrides)
    try:
        ac = build(Aircraft, data)
    except AircraftDataError as exc:
        where = f"{source}: " if source is not None else ""
        raise AircraftDataError(f"{where}{exc}") from None
    return dataclasses.replace(ac, source=source)
