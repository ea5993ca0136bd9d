"""The live scope's page alone: its cost in the browser, without a bench beside it.

Synthetic rows of the shipped ``v90_sm150.yaml``'s layout (every column a sine of the wall
clock, ``--rate`` rows a second) are shared as a bench run shares them (a row ring in shared
memory named by the run directory's ``started`` event), read by the scope's own feed and
server on 127.0.0.1 and drawn by a headless Chromium, as ``hil run --web`` serves and draws a
run; no bench, devices or emulators take CPU, so the figures are the page's and change little
from one run to the next (``benchmarks/bench_scope.py`` measures the page beside a bench run).

Prints per round: the renderer main thread's work per update [ms] (DevTools' Performance
metrics: all its tasks over the updates painted), its busy share [%] (all tasks, and of them
script, layout and style recalculation), and the latency from a row's time to the first frame
painted after the update that brought it, and to that update's arrival [ms, p50 / p95]; then
the medians over the rounds. ``--profile`` adds the renderer's CPU profile of one round: the
functions with the most samples, by self time.

    python benchmarks/bench_page.py [--rate HZ] [--duration S] [--rounds N] [--profile]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import sys
import tempfile
import threading
import time
from array import array
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from bench_scope import BUSY, LISTEN, PAINTED, _every_tick_lags, _renderer_times  # noqa: E402
from web_browser import chromium, open_page  # noqa: E402

from hil.bench.layout import WORDS, row_layout  # noqa: E402
from hil.config.loader import Config, load_config  # noqa: E402
from hil.data.rundir import EVENTS_FILE  # noqa: E402
from hil.realtime.shm import RowRing, WordBlock  # noqa: E402
from hil.web.access import access  # noqa: E402
from hil.web.feed import Feed  # noqa: E402
from hil.web.server import ScopeServer  # noqa: E402

CONFIG = ROOT / "bench_configs" / "v90_sm150.yaml"
SETTLE_S = 2.0
"""Seconds the page runs before the measurement starts (its first load done)."""


class SyntheticRun:
    """What a bench run shares with its scope, without the bench: a row ring and a words
    block in shared memory, and a run directory whose ``started`` event names them (as
    :mod:`hil.bench.supervisor` writes it), filled by a thread at ``rate_hz`` rows a second
    from the wall clock (row k at ``k / rate_hz`` s after :attr:`wall_t0`, every column a
    sine of its own phase, ``t`` and ``tick`` exact) and drained as the supervisor drains
    it. The scope reads it through the real :class:`~hil.web.feed.Feed`."""

    def __init__(self, run_dir: Path, config: Config, rate_hz: float) -> None:
        self.names = row_layout(config).names
        self.rate_hz = rate_hz
        self.ring = RowRing.create(len(self.names), int(4 * rate_hz) + 64)
        self.words = WordBlock.create(WORDS)
        started = {"kind": "started", "tick": 0, "t": 0.0, "rate_hz": rate_hz,
                   "duration_s": 3600.0, "shm": ["-", "-", self.words.name, self.ring.name],
                   "ring": {"name": self.ring.name, "width": len(self.names),
                            "capacity": self.ring.capacity}}
        (run_dir / EVENTS_FILE).write_text(json.dumps(started) + "\n")
        self.wall_t0 = time.time()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._fill, daemon=True)
        self._thread.start()

    def _fill(self) -> None:
        phase = np.arange(len(self.names)) * 0.37
        i_t, i_tick = self.names.index("t"), self.names.index("tick")
        made = 0
        while not self._done.wait(0.5 / self.rate_hz):
            due = int((time.time() - self.wall_t0) * self.rate_hz)
            for k in range(made, due):
                t = k / self.rate_hz
                row = array("d", 3.0 * np.sin(0.5 * t + phase))
                row[i_t], row[i_tick] = t, k
                self.ring.push(row)
            made = max(made, due)
            self.ring.drain()

    def close(self) -> None:
        self._done.set()
        self._thread.join()
        self.ring.close()
        self.words.close()


def _profile(driver: Any, seconds: float, top: int = 15) -> list[tuple[float, str]]:
    """The renderer's CPU profile over ``seconds``: the ``top`` functions by self time [%]."""
    driver.execute_cdp_cmd("Profiler.enable", {})
    driver.execute_cdp_cmd("Profiler.setSamplingInterval", {"interval": 200})
    driver.execute_cdp_cmd("Profiler.start", {})
    time.sleep(seconds)   # the profiled interval itself
    profile = driver.execute_cdp_cmd("Profiler.stop", {})["profile"]
    frames = {n["id"]: n["callFrame"] for n in profile["nodes"]}
    counts = Counter(f"{frames[s]['functionName'] or '(anonymous)'}"
                     f" {frames[s]['url'].split('/')[-1].split('?')[0]}:{frames[s]['lineNumber']}"
                     for s in profile["samples"])
    total = max(1, len(profile["samples"]))
    return [(round(100.0 * n / total, 1), name) for name, n in counts.most_common(top)]


