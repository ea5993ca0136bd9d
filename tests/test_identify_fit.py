"""The identification core on synthetic recordings (milliseconds each): the model kinds'
simulators recover the parameters they were run with, the fit figure is MATLAB compare's, a
recording that cannot identify anything is refused with what it lacks, the signals stay
inside their amplitude, and the emulators' new dynamics are off by default (bit for bit) and
act as declared when on."""

from __future__ import annotations

import hashlib
import math
import random

import numpy as np
import pytest

from drivers.models import profidrive as pd
from drivers.models.servo import CENTRE_COUNTS, ServoModel, ServoModelOptions, ServoParams
from drivers.models.v90 import V90Drive, V90Params
from drivers.s7.drive_options import V90DriveOptions
from hil.errors import ConfigError
from hil.identify.fit import (
    MIN_CHANGES,
    MIN_DURATION_S,
    MIN_SAMPLES,
    Recording,
    check_excitation,
    identify,
    nrmse_fit,
    replay_fit,
)
from hil.identify.kinds import DRIVE, SERVO, dead_band, kind_for
from hil.identify.signals import KINDS, LEAD_S, Signal

pytestmark = [pytest.mark.unit, pytest.mark.timeout(60)]

COUNT = 2.0 * math.pi / 4096


def _servo_record(true: list[float], duration: float = 12.0, rate: float = 250.0
                  ) -> Recording:
    t = np.arange(0.0, duration, 1.0 / rate)
    sp = np.round(Signal("steps", 0.55, duration, small=0.002, hold_s=0.4).at(t) / COUNT) * COUNT
    y = np.round(SERVO.simulate(true, t, sp, t, 0.0) / COUNT) * COUNT
    return Recording(t, sp, t, y)


def test_the_servo_fit_recovers_a_slower_servo_with_a_dead_time_and_a_dead_band() -> None:
    true = [0.015, 2.8, 42.0, 20.0, 8 * COUNT, 0.0]
    fit = identify(SERVO, _servo_record(true))
    got = fit.values
    assert got["dead_time_s"] == pytest.approx(0.015, abs=0.004)    # one exchange at 250 Hz
    for name, value in zip(("max_speed_rad_s", "acceleration_rad_s2", "position_gain_1_s"),
                           true[1:4], strict=True):
        assert got[name] == pytest.approx(value, rel=0.10), name
    assert round(got["dead_band_rad"] / COUNT) == 8
    assert fit.validation_fit >= 90.0
    assert all(fit.std[name] >= 0.0 for name in got)


def test_the_drive_fit_recovers_speed_loop_ramp_and_dead_time() -> None:
    t = np.arange(0.0, 8.0, 1.0 / 200.0)
    sp = Signal("steps", 280.0, 8.0, small=2.0, hold_s=0.5).at(t)
    true = [0.02, 0.08, 157.0]
    y = DRIVE.simulate(true, t, sp, t, 0.0)
    fit = identify(DRIVE, Recording(t, sp, t, y))
    assert fit.values["dead_time_s"] == pytest.approx(0.02, abs=0.005)
    assert fit.values["speed_time_constant_s"] == pytest.approx(0.08, rel=0.10)
    assert fit.values["ramp_acceleration_rad_s2"] == pytest.approx(157.0, rel=0.10)
    assert fit.validation_fit >= 95.0


def _drive_record(noise: float, seed: int = 5) -> Recording:
    """The drive test's 8 s of steps at 200 Hz, its feedback with Gaussian noise of ``noise``
    [rad/s] (the same draws whatever ``noise``)."""
    t = np.arange(0.0, 8.0, 1.0 / 200.0)
    sp = Signal("steps", 280.0, 8.0, small=2.0, hold_s=0.5).at(t)
    y = DRIVE.simulate([0.02, 0.08, 157.0], t, sp, t, 0.0)
    return Recording(t, sp, t, y + noise * np.random.default_rng(seed).standard_normal(len(t)))


def test_a_fit_holds_the_whole_record_s_model_its_split_and_both_fits() -> None:
    """The model is simulated over the whole record from its first sample with the fitted
    values; the validation starts at the first sample past half the record's time; each fit
    figure is nrmse_fit of its part (module docstring)."""
    rec = _drive_record(0.5)
    fit = identify(DRIVE, rec)
    assert fit.kind is DRIVE
    assert fit.split == 800   # t = 3.995 s is the first sample at or past 4.0 s: 800 * 5 ms
    assert rec.t_y[fit.split] >= 4.0 - 1e-9 > rec.t_y[fit.split - 1]
    again = DRIVE.simulate(list(fit.values.values()), rec.t_sp, rec.sp, rec.t_y, float(rec.y[0]))
    np.testing.assert_allclose(fit.y_model, again, rtol=0.0, atol=1e-9)
    assert fit.estimation_fit == pytest.approx(nrmse_fit(rec.y[:800], again[:800]), abs=1e-9)
    assert fit.validation_fit == pytest.approx(nrmse_fit(rec.y[800:], again[800:]), abs=1e-9)
    assert 95.0 <= fit.estimation_fit < 100.0 and 95.0 <= fit.validation_fit < 100.0
    assert isinstance(fit.evaluations, int) and fit.evaluations >= 1


