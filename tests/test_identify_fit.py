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
from hil.identify.fit import Recording, check_excitation, identify, nrmse_fit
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
