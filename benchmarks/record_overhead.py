"""What writing the tick table costs a faster-than-real-time run, as CSV and as Parquet.

Runs the paper's scenario (shortened) with no recorder (the baseline, measured in the same run),
with the recorder ``hil run`` uses (``SharedTickWriter``: a child writes the loop's own table
from shared memory), with the table written once after the run (``ParquetTickWriter.
write_block``: a campaign's point), and with the per-row writers (the CSV ``TickWriter`` in
this process, ``BackgroundTickWriter`` formatting in a child, ``ParquetTickWriter`` in this
process and ``BackgroundParquetWriter`` in a child, each fed one row per tick), interleaved,
several times each; prints ticks/s p50/p99 over the repeats, the cost of recording per tick,
the ratio of each run's wall time to the baseline's and the size of the table (a child
writer's start-up and its finishing the file are in the wall time).

    python benchmarks/record_overhead.py [--duration S] [--repeats N] [--only MODE,...]
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hil.config.loader import load_config
from hil.data.parquet_ticks import BackgroundParquetWriter, ParquetTickWriter
from hil.data.record import BackgroundTickWriter, TickWriter
from hil.data.shared_ticks import SharedTickWriter
from hil.sim.loop import rows_of, simulate
from hil.sim.run import CsvRecorder

PAPER = Path(__file__).resolve().parents[1] / "bench_configs" / "sil_paper.yaml"

ROW = rows_of(load_config(PAPER).scenario).layout
"""The paper's run's columns (the proposed controller's diagnostics included) and units."""

SHARED = "SharedTickWriter"
"""The recorder of ``hil run``, ``hil compare`` and the bench-less runs."""
AFTER = "ParquetTickWriter.write_block"
"""The table written in one go once the run is over (a campaign's point)."""

WRITERS: dict[str, Callable[[Path], Any]] = {
    "TickWriter": lambda out: TickWriter(out / "ticks.csv", ROW.names),
    "BackgroundTickWriter": lambda out: BackgroundTickWriter(out / "ticks.csv", ROW.names),
    "ParquetTickWriter": lambda out: ParquetTickWriter(out / "ticks.parquet", ROW.names,
                                                       ROW.units),
    "BackgroundParquetWriter": lambda out: BackgroundParquetWriter(
        out / "ticks.parquet", ROW.names, ROW.units),
}


def one_run(mode: str, duration_s: float, out: Path) -> tuple[float, int]:
    """Wall time [s] of one run, the tick table closed (every row on disk) included, and the
    table's size [bytes]."""
    scenario = dataclasses.replace(load_config(PAPER).scenario, duration_s=duration_s)
    for old in out.iterdir():
        old.unlink()
    started = time.perf_counter()
    if mode == "none":
        simulate(scenario)
    elif mode == SHARED:
        planned = round(duration_s * scenario.controller.rate_hz)
        with contextlib.closing(SharedTickWriter(out / "ticks.parquet", ROW.names, ROW.units,
                                                 planned, stored=ROW.stored)) as shared:
            simulate(scenario, table=shared)
    elif mode == AFTER:
        with contextlib.closing(ParquetTickWriter(out / "ticks.parquet", ROW.names, ROW.units,
                                                  stored=ROW.stored)) as after:
            after.write_block(simulate(scenario).data)
    else:
        with contextlib.closing(WRITERS[mode](out)) as writer:
            simulate(scenario, CsvRecorder(writer, rows_of(scenario)))
    wall = time.perf_counter() - started
    return wall, sum(f.stat().st_size for f in out.iterdir())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=200.0,
                        help="simulated seconds (default: the paper's run, as hil run makes it; "
                             "a child writer's ~0.3 s start-up shows in runs shorter than that)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only", metavar="MODE,...", default="",
                        help=f"these recorders only (besides none), of {SHARED}, {AFTER}, "
                             + ", ".join(WRITERS))
    args = parser.parse_args()
    ticks = round(args.duration * 1000)
    modes = ("none", *([m for m in args.only.split(",") if m] or (SHARED, AFTER, *WRITERS)))
    walls: dict[str, list[float]] = {m: [] for m in modes}
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for mode in modes:
                seconds, sizes[mode] = one_run(mode, args.duration, Path(tmp))
                walls[mode].append(seconds)
    base = np.array(walls["none"])
    print(f"{ticks} ticks of {len(ROW)} columns, {args.repeats} repeats each")
    # ticks/s at the median and at the 99th percentile of wall time (the slow end)
    print(f"{'recorder':<30}{'ticks/s p50':>12}{'p99':>10}{'us/tick rec':>13}{'ratio p50':>11}"
          f"{'p99':>7}{'MB':>8}{'B/tick':>8}")
    for mode in modes:
        wall = np.array(walls[mode])
        rate = ticks / wall
        ratio = wall / base
        extra_us = (np.median(wall) - np.median(base)) / ticks * 1e6
        print(f"{mode:<30}{np.percentile(rate, 50):>12,.0f}{np.percentile(rate, 1):>10,.0f}"
              f"{extra_us:>13.1f}{np.percentile(ratio, 50):>11.2f}"
              f"{np.percentile(ratio, 99):>7.2f}{sizes[mode] / 1e6:>8.2f}"
              f"{sizes[mode] / ticks:>8.0f}")


if __name__ == "__main__":
    main()
