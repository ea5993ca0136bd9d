"""The live scope's cost, in one sitting: the same bench run at a rate (default 100 Hz) with
no page, then with ``--web`` and a headless Chromium attached to it (alternating, ``--rounds``
times each), on the emulated V90/S7-1200 and SM150.

Prints per run: overruns, lateness p99 [us], the supervisor's CPU [% of one CPU] (the page's
server runs on a thread of it, 10 updates a second) and, with the browser, the latency from a
tick to its point in the browser [ms]: every ~50 ms the browser's latest tick time is read and
compared with the run's clock at that moment (an upper bound: it includes the script call's own
round trip), p50 / p95 / max.

    python benchmarks/bench_scope.py [--rate HZ] [--duration S] [--rounds N]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from web_browser import LATEST_T, chromium, open_page  # noqa: E402

HIL = str(Path(sys.executable).with_name("hil"))
CONFIG = ROOT / "bench_configs" / "v90_sm150.yaml"


def _started(run_dir: Path) -> dict[str, Any] | None:
    try:
        for line in (run_dir / "events.jsonl").read_text().splitlines():
            event = json.loads(line)
            if event["kind"] == "started":
                return dict(event)
    except (OSError, ValueError):
        return None
    return None


def one_run(tmp: Path, rate: float, duration: float, web: bool) -> dict[str, Any]:
    run_dir = tmp / f"run-{time.monotonic_ns()}"
    command = [HIL, "run", str(CONFIG), "--out", str(run_dir), "--no-live", "--no-figures",
               "--duration", str(duration), "--set", f"controller.rate_hz={rate:g}"]
    if web:
        command += ["--web", "--port", "0"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, cwd=ROOT)
    lags: list[float] = []
    try:
        if web:
            assert process.stdout is not None
            url = ""
            while not url and process.poll() is None:
                line = process.stdout.readline()
                if line.startswith("live scope: "):
                    url = line.split(": ", 1)[1].strip()
            with chromium(tmp / "profile") as driver:
                open_page(driver, url)
                while (started := _started(run_dir)) is None and process.poll() is None:
                    time.sleep(0.05)
                t0 = float(started["t0_monotonic"]) if started else 0.0
                while process.poll() is None:
                    latest = driver.execute_script(LATEST_T)
                    now = time.monotonic() - t0
                    if latest is not None and 2.0 < now < duration - 0.5:
                        lags.append(now - float(latest) - 1.0 / rate)
                    time.sleep(0.05)
        process.communicate(timeout=duration + 60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    shutil.rmtree(run_dir, ignore_errors=True)
    out = {"web": web, "overruns": metrics["overruns"], "ticks": metrics["ticks"],
           "lateness_p99_us": metrics["lateness_p99_us"],
           "supervisor_cpu_percent": metrics["cpu_percent"].get("supervisor")}
    if lags:
        ms = np.array(lags) * 1000.0
        out["tick_to_browser_ms"] = [round(float(np.percentile(ms, q)), 1) for q in (50, 95)]
        out["tick_to_browser_max_ms"] = round(float(ms.max()), 1)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            for web in (False, True):
                print(json.dumps(one_run(Path(tmp), args.rate, args.duration, web)),
                      flush=True)


if __name__ == "__main__":
    main()
