"""The pure helpers of ``hil identify`` on small hand-built inputs (milliseconds each): the
first-motion lag, the dead band, the windowed rate, the servo's and the drive's first guesses,
the model-kind lookup, and the excitation signals' shapes. Every expectation is worked out by
hand from the helper's documented meaning, not taken from its output."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

import hil.identify.kinds as kinds_module
from hil.errors import ConfigError
from hil.identify.kinds import (
    DRIVE,
    ENTRY_POINTS,
    LONGEST_RATE_WINDOW_S,
    NOISE_SIGMAS,
    RATE_NOISE,
    SERVO,
    _drive_guess,
    _first_motion_lag,
    _rate,
    _servo_guess,
    dead_band,
    kind_for,
    noise_std,
)
from hil.identify.signals import LEAD_S, Signal, delayed_changes

pytestmark = [pytest.mark.unit, pytest.mark.timeout(60)]

COUNT = 2.0 * math.pi / 4096
DT = 0.01
R = 0.25            # a dead-band resolution that is exact in binary: half of it is 0.125


def _series(n: int, changes: Sequence[tuple[int, float]], start: float = 0.0) -> np.ndarray:
    """``n`` samples at ``start``, taking each ``(index, value)`` from that index on."""
    out = np.full(n, start)
    for index, value in changes:
        out[index:] = value
    return out


def _lag(sp: np.ndarray, y: np.ndarray, noise: float) -> float:
    return _first_motion_lag(np.arange(len(sp)) * DT, sp, y, noise)


# --- _first_motion_lag ----------------------------------------------------------------------

@pytest.mark.parametrize("k", [1, 3, 7])
def test_the_lag_is_the_time_from_the_step_to_the_first_move(k: int) -> None:
    sp = _series(30, [(10, 1.0)])
    y = _series(30, [(10 + k, 2.5)], start=2.0)     # rests at 2.0, moves k samples after
    assert _lag(sp, y, 0.1) == pytest.approx(k * DT, abs=1e-12)


def test_rest_within_the_noise_counts_and_the_move_is_measured_from_the_last_sample() -> None:
    y = _series(30, [(8, 2.25), (9, 2.0), (12, 2.375), (13, 3.0)], start=2.0)
    # the rest wiggles by exactly the noise (not beyond it); 2.375 is beyond it from 2.0
    assert _lag(_series(30, [(10, 1.0)]), y, 0.25) == pytest.approx(2 * DT, abs=1e-12)


def test_a_move_of_exactly_the_noise_is_not_a_move() -> None:
    y = _series(30, [(11, 2.25), (14, 3.0)], start=2.0)
    assert _lag(_series(30, [(10, 1.0)]), y, 0.25) == pytest.approx(4 * DT, abs=1e-12)


def test_a_step_while_the_setpoint_was_still_changing_is_skipped() -> None:
    sp = _series(30, [(10, 1.0), (12, 2.0)])        # the second step is 2 samples after one
    y = _series(30, [(15, 1.0)])
    assert _lag(sp, y, 0.1) == pytest.approx(5 * DT, abs=1e-12)    # the first step's only


def test_a_step_while_the_feedback_still_moved_is_skipped_and_later_ones_still_count() -> None:
    sp = _series(40, [(10, 1.0), (30, 2.0)])
    y = np.concatenate([np.arange(10.0), _series(30, [(23, 12.0)], start=9.0)])
    assert _lag(sp, y, 0.1) == pytest.approx(3 * DT, abs=1e-12)


def test_the_rest_before_a_step_is_the_six_samples_before_it() -> None:
    # two steps 6 samples apart, the feedback unmoved between: both begun at rest
    sp = _series(30, [(10, 1.0), (16, 2.0)])
    y = _series(30, [(18, 1.0)])
    assert _lag(sp, y, 0.1) == pytest.approx(5 * DT, abs=1e-12)    # median of 8 and 2
    # a feedback settled 6 samples before the step is at rest
    sp = _series(30, [(20, 1.0)])
    y = _series(30, [(14, 0.5), (23, 1.0)])
    assert _lag(sp, y, 0.1) == pytest.approx(3 * DT, abs=1e-12)


def test_a_step_needs_six_samples_before_it() -> None:
    sp = _series(30, [(3, 1.0), (20, 2.0)])
    assert _lag(sp, _series(30, [(24, 1.0)]), 0.1) == pytest.approx(4 * DT, abs=1e-12)
    sp = _series(30, [(6, 1.0)])
    assert _lag(sp, _series(30, [(8, 1.0)]), 0.1) == pytest.approx(2 * DT, abs=1e-12)


def test_the_lag_is_zero_without_a_step_or_without_a_move() -> None:
    assert _lag(np.zeros(30), _series(30, [(12, 1.0)]), 0.1) == 0.0
    assert _lag(_series(30, [(10, 1.0)]), np.zeros(30), 0.1) == 0.0


# --- dead_band ------------------------------------------------------------------------------

def test_the_dead_band_lies_between_the_goals_that_left_the_shaft_still_and_those_that_moved_it(
) -> None:
    # a goal of 5 counts leaves the shaft still, one of 9 counts (from the same rest) moves it
    sp = np.array([0] * 5 + [5] * 6 + [9] * 6, dtype=float) * COUNT
    y = np.array([0] * 11 + [0, 0, 3, 6, 9, 9], dtype=float) * COUNT
    assert dead_band(sp, y, COUNT) == pytest.approx(8 * COUNT, rel=1e-12)
    # without a goal that moved it: the largest still one
    assert dead_band(sp[:11], y[:11], COUNT) == pytest.approx(5 * COUNT, rel=1e-12)
    # a still goal larger than a moving one: at least the largest still one
    sp = np.array([0] * 5 + [7] * 6 + [6] * 6, dtype=float) * COUNT
    y = np.array([0] * 11 + [0, 0, 3, 6, 6, 6], dtype=float) * COUNT
    assert dead_band(sp, y, COUNT) == pytest.approx(7 * COUNT, rel=1e-12)


def test_the_dead_band_is_rounded_to_the_resolution() -> None:
    sp = np.array([0] * 4 + [0.85] * 4)        # 3.4 resolutions
    assert dead_band(sp, np.zeros(8), R) == 0.75


@pytest.mark.parametrize(("sp", "y", "band"), [
    ([0, 0, 0.5, 0.5, 0.5, 0.5], [0] * 6, 0.0),               # goal at sample 2: no rest seen
    ([0, 0, 0, 0.5, 0.5, 0.5], [0] * 6, 0.5),                 # goal at sample 3: counts
    ([0] * 4 + [0.5] * 2 + [0] * 3, [0] * 9, 0.0),            # held 2 samples: skipped
    ([0] * 4 + [0.5] * 3, [0] * 7, 0.5),                      # held 3 samples: counts
    ([0] * 5 + [0.75] * 3, [0] * 4 + [0.25] * 4, 0.0),        # still moving when it came
    ([0] * 5 + [0.75] * 3 + [1.0] * 3, [0] * 4 + [0.25] * 7, 0.75),   # ... the next counts
    ([0] * 4 + [0.5] * 3, [0.25] + [0] * 6, 0.5),             # moved 3 samples before: rest
    ([0] * 4 + [0.625] * 4, [0, 0] + [0.125] * 6, 0.5),       # crept half a resolution: rest
    ([0] * 4 + [0.75] * 3, [0, 0, 0.125, 0, 0, 0, 0], 0.75),  # error from the last sample
    ([0] * 4 + [0.75] * 4, [0] * 4 + [0, 0.125, 0, 0], 0.75),  # half a resolution: still
    ([0] * 4 + [0.75] * 4, [0] * 4 + [0, 0.25, 0.5, 0.75], 0.0),   # only moving goals
])
def test_the_dead_band_counts_only_goals_that_came_to_a_shaft_at_rest(
        sp: list[float], y: list[float], band: float) -> None:
    assert dead_band(np.array(sp, dtype=float), np.array(y, dtype=float), R) == band


# --- _rate ----------------------------------------------------------------------------------

def test_the_rate_spans_the_window() -> None:
    t = np.arange(40) / 128.0                 # 0.02 s is 2.56 samples: a 3-sample window
    got = _rate(t, t**2)
    assert got == pytest.approx(2.0 * t[:-3] + 3.0 / 128.0, abs=1e-12)
    t = np.arange(10) * 0.25
    assert _rate(t, t**2 * 16.0, 0.5) == pytest.approx(8.0 * np.arange(8) + 8.0, abs=1e-12)


def test_a_window_of_a_whole_number_of_samples_spans_exactly_them() -> None:
    # the median step of 4000 samples 5 ms apart is 0.004999999999999893 s in floating point,
    # 20 ms over it 4.000000000000085 steps: still 4 samples, not 5
    t = np.arange(4000) * 0.005
    got = _rate(t, np.arange(4000.0) ** 2)
    assert len(got) == 3996
    assert got == pytest.approx((8.0 * np.arange(3996) + 16.0) / 0.02, rel=1e-9)


def test_the_rate_spans_at_least_one_sample_and_a_repeated_time_adds_no_slope() -> None:
    t = np.arange(10) * 0.25                  # the 0.02 s window is shorter than a sample
    y = np.arange(10.0) ** 2
    assert _rate(t, y) == pytest.approx(4.0 * (2.0 * np.arange(9) + 1.0), abs=1e-12)
    got = _rate(np.array([0.0, 0.25, 0.25, 0.5, 0.75]), np.arange(5.0))
    assert got.tolist() == [4.0, 0.0, 4.0, 4.0]


# --- the first guesses ----------------------------------------------------------------------

def test_the_servo_guess_of_a_still_shaft_takes_the_floors() -> None:
    t = np.arange(40) / 128.0
    sp = _series(40, [(10, 3 * COUNT)])
    got = _servo_guess(t, sp, np.zeros(40))
    assert got == pytest.approx([0.0, 0.1, 2.0, 20.0, 3 * COUNT, 0.0], rel=1e-9, abs=1e-15)


def test_the_servo_guess_of_a_moving_shaft() -> None:
    t = np.arange(60) / 128.0
    sp = _series(60, [(8, 3 * COUNT), (20, 50 * COUNT)])
    steps = np.clip(np.arange(60) - 21, 0, 25) * 2.0       # 2 counts a sample from 22 to 46
    y = steps * COUNT
    got = _servo_guess(t, sp, y)
    speed = 2 * COUNT * 128.0                               # pi/8 rad/s
    # first move beyond 1.5 counts at 22: 14 and 2 samples after the steps, median 8;
    # the 3-count goal left it still, the 50-count one moved it: 49 counts
    assert got == pytest.approx([8 / 128.0, speed, 20.0 * speed, 20.0, 49 * COUNT, 0.0],
                                rel=1e-9, abs=1e-15)


def test_the_drive_guess_takes_the_99th_percentile_of_the_acceleration() -> None:
    t = np.arange(120) * 0.25
    sp = _series(120, [(10, 100.0)])
    inc = np.zeros(119)
    inc[11:] = 0.375                          # 1.5 rad/s^2 from sample 12 on
    inc[99] = 2.5                             # one outlier of 10 rad/s^2, above 99 %
    y = np.concatenate([[0.0], np.cumsum(inc)])
    # the first move beyond 0.5 rad/s is 0.75 at sample 13: 3 samples after the step
    assert _drive_guess(t, sp, y) == pytest.approx([0.75, 0.05, 1.5], rel=1e-12)
    assert _drive_guess(t, sp, np.zeros(120)) == [0.0, 0.05, 1.0]


def _alternating(n: int, e: float = 1.0) -> np.ndarray:
    """+e, -e, +e ... : a noise whose second differences are +-4e, median 0 (n even), so
    noise_std reads 1.4826 * 4e / sqrt(6)."""
    return e * (1.0 - 2.0 * (np.arange(n) % 2))


SIGMA_ALT = 1.4826 * 4.0 / math.sqrt(6.0)      # noise_std of _alternating(n, 1.0)


def test_noise_std_reads_white_noise_through_ramps_curves_and_steps() -> None:
    n, sigma = 20000, 0.7
    t = np.arange(n) * 0.005
    smooth = 3.0 * t + 0.4 * t**2 + 25.0 * (t > 40.0)   # a curve's d2 is a constant, not 0
    noise = sigma * np.random.default_rng(11).standard_normal(n)
    assert noise_std(smooth + noise) == pytest.approx(sigma, rel=0.03)
    assert noise_std(smooth + 2.0 * noise) == pytest.approx(2.0 * sigma, rel=0.03)
    # a steep curve: every second difference 2 c dt^2 = 5, three noise deviations (its median
    # taken off before the deviation)
    assert noise_std(1e5 * t**2 + noise) == pytest.approx(sigma, rel=0.03)
    assert noise_std(_alternating(100)) == pytest.approx(SIGMA_ALT, rel=1e-12)


def test_noise_std_of_a_quantised_still_feedback_or_of_two_samples_is_zero() -> None:
    assert noise_std(_series(200, [(50, 3 * COUNT), (120, 4 * COUNT)])) == 0.0
    assert noise_std(np.array([1.0, 5.0])) == 0.0


def test_the_drive_guess_finds_the_first_move_beyond_the_noise() -> None:
    # a step at rest answered by a jump 7 samples later, on +-1 rad/s of noise: the rest
    # wiggles by 2, beyond the 0.5 rad/s floor, so without the noise's threshold (5 sigma,
    # 12.1 rad/s) no step would be at rest
    t, sp = np.arange(64) * DT, _series(64, [(20, 100.0)])
    threshold = NOISE_SIGMAS * SIGMA_ALT
    assert 11.0 < threshold < 12.5
    # a jump of 9 moves the feedback at most 11 from the last rest sample: within 5 sigma,
    # beyond 4 sigma (9.7)
    for jump, lag in ((20.0, 7 * DT), (9.0, 0.0)):
        y = _series(64, [(27, jump)]) + _alternating(64)
        assert _drive_guess(t, sp, y)[0] == pytest.approx(lag, abs=1e-12), jump


def test_the_drive_guess_takes_the_acceleration_over_a_window_the_noise_does_not_inflate(
) -> None:
    dt = 1.0 / 128.0
    t, sp = np.arange(256) * dt, np.zeros(256)
    # a ramp of 200 rad/s^2 with +-1 rad/s of noise: over 20 ms (3 samples, odd) the slopes
    # are 200 +- 2/(3 dt), 99th percentile 285.33; the window that makes the noise's share
    # 5 % of it is sqrt(2) sigma / (0.05 * 285.33) = 0.2400 s, 31 samples: 200 + 2/(31 dt)
    first = 200.0 + 2.0 / (3 * dt)
    window = math.sqrt(2.0) * SIGMA_ALT / (RATE_NOISE * first)
    assert math.ceil(window / dt) == 31 and window < LONGEST_RATE_WINDOW_S
    got = _drive_guess(t, sp, 200.0 * t + _alternating(256))
    assert got == pytest.approx([0.0, 0.05, 200.0 + 2.0 / (31 * dt)], rel=1e-12)
    # 0.1 rad/s of noise: 5 samples (odd), 0.0328 s, longer than the 20 ms already taken
    got = _drive_guess(t, sp, 200.0 * t + _alternating(256, 0.1))
    assert got[2] == pytest.approx(200.0 + 0.2 / (5 * dt), rel=1e-12)
    # 0.01 rad/s: 3.4 ms would do, but the window is never shorter than the 20 ms taken first
    got = _drive_guess(t, sp, 200.0 * t + _alternating(256, 0.01))
    assert got[2] == pytest.approx(200.0 + 0.02 / (3 * dt), rel=1e-12)
    # a drive at rest with noise whose slopes over 20 ms all cancel (2 samples at 100 Hz):
    # no acceleration to widen the window from, the floor of 1 rad/s^2
    still = _drive_guess(np.arange(256) * 0.01, sp, 7.0 + _alternating(256))
    assert still == [0.0, 0.05, 1.0]
    # 12 rad/s^2: the window would be 0.70 s (91 samples, odd: 12 + 2/(91 dt)); the longest,
    # 0.25 s, is 32 samples (even: the noise cancels)
    got = _drive_guess(t, sp, 12.0 * t + _alternating(256))
    assert got[2] == pytest.approx(12.0, rel=1e-12)


def test_the_drive_guess_is_the_99th_percentile_of_the_widened_slope_on_gaussian_noise(
) -> None:
    """On a ramp of a rad/s^2 with white noise sigma, a slope over k samples is a plus a
    normal deviate of sqrt(2) sigma / (k dt): its 99th percentile is a + 2.326 of those (the
    100th, the largest of 4000, would be about 3.7)."""
    dt, a, sigma = 0.005, 200.0, 2.0
    t = np.arange(4000) * dt
    y = a * t + sigma * np.random.default_rng(3).standard_normal(len(t))

    def p99(k: int) -> float:
        return a + 2.326 * math.sqrt(2.0) * sigma / (k * dt)

    first = p99(4)                       # 20 ms is 4 samples (not 5: 0.02 / 0.005 > 4.0)
    k = math.ceil(math.sqrt(2.0) * sigma / (RATE_NOISE * first) / dt)
    assert 20 <= k <= 24                                   # ~0.107 s
    got = _drive_guess(t, np.zeros(len(t)), y)[2]
    assert got == pytest.approx(p99(k), rel=0.04)          # the 100th: ~+13 %


# --- kind_for -------------------------------------------------------------------------------

def test_kind_for_finds_the_built_in_kinds() -> None:
    assert kind_for("sm150", "devices.arm.model") is SERVO
    assert kind_for("v90", "devices.axis.model") is DRIVE


class _EntryPoint:
    def __init__(self, value: object) -> None:
        self.value = value

    def load(self) -> object:
        return self.value


def test_kind_for_reads_the_packages_kinds_and_names_the_served_models(
        monkeypatch: pytest.MonkeyPatch) -> None:
    extra = replace(DRIVE, name="pump", models=("p1", "p2"))

    def entry_points(*, group: str) -> list[Any]:
        return [_EntryPoint(extra), _EntryPoint("not a kind")] if group == ENTRY_POINTS else []

    monkeypatch.setattr(kinds_module, "entry_points", entry_points)
    assert kind_for("p2", "devices.pump.model") is extra
    with pytest.raises(ConfigError) as caught:
        kind_for("xyz", "devices.pump.model")
    assert caught.value.key == "devices.pump.model"
    assert caught.value.got == "xyz"
    assert str(caught.value) == ("'devices.pump.model' must be a device of a model a model "
                                 "kind serves (sm150, v90, p1, p2), got 'xyz'")


# --- the signals ----------------------------------------------------------------------------

def test_an_unknown_signal_kind_is_refused_with_the_known_ones() -> None:
    with pytest.raises(ValueError) as caught:
        Signal("sine", 1.0, 4.0)
    assert str(caught.value) == ("signal kind 'sine' is not one of steps, prbs, chirp, "
                                 "multisine")


def test_a_signal_is_its_offset_outside_the_active_part() -> None:
    s = Signal("prbs", 2.0, 4.0, offset=10.0, hold_s=0.5)     # active from 0.5 to 3.5 s
    assert s.at(np.array([-5.0, 0.0, 0.49, 3.5, 3.9, 4.0])).tolist() == [10.0] * 6
    inside = s.at(np.array([0.5, 1.0, 3.0, 3.49]))
    assert set(inside.tolist()) <= {8.0, 12.0}


def test_prbs_switches_only_at_multiples_of_its_bit_between_plus_and_minus_amplitude() -> None:
    s = Signal("prbs", 3.0, 101.0, hold_s=0.5)                # bits of 0.125 s, 800 of them
    t = np.arange(0, 101 * 64 + 1) / 64.0                      # 8 samples a bit, to the end
    x = s.at(t)
    active = (t >= LEAD_S) & (t < 101.0 - LEAD_S)
    assert set(x[active].tolist()) == {-3.0, 3.0}
    assert set(x[~active].tolist()) == {0.0}
    switches = np.flatnonzero(np.diff(x[active]) != 0.0) + 1  # sample indices from 0.5 s
    assert np.all(switches % 8 == 0)
    assert np.min(np.diff(switches)) == 8                     # a bit lasts 0.125 s
    assert switches[-1] >= 8 * 700                            # it keeps switching to the end


def test_prbs_last_bit_is_a_bit_of_its_own() -> None:
    # over several seeds, some sequence switches at the start of its last bit (2.875 s)
    last = [Signal("prbs", 1.0, 4.0, hold_s=0.5, seed=seed).at(np.array([3.374, 3.376]))
            for seed in range(1, 13)]
    assert any(pair[0] != pair[1] for pair in last)


def test_a_signal_is_reproducible_from_its_seed() -> None:
    t = np.arange(0.0, 10.0, 0.05)
    for kind in ("steps", "prbs"):
        first = Signal(kind, 1.0, 10.0, seed=5).at(t)
        assert np.array_equal(first, Signal(kind, 1.0, 10.0, seed=5).at(t))
        assert not np.array_equal(first, Signal(kind, 1.0, 10.0, seed=6).at(t))


def _levels(s: Signal, holds: int) -> np.ndarray:
    """The level of each hold, checking it holds for the whole hold (4 samples a hold)."""
    t = LEAD_S + np.arange(holds * 4) * (s.hold_s / 4.0)
    x = s.at(t).reshape(holds, 4)
    assert np.all(x == x[:, :1])
    return x[:, 0]


def test_steps_hold_each_level_for_their_hold_and_change_level_at_every_hold() -> None:
    s = Signal("steps", 4.0, 1001.0, hold_s=0.5)               # 2000 holds
    levels = _levels(s, 2000)
    assert np.all(np.abs(levels) <= 4.0)
    step = np.diff(np.concatenate([[0.0], levels]))
    drawn = np.abs(levels) < 4.0                              # not cut at the rail
    assert np.all(np.abs(step[drawn]) >= 0.04 * (1 - 1e-12))  # a hundredth of the amplitude
    assert np.min(np.abs(step[drawn])) < 0.08                 # ... and draws reach it
    assert np.max(np.abs(step)) <= 8.0
    # the direction is drawn: small steps go either way where the other way fits too
    before = np.concatenate([[0.0], levels[:-1]])
    small = np.abs(step) < 0.08
    assert np.any(small & (step > 0) & (before - step >= -4.0))
    assert np.any(small & (step < 0) & (before - step <= 4.0))


def test_steps_are_at_least_the_given_small_size() -> None:
    s = Signal("steps", 1.0, 1001.0, hold_s=0.5, small=0.5)
    levels = _levels(s, 2000)
    step = np.diff(np.concatenate([[0.0], levels]))
    drawn = np.abs(levels) < 1.0              # a step cut at the rail may be shorter
    assert np.all(np.abs(step[drawn]) >= 0.5)
    assert np.min(np.abs(step[drawn])) < 0.55


def test_the_chirp_sweeps_its_frequency_exponentially_from_a_tenth_of_a_hertz() -> None:
    # active 3 s, 0.1 -> 0.8 Hz: the frequency doubles every second, f = 0.1 * 2**tau, so the
    # phase is 2 pi * 0.1 * (2**tau - 1) / ln 2
    s = Signal("chirp", 2.0, 4.0, offset=1.0, f_max_hz=0.8)
    tau = np.array([0.0, 0.3, 1.0, 1.7, 2.0, 2.5, 2.99])
    phase = 2.0 * math.pi * 0.1 * (2.0**tau - 1.0) / math.log(2.0)
    assert s.at(LEAD_S + tau) == pytest.approx(1.0 + 2.0 * np.sin(phase), abs=1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                       # no overflow far past the end
        assert s.at(np.array([2000.0, 1e6])).tolist() == [1.0, 1.0]


def test_the_multisine_is_eight_schroeder_phased_sines_from_a_tenth_of_a_hertz() -> None:
    # 0.1 .. 0.8 Hz: 0.1 Hz apart, each of 1.6/8 of the amplitude, phase -pi k (k-1) / 8
    s = Signal("multisine", 2.0, 11.0, f_max_hz=0.8)
    tau = np.arange(1000) / 100.0                             # the 10 s active part
    x = s.at(LEAD_S + tau)
    assert np.max(np.abs(x)) < 2.0                            # not clipped
    spectrum = np.fft.rfft(x) * 2.0 / len(x)                  # bin m is 0.1 m Hz
    k = np.arange(1, 9)
    expected = 0.4 * -1j * np.exp(-1j * math.pi * k * (k - 1) / 8)
    assert spectrum[1:9] == pytest.approx(expected, abs=1e-9)
    assert np.max(np.abs(np.delete(spectrum, k))) < 1e-9


def test_delayed_changes_are_the_setpoint_changes_shifted_by_the_dead_time() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    sp = np.array([0.0, 0.0, 1.0, 1.0, 3.0, 3.0])
    assert delayed_changes(t, sp, 0.25) == ([0.25, 2.25, 4.25], [0.0, 1.0, 3.0])