def test_the_parameters_deviations_scale_with_the_noise() -> None:
    """cov = s^2 (J^T J)^-1 with s^2 the residual variance: the same record with twice the
    noise (the same draws) fits to nearly the same values, so J is nearly the same and each
    deviation doubles (s doubles); each is small against its value."""
    one, two = identify(DRIVE, _drive_record(0.25)), identify(DRIVE, _drive_record(0.5))
    for name, value in one.values.items():
        assert two.std[name] / one.std[name] == pytest.approx(2.0, rel=0.15), name
        assert 0.0 < one.std[name] < 0.05 * value, name


@pytest.mark.parametrize("noise", [1.0, 2.0])
def test_the_drive_fit_recovers_its_parameters_through_the_noise(noise: float) -> None:
    """The first guesses read the noise off the record (the dead time's first move beyond
    five of its deviations, the acceleration over a window it does not inflate): with the
    fixed 0.5 rad/s and 20 ms of before, 1 rad/s of noise already ended the fit in another
    minimum (0.65 s for the 0.08 s speed loop, 62 % validation)."""
    fit = identify(DRIVE, _drive_record(noise))
    assert fit.values["dead_time_s"] == pytest.approx(0.02, abs=0.005)
    assert fit.values["speed_time_constant_s"] == pytest.approx(0.08, rel=0.10)
    assert fit.values["ramp_acceleration_rad_s2"] == pytest.approx(157.0, rel=0.02)
    assert fit.validation_fit >= 75.0


def test_the_fit_figure_is_matlab_compare_nrmse() -> None:
    y = np.array([0.0, 1.0, 2.0, 3.0])
    assert nrmse_fit(y, y) == 100.0
    assert nrmse_fit(y, np.full(4, y.mean())) == pytest.approx(0.0)
    # ||y - yhat|| = 1, ||y - mean|| = sqrt(5): 100 (1 - 1/sqrt(5))
    assert nrmse_fit(y, y + np.array([1.0, 0.0, 0.0, 0.0])) == pytest.approx(
        100.0 * (1.0 - 1.0 / math.sqrt(5.0)))


def test_the_dead_band_is_read_between_the_goals_that_moved_the_shaft_and_those_that_did_not(
        ) -> None:
    sp = np.repeat([0.0, 5.0, 0.0, 12.0], 10) * COUNT
    y = np.repeat([0.0, 0.0, 0.0, 4.0], 10) * COUNT   # 5 counts: still; 12: moved
    assert round(dead_band(sp, y, COUNT) / COUNT) == 11


def test_a_short_or_flat_recording_is_refused_with_what_excitation_it_lacks() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    with pytest.raises(ConfigError, match="at least 2 s .* excite it longer"):
        check_excitation(Recording(t, t * 0, t, t * 0), "rudder", "rad")
    t = np.arange(0.0, 5.0, 0.01)
    with pytest.raises(ConfigError, match="changes 0 times .* steps or prbs of a larger"):
        check_excitation(Recording(t, t * 0, t, t * 0), "rudder", "rad")


def test_a_constant_feedback_has_no_fit_figure_and_a_unit_spread_has_one() -> None:
    """The fit is undefined (-inf) only when ||y - mean(y)|| is 0: at a spread of exactly 1
    (y alternating +-0.5 about its mean: four terms of 0.25) it is the plain ratio."""
    assert nrmse_fit(np.full(5, 2.0), np.full(5, 2.0)) == -math.inf
    y = np.array([-0.5, 0.5, -0.5, 0.5])
    assert nrmse_fit(y, y) == 100.0
    assert nrmse_fit(y, y + np.array([0.5, 0.0, 0.0, 0.0])) == pytest.approx(50.0)


