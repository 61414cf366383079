"""Helpers shared by the ``helisym`` subcommands: the one-line user error and the argument checks.

:mod:`helisym.cli` and the subcommand modules (:mod:`helisym.cli_margins`,
:mod:`helisym.cli_frequency_match`) import these; this module imports none of them.
"""
from __future__ import annotations

import math

__all__ = ["UserError", "COUNT_LIMITS", "check_counts", "check_number", "model_for_condition"]


class UserError(Exception):
    """An error caused by the user's input, reported in one line."""


#: Accepted ranges of the CLI's counts: (smallest, largest). Beyond them a build or a solve takes
#: hours or memory the machine does not have (blade modes: 5 give the seed study's accuracy).
COUNT_LIMITS = {"harmonics": (0, 20), "n_modes": (1, 30), "n_aero_stations": (1, 1000),
                "n_unsteady_stations": (1, 200), "n_elements": (1, 200), "workers": (0, 256)}


def check_counts(args) -> None:
    """Refuse a count of ``args`` (``--harmonics``, ``--n-modes``, ...) outside :data:`COUNT_LIMITS`.

    Raises
    ------
    UserError
        Naming the option, the value and the accepted range.
    """
    for name, (lo, hi) in COUNT_LIMITS.items():
        v = getattr(args, name, None)
        if v is not None and not lo <= v <= hi:
            opt = "--" + name.replace("_", "-")
            raise UserError(f"{opt}: got {v}; expected {lo} <= {name.replace('_', ' ')} <= {hi}")


def check_number(option: str, value, lo: float, hi: float, unit: str) -> float:
    """``value`` as a finite float in ``lo..hi``, or a :class:`UserError` naming ``option``."""
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise UserError(f"{option}: got {value}; expected a finite value in {lo:g}..{hi:g} {unit}")
    return v


def _aircraft(path):
    from helisym.model.aircraft import load_aircraft

    return load_aircraft(path)


def model_for_condition(args, cond):
    """The model a CLI command trims at ``cond``: the aircraft of ``--aircraft`` with the condition's
    weight built in (a trim would otherwise rebuild the model), the fidelity options and the
    condition's altitude."""
    import dataclasses

    from helisym.model.assembly import build_model

    ac = _aircraft(args.aircraft)
    if cond.weight is not None:
        ac = ac.replace(mass=dataclasses.replace(ac.mass, gross_weight=cond.weight))
    if cond.rotor_speed is not None:
        cond.check_rotor_speed(ac.main_rotor.rotor_speed)
        ac = ac.at_rotor_speed(cond.rotor_speed)
    opts = {"aero": args.aero, "n_modes": args.n_modes, "n_aero_stations": args.n_aero_stations,
            "n_unsteady_stations": args.n_unsteady_stations}
    if cond.altitude is not None:
        opts["altitude"] = cond.altitude
    return build_model(ac, **opts)
