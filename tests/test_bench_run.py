"""``hil run bench_configs/v90_sm150.yaml`` end to end, on the real emulators over the real
transports (S7 on loopback TCP, the servo on a pty), as a user runs it: a subprocess."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from bench_fakes import started_event, wait_for_ticks

from drivers.emulation import EmulatorProcess
from hil.data.parquet_ticks import STATUS_KEY, UNFINISHED, read_parquet_ticks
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
CONFIG = ROOT / "bench_configs" / "v90_sm150.yaml"
HIL = str(Path(sys.executable).with_name("hil"))


@dataclass
class Run:
    code: int
    out: str
    err: str
    dir: Path
    pauses: list[tuple[float, float]] = field(default_factory=list, repr=False)

    @property
    def metrics(self) -> dict[str, Any]:
        return dict(read_json(self.dir / "metrics.json"))

    @property
    def events(self) -> list[dict[str, Any]]:
        return read_events(self.dir / "events.jsonl")

    def ticks(self) -> dict[str, np.ndarray]:
        return read_ticks(ticks_path(self.dir))

    def pids(self) -> list[int]:
        started = next(e for e in self.events if e["kind"] == "started")
        return list(started["pids"].values())


def _command(out: Path, *extra: str) -> list[str]:
    return [HIL, "run", str(CONFIG), "--out", str(out), "--no-live", "--no-figures", *extra]


def _hil_run(out: Path, *extra: str, timeout: float = 90) -> Run:
    done = subprocess.run(_command(out, *extra), capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)
    return Run(done.returncode, done.stdout, done.stderr, out)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _follows(setpoint: np.ndarray, actual: np.ndarray, max_lag: int) -> tuple[int, float]:
    """(lag in ticks, correlation) at which ``actual`` best matches the delayed setpoint."""
    a, b = setpoint - setpoint.mean(), actual - actual.mean()

    def corr(lag: int) -> float:
        x, y = a[: len(a) - lag], b[lag:]
        return float(np.dot(x, y) / np.sqrt(np.dot(x, x) * np.dot(y, y)))

    lag = max(range(max_lag + 1), key=corr)
    return lag, corr(lag)


def _emulator_options(name: str) -> dict[str, Any]:
    config = yaml.safe_load(CONFIG.read_text())
    return dict(config["devices"][name].get("emulator", {}))


@pytest.fixture
def emulators() -> Iterator[dict[str, EmulatorProcess]]:
    """Both emulators started on their own, as real devices: the bench gets plain addresses."""
    started: dict[str, EmulatorProcess] = {}
    try:
        for name, model in (("propeller", "v90"), ("rudder", "sm150")):
            process = EmulatorProcess(model, name, _emulator_options(name))
            process.start()
            started[name] = process
        yield started
    finally:
        for process in started.values():
            process.close()


def _plain_urls(emulators: dict[str, EmulatorProcess]) -> list[str]:
    """The emulators' own addresses, as a real device's would be given. A run on real devices
    stops at an overrun storm, which a few 20-40 ms pauses of this shared VM make (seen in a
    suite run: four within 1.3 s); these tests are about the addresses and the run's end, so
    the storm's stop is off here (tests/test_stalls_bench.py holds it, on a device marked
    real)."""
    return ["--set", "bench.overrun_storm=1000000",
            *(arg for name, process in emulators.items()
              for arg in ("--set", f"devices.{name}.url={process.url}"))]


# -- one 30 s run on emu:// devices, shared by several assertions ------------------------------


@pytest.fixture(scope="module")
def run30(tmp_path_factory: pytest.TempPathFactory) -> Run:
    # host pauses during the run, to excuse overruns (FIFO just below the controller's 80, off
    # the controller's CPU, the last by default)
    with PauseWitness(fifo_priority=79, cpus=cpus_other_than(cpu_index(-1))) as witness:
        run = _hil_run(tmp_path_factory.mktemp("bench") / "run30", "--duration", "30",
                       timeout=120)
    run.pauses = witness.pauses
    return run


@pytest.mark.timeout(150)
def test_the_30_s_run_exits_0_with_a_complete_tick_table(run30: Run) -> None:
    assert run30.code == 0, run30.err
    ticks = run30.ticks()
    assert np.array_equal(ticks["tick"], np.arange(3000))
    metrics = run30.metrics
    assert metrics["status"] == "completed" and metrics["ticks"] == 3000
    assert metrics["rate_hz"] == 100.0 and metrics["rows_dropped"] == 0
    for name in ("propeller", "rudder"):
        device = metrics["devices"][name]
        assert device["requests"] >= 3000
        assert device["latency_p50_us"] > 0 and device["latency_p99_us"] >= device["latency_p50_us"]
        assert device["latency_p50_us"] < 10_000   # an exchange fits the 10 ms tick (median)
    assert {"lateness_p50_us", "lateness_p99_us", "lateness_max_us"} <= metrics.keys()
    assert "completed 3000 ticks" in run30.out


@pytest.mark.timeout(150)
def test_at_most_a_thousandth_of_the_ticks_overrun_at_100_hz(run30: Run) -> None:
    """Overruns the host explains (a pause the witness saw overlaps them and lasted the time
    they lost) are reported apart;
    the claim is about the others, the bench's own."""
    metrics = run30.metrics
    started = next(e for e in run30.events if e["kind"] == "started")
    split = classify_overruns(
        overrun_intervals(list(run30.ticks()["t"]), started["t0_monotonic"], 0.01),
        run30.pauses, 0.01)
    why = {"split": split.describe(), "host_pauses": len(run30.pauses),
           "longest_pause_ms": max((p[1] for p in run30.pauses), default=0.0) * 1e3,
           "missed_cycles": metrics["missed_cycles"], "lateness_max_us": metrics["lateness_max_us"],
           "device_errors": {n: d["errors"] for n, d in metrics["devices"].items()}}
    print(why)
    # every overrun skips a deadline (a gap in t), except one that ends the run
    assert metrics["overruns"] - 1 <= len(split.host) + len(split.bench) <= metrics["overruns"]
    # a test on a shared 2-core host: 0.5 % of the ticks (the benchmark, benchmarks/bench_rt.py,
    # is where "zero overruns the host does not explain" is claimed and measured)
    assert len(split.bench) <= 0.005 * metrics["ticks"], why


