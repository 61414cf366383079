"""Flight condition of a trim: airspeed, altitude, weight, CG, turn rate, flight-path angle, rotor speed.

All values are SI (``docs/conventions.md``); :meth:`FlightCondition.from_knots` takes the units
pilots use. The condition is validated on construction: a non-finite value, an airspeed outside
0..:data:`MAX_AIRSPEED`, an altitude outside the ISA range of :func:`helisym.model.atmosphere.isa`,
a weight outside 0..:data:`MAX_WEIGHT`, a CG station beyond :data:`MAX_STATION`, a rotor speed
outside :data:`ROTOR_SPEED_RANGE` of the nominal one (checked by the trim), a turn rate
beyond :data:`MAX_TURN_RATE`, a flight-path angle of 90 deg or more, or a nonzero flight-path
angle at zero airspeed (a climb angle needs airspeed: ``V sin gamma`` is the climb rate) raise
``ValueError`` naming the field, the value and the expected range (``docs/reliability.md``).

The lateral trim choice (seed paper, "Trim": "at 50 kn and above, the trim problem is formulated so
that the aircraft is trimmed for zero roll angle, whereas the aircraft is trimmed for zero sideslip
at lower airspeeds") is the ``lateral`` field: ``'auto'`` applies the paper's rule in straight
flight and turn coordination in a turn at 50 kn and above; ``'zero_sideslip'``, ``'zero_roll'``
and ``'coordinated'`` override it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["FlightCondition", "KNOT", "FOOT", "POUND_FORCE", "LATERAL_MODES", "LATERAL_SWITCH_SPEED",
           "MAX_AIRSPEED", "MAX_WEIGHT", "MAX_STATION", "MAX_TURN_RATE", "ROTOR_SPEED_RANGE"]

KNOT = 1852.0 / 3600.0  #: one knot [m/s]
FOOT = 0.3048  #: one foot [m]
POUND_FORCE = 4.4482216152605  #: one pound-force [N]
LATERAL_MODES = ("auto", "zero_sideslip", "zero_roll", "coordinated")
LATERAL_SWITCH_SPEED = 50.0 * KNOT  #: the seed paper's switch from zero sideslip to zero roll [m/s]
_ISA_RANGE = (-2000.0, 20000.0)
#: Largest airspeed accepted [m/s] (300 kn): above the rotorcraft speed record (Eurocopter X3,
#: 255 kn, 2013); beyond it a conventional rotor's advancing tip is supersonic.
MAX_AIRSPEED = 300.0 * KNOT
#: Largest gross weight accepted [N] (1,000 kN, about 100 t: the heaviest helicopter flying, the
#: Mi-26, has a maximum take-off weight of 56 t).
MAX_WEIGHT = 1.0e6
#: Largest |coordinate| of a CG station accepted [m]: the longest helicopters are 40 m long, so a
#: datum 100 m away from the airframe is a unit error.
MAX_STATION = 100.0
#: Largest |turn rate| accepted [rad/s] (2 rad/s = 115 deg/s: agile pedal turns in hover reach
#: about 90 deg/s; a standard-rate turn is 3 deg/s).
MAX_TURN_RATE = 2.0
#: Rotor speeds accepted, as fractions of the aircraft's nominal one: 50 to 130 %. Turboshaft
#: helicopters govern within a few per cent (the UH-60A 95-101 %, some variable-speed rotors down to
#: about 80 %); far outside, the blade modes of the build and the airfoil tables no longer hold.
ROTOR_SPEED_RANGE = (0.5, 1.3)


def _finite(name: str, value, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"FlightCondition.{name}: expected a number [{unit}], got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"FlightCondition.{name}: expected a finite value [{unit}], got {v}")
    return v


@dataclass(frozen=True)
class FlightCondition:
    """A steady flight condition to trim for.

    Parameters
    ----------
    airspeed : float
        True airspeed ``V`` [m/s], 0..:data:`MAX_AIRSPEED` (no wind: airspeed equals the inertial speed).
    altitude : float, optional
        ISA geopotential altitude [m] in -2,000..20,000 m. ``None``: the model's configuration
        altitude (``model.config.altitude``).
    weight : float, optional
        Gross weight [N] overriding the aircraft's (the model is rebuilt with it), 0..:data:`MAX_WEIGHT`.
    cg_station : tuple of 3 float, optional
        Centre of gravity ``(FS, BL, WL)`` [m] overriding the aircraft's (model rebuilt).
    turn_rate : float
        Turn rate ``psi_F_dot`` [rad/s], positive to the right (nose-right yaw), ``|rate| <=``
        :data:`MAX_TURN_RATE`.
    flight_path_angle : float
        Flight-path angle ``gamma`` [rad], positive climbing, ``|gamma| < pi/2``; zero when the
        airspeed is zero.
    lateral : {'auto', 'zero_sideslip', 'zero_roll', 'coordinated'}
        Equation closing the lateral trim (see the module docstring and :attr:`lateral_mode`).
    rotor_speed : float, optional
        Main-rotor speed ``Omega`` [rad/s] overriding the aircraft's nominal one, > 0 (the trim
        checks it against :data:`ROTOR_SPEED_RANGE` of the nominal speed); the tail rotor, geared
        to it, turns at the same fraction of its nominal speed. A model built with the rotor speed
        as a parameter (``build_model(design=("rotor_speed",))``) takes it without a rebuild, in the
        blade modes of its build; any other is rebuilt at that speed (modes recomputed).
    """

    airspeed: float = 0.0
    altitude: float | None = None
    weight: float | None = None
    cg_station: tuple[float, float, float] | None = None
    turn_rate: float = 0.0
    flight_path_angle: float = 0.0
    lateral: str = "auto"
    rotor_speed: float | None = None

    def __post_init__(self):
        v = _finite("airspeed", self.airspeed, "m/s")
        if v < 0.0:
            raise ValueError(f"FlightCondition.airspeed: got {v:.4g} m/s; expected >= 0 "
                             "(the direction of flight is set by the flow angles, not the sign)")
        if v > MAX_AIRSPEED:
            raise ValueError(f"FlightCondition.airspeed: got {v:.4g} m/s ({v / KNOT:.4g} kn); expected at most "
                             f"{MAX_AIRSPEED:.4g} m/s ({MAX_AIRSPEED / KNOT:.0f} kn, above any rotorcraft's speed)")
        object.__setattr__(self, "airspeed", v)
        if self.altitude is not None:
            h = _finite("altitude", self.altitude, "m")
            if not _ISA_RANGE[0] <= h <= _ISA_RANGE[1]:
                raise ValueError(f"FlightCondition.altitude: got {h:.6g} m; expected within the ISA range "
                                 f"{_ISA_RANGE[0]:.0f}..{_ISA_RANGE[1]:.0f} m")
            object.__setattr__(self, "altitude", h)
        if self.weight is not None:
            w = _finite("weight", self.weight, "N")
            if not 0.0 < w <= MAX_WEIGHT:
                raise ValueError(f"FlightCondition.weight: got {w:.6g} N; expected 0 < weight <= {MAX_WEIGHT:.6g} N "
                                 "(about 100 t)")
            object.__setattr__(self, "weight", w)
        if self.cg_station is not None:
            try:
                cg = tuple(_finite("cg_station", c, "m") for c in self.cg_station)
            except TypeError:
                raise ValueError(f"FlightCondition.cg_station: expected (FS, BL, WL) [m], got "
                                 f"{self.cg_station!r}") from None
            if len(cg) != 3:
                raise ValueError(f"FlightCondition.cg_station: expected 3 values (FS, BL, WL) [m], got {len(cg)}")
            far = [c for c in cg if abs(c) > MAX_STATION]
            if far:
                raise ValueError(f"FlightCondition.cg_station: got {far[0]:.6g} m; expected |FS|, |BL|, |WL| <= "
                                 f"{MAX_STATION:g} m (stations are in metres)")
            object.__setattr__(self, "cg_station", cg)
        r = _finite("turn_rate", self.turn_rate, "rad/s")
        if abs(r) > MAX_TURN_RATE:
            raise ValueError(f"FlightCondition.turn_rate: got {r:.4g} rad/s ({math.degrees(r):.4g} deg/s); expected "
                             f"|turn rate| <= {MAX_TURN_RATE:g} rad/s ({math.degrees(MAX_TURN_RATE):.0f} deg/s)")
        object.__setattr__(self, "turn_rate", r)
        g = _finite("flight_path_angle", self.flight_path_angle, "rad")
        if abs(g) >= 0.5 * math.pi:
            raise ValueError(f"FlightCondition.flight_path_angle: got {g:.4g} rad; expected |gamma| < pi/2")
        if g != 0.0 and v == 0.0:
            raise ValueError(f"FlightCondition.flight_path_angle: got {g:.4g} rad ({math.degrees(g):.4g} deg) at "
                             "zero airspeed; a climb angle needs airspeed (the climb rate is V sin gamma): give "
                             "airspeed > 0 or flight_path_angle = 0")
        object.__setattr__(self, "flight_path_angle", g)
        if self.lateral not in LATERAL_MODES:
            raise ValueError(f"FlightCondition.lateral: got {self.lateral!r}; expected one of {LATERAL_MODES}")
        if self.rotor_speed is not None:
            w = _finite("rotor_speed", self.rotor_speed, "rad/s")
            if w <= 0.0:
                raise ValueError(f"FlightCondition.rotor_speed: got {w:.6g} rad/s; expected > 0")
            object.__setattr__(self, "rotor_speed", w)

    def check_rotor_speed(self, nominal: float) -> None:
        """Raise ``ValueError`` if :attr:`rotor_speed` lies outside :data:`ROTOR_SPEED_RANGE` of the
        ``nominal`` speed [rad/s]."""
        if self.rotor_speed is None:
            return
        lo, hi = ROTOR_SPEED_RANGE
        frac = self.rotor_speed / nominal
        if not lo <= frac <= hi:
            raise ValueError(f"FlightCondition.rotor_speed: got {self.rotor_speed:.6g} rad/s, {100 * frac:.1f} % of "
                             f"the nominal {nominal:.6g} rad/s; expected {100 * lo:.0f}..{100 * hi:.0f} %")

    @classmethod
    def from_knots(cls, speed_kn: float, *, altitude_ft: float | None = None, weight_lb: float | None = None,
                   climb_deg: float = 0.0, turn_rate_deg_s: float = 0.0, **kwargs) -> "FlightCondition":
        """A condition from the units of flight manuals.

        Parameters
        ----------
        speed_kn : float
            True airspeed [kn].
        altitude_ft : float, optional
            ISA altitude [ft] (``None``: the model's).
        weight_lb : float, optional
            Gross weight [lb] (``None``: the aircraft's).
        climb_deg : float
            Flight-path angle [deg].
        turn_rate_deg_s : float
            Turn rate [deg/s].
        **kwargs
            Other fields in SI (``cg_station``, ``lateral``).
        """
        v = _finite("airspeed", speed_kn, "kn")
        return cls(airspeed=v * KNOT,
                   altitude=None if altitude_ft is None else _finite("altitude", altitude_ft, "ft") * FOOT,
                   weight=None if weight_lb is None else _finite("weight", weight_lb, "lb") * POUND_FORCE,
                   flight_path_angle=math.radians(_finite("flight_path_angle", climb_deg, "deg")),
                   turn_rate=math.radians(_finite("turn_rate", turn_rate_deg_s, "deg/s")), **kwargs)

    @property
    def airspeed_kn(self) -> float:
        """Airspeed [kn]."""
        return self.airspeed / KNOT

    @property
    def lateral_mode(self) -> str:
        """The lateral equation actually used.

        ``'auto'`` resolves to ``'zero_sideslip'`` below 50 kn (seed paper), ``'zero_roll'`` at 50 kn
        and above in straight flight (seed paper), and ``'coordinated'`` at 50 kn and above in a turn
        (zero lateral specific force, which reduces to zero roll in straight flight).
        """
        if self.lateral != "auto":
            return self.lateral
        if self.airspeed < LATERAL_SWITCH_SPEED:
            return "zero_sideslip"
        return "zero_roll" if self.turn_rate == 0.0 else "coordinated"
