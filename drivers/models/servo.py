"""The physical model of a Feetech SM servo's output shaft, shared by every protocol front end
(the SMS emulator and the SMSMB Modbus emulator): one model, several register maps. Pure
computation: the front end passes the time and what its registers say.

Motion in encoder counts (4096 a turn): the shaft follows the goal with a speed limit (the
slew rate, or the goal speed register when smaller) and an acceleration limit (the option,
or the acceleration register when set), decelerating to stop on the goal; within the
deadband of the goal a shaft at rest stays put. Optional dynamics (all off by default): a dead
time before a new goal takes effect, a proportional position loop (the commanded speed is at
most the gain times the error, so the shaft closes on its goal as a first-order lag instead of
braking at the acceleration limit, and stops once inside the deadband) and backlash (play
between the motor side, whose position the loop controls, and the reported output shaft).
Torque off: the shaft stops where it is. The effort the motor delivers is the gear train's
viscous friction plus, when enabled, the hinge moment on the rudder stock; above the stall
torque the servo reports overload.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from drivers.schema import field_doc

COUNTS_PER_TURN = 4096
"""Encoder counts in one turn of the output shaft."""
RAD_PER_COUNT = 2.0 * math.pi / COUNTS_PER_TURN
CENTRE_COUNTS = 2048
"""Raw position of the middle of the encoder range (the rudder's centre by default)."""
ACCELERATION_UNIT = 100
"""Counts/s^2 per unit of the acceleration register (address 41 in SMS, the same value over
Modbus); 0 there means the servo's maximum."""

STEP_S = 0.0005
"""Integration step of the motion [s]."""


@dataclass(frozen=True)
class ServoParams:
    """The servo's mechanics in SI units."""

    slew_rate_rad_s: float = 4.0
    acceleration_rad_s2: float = 60.0
    stall_torque_nm: float = 14.7
    viscous_nm_s: float = 0.3
    hinge_moment: bool = False
    dead_time_s: float = 0.0
    position_gain_1_s: float = 0.0
    backlash_rad: float = 0.0


@dataclass(frozen=True)
class ServoModelOptions:
    """The servo model's ``emulator:`` keys, declared once for every front end that hosts it
    (``emu://sm150`` over SMS, ``emu://sm150-modbus`` over Modbus)."""

    slew_rate_rad_s: float = field_doc(4.0, "top speed of the output shaft", "rad/s",
                                       above=0.0, max=1e3)
    acceleration_rad_s2: float = field_doc(60.0, "acceleration limit", "rad/s^2", above=0.0,
                                           max=1e6)
    deadband_counts: int = field_doc(1, "position error the servo does not correct", "counts",
                                     min=0, max=255)
    initial_position_rad: float = field_doc(0.0, "shaft angle at start, from the encoder "
                                            "centre", "rad", min=-math.pi, max=math.pi)
    hinge_moment: bool = field_doc(False, "add the hinge moment set by set_hinge_moment to the "
                                   "load")
    stall_torque_nm: float = field_doc(14.7, "torque at 100 % load (SM150: 150 kg cm)", "N m",
                                       above=0.0, max=1e4)
    viscous_nm_s: float = field_doc(0.3, "viscous friction of the gear train", "N m s/rad",
                                    min=0.0, max=1e3)
    voltage_v: float = field_doc(12.0, "supply voltage", "V", min=0.0, max=100.0)
    temperature_c: float = field_doc(30.0, "motor temperature", "C", min=-50.0, max=200.0)
    dead_time_s: float = field_doc(0.0, "delay before a new goal position takes effect", "s",
                                   min=0.0, max=1.0)
    position_gain_1_s: float = field_doc(0.0, "proportional gain of the position loop: speed "
                                         "at most gain x error (0: brake at the acceleration "
                                         "limit, time-optimal)", "1/s", min=0.0, max=1e4)
    backlash_rad: float = field_doc(0.0, "play between the motor and the reported output "
                                    "shaft", "rad", min=0.0, max=0.5)
    profile: str | None = field_doc(None, "a profile file (hil identify) whose values these "
                                    "keys take unless given here")

    def servo_model(self, t: float) -> ServoModel:
        """A new servo model with these mechanics, at its initial position at time ``t`` [s]."""
        params = ServoParams(self.slew_rate_rad_s, self.acceleration_rad_s2,
                             self.stall_torque_nm, self.viscous_nm_s, self.hinge_moment,
                             self.dead_time_s, self.position_gain_1_s, self.backlash_rad)
        return ServoModel(params, CENTRE_COUNTS + self.initial_position_rad / RAD_PER_COUNT, t)


class ServoModel:
    """Output shaft position and motor speed [counts, counts/s], advanced to a time on
    request; ``motor`` is the motor side's position [counts] (``pos`` but for backlash)."""

    def __init__(self, params: ServoParams, position_counts: float, t: float) -> None:
        self.p = params
        self.pos = min(COUNTS_PER_TURN - 1.0, max(0.0, position_counts))
        self.motor = self.pos
        self.vel = 0.0
        self.t = t
        self.hinge_nm = 0.0
        self._slew = params.slew_rate_rad_s / RAD_PER_COUNT
        self._accel = params.acceleration_rad_s2 / RAD_PER_COUNT
        self._gain = params.position_gain_1_s
        self._half_play = 0.5 * params.backlash_rad / RAD_PER_COUNT
        self._goals: deque[tuple[float, float]] = deque()  # (effective time [s], goal)
        self._goal_in: float | None = None     # the last goal given
        self._goal_now = 0.0                   # the goal in effect (with a dead time)

    def effort_nm(self) -> float:
        """Torque the motor delivers [N m]: friction of the motion and, if on, the hinge."""
        hinge = self.hinge_nm if self.p.hinge_moment else 0.0
        return self.p.viscous_nm_s * self.vel * RAD_PER_COUNT - hinge

    def load_fraction(self) -> float:
        """The effort as a fraction of the stall torque, in [-1, 1]."""
        return max(-1.0, min(1.0, self.effort_nm() / self.p.stall_torque_nm))

    def overloaded(self) -> bool:
        return abs(self.effort_nm()) > self.p.stall_torque_nm

    def stop(self) -> None:
        """Torque off or a restart: the shaft stands where it is."""
        self.vel = 0.0

    def advance(self, t: float, goal: float, *, torque_on: bool, deadband: float,
                goal_speed: float = 0.0, acceleration_register: int = 0) -> None:
        """Move the shaft from the last update to ``t`` [s, monotonic] towards ``goal``
        [counts]; ``goal_speed`` [counts/s] and ``acceleration_register`` (units of
        ACCELERATION_UNIT counts/s^2) lower the limits when non-zero. With a dead time, a goal
        that differs from the last one given takes effect that long after the last update
        (when the front end wrote it)."""
        dead = self.p.dead_time_s
        if dead <= 0.0:
            self._move(t, goal, torque_on, deadband, goal_speed, acceleration_register)
            return
        if self._goal_in is None:
            self._goal_in = self._goal_now = goal
        elif goal != self._goal_in:
            self._goal_in = goal
            self._goals.append((self.t + dead, goal))
        goals = self._goals
        while goals and goals[0][0] <= t:
            when, later = goals.popleft()
            self._move(when, self._goal_now, torque_on, deadband, goal_speed,
                       acceleration_register)
            self._goal_now = later
        self._move(t, self._goal_now, torque_on, deadband, goal_speed, acceleration_register)

    def _move(self, t: float, goal: float, torque_on: bool, deadband: float,
              goal_speed: float, acceleration_register: int) -> None:
        """:meth:`advance` without the dead time: the motion from the last update to ``t``."""
        span = t - self.t
        if span <= 0.0:
            return
        self.t = t
        if not torque_on:
            self.vel = 0.0
            return
        if self.vel == 0.0 and abs(goal - self.motor) <= deadband:
            return
        vmax = self._slew
        if goal_speed:
            vmax = min(vmax, abs(goal_speed))
        amax = self._accel
        if acceleration_register:
            amax = min(amax, acceleration_register * ACCELERATION_UNIT)
        steps = min(4000, max(1, math.ceil(span / STEP_S)))
        h = span / steps
        pos, vel, gain = self.motor, self.vel, self._gain
        for _ in range(steps):
            err = goal - pos
            if vel == 0.0 and abs(err) <= deadband:
                break
            if gain and abs(err) <= deadband:   # a position loop rests inside its dead band
                vel = 0.0
                break
            if gain:
                wanted = math.copysign(min(vmax, math.sqrt(2.0 * amax * abs(err)),
                                           gain * abs(err)), err)
            else:
                wanted = math.copysign(min(vmax, math.sqrt(2.0 * amax * abs(err))), err)
            vel += max(-amax * h, min(amax * h, wanted - vel))
            nxt = pos + vel * h
            if (goal - nxt) * err <= 0.0:
                pos, vel = goal, 0.0
                break
            pos = nxt
        self.motor, self.vel = pos, vel
        self.pos = pos if not self._half_play else played(self.pos, pos, self._half_play)


def played(output: float, motor: float, half_play: float) -> float:
    """Where an output shaft at ``output`` ends when its motor side moves to ``motor``, with
    ``half_play`` of play either side [counts]: it follows only once the play is taken up."""
    if motor - output > half_play:
        return motor - half_play
    if output - motor > half_play:
        return motor + half_play
    return output
