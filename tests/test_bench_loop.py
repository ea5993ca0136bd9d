"""The bench's processes and supervision with a tiny in-process lag device (unit tests of the
loop; the end-to-end tests on the real emulators are in test_bench_run.py)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from bench_fakes import ENTRY_POINTS
from conftest import RegisterEntryPoint

from hil.bench.runner import RunOptions, run_bench
from hil.cli import main
from hil.config.checks import validate
from hil.config.loader import Config, resolve
from hil.controllers import diagnostics_of
from hil.data.parquet_ticks import CONFIG_KEY, STATUS_KEY, read_parquet_ticks
from hil.data.rundir import read_events, read_json, read_ticks, ticks_path
from hil.tick import MEASURED, ActuatorColumns, bench_fields, bench_row

pytestmark = pytest.mark.bench


@pytest.fixture(autouse=True)
def lag_backend(entry_points: RegisterEntryPoint) -> None:
    """The lag device, registered under ``hil.devices`` as a package would register it."""
    for group, name, target in ENTRY_POINTS:
        entry_points(group, name, target)


def _config(duration_s: float, propeller: str = "lag://speed_rad_s?tau=0.05",
            rudder: str = "lag://angle_rad?tau=0.03", rate_hz: float = 100.0,
            sections: dict[str, Any] | None = None, **bench: Any) -> Config:
    return resolve({"duration_s": duration_s, "controller": {"rate_hz": rate_hz},
                    "devices": {"propeller": {"url": propeller}, "rudder": {"url": rudder}},
                    "bench": {"realtime": {"controller_fifo_priority": 0}, **bench},
                    **(sections or {})})


def _run(config: Config, out: Path) -> int:
    """What ``hil run`` does with a bench config: validate, then run."""
    return run_bench(config, RunOptions(out=str(out), no_live=True, no_figures=True,
                                        faults=validate(config)))


def _ticks(run: Path) -> dict[str, np.ndarray]:
    return read_ticks(ticks_path(run))


@pytest.mark.timeout(60)
def test_a_short_run_completes_with_every_tick_recorded(tmp_path: Path) -> None:
    config = _config(1.0, rate_hz=200.0, device_rates_hz={"rudder": 100.0})
    assert config.scenario.controller.rate_hz == config.bench.control_rate_hz == 200.0  # one
    code = _run(config, tmp_path)
    assert code == 0
    # the run directory records the rate the controller really ran at on the bench
    recorded = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert recorded["controller"]["rate_hz"] == 200.0
    ticks = _ticks(tmp_path)
    assert np.array_equal(ticks["tick"], np.arange(200))
    # the table is ticks.parquet, each column with its unit, the config and status in it
    paper = [ActuatorColumns("propeller_speed_sp_rad_s", "propeller_speed_rad_s", "rad/s"),
             ActuatorColumns("rudder_angle_sp_rad", "rudder_angle_rad", "rad")]
    layout = bench_row(["propeller", "rudder"], bench_fields(paper), diagnostics_of("proposed"))
    columns, units, meta = read_parquet_ticks(tmp_path / "ticks.parquet")
    assert list(columns) == list(layout.names) and units == layout.units
    assert not set(MEASURED) & set(columns)  # exact sensors: no measured state recorded
    assert units["propeller_speed_sp_rad_s"] == "rad/s" and units["rudder_latency_us"] == "us"
    assert meta[STATUS_KEY] == "completed"
    assert meta[CONFIG_KEY] == (tmp_path / "config.yaml").read_text()
    assert not (tmp_path / "ticks.csv").exists()   # an export (record.csv, hil export)
    assert main(["export", str(tmp_path), "--csv"]) == 0
    exported = read_ticks(tmp_path / "ticks.csv")
    assert list(exported) == list(columns)
    assert all(np.array_equal(exported[k], v, equal_nan=True) for k, v in columns.items())
    steps = np.diff(ticks["t"]) / 0.005  # on the deadline grid; an overrun skips whole periods
    assert np.allclose(steps, np.round(steps)) and steps.min() >= 1 - 1e-9
    # what the device reported is what was recorded: tick k reports the lag driven by the
    # setpoint of tick k-1 (tau = 50 ms, 5 ms apart)
    sp, act = ticks["propeller_speed_sp_rad_s"], ticks["propeller_speed_rad_s"]
    predicted = act[:-1] + (sp[:-1] - act[:-1]) * (1.0 - np.exp(-0.005 / 0.05))
    assert act[0] == 0.0
    assert np.median(np.abs(predicted - act[1:])) < 0.05 * np.max(np.abs(sp))
    # the plant integrates forces from the *reported* speed: no thrust before the drive moves
    assert ticks["tau_u"][0] == 0.0 and ticks["tau_u"][-1] > 0.0
    metrics = read_json(tmp_path / "metrics.json")
    assert metrics["status"] == "completed" and metrics["ticks"] == 200
    assert metrics["devices"]["propeller"]["requests"] >= 200  # + the safe-state polls
    # the rudder at 100 Hz: exchanged on even ticks only, its latency NaN on the others
    rudder_latency = ticks["rudder_latency_us"]
    assert np.all(np.isfinite(rudder_latency[::2])) and np.all(np.isnan(rudder_latency[1::2]))
    assert 100 <= metrics["devices"]["rudder"]["requests"] < 150
    assert metrics["lateness_p99_us"] is not None
    events = read_events(tmp_path / "events.jsonl")
    kinds = [e["kind"] for e in events]
    assert kinds.index("started") < kinds.index("safe_state_sent") < kinds.index("finished")
    blocks = next(e for e in events if e["kind"] == "started")["shm"]
    # state, feedback, words, ring and the host-pause witness's record: all gone after the run
    assert len(blocks) == 5 and not set(blocks) & set(os.listdir("/dev/shm"))


@pytest.mark.timeout(60)
def test_a_device_that_vanishes_faults_the_run_and_the_other_is_made_safe(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = _run(_config(5.0, rudder="lag://angle_rad?tau=0.03&fail_after=50",
                        device_error_budget_s=0.1, sections={"record": {"csv": True}}),
                tmp_path)
    assert code == 3
    metrics = read_json(tmp_path / "metrics.json")
    assert metrics["status"] == "faulted"
    # record.csv: ticks.csv beside ticks.parquet, the same table, even for a faulted run
    table = read_parquet_ticks(tmp_path / "ticks.parquet")
    assert table[2][STATUS_KEY] == "faulted"
    exported = read_ticks(tmp_path / "ticks.csv")
    assert list(exported) == list(table[0]) and len(exported["tick"]) == metrics["ticks"]
    assert all(np.array_equal(exported[k], v, equal_nan=True) for k, v in table[0].items())
    assert "rudder" in metrics["reason"] and "link is down" in metrics["reason"]
    # failed exchanges are ridden through on the last value for device_error_budget_s
    # (0.1 s here: ~10 ticks), then the run stops; the failing tick's row is not recorded
    misses = [e for e in read_events(tmp_path / "events.jsonl") if e["kind"] == "device_error"]
    assert misses[0]["tick"] == 50 and misses[0]["consecutive"] == 1
    assert [e["consecutive"] for e in misses] == list(range(1, len(misses) + 1))
    assert metrics["ticks"] == misses[-1]["tick"]
    assert 0.08 <= misses[-1]["t"] - misses[0]["t"] < 0.3  # since the last good reply at 0.49
    events = read_events(tmp_path / "events.jsonl")
    safe = {e["device"]: e for e in events if e["kind"] == "safe_state"}
    assert safe["propeller"]["settled"] is True
    assert any(e["kind"] == "safe_state_failed" and e["device"] == "rudder" for e in events)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("faulted: ")


@pytest.mark.timeout(60)
def test_a_non_finite_plant_state_stops_the_run(tmp_path: Path) -> None:
    config = _config(5.0)
    config.faults.append("plant:nonfinite@tick=30")
    code = _run(config, tmp_path)
    assert code == 4
    metrics = read_json(tmp_path / "metrics.json")
    assert metrics["status"] == "faulted"
    assert "non-finite" in metrics["reason"] or "plant" in metrics["reason"]
    assert 30 <= metrics["ticks"] < 100
    kinds = [e["kind"] for e in read_events(tmp_path / "events.jsonl")]
    assert "fault_injected" in kinds and "safe_state" in kinds


@pytest.mark.timeout(60)
def test_a_start_later_than_the_start_lead_is_a_notice_and_the_run_goes_on(tmp_path: Path
                                                                           ) -> None:
    """With no lead at all, the controller builds its law after the start time: the run says
    how late it was ready and which setting buys the time; with the default lead it says
    nothing."""
    assert _run(_config(0.3, start_lead_s=0.0), tmp_path / "none") == 0
    notices = read_json(tmp_path / "none" / "metrics.json")["notices"]
    late = [n for n in notices if "bench.start_lead_s = 0 s" in n]
    assert len(late) == 1, notices
    assert late[0].startswith("the controller was ready for its first tick ")
    assert float(late[0].split("tick ")[1].split(" s")[0]) > 0.0
    events = read_events(tmp_path / "none" / "events.jsonl")
    assert [e["message"] for e in events if e["kind"] == "notice"] == notices
    assert _run(_config(0.3), tmp_path / "default") == 0
    assert not any("start_lead_s" in n
                   for n in read_json(tmp_path / "default" / "metrics.json")["notices"])
