"""A device's setpoint and feedback read back from a run directory (``hil excite``'s, ``hil
replay``'s or a bench run's): the actuator the device drove (from the run's ``config.yaml``),
its columns, and when each exchange began (``t``): the setpoint is taken as applied and the
feedback as read then, so the dead time identified is the device's within the exchange's
latency (the feedback is read after the setpoint is written, within the same exchange)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drivers.registry import driver_class
from hil.config.loader import Config, load_config
from hil.data.rundir import read_ticks, ticks_path
from hil.errors import ConfigError
from hil.identify.fit import Recording
from hil.identify.stream import role_of


@dataclass(frozen=True)
class DeviceRecord:
    """What a run recorded of one device: its model (the driver's), its signal and unit, the
    recording, and its emulator options as the run had them (a mapping, maybe empty)."""

    config: Config
    model: str
    signal: str
    unit: str
    recording: Recording
    emulator: dict[str, Any]


def read_device(run_dir: str | Path, device: str) -> DeviceRecord:
    """Read device ``device`` from ``run_dir``; ConfigError (one sentence) when the directory
    has no run of it or its ticks lack the device's columns."""
    run = Path(run_dir)
    config_file = run / "config.yaml"
    if not config_file.is_file():
        raise ConfigError(str(run_dir), "a run directory with a config.yaml (hil excite, hil "
                          "run or hil replay writes one)")
    config = load_config(config_file)
    if device not in config.devices:
        raise ConfigError("--device", f"a device of the run in {run_dir} "
                          f"({', '.join(config.devices) or 'it has none'})", device)
    role = role_of(config, device)
    try:
        ticks = read_ticks(ticks_path(run))
    except (OSError, ValueError) as err:
        raise ConfigError(str(run_dir), f"a run directory with readable ticks ({err})") from None
    sp_col, fb_col = role.columns.setpoint, role.columns.feedback
    missing = [c for c in ("t", sp_col, fb_col) if c not in ticks]
    if missing:
        raise ConfigError(str(run_dir), f"a run whose ticks hold device {device}'s columns "
                          f"(missing {', '.join(missing)})")
    t, sp, y = (np.asarray(ticks[c], dtype=float) for c in ("t", sp_col, fb_col))
    ok = np.isfinite(sp) & np.isfinite(y) & np.isfinite(t)
    spec = config.devices[device]
    model = driver_class(spec.url, device, spec.emulator).model
    emulator = {} if spec.emulator is None else {
        k: getattr(spec.emulator, k) for k in getattr(spec.emulator, "__dataclass_fields__", {})}
    return DeviceRecord(config, model, role.signal, role.unit,
                        Recording(t[ok], sp[ok], t[ok], y[ok]), emulator)
