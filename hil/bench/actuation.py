"""The bench's two maps between generalised inputs and actuator signals, built from a
resolved config:

- the plant's actuator physics (:class:`plant.actuators.ActuatorSpec`, the ``actuators:``
  section, its defaults without one): reported propeller speed and rudder angle, at surge
  speed u -> the thrust and yaw moment that act on the vehicle;
- the controller's allocation (:class:`controller.allocation.Allocation`), that physics'
  inverse: thrust tau_u [N] and yaw moment tau_r [N m] -> propeller speed and rudder angle
  setpoints, saturated to the devices' limits (``devices.propeller.limits.max_speed_rad_s``,
  ``devices.rudder.limits.angle_rad``; without them the drive's rated speed and the rudder's
  own travel).

Both get plain numbers from here, so the plant applies exactly the physics the allocation
inverts.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from controller.allocation import V90_RATED_SPEED_RAD_S, Allocation
from hil.bench.layout import PROPELLER, RUDDER
from plant.actuators import ActuatorSpec


def actuator_physics(config: Any) -> ActuatorSpec:
    """The ``actuators:`` section of a resolved config (the defaults without one)."""
    spec = config.sections.get("actuators")
    return spec if isinstance(spec, ActuatorSpec) else ActuatorSpec()


def device_limit(devices: Mapping[str, Any], name: str, key: str) -> float | None:
    """``devices.NAME.limits.KEY`` of a resolved config's devices, or None."""
    device = devices.get(name)
    limits = (getattr(device, "options", None) or {}).get("limits")
    value = limits.get(key) if isinstance(limits, Mapping) else None
    return None if value is None else float(value)


def build_allocation(config: Any) -> Allocation:
    """The allocation of a resolved config: its actuator physics, inverted within the
    devices' limits."""
    physics = actuator_physics(config)
    max_speed = device_limit(config.devices, PROPELLER, "max_speed_rad_s")
    return Allocation(physics.propeller, physics.rudder,
                      V90_RATED_SPEED_RAD_S if max_speed is None else max_speed,
                      device_limit(config.devices, RUDDER, "angle_rad"))
