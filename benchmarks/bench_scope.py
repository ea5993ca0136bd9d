"""The live scope's cost, in one sitting: the same bench run at each rate (default 100 Hz and
500 Hz) with no page, then with ``--web`` and a headless Chromium attached to it (alternating,
``--rounds`` times each), on the emulated V90/S7-1200 and SM150.

Prints per run: overruns, lateness p99 [us], the supervisor's CPU [% of one CPU] (the page's
server runs on a thread of it, 10 updates a second) and, with the browser, the latency from a
tick to its point on the browser's screen [ms], p50 / p95 / max: the page is given a listener
on the streamed rows' source that notes, at the first animation frame after each update (when
the browser paints it), the wall-clock time and the newest tick time it holds; each tick that
paint showed first is set against its deadline on the same clock (``t0`` + t, the run's
monotonic clock mapped to the wall clock in this process), so the figure includes the tick's own
exchange and its wait for the page's next update (up to 100 ms). The same against the moment
the update reached the page's data source (``tick_to_page_data_ms``, p50 / p95) splits the
figure: the feed's wait, the server and the websocket before it, the browser's redraw after.
``renderer_busy_percent``: how much of the run the page's renderer main thread was busy (all
its tasks, and of them script, layout and style recalculation; DevTools' Performance metrics):
an update waits for the previous one's redraw when this nears 100 %.
``--poll`` measures as before
instead (the newest tick time read from the page every ~50 ms, which adds the WebDriver call's
own round trip, 10-300 ms at load, to each figure).

    python benchmarks/bench_scope.py [--rates HZ ...] [--duration S] [--rounds N]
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

from web_browser import DOC, LATEST_T, chromium, open_page  # noqa: E402

HIL = str(Path(sys.executable).with_name("hil"))
CONFIG = ROOT / "bench_configs" / "v90_sm150.yaml"

LISTEN = DOC + """
const src = doc && doc.get_model_by_name('ticks');
if (!src) return false;
window.hilPainted = [];
src.streaming.connect(() => {
  const data = src.data;
  const t = data instanceof Map ? data.get('t') : data['t'];
  const latest = Number(t[t.length - 1]);
  const received = performance.timeOrigin + performance.now();
  requestAnimationFrame(() => window.hilPainted.push(
      [latest, performance.timeOrigin + performance.now(), received]));
});
return true;
"""
"""Note [newest tick time s, wall clock ms at the frame painted after each streamed update,
wall clock ms when the update reached the page's data source]."""

PAINTED = "return window.hilPainted || [];"

BUSY = ("TaskDuration", "ScriptDuration", "LayoutDuration", "RecalcStyleDuration")
"""Chromium's renderer main-thread times (the DevTools protocol's Performance.getMetrics, in s
since the page opened): all its tasks, and of them JavaScript, layout and style."""


def _renderer_times(driver: Any) -> dict[str, float]:
    """The page's renderer main-thread times now (:data:`BUSY`) and its clock [s]."""
    metrics = driver.execute_cdp_cmd("Performance.getMetrics", {})["metrics"]
    return {m["name"]: float(m["value"]) for m in metrics
            if m["name"] in (*BUSY, "Timestamp")}


def _started(run_dir: Path) -> dict[str, Any] | None:
    try:
        for line in (run_dir / "events.jsonl").read_text().splitlines():
            event = json.loads(line)
            if event["kind"] == "started":
                return dict(event)
    except (OSError, ValueError):
        return None
    return None


def _every_tick_lags(painted: list[list[float]], wall_t0: float, rate: float,
                     duration: float, at: int = 1) -> list[float]:
    """Each tick's latency [s]: the paint (``at`` 1; 2: the update's arrival in the page) that
    first showed it less its deadline; the ticks newer than one paint's newest and up to the
    next paint's are shown by the next."""
    lags: list[float] = []
    for before, after in zip(painted, painted[1:], strict=False):
        ticks = np.arange(round(before[0] * rate) + 1, round(after[0] * rate) + 1) / rate
        ticks = ticks[(ticks > 2.0) & (ticks < duration - 0.5)]
        lags.extend(after[at] / 1e3 - wall_t0 - ticks)
    return lags


def one_run(tmp: Path, rate: float, duration: float, web: bool, poll: bool = False
            ) -> dict[str, Any]:
    run_dir = tmp / f"run-{time.monotonic_ns()}"
    command = [HIL, "run", str(CONFIG), "--out", str(run_dir), "--no-live", "--no-figures",
               "--duration", str(duration), "--set", f"controller.rate_hz={rate:g}"]
    if rate > 200:   # one servo exchange at 115200 baud takes ~3 ms (benchmarks/bench_rt.py)
        command += ["--set", "devices.rudder.emulator.baud=1000000"]
    if web:
        command += ["--web", "--port", "0"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, cwd=ROOT)
    lags: list[float] = []
    arrivals: list[float] = []
    busy_from: dict[str, float] = {}
    busy_to: dict[str, float] = {}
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
                listening = not poll and bool(driver.execute_script(LISTEN))
                driver.execute_cdp_cmd("Performance.enable", {})
                busy_from = _renderer_times(driver)
                while (started := _started(run_dir)) is None and process.poll() is None:
                    time.sleep(0.05)
                t0 = float(started["t0_monotonic"]) if started else 0.0
                wall_t0 = t0 + time.time() - time.monotonic()
                while process.poll() is None:
                    if listening:
                        painted = driver.execute_script(PAINTED)
                        if time.monotonic() - t0 > duration - 0.5:
                            lags = _every_tick_lags(painted, wall_t0, rate, duration)
                            arrivals = _every_tick_lags(painted, wall_t0, rate, duration, 2)
                            busy_to = _renderer_times(driver)
                            break
                    else:
                        latest = driver.execute_script(LATEST_T)
                        now = time.monotonic() - t0
                        if latest is not None and 2.0 < now < duration - 0.5:
                            lags.append(now - float(latest) - 1.0 / rate)
                    time.sleep(0.05 if not listening else 0.25)
        process.communicate(timeout=duration + 60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    shutil.rmtree(run_dir, ignore_errors=True)
    out = {"web": web, "status": metrics["status"], "reason": metrics.get("reason"),
           "overruns": metrics["overruns"],
           "ticks": metrics["ticks"],
           "lateness_p99_us": metrics["lateness_p99_us"],
           "supervisor_cpu_percent": metrics["cpu_percent"].get("supervisor")}
    if lags:
        ms = np.array(lags) * 1000.0
        out["tick_to_browser_ms"] = [round(float(np.percentile(ms, q)), 1) for q in (50, 95)]
        out["tick_to_browser_max_ms"] = round(float(ms.max()), 1)
    if arrivals:
        ms = np.array(arrivals) * 1000.0
        out["tick_to_page_data_ms"] = [round(float(np.percentile(ms, q)), 1) for q in (50, 95)]
    if busy_to:
        span = busy_to["Timestamp"] - busy_from["Timestamp"]
        out["renderer_busy_percent"] = {key.removesuffix("Duration").lower(): round(
            100.0 * (busy_to[key] - busy_from[key]) / span, 1) for key in BUSY}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[100.0, 500.0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--poll", action="store_true",
                        help="measure the latency by polling the page (the earlier figure)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            for _ in range(args.rounds):
                for web in (False, True):
                    out = one_run(Path(tmp), rate, args.duration, web, args.poll)
                    print(json.dumps({"rate_hz": rate, **out}), flush=True)


if __name__ == "__main__":
    main()
