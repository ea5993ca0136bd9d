"""The model kinds' simulators against closed forms of their stated physics (milliseconds
each): the servo (:mod:`hil.identify.servo`: dead time, max speed, acceleration limit,
position-loop gain, dead band, backlash) and the drive (:mod:`hil.identify.drive`: dead time,
first-order speed loop, ramp acceleration limit). Every expectation is derived by hand in the
test's docstring; inputs isolate one parameter each. Where the test pins the integration
itself, times are on a grid of h = 1/1024 s (under the models' 1 ms sub-step, so one
sub-step per span, and exact in binary floating point)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest

from hil.identify import drive, servo

pytestmark = [pytest.mark.unit, pytest.mark.timeout(60)]

H = 1.0 / 1024.0
"""A sub-step that is exact in binary floating point and shorter than the models' 1 ms."""
STEP = 1e-3
"""The models' integration step [s], the bound on the zero-order hold's lead."""


def _servo(theta: Sequence[float], t_sp: Sequence[float], sp: Sequence[float],
           t_out: Sequence[float] | np.ndarray, y0: float = 0.0) -> np.ndarray:
    """``servo.simulate`` on plain lists; theta: dead, vmax, amax, gain, band, backlash."""
    return servo.simulate(theta, np.asarray(t_sp, dtype=float), np.asarray(sp, dtype=float),
                          np.asarray(t_out, dtype=float), y0)


def _drive(theta: Sequence[float], t_sp: Sequence[float], sp: Sequence[float],
           t_out: Sequence[float] | np.ndarray, y0: float = 0.0) -> np.ndarray:
    """``drive.simulate`` on plain lists; theta: dead, tau, ramp acceleration."""
    return drive.simulate(theta, np.asarray(t_sp, dtype=float), np.asarray(sp, dtype=float),
                          np.asarray(t_out, dtype=float), y0)


# --- the drive ------------------------------------------------------------------------------

def test_drive_dead_time_then_first_order_lag() -> None:
    """A single setpoint 10 sent at 0.02 s with a dead time of 0.05 s acts at 0.07 s; with an
    instant ramp (1e9 rad/s^2) the speed is the lag's step response
    10 (1 - exp(-(t - 0.07)/tau)): 0 just before 0.07 s and 10 (1 - e^-k) at k time
    constants (the lag of a held input is exact per sub-step, so to rounding)."""
    tau = 0.1
    t_out = [0.0, 0.069, *(0.07 + k * tau for k in range(1, 6))]
    y = _drive([0.05, tau, 1e9], [0.02], [10.0], t_out)
    assert y[:2].tolist() == [0.0, 0.0]
    for k in range(1, 6):
        assert y[k + 1] == pytest.approx(10.0 * (1.0 - math.exp(-k)), rel=1e-9), k


def test_drive_ramp_limits_the_slope_both_ways() -> None:
    """With no speed lag (tau = 0: the speed is the generator's output) a step 0 -> 10 rises
    at 100 rad/s^2: 5 at 0.05 s, 10 from 0.1 s; the next setpoint -5 at 1 s falls at the same
    rate: 5 at 1.05 s, 0 at 1.1 s, -5 from 1.15 s."""
    t_out = [0.0, 0.05, 0.1, 0.5, 1.0, 1.05, 1.1, 1.15, 1.3]
    y = _drive([0.0, 0.0, 100.0], [0.0, 1.0], [10.0, -5.0], t_out)
    assert y.tolist() == pytest.approx([0.0, 5.0, 10.0, 10.0, 10.0, 5.0, 0.0, -5.0, -5.0],
                                       abs=1e-9)


def test_drive_lag_of_a_ramp() -> None:
    """A ramp a t through a first-order lag tau gives a (t - tau (1 - e^(-t/tau))): at
    t = 2 tau = 0.1 s, a = 100: 100 (0.1 - 0.05 (1 - e^-2)) = 5.677. The generator is held
    over each sub-step of at most 1 ms at its value at the sub-step's end, so the answer lies
    between the closed form at t and at t + 1 ms."""
    a, tau, t = 100.0, 0.05, 0.1

    def closed(s: float) -> float:
        return a * (s - tau * (1.0 - math.exp(-s / tau)))

    y = _drive([0.0, tau, a], [0.0], [10.0], [0.0, t])
    assert closed(t) <= y[1] <= closed(t + STEP)


