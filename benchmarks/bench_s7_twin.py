"""Two V90s behind one soft-PLC (``emu://v90?plc=NAME``) against one V90 per soft-PLC: the
time to build both devices (from a thread pool, as the bench does), one tick of both drives
(each an S7Drive exchange: write 8 B + read 20 B), and the cost of one PLC scan with one and
with two drives. Prints p50/p99 [us].

    python benchmarks/bench_s7_twin.py [--ticks N] [--block B] [--scan-ms MS]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from bench_s7 import interleaved, percentiles

from drivers.base import Device
from drivers.models.plc_tags import default_tags
from drivers.registry import open_device
from drivers.s7.emulator import V90Emulator


def tags(command_db: int, status_db: int) -> dict[str, Any]:
    """The bench's tag map (docs/s7_v90.md) in DB ``command_db`` / ``status_db``."""
    return default_tags(command_db, status_db)


def build(url: str, scan_ms: float) -> tuple[dict[str, Device], float]:
    """Port and starboard at ``url``, built at once; (devices, seconds it took)."""
    sections = {name: {"tags": tags(c, s), "timeout_s": 1.0, "heartbeat": {"timeout_s": 5.0},
                       "emulator": {"scan_ms": scan_ms}}
                for name, c, s in (("port", 10, 11), ("starboard", 12, 13))}
    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {n: pool.submit(open_device, url, n, s) for n, s in sections.items()}
    devices = {n: f.result() for n, f in futures.items()}
    return devices, time.perf_counter() - t0


def scan_cost(drives: int, scans: int) -> tuple[float, float]:
    """p50/p99 [us] of one scan of an in-process soft-PLC hosting ``drives`` drives."""
    plc = V90Emulator.from_options("d0", {"tags": tags(10, 11)})
    for i in range(1, drives):
        plc.join(f"d{i}", {"tags": tags(10 + 2 * i, 11 + 2 * i)})
    plc.start()
    plc._stop.set()          # noqa: SLF001 - the benchmark drives the scan itself
    thread = plc._thread     # noqa: SLF001
    if thread is not None:
        thread.join()
    samples = []
    try:
        now = time.monotonic()
        for _ in range(scans):
            now += 0.002
            t0 = time.perf_counter()
            plc._scan(now, 0.002)   # noqa: SLF001
            samples.append(time.perf_counter() - t0)
    finally:
        plc.close()
    return percentiles(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=3000)
    parser.add_argument("--block", type=int, default=20)
    parser.add_argument("--scan-ms", type=float, default=2.0)
    args = parser.parse_args()

    shared, t_shared = build("emu://v90?plc=bench", args.scan_ms)
    apart, t_apart = build("emu://v90", args.scan_ms)
    devices = [*shared.values(), *apart.values()]
    try:
        for device in devices:
            device.open()
        setpoint = {"speed_rad_s": 0.0}

        def both(pair: dict[str, Device]) -> Callable[[], None]:
            port, starboard = pair["port"], pair["starboard"]

            def tick() -> None:
                port.exchange(setpoint)
                starboard.exchange(setpoint)
            return tick

        loops = {"one PLC, two drives": both(shared), "two PLCs, a drive each": both(apart)}
        interleaved(loops, 200, 100)   # warm-up
        samples = interleaved(loops, args.ticks, args.block)
    finally:
        for device in devices:
            device.close()
    print(f"build both devices (thread pool): one shared soft-PLC {t_shared * 1e3:.0f} ms, "
          f"two soft-PLCs {t_apart * 1e3:.0f} ms")
    print(f"tick of both drives (2 x write 8 B + read 20 B), {args.ticks} ticks each in "
          f"blocks of {args.block}, scan {args.scan_ms:g} ms")
    for name, values in samples.items():
        p50, p99 = percentiles(values)
        print(f"  {name:24s} p50 {p50:7.1f} us   p99 {p99:7.1f} us")
    for drives in (1, 2):
        p50, p99 = scan_cost(drives, 5000)
        print(f"one PLC scan, {drives} drive(s): p50 {p50:6.1f} us   p99 {p99:6.1f} us")


if __name__ == "__main__":
    main()
