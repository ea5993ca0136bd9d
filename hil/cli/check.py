"""``hil check CONFIG``: validate a config (its devices and faults too) without running it."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from typing import Any

from drivers.profile import read_profile
from hil.cli.common import add_config, add_run_flags, cli_overrides, load
from hil.config.checks import check_devices, planned_window, validate
from hil.config.loader import Config, read_yaml, to_yaml


def cmd_check(args: argparse.Namespace) -> int:
    """``hil check``: validate a config (and its devices and faults) without running it, with
    ``hil run``'s flags applied as that run would apply them."""
    config = load(args, cli_overrides(args))
    faults = validate(config, args.fault)
    lines = check_devices(config)
    if args.resolved:
        sys.stdout.write(to_yaml(config))
        for line in profile_lines(config, args.set):
            print(f"# {line}")
        return 0
    scenario = scenario_line(config, len(faults))
    print(f"{config.file}: valid: {scenario}")
    for line in lines:
        print(f"  {line}")
    if config.devices:
        for line in actuator_lines(config):
            print(f"  {line}")
    (start, end), why = planned_window(config)
    print(f"  metrics over [{start:g}, {end:g}] s as planned: {why}")
    return 0


def profile_lines(config: Config, overrides: Sequence[str] = ()) -> list[str]:
    """Where each device's emulator values came from, for a device that takes a profile:
    the keys its profile set, and those the config file or a ``--set`` gave itself."""
    written = read_yaml(config.file).get("devices") or {}
    lines = []
    for name, spec in config.devices.items():
        path = getattr(spec.emulator, "profile", None)
        if path is None:
            continue
        prefix = f"devices.{name}.emulator."
        entry = written.get(name) if isinstance(written, Mapping) else None
        section = entry.get("emulator") if isinstance(entry, Mapping) else None
        given = set(section) if isinstance(section, Mapping) else set()
        given |= {o.split("=", 1)[0][len(prefix):] for o in overrides if o.startswith(prefix)}
        values = read_profile(path, f"{prefix}profile")["emulator"]
        taken = [k for k in values if k not in given]
        mine = sorted(given - {"profile"})
        lines.append(f"{prefix[:-1]}: {', '.join(taken) or 'nothing'} from profile {path}"
                     + (f"; {', '.join(mine)} from the config" if mine else "")
                     + "; the others are defaults")
    return lines


def actuator_lines(config: Config) -> list[str]:
    """One line per declared actuator (its kind, device and setpoint range) and one for the
    allocation the bench will use."""
    from controller.allocators import PerAxisAllocator
    from hil.bench.actuation import build_allocation

    allocation = build_allocation(config)
    lines = []
    for a in allocation.actuators:
        device = config.actuators.device_of(a.name)
        driven = device if device in config.devices else "no device: held at its safe setpoint"
        lines.append(f"actuator {a.name}: {a.kind} driven by {driven}, setpoint "
                     f"[{a.setpoint_min:g}, {a.setpoint_max:g}] {a.unit}")
    first, second = config.bench.allocation_priority
    lines.append("allocation: the exact per-axis inverse (the paper's set)"
                 if isinstance(allocation, PerAxisAllocator) else
                 f"allocation: constrained, {first} first, then {second}, then least effort")
    return lines


def scenario_line(config: Config, faults: int | None = None) -> str:
    """One line describing what a config runs (with ``faults`` faults: default its
    ``faults:``)."""
    s = config.scenario
    text = (f"{s.name}, {s.controller.name} controller at {s.controller.rate_hz:g} Hz for "
            f"{s.duration_s:g} s on a {s.path.type} path")
    if config.devices:
        text += f", {len(config.devices)} device(s)"
    faults = len(config.faults) if faults is None else faults
    if faults:
        text += f", {faults} fault(s)"
    return text


def add_parser(sub: Any) -> None:
    """Add ``check`` to the sub-parsers ``sub``."""
    check = sub.add_parser("check", help="validate a config without running it")
    add_config(check)
    add_run_flags(check)
    check.add_argument("--resolved", action="store_true",
                       help="print the resolved config (every default) as YAML")
    check.set_defaults(handler=cmd_check)