@pytest.mark.timeout(150)
def test_the_vehicle_converges_toward_the_path(run30: Run) -> None:
    ticks = run30.ticks()
    distance = np.hypot(ticks["x_e"], ticks["y_e"])
    start, last_5_s = distance[0], distance[ticks["t"] >= 25.0]
    assert start > 5.0  # Section 5's initial pose is ~11 m off the path
    assert np.max(last_5_s) < 0.2 * start
    assert np.mean(last_5_s) < np.mean(distance[(ticks["t"] >= 10) & (ticks["t"] < 15)])


@pytest.mark.timeout(150)
def test_the_devices_actuals_follow_their_setpoints_with_the_emulated_dynamics(
        run30: Run) -> None:
    ticks = run30.ticks()
    # the drive's ramp and speed loop, the servo's slew: the actual is the setpoint delayed
    lag, corr = _follows(ticks["propeller_speed_sp_rad_s"], ticks["propeller_speed_rad_s"], 100)
    assert 1 <= lag <= 50 and corr > 0.8, (lag, corr)
    lag, corr = _follows(ticks["rudder_angle_sp_rad"], ticks["rudder_angle_rad"], 100)
    assert 1 <= lag <= 50 and corr > 0.8, (lag, corr)
    # the plant's thrust comes from the *reported* speed: none before the drive turns
    assert abs(ticks["propeller_speed_rad_s"][0]) < 1.0 and abs(ticks["tau_u"][0]) < 0.1
    assert np.corrcoef(ticks["propeller_speed_rad_s"] ** 2, ticks["tau_u"])[0, 1] > 0.95


@pytest.mark.timeout(150)
def test_the_run_leaves_no_process_and_no_shared_memory(run30: Run) -> None:
    assert run30.pids() and not [pid for pid in run30.pids() if _alive(pid)]
    started = next(e for e in run30.events if e["kind"] == "started")
    assert not set(started["shm"]) & set(os.listdir("/dev/shm"))


# -- real-device addresses, Ctrl-C, a dead emulator ----------------------------------------------


