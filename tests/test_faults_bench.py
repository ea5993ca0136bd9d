"""Faults injected into whole bench runs (``hil run ... --fault``) on the emulators: each is
an event with its tick, detected within its bound (docs/faults.md), met with its documented
reaction, and the run directory is complete with a contiguous ``tick`` column; the leak check
of tests/conftest.py fails any orphan process, pty or socket.

Each run costs the bench's start-up (processes, emulators) and its safe stop: a few seconds.
So the faults the bench rides through (the reference faults whose run completes) share one run,
injected one after another at the times of :data:`SHARED_SCHEDULE`, each fault's assertions
checked on its own time window (from its injection to the next one's); a fault that stops
the run has a run of its own, shared by the tests that run that same command line. The
per-kind detection bounds of the device faults are tested faster, driver against emulator, in
test_faults_devices.py.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil.bench.fault_audit import RUN_FILES, RunAudit, audit_run
from hil.bench.fault_reference import REFERENCE_FAULTS, Expected
from hil.cli import main
from hil.config.faults import FaultSpec, parse_fault
from hil.data.rundir import read_events, read_json, read_ticks, ticks_path

pytestmark = pytest.mark.bench

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "bench_configs" / "v90_sm150.yaml"


def _run(tmp_path: Path, capsys: pytest.CaptureFixture[str], duration_s: float,
         *faults: str) -> tuple[int, str, Path]:
    out = tmp_path / "run"
    argv = ["run", str(SHIPPED), "--duration", str(duration_s), "--no-live", "--no-figures",
            "--out", str(out), "--set", "bench.realtime.controller_fifo_priority=0"]
    for spec in faults:
        argv += ["--fault", spec]
    capsys.readouterr()
    code = main(argv)
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    return code, captured.err.strip(), out


Ran = tuple[int, str, Path]
"""A run's exit code, its stderr and its run directory."""


@pytest.fixture(scope="module")
def shared_runs() -> dict[tuple[float, tuple[str, ...]], Ran]:
    """The runs of this module by command line (duration, faults): the first test that needs
    one runs it (inside that test, under its timeout and leak check), the others read it."""
    return {}


def _shared_run(shared_runs: dict[tuple[float, tuple[str, ...]], Ran],
                tmp_path_factory: pytest.TempPathFactory, capsys: pytest.CaptureFixture[str],
                duration_s: float, *faults: str) -> Ran:
    key = (duration_s, faults)
    if key not in shared_runs:
        shared_runs[key] = _run(tmp_path_factory.mktemp("shared"), capsys, duration_s, *faults)
    return shared_runs[key]


def _complete(audit: RunAudit) -> None:
    assert audit.missing_files == []
    assert audit.contiguous and audit.rows_lost == 0


def _by_spec(audit: RunAudit) -> dict[str, Any]:
    return {d.spec: d for d in audit.faults}