def test_drive_one_sub_step_holds_the_ramp_then_lags() -> None:
    """One output h = 1/1024 s (< 1 ms) after the setpoint is one sub-step: the generator
    moves to a h, then the speed lags it over h: a h (1 - e^(-h/tau))."""
    a, tau = 100.0, 0.01
    y = _drive([0.0, tau, a], [0.0], [10.0], [H])
    assert y.tolist() == pytest.approx([a * H * (1.0 - math.exp(-H / tau))], rel=1e-12)


def test_drive_very_slow_lag_creeps_from_minus_to_plus() -> None:
    """From -5 to +5 through an instant ramp and a lag of tau = 1e8 s the speed is
    5 - 10 e^(-t/tau): -5 + 1e-10 at 1 ms and -5 + 1e-7 (to 1e-15 relative) at 1 s; it
    is not at rest where it is near minus the setpoint."""
    tau = 1e8
    y = _drive([0.0, tau, 1e5], [0.0], [5.0], [1e-3, 1.0], y0=-5.0)
    assert y[0] + 5.0 == pytest.approx(10.0 * -math.expm1(-1e-3 / tau), abs=1e-13)
    assert y[1] + 5.0 == pytest.approx(10.0 * -math.expm1(-1.0 / tau), abs=1e-12)


def test_drive_without_outputs_or_setpoints() -> None:
    """No output times give no outputs; no setpoint leaves a steady speed where it is."""
    assert _drive([0.0, 0.1, 100.0], [0.0], [10.0], []).tolist() == []
    assert _drive([0.0, 0.1, 100.0], [], [], [0.0, 1.0], y0=3.0).tolist() == [3.0, 3.0]


# --- the servo ------------------------------------------------------------------------------

def test_servo_dead_time_shifts_an_acceleration_limited_start() -> None:
    """A goal 1 sent at 0.02 s with a dead time of 0.05 s acts at 0.07 s; from rest the motor
    accelerates at a = 10 (no gain, top speed 100, the braking curve sqrt(2 a e) > 4 never
    limits the first 0.1 s), so 0.1 s later it has moved a tau^2/2 = 0.05 (the sub-steps'
    held speed leads by at most a tau h/2: 0.0505)."""
    y = _servo([0.05, 100.0, 10.0, 0.0, 0.0, 0.0], [0.02], [1.0], [0.0, 0.069, 0.17])
    assert y[:2].tolist() == [0.0, 0.0]
    assert 0.05 <= y[2] <= 0.05 + 10.0 * 0.1 * STEP / 2.0 + 1e-12


@pytest.mark.parametrize("gain", [0.0, 1000.0])
def test_servo_trapezoidal_move(gain: float) -> None:
    """A move of 1 rad (0.5 -> -0.5) at top speed 1 rad/s and 10 rad/s^2: 0.1 s and 0.05 rad
    accelerating, 0.9 s cruising, 0.1 s braking on sqrt(2 a e): T = 1.1 s. At 0.6 s it has
    moved 0.05 + 0.5 = 0.55 (the held speed leads by at most 1 ms at 1 rad/s); s before
    the end a s^2/2 is left (0.0125 at 0.05 s, 0.002 at 0.02 s, to 1 ms of motion); after
    it, it is on the goal. A gain of 1000/s limits only within 2e-5 rad of the goal."""
    t_end = 1.1
    y = _servo([0.0, 1.0, 10.0, gain, 0.0, 0.0], [0.0], [-0.5],
               [0.0, 0.6, t_end - 0.05, t_end - 0.02, t_end + 0.02, 2.0], y0=0.5)
    assert 0.55 <= 0.5 - y[1] <= 0.55 + STEP + 1e-12
    assert y[2] + 0.5 == pytest.approx(10.0 * 0.05 ** 2 / 2.0, abs=STEP)
    assert y[3] + 0.5 == pytest.approx(10.0 * 0.02 ** 2 / 2.0, abs=STEP)
    assert y[4:].tolist() == pytest.approx([-0.5, -0.5], abs=1e-12)


