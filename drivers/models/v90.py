"""An emulated SINAMICS V90 in speed control: the PROFIdrive state machine, the ramp-function
generator (RFG), a speed loop, torque limit, shaft mechanics and faults. Pure computation.

Model, per time step ``dt`` [s] (integrated in sub-steps of at most 1 ms):

- State machine (PROFIdrive, one transition per step): S1 switching on inhibited -> S2 ready to
  switch on (OFF1 with OFF2/OFF3 released) -> S3 switched on (ON) -> S4 operation enabled
  (enable operation). OFF1 in S4 ramps down along the RFG (state "off1_ramp"), pulses off at
  standstill, back to S2; OFF3 ramps on the quick-stop ramp to S1; OFF2 and "enable operation"
  low cut the pulses (coast). A fault drops to "fault" with its reaction (OFF1 ramp or OFF2
  coast) and stays there until a rising edge of STW1 bit 7 while its cause is gone; then S1.
- RFG: the setpoint, limited to ``max_speed_rad_s`` (p1082), is followed at
  ``max_speed / ramp_up_s`` (p1120) when speeding up and ``max_speed / ramp_down_s`` (p1121)
  when slowing down; ramp times of 0 pass the setpoint straight through.
- Dead time: a speed setpoint reaches the RFG ``dead_time_s`` after the step that received it
  (the drive's own setpoint channel; 0 by default: at once).
- Speed loop: the closed loop is a first-order lag with ``speed_time_constant_s``, discretised
  exactly; the torque it needs, ``J dn/dt + load(n) + b n``, is limited to ``max_torque_nm``
  (then the acceleration is what the limited torque gives). Pulses off: the shaft coasts under
  its load and friction.
- Faults: overspeed (|n| > ``overspeed_rad_s``, F07901, reaction OFF2); setpoint timeout
  (F01910, reaction OFF1, raised by the PLC program when the PC's heartbeat stops while the
  drive is switched on); any injected code (reaction OFF1).
- STO (safe torque off, :attr:`V90Drive.sto_active`): while active the pulses are off and the
  drive stays in S1 "switching on inhibited" whatever STW1 says, as with open STO terminals.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

from drivers.models import profidrive as pd

RPM = math.pi / 30.0
"""rad/s per rpm."""

RATED_SPEED_RAD_S = 3000.0 * RPM
"""Rated speed of the V90's 1FL6 motor, 3000 rpm [rad/s]: the drive's p1082 and the driver's
default speed limit (the one place it is written)."""

SUBSTEP_S = 0.001
MAX_STEP_S = 0.5
"""A longer step (the VM paused) is integrated as this much: the drive does not run away."""


class DriveState(StrEnum):
    """The PROFIdrive states (names as in the V90 manual), plus the two ramp-down states."""

    SWITCHING_ON_INHIBITED = "switching_on_inhibited"   # S1
    READY_TO_SWITCH_ON = "ready_to_switch_on"           # S2
    SWITCHED_ON = "switched_on"                         # S3
    OPERATION_ENABLED = "operation_enabled"             # S4
    OFF1_RAMP = "off1_ramp"                             # S5, OFF1
    OFF3_RAMP = "off3_ramp"                             # S5, OFF3 quick stop
    FAULT = "fault"


@dataclass(frozen=True)
class V90Params:
    """Drive and shaft parameters; defaults are a V90 with a 1FL6 motor of about 3.5 kW driving
    the bench propeller (``docs/s7_v90.md``). Speeds [rad/s], times [s], torques [N m]."""

    max_speed_rad_s: float = RATED_SPEED_RAD_S       # p1082
    reference_speed_rad_s: float = RATED_SPEED_RAD_S  # p2000: NSOLL_A / NIST_A 0x4000 = 100 %
    ramp_up_s: float = 1.0                       # p1120, 0 -> max speed
    ramp_down_s: float = 1.0                     # p1121, max speed -> 0
    ramp_off3_s: float = 0.2                     # p1135, OFF3 quick stop
    speed_time_constant_s: float = 0.05          # closed speed loop + shaft, as a first-order lag
    inertia_kg_m2: float = 0.01                  # rotor + propeller + entrained water
    max_torque_nm: float = 40.0
    friction_nm_per_rad_s: float = 0.002         # viscous bearing/seal friction
    overspeed_factor: float = 1.15               # F07901 above factor * max speed
    tolerance_factor: float = 0.02               # ZSW1 bit 8 band, fraction of max speed
    standstill_factor: float = 0.005             # pulses off after OFF1 below this fraction
    dead_time_s: float = 0.0                     # setpoint channel delay

    @property
    def overspeed_rad_s(self) -> float:
        return self.overspeed_factor * self.max_speed_rad_s


LoadTorque = Callable[[float], float]
"""Load torque [N m] opposing the shaft at speed [rad/s] (the propeller's Q, signed like n)."""


class V90Drive:
    """One drive; call :meth:`step` every PLC scan with the telegram the PLC sends it."""

    def __init__(self, params: V90Params | None = None, load: LoadTorque | None = None) -> None:
        self.p = params or V90Params()
        self.load = load
        self.state = DriveState.SWITCHING_ON_INHIBITED
        self.speed_rad_s = 0.0        # actual shaft speed
        self.torque_nm = 0.0          # motor torque
        self.rfg_rad_s = 0.0          # RFG output (speed reference of the loop)
        self.setpoint_rad_s = 0.0     # accepted setpoint (RFG input before limiting)
        self.fault_code = 0
        self.torque_limited = False
        self._reaction_coast = False  # fault reaction: True OFF2, False OFF1 ramp
        self._fault_persistent = False
        self._stw1 = 0
        self._ack_prev = False
        self.sto_active = False
        """Safe torque off active (the STO terminals open): held in "switching on inhibited"."""
        self._clock = 0.0             # the drive's own time [s], for the dead time
        self._delayed: deque[tuple[float, float]] = deque()   # (due [s], setpoint [rad/s])
        self._delayed_sp = 0.0

    def _delay(self, dt: float, setpoint_rad_s: float) -> float:
        """The setpoint received ``dead_time_s`` ago [rad/s], ``setpoint_rad_s`` now received
        and ``dt`` [s] elapsing."""
        self._delayed.append((self._clock + self.p.dead_time_s, setpoint_rad_s))
        while self._delayed and self._delayed[0][0] <= self._clock + 1e-9:
            self._delayed_sp = self._delayed.popleft()[1]
        self._clock += max(dt, 0.0)
        return self._delayed_sp

    # -- faults ---------------------------------------------------------------------------------

    def raise_fault(self, code: int, *, coast: bool = False, persistent: bool = False) -> None:
        """Enter "fault" with ``code`` (reaction OFF2 if ``coast``, else OFF1). A persistent
        fault cannot be acknowledged until :meth:`release_fault` (an injected cause)."""
        if self.state is DriveState.FAULT and self.fault_code:
            self._fault_persistent = self._fault_persistent or persistent
            return
        was_on = self.pulses_on
        self.state = DriveState.FAULT
        self.fault_code = code
        self._reaction_coast = coast or not was_on
        self._fault_persistent = persistent

    def release_fault(self) -> None:
        """The injected cause is gone: the fault can now be acknowledged."""
        self._fault_persistent = False

    def _cause_active(self, link_ok: bool) -> bool:
        if self._fault_persistent:
            return True
        if self.fault_code == pd.FAULT_SETPOINT_TIMEOUT:
            return not link_ok
        if self.fault_code == pd.FAULT_OVERSPEED:
            return abs(self.speed_rad_s) > self.p.overspeed_rad_s
        return False

    # -- one step ---------------------------------------------------------------------------------

    @property
    def pulses_on(self) -> bool:
        """True while the power stage drives the motor."""
        s = self.state
        if s is DriveState.FAULT:
            return not self._reaction_coast
        return s in (DriveState.OPERATION_ENABLED, DriveState.OFF1_RAMP, DriveState.OFF3_RAMP)

    def step(self, dt: float, stw1: int, setpoint_rad_s: float, link_ok: bool = True) -> int:
        """Advance ``dt`` [s] with control word ``stw1`` and speed setpoint [rad/s]; returns ZSW1.
        ``link_ok`` is the PLC's view of its controller's sign of life (clears F01910)."""
        if self.p.dead_time_s > 0.0:
            setpoint_rad_s = self._delay(dt, setpoint_rad_s)
        if stw1 & pd.STW1_CONTROL_BY_PLC:
            self._stw1 = stw1
            self.setpoint_rad_s = setpoint_rad_s
        stw1 = self._stw1
        ack = bool(stw1 & pd.STW1_ACK)
        ack_edge = ack and not self._ack_prev
        self._ack_prev = ack
        self._transition(stw1, ack_edge, link_ok)
        dt = min(max(dt, 0.0), MAX_STEP_S)
        while dt > 1e-12:
            h = min(dt, SUBSTEP_S)
            self._advance(h, stw1)
            dt -= h
        if abs(self.speed_rad_s) > self.p.overspeed_rad_s:
            self.raise_fault(pd.FAULT_OVERSPEED, coast=True)
        return self.status_word(stw1)

    def _transition(self, stw1: int, ack_edge: bool, link_ok: bool) -> None:
        s, S = self.state, DriveState
        on = bool(stw1 & pd.STW1_ON)
        off2 = not stw1 & pd.STW1_NO_OFF2
        off3 = not stw1 & pd.STW1_NO_OFF3
        enable = bool(stw1 & pd.STW1_ENABLE_OPERATION)
        if s is S.FAULT:
            if ack_edge and not self._cause_active(link_ok):
                self.fault_code = 0
                self.state = S.SWITCHING_ON_INHIBITED
            return
        if off2 or self.sto_active:
            self.state = S.SWITCHING_ON_INHIBITED
        elif off3:
            self.state = S.OFF3_RAMP if self.pulses_on else S.SWITCHING_ON_INHIBITED
        elif s is S.SWITCHING_ON_INHIBITED:
            if not on:
                self.state = S.READY_TO_SWITCH_ON
        elif s is S.READY_TO_SWITCH_ON:
            if on:
                self.state = S.SWITCHED_ON
        elif s is S.SWITCHED_ON:
            if not on:
                self.state = S.READY_TO_SWITCH_ON
            elif enable:
                self.state = S.OPERATION_ENABLED
                self.rfg_rad_s = self.speed_rad_s   # pick up a coasting shaft
        elif s is S.OPERATION_ENABLED:
            if not on:
                self.state = S.OFF1_RAMP
            elif not enable:
                self.state = S.SWITCHED_ON
        elif s is S.OFF1_RAMP and on and enable:
            self.state = S.OPERATION_ENABLED
        # OFF3_RAMP ends at standstill (in _advance)

    def _advance(self, h: float, stw1: int) -> None:
        p, S = self.p, DriveState
        s = self.state
        if s is S.OPERATION_ENABLED:
            if not stw1 & pd.STW1_RFG_ENABLE:
                self.rfg_rad_s = 0.0
            elif stw1 & pd.STW1_RFG_START:
                target = self.setpoint_rad_s if stw1 & pd.STW1_SETPOINT_ENABLE else 0.0
                target = min(max(target, -p.max_speed_rad_s), p.max_speed_rad_s)
                self._ramp_towards(target, h, p.ramp_down_s)
        elif self.pulses_on:
            down = p.ramp_off3_s if s is S.OFF3_RAMP else p.ramp_down_s
            self._ramp_towards(0.0, h, down)
        self._mechanics(h)
        standstill = p.standstill_factor * p.max_speed_rad_s
        if self.rfg_rad_s == 0.0 and abs(self.speed_rad_s) < standstill:
            if s is S.OFF1_RAMP:
                self.state = S.READY_TO_SWITCH_ON
            elif s is S.OFF3_RAMP:
                self.state = S.SWITCHING_ON_INHIBITED
            elif s is S.FAULT:
                self._reaction_coast = True   # fault reaction done: pulses off

    def _ramp_towards(self, target: float, h: float, ramp_down_s: float) -> None:
        y, p = self.rfg_rad_s, self.p
        speeding_up = (target > y >= 0.0) or (target < y <= 0.0)
        ramp_s = p.ramp_up_s if speeding_up else ramp_down_s
        if ramp_s <= 0.0:
            self.rfg_rad_s = target
            return
        step = p.max_speed_rad_s / ramp_s * h
        if y < target:
            y = min(target, y + step)
            if not speeding_up and y > 0.0 and self.rfg_rad_s < 0.0:
                y = 0.0   # through zero: the next sub-step speeds up at the up ramp
        else:
            y = max(target, y - step)
            if not speeding_up and y < 0.0 and self.rfg_rad_s > 0.0:
                y = 0.0
        self.rfg_rad_s = y

    def _mechanics(self, h: float) -> None:
        p = self.p
        n = self.speed_rad_s
        resist = (self.load(n) if self.load is not None else 0.0) + p.friction_nm_per_rad_s * n
        if self.pulses_on:
            tau = p.speed_time_constant_s
            target = self.rfg_rad_s
            free = target if tau <= 0.0 else target + (n - target) * math.exp(-h / tau)
            torque = p.inertia_kg_m2 * (free - n) / h + resist
            self.torque_limited = abs(torque) > p.max_torque_nm
            if self.torque_limited:
                torque = math.copysign(p.max_torque_nm, torque)
            self.torque_nm = torque
            self.speed_rad_s = n + (torque - resist) / p.inertia_kg_m2 * h
        else:
            self.torque_nm = 0.0
            self.torque_limited = False
            self.rfg_rad_s = 0.0
            new = n - resist / p.inertia_kg_m2 * h
            self.speed_rad_s = 0.0 if new * n < 0.0 else new   # coasting never reverses

    def status_word(self, stw1: int | None = None) -> int:
        """ZSW1 for the present state (bits as in :mod:`drivers.models.profidrive`)."""
        stw1 = self._stw1 if stw1 is None else stw1
        p, S, s = self.p, DriveState, self.state
        z = pd.ZSW1_CONTROL_REQUESTED | pd.ZSW1_NO_MOTOR_OVERTEMP | pd.ZSW1_NO_THERMAL_OVERLOAD
        if s is S.FAULT:
            z |= pd.ZSW1_FAULT
        elif s is S.SWITCHING_ON_INHIBITED:
            z |= pd.ZSW1_SWITCHING_ON_INHIBITED
        else:
            z |= pd.ZSW1_READY_TO_SWITCH_ON
            if s is not S.READY_TO_SWITCH_ON:
                z |= pd.ZSW1_READY_TO_OPERATE
            if s is S.OPERATION_ENABLED:
                z |= pd.ZSW1_OPERATION_ENABLED
        if stw1 & pd.STW1_NO_OFF2:
            z |= pd.ZSW1_NO_OFF2
        if stw1 & pd.STW1_NO_OFF3:
            z |= pd.ZSW1_NO_OFF3
        if abs(self.setpoint_rad_s) > p.max_speed_rad_s:
            z |= pd.ZSW1_ALARM   # setpoint limited at p1082
        if abs(self.rfg_rad_s - self.speed_rad_s) <= p.tolerance_factor * p.max_speed_rad_s:
            z |= pd.ZSW1_SPEED_IN_TOLERANCE
        if abs(self.speed_rad_s) >= p.max_speed_rad_s * (1.0 - p.tolerance_factor):
            z |= pd.ZSW1_SPEED_REACHED
        if not self.torque_limited:
            z |= pd.ZSW1_NO_TORQUE_LIMIT
        if self.pulses_on:
            z |= pd.ZSW1_BRAKE_OPEN
        if self.speed_rad_s >= 0.0:
            z |= pd.ZSW1_FORWARD
        return z
