"""The checks across fields of a resolved configuration: one function, :func:`validate`, that
``hil check`` and ``hil run`` both call before anything starts.

What one field's type and bounds cannot say (those the builder checks, :mod:`drivers.schema`):
the input limits' order, a metrics window that starts after the run's end, the bench's device
names and exchange rates and the serial lines' wire time, the faults (their grammar, targets
and times, none at or after the run's end). Every check reads the config as the run runs it:
the file, its ``--set`` overrides and the command-line flags (``--duration``,
``--controller``, ``--fault``) applied once (:func:`hil.config.loader.load_config`). One
exception is by design: a run that ``--duration`` cuts short before or inside its metrics
window is not a mistake (it takes its metrics over the whole run, or over the part of the
window that ran, and says which: :func:`controller.metrics.mse_window`); a file (or ``--set``)
whose own ``duration_s`` ends before its window starts is. Every mistake is one
:class:`~hil.errors.ConfigError` naming the file and the key (or the flag).
:func:`check_devices` gives the lines ``hil check`` prints about the devices.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from controller.metrics import mse_window
from drivers.registry import check_shared, driver_class, emulator_class, emulator_model
from drivers.wire import SerialLineUser, check_lines
from hil.config.bench import check_settings
from hil.config.faults import FaultSpec, load_faults
from hil.config.loader import Config, flag_name
from hil.errors import ConfigError


def validate(config: Config, cli_faults: Sequence[str] = ()) -> list[FaultSpec]:
    """Check ``config`` across its fields; return its faults (the ``faults:`` list, then each
    ``--fault`` of ``cli_faults``), validated. Raises ConfigError with the file attached."""
    try:
        return _validate(config, cli_faults)
    except ConfigError as err:
        raise (err if err.file else err.with_file(config.file)) from None


def _validate(config: Config, cli_faults: Sequence[str]) -> list[FaultSpec]:
    scenario = config.scenario
    limits = scenario.limits
    for low, high in (("tau_u_min", "tau_u_max"), ("tau_r_min", "tau_r_max")):
        if getattr(limits, low) > getattr(limits, high):
            raise ConfigError(f"limits.{low}", f"at most limits.{high} "
                              f"({getattr(limits, high):g})", getattr(limits, low))
    duration = scenario.duration_s
    cut = "duration_s" in config.flags   # hil run --duration: a run cut short on purpose
    end = (f"its end at {flag_name('duration_s')} {duration:g} s" if cut
           else f"duration_s = {duration:g} s")
    window = scenario.metrics
    if window.window_end_s <= window.window_start_s:
        raise ConfigError("metrics.window_end_s", "greater than metrics.window_start_s "
                          f"({window.window_start_s:g} s)", window.window_end_s)
    if config.window_given and window.window_start_s >= duration and not cut:
        raise ConfigError("metrics.window_start_s", f"before the end of the run, duration_s = "
                          f"{duration:g} s (the MSEs would cover no sample; hil run --duration "
                          "cuts a run short on purpose)", window.window_start_s)
    if config.devices:
        check_settings(config.bench, list(config.devices))
        check_shared({n: (d.url, d.emulator) for n, d in config.devices.items()})
        serial_lines(config)
    if not (config.faults or cli_faults):
        return []
    if cli_faults and not config.devices:
        raise ConfigError("--fault", "used with a config that has devices (a bench run)",
                          cli_faults[0])
    faults = load_faults(config.faults, list(cli_faults), config.devices)
    rate = scenario.controller.rate_hz
    for spec in faults:
        at = spec.t_s if spec.tick is None else spec.tick / rate
        if at is not None and at >= duration:
            when = (f"t = {at:g} s" if spec.tick is None
                    else f"tick {spec.tick} = {at:g} s at {rate:g} Hz")
            raise ConfigError(spec.key, f"a fault within the run, before {end}", when)
    return faults


def serial_lines(config: Config) -> list[str]:
    """One line per serial line of the config's devices: its wire time per control tick
    (:func:`drivers.wire.check_lines`, which refuses a ``controller.rate_hz`` whose tick a
    line cannot carry, naming the baud it would need). Builds each driver without I/O."""
    uses = []
    for name, spec in config.devices.items():
        model = emulator_model(spec.url)
        url = spec.url if model is None else emulator_class(
            model, f"devices.{name}.url").from_options(name, spec.emulator).planned_url()
        device = driver_class(spec.url, name).from_url(url, name, spec.options)
        use = device.line_use() if isinstance(device, SerialLineUser) else None
        if use is not None:   # an emulator's pty is a line of its own
            uses.append(use if model is None else
                        dataclasses.replace(use, line=f"{use.line} ({model} of {name})"))
    return check_lines(uses, config.bench.control_rate_hz, "controller.rate_hz") if uses else []


def check_devices(config: Config) -> list[str]:
    """One line per device (its backend and where it is), then one per serial line (its wire
    time per tick, :func:`serial_lines`). Every device was checked without
    contacting it when the config was resolved (:func:`drivers.registry.device_options`: the
    driver's ``from_url``, for ``emu://MODEL`` against the emulator's ``planned_url()``)."""
    lines = []
    for name, spec in config.devices.items():
        model = emulator_model(spec.url)
        where = f"emulator {model}" if model is not None else spec.url
        lines.append(f"{name}: {driver_class(spec.url, name).__name__} at {where}")
    try:
        lines.extend(serial_lines(config))
    except ConfigError as err:
        raise err.with_file(config.file) from None
    return lines


def planned_window(config: Config) -> tuple[tuple[float, float], str]:
    """The window [start, end] [s] the run of ``config`` takes its MSEs over if every planned
    tick runs on time (``duration_s`` at ``controller.rate_hz``), and why
    (:func:`controller.metrics.mse_window`; cycles missed on the bench end a run later)."""
    scenario = config.scenario
    dt = 1.0 / scenario.controller.rate_hz
    ticks = max(1, int(round(scenario.duration_s * scenario.controller.rate_hz)))
    window = (scenario.metrics.window_start_s, scenario.metrics.window_end_s)
    bounds, why, _ = mse_window(np.arange(ticks) * dt, window, dt)
    return bounds, why
