"""Speed of the faster-than-real-time simulation against a bare plant step, in the same run.

    python benchmarks/bench_sim.py [--repeat N] [--controller NAME]

Measures the 200 s Section 5 run at 1 kHz through ``hil.sim.loop.simulate`` (controller + RK4
plant + disturbance + in-memory recording of every tick), and a bare loop of ``rk4_step`` on
the same plant for the same number of steps. Prints medians over the repetitions, p50/p99 of
the per-tick cost over the run's ~100 progress chunks, and the ratio tick / bare step.
Targets (issue 2): whole run < 4 s (>= 50,000 ticks/s), a tick <= 8x a bare plant step.
The controller is loaded as a run loads it: through its ``hil.controllers`` entry point
(``--controller`` also takes an import path ``package.module:Class``).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

from hil.config.scenario import Scenario
from hil.controllers import build_controller
from hil.sim.loop import simulate
from plant.model import Coefficients, rk4_step
from plant.paths import build_path


def bare_plant(n: int, dt: float) -> float:
    """Seconds for n RK4 steps of the plant alone (constant inputs and disturbance)."""
    c = Coefficients(Scenario().plant.vehicle)
    state = Scenario().plant.initial.state()
    d = (0.05, -0.02, 0.01)
    start = time.perf_counter()
    for _ in range(n):
        state = rk4_step(c, state, 120.0, 3.0, d, dt)
    return time.perf_counter() - start


def controller_only(scenario: Scenario, n: int) -> float:
    """Seconds for n controller steps on a fixed measured state."""
    spec = scenario.controller
    dt = 1.0 / spec.rate_hz
    ctl = build_controller(spec, scenario.plant.vehicle, build_path(scenario.path),
                           scenario.limits, dt)
    state = scenario.plant.initial.state()
    ctl.reset(0.0, state)
    step = ctl.step
    start = time.perf_counter()
    for k in range(n):
        step(k * dt, state)
    return time.perf_counter() - start


def full_run(scenario: Scenario) -> tuple[float, float, list[float]]:
    """(wall seconds of simulate(), seconds of its tick loop, per-tick seconds per chunk)."""
    marks: list[tuple[float, float]] = []
    n = int(round(scenario.duration_s * scenario.controller.rate_hz))

    def progress(fraction: float) -> None:
        marks.append((time.perf_counter(), fraction))

    start = time.perf_counter()
    result = simulate(scenario, progress=progress)
    wall = time.perf_counter() - start
    per_tick = [(t1 - t0) / ((f1 - f0) * n)
                for (t0, f0), (t1, f1) in zip(marks, marks[1:], strict=False) if f1 > f0]
    return wall, result.elapsed_s, per_tick


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--controller", default="proposed")
    args = parser.parse_args()
    base = Scenario()
    scenario = dataclasses.replace(
        base, controller=dataclasses.replace(base.controller, name=args.controller))
    n = int(round(scenario.duration_s * scenario.controller.rate_hz))
    dt = 1.0 / scenario.controller.rate_hz

    walls, loops, bares, ctls, chunks = [], [], [], [], []
    for _ in range(args.repeat):
        wall, loop, per_tick = full_run(scenario)
        walls.append(wall)
        loops.append(loop)
        chunks.extend(per_tick)
        bares.append(bare_plant(n, dt))
        ctls.append(controller_only(scenario, n))
    wall, loop = statistics.median(walls), statistics.median(loops)
    bare, ctl = statistics.median(bares), statistics.median(ctls)
    tick_us, bare_us = loop / n * 1e6, bare / n * 1e6
    p50, p99 = np.percentile(np.array(chunks) * 1e6, [50, 99])
    print(f"{args.controller}, {scenario.duration_s:.0f} s at {scenario.controller.rate_hz:.0f} Hz"
          f" = {n} ticks, median of {args.repeat}")
    print(f"  simulate() wall        {wall:6.2f} s   ({n / wall:9,.0f} ticks/s incl. set-up "
          f"and metrics)")
    print(f"  tick loop              {loop:6.2f} s   ({n / loop:9,.0f} ticks/s, "
          f"{tick_us:5.2f} us/tick; per-chunk p50 {p50:.2f} us, p99 {p99:.2f} us)")
    print(f"  controller step alone  {ctl:6.2f} s   ({ctl / n * 1e6:5.2f} us/step)")
    print(f"  bare RK4 plant step    {bare:6.2f} s   ({n / bare:9,.0f} steps/s, "
          f"{bare_us:5.2f} us/step)")
    print(f"  ratio tick / bare step {tick_us / bare_us:6.2f}x   (target <= 8x; "
          f"whole run target < 4 s: {'met' if wall < 4.0 else 'NOT met'})")


if __name__ == "__main__":
    main()
