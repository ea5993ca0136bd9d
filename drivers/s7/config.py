"""Small validators for the S7 device's YAML options, shared by the driver and the emulator.

Each raises :class:`ConfigError` on the dotted key it was given, so a mistake in
``devices.propeller.limits.max_speed_rad_s`` names exactly that key. No I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from drivers.errors import ConfigError


def mapping(value: Any, key: str) -> Mapping[str, Any]:
    """``value`` as a mapping (None is an empty one)."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(key, "a mapping", value)
    return value


def only_keys(options: Mapping[str, Any], allowed: tuple[str, ...], key: str) -> None:
    """Refuse any key of ``options`` not in ``allowed``, naming ``key.<bad>``."""
    for name in options:
        if name not in allowed:
            raise ConfigError(f"{key}.{name}", f"one of the known keys ({', '.join(allowed)})",
                              name)


def number(options: Mapping[str, Any], name: str, key: str, default: float, *,
           low: float = -math.inf, high: float = math.inf, low_open: bool = False) -> float:
    """A finite number in ``[low, high]`` (``(low, high]`` with ``low_open``)."""
    value = options.get(name, default)
    where = f"{key}.{name}"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(where, "a number", value)
    value = float(value)
    too_low = value <= low if low_open else value < low
    if not math.isfinite(value) or too_low or value > high:
        bracket = "(" if low_open else "["
        raise ConfigError(where, f"a number in {bracket}{low:g}, {high:g}]", value)
    return value


def integer(options: Mapping[str, Any], name: str, key: str, default: int, *,
            low: int, high: int) -> int:
    """An integer in ``[low, high]``."""
    value = options.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{key}.{name}", f"an integer in [{low}, {high}]", value)
    return value


def flag(options: Mapping[str, Any], name: str, key: str, default: bool) -> bool:
    """A YAML boolean."""
    value = options.get(name, default)
    if not isinstance(value, bool):
        raise ConfigError(f"{key}.{name}", "true or false", value)
    return value
