"""``hil excite CONFIG --device NAME --signal KIND``: drive one device alone with an
identification signal inside its limits and record a run directory (:mod:`hil.identify.stream`)."""

from __future__ import annotations

import argparse
from typing import Any

from hil.cli.common import add_config, load, out_dir
from hil.config.checks import check_devices, validate
from hil.errors import ConfigError


def cmd_excite(args: argparse.Namespace) -> int:
    """``hil excite``: validate the config as ``hil check`` does, then excite the device."""
    # lazily: numpy and the device stack load only when the command runs
    from hil.identify.signals import KINDS, Signal
    from hil.identify.stream import Stream, role_of, run_stream, setpoint_range

    config = load(args)
    validate(config, [])
    check_devices(config)
    role = role_of(config, args.device)
    low, high = setpoint_range(config, role)
    limit = min(abs(low), abs(high))
    amplitude = 0.9 * limit if args.amplitude is None else args.amplitude
    if not 0.0 < amplitude <= limit:
        raise ConfigError("--amplitude", f"a positive amplitude within the setpoint range of "
                          f"{role.actuator} (at most {limit:g} {role.unit})", args.amplitude)
    if args.signal not in KINDS:
        raise ConfigError("--signal", f"one of {', '.join(KINDS)}", args.signal)
    if args.rate is not None and not args.rate > 0.0:
        raise ConfigError("--rate", "a positive exchange rate [Hz]", args.rate)
    signal = Signal(args.signal, amplitude, args.duration, hold_s=args.hold,
                    small=amplitude * 0.004, seed=args.seed)
    out = out_dir(args, f"excite-{args.device}")
    stream = Stream(lambda t: float(signal.at(t)), args.duration,
                    None if args.rate is None else 1.0 / args.rate)
    metrics = run_stream(config, args.device, stream, out, "excite")
    print(f"excited {args.device} ({role.actuator}) with {args.signal} +-{amplitude:g} "
          f"{role.unit} for {metrics['duration_s']:.2f} s: {metrics['ticks']} exchanges at "
          f"{metrics['exchange_rate_hz']:.0f} Hz (latency p50 {metrics['latency_p50_us']:.0f} "
          f"us); {out}")
    return 0


def add_parser(sub: Any) -> None:
    """Add ``excite`` to the sub-parsers ``sub``."""
    excite = sub.add_parser("excite", help="drive one device with an identification signal "
                            "and record it")
    add_config(excite)
    excite.add_argument("--device", required=True, metavar="NAME", help="the device to excite")
    excite.add_argument("--signal", default="steps", metavar="KIND",
                        help="steps (default), prbs, chirp or multisine")
    excite.add_argument("--amplitude", type=float, metavar="A",
                        help="peak of the signal [the setpoint's unit]; default 0.9 of the "
                             "actuator's range")
    excite.add_argument("--duration", type=float, default=10.0, metavar="S",
                        help="length of the excitation [s] (default 10)")
    excite.add_argument("--hold", type=float, default=0.4, metavar="S",
                        help="hold of a step, a quarter of it the PRBS bit [s] (default 0.4)")
    excite.add_argument("--rate", type=float, metavar="HZ",
                        help="exchange rate [Hz]; default as fast as the device answers")
    excite.add_argument("--seed", type=int, default=1, help="seed of the signal (default 1)")
    excite.add_argument("--out", metavar="DIR", help="run directory (default runs/<time>-...)")
    excite.set_defaults(handler=cmd_excite)
