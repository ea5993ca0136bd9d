"""The bench's two maps between generalised forces and actuator setpoints, both built from the
config's declared actuators (:mod:`hil.config.actuators`), so the plant applies exactly the
physics the allocation inverts:

- the plant's forward map (:meth:`plant.actuator_set.ActuatorSet.forces`): what each
  actuator's device reported, at surge speed u -> the surge force, sway force and yaw moment
  summed over the actuators;
- the controller's allocation (:func:`controller.allocators.allocator_for`): thrust tau_u [N]
  and yaw moment tau_r [N m] -> one setpoint per actuator, each within its limits (its
  device's: ``devices.NAME.limits``). The paper's propeller and rudder get their exact
  per-axis inverse (the setpoints of :class:`controller.allocation.Allocation`, bit for bit);
  any other set a constrained allocation, saturating in the order of
  ``bench.allocation_priority`` (``docs/allocation.md``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from controller.allocators import Allocator, allocator_for
from hil.bench.layout import actuator_set

if TYPE_CHECKING:
    from hil.config.loader import Config


def build_allocation(config: Config) -> Allocator:
    """The allocation of a resolved config's declared actuators (module docstring)."""
    first, second = config.bench.allocation_priority
    return allocator_for(actuator_set(config), (first, second))
