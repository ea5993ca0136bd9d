"""Real-time benchmark of the bench: ``hil run bench_configs/v90_sm150.yaml`` on the emulators,
both devices exchanged every tick, at 100 Hz, 500 Hz and 1 kHz (60 s each by default; at 1 kHz the
settings of ``bench_configs/v90_sm150_1khz.yaml``), then each of the
other shipped actuator sets (``--sets``: the twin thrusters, the propeller + rudder + tunnel
thruster) at 100 Hz with the witness on: overruns, lateness and each device's latency.

For each rate it prints the overruns, the tick lateness p50/p99/max, each device's exchange
latency and the CPU use of each process, and, as the baseline measured in the same run, the
lateness of a bare :class:`hil.realtime.clock.PeriodicClock` loop (no work) with the same real-time
settings, with the ratio bench / bare. At 500 Hz the rudder's emulated bus runs at 1 Mbaud
(at 115200 baud one servo exchange alone takes ~3 ms, longer than the 2 ms period).

Targets (issue 5): 100 Hz zero overruns and p99 lateness < 0.3 ms; 500 Hz overruns < 0.5 %.
``hil run``'s own host-pause witness (``bench.host_pause_witness``, :mod:`hil.realtime.witness`)
watches each bench run: overruns during a host pause (the VM stopped, or no CPU free) are
reported apart, and "zero overruns" means zero that the host does not explain. Each rate runs
twice, with the witness and without it (``--witness on|off|both``), and prints what the
witness costs the controller: the lateness p50 and p99 with it against without it, measured
in the same sitting (issue 18: no worse than 5 % apart).

    python benchmarks/bench_rt.py [--duration 60] [--rates 100 500 1000] [--witness both]
                                  [--sets v90x2_s7.yaml v90_sm150_tunnel.yaml]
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
import pyarrow.parquet as pq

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


SETS = ("v90x2_s7.yaml", "v90_sm150_tunnel.yaml")
"""The other shipped actuator sets, run at 100 Hz after the paper's."""


def bench_run(rate_hz: float, seconds: float, out: Path, witness: bool,
              config: Path = CONFIG) -> dict[str, Any]:
    """One bench run on the emulators, with ``hil run``'s host-pause witness or without it;
    its metrics.json (with a witness, its overruns split into those a host pause explains and
    the others)."""
    # the overrun-storm stop is off: the benchmark counts overruns instead of stopping on them
    sets = ["--set", f"controller.rate_hz={rate_hz:g}", "--set", "bench.overrun_storm=1000000",
            "--set", f"bench.host_pause_witness={str(witness).lower()}"]
    if rate_hz > 200:
        sets += ["--set", "devices.rudder.emulator.baud=1000000"]
    if rate_hz > 500:   # a plant step per control tick at least
        sets += ["--set", f"bench.plant_rate_hz={rate_hz:g}"]
    command = [HIL, "run", str(config), "--duration", f"{seconds:g}", "--no-live",
               "--no-figures", "--out", str(out), *sets]
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    metrics: dict[str, Any] = json.loads((out / "metrics.json").read_text())
    metrics["exit_code"] = done.returncode
    metrics["stderr"] = done.stderr.strip()
    metrics["exchange"] = exchange_times(out, list(metrics["devices"]))
    return metrics


def exchange_times(out: Path, devices: list[str]) -> dict[str, float] | None:
    """The tick's exchange time (``exchange_us``: every device, first request to last reply)
    p50 and p99 [us], and its median ratio to the slower device's latency on the same tick
    and to the sum of the devices' latencies (1.0 and below: overlapped; sequential would be
    the sum); None for a run without the column or with no exchanged tick."""
    table = pq.read_table(out / "ticks.parquet")
    if "exchange_us" not in table.column_names:
        return None
    exchange = table.column("exchange_us").to_numpy()
    latencies = np.vstack([table.column(f"{d}_latency_us").to_numpy() for d in devices])
    every = np.isfinite(exchange) & np.all(np.isfinite(latencies), axis=0)
    if not every.any():
        return None
    exchange, latencies = exchange[every], latencies[:, every]
    return {"p50_us": float(np.median(exchange)), "p99_us": float(np.percentile(exchange, 99)),
            "to_slower": float(np.median(exchange / latencies.max(axis=0))),
            "to_sum": float(np.median(exchange / latencies.sum(axis=0)))}


