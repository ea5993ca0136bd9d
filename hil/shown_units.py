"""How a value in an SI unit is shown to a person: shaft speeds in rpm and angles in degrees
(the bench's dashboard, its figures and ``hil probe``); any other unit as it is."""

from __future__ import annotations

import math

RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
"""Shaft speed [rad/s] -> [rpm]."""

RAD_TO_DEG = math.degrees(1.0)
"""Angle [rad] -> [deg]."""

SHOWN = {"rad/s": (RAD_S_TO_RPM, "rpm"), "rad": (RAD_TO_DEG, "deg")}
"""The units shown otherwise: SI unit -> (factor, unit shown)."""


def shown(unit: str) -> tuple[float, str]:
    """(factor, unit shown) of a value in ``unit``: rad/s as rpm, rad as deg, any other unit
    as it is (factor 1)."""
    return SHOWN.get(unit, (1.0, unit))
