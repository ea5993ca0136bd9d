"""The emulated V90's options (drive parameters, the propeller load), declared once for every
emulator that hosts the drive model (the soft-PLC over S7, the V90 PTI and the S7 MB_SERVER
over Modbus), so the same ``emulator:`` keys mean the same drive. No I/O."""

from __future__ import annotations

from dataclasses import dataclass, field

from drivers.models.v90 import RATED_SPEED_RAD_S, LoadTorque, V90Drive, V90Params
from drivers.schema import field_doc
from plant.propeller import PropellerParams, load_torque_nm


@dataclass(frozen=True)
class V90DriveOptions:
    """The V90 model's parameters and the load on its shaft (the ``emulator:`` keys of every
    emulator that hosts the drive)."""

    speed_time_constant_s: float = field_doc(0.05, "the drive's closed speed loop, first order",
                                             "s", min=0.0, max=10.0)
    ramp_up_s: float = field_doc(1.0, "ramp-function generator 0 -> max speed (p1120)", "s",
                                 min=0.0, max=3600.0)
    ramp_down_s: float = field_doc(1.0, "and back (p1121): the OFF1 ramp", "s", min=0.0,
                                   max=3600.0)
    ramp_off3_s: float = field_doc(0.2, "OFF3 quick-stop ramp (p1135)", "s", min=0.0,
                                   max=3600.0)
    max_speed_rad_s: float = field_doc(RATED_SPEED_RAD_S, "the drive's speed limit (p1082)",
                                       "rad/s", above=0.0, max=1e4)
    reference_speed_rad_s: float | None = field_doc(
        None, "reference speed of NSOLL_A/NIST_A (p2000; null: max_speed_rad_s)", "rad/s",
        above=0.0, max=1e4)
    max_torque_nm: float = field_doc(40.0, "torque limit", "N m", above=0.0, max=1e4)
    inertia_kg_m2: float = field_doc(0.01, "rotor, propeller and entrained water", "kg m^2",
                                     above=0.0, max=100.0)
    dead_time_s: float = field_doc(0.0, "delay of the drive's setpoint channel", "s", min=0.0,
                                   max=1.0)
    profile: str | None = field_doc(None, "a profile file (hil identify) whose values these "
                                    "keys take unless given here")
    load_torque: bool = field_doc(False, "the propeller's torque Q(n) loads the shaft")
    propeller: PropellerParams = field(default_factory=PropellerParams, metadata={
        "doc": "the propeller whose torque loads the shaft (plant.propeller)"})

    def v90_params(self) -> V90Params:
        """The drive model's parameters."""
        return V90Params(
            max_speed_rad_s=self.max_speed_rad_s,
            reference_speed_rad_s=(self.max_speed_rad_s if self.reference_speed_rad_s is None
                                   else self.reference_speed_rad_s),
            ramp_up_s=self.ramp_up_s, ramp_down_s=self.ramp_down_s,
            ramp_off3_s=self.ramp_off3_s, speed_time_constant_s=self.speed_time_constant_s,
            inertia_kg_m2=self.inertia_kg_m2, max_torque_nm=self.max_torque_nm,
            dead_time_s=self.dead_time_s)

    def load_propeller(self) -> PropellerParams | None:
        """The propeller loading the shaft (``load_torque: true``), else None."""
        return self.propeller if self.load_torque else None

    def drive(self) -> V90Drive:
        """A new drive model with these parameters and this load."""
        return V90Drive(self.v90_params(), load_of(self.load_propeller()))


def load_of(propeller: PropellerParams | None) -> LoadTorque | None:
    """The load torque [N m] at shaft speed [rad/s] of ``propeller`` (None: no load)."""
    if propeller is None:
        return None
    return lambda n: load_torque_nm(n, propeller)
