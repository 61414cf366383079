"""Maneuvers with the helicopter model (issue #17): the azimuth-averaged maneuver model, its steady
flights and its accuracy against the full periodic model (:mod:`helisym.maneuver.model`).

The optimal-control transcription (minimum-time mission-task elements, inverse simulation) builds
on it: docs/maneuver.md says what is there and what is next.
"""
from __future__ import annotations

from helisym.maneuver.model import (DEFAULT_AZIMUTHS_PER_BLADE, POSITION_BLOCK, ManeuverEquilibrium,
                                    ManeuverModel, averaged_model, equilibrium, linear_model, response)

__all__ = ["ManeuverModel", "ManeuverEquilibrium", "averaged_model", "equilibrium", "linear_model", "response", "POSITION_BLOCK",
           "DEFAULT_AZIMUTHS_PER_BLADE"]
