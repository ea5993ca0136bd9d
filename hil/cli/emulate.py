"""``hil emulate CONFIG``: serve the config's ``emu://`` devices in this process until
stopped. Devices that name one shared emulator (``emu://v90?plc=NAME``) are served by one:
the first starts it, the others join it, as in a run (:func:`drivers.emulation.share`)."""

from __future__ import annotations

import argparse
import contextlib
import signal
from typing import Any

from drivers.contracts import Emulator
from drivers.registry import emulator_class, emulator_model, shared_group
from hil.cli.common import Terminated, add_config, error, load
from hil.errors import ConfigError


def cmd_emulate(args: argparse.Namespace) -> int:
    """``hil emulate``: serve the config's ``emu://`` devices in this process until stopped."""
    config = load(args)
    emulated = {name: spec for name, spec in config.devices.items()
                if emulator_model(spec.url) is not None}
    if args.only is not None:
        if args.only not in emulated:
            raise ConfigError("--only", "the name of an emu:// device of the config ("
                              + (", ".join(emulated) or "it has none") + ")", args.only,
                              config.file)
        emulated = {args.only: emulated[args.only]}
    if not emulated:
        raise ConfigError("devices", "a mapping with at least one device whose url is "
                          "emu://MODEL", None, config.file)
    running: list[Emulator] = []
    shared: dict[tuple[str, str], tuple[Any, dict[str, object]]] = {}
    try:
        for name, spec in emulated.items():
            model = str(emulator_model(spec.url))
            try:
                cls: Any = emulator_class(model, f"devices.{name}.url")
                group = shared_group(spec.url, name)
                host, members = shared.get((model, group), (None, {})) if group else (None, {})
                if host is not None:   # one more device on an emulator already serving
                    cls.check_share(name, spec.emulator, members)
                    host.join(name, spec.emulator)
                    members[name] = spec.emulator
                    print(f"{name}: {host.url} (shared with {', '.join(members)})",
                          flush=True)
                    continue
                emulator = cls.from_options(name, spec.emulator)
            except ConfigError as err:
                raise err.with_file(config.file) from None
            running.append(emulator)
            url = emulator.start()
            if group is not None:
                shared[(model, group)] = (emulator, {name: spec.emulator})
            print(f"{name}: {url}", flush=True)
        error("emulators running; Ctrl-C or SIGTERM stops them")
        try:
            while True:
                signal.pause()
        except Terminated:
            return 0
    finally:
        for emulator in reversed(running):
            with contextlib.suppress(Exception):
                emulator.close()


def add_parser(sub: Any) -> None:
    """Add ``emulate`` to the sub-parsers ``sub``."""
    emulate = sub.add_parser("emulate", help="serve the config's emu:// devices until Ctrl-C")
    add_config(emulate)
    emulate.add_argument("--only", metavar="NAME", help="only this device")
    emulate.set_defaults(handler=cmd_emulate)
