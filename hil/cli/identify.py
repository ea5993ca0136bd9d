"""``hil identify RUN_DIR --device NAME``: fit the device's model kind to a recording, print
each parameter with its uncertainty and the fits, draw the figure, write the profile."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def cmd_identify(args: argparse.Namespace) -> int:
    """``hil identify``: see the module's docstring."""
    # lazily: scipy and matplotlib load only when the command runs
    from hil.identify.fit import check_excitation, identify
    from hil.identify.kinds import kind_for
    from hil.identify.profile import draw_fit, profile_data, write_profile
    from hil.identify.recording import read_device

    record = read_device(args.run_dir, args.device)
    kind = kind_for(record.model, f"devices.{args.device}.url")
    check_excitation(record.recording, args.device, record.unit)
    fit = identify(kind, record.recording, args.estimation)
    run = Path(args.run_dir)
    print(f"{args.device}: {kind.name} model of a {record.model} from {run} "
          f"({len(record.recording.y)} samples, {fit.evaluations} simulations)")
    for p in kind.parameters:
        how = "" if p.fitted else "  (from the data, held)"
        print(f"  {p.name:<26} {fit.values[p.name]:11.5g} +- {fit.std[p.name]:.2g} {p.unit}"
              f"{how}")
    print(f"  fit (NRMSE): estimation {fit.estimation_fit:.1f} %, validation "
          f"{fit.validation_fit:.1f} %")
    profile = Path(args.profile) if args.profile else run / f"profile-{args.device}.yaml"
    write_profile(profile, profile_data(fit, record.model, args.device, str(run),
                                        record.emulator))
    figure = run / f"identify-{args.device}.png"
    draw_fit(figure, record.recording, fit.y_model, fit.split, f"{args.device} {record.signal}",
             record.unit)
    print(f"  profile {profile}; figure {figure}")
    return 0


def add_parser(sub: Any) -> None:
    """Add ``identify`` to the sub-parsers ``sub``."""
    identify = sub.add_parser("identify", help="fit a device's model to a recording and write "
                              "an emulator profile")
    identify.add_argument("run_dir", metavar="RUN_DIR", help="a run directory (hil excite, "
                          "hil run, hil replay)")
    identify.add_argument("--device", required=True, metavar="NAME")
    identify.add_argument("--estimation", type=float, default=0.5, metavar="F",
                          help="fraction of the record fitted on, the rest validates "
                               "(default 0.5)")
    identify.add_argument("--profile", metavar="FILE",
                          help="where to write the profile (default RUN_DIR/profile-NAME.yaml)")
    identify.set_defaults(handler=cmd_identify)
