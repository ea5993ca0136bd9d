"""A campaign run serially and on an embedded LocalCluster with 2 workers: speed-up and the
campaign's per-point overhead.

The same 64-point campaign (the paper's scenario shortened to ``--duration`` s, a grid over
the look-ahead distance) runs with ``workers=1`` (in this
process) and ``workers=2`` (LocalCluster, cluster start-up included), each into a fresh
directory. Prints each run's wall time, the ratio, and the overhead per point: wall time x
workers minus the points' own simulation time (``elapsed_s`` in their metrics, which already
includes recording ticks.csv), per point, against a point's mean time. Both runs' summaries
must be equal (apart from wall-time columns). A pure CPU task's speed-up on a LocalCluster of 2
workers, measured last, says what the machine's load left to gain.

    python benchmarks/bench_campaign.py [--duration S] [--points N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from hil.campaign.spec import CampaignSpec
from hil.campaign.summary import WALL_TIME_COLUMNS
from hil.campaign.sweep import run_campaign
from hil.config.loader import load_config

PAPER = Path(__file__).resolve().parents[1] / "bench_configs" / "sil_paper.yaml"


def spec_of(points: int, workers: int) -> CampaignSpec:
    """``points`` points: a grid of that many look-ahead distances (1 m, 1.25 m, ...)."""
    return CampaignSpec(grid={"controller.lookahead_m": [1.0 + 0.25 * i for i in range(points)]},
                        workers=workers)


def run(duration: float, points: int, workers: int, out: Path) -> tuple[float, list[dict]]:
    config = load_config(PAPER, [f"duration_s={duration}"])
    started = time.perf_counter()
    result = run_campaign(config, spec_of(points, workers), out)
    return time.perf_counter() - started, result.rows


def spin(n: int) -> int:
    """A pure CPU task: ``n`` iterations of integer arithmetic."""
    total = 0
    for i in range(n):
        total = (total + i * i) % 1_000_003
    return total


def calibrate(tasks: int = 16, n: int = 3_000_000) -> float:
    """The speed-up a pure CPU task gets from a LocalCluster of 2 workers on this machine now
    (the ceiling for the campaign's ratio under the same load)."""
    from distributed import Client, LocalCluster

    started = time.perf_counter()
    for _ in range(tasks):
        spin(n)
    serial = time.perf_counter() - started
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        client.submit(spin, 1).result()  # workers up before the clock starts
        started = time.perf_counter()
        client.gather(client.map(spin, [n] * tasks, pure=False))
        parallel = time.perf_counter() - started
    return serial / parallel


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated s per point")
    parser.add_argument("--points", type=int, default=64)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        walls, point_s = {}, {}
        rows = {}
        for workers in (1, 2):
            wall, rows[workers] = run(args.duration, args.points, workers,
                                      Path(tmp) / f"w{workers}")
            walls[workers] = wall
            point_s[workers] = np.array([r["elapsed_s"] for r in rows[workers]])
    same = ([{k: v for k, v in r.items() if k not in WALL_TIME_COLUMNS} for r in rows[1]]
            == [{k: v for k, v in r.items() if k not in WALL_TIME_COLUMNS} for r in rows[2]])
    print(f"{args.points} points of {args.duration:g} s simulated at 1 kHz; summaries equal: "
          f"{same}")
    print(f"{'workers':>8}{'wall s':>9}{'point s mean':>14}{'overhead/point s':>18}"
          f"{'overhead %':>12}")
    for workers in (1, 2):
        mean = float(point_s[workers].mean())
        overhead = (walls[workers] * workers - point_s[workers].sum()) / args.points
        print(f"{workers:>8}{walls[workers]:>9.2f}{mean:>14.3f}{overhead:>18.3f}"
              f"{100 * overhead / mean:>12.1f}")
    print(f"speed-up serial / LocalCluster(2): {walls[1] / walls[2]:.2f}x "
          f"(a pure CPU task, same machine, same load: {calibrate():.2f}x)")


if __name__ == "__main__":
    main()
