"""Sensor noise, delay and update rate on the bench (``plant.sensors``, the simulation's model
applied by the plant process): short real-time runs on the emulated V90/S7-1200 and SM150.

The plant runs at the control rate here (``bench.plant_rate_hz=100``), so each control tick
reads the plant step just published (or the one before): the rows' measured states are then
the sensor's samples of consecutive plant steps, comparable between two runs."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from hil.bench.runner import RunOptions, run_bench
from hil.config.checks import validate
from hil.config.loader import load_config
from hil.data.rundir import read_json, read_ticks, ticks_path
from hil.tick import MEASURED, VEHICLE

pytestmark = pytest.mark.bench

CONFIG = Path(__file__).resolve().parents[1] / "bench_configs" / "v90_sm150.yaml"

SIGMAS = {"x": 0.1, "y": 0.2, "psi": 0.01, "u": 0.02, "v": 0.03, "r": 0.005}
"""The configured noise standard deviations [m, m, rad, m/s, m/s, rad/s]."""
NOISE = [f"plant.sensors.noise_{name}_{unit}={SIGMAS[name]}" for name, unit in (
    ("x", "m"), ("y", "m"), ("psi", "rad"), ("u", "m_s"), ("v", "m_s"), ("r", "rad_s"))]


def _bench(out: Path, duration_s: float, *overrides: str) -> dict[str, np.ndarray]:
    """What ``hil run`` does with the bench config and ``overrides``; the run's tick table."""
    config = load_config(CONFIG, ["bench.plant_rate_hz=100", *overrides],
                         flags=[f"duration_s={duration_s}"])   # as --duration
    code = run_bench(config, RunOptions(out=str(out), no_live=True, no_figures=True,
                                        faults=validate(config)))
    assert code == 0, read_json(out / "metrics.json").get("reason")
    return read_ticks(ticks_path(out))


def _errors(ticks: dict[str, np.ndarray]) -> np.ndarray:
    """The measurement error of every tick, one column per channel (measured - true)."""
    return np.column_stack([ticks[f"{name}_meas"] - ticks[name] for name in VEHICLE])


RATE_HZ = 100.0
"""The control rate and, here, the plant's (``bench.plant_rate_hz=100``) [Hz]."""


def _seeded_noise(seed: int, steps: int) -> np.ndarray:
    """The sensor noise of plant steps 0 .. steps - 1 as docs/config.md's ``plant.sensors``
    defines it, drawn here with numpy alone: one standard-normal row per plant step from
    ``default_rng(seed)``, times the channels' standard deviations."""
    return (np.random.default_rng(seed).standard_normal((steps, len(VEHICLE)))
            * np.array([SIGMAS[name] for name in VEHICLE]))


def _rows_of_the_seed(ticks: dict[str, np.ndarray], seed: int, tol: float = 1e-9) -> float:
    """The fraction of the rows whose measurement error is the seeded noise of a plant step
    near the row's own: the control tick at cycle c reads the step the plant published last
    (c, or c - 1 when the plant had not yet published c; c - 2 after a late plant step)."""
    errors = _errors(ticks)
    cycles = np.rint(ticks["t"] * RATE_HZ).astype(int)
    noise = _seeded_noise(seed, int(cycles.max()) + 2)
    found = [np.any(np.max(np.abs(noise[max(0, c - 3):c + 2] - e), axis=1) < tol)
             for e, c in zip(errors, cycles, strict=True)]
    return float(np.mean(found))


@pytest.fixture(scope="module")
def noisy(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, dict]]:
    out = tmp_path_factory.mktemp("sensors") / "seed7"
    yield out, _bench(out, 3.0, *NOISE, "plant.sensors.seed=7")


@pytest.mark.timeout(120)
def test_the_rows_record_the_true_and_the_measured_state_with_the_configured_noise(
        noisy: tuple[Path, dict[str, np.ndarray]]) -> None:
    _, ticks = noisy
    names = list(ticks)
    assert names.index("d_r") + 1 == names.index(MEASURED[0])  # as in a simulation's row
    assert names[names.index(MEASURED[0]):][:6] == list(MEASURED)
    errors = _errors(ticks)
    n = len(errors)
    assert n == 300
    for i, name in enumerate(VEHICLE):
        sigma = SIGMAS[name]
        assert errors[:, i].std() == pytest.approx(sigma, rel=0.25), name   # ~5 std errors
        assert abs(errors[:, i].mean()) < 5 * sigma / math.sqrt(n), name
    assert abs(np.corrcoef(errors[:, 0], errors[:, 1])[0, 1]) < 0.25  # channels independent


