"""What a bench run costs beyond its ticks: start-up and shut-down, in one process that runs the
bench several times (as a test session or a campaign of bench points does).

    python benchmarks/bench_start.py [--config FILE] [--duration S] [--repeat N]

Runs ``hil run CONFIG --duration S`` (emulated devices by default) ``--repeat`` times through
``hil.cli.main`` after one warm-up run (the process's fork server and imports), and prints,
p50 and max over the runs: the wall time of a run, its overhead (wall time less the duration),
and the phases the run's events time: the children's start (plant and controller started to
both ready, the emulators' start included), the lead (ready to the first tick's deadline
``t0``), and the end (the last deadline to the controller's ``process_done``: the safe
sequence, the devices and the emulators closed).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import tempfile
import time
from pathlib import Path

from hil.bench.child import start_fork_server
from hil.cli import main
from hil.data.rundir import read_events

CONFIG = Path(__file__).resolve().parents[1] / "bench_configs" / "v90_sm150.yaml"


def one_run(config: Path, duration_s: float, out: Path) -> dict[str, float]:
    """One run's wall time and phases [s]."""
    start = time.monotonic()
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(config), "--duration", f"{duration_s:g}", "--out", str(out),
                     "--no-live", "--no-figures"])
    wall = time.monotonic() - start
    if code != 0:
        raise SystemExit(f"the run exited {code}: see {out}/events.jsonl")
    events = read_events(out / "events.jsonl")
    spawned = min(e["monotonic_s"] for e in events if e["kind"] == "process_started")
    started = next(e for e in events if e["kind"] == "started")
    done = next(e["monotonic_s"] for e in events
                if e["kind"] == "process_done" and e.get("process") == "controller")
    t0 = float(started["t0_monotonic"])
    return {"wall": wall, "overhead": wall - duration_s,
            "children start": started["monotonic_s"] - spawned,
            "lead": t0 - started["monotonic_s"], "end": done - (t0 + duration_s)}


def main_() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=CONFIG)
    parser.add_argument("--duration", type=float, default=0.5, help="each run's length [s]")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    start_fork_server()
    runs: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory(prefix="hil-bench-start-") as tmp:
        one_run(args.config, args.duration, Path(tmp) / "warm-up")
        for k in range(args.repeat):
            runs.append(one_run(args.config, args.duration, Path(tmp) / f"run{k}"))
    print(f"{args.config.name}, {args.duration:g} s runs, {args.repeat} after a warm-up")
    print(f"{'phase':<16}{'p50 [s]':>9}{'max [s]':>9}")
    for phase in runs[0]:
        values = [r[phase] for r in runs]
        print(f"{phase:<16}{statistics.median(values):9.3f}{max(values):9.3f}")


if __name__ == "__main__":
    main_()