def test_servo_position_loop_decays_exponentially_then_stops_in_the_dead_band() -> None:
    """With a gain k = 0.5/s and no speed or acceleration limit that acts (1e3, 1e6) the error
    of a move 0 -> 1 decays as e^(-k t): 1 - e^-1 at 2 s (Euler's (1 - k h)^(t/h) is
    e^(-k t) to k^2 t h/2 = 2.5e-4 relative); once the error is within the dead band 0.1 the
    loop stops: from 4.6 s on the shaft rests at 0.9 (past it by at most k 0.1 h)."""
    y = _servo([0.0, 1e3, 1e6, 0.5, 0.1, 0.0], [0.0], [1.0], [0.0, 2.0, 8.0])
    assert y[1] == pytest.approx(1.0 - math.exp(-1.0), abs=3e-4)
    assert 0.9 <= y[2] <= 0.9 + 0.5 * 0.1 * STEP + 1e-12


def test_servo_speed_limited_then_exponential() -> None:
    """Gain 5/s, top speed 1 rad/s, move 0 -> 1: k e > 1 until e = 0.2, so the shaft moves at
    1 rad/s (reached in the first sub-step at 1e6 rad/s^2) to 0.8 at 0.8 s: 0.5 at 0.5 s;
    then e = 0.2 e^(-5 (t - 0.8)): 1 - 0.2/e at 1 s (Euler: 2.5e-3 of the 0.074 left)."""
    y = _servo([0.0, 1.0, 1e6, 5.0, 0.0, 0.0], [0.0], [1.0], [0.0, 0.5, 1.0])
    assert y[1] == pytest.approx(0.5, abs=1e-9)
    assert y[2] == pytest.approx(1.0 - 0.2 * math.exp(-1.0), abs=5e-4)


@pytest.mark.parametrize("gain", [0.0, 5.0])
def test_servo_goal_within_the_dead_band_does_not_move_a_shaft_at_rest(gain: float) -> None:
    """At rest at 0.25 with a dead band 2^-7, a goal exactly 2^-7 away leaves it still; a goal
    2^-6 away moves it: with a gain it stops once within the band (at the goal - 2^-7, past
    it by at most k 2^-7 h), without one it does not stop in the band and ends on the goal."""
    band = 2.0 ** -7
    y = _servo([0.0, 1.0, 10.0, gain, band, 0.0], [0.0, 1.0], [0.25 + band, 0.25 + 2 * band],
               [0.0, 0.5, 0.999, 3.0], y0=0.25)
    assert y[:3].tolist() == [0.25, 0.25, 0.25]
    if gain > 0.0:
        assert 0.25 + band <= y[3] <= 0.25 + band + gain * band * STEP + 1e-12
    else:
        assert y[3] == 0.25 + 2 * band


@pytest.mark.parametrize(("gain", "band"), [(0.0, 0.0), (5.0, 0.05)])
def test_servo_second_move_starts_from_rest(gain: float, band: float) -> None:
    """After a move 0 -> 1 ends (on the goal without a gain, in the band with one) the shaft
    is at rest: the move back, from 3 s, starts at 10 rad/s^2 from zero speed, so 0.1 s later
    it is a 0.1^2/2 = 0.05 (to a 0.1 h/2) below where it rested."""
    y = _servo([0.0, 1.0, 10.0, gain, band, 0.0], [0.0, 3.0], [1.0, 0.0], [0.0, 2.9, 3.1])
    assert 1.0 - band - 1e-12 <= y[1] <= 1.0 - band + gain * band * STEP + 1e-12
    assert 0.05 <= y[1] - y[2] <= 0.05 + 10.0 * 0.1 * STEP / 2.0 + 1e-12