@pytest.mark.timeout(120)
def test_transient_faults_within_the_retry_budget_are_counted_and_the_run_completes(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    faults = ("rudder:drop_replies@t=0.5:n=1", "rudder:corrupt_replies@t=1:n=1",
              "controller:stall@t=1.5", "propeller:reply_latency@t=2:latency_s=0.002:"
              "duration_s=0.4")
    code, err, run = _run(tmp_path, capsys, 3.0, *faults)
    assert code == 0, err
    audit = audit_run(run)
    _complete(audit)
    assert audit.status == "completed" and audit.ticks == 300
    found = _by_spec(audit)
    assert set(found) == {"rudder:drop_replies@t=0.5:n=1", "rudder:corrupt_replies@t=1:n=1",
                          "controller:stall@t=1.5:factor=5",
                          "propeller:reply_latency@t=2:latency_s=0.002:duration_s=0.4"}
    for spec in ("rudder:drop_replies@t=0.5:n=1", "rudder:corrupt_replies@t=1:n=1"):
        d = found[spec]
        due = float(spec.split("t=")[1].split(":")[0])
        assert due <= d.t <= due + 0.1  # the first tick at or after its time
        assert d.by is not None and d.after_s is not None and d.after_s <= 0.1, d  # next tick
    stall = found["controller:stall@t=1.5:factor=5"]
    assert stall.by == "overrun_warning" and stall.after_s is not None and stall.after_s <= 1.0
    metrics = read_json(run / "metrics.json")
    rudder = metrics["devices"]["rudder"]
    assert rudder["errors_by_kind"].get("timeout", 0) >= 1     # the dropped reply
    assert rudder["errors_by_kind"].get("checksum", 0) >= 1    # the corrupted one
    assert rudder["retries"] >= 2                               # each retried within its tick
    assert metrics["missed_cycles"] >= 4                        # the 50 ms stall at 10 ms
    # the S7 replies were 2 ms late while the latency fault lasted (write and read: >= 4 ms)
    data = read_ticks(ticks_path(run))
    t, latency = data["t"], data["propeller_latency_us"]
    during = latency[(t > 2.05) & (t < 2.35) & np.isfinite(latency)]
    before = latency[(t > 0.2) & (t < 0.45) & np.isfinite(latency)]
    assert np.median(during) > 4000.0 > np.median(before)


@pytest.mark.timeout(120)
def test_a_non_finite_plant_state_stops_the_run_safely(
        shared_runs: dict[tuple[float, tuple[str, ...]], Ran],
        tmp_path_factory: pytest.TempPathFactory, capsys: pytest.CaptureFixture[str]) -> None:
    code, err, run = _shared_run(shared_runs, tmp_path_factory, capsys, SAFE_STOP_RUN_S,
                                 "plant:nonfinite@t=0.5")
    assert code == 4, err
    assert "non-finite" in err and "safe state: propeller" in err
    audit = audit_run(run)
    _complete(audit)
    assert audit.status == "faulted"
    assert len(audit.faults) == 1, (audit, err)
    [fault] = audit.faults
    assert fault.by is not None and fault.by.startswith("stop")
    assert fault.after_s is not None and fault.after_s <= 0.1  # the plant's next step
    safe = [e for e in read_events(run / "events.jsonl") if e["kind"] == "safe_state"]
    assert {e["device"] for e in safe} == {"propeller", "rudder"}


@pytest.mark.timeout(120)
def test_a_killed_servo_emulator_is_a_device_error_and_the_propeller_is_made_safe(
        shared_runs: dict[tuple[float, tuple[str, ...]], Ran],
        tmp_path_factory: pytest.TempPathFactory, capsys: pytest.CaptureFixture[str]) -> None:
    code, err, run = _shared_run(shared_runs, tmp_path_factory, capsys, SAFE_STOP_RUN_S,
                                 "rudder:kill_emulator@t=0.5")
    audit = audit_run(run)
    _complete(audit)
    assert code == 3, err
    assert "rudder" in err and "propeller safe" in err
    assert len(audit.faults) == 1, (audit, err)
    [fault] = audit.faults
    assert fault.by is not None and fault.after_s is not None and fault.after_s <= 0.35


SAFE_STOP_RUN_S = 3.0
"""The duration of a run a fault stops (at 0.5 s, well before it would end) [s]."""

MATRIX_RUN_S = 1.5
"""The duration of the run of a completing fault left out of :data:`SHARED_SCHEDULE` [s]."""

# The faults the bench rides through or degrades under (the run completes: exit 0), one
# after another in one run: spec of the reference (docs/faults.md) -> its time in the shared
# run [s]. Each fault's window runs from its injection to the next one's (the last one's to
# the run's end), at least 0.4 s; the controller's stall is first, with 1 s to itself (its
# detection bound, by an overrun warning, of which the clock gives at most one a second); each
# reply latency has 0.4 s before it free of faults of its device (its baseline) and lasts
# through the 0.05-0.4 s after it that is compared with that baseline.
SHARED_SCHEDULE: dict[str, float] = {
    "controller:stall@t=0.5:factor=5": 0.5,
    "propeller:reply_latency@t=0.5:latency_s=0.002:duration_s=0.5": 1.5,
    "rudder:drop_replies@t=0.5:n=1": 2.1,
    "propeller:link_down@t=0.5:duration_s=0.1": 2.5,
    "rudder:drop_replies@t=0.5:n=3": 2.9,
    "rudder:corrupt_replies@t=0.5:n=1": 3.3,
    "rudder:wrong_id_replies@t=0.5:n=1": 3.7,
    "rudder:noise_before_replies@t=0.5:n=1": 4.1,
    "rudder:silent@t=0.5:duration_s=0.1": 4.5,
    "rudder:reply_latency@t=0.5:latency_s=0.002": 5.3,
}
SHARED_RUN_S = 5.8
"""The shared run's duration: the last fault's 0.5 s window after its injection [s]."""

LATENCY_BASELINE_S = 0.4
"""The time before a reply-latency fault its baseline latency is taken over [s]."""


def _retimed(spec: str, t_s: float) -> FaultSpec:
    """The reference fault ``spec`` injected at ``t_s`` [s] instead."""
    return dataclasses.replace(parse_fault(spec), t_s=t_s)


def _shared_faults() -> list[FaultSpec]:
    """The shared run's faults in the order of their injection."""
    return [_retimed(spec, t) for spec, t in sorted(SHARED_SCHEDULE.items(), key=lambda i: i[1])]


def _window(spec: str) -> tuple[float, float]:
    """The shared run's time window of the reference fault ``spec``: [injection, next) [s]."""
    times = sorted(SHARED_SCHEDULE.values())
    start = SHARED_SCHEDULE[spec]
    later = [t for t in times if t > start]
    return start, (later[0] if later else SHARED_RUN_S)


def test_the_shared_schedule_keeps_each_fault_apart() -> None:
    """What the shared run's windows rely on: only completing reference faults, each window at
    least 0.4 s (the controller's 1 s), no fault outlasting its window (but the last), and
    0.4 s free of faults of its device before each reply latency, whose compared 0.05-0.4 s
    after it are inside its window."""
    reference = {e.spec: e for e in REFERENCE_FAULTS}
    assert all(reference[spec].exit_code == 0 for spec in SHARED_SCHEDULE)
    last = max(SHARED_SCHEDULE, key=SHARED_SCHEDULE.__getitem__)
    assert SHARED_SCHEDULE[last] + 0.5 <= SHARED_RUN_S

    def lasts(fault: FaultSpec) -> float:
        return float(fault.params.get("duration_s", 0.05))

    faults = {spec: _retimed(spec, t) for spec, t in SHARED_SCHEDULE.items()}
    for spec, fault in faults.items():
        start, end = _window(spec)
        assert round(end - start, 6) >= (1.0 if fault.target == "controller" else 0.4), spec
        assert spec == last or round(start + lasts(fault), 6) <= end, spec
        if fault.kind == "reply_latency":
            assert round(start + 0.4, 6) <= end, spec
            assert not [other for other in faults.values()
                        if other.target == fault.target and other.t_s is not None
                        and other.t_s < start
                        and round(other.t_s + lasts(other), 6)
                        > round(start - LATENCY_BASELINE_S, 6)], spec


# The whole matrix was 21 short bench runs (~85 s): the completing faults now share one run
# (SHARED_SCHEDULE), the 11 that stop the run have one each. Part of CI, since it is what shows
# each fault's documented reaction; HIL_FAULT_MATRIX=0 skips it for a quick local run.
MATRIX = os.environ.get("HIL_FAULT_MATRIX", "1") != "0"


@pytest.mark.skipif(not MATRIX, reason="HIL_FAULT_MATRIX=0: the fault matrix (12 bench runs) "
                    "is skipped (benchmarks/soak.py --matrix prints the same table)")
@pytest.mark.timeout(180)
@pytest.mark.parametrize("expected", REFERENCE_FAULTS, ids=[e.spec for e in REFERENCE_FAULTS])
def test_every_fault_kind_meets_its_documented_reaction(
        shared_runs: dict[tuple[float, tuple[str, ...]], Ran],
        tmp_path_factory: pytest.TempPathFactory, capsys: pytest.CaptureFixture[str],
        expected: Expected) -> None:
    if expected.spec in SHARED_SCHEDULE:
        _assert_in_shared_run(shared_runs, tmp_path_factory, capsys, expected)
        return
    duration_s = SAFE_STOP_RUN_S if expected.exit_code != 0 else MATRIX_RUN_S
    code, err, run = _shared_run(shared_runs, tmp_path_factory, capsys, duration_s,
                                 expected.spec)
    audit = audit_run(run)
    _complete(audit)
    assert code == expected.exit_code, err
    assert audit.status == ("completed" if expected.exit_code == 0 else "faulted")
    assert len(audit.faults) == 1, (audit, err)
    [fault] = audit.faults
    if expected.detect_s is not None:
        assert fault.after_s is not None and fault.after_s <= expected.detect_s, fault
    if expected.stop_s is not None:
        assert audit.stop_t is not None and audit.stop_t - fault.t <= expected.stop_s
    if expected.reaction == "degrade":
        _assert_degraded(run, expected.spec, fault.t)


def _assert_in_shared_run(shared_runs: dict[tuple[float, tuple[str, ...]], Ran],
                          tmp_path_factory: pytest.TempPathFactory,
                          capsys: pytest.CaptureFixture[str], expected: Expected) -> None:
    """The assertions of a single-fault run, on ``expected``'s window of the shared run: the
    run completes (exit 0, no row lost), every scheduled fault is injected once, in order, and
    this one is revealed within its bound (inside its window) and shows its degradation
    there."""
    faults = [str(f) for f in _shared_faults()]
    code, err, run = _shared_run(shared_runs, tmp_path_factory, capsys, SHARED_RUN_S, *faults)
    audit = audit_run(run)
    _complete(audit)
    assert code == expected.exit_code == 0, err
    assert audit.status == "completed"
    assert [d.spec for d in audit.faults] == faults, (audit, err)   # each once, none other
    start, end = _window(expected.spec)
    [fault] = [d for d in audit.faults
               if d.spec == str(_retimed(expected.spec, SHARED_SCHEDULE[expected.spec]))]
    assert start <= fault.t < start + 0.1   # the first tick at or after its time
    if expected.detect_s is not None:
        assert fault.after_s is not None and fault.after_s <= expected.detect_s, fault
        assert fault.t + fault.after_s < end, fault   # by an event inside its own window
    if expected.reaction == "degrade":
        _assert_degraded(run, expected.spec, fault.t, end)


def _assert_degraded(run: Path, spec: str, fault_t: float,
                     window_end: float | None = None) -> None:
    """A "degrade" row must show its degradation, not only complete: the injected reply
    latency in the device's exchange time, the stalled tick as skipped control cycles:
    metrics.json's ``missed_cycles`` of a run of its own, or (``window_end`` [s] given, in the
    shared run) the deadlines skipped between ``fault_t`` and ``window_end``, each a gap in
    the ``t`` column (over a whole run they add up to ``missed_cycles``)."""
    target, rest = spec.split(":", 1)
    if target == "controller":   # stall of factor periods: that many cycles missed
        factor = float(rest.split("factor=")[1].split(":")[0])
        metrics = read_json(run / "metrics.json")
        if window_end is None:
            assert metrics["missed_cycles"] >= factor - 1
            return
        t = read_ticks(ticks_path(run))["t"]
        period_s = 1.0 / float(metrics["rate_hz"])
        missed = np.round(np.diff(t) / period_s).astype(int) - 1
        assert int(missed.sum()) == metrics["missed_cycles"], missed   # what the gaps are
        inside = (t[:-1] >= fault_t - period_s / 2) & (t[1:] < window_end)
        assert int(missed[inside].sum()) >= factor - 1, missed[inside]
        return
    latency_s = float(rest.split("latency_s=")[1].split(":")[0])
    data = read_ticks(ticks_path(run))
    t, column = data["t"], data[f"{target}_latency_us"]
    before = np.nanmedian(column[(t < fault_t) & (t > max(0.1, fault_t - LATENCY_BASELINE_S))])
    after = np.nanmedian(column[(t > fault_t + 0.05) & (t < fault_t + 0.4)])
    # S7: the write and the read each wait latency_s; the servo's one reply does
    assert after - before > 0.8 * latency_s * 1e6, (before, after)


def test_run_files_are_what_the_recorder_writes() -> None:
    """The audit's idea of a complete run directory is the recorder's."""
    from hil.data import record

    assert set(RUN_FILES) == {record.CONFIG_FILE, record.TICKS_PARQUET, record.EVENTS_FILE,
                              record.METRICS_FILE}