def _f(value: Any, spec: str = ".1f") -> str:
    return "-" if value is None else format(value, spec)


def report(rate_hz: float, m: dict[str, Any], bare: dict[str, Any], witness: bool,
           config: Path = CONFIG) -> None:
    ticks = m["ticks"] or 1
    print(f"\n== {config.name} at {rate_hz:g} Hz, witness {'on' if witness else 'off'}, "
          f"{m['ticks']} ticks, "
          f"status {m['status']} (exit {m['exit_code']}) {m['stderr']}")
    print(f"overruns            {m['overruns']} ({100.0 * m['overruns'] / ticks:.3f} % of ticks), "
          f"{m['missed_cycles']} cycles missed; plant overruns {m['plant_overruns']}")
    pauses = m.get("host_pauses")
    if pauses:
        print(f"                    {pauses['overruns_during_pauses']} during a host pause, "
              f"{pauses['overruns_not_explained']} not explained by the host "
              f"({pauses['count']} host pauses seen, longest {pauses['longest_s'] * 1e3:.1f} "
              "ms)")
    else:
        print("                    (no witness: overruns not split by cause)")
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
    x = m.get("exchange")
    if x:
        print(f"tick's exchange     p50 {x['p50_us']:.1f} us  p99 {x['p99_us']:.1f} us  "
              f"median ratio to the slower device {x['to_slower']:.3f}, to their sum "
              f"{x['to_sum']:.3f} (ticks on which every device was exchanged)")
    cpu = "  ".join(f"{name} {pct:.1f} %" for name, pct in sorted(m["cpu_percent"].items()))
    print(f"CPU (of one core)   {cpu}")
    for notice in m.get("notices", []):
        print(f"notice              {notice}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds per run")
    parser.add_argument("--rates", type=float, nargs="+", default=[100.0, 500.0, 1000.0])
    parser.add_argument("--bare-s", type=float, default=10.0, help="seconds of the bare loop")
    parser.add_argument("--witness", choices=("on", "off", "both"), default="both",
                        help="run with hil run's host-pause witness, without, or both")
    parser.add_argument("--sets", nargs="*", default=list(SETS),
                        help="other bench configs (bench_configs/) to run at 100 Hz")
    args = parser.parse_args()
    modes = {"on": (True,), "off": (False,), "both": (True, False)}[args.witness]
    with tempfile.TemporaryDirectory(prefix="bench_rt-") as tmp:
        for rate in args.rates:
            bare = bare_clock(rate, args.bare_s)
            runs = {}
            for witness in modes:
                runs[witness] = bench_run(rate, args.duration,
                                          Path(tmp) / f"run-{rate:g}-{witness}", witness)
                report(rate, runs[witness], bare, witness)
            if len(runs) == 2:
                on, off = runs[True], runs[False]
                parts = []
                for key in ("lateness_p50_us", "lateness_p99_us"):
                    ratio = on[key] / off[key] if on[key] and off[key] else None
                    parts.append(f"{key[9:12]} {_f(on[key])} / {_f(off[key])} us "
                                 f"(ratio {_f(ratio, '.3f')})")
                print(f"witness cost at {rate:g} Hz: lateness with / without: "
                      + "; ".join(parts))
        bare = bare_clock(100.0, args.bare_s) if args.sets else {}
        for name in args.sets:
            config = ROOT / "bench_configs" / name
            run = bench_run(100.0, args.duration, Path(tmp) / f"set-{config.stem}", True, config)
            report(100.0, run, bare, True, config)
    return 0


if __name__ == "__main__":
    sys.exit(main())