def test_servo_sub_steps_and_exact_landing() -> None:
    """On the 1/1024 s grid (one sub-step each) at a = 512, top speed 1: the speed is a h =
    0.5, then 1; the position (k - 0.5) h after k steps; the braking curve
    sqrt(2 a e) = 32 sqrt(e) stays >= 1 while e >= h, so a goal 100.5 h is reached at full
    speed exactly at step 101, and the shaft stays on it from then on."""
    goal = 100.5 * H
    t_out = np.arange(0, 140) * H
    y = _servo([0.0, 1.0, 512.0, 0.0, 0.0, 0.0], [0.0], [goal], t_out)
    assert y[0] == 0.0
    assert y[1:102].tolist() == [(k - 0.5) * H for k in range(1, 102)]
    assert y[101:].tolist() == [goal] * (len(t_out) - 101)


@pytest.mark.parametrize("band", [0.2, 44 * H])
def test_servo_reversal_inside_the_dead_band_brakes_to_rest_and_stays(band: float) -> None:
    """Without a gain, cruising at 1 rad/s (a = 512, grid of 1/1024 s, three sub-steps per
    output) the goal moves from 1 to 0.25 = 256 h, 43.5 h behind the shaft, within the band:
    the shaft brakes (1 -> 0.5 -> 0 rad/s, travelling 0.5 h, within v^2/(2a) = h) and, at
    rest within the band of its goal, stays there (it never reaches 0.25), also when it
    comes to rest exactly a band (44 h) from the goal, as a goal exactly a band away does not
    move a shaft at rest."""
    t_out = np.arange(0, 150) * 3 * H
    change = 100                                    # the output at 300 h
    y = _servo([0.0, 1.0, 512.0, 0.0, band, 0.0], [0.0, 300 * H], [1.0, 0.25], t_out)
    assert y[change] == 299.5 * H                   # 0.5 h in the first step, then 1 rad/s
    assert 0.0 < y[change + 1] - y[change] <= H
    assert y[change + 1:].tolist() == [y[change + 1]] * (len(t_out) - change - 1)


def test_servo_position_loop_stops_on_the_edge_of_the_dead_band() -> None:
    """With a gain of 1000/s (k e > 1 rad/s until e < 1e-3) a move 0 -> 100.5 h on the
    1/1024 s grid at a = 512 runs at full speed (position (k - 0.5) h after k sub-steps; the
    braking curve 32 sqrt(e) > 1) until the error is within the band 10 h, inclusive as for
    a shaft at rest: it is exactly 10 h at 90.5 h, where the shaft stops."""
    t_out = np.arange(0, 140) * H
    y = _servo([0.0, 1.0, 512.0, 1000.0, 10 * H, 0.0], [0.0], [100.5 * H], t_out)
    assert y[1:92].tolist() == [(k - 0.5) * H for k in range(1, 92)]
    assert y[91:].tolist() == [90.5 * H] * (len(t_out) - 91)


def test_servo_backlash() -> None:
    """Backlash b = 0.1 with the motor centred in it at rest: a move 0 -> 1 (done by 1.1 s)
    leaves the shaft b/2 behind the motor, at 0.95; on the reversal to 0.5 (from 2 s) the
    motor's first b of travel does not move the shaft (0.1 s in it has moved back only
    a 0.1^2/2 ~ 0.05), after it the shaft leads the motor by b/2: 0.55."""
    y = _servo([0.0, 1.0, 10.0, 0.0, 0.0, 0.1], [0.0, 2.0], [1.0, 0.5], [0.0, 1.5, 2.1, 4.0])
    assert y.tolist() == pytest.approx([0.0, 0.95, 0.95, 0.55], abs=1e-12)


def test_servo_without_outputs_or_goals_and_with_one_output() -> None:
    """No output times give no outputs; no goal leaves the shaft where it rests; a single
    output 0.1 s after a goal from rest shows the start at a = 10: a 0.1^2/2 = 0.05."""
    theta = [0.0, 1.0, 10.0, 0.0, 0.0, 0.0]
    assert _servo(theta, [0.0], [1.0], []).tolist() == []
    assert _servo(theta, [], [], [0.0, 1.0], y0=0.3).tolist() == [0.3, 0.3]
    y = _servo(theta, [0.0], [1.0], [0.1])
    assert 0.05 <= y[0] <= 0.05 + 10.0 * 0.1 * STEP / 2.0 + 1e-12
