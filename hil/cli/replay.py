"""``hil replay RUN_DIR --on CONFIG --device NAME``: send a recorded setpoint stream to a
device open-loop at the recorded times, record the new run and report the fit of the new
feedback to the recorded one (NRMSE, %)."""

from __future__ import annotations

import argparse
from typing import Any

from hil.cli.common import out_dir
from hil.config.checks import check_devices, validate
from hil.config.loader import load_config


def cmd_replay(args: argparse.Namespace) -> int:
    """``hil replay``: see the module's docstring."""
    # lazily: numpy and the device stack load only when the command runs
    import numpy as np

    from hil.identify.fit import replay_fit
    from hil.identify.recording import read_device
    from hil.identify.stream import recorded_stream, run_stream

    old = read_device(args.run_dir, args.device).recording
    if args.duration is not None:
        old = old.part(0, int(np.searchsorted(old.t_sp, old.t_sp[0] + args.duration)))
    config = load_config(args.on, args.set)
    validate(config, [])
    check_devices(config)
    out = out_dir(args, f"replay-{args.device}")
    run_stream(config, args.device, recorded_stream(old.t_sp, old.sp), out, "replay")
    fit = replay_fit(old, read_device(out, args.device).recording)
    print(f"replayed {len(old.sp)} setpoints of {args.run_dir} on {args.device} of {args.on}: "
          f"fit of the new feedback to the recorded {fit:.1f} % (NRMSE); {out}")
    return 0


def add_parser(sub: Any) -> None:
    """Add ``replay`` to the sub-parsers ``sub``."""
    replay = sub.add_parser("replay", help="send a recorded setpoint stream to a device and "
                            "report the fit")
    replay.add_argument("run_dir", metavar="RUN_DIR")
    replay.add_argument("--on", required=True, metavar="CONFIG", help="the config of the "
                        "device to replay onto")
    replay.add_argument("--device", required=True, metavar="NAME")
    replay.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                        help="override a value of the --on config")
    replay.add_argument("--duration", type=float, metavar="S",
                        help="replay only the first S seconds of the recording")
    replay.add_argument("--out", metavar="DIR")
    replay.set_defaults(handler=cmd_replay)
