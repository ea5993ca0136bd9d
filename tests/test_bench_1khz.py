"""The bench at 1 kHz (bench_configs/v90_sm150_1khz.yaml, the servo's line at 1 Mbaud), on the
emulators: every tick exchanges with both devices, their exchanges overlap (the tick's
exchange time is that of the slower device, not the sum of both), and a device that dies
mid-run stops it with the other one safe, as at 100 Hz (tests/test_faults_bench.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil.bench.fault_audit import audit_run
from hil.cli import main
from hil.data.rundir import read_json, read_ticks, ticks_path

pytestmark = pytest.mark.bench

CONFIG = Path(__file__).resolve().parents[1] / "bench_configs" / "v90_sm150_1khz.yaml"
STORM_TOLERANT = ("--set", "bench.overrun_storm=1000000")
"""A run on a shared 2-CPU machine may overrun in bursts at 1 ms a tick: how many is the
benchmark's to say (benchmarks/bench_rt.py), not these tests'."""


def _run(out: Path, capsys: pytest.CaptureFixture[str], duration_s: float,
         *args: str) -> tuple[int, str]:
    capsys.readouterr()
    code = main(["run", str(CONFIG), "--duration", str(duration_s), "--no-live",
                 "--no-figures", "--out", str(out), *STORM_TOLERANT, *args])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    return code, captured.err.strip()


@pytest.mark.timeout(120)
def test_a_5_s_run_at_1_khz_exchanges_both_devices_every_tick_at_once(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code, err = _run(out, capsys, 5.0)
    assert code == 0, err
    metrics = read_json(out / "metrics.json")
    ticks = read_ticks(ticks_path(out))
    n = len(ticks["tick"])
    assert metrics["status"] == "completed" and metrics["ticks"] == n
    assert n == 5000   # 5 s of ticks at 1 ms (a missed deadline is skipped, not a tick)
    assert np.array_equal(ticks["tick"], np.arange(n))
    propeller, rudder = ticks["propeller_latency_us"], ticks["rudder_latency_us"]
    exchange = ticks["exchange_us"]
    # both devices answered on every tick, and the tick's exchange covers each of them
    assert np.all(np.isfinite(propeller)) and np.all(np.isfinite(rudder))
    assert np.all(np.isfinite(exchange))
    assert np.median(exchange / np.maximum(propeller, rudder)) >= 0.95
    # overlapped: one after the other, a tick's exchange would take the sum of the two
    assert np.median(exchange / (propeller + rudder)) < 0.85
    # no exchange failed (every tick's latency is finite, above); a reply that a pause of this
    # shared VM held past its timeout was asked again within its tick (a clean-clone CI run
    # saw one such servo retry in 5000; a 30 s run at 100 Hz three), and that is all
    for name in ("rudder", "propeller"):
        device = metrics["devices"][name]
        assert device["errors"] == device["retries"] == device["timeouts"], (name, device)
        assert device["errors"] <= 0.001 * n, (name, device)


@pytest.mark.timeout(120)
@pytest.mark.parametrize(("dead", "other"), [("propeller", "rudder"), ("rudder", "propeller")])
def test_a_device_killed_at_1_khz_stops_the_run_with_the_other_safe(
        dead: str, other: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code, err = _run(out, capsys, 3.0, "--fault", f"{dead}:kill_emulator@t=0.5")
    assert code == 3, err
    assert dead in err and f"{other} safe" in err, err
    audit = audit_run(out)
    assert audit.missing_files == [] and audit.contiguous and audit.rows_lost == 0
    [fault] = audit.faults
    assert fault.by is not None and fault.after_s is not None and fault.after_s <= 0.35
    # the other device was exchanged on every tick up to the stop, the dead one until it died
    ticks = read_ticks(ticks_path(out))
    assert np.all(np.isfinite(ticks[f"{other}_latency_us"]))
    assert float(ticks["t"][-1]) >= 0.5
