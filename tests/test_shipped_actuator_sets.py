"""The shipped bench configs with actuator sets other than the paper's, as a user runs them
(``hil run`` in a subprocess, every device an emulator behind its real transport): each runs
10 s and converges, records one setpoint and one feedback column per declared actuator with its
unit, and leaves every actuator safe on Ctrl-C, on a killed device and on a controller fault."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bench_fakes import wait_for_ticks

from hil.data.parquet_ticks import read_parquet_ticks
from hil.data.rundir import read_events, read_json
from hil.tick import actuators_in

pytestmark = [pytest.mark.bench, pytest.mark.realtime]  # runs that must keep their rate

ROOT = Path(__file__).resolve().parents[1]
HIL = str(Path(sys.executable).with_name("hil"))

SETS: dict[str, dict[str, Any]] = {
    "v90_sm150_tunnel.yaml": {
        "columns": [("propeller_speed_sp_rad_s", "rad/s"), ("propeller_speed_rad_s", "rad/s"),
                    ("rudder_angle_sp_rad", "rad"), ("rudder_angle_rad", "rad"),
                    ("bow_speed_sp_rad_s", "rad/s"), ("bow_speed_rad_s", "rad/s")],
        "devices": {"propeller", "rudder", "bow"}, "sway": True,
        "emulators": {"emulator:propeller", "emulator:rudder", "emulator:bow"},
        "killed": ("bow", "kill_emulator")},
    # both drives behind one soft-PLC: killing its process would take both; the killed device
    # is one drive that faults (F7900, motor blocked) while the other runs on
    "v90x2_s7.yaml": {
        "columns": [("port_speed_sp_rad_s", "rad/s"), ("port_speed_rad_s", "rad/s"),
                    ("starboard_speed_sp_rad_s", "rad/s"), ("starboard_speed_rad_s", "rad/s")],
        "devices": {"port", "starboard"}, "sway": False,
        "emulators": {"emulator:port+starboard"},   # one soft-PLC, its CPU counted once
        "killed": ("port", "drive_fault:code=7900")},
}
"""Each shipped config: its actuators' columns in row order, its devices, whether it records a
sway force, the device the kill test takes out and how."""


def _env() -> dict[str, str]:
    """The environment of ``hil run``: the tests' plug-in fakes importable (a controller that
    raises at tick 100)."""
    path = os.pathsep.join(filter(None, (str(ROOT / "tests"), os.environ.get("PYTHONPATH"))))
    return {**os.environ, "PYTHONPATH": path}


def _command(config: str, out: Path, *extra: str) -> list[str]:
    return [HIL, "run", str(ROOT / "bench_configs" / config), "--out", str(out), "--no-live",
            "--no-figures", *extra]


def _safe_devices(out: Path) -> dict[str, bool]:
    """Each device's safe-state outcome: whether it settled (stopped, centred)."""
    return {e["device"]: bool(e["settled"]) for e in read_events(out / "events.jsonl")
            if e["kind"] == "safe_state"}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("config", sorted(SETS))
def test_a_shipped_set_runs_10_s_converges_and_records_its_actuators(
        config: str, tmp_path: Path) -> None:
    expected = SETS[config]
    done = subprocess.run(_command(config, tmp_path, "--duration", "10"), capture_output=True,
                          text=True, timeout=100, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    columns, units, _ = read_parquet_ticks(tmp_path / "ticks.parquet")
    names = list(columns)
    found = [c for pair in actuators_in(names) for c in (pair.setpoint, pair.feedback)]
    assert [(n, units[n]) for n in found] == expected["columns"]
    assert ("tau_v" in names) == expected["sway"]
    assert len(columns["tick"]) == 1000
    distance = np.hypot(columns["x_e"], columns["y_e"])
    assert distance[0] > 8.0 and np.max(distance[columns["t"] >= 9.0]) < 0.5 * distance[0]
    metrics = read_json(tmp_path / "metrics.json")
    assert set(metrics["actuators"]) == {c.split("_")[0] for c, _ in expected["columns"]}
    assert set(metrics["devices"]) == expected["devices"]
    assert {k for k in metrics["cpu_s"] if k.startswith("emulator:")} == expected["emulators"]
    assert _safe_devices(tmp_path) == dict.fromkeys(expected["devices"], True)


@pytest.mark.timeout(90)
@pytest.mark.parametrize("config", sorted(SETS))
def test_ctrl_c_leaves_every_actuator_of_a_shipped_set_safe(config: str, tmp_path: Path) -> None:
    process = subprocess.Popen(_command(config, tmp_path, "--duration", "30"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               cwd=ROOT)
    try:
        assert wait_for_ticks(tmp_path, 100, lambda: process.poll() is None) is not None
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 130, err
    assert _safe_devices(tmp_path) == dict.fromkeys(SETS[config]["devices"], True)


@pytest.mark.timeout(90)
@pytest.mark.parametrize("config", sorted(SETS))
def test_a_killed_device_stops_a_shipped_set_with_the_others_safe(
        config: str, tmp_path: Path) -> None:
    killed, how = SETS[config]["killed"]
    kind, _, params = how.partition(":")
    spec = f"{killed}:{kind}@t=0.5" + (f":{params}" if params else "")
    done = subprocess.run(_command(config, tmp_path, "--duration", "3", "--fault", spec),
                          capture_output=True, text=True, timeout=80, cwd=ROOT)
    assert done.returncode == 3, done.stderr
    assert killed in done.stderr.splitlines()[-1], done.stderr
    others = SETS[config]["devices"] - {killed}
    safe = _safe_devices(tmp_path)
    assert {name: safe.get(name) for name in others} == dict.fromkeys(others, True)


@pytest.mark.timeout(90)
@pytest.mark.parametrize("config", sorted(SETS))
def test_a_controller_fault_stops_a_shipped_set_safely(config: str, tmp_path: Path) -> None:
    name = "plugin_fakes:RaisesAtTick100"
    done = subprocess.run(_command(config, tmp_path, "--duration", "3", "--controller", name),
                          capture_output=True, text=True, timeout=80, cwd=ROOT, env=_env())
    assert done.returncode == 4, done.stderr
    assert f"controller {name} raised RuntimeError at tick 100" in done.stderr, done.stderr
    assert _safe_devices(tmp_path) == dict.fromkeys(SETS[config]["devices"], True)
    assert read_json(tmp_path / "metrics.json")["ticks"] == 100
