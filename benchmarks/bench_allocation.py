"""Cost per tick of the control allocation, per actuator set, against today's Allocation in the
same run.

    python benchmarks/bench_allocation.py [--calls N] [--seed S]

Times one ``setpoints(tau_u, tau_r, u)`` call at a time (``time.perf_counter_ns`` around each,
the timer's own cost printed apart) over a stream of demands, and prints p50/p99/max [us] for:

- ``legacy``: the ``Allocation`` of main before issue 20 (tests/legacy_allocation.py, verbatim),
  the baseline;
- ``paper``: ``controller.allocation.Allocation`` on the declared-actuator layer (what the bench
  calls today), and ``paper/per-axis``: the same set through ``allocator_for``;
- ``twin``, ``over``, ``quad``: the constrained allocation (``PrioritisedAllocator``) of twin
  thrusters at y = +-0.3 m; propeller + rudder + bow tunnel thruster; twin + rudder + tunnel;
- each shipped bench config's own allocation (``hil.bench.actuation.build_allocation`` of
  ``bench_configs/NAME.yaml``, what the bench calls each tick), named after the config.

Two streams per set: ``reach`` (demands the set can meet, at speeds in [0, 2] m/s: the
pseudo-inverse or a redistribution) and ``beyond`` (every demand 1.5-4x out of reach: the
vertices and the active-set QP, the slow path). Target (issue 20): p50 and p99 under 20 us.
Prints the load average first; run it under ``flock /tmp/hil-heavy.lock`` on a shared host.
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from controller.allocation import Allocation
from controller.allocators import Allocator, allocator_for
from hil.bench.actuation import build_allocation
from hil.config.loader import load_config
from plant.actuator import Actuator
from plant.actuator_kinds import Rudder, Thruster, TunnelThruster
from plant.actuators import BENCH_RUDDER, ActuatorSpec

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from legacy_allocation import LegacyAllocation  # noqa: E402 - the baseline lives with the tests

W = 314.16  # rad/s, every thruster's speed limit (the V90's 3000 rpm)

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ("v90_sm150.yaml", "v90x2_s7.yaml", "v90_sm150_tunnel.yaml")
"""The shipped bench configs whose allocation is timed as the bench builds it."""

Demand = tuple[float, float, float]


def sets() -> dict[str, list[Actuator]]:
    """The three example sets of docs/allocation.md (and a fourth, larger one)."""
    twin = [Thruster("port", y_m=-0.3, setpoint_min=-W, setpoint_max=W),
            Thruster("starboard", y_m=0.3, setpoint_min=-W, setpoint_max=W)]
    over = [Thruster("propeller", setpoint_min=-W, setpoint_max=W),
            Rudder("rudder", BENCH_RUDDER), TunnelThruster("bow", x_m=0.8)]
    quad = [*twin, Rudder("rudder", BENCH_RUDDER), TunnelThruster("bow", x_m=0.8)]
    return {"twin": twin, "over": over, "quad": quad}


def stream(actuators: Sequence[Actuator], calls: int, rng: random.Random, beyond: bool
           ) -> list[Demand]:
    """Demands (tau_u, tau_r, u) at u in [0, 2] m/s: the forces of random efforts within the
    ranges (reach), or thrusts up to +-1e4 N and moments up to +-2e3 N m, nearly all out of
    reach (beyond)."""
    out = []
    for _ in range(calls):
        u = rng.uniform(0.0, 2.0)
        if beyond:
            out.append((rng.uniform(-1e4, 1e4), rng.uniform(-2e3, 2e3), u))
            continue
        x = n = 0.0
        for a in actuators:
            lo, hi = a.effort_range
            f = rng.uniform(-1.0, 1.0)
            cx, _, cn = a.column(u)
            e = f * (hi if f > 0 else -lo)
            x += cx * e
            n += cn * e
        out.append((x, n, u))
    return out


def paper_stream(calls: int, rng: random.Random, beyond: bool) -> list[Demand]:
    """Demands for the paper's set: thrust in [0, 500] N and moment in [-400, 400] N m (the
    paper's limits), or 1.5-4x those."""
    k = (lambda: rng.uniform(1.5, 4.0)) if beyond else (lambda: 1.0)
    return [(rng.uniform(0.0, 500.0) * k(), rng.uniform(-400.0, 400.0) * k(),
             rng.uniform(0.0, 2.0)) for _ in range(calls)]


def per_call_us(call: Callable[[float, float, float], object], demands: list[Demand]
                ) -> list[float]:
    """Microseconds of each call, timer included."""
    clock = time.perf_counter_ns
    times = []
    for tau_u, tau_r, u in demands:
        t0 = clock()
        call(tau_u, tau_r, u)
        times.append((clock() - t0) / 1000.0)
    return times


def timer_us(n: int) -> float:
    """The median cost [us] of the two clock reads around an empty call."""
    clock = time.perf_counter_ns
    times = []
    for _ in range(n):
        t0 = clock()
        times.append((clock() - t0) / 1000.0)
    return statistics.median(times)


def pct(values: list[float], p: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(p / 100.0 * len(s)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=20)
    args = parser.parse_args()
    one, five, fifteen = os.getloadavg()
    print(f"load average {one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} CPUs; "
          f"{args.calls} calls per line; timer {timer_us(args.calls):.3f} us (included)")
    rng = random.Random(args.seed)
    legacy = LegacyAllocation(ActuatorSpec().propeller, BENCH_RUDDER, W)
    paper = Allocation(ActuatorSpec().propeller, BENCH_RUDDER, W)
    per_axis = allocator_for(ActuatorSpec().actuator_set(W))
    rows: list[tuple[str, str, list[float]]] = []
    for beyond in (False, True):
        label = "beyond" if beyond else "reach"
        demands = paper_stream(args.calls, rng, beyond)
        for name, call in (("legacy", legacy.setpoints), ("paper", paper.setpoints),
                           ("paper/per-axis", per_axis.setpoints)):
            per_call_us(call, demands[:1000])  # warm up
            rows.append((name, label, per_call_us(call, demands)))
        shipped = {Path(n).stem: build_allocation(load_config(ROOT / "bench_configs" / n))
                    for n in SHIPPED if (ROOT / "bench_configs" / n).exists()}
        built: dict[str, Allocator] = {name: allocator_for(actuators)
                                       for name, actuators in sets().items()} | shipped
        for name, alloc in built.items():
            actuators = list(alloc.actuators)
            demands = stream(actuators, args.calls, rng, beyond)
            per_call_us(alloc.setpoints, demands[:1000])
            rows.append((name, label, per_call_us(alloc.setpoints, demands)))
    base = {label: statistics.median(t) for name, label, t in rows if name == "legacy"}
    print(f"{'set':<24}{'stream':<8}{'p50 us':>9}{'p99 us':>9}{'max us':>9}{'x legacy':>10}")
    for name, label, t in rows:
        p50 = statistics.median(t)
        print(f"{name:<24}{label:<8}{p50:>9.2f}{pct(t, 99):>9.2f}{max(t):>9.1f}"
              f"{p50 / base[label]:>10.1f}")


if __name__ == "__main__":
    main()
