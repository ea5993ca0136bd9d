"""Real-time benchmark of the bench: ``hil run bench_configs/v90_sm150.yaml`` on the emulators,
both devices exchanged every tick, at 100 Hz and 500 Hz (60 s each by default).

For each rate it prints the overruns, the tick lateness p50/p99/max, each device's exchange
latency and the CPU use of each process, and, as the baseline measured in the same run, the
lateness of a bare :class:`hil.realtime.clock.PeriodicClock` loop (no work) with the same real-time
settings, with the ratio bench / bare. At 500 Hz the rudder's emulated bus runs at 1 Mbaud
(at 115200 baud one servo exchange alone takes ~3 ms, longer than the 2 ms period).

Targets (issue 5): 100 Hz zero overruns and p99 lateness < 0.3 ms; 500 Hz overruns < 0.5 %.
A pause witness (:mod:`hil.realtime.witness`) runs beside each bench run: overruns during a
host pause (the VM stopped, or no CPU free) are reported apart, and "zero overruns" means zero
that the host does not explain.

    python benchmarks/bench_rt.py [--duration 60] [--rates 100 500]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from hil.data.rundir import read_events, read_ticks, ticks_path
from hil.realtime.clock import cpu_index
from hil.realtime.witness import (
    PauseWitness,
    classify_overruns,
    cpus_other_than,
    overrun_intervals,
)

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "bench_configs" / "v90_sm150.yaml"
HIL = str(Path(sys.executable).with_name("hil"))

BARE_LOOP = textwrap.dedent("""
    import json, os, sys
    from hil.realtime.clock import PeriodicClock, RealtimeRequest, configure_realtime, percentile
    rate, seconds = float(sys.argv[1]), float(sys.argv[2])
    notices = configure_realtime(RealtimeRequest(fifo_priority=80, cpu=os.cpu_count() - 1,
                                                 lock_memory=True))
    clock = PeriodicClock(1.0 / rate)
    lateness = [clock.start()]
    for _ in range(int(rate * seconds) - 1):
        lateness.append(clock.wait())
    lateness.sort()
    print(json.dumps({"p50_us": percentile(lateness, 0.5) * 1e6,
                      "p99_us": percentile(lateness, 0.99) * 1e6,
                      "max_us": lateness[-1] * 1e6, "overruns": clock.overruns,
                      "ticks": len(lateness), "notices": notices}))
""")


def bare_clock(rate_hz: float, seconds: float) -> dict[str, Any]:
    """Lateness of an empty loop on the same clock and settings [us]."""
    out = subprocess.run([sys.executable, "-c", BARE_LOOP, str(rate_hz), str(seconds)],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    result: dict[str, Any] = json.loads(out.stdout)
    return result


def bench_run(rate_hz: float, seconds: float, out: Path) -> dict[str, Any]:
    """One bench run on the emulators, with a pause witness beside it; its metrics.json, and
    its overruns split into those a host pause explains and the others."""
    # the overrun-storm stop is off: the benchmark counts overruns instead of stopping on them
    sets = ["--set", f"controller.rate_hz={rate_hz:g}", "--set", "bench.overrun_storm=1000000"]
    if rate_hz > 200:
        sets += ["--set", "devices.rudder.emulator.baud=1000000"]
    command = [HIL, "run", str(CONFIG), "--duration", f"{seconds:g}", "--no-live",
               "--no-figures", "--out", str(out), *sets]
    # just below the controller's FIFO 80, and off its CPU (the config's default, the last)
    with PauseWitness(fifo_priority=79, cpus=cpus_other_than(cpu_index(-1))) as witness:
        done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    metrics: dict[str, Any] = json.loads((out / "metrics.json").read_text())
    metrics["exit_code"] = done.returncode
    metrics["stderr"] = done.stderr.strip()
    started = next(e for e in read_events(out / "events.jsonl") if e["kind"] == "started")
    times = read_ticks(ticks_path(out))["t"]
    split = classify_overruns(overrun_intervals(list(np.atleast_1d(times)),
                                                started["t0_monotonic"], 1.0 / rate_hz),
                              witness.pauses)
    metrics["overruns_host"], metrics["overruns_bench"] = len(split.host), len(split.bench)
    metrics["host_pauses"] = len(witness.pauses)
    metrics["host_pause_max_ms"] = max((p[1] for p in witness.pauses), default=0.0) * 1e3
    return metrics


def _f(value: Any, spec: str = ".1f") -> str:
    return "-" if value is None else format(value, spec)


def report(rate_hz: float, m: dict[str, Any], bare: dict[str, Any]) -> None:
    ticks = m["ticks"] or 1
    print(f"\n== {rate_hz:g} Hz, {m['ticks']} ticks, status {m['status']} "
          f"(exit {m['exit_code']}) {m['stderr']}")
    print(f"overruns            {m['overruns']} ({100.0 * m['overruns'] / ticks:.3f} % of ticks), "
          f"{m['missed_cycles']} cycles missed; plant overruns {m['plant_overruns']}")
    print(f"                    {m['overruns_host']} during a host pause, {m['overruns_bench']} "
          f"not explained by the host ({m['host_pauses']} host pauses seen, longest "
          f"{m['host_pause_max_ms']:.1f} ms)")
    print(f"lateness [us]       bench p50 {_f(m['lateness_p50_us'])}  "
          f"p99 {_f(m['lateness_p99_us'])}  max {_f(m['lateness_max_us'])}")
    print(f"                    bare  p50 {_f(bare['p50_us'])}  p99 {_f(bare['p99_us'])}  "
          f"max {_f(bare['max_us'])}  (overruns {bare['overruns']})")
    ratio = (m["lateness_p99_us"] / bare["p99_us"]
             if m["lateness_p99_us"] and bare["p99_us"] else None)
    print(f"                    p99 ratio bench / bare loop: {_f(ratio, '.2f')}")
    for name, d in m["devices"].items():
        print(f"device {name:<12} latency p50 {_f(d['latency_p50_us'])} us  "
              f"p99 {_f(d['latency_p99_us'])} us  requests {d['requests']}  "
              f"errors {d['errors']}  retries {d['retries']}  reconnects {d['reconnects']}")
    cpu = "  ".join(f"{name} {pct:.1f} %" for name, pct in sorted(m["cpu_percent"].items()))
    print(f"CPU (of one core)   {cpu}")
    for notice in m.get("notices", []):
        print(f"notice              {notice}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds per run")
    parser.add_argument("--rates", type=float, nargs="+", default=[100.0, 500.0])
    parser.add_argument("--bare-s", type=float, default=10.0, help="seconds of the bare loop")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_rt-") as tmp:
        for rate in args.rates:
            bare = bare_clock(rate, args.bare_s)
            metrics = bench_run(rate, args.duration, Path(tmp) / f"run-{rate:g}")
            report(rate, metrics, bare)
    return 0


if __name__ == "__main__":
    sys.exit(main())