def one_round(tmp: Path, rate_hz: float, duration_s: float, profile: bool) -> dict[str, Any]:
    """Serve the synthetic feed, draw it for ``duration_s`` after :data:`SETTLE_S`, measure."""
    config = load_config(CONFIG)
    run = SyntheticRun(tmp, config, rate_hz)
    feed = Feed(tmp, config)
    with contextlib.closing(run), ScopeServer(feed, access(None, 0, None)).start() as server, \
            chromium(tmp / "profile") as driver:
        open_page(driver, server.url)
        if not driver.execute_script(LISTEN):
            raise RuntimeError("the page has no 'ticks' source to listen to")
        driver.execute_cdp_cmd("Performance.enable", {})
        time.sleep(SETTLE_S)   # the first load's work is not the page's steady cost
        before, first = _renderer_times(driver), len(driver.execute_script(PAINTED))
        top = _profile(driver, duration_s) if profile else []
        if not profile:
            time.sleep(duration_s)   # the measured interval itself
        after, painted = _renderer_times(driver), driver.execute_script(PAINTED)[first:]
    span = after["Timestamp"] - before["Timestamp"]
    task = after["TaskDuration"] - before["TaskDuration"]
    out: dict[str, Any] = {
        "updates_per_s": round(len(painted) / span, 1),
        "task_ms_per_update": round(1000.0 * task / max(1, len(painted)), 1),
        "busy_percent": {key.removesuffix("Duration").lower():
                         round(100.0 * (after[key] - before[key]) / span, 1) for key in BUSY}}
    for name, at in (("row_to_paint_ms", 1), ("row_to_page_data_ms", 2)):
        ms = 1000.0 * np.array(_every_tick_lags(painted, run.wall_t0, rate_hz, np.inf, at))
        out[name] = [round(float(np.percentile(ms, q)), 1) for q in (50, 95)]
    if top:
        out["profile_self_percent"] = top
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=100.0, help="rows a second [Hz]")
    parser.add_argument("--duration", type=float, default=8.0, help="seconds measured a round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--profile", action="store_true",
                        help="profile the renderer in the first round")
    args = parser.parse_args()
    rounds = []
    for k in range(args.rounds):
        with tempfile.TemporaryDirectory(prefix="hil-bench-page-") as tmp:
            result = one_round(Path(tmp), args.rate, args.duration, args.profile and k == 0)
        rounds.append(result)
        print(json.dumps(result), flush=True)
    print(json.dumps({"median": {
        "task_ms_per_update": statistics.median(r["task_ms_per_update"] for r in rounds),
        "busy_percent": statistics.median(r["busy_percent"]["task"] for r in rounds),
        "row_to_paint_ms_p95": statistics.median(r["row_to_paint_ms"][1] for r in rounds)}}))


if __name__ == "__main__":
    main()
