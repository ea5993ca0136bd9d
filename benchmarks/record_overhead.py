"""What writing ticks.csv costs a faster-than-real-time run.

Runs the paper's scenario (shortened) with no recorder (the baseline, measured in the same run),
with the in-process TickWriter and with the BackgroundTickWriter (formatting in a child
process), interleaved, several times each; prints ticks/s p50/p99 over the repeats, the cost of
recording per tick and the ratio of each run's wall time to the baseline's.

    python benchmarks/record_overhead.py [--duration S] [--repeats N]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from hil.config.loader import load_config
from hil.data.record import BackgroundTickWriter, TickWriter
from hil.sim.loop import TICK_COLUMNS, simulate
from hil.sim.run import CsvRecorder

PAPER = Path(__file__).resolve().parents[1] / "bench_configs" / "sil_paper.yaml"


def one_run(mode: str, duration_s: float, out: Path) -> float:
    """Wall time [s] of one run, the tick table closed (every row on disk) included."""
    scenario = dataclasses.replace(load_config(PAPER).scenario, duration_s=duration_s)
    started = time.perf_counter()
    if mode == "none":
        simulate(scenario)
    else:
        cls = TickWriter if mode == "TickWriter" else BackgroundTickWriter
        with cls(out / f"{mode}.csv", TICK_COLUMNS) as writer:
            simulate(scenario, CsvRecorder(writer))
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    ticks = round(args.duration * 1000)
    modes = ("none", "TickWriter", "BackgroundTickWriter")
    walls: dict[str, list[float]] = {m: [] for m in modes}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for mode in modes:
                walls[mode].append(one_run(mode, args.duration, Path(tmp)))
    base = np.array(walls["none"])
    print(f"{ticks} ticks of {len(TICK_COLUMNS)} columns, {args.repeats} repeats each")
    # ticks/s at the median and at the 99th percentile of wall time (the slow end)
    print(f"{'recorder':<22}{'ticks/s p50':>12}{'p99':>10}{'us/tick rec':>13}{'ratio p50':>11}"
          f"{'p99':>7}")
    for mode in modes:
        wall = np.array(walls[mode])
        rate = ticks / wall
        ratio = wall / base
        extra_us = (np.median(wall) - np.median(base)) / ticks * 1e6
        print(f"{mode:<22}{np.percentile(rate, 50):>12,.0f}{np.percentile(rate, 1):>10,.0f}"
              f"{extra_us:>13.1f}{np.percentile(ratio, 50):>11.2f}"
              f"{np.percentile(ratio, 99):>7.2f}")


if __name__ == "__main__":
    main()
