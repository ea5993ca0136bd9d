"""Ctrl-C during ``hil excite`` (the CLI in its own process, the servo emulator behind a pty in
its child): the exit is 130 after the device went through the safe sequence (the rudder back
at its centre and settled) and the run directory holds what was recorded, marked
interrupted."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

pytestmark = [pytest.mark.transport, pytest.mark.timeout(60)]


def _events(run: Path) -> list[dict[str, object]]:
    path = run / "events.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_ctrl_c_leaves_the_device_safe_and_the_run_recorded(tmp_path: Path) -> None:
    config = tmp_path / "servo.yaml"
    config.write_text(yaml.safe_dump({"devices": {"rudder": {"url": "emu://sm150"}}}))
    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "hil", "excite", str(config), "--device",
                             "rudder", "--duration", "30", "--out", str(run)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30.0
        while not any(e["kind"] == "excite" for e in _events(run)):
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr
            time.sleep(0.05)   # polling the events file for the start, with a deadline
        time.sleep(1.5)        # let it move the rudder away from the centre
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert err.strip() == "hil: interrupted"
    safe = [e for e in _events(run) if e["kind"] == "safe_state"]
    assert safe and safe[-1]["settled"] is True
    reading = safe[-1]["reading"]
    assert isinstance(reading, dict) and abs(reading["angle_rad"]) <= 0.01
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and metrics["ticks"] > 50
    table = pq.read_table(run / "ticks.parquet")
    assert table.num_rows == metrics["ticks"]
    assert table.schema.metadata[b"hil.status"] == b"interrupted"
    moved = table.column("rudder_angle_rad").to_numpy()
    assert abs(moved).max() > 0.05   # it was away from the centre when stopped
