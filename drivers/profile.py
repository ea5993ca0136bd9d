"""Emulator profiles: the values ``hil identify`` found for a device, which an emulator takes.

A profile is a YAML file (written by :mod:`hil.identify.profile`)::

    format: hil-profile/1
    model: sm150                 # the device model it was identified on (the driver's model)
    kind: servo                  # the model kind that was fitted
    emulator: {slew_rate_rad_s: 2.8, dead_time_s: 0.015, ...}   # the emulator keys it sets
    parameters: {...}            # each fitted value with its uncertainty and unit (for people)
    fit: {...}

A device takes one with ``devices.NAME.emulator.profile: FILE`` (or ``emu://MODEL?profile=FILE``):
:func:`with_profile` lays the profile's ``emulator`` values under the keys the config gives
itself (those win), before the emulator's options are checked. A profile for another device
model is a :class:`~drivers.errors.ConfigError` naming the key. No I/O but reading the file.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from drivers.errors import ConfigError

FORMAT = "hil-profile/1"
"""The ``format`` a profile file declares."""


def read_profile(path: str | Path, key: str) -> dict[str, Any]:
    """The profile at ``path`` as a mapping (checked: its format, a ``model`` and an
    ``emulator`` mapping); ConfigError on ``key`` (the device's ``profile`` key) otherwise."""
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise ConfigError(key, f"a readable profile file ({err.strerror or err})",
                          str(path)) from None
    except yaml.YAMLError:
        raise ConfigError(key, "a profile file in YAML (hil identify writes one)",
                          str(path)) from None
    if (not isinstance(data, Mapping) or data.get("format") != FORMAT
            or not isinstance(data.get("model"), str)
            or not isinstance(data.get("emulator"), Mapping)):
        raise ConfigError(key, f"a profile file of format {FORMAT} with 'model' and "
                          "'emulator' (hil identify writes one)", str(path))
    return dict(data)


def with_profile(raw: object, model: str, key: str, fields: set[str] | None = None
                 ) -> object:
    """The ``emulator:`` mapping ``raw`` with the values of the profile it names (its
    ``profile`` key, a file) under its own; ``raw`` unchanged without one. ``model``: the
    device's model (its driver's), which the profile must name; ``fields``: the keys the
    emulator accepts (None: any). ``key``: ``devices.NAME.emulator``."""
    if not isinstance(raw, Mapping) or raw.get("profile") is None:
        return raw
    where = f"{key}.profile"
    path = raw["profile"]
    if not isinstance(path, str):
        raise ConfigError(where, "the path of a profile file (hil identify writes one)", path)
    profile = read_profile(path, where)
    if profile["model"] != model:
        raise ConfigError(where, f"a profile for this device's model {model} (this one was "
                          f"identified on a {profile['model']})", path)
    values = dict(profile["emulator"])
    unknown = sorted(set(values) - fields) if fields is not None else []
    if unknown:
        raise ConfigError(where, f"a profile whose emulator keys this emulator has (it has "
                          f"no {', '.join(unknown)})", path)
    return {**values, **raw}


def anchor_profiles(devices: object, base_dir: Path) -> object:
    """The ``devices:`` section as written in a config file in ``base_dir``, with each relative
    ``emulator.profile`` path made absolute from that directory (a path written in a file is
    relative to the file's folder); anything else as it is."""
    if not isinstance(devices, Mapping):
        return devices
    out: dict[Any, Any] = {}
    for name, entry in devices.items():
        emulator = entry.get("emulator") if isinstance(entry, Mapping) else None
        if isinstance(emulator, Mapping):
            path = emulator.get("profile")
            if isinstance(path, str) and not Path(path).is_absolute():
                entry = {**entry, "emulator": {**emulator, "profile": str(base_dir / path)}}
        out[name] = entry
    return out
