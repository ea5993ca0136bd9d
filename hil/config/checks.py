"""The checks across fields of a resolved configuration: one function, :func:`validate`, that
``hil check`` and ``hil run`` both call before anything starts.

What one field's type and bounds cannot say (those the builder checks, :mod:`drivers.schema`):
the input limits' order, a metrics window that starts after the config's own duration, the
bench's device names and exchange rates, the faults (their grammar, targets and times, none
after the duration). "The config's own duration" is ``duration_s`` as the file and its
``--set`` overrides give it: a run that ``--duration`` makes shorter is not a config error (it
takes its metrics over what ran). Every mistake is one :class:`~hil.errors.ConfigError` naming
the file and the key.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from hil.bench.settings import check_settings
from hil.errors import ConfigError

if TYPE_CHECKING:
    from hil.bench.faults import FaultSpec
    from hil.config.loader import Config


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
    duration = (config.file_duration_s if config.file_duration_s is not None
                else scenario.duration_s)
    window = scenario.metrics
    if window.window_end_s <= window.window_start_s:
        raise ConfigError("metrics.window_end_s", "greater than metrics.window_start_s "
                          f"({window.window_start_s:g} s)", window.window_end_s)
    if config.window_given and window.window_start_s >= duration:
        raise ConfigError("metrics.window_start_s", f"before the end of the run, duration_s = "
                          f"{duration:g} s (the MSEs would cover no sample)",
                          window.window_start_s)
    if config.devices:
        check_settings(config.bench, list(config.devices))
        serial_lines(config)
    if not (config.faults or cli_faults):
        return []
    if cli_faults and not config.devices:
        raise ConfigError("--fault", "used with a config that has devices (a bench run)",
                          cli_faults[0])
    from hil.bench.faults import load_faults

    faults = load_faults(config.faults, list(cli_faults), config.devices)
    rate = scenario.controller.rate_hz
    for spec in faults:
        at = spec.t_s if spec.tick is None else spec.tick / rate
        if at is not None and at >= duration:
            when = (f"t = {at:g} s" if spec.tick is None
                    else f"tick {spec.tick} = {at:g} s at {rate:g} Hz")
            raise ConfigError(spec.key, f"a fault within the run, before duration_s = "
                              f"{duration:g} s", when)
    return faults


def serial_lines(config: Config) -> list[str]:
    """One line per serial line of the config's devices: its wire time per control tick
    (:func:`drivers.wire.check_lines`, which refuses a ``controller.rate_hz`` whose tick a
    line cannot carry, naming the baud it would need). Builds each driver without I/O."""
    import dataclasses

    from drivers.registry import driver_class, emulator_class, emulator_model
    from drivers.wire import SerialLineUser, check_lines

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