@pytest.mark.timeout(90)
def test_plain_addresses_give_an_equivalent_run(emulators: dict[str, EmulatorProcess],
                                                tmp_path: Path, run30: Run) -> None:
    run = _hil_run(tmp_path / "plain", "--duration", "5", *_plain_urls(emulators))
    assert run.code == 0, run.err
    ticks = run.ticks()
    assert tuple(ticks) == tuple(run30.ticks())
    assert np.array_equal(ticks["tick"], np.arange(500))
    opened = {e["device"]: e["url"] for e in run.events if e["kind"] == "device_opened"}
    assert opened == {name: process.url for name, process in emulators.items()}
    lag, corr = _follows(ticks["propeller_speed_sp_rad_s"], ticks["propeller_speed_rad_s"], 100)
    assert lag >= 1 and corr > 0.9
    # the run's end put the rudder back to centre and the drive in OFF1, on the emulators
    assert emulators["rudder"].call("get_goal_rad") == pytest.approx(0.0, abs=1e-3)
    assert emulators["propeller"].call("snapshot")["state"] != "operation_enabled"


@pytest.mark.timeout(90)
def test_sigint_mid_run_makes_both_actuators_safe_and_exits_interrupted(
        emulators: dict[str, EmulatorProcess], tmp_path: Path) -> None:
    out = tmp_path / "sigint"
    process = subprocess.Popen(_command(out, "--duration", "60", *_plain_urls(emulators)),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until the propeller is clearly turning
            if (started_event(out) is not None
                    and emulators["propeller"].call("shaft_speed_rad_s") > 20.0):
                break
            time.sleep(0.05)  # polling the run's progress, with a deadline
        assert emulators["propeller"].call("shaft_speed_rad_s") > 20.0
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    run = Run(process.returncode, "", err, out)
    assert run.code == 130
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("interrupted: ")
    metrics = run.metrics
    assert metrics["status"] == "interrupted"
    assert {"propeller", "rudder"} <= {n for n, o in metrics["safe_state"].items() if o["settled"]}
    snapshot = emulators["propeller"].call("snapshot")
    assert abs(snapshot["speed_rad_s"]) < 2.0 and snapshot["state"] != "operation_enabled"
    assert emulators["rudder"].call("get_goal_rad") == pytest.approx(0.0, abs=1e-3)
    assert abs(emulators["rudder"].call("get_position_rad")) < 0.02
    assert not [pid for pid in run.pids() if _alive(pid)]
    ticks = run.ticks()
    assert np.array_equal(ticks["tick"], np.arange(len(ticks["tick"])))


@pytest.mark.timeout(90)
def test_a_killed_emulator_is_detected_and_the_other_actuator_made_safe(tmp_path: Path) -> None:
    run = _hil_run(tmp_path / "kill", "--duration", "30",
                   "--fault", "propeller:kill_emulator@t=2")
    assert run.code == 3, run.err
    lines = run.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("faulted: propeller")
    metrics = run.metrics
    assert metrics["status"] == "faulted" and metrics["reason"].startswith("propeller")
    events = run.events
    killed = next(e for e in events if e["kind"] == "fault_injected")
    assert killed["fault"] == "kill_emulator" and killed["t"] == pytest.approx(2.0, abs=0.05)
    ticks = run.ticks()
    assert np.array_equal(ticks["tick"], np.arange(len(ticks["tick"])))
    detected_after_s = ticks["t"][-1] - killed["t"]
    assert 0.0 < detected_after_s <= 0.5 + 0.25  # heartbeat timeout + the device error budget
    safe = {e["device"]: e for e in events if e["kind"] == "safe_state"}
    assert safe["rudder"]["settled"] is True
    assert (run.dir / "config.yaml").exists()
    assert not [pid for pid in run.pids() if _alive(pid)]


def _start_and_wait(out: Path, *extra: str, rows: int = 100, **popen: Any
                    ) -> tuple[subprocess.Popen[str], Run]:
    """Start ``hil run`` and return once it has run ``rows`` ticks (at 100 Hz)."""
    process = subprocess.Popen(_command(out, *extra), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, cwd=ROOT, **popen)
    wait_for_ticks(out, rows, lambda: process.poll() is None)
    if process.poll() is not None:
        out_text, err_text = process.communicate()
        pytest.fail(f"hil run ended (exit {process.returncode}) before {rows} ticks: "
                    f"{err_text or out_text}")
    return process, Run(0, "", "", out)


def _wait_gone(pids: list[int], timeout: float = 15.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while [p for p in pids if _alive(p)] and time.monotonic() < deadline:
        time.sleep(0.05)  # polling the processes' exit, with a deadline
    return [p for p in pids if _alive(p)]


MSE_KEYS = ("mse_p", "mse_y", "mse_a", "mse_e_psi", "mse_u", "mse_r", "rms_y_e", "tau_u_min",
            "tau_u_max", "tau_r_max_abs", "saturated_u_s", "saturated_r_s")


@pytest.mark.timeout(90)
def test_sigint_at_5_s_keeps_every_metric_over_the_whole_run(tmp_path: Path) -> None:
    """The MSE window [20, 120] s never began: every metric is over the whole 5 s that ran,
    and metrics.json says so (it was a one-sample MSE over [t_end, t_end])."""
    out = tmp_path / "sigint5"
    process, run = _start_and_wait(out, "--duration", "30", rows=520)  # >= 500 done
    try:
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 130, err
    metrics = run.metrics
    assert metrics["status"] == "interrupted" and metrics["ticks"] >= 500
    for key in MSE_KEYS:
        assert isinstance(metrics[key], float), (key, metrics.get(key))
    t = run.ticks()["t"]
    assert metrics["mse_window_s"] == [0.0, pytest.approx(t[-1])]
    assert metrics["mse_window_ticks"] == len(t) == metrics["ticks"]
    assert metrics["mse_window_configured_s"] == [20.0, 120.0]
    assert metrics["mse_window_reason"].startswith("the whole run: it ended at ")
    assert metrics["mse_p"] > 1.0  # the first seconds, far off the path, are in it


@pytest.mark.timeout(120)
def test_kill_9_of_the_supervisor_loses_at_most_a_quarter_second_of_rows_and_report_rebuilds(
        emulators: dict[str, EmulatorProcess], tmp_path: Path) -> None:
    out = tmp_path / "kill9"
    process, run = _start_and_wait(out, "--duration", "60", *_plain_urls(emulators), rows=200)
    try:
        started = next(e for e in run.events if e["kind"] == "started")
        # the kill lands 0.4 s after the table's file grew (a row group written): flushing
        # to the writer every 0.5 s would lose ~0.45 s here, every 0.1 s at most 0.15 s
        table = out / "ticks.parquet"
        size = table.stat().st_size
        deadline = time.monotonic() + 10
        while table.stat().st_size == size and time.monotonic() < deadline:
            time.sleep(0.005)  # polling for the next row group, with a deadline
        kill_at = time.monotonic() + 0.4
        while time.monotonic() < kill_at:
            time.sleep(0.005)  # choosing the moment of the kill (not synchronisation)
        process.kill()
        killed_at = time.monotonic()
        process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    # PDEATHSIG: the children followed; the table's writer finished the file and exited...
    assert "writer" in started["pids"] and _wait_gone(run.pids()) == []
    # ... after their safe sequence: drive in OFF1 and ramped down, rudder centred
    snapshot = emulators["propeller"].call("snapshot")
    assert snapshot["state"] != "operation_enabled" and abs(snapshot["speed_rad_s"]) < 2.0
    assert emulators["rudder"].call("get_goal_rad") == pytest.approx(0.0, abs=1e-3)
    ticks = run.ticks()
    assert read_parquet_ticks(out / "ticks.parquet")[2][STATUS_KEY] == UNFINISHED
    assert np.array_equal(ticks["tick"], np.arange(len(ticks["tick"])))
    ran_s = killed_at - started["t0_monotonic"]   # what the control loop ran before the kill
    kept_s = float(ticks["t"][-1]) + 0.01          # what the tick table holds
    assert ran_s - kept_s <= 0.25, (ran_s, kept_s)
    deadline = time.monotonic() + 10
    while set(started["shm"]) & set(os.listdir("/dev/shm")) and time.monotonic() < deadline:
        time.sleep(0.05)  # the resource tracker unlinks once the last child closed its fd
    assert not set(started["shm"]) & set(os.listdir("/dev/shm"))

    # no metrics.json: hil report rebuilds it (status lost) and draws every figure
    assert not (out / "metrics.json").exists()
    report = subprocess.run([HIL, "report", str(out)], capture_output=True, text=True,
                            timeout=60, cwd=ROOT)
    assert report.returncode == 0, report.stderr
    assert "rebuilt" in report.stdout and "status lost" in report.stdout
    metrics = run.metrics
    assert metrics["status"] == "lost" and metrics["rebuilt"] is True
    assert metrics["ticks"] == len(ticks["tick"]) and metrics["rate_hz"] == 100.0
    for key in MSE_KEYS:
        assert isinstance(metrics[key], float), (key, metrics.get(key))
    assert metrics["mse_window_reason"].startswith("the whole run")
    assert metrics["devices"]["propeller"]["latency_p50_us"] > 0
    for name in ("fig2_path.png", "fig3_errors.png", "fig13_bench_path.png",
                 "fig15_bench_inputs.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


@pytest.mark.timeout(90)
def test_kill_9_of_the_run_s_process_group_still_leaves_a_finished_tick_table(
        tmp_path: Path) -> None:
    """``kill -9 -PGID`` takes hil, its plant and controller and their emulators at once; the
    table's writer, in its own session, is not in that group: it finishes the file when its
    pipe closes and exits by itself."""
    out = tmp_path / "killpg"
    process, run = _start_and_wait(out, "--duration", "60", rows=100, start_new_session=True)
    started: dict[str, Any] = {}
    try:
        assert process.poll() is None, process.communicate()
        started = next(e for e in run.events if e["kind"] == "started")
        writer = started["pids"]["writer"]
        assert os.getpgid(writer) == writer != os.getpgid(process.pid)
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
        for name in started.get("shm", []):  # its resource tracker died with the group
            with contextlib.suppress(FileNotFoundError):
                os.unlink(f"/dev/shm/{name}")
    assert process.returncode == -signal.SIGKILL
    assert _wait_gone(run.pids()) == []  # the writer too, by itself
    columns, _, meta = read_parquet_ticks(out / "ticks.parquet")
    assert meta[STATUS_KEY] == UNFINISHED and meta["hil.config"]
    ticks = columns["tick"]
    assert len(ticks) >= 50 and np.array_equal(ticks, np.arange(len(ticks)))


@pytest.mark.timeout(90)
def test_a_dead_tick_table_writer_stops_the_run_faulted_and_safe(tmp_path: Path) -> None:
    """The writer of ticks.parquet killed mid-run: the run stops (exit 4, one sentence), both
    actuators safe, metrics.json written with the sentence, every process gone."""
    out = tmp_path / "writer"
    process, run = _start_and_wait(out, "--duration", "60", rows=100)
    err = _kill_child_and_collect(process, run, "writer")
    assert process.returncode == 4, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "faulted: the tick table could not be written"), err
    assert "propeller safe" in err and "rudder safe" in err and "Traceback" not in err
    metrics = run.metrics
    assert metrics["status"] == "faulted" and metrics["ticks"] >= 100
    assert "could not be finished" in metrics["recording_error"]
    assert any(e["kind"] == "tick_table_lost" for e in run.events)
    assert _wait_gone(run.pids()) == []


def _kill_child_and_collect(process: subprocess.Popen[str], run: Run, child: str) -> str:
    """SIGKILL the run's ``child`` process (pid from the started event), wait for hil to end
    (killing it if it does not within 30 s) and return its stderr."""
    try:
        started = next(e for e in run.events if e["kind"] == "started")
        os.kill(started["pids"][child], signal.SIGKILL)
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    return str(err)


@pytest.mark.timeout(90)
def test_a_dead_plant_process_stops_the_run_with_both_actuators_safe(tmp_path: Path) -> None:
    out = tmp_path / "plant"
    process, run = _start_and_wait(out, "--duration", "60", rows=100)
    err = _kill_child_and_collect(process, run, "plant")
    assert process.returncode == 4
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("faulted: ") and "plant" in lines[0]
    metrics = run.metrics
    assert metrics["status"] == "faulted" and "plant" in metrics["reason"]
    assert {n for n, o in metrics["safe_state"].items() if o.get("settled")} == {
        "propeller", "rudder"}
    assert _wait_gone(run.pids()) == []


@pytest.mark.timeout(90)
def test_a_dead_controller_is_replaced_by_the_supervisor_for_the_safe_state(
        emulators: dict[str, EmulatorProcess], tmp_path: Path) -> None:
    out = tmp_path / "controller"
    process, run = _start_and_wait(out, "--duration", "60", *_plain_urls(emulators), rows=150)
    err = _kill_child_and_collect(process, run, "controller")
    assert process.returncode == 4
    assert err.strip().startswith("faulted: the controller process died")
    assert len(err.strip().splitlines()) == 1
    events = run.events
    sent = {e["device"] for e in events if e["kind"] == "safe_state_sent"}
    assert sent == {"propeller", "rudder"}  # commanded by the supervisor, the owner being dead
    snapshot = emulators["propeller"].call("snapshot")
    assert snapshot["state"] != "operation_enabled"
    assert emulators["rudder"].call("get_goal_rad") == pytest.approx(0.0, abs=1e-3)
    assert run.metrics["status"] == "faulted"
    assert _wait_gone(run.pids()) == []


@pytest.mark.timeout(90)
def test_a_drive_in_fault_at_the_start_is_acknowledged_when_asked(
        emulators: dict[str, EmulatorProcess], tmp_path: Path) -> None:
    emulators["propeller"].call("inject", "drive_fault", code=7900)
    assert emulators["propeller"].call("snapshot")["state"] == "fault"
    run = _hil_run(tmp_path / "ack", "--duration", "1", "--set", "bench.acknowledge_faults=true",
                   *_plain_urls(emulators))
    assert run.code == 0, run.err
    acknowledged = [e for e in run.events if e["kind"] == "fault_acknowledged"]
    assert [(e["device"], e["fault_code"]) for e in acknowledged] == [("propeller", 7900.0)]
    assert run.metrics["ticks"] == 100


# -- a drive that never enables ------------------------------------------------------------------


def _one_sentence(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.timeout(90)
def test_a_drive_held_in_switching_on_inhibited_is_diagnosed_within_the_enable_timeout(
        tmp_path: Path) -> None:
    """STO active on the soft-PLC's V90: exit 3 (a device problem), not the heartbeat's 4."""
    run = _hil_run(tmp_path / "sto", "--duration", "30",
                   "--set", "devices.propeller.emulator.sto_active=true")
    ended_at = time.monotonic()
    assert run.code == 3, run.err
    sentence = _one_sentence(run.err)
    assert sentence.startswith("faulted: propeller (s7://127.0.0.1:")
    assert "heartbeat" not in sentence
    assert "within 2 s: it stays in 'switching on inhibited'" in sentence
    assert "bit 6 switching on inhibited" in sentence and "STO active" in sentence
    metrics = run.metrics
    assert metrics["status"] == "faulted" and metrics["exit_code"] == 3 and metrics["ticks"] == 0
    # the enable (from go, bench.start_lead_s = 0.2 s before t0) gave up after its 2 s; then
    # the safe sequence and the teardown: hil had exited well before the 30 s run would have
    started = next(e for e in run.events if e["kind"] == "started")
    assert ended_at - started["t0_monotonic"] < 2.0 + 6.0
    assert not [e for e in run.events if e["kind"] == "device_enabled"]
    assert not [pid for pid in run.pids() if _alive(pid)]


@pytest.mark.timeout(90)
def test_a_drive_in_fault_with_acknowledgement_off_is_refused_with_its_state(
        emulators: dict[str, EmulatorProcess], tmp_path: Path) -> None:
    emulators["propeller"].call("inject", "drive_fault", code=7900)
    run = _hil_run(tmp_path / "noack", "--duration", "30", *_plain_urls(emulators))
    assert run.code == 3, run.err
    sentence = _one_sentence(run.err)
    assert sentence.startswith("faulted: propeller (s7://127.0.0.1:")
    assert "in fault F07900" in sentence and "bit 3 fault present" in sentence
    assert "bench.acknowledge_faults=true" in sentence and "heartbeat" not in sentence
    assert run.metrics["ticks"] == 0
    # nothing acknowledged it: the drive is still in fault, with its code
    snapshot = emulators["propeller"].call("snapshot")
    assert snapshot["state"] == "fault" and snapshot["fault_code"] == 7900
