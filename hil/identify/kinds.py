"""Model kinds as data: what ``hil identify`` fits for each device family. A kind names the
device models it serves (the drivers' ``model``), the signal it models, its parameters (unit,
bounds, how a first guess is taken from the data, the emulator key each becomes) and its
simulator; a package brings its own kind through the ``hil.model_kinds`` entry-point group
(a :class:`ModelKind` object), which :func:`kind_for` reads beside the built-in ones."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

import numpy as np

from drivers.models.servo import RAD_PER_COUNT
from drivers.models.v90 import RATED_SPEED_RAD_S
from hil.errors import ConfigError
from hil.identify import drive, servo

ENTRY_POINTS = "hil.model_kinds"
"""The entry-point group of a package's model kinds."""

Simulator = Callable[[Any, np.ndarray, np.ndarray, np.ndarray, float], np.ndarray]
"""``simulate(theta, t_sp, sp, t_out, y0) -> y``: the modelled feedback at ``t_out``."""


@dataclass(frozen=True)
class Parameter:
    """One fitted parameter: its name (with its unit's suffix), unit, bounds, meaning and
    whether the least-squares fit moves it (a non-smooth one, the dead band, is taken from the
    data and held; with a ``step``, its neighbours one step either side are tried after the
    fit and the best kept, the others refitted)."""

    name: str
    unit: str
    low: float
    high: float
    doc: str
    fitted: bool = True
    step: float = 0.0


@dataclass(frozen=True)
class ModelKind:
    """A device family's model: see the module's docstring. ``guess(t, sp, y)`` gives the
    first guess of every parameter from a recording; ``emulator(values, config)`` the emulator
    keys a profile sets (``config``: the recording's emulator options, for the constants a
    key is expressed in, such as the drive's rated speed)."""

    name: str
    models: tuple[str, ...]
    signal: str
    parameters: tuple[Parameter, ...]
    simulate: Simulator
    guess: Callable[[np.ndarray, np.ndarray, np.ndarray], list[float]]
    emulator: Callable[[Mapping[str, float], Mapping[str, Any]], dict[str, Any]]
    scan: tuple[str, ...] = ()
    """Parameters searched on a grid around the first guess before the least-squares fit
    (ones that trade against each other, such as the dead time and the acceleration)."""


def _first_motion_lag(t: np.ndarray, sp: np.ndarray, y: np.ndarray, noise: float) -> float:
    """The median time [s] from the start of a setpoint step to the feedback's first move
    beyond ``noise``, over the steps begun at rest (the setpoint and the feedback steady for
    the 5 samples before); 0 without any."""
    lags = []
    for i in np.flatnonzero(np.diff(sp) != 0.0) + 1:
        if i < 6 or np.ptp(sp[i - 6:i]) != 0.0 or np.ptp(y[i - 6:i]) > noise:
            continue
        later = np.flatnonzero(np.abs(y[i:] - y[i - 1]) > noise)
        if len(later):
            lags.append(t[i + later[0]] - t[i])
    return float(np.median(lags)) if lags else 0.0


NOISE_SIGMAS = 5.0
"""A feedback departs from rest when it moves more than this many of its noise's standard
deviations (:func:`noise_std`) from its last sample at rest: a sample's noise alone does so
about once in 2,500 samples (the difference of two samples: 3.5 of its deviations)."""


def noise_std(y: np.ndarray) -> float:
    """The white noise's standard deviation [y's unit] on a feedback ``y``, from its second
    differences, which a ramp and a slow lag leave near zero and a step's corners make rare
    outliers: 1.4826 times their median absolute deviation, over sqrt(6) (the second
    difference of white noise has six times its variance). 0 for a quantised feedback that
    is mostly still."""
    d2 = np.diff(y, 2)
    if d2.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


RATE_WINDOW_S = 0.02
"""The window of a slope, unless the noise asks for a longer one [s]."""


def _rate(t: np.ndarray, y: np.ndarray, window_s: float = RATE_WINDOW_S) -> np.ndarray:
    """The slope of ``y`` over ``window_s`` [s] (at least one sample), which the timing
    jitter of single exchanges does not inflate."""
    steps = window_s / max(float(np.median(np.diff(t))), 1e-6)
    k = max(1, math.ceil(steps - 1e-9))   # a whole number of steps, whatever its rounding
    dt = t[k:] - t[:-k]
    return (y[k:] - y[:-k]) / np.where(dt > 0.0, dt, np.inf)


def _servo_guess(t: np.ndarray, sp: np.ndarray, y: np.ndarray) -> list[float]:
    speed = float(np.max(np.abs(_rate(t, y))))
    return [_first_motion_lag(t, sp, y, 1.5 * RAD_PER_COUNT), max(speed, 0.1),
            20.0 * max(speed, 0.1), 20.0, dead_band(sp, y, RAD_PER_COUNT), 0.0]


