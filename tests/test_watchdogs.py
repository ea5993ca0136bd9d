"""Watchdogs of hung, still-alive processes, end to end: ``hil run`` as a user runs it, one of
its children frozen with SIGSTOP (alive, its pid and pipes intact, doing nothing), as a process
stuck in a driver call or a page fault storm would be. The emulators run on their own (plain
addresses), as real devices would, so that the safe state can be checked on them."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from bench_fakes import wait_for_ticks

from drivers.emulation import EmulatorProcess
from hil.data.rundir import read_ticks, ticks_path

pytestmark = pytest.mark.bench

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "bench_configs" / "v90_sm150.yaml"
HIL = str(Path(sys.executable).with_name("hil"))
HEARTBEAT_S = 0.5   # the shipped value; a loaded host makes a smaller one fire by itself
# not what these tests are about, and a loaded 2-core host trips them: no overrun storm, a
# longer device error budget and reply timeouts
DEVICE_TOLERANT = ("--set", "bench.device_error_budget_s=5", "--set",
                   "bench.reply_timeout_s=0.3", "--set", "devices.rudder.timeout_margin_s=0.1")
LOAD_TOLERANT = ("--set", "bench.overrun_storm=1000000", *DEVICE_TOLERANT)


@pytest.fixture
def devices() -> Iterator[dict[str, EmulatorProcess]]:
    config = yaml.safe_load(CONFIG.read_text())
    started: dict[str, EmulatorProcess] = {}
    try:
        for name, model in (("propeller", "v90"), ("rudder", "sm150")):
            process = EmulatorProcess(model, name,
                                      dict(config["devices"][name].get("emulator", {})))
            process.start()
            started[name] = process
        yield started
    finally:
        for process in started.values():
            process.close()


def events(out: Path) -> list[dict[str, Any]]:
    path = out / "events.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def freeze_child_mid_run(out: Path, child: str, urls: list[str], *extra: str,
                         freeze_s: float | None = None) -> tuple[int, str, Path]:
    """:func:`freeze_once`, started again once if the run ended before the freeze (a device
    that did not answer at start-up on a loaded host is not what these tests are about)."""
    try:
        code, err = freeze_once(out, child, urls, extra, freeze_s)
        return code, err, out
    except EndedEarly as first:
        print(f"retrying once: {first}")
        again = out.with_name(out.name + "-again")
        code, err = freeze_once(again, child, urls, extra, freeze_s)
        return code, err, again


class EndedEarly(Exception):
    """The run ended before the child could be frozen."""


def freeze_once(out: Path, child: str, urls: list[str], extra: tuple[str, ...],
                freeze_s: float | None) -> tuple[int, str]:
    """Run the bench, SIGSTOP ``child`` once 150 ticks are recorded (for ``freeze_s`` [s],
    or for good), and return (exit code, stderr). The child is resumed (SIGCONT) whatever
    happens, so a failed test leaves no stopped process behind."""
    command = [HIL, "run", str(CONFIG), "--out", str(out), "--no-live", "--no-figures",
               *LOAD_TOLERANT, *urls, *extra]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, cwd=ROOT)
    pid = None
    try:
        wait_for_ticks(out, 150, lambda: process.poll() is None)
        if process.poll() is not None:
            raise EndedEarly(f"the run ended before the freeze: {process.communicate()[1]}")
        started = next(e for e in events(out) if e["kind"] == "started")
        pid = started["pids"][child]
        os.kill(pid, signal.SIGSTOP)
        if freeze_s is not None:
            time.sleep(freeze_s)   # the fault itself: how long the child stays frozen
            os.kill(pid, signal.SIGCONT)
            pid = None
        _, err = process.communicate(timeout=60)
        return process.returncode, err.strip()
    finally:
        if pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGCONT)
        if process.poll() is None:
            process.kill()
            process.communicate()


def plain_urls(devices: dict[str, EmulatorProcess]) -> list[str]:
    return [a for n, p in devices.items() for a in ("--set", f"devices.{n}.url={p.url}")]


HUNG = ("--duration", "30", "--set", f"bench.heartbeat_timeout_s={HEARTBEAT_S}",
        "--set", "bench.safe_timeout_s=1",
        # a retried run finds the drive faulted (F01910) by the first one's end
        "--set", "bench.acknowledge_faults=true")


def assert_safe(devices: dict[str, EmulatorProcess]) -> None:
    assert devices["propeller"].call("snapshot")["state"] != "operation_enabled"
    assert devices["rudder"].call("get_goal_rad") == pytest.approx(0.0, abs=1e-3)


@pytest.mark.timeout(120)
def test_a_plant_that_stops_publishing_is_a_stale_state_stop(
        devices: dict[str, EmulatorProcess], tmp_path: Path) -> None:
    """The controller's stale-state check: the plant's state block stops changing for the
    heartbeat timeout, the controller stops the run itself (exit 4) and makes both safe."""
    code, err, out = freeze_child_mid_run(tmp_path / "plant", "plant", plain_urls(devices),
                                          *HUNG)
    assert code == 4, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "faulted: the plant process stopped publishing its state for"), err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "faulted"
    assert {n for n, o in metrics["safe_state"].items() if o.get("delivered")} == {
        "propeller", "rudder"}
    assert metrics["ticks"] < 3000   # stopped long before the 30 s run's end
    assert_safe(devices)
    done = next(e for e in events(out) if e["kind"] == "process_done"
                and e.get("process") == "controller")
    assert "stopped publishing" in done["reason"]
    # the frozen plant cannot exit: it is killed at once, not after the 5 s reap wait
    [killed] = [e for e in events(out) if e["kind"] == "process_killed"]
    assert killed["process"] == "plant" and killed["reason"].startswith("stopped (SIGSTOP)")
    assert killed["monotonic_s"] - done["monotonic_s"] < 3.0


@pytest.mark.timeout(120)
def test_a_controller_that_stops_beating_while_alive_is_stopped_by_the_supervisor(
        devices: dict[str, EmulatorProcess], tmp_path: Path) -> None:
    """The supervisor's heartbeat watch: the controller is alive but frozen; the supervisor
    asks it to stop, then kills it and commands the safe state itself (exit 4)."""
    code, err, out = freeze_child_mid_run(tmp_path / "controller", "controller",
                                          plain_urls(devices), *HUNG)
    assert code == 4, err
    assert err.startswith("faulted: the controller's heartbeat stopped for"), err
    kinds = [e["kind"] for e in events(out)]
    assert "stop_requested" in kinds
    killed = [e for e in events(out) if e["kind"] == "process_killed"]
    assert [e["process"] for e in killed] == ["controller"]
    by_supervisor = {e["device"] for e in events(out)
                     if e["kind"] == "safe_state" and e.get("source") == "supervisor"}
    metrics = json.loads((out / "metrics.json").read_text())
    delivered = {n for n, o in metrics["safe_state"].items() if o.get("delivered")}
    assert "propeller" in by_supervisor and "propeller" in delivered   # the owner is frozen
    # the rudder too, although the frozen owner's last request may still be answered on the
    # servo bus when the supervisor opens it (the fallback opens each device up to 3 times)
    assert by_supervisor == {"propeller", "rudder"} and "rudder" in delivered
    assert_safe(devices)
    # a hung controller is killed as soon as it stays silent after the stop request, not after
    # the safe sequence's timeout and the reap timeouts (several seconds of a held rudder)
    lost = next(e for e in events(out) if e["kind"] == "stop_requested"
                and e.get("source") == "supervisor")
    [kill] = killed
    safe = next(e for e in events(out) if e["kind"] == "safe_state_sent"
                and e.get("source") == "supervisor" and e["device"] == "rudder")
    assert "hung" in kill.get("reason", ""), kill
    assert safe["monotonic_s"] - lost["monotonic_s"] < 4 * HEARTBEAT_S + 1.5, (lost, kill, safe)


# -- the clock's watchdogs and the exchange order, on emu:// devices ---------------------------

def hil_run(out: Path, *extra: str) -> tuple[int, str]:
    done = subprocess.run([HIL, "run", str(CONFIG), "--out", str(out), "--no-live",
                           "--no-figures", *extra], capture_output=True, text=True,
                          timeout=90, cwd=ROOT)
    return done.returncode, done.stderr.strip()


@pytest.mark.timeout(120)
def test_an_overrun_storm_stops_the_run(tmp_path: Path) -> None:
    """Stalled ticks within the 1 s window against bench.overrun_storm = 3: the run stops
    (exit 4) at the third that counts, with the storm as its reason, and both actuators safe.
    Four stalls, not three: on emulated devices an overrun that a host pause overlaps is the
    host's and does not count (docs/bench.md), and a CI run on this shared VM saw one of three
    excused so (the run then completed, exit 0)."""
    out = tmp_path / "storm"
    code, err = hil_run(out, "--duration", "5", "--set", "bench.overrun_storm=3",
                        *DEVICE_TOLERANT,
                        *(arg for tick in (100, 130, 160, 190)
                          for arg in ("--fault", f"controller:stall@tick={tick}:factor=4")))
    assert code == 4, err
    assert err.startswith("faulted: overrun storm: 3 overruns within 1 s at 100 Hz"), err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["overruns"] >= 3
    assert metrics["ticks"] < 250   # stopped at the storm, not at the 5 s end
    assert {n for n, o in metrics["safe_state"].items() if o.get("delivered")} == {
        "propeller", "rudder"}
    assert any(e["kind"] == "overrun_warning" for e in events(out))


@pytest.mark.timeout(120)
def test_the_plant_catches_up_after_missed_deadlines(tmp_path: Path) -> None:
    """The plant frozen for 0.15 s (under the 0.5 s stale-state timeout): on resuming it
    integrates every missed step, so its state jumps by the distance the vehicle covers in
    the frozen time, and plant time stays locked to wall time."""
    import numpy as np

    code, err, out = freeze_child_mid_run(tmp_path / "catch-up", "plant", [],
                                          "--duration", "4", freeze_s=0.15)
    assert code == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["plant_overruns"] >= 1
    data = read_ticks(ticks_path(out))
    x, y = data["x"], data["y"]
    step = np.hypot(np.diff(x), np.diff(y))
    still = step == 0.0
    # the longest run of ticks without a new state: the freeze (>= 10 ticks of 10 ms)
    best, start, run_start = 0, 0, 0
    for i, s in enumerate(still):
        if not s:
            run_start = i + 1
        elif i + 1 - run_start > best:
            best, start = i + 1 - run_start, run_start
    assert best >= 10, best
    # the two ticks after the freeze (the plant may publish once before it has caught up)
    jump = step[start + best] + step[start + best + 1]
    speed = float(np.median(step[start + best + 5:start + best + 50]))   # per tick, after
    # the state moves by the distance of the frozen time plus two ticks; a plant that did
    # not catch up would move by two plant steps (~4 mm) and lag wall time from then on
    assert jump == pytest.approx(speed * (best + 2), rel=0.3)


@pytest.mark.timeout(120)
def test_sequential_exchanges_run_the_bench_too(tmp_path: Path) -> None:
    """bench.parallel_exchange false: the rudder is exchanged after the propeller in the
    control thread; the run completes with both exchanged every tick."""
    import numpy as np

    out = tmp_path / "sequential"
    code, err = hil_run(out, "--duration", "1", "--set", "bench.parallel_exchange=false",
                        *LOAD_TOLERANT)
    assert code == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ticks"] == 100
    data = read_ticks(ticks_path(out))
    assert np.all(np.isfinite(data["propeller_latency_us"]))
    assert np.all(np.isfinite(data["rudder_latency_us"]))
    assert np.median(data["propeller_latency_us"]) > 0 and np.median(
        data["rudder_latency_us"]) > 0