@pytest.mark.timeout(120)
def test_the_esos_stay_bounded_and_the_metrics_are_of_the_true_state(
        noisy: tuple[Path, dict[str, np.ndarray]]) -> None:
    out, ticks = noisy
    # the ESOs see the noise and stay bounded. On the bench each also sees the inputs the
    # actuators did not follow (the law's tau against the one the reported speed and angle
    # give; ~4 rad/s^2 on r in the first seconds even with exact sensors): bounded by the true
    # disturbance's range plus the whole input range over the mass, + 1
    config = load_config(CONFIG)
    vehicle, limits = config.scenario.plant.vehicle, config.scenario.limits
    unmodelled = {"u": (limits.tau_u_max - limits.tau_u_min) / vehicle.m_u, "v": 0.0,
                  "r": (limits.tau_r_max - limits.tau_r_min) / vehicle.m_r}
    for ch in ("u", "v", "r"):
        d, d_hat = ticks[f"d_{ch}"], ticks[f"d_{ch}_hat"]
        assert np.all(np.isfinite(d_hat))
        bound = np.max(np.abs(d)) + unmodelled[ch] + 1.0
        assert np.max(np.abs(d_hat[50:])) < bound, (ch, np.max(np.abs(d_hat[50:])), bound)
    metrics = read_json(out / "metrics.json")
    assert metrics["mse_window_ticks"] == len(ticks["t"])  # the whole (short) run
    y_e_true = (-np.sin(ticks["psi_F"]) * (ticks["x"] - ticks["x_F"])
                + np.cos(ticks["psi_F"]) * (ticks["y"] - ticks["y_F"]))
    assert metrics["mse_y"] == pytest.approx(float(np.mean(y_e_true ** 2)), rel=1e-9)
    # the recorded y_e is the controller's: of the measured state it steered on
    y_e_measured = (-np.sin(ticks["psi_F"]) * (ticks["x_meas"] - ticks["x_F"])
                    + np.cos(ticks["psi_F"]) * (ticks["y_meas"] - ticks["y_F"]))
    assert np.allclose(ticks["y_e"], y_e_measured, rtol=0, atol=1e-9)
    assert not np.allclose(y_e_true, ticks["y_e"], rtol=0, atol=1e-3)


@pytest.mark.timeout(120)
def test_the_same_seed_gives_the_same_measurement_errors_another_seed_others(
        noisy: tuple[Path, dict[str, np.ndarray]], tmp_path: Path) -> None:
    """A real-time run does not repeat its true states, but the sensor's error at each plant
    step is the seed's: every row's error is its seed's noise at the plant step it read, in
    a second run of the seed as in the first; another seed's rows are none of them. (Compared
    step by step, not run against run: two runs read different steps wherever the plant and
    the controller, due at the same instants, raced.)"""
    again = _bench(tmp_path / "again", 1.0, *NOISE, "plant.sensors.seed=7")
    other = _bench(tmp_path / "other", 1.0, *NOISE, "plant.sensors.seed=8")
    assert _rows_of_the_seed(noisy[1], 7) == 1.0
    assert _rows_of_the_seed(again, 7) == 1.0
    assert _rows_of_the_seed(other, 8) == 1.0
    assert _rows_of_the_seed(other, 7) == 0.0


@pytest.mark.timeout(120)
def test_delay_and_update_rate_are_in_plant_time(tmp_path: Path) -> None:
    """20 Hz, 50 ms late, no noise: the measured pose holds for 5 ticks, and each new sample
    is exactly the true state of 5 plant steps (5 ticks) before."""
    ticks = _bench(tmp_path / "slow", 1.5, "plant.sensors.rate_hz=20",
                   "plant.sensors.delay_s=0.05")
    x, x_meas = ticks["x"], ticks["x_meas"]
    changed = np.flatnonzero(np.diff(x_meas) != 0.0) + 1
    assert 26 <= len(changed) <= 31  # 1.5 s at 20 Hz
    assert np.median(np.diff(changed)) == 5
    late = changed[changed >= 5]
    assert np.mean(x_meas[late] == x[late - 5]) >= 0.8, (x_meas[late], x[late - 5])
    assert np.mean(x_meas[late] == x[late]) == 0.0
