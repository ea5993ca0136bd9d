"""How long ``hil identify`` takes, and how fast ``hil excite`` exchanges.

1. The fit (:func:`hil.identify.fit.identify`: the grid, then least squares from its best three
   points) of each model kind on a 60 s recording at 100 Hz and at 1 kHz, made by the kind's
   own simulator with the "real" parameters of ``tests/test_identify_cli.py`` and quantised as
   the devices report (the servo to one encoder count): wall time on one core, the simulations
   it ran, the parameters' largest relative error and the validation fit. Target: under 10 s.
2. ``hil excite`` back to back on each emulator (its own process, the real transport) for a few
   seconds: the exchange rate achieved against the wire time one exchange needs (the servo's
   bytes at 115200 baud; the S7 write + read pair measured on loopback, docs/s7_v90.md).

    python benchmarks/bench_identify.py [--duration S] [--no-excite]
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from hil.cli import main
from hil.identify.fit import Recording, identify
from hil.identify.kinds import DRIVE, SERVO, ModelKind
from hil.identify.signals import Signal

COUNT = 2.0 * math.pi / 4096
CASES: tuple[tuple[ModelKind, list[float], float, float], ...] = (
    (SERVO, [0.015, 2.8, 42.0, 20.0, 8 * COUNT, 0.0], 0.55, COUNT),
    (DRIVE, [0.02, 0.08, 157.0], 280.0, 0.0),
)
"""Each kind, its true parameters, the excitation's amplitude and the feedback's resolution."""
SERVO_EXCHANGE_BYTES = 31
"""The SMS driver's exchange on the wire: SYNC WRITE + READ (19) and the reply (12)."""


def bench_fit(rate_hz: float) -> None:
    for kind, true, amplitude, resolution in CASES:
        t = np.arange(0.0, 60.0, 1.0 / rate_hz)
        sp = Signal("steps", amplitude, 60.0, small=amplitude * 0.004, hold_s=0.4).at(t)
        y = kind.simulate(true, t, sp, t, 0.0)
        if resolution:
            sp, y = (np.round(v / resolution) * resolution for v in (sp, y))
        t0 = time.process_time()
        fit = identify(kind, Recording(t, sp, t, y))
        spent = time.process_time() - t0
        errors = [abs(fit.values[p.name] - v) / v for p, v in zip(kind.parameters, true,
                                                                   strict=True)
                  if v and p.name != "dead_time_s"]
        dead_ms = 1e3 * abs(fit.values["dead_time_s"] - true[0])
        print(f"  {kind.name:<6} {rate_hz:6.0f} Hz  {len(t):6d} samples  {spent:6.2f} s CPU  "
              f"{fit.evaluations:3d} simulations  dead time off by {dead_ms:4.1f} ms, the others "
              f"by {100 * max(errors):5.2f} % at most  validation {fit.validation_fit:5.1f} %")


def bench_excite(duration_s: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "bench.yaml"
        config.write_text(yaml.safe_dump({"devices": {
            "propeller": {"url": "emu://v90"}, "rudder": {"url": "emu://sm150"}}}))
        for device, wire_s in (("rudder", SERVO_EXCHANGE_BYTES * 10 / 115200),
                               ("propeller", 290e-6)):
            out = Path(tmp) / device
            main(["excite", str(config), "--device", device, "--duration", str(duration_s),
                  "--out", str(out)])
            metrics = json.loads((out / "metrics.json").read_text())
            rate = metrics["exchange_rate_hz"]
            print(f"  {device:<9} {rate:7.0f} exchanges/s, latency p50 "
                  f"{metrics['latency_p50_us']:6.0f} us p99 {metrics['latency_p99_us']:6.0f} "
                  f"us; wire time {wire_s * 1e6:5.0f} us: {1.0 / wire_s:6.0f}/s at most, "
                  f"{100 * rate * wire_s:4.0f} % of it")


def run() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=4.0,
                        help="length of each excitation [s]")
    parser.add_argument("--no-excite", action="store_true", help="the fits only")
    args = parser.parse_args()
    print("identify, 60 s recordings:")
    for rate in (100.0, 1000.0):
        bench_fit(rate)
    if not args.no_excite:
        print(f"excite, {args.duration:g} s back to back:")
        bench_excite(args.duration)


if __name__ == "__main__":
    run()