def dead_band(sp: np.ndarray, y: np.ndarray, resolution: float) -> float:
    """The servo's dead band [rad] from a recording: the largest error of a new goal from the
    shaft at rest consistent with what moved it and what did not (one ``resolution`` [rad]
    below the smallest that moved it, at least the largest that did not), rounded to
    ``resolution``; 0 when no goal left the shaft still."""
    still_max, moved_min = 0.0, math.inf
    changes = np.flatnonzero(np.diff(sp) != 0.0) + 1
    bounds = [*changes.tolist(), len(sp)]
    for start, end in zip(bounds[:-1], bounds[1:], strict=True):
        if start < 3 or end - start < 3 or abs(y[start - 1] - y[start - 3]) > 0.5 * resolution:
            continue   # not at rest when the goal came
        rest = float(y[start - 1])
        error = abs(float(sp[start]) - rest)
        if bool(np.all(np.abs(y[start:end] - rest) <= 0.5 * resolution)):
            still_max = max(still_max, error)
        else:
            moved_min = min(moved_min, error)
    if still_max == 0.0:
        return 0.0
    band = round(still_max / resolution)
    if moved_min < math.inf:
        band = max(band, math.floor(moved_min / resolution + 1e-9) - 1)
    return band * resolution


def _servo_emulator(values: Mapping[str, float], config: Mapping[str, Any]) -> dict[str, Any]:
    return {"dead_time_s": values["dead_time_s"], "slew_rate_rad_s": values["max_speed_rad_s"],
            "acceleration_rad_s2": values["acceleration_rad_s2"],
            "position_gain_1_s": values["position_gain_1_s"],
            "deadband_counts": int(round(values["dead_band_rad"] / RAD_PER_COUNT)),
            "backlash_rad": values["backlash_rad"]}


RATE_NOISE = 0.05
"""The drive's acceleration is guessed from the feedback's slope over a window long enough
that the noise's share of the slope (its deviation, sqrt(2) sigma / window) is at most this
fraction of the slope over :data:`RATE_WINDOW_S`."""

LONGEST_RATE_WINDOW_S = 0.25
"""The longest window of that slope [s] (a ramp of the shipped V90 lasts 0.3 s)."""


def _drive_guess(t: np.ndarray, sp: np.ndarray, y: np.ndarray) -> list[float]:
    """Dead time, speed-loop time constant and ramp acceleration to start the fit from: the
    first move beyond the noise (at least 0.5 rad/s), 0.05 s, and the 99th percentile of the
    slope over a window the noise does not inflate (:data:`RATE_NOISE`). With the fixed
    0.5 rad/s and 20 ms, 1 rad/s of noise hid every step's rest and doubled the acceleration,
    and the fit ended in another minimum."""
    def steepest(window_s: float = RATE_WINDOW_S) -> float:
        return float(np.percentile(np.abs(_rate(t, y, window_s)), 99.0))

    sigma = noise_std(y)
    accel = steepest()
    if sigma > 0.0 and accel > 0.0:
        window = math.sqrt(2.0) * sigma / (RATE_NOISE * accel)
        if window > RATE_WINDOW_S:
            accel = steepest(min(window, LONGEST_RATE_WINDOW_S))
    noise = max(0.5, NOISE_SIGMAS * sigma)
    return [_first_motion_lag(t, sp, y, noise), 0.05, max(accel, 1.0)]


def _drive_emulator(values: Mapping[str, float], config: Mapping[str, Any]) -> dict[str, Any]:
    top = float(config.get("max_speed_rad_s") or RATED_SPEED_RAD_S)
    ramp = top / values["ramp_acceleration_rad_s2"]
    return {"dead_time_s": values["dead_time_s"],
            "speed_time_constant_s": values["speed_time_constant_s"],
            "ramp_up_s": ramp, "ramp_down_s": ramp}


SERVO = ModelKind(
    "servo", ("sm150",), "angle_rad", (
        Parameter("dead_time_s", "s", 0.0, 0.5, "delay before a new goal acts"),
        Parameter("max_speed_rad_s", "rad/s", 0.01, 100.0, "top speed"),
        Parameter("acceleration_rad_s2", "rad/s^2", 0.1, 1e5, "acceleration limit"),
        Parameter("position_gain_1_s", "1/s", 0.0, 1e3, "position loop gain"),
        Parameter("dead_band_rad", "rad", 0.0, 0.2, "error a shaft at rest does not correct",
                  fitted=False, step=RAD_PER_COUNT),
        Parameter("backlash_rad", "rad", 0.0, 0.2, "play between motor and shaft")),
    servo.simulate, _servo_guess, _servo_emulator, ("dead_time_s", "acceleration_rad_s2"))
"""The SM150's model (:mod:`hil.identify.servo`)."""

DRIVE = ModelKind(
    "drive", ("v90",), "speed_rad_s", (
        Parameter("dead_time_s", "s", 0.0, 0.5, "delay of the setpoint channel"),
        Parameter("speed_time_constant_s", "s", 1e-4, 5.0, "closed speed loop, first order"),
        Parameter("ramp_acceleration_rad_s2", "rad/s^2", 0.1, 1e5, "ramp-function generator")),
    drive.simulate, _drive_guess, _drive_emulator, ("dead_time_s", "speed_time_constant_s"))
"""The V90's model (:mod:`hil.identify.drive`)."""

BUILT_IN = (SERVO, DRIVE)


def kinds() -> tuple[ModelKind, ...]:
    """Every model kind: the built-in ones, then the installed packages'."""
    found = [ep.load() for ep in entry_points(group=ENTRY_POINTS)]
    return (*BUILT_IN, *(k for k in found if isinstance(k, ModelKind)))


def kind_for(model: str, key: str) -> ModelKind:
    """The model kind that serves device model ``model``; ConfigError on ``key`` if none."""
    every = kinds()
    for kind in every:
        if model in kind.models:
            return kind
    served = ", ".join(m for k in every for m in k.models)
    raise ConfigError(key, f"a device of a model a model kind serves ({served})", model)
