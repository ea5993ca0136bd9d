"""A vehicle's actuators as declared roles, end to end on the bench's processes: a set that no
shipped config has (two thrusters and a fin of a kind from another package, through its
``hil.actuators`` entry point), declared only here, runs with no change to hil; every column,
force and metric follows from the list."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bench_fakes import ENTRY_POINTS
from conftest import RegisterEntryPoint

from hil.bench.layout import actuator_set
from hil.bench.runner import RunOptions, run_bench
from hil.config.checks import validate
from hil.config.loader import Config, resolve
from hil.data.parquet_ticks import read_parquet_ticks
from hil.data.rundir import read_events, read_json
from plant.actuator_registry import GROUP

pytestmark = pytest.mark.bench


@pytest.fixture(autouse=True)
def plugins(entry_points: RegisterEntryPoint) -> None:
    """The lag device and the force fin, registered as packages outside hil register them."""
    for group, name, target in ENTRY_POINTS:
        entry_points(group, name, target)
    entry_points(GROUP, "force_fin", "actuator_fakes:ForceFin")


def _catamaran(duration_s: float) -> Config:
    return resolve({
        "duration_s": duration_s, "controller": {"rate_hz": 100.0},
        "actuators": [
            {"name": "port", "kind": "propeller", "y_m": -0.5},
            {"name": "starboard", "kind": "propeller", "y_m": 0.5},
            {"name": "fin", "kind": "force_fin", "x_m": 1.0, "device": "fin_servo",
             "params": {"newton_per_unit": 50.0}}],
        "devices": {"port": {"url": "lag://speed_rad_s?tau=0.05"},
                    "starboard": {"url": "lag://speed_rad_s?tau=0.05"},
                    "fin_servo": {"url": "lag://command?tau=0.02"}},
        "bench": {"realtime": {"controller_fifo_priority": 0}}})


@pytest.mark.timeout(60)
def test_a_set_declared_only_in_a_config_runs_with_its_columns_forces_and_metrics(
        tmp_path: Path) -> None:
    config = _catamaran(2.0)
    code = run_bench(config, RunOptions(out=str(tmp_path), no_live=True, no_figures=True,
                                        faults=validate(config)))
    assert code == 0
    columns, units, _ = read_parquet_ticks(tmp_path / "ticks.parquet")
    names = list(columns)
    # one setpoint and one feedback column per actuator, with its kind's unit, in order
    assert names[names.index("tau_v"):] == [
        "tau_v", "port_speed_sp_rad_s", "port_speed_rad_s", "starboard_speed_sp_rad_s",
        "starboard_speed_rad_s", "fin_command_sp", "fin_command", "lateness_us",
        "port_latency_us", "starboard_latency_us", "fin_servo_latency_us", "exchange_us"]
    assert units["port_speed_rad_s"] == "rad/s" and units["fin_command"] == "1"
    assert units["tau_v"] == "N"
    built = actuator_set(config)
    feedback = np.column_stack([columns[c] for c in (
        "port_speed_rad_s", "starboard_speed_rad_s", "fin_command")])
    setpoints = np.column_stack([columns[c] for c in (
        "port_speed_sp_rad_s", "starboard_speed_sp_rad_s", "fin_command_sp")])
    for k, actuator in enumerate(built):  # the allocation kept every setpoint in its limits
        assert actuator.setpoint_min <= setpoints[:, k].min()
        assert setpoints[:, k].max() <= actuator.setpoint_max
    assert np.ptp(setpoints[:, 0] - setpoints[:, 1]) > 1.0  # yaw by differential thrust
    assert np.ptp(setpoints[:, 2]) > 0.01                   # and the fin
    # the plant applied the sum of the actuators' forces of what the devices reported a
    # tick or a few before (zero-order hold; these kinds' forces do not depend on u)
    applied = np.column_stack([columns[c] for c in ("tau_u", "tau_v", "tau_r")])
    matched = 0
    for k in range(5, len(applied)):
        candidates = {built.forces(feedback[j], 0.0) for j in range(k - 4, k)}
        matched += tuple(applied[k]) in candidates
    assert matched >= 0.95 * (len(applied) - 5)
    assert np.max(np.abs(columns["tau_v"])) > 0.1  # the fin's sideways force reached the plant
    metrics = read_json(tmp_path / "metrics.json")
    fin = metrics["actuators"]["fin"]
    assert (fin["kind"], fin["device"], fin["unit"], fin["limits"]) == (
        "force_fin", "fin_servo", "1", [-1.0, 1.0])
    assert fin["setpoint_max"] == pytest.approx(float(setpoints[:, 2].max()))
    assert fin["feedback_min"] == pytest.approx(float(feedback[:, 2].min()))
    assert set(metrics["actuators"]) == {"port", "starboard", "fin"}
    # every device got its safe state at the end
    safe = {e["device"] for e in read_events(tmp_path / "events.jsonl")
            if e["kind"] == "safe_state_sent"}
    assert safe == {"port", "starboard", "fin_servo"}
