"""``hil probe``: connect to each device of a config, show who it is and what it reports.

A dry run for the bench: every device is opened through :func:`drivers.registry.open_device`
(which verifies identity and layout before anything is written), asked for its ``probe()``
(identity and feedback: PLC CPU info, DB sizes, drive state; servo model, ID, position,
voltage, temperature: whatever the driver reports) and closed. No motion is commanded: no
exchange, no enable, no write at all on any device. Each device is opened with its driver's
``passive_options`` (the servo: ``torque_on_open: false``, so its torque is left as found);
the S7 driver writes its command block only once it has commanded the drive, so the probe
leaves DB10 as it found it. A device that does not answer is reported in one sentence and
makes the whole probe fail with a :class:`~hil.errors.DeviceError` (exit code 3) once every
device has been tried.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from drivers.registry import device_options, driver_class, open_device
from hil.errors import ConfigError, DeviceError
from hil.shown_units import shown

if TYPE_CHECKING:
    from hil.config.loader import DeviceSpec

#: name suffix -> (unit shown, factor to a second unit, second unit); SI in, SI shown first
_UNITS: tuple[tuple[str, str, float, str], ...] = (
    ("_rad_s", "rad/s", *shown("rad/s")),
    ("_rad", "rad", *shown("rad")),
    ("_nm", "N m", 0.0, ""),
    ("_n", "N", 0.0, ""),
    ("_v", "V", 0.0, ""),
    ("_a", "A", 0.0, ""),
    ("_c", "degC", 0.0, ""),
    ("_us", "us", 0.0, ""),
    ("_ms", "ms", 0.0, ""),
    ("_s", "s", 0.0, ""),
    ("_hz", "Hz", 0.0, ""),
    ("_bytes", "bytes", 0.0, ""),
)


def format_value(key: str, value: Any) -> str:
    """``value`` of the probe field ``key`` for a human: the unit from the name's suffix
    (with rpm/deg beside rad/s and rad), control and status words in hex."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (bytes, bytearray)):
        return value.hex(" ")
    if isinstance(value, (list, tuple)):
        return ", ".join(format_value("", item) for item in value)
    if not isinstance(value, (int, float)):
        return str(value)
    if key.endswith("_word") and float(value).is_integer() and 0 <= value < 1 << 16:
        return f"0x{int(value):04X} ({int(value):016b})"
    text = f"{value:.6g}" if isinstance(value, float) else str(value)
    lowered = key.lower()
    for suffix, unit, factor, second in _UNITS:
        if lowered.endswith(suffix):
            if factor:
                return f"{text} {unit} ({value * factor:.4g} {second})"
            return f"{text} {unit}"
    return text


def _flatten(info: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """Nested mappings as dotted keys (``cpu.module_type``), in the driver's order."""
    for key, value in info.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            yield from _flatten(value, f"{name}.")
        else:
            yield name, value


def render_probe(name: str, url: str, info: Mapping[str, Any], round_trip_s: float) -> Panel:
    """One device's probe result as a panel of field/value rows."""
    table = Table.grid(padding=(0, 2))
    table.add_column(style="cyan")
    table.add_column()
    for key, value in _flatten(info):
        table.add_row(Text(key), Text(format_value(key.rsplit(".", 1)[-1], value)))
    model = info.get("model", "")
    title = Text(f"{name}  {model}  {url}")
    subtitle = Text(f"answered, probe took {round_trip_s * 1e3:.1f} ms", style="green")
    return Panel(table, title=title, subtitle=subtitle, border_style="green", expand=False)


def select_devices(devices: Mapping[str, DeviceSpec], only: str | None
                   ) -> dict[str, DeviceSpec]:
    """The devices to probe: all of them, or the one ``--only`` names."""
    if not devices:
        raise ConfigError("devices", "a mapping of at least one device to probe", None)
    if only is None:
        return dict(devices)
    if only not in devices:
        raise ConfigError("--only", f"one of the config's devices ({', '.join(devices)})", only)
    return {only: devices[only]}


def _passive(spec: DeviceSpec) -> tuple[object, object]:
    """The device's (options, emulator options) with what its driver declares keeps
    ``open()`` from moving anything (:attr:`drivers.base.Device.passive_options`: a servo would
    otherwise switch its torque on to hold the present angle)."""
    options, emulator = spec.options, spec.emulator
    if options is None:
        checked = device_options(spec.name, spec.url, {})
        options, emulator = checked.options, checked.emulator
    passive = dict(driver_class(spec.url, spec.name).passive_options)
    if dataclasses.is_dataclass(options) and not isinstance(options, type):
        options = dataclasses.replace(options, **passive)
    elif isinstance(options, Mapping):
        options = {**options, **passive}
    return options, emulator


def probe_device(spec: DeviceSpec) -> tuple[dict[str, Any], float]:
    """Open the device of ``spec``, probe it, close it. Returns the probe dict and how long
    ``probe()`` took [s]. Raises the driver's DeviceError."""
    device = open_device(spec.url, spec.name, *_passive(spec))
    try:
        device.open()
        t0 = time.perf_counter()
        info = device.probe()
        return dict(info), time.perf_counter() - t0
    finally:
        device.close()


def probe_devices(devices: Mapping[str, DeviceSpec], only: str | None = None,
                  console: Console | None = None) -> dict[str, dict[str, Any]]:
    """Probe every device (or only the named one), printing each result as it comes.

    ``devices`` is the config's ``devices`` (:attr:`hil.config.loader.Config.devices`). Returns
    NAME -> probe dict. Raises :class:`DeviceError` naming every device that did not answer,
    after all were tried; a config mistake raises :class:`ConfigError` at once.
    """
    console = console or Console()
    results: dict[str, dict[str, Any]] = {}
    failures: list[str] = []
    for name, spec in select_devices(devices, only).items():
        try:
            info, round_trip_s = probe_device(spec)
        except DeviceError as err:
            failures.append(str(err).rstrip("."))
            console.print(Text(f"{name}: did not answer: {err}", style="bold red"))
            continue
        results[name] = info
        console.print(render_probe(name, spec.url, info, round_trip_s))
    if failures:
        raise DeviceError(f"probe failed: {'; '.join(failures)}.")
    return results
