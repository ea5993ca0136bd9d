"""The emulated V90's options (drive parameters, the propeller load), shared by every emulator
that hosts the drive model (the soft-PLC over S7, the V90 PTI and the S7 MB_SERVER over
Modbus), so the same ``emulator:`` keys mean the same drive. No I/O."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from drivers.errors import ConfigError
from drivers.s7.config import flag, mapping, number, only_keys
from drivers.s7.v90 import RPM, LoadTorque, V90Params
from plant.propeller import PropellerParams, load_torque_nm

DRIVE_OPTIONS = ("speed_time_constant_s", "ramp_up_s", "ramp_down_s", "ramp_off3_s",
                 "max_speed_rad_s", "reference_speed_rad_s", "max_torque_nm", "inertia_kg_m2",
                 "load_torque", "propeller")
"""The ``emulator:`` keys of the drive model."""


def v90_params(opts: Mapping[str, Any], key: str) -> V90Params:
    """The drive parameters from the ``emulator:`` mapping at ``key``."""
    max_speed = number(opts, "max_speed_rad_s", key, 3000 * RPM, low=0, high=1e4,
                       low_open=True)
    return V90Params(
        max_speed_rad_s=max_speed,
        reference_speed_rad_s=number(opts, "reference_speed_rad_s", key, max_speed, low=0,
                                     high=1e4, low_open=True),
        ramp_up_s=number(opts, "ramp_up_s", key, 1.0, low=0, high=3600),
        ramp_down_s=number(opts, "ramp_down_s", key, 1.0, low=0, high=3600),
        ramp_off3_s=number(opts, "ramp_off3_s", key, 0.2, low=0, high=3600),
        speed_time_constant_s=number(opts, "speed_time_constant_s", key, 0.05, low=0,
                                     high=10),
        inertia_kg_m2=number(opts, "inertia_kg_m2", key, 0.01, low=0, high=100,
                             low_open=True),
        max_torque_nm=number(opts, "max_torque_nm", key, 40.0, low=0, high=1e4,
                             low_open=True),
    )


def load_propeller(opts: Mapping[str, Any], key: str) -> PropellerParams | None:
    """The propeller loading the shaft (``load_torque: true``), else None; the ``propeller``
    mapping is checked either way."""
    if flag(opts, "load_torque", key, False):
        return _propeller(opts.get("propeller"), f"{key}.propeller")
    if "propeller" in opts:
        _propeller(opts["propeller"], f"{key}.propeller")
    return None


def load_of(propeller: PropellerParams | None) -> LoadTorque | None:
    """The load torque [N m] at shaft speed [rad/s] of ``propeller`` (None: no load)."""
    if propeller is None:
        return None
    return lambda n: load_torque_nm(n, propeller)


def _propeller(raw: Any, key: str) -> PropellerParams:
    opts = mapping(raw, key)
    names = tuple(f.name for f in fields(PropellerParams))
    only_keys(opts, names, key)
    values = {n: number(opts, n, key, getattr(PropellerParams, n)) for n in opts}
    try:
        return PropellerParams(**values)
    except ValueError as err:
        raise ConfigError(key, str(err)) from err
