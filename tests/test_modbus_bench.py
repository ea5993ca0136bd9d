"""The two Modbus bench configs as real-time runs on their emulators, and the V90 PTI's own
telegram monitoring stopping the propeller when every hil process is killed."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from drivers.emulation import EmulatorProcess
from hil.data.rundir import read_events, read_json, read_ticks, ticks_path
from hil.realtime.clock import cpu_index
from hil.realtime.witness import (
    PauseWitness,
    classify_overruns,
    cpus_other_than,
    overrun_intervals,
)

pytestmark = pytest.mark.bench

ROOT = Path(__file__).resolve().parent.parent
HIL = str(Path(sys.executable).with_name("hil"))
CONFIGS = ("v90modbus_sm150", "s7modbus_sm150mb")


def _run(config: str, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([HIL, "run", str(ROOT / "bench_configs" / f"{config}.yaml"), "--out",
                           str(out), "--no-live", "--no-figures", *extra],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)


@pytest.mark.timeout(150)
@pytest.mark.parametrize("config", CONFIGS)
def test_a_15_s_modbus_run_exits_0_complete_and_converging(config: str, tmp_path: Path
                                                           ) -> None:
    """15 s (was 30 s: CI time; the S7 config's 30 s run shows the whole convergence). From
    Section 5's pose ~11 m off the path the distance is measured at 1.35 m by t = 12 s and
    0.49 m at 15 s (v90modbus_sm150, 2026-12-18), the bound is 0.2 x the start."""
    out = tmp_path / config
    rate = yaml.safe_load((ROOT / "bench_configs" / f"{config}.yaml").read_text())[
        "controller"]["rate_hz"]
    ticks = round(15 * rate)
    # host pauses during the run, to excuse overruns (FIFO below the controller's 80, off its
    # CPU); the overrun-storm stop is off: a slow spell of the host ended a CI run with it
    with PauseWitness(fifo_priority=79, cpus=cpus_other_than(cpu_index(-1))) as witness:
        done = _run(config, out, "--duration", "15", "--set", "bench.overrun_storm=1000000")
    assert done.returncode == 0, done.stderr
    data = read_ticks(ticks_path(out))
    assert np.array_equal(data["tick"], np.arange(ticks))
    metrics = read_json(out / "metrics.json")
    assert metrics["status"] == "completed" and metrics["rows_dropped"] == 0
    for name in ("propeller", "rudder"):
        assert metrics["devices"][name]["requests"] >= ticks
    distance = np.hypot(data["x_e"], data["y_e"])
    assert distance[0] > 5.0 and np.max(distance[data["t"] >= 12.0]) < 0.2 * distance[0]
    # the plant's thrust comes from the speed the drive reports over Modbus
    assert np.corrcoef(data["propeller_speed_rad_s"] ** 2, data["tau_u"])[0, 1] > 0.95
    # an RTU exchange is 71 % of the 20 ms tick (14.2 ms at 115200 baud: the frames, the
    # spec's t3.5 before each and the device's turnaround, all paid by the emulated line): on
    # a loaded 2-core machine its p99 passes the tick now and then (the S7 config's own test
    # allows 0.5 %, measured 0.4 % beside this one's 1 %), and what the host explains (a pause
    # the witness saw overlaps the overrun and lasted what it lost) is apart
    started = next(e for e in read_events(out / "events.jsonl") if e["kind"] == "started")
    split = classify_overruns(
        overrun_intervals(list(data["t"]), started["t0_monotonic"], 1.0 / rate),
        witness.pauses, 1.0 / rate)
    assert len(split.bench) <= 0.02 * metrics["ticks"], (split.describe(), metrics["overruns"])


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.timeout(120)
def test_sigkill_of_hil_run_leaves_the_v90_to_its_telegram_monitoring(tmp_path: Path) -> None:
    config = ROOT / "bench_configs" / "v90modbus_sm150.yaml"
    options = yaml.safe_load(config.read_text())["devices"]["propeller"]["emulator"]
    drive = EmulatorProcess("v90-modbus", "propeller", options)   # the drive outlives hil
    url = drive.start()
    segments: list[str] = []
    out = tmp_path / "kill"
    process = subprocess.Popen([HIL, "run", str(config), "--out", str(out), "--no-live",
                                "--no-figures", "--duration", "60", "--set",
                                f"devices.propeller.url={url}"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               cwd=ROOT, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and process.poll() is None:
            snap = drive.call("snapshot")
            if snap["state"] == "operation_enabled" and abs(snap["speed_rad_s"]) > 20.0:
                break
            time.sleep(0.05)   # polling the run's progress, with a deadline
        assert process.poll() is None, process.communicate()[1]
        events = read_events(out / "events.jsonl")
        started = next(e for e in events if e["kind"] == "started")
        pids, segments = started["pids"], started["shm"]
        running = drive.call("snapshot")
        # the whole PC side dies at once (one signal to its process group: no process of it
        # lives on to command the safe state)
        os.killpg(process.pid, signal.SIGKILL)
        killed = time.monotonic()
        process.communicate(timeout=10)
        budget = running["monitoring_s"] + running["ramp_down_s"] * abs(
            running["speed_rad_s"]) / running["max_speed_rad_s"]
        standstill_at = None
        while time.monotonic() < killed + budget + 2.0:
            snap = drive.call("snapshot")
            if snap["state"] == "fault" and abs(snap["speed_rad_s"]) < 0.005 * 314.16:
                standstill_at = time.monotonic()
                break
            time.sleep(0.01)   # polling the drive, with a deadline
        assert standstill_at is not None, snap
        assert snap["fault_code"] == 1910 and snap["telegram_timeouts"] == 1
        # within p2040 plus the ramp, plus the speed loop's lag (3 time constants of 50 ms)
        # and a margin for the polling and a loaded machine
        assert standstill_at - killed <= budget + 3 * 0.05 + 0.3, (standstill_at - killed,
                                                                   budget)
        assert not [p for p in pids.values() if _alive(p)]
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
        drive.close()
        for name in segments:  # the run's resource tracker died with its group
            with contextlib.suppress(FileNotFoundError):
                os.unlink(f"/dev/shm/{name}")