def _excitation(t: np.ndarray, changes: int, spread: float) -> Recording:
    """A recording at ``t`` whose setpoint changes ``changes`` times and whose feedback
    spans ``spread``."""
    sp = np.zeros(len(t))
    for k in range(changes):
        sp[(k + 1) * len(t) // (changes + 1):] = k + 1.0
    y = np.zeros(len(t))
    y[-1] = spread
    return Recording(t, sp, t, y)


def test_the_shortest_recording_that_can_identify_is_accepted_and_one_less_is_not() -> None:
    """MIN_SAMPLES samples over MIN_DURATION_S exactly, MIN_CHANGES changes, any movement:
    accepted; one sample, a hundredth of a second, one change or all movement less: refused,
    each saying what is missing and naming the device's flag."""
    exact = np.linspace(0.0, MIN_DURATION_S, MIN_SAMPLES)
    check_excitation(_excitation(exact, MIN_CHANGES, 0.5), "rudder", "rad")
    check_excitation(_excitation(exact + 100.0, MIN_CHANGES, 0.5), "rudder", "rad")
    short = r"^'--device rudder' must be a recording of at least 2 s and 100 exchanges"
    with pytest.raises(ConfigError, match=short + r" .*has 99 over 2\.00 s"):
        check_excitation(_excitation(exact[:-1] * MIN_DURATION_S / exact[-2], MIN_CHANGES,
                                     0.5), "rudder", "rad")
    with pytest.raises(ConfigError, match=short + r" .*has 100 over 1\.98 s"):
        check_excitation(_excitation(exact * 0.99, MIN_CHANGES, 0.5), "rudder", "rad")
    with pytest.raises(ConfigError, match=short + r" .*has 200 over 1\.00 s"):   # late start
        check_excitation(_excitation(10.0 + np.linspace(0.0, 1.0, 200), MIN_CHANGES, 0.5),
                         "rudder", "rad")
    empty = np.array([])
    with pytest.raises(ConfigError, match=short + r" .*has 0 over 0\.00 s"):
        check_excitation(Recording(empty, empty, empty, empty), "rudder", "rad")
    flat = r"^'--device rudder' must be a recording whose setpoint changes at least 4 times"
    with pytest.raises(ConfigError, match=flat + r" .*changes 3 times and the feedback spans 0\.5"):
        check_excitation(_excitation(exact, MIN_CHANGES - 1, 0.5), "rudder", "rad")
    with pytest.raises(ConfigError, match=flat + r" .*changes 4 times and the feedback spans 0 "):
        check_excitation(_excitation(exact, MIN_CHANGES, 0.0), "rudder", "rad")
    with pytest.raises(ConfigError, match=flat + r" .*changes 0 times and the feedback spans 0\.5"):
        check_excitation(_excitation(exact, 0, 0.5), "rudder", "rad")


def test_a_profile_s_emulator_keys_are_the_fitted_values_in_the_emulator_s_units() -> None:
    """The servo's band in whole encoder counts (rounded), the rest as fitted; the drive's ramp
    as the time to the top speed (the recording's max_speed_rad_s, else the V90's rated
    3000 rpm = 100 pi rad/s) at the fitted acceleration, up and down alike."""
    servo = SERVO.emulator({"dead_time_s": 0.015, "max_speed_rad_s": 2.8,
                            "acceleration_rad_s2": 42.0, "position_gain_1_s": 20.0,
                            "dead_band_rad": 7.6 * COUNT, "backlash_rad": 0.01}, {})
    assert servo == {"dead_time_s": 0.015, "slew_rate_rad_s": 2.8, "acceleration_rad_s2": 42.0,
                     "position_gain_1_s": 20.0, "deadband_counts": 8, "backlash_rad": 0.01}
    values = {"dead_time_s": 0.02, "speed_time_constant_s": 0.08,
              "ramp_acceleration_rad_s2": 50.0 * math.pi}
    rated = DRIVE.emulator(values, {})
    assert rated == {"dead_time_s": 0.02, "speed_time_constant_s": 0.08,
                     "ramp_up_s": pytest.approx(2.0), "ramp_down_s": pytest.approx(2.0)}
    slower = DRIVE.emulator(values, {"max_speed_rad_s": 25.0 * math.pi})
    assert slower["ramp_up_s"] == pytest.approx(0.5) == slower["ramp_down_s"]


def test_a_replay_is_compared_at_the_recorded_times_from_each_one_s_start() -> None:
    """The new feedback, its clock started at its own first setpoint, is interpolated at the
    old record's times since its first setpoint: the same response 100 s later fits 100 %, one
    shifted by a sample does not, a constant record has no fit."""
    t = np.arange(0.0, 2.0, 0.01)
    y = np.sin(2.0 * math.pi * t)
    old = Recording(t, np.zeros_like(t), t, y)
    assert replay_fit(old, Recording(t + 100.0, np.zeros_like(t), t + 100.0, y)) == pytest.approx(
        100.0, abs=1e-9)
    late = replay_fit(old, Recording(t + 100.0, np.zeros_like(t), t + 100.01, y))
    # y(t - 0.01) against y(t): ||y - yhat|| / ||y - mean|| = 2 sin(pi 0.01) for a sine
    assert late == pytest.approx(100.0 * (1.0 - 2.0 * math.sin(math.pi * 0.01)), abs=0.2)
    flat = Recording(t, np.zeros_like(t), t, np.ones_like(t))
    assert replay_fit(flat, old) == -math.inf


def test_a_device_model_no_kind_serves_is_named() -> None:
    assert kind_for("sm150", "k") is SERVO and kind_for("v90", "k") is DRIVE
    with pytest.raises(ConfigError, match="'devices.x.url' must be a device of a model"):
        kind_for("modbus", "devices.x.url")


@pytest.mark.parametrize("kind", KINDS)
def test_every_signal_stays_inside_its_amplitude_and_starts_and_ends_at_its_offset(
        kind: str) -> None:
    signal = Signal(kind, 0.4, 6.0, offset=0.1, seed=3)
    t = np.linspace(0.0, 6.0, 6001)
    v = signal.at(t)
    assert np.all(np.abs(v - 0.1) <= 0.4 + 1e-12)
    assert np.all(v[t < LEAD_S] == 0.1) and np.all(v[t > 6.0 - LEAD_S] == 0.1)
    assert np.ptp(v) > 0.3   # it does excite


BEFORE = "f39acdba60631bb3f40eaca7a97179228f30f55f71f4fc9922334e4dcc1c15ac"
"""SHA-256 of the (position, speed) reprs the servo model gave on the walk below before its
optional dynamics were added (drivers/models/servo.py of commit 6adaab9)."""


def test_the_servo_defaults_move_bit_for_bit_as_before() -> None:
    model = ServoModelOptions().servo_model(0.0)
    model = ServoModel(model.p, CENTRE_COUNTS, 0.0)
    rng = random.Random(5)
    t, goal, digest = 0.0, CENTRE_COUNTS, hashlib.sha256()
    for _ in range(400):
        t += rng.uniform(0.0005, 0.03)
        if rng.random() < 0.2:
            goal = CENTRE_COUNTS + rng.randint(-600, 600)
        model.advance(t, goal, torque_on=True, deadband=1)
        digest.update(repr((model.pos, model.vel)).encode())
    assert digest.hexdigest() == BEFORE


def test_the_servo_dead_time_delays_a_goal_and_the_backlash_lags_a_reversal() -> None:
    m = ServoModel(ServoParams(dead_time_s=0.015), CENTRE_COUNTS, 0.0)
    m.advance(0.0001, CENTRE_COUNTS, torque_on=True, deadband=1)       # holding, then a goal
    m.advance(0.0002, CENTRE_COUNTS + 500, torque_on=True, deadband=1)
    m.advance(0.0150, CENTRE_COUNTS + 500, torque_on=True, deadband=1)
    assert m.pos == CENTRE_COUNTS
    m.advance(0.03, CENTRE_COUNTS + 500, torque_on=True, deadband=1)
    assert m.pos > CENTRE_COUNTS
    play = ServoModel(ServoParams(backlash_rad=20 * COUNT), CENTRE_COUNTS, 0.0)
    play.advance(1.0, CENTRE_COUNTS + 300, torque_on=True, deadband=0)
    assert play.motor == CENTRE_COUNTS + 300 and play.pos == CENTRE_COUNTS + 290
    play.advance(1.005, CENTRE_COUNTS, torque_on=True, deadband=0)
    assert play.motor < CENTRE_COUNTS + 300 and play.pos == CENTRE_COUNTS + 290


def _run_drive(drive: V90Drive, steps: int, setpoint: float) -> list[float]:
    out = []
    for i in range(steps):
        drive.step(0.002, pd.STW1_RUN if i > 3 else pd.STW1_READY, setpoint if i > 10 else 0.0)
        out.append(drive.speed_rad_s)
    return out


def test_the_drive_dead_time_is_off_by_default_and_delays_the_setpoint_when_on() -> None:
    assert V90DriveOptions().v90_params() == V90Params()
    base = _run_drive(V90Drive(V90Params()), 100, 100.0)
    late = _run_drive(V90Drive(V90Params(dead_time_s=0.02)), 100, 100.0)
    first = next(i for i, v in enumerate(base) if v > 0.0)
    assert next(i for i, v in enumerate(late) if v > 0.0) == first + 10   # 20 ms of 2 ms scans
    assert late[first + 10:] [:50] == base[first:first + 50]
