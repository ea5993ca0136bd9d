"""Drive one declared device alone with a setpoint stream and record it: what ``hil excite``
and ``hil replay`` run. The device is opened through :func:`drivers.registry.open_device` (a
drive enabled at zero speed first), exchanged with at the stream's times (or back to back),
its driver clamping every setpoint to its limits; the config's other devices are opened only to
be put in their safe state, then closed. However it ends (done, Ctrl-C, a device fault) the
device goes through :func:`hil.bench.safety.make_safe` before it is closed, and the run
directory gets what was recorded: ``config.yaml``, ``ticks.parquet`` (``tick``, ``t``: when
each exchange began [s from the first], the actuator's setpoint and feedback columns as a bench
run names them, ``NAME_latency_us`` and the device's other numeric feedback as ``NAME_SIGNAL``),
``events.jsonl`` (a missed exchange too: it is skipped; failures for 0.5 s end the run) and
``metrics.json`` (status, exchanges, the achieved rate and the device's
latency percentiles)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drivers.base import Device
from drivers.contracts import Drive
from drivers.errors import DeviceTimeoutError, ProtocolError
from drivers.registry import open_device
from hil.bench.layout import Role, roles
from hil.bench.safety import close_all, make_safe
from hil.config.loader import Config, to_yaml
from hil.data.parquet_ticks import ParquetTickWriter
from hil.data.record import EventLog, write_json
from hil.errors import ConfigError
from hil.tick import device_latency_column

MAX_SILENCE_S = 0.5
"""How long exchanges may keep failing (no reply, a bad one) before the stream ends as a
device fault [s] (a pause of the host costs a few in a row; a dead link does not recover)."""
SAFE_TIMEOUT_S = 5.0
"""How long the safe sequence waits for the device to settle [s]."""

_SUFFIX_UNITS = (("_rad_s", "rad/s"), ("_rad", "rad"), ("_nm", "N m"), ("_us", "us"),
                 ("_s", "s"), ("_v", "V"), ("_c", "C"))


def unit_of(name: str) -> str:
    """The unit a signal's name carries in its suffix ("" without one)."""
    return next((unit for suffix, unit in _SUFFIX_UNITS if name.endswith(suffix)), "")


def role_of(config: Config, device: str) -> Role:
    """The declared actuator ``device`` drives in ``config``; ConfigError naming ``--device``
    otherwise."""
    for role in roles(config):
        if role.device == device:
            return role
    driven = [r.device for r in roles(config) if r.device]
    raise ConfigError("--device", f"a device of {config.file} that drives an actuator "
                      f"({', '.join(driven) or 'none'})", device)


def setpoint_range(config: Config, role: Role) -> tuple[float, float]:
    """The actuator's setpoint range [its unit] as the config declares it."""
    actuator = config.actuators.build()[role.index]
    return actuator.setpoint_min, actuator.setpoint_max


@dataclass(frozen=True)
class Stream:
    """What to send: ``setpoint(t)`` [the signal's unit] for ``t`` [s] from the start, for
    ``duration_s``, one exchange every ``period_s`` (None: back to back)."""

    setpoint: Callable[[float], float]
    duration_s: float
    period_s: float | None


def recorded_stream(t_sp: np.ndarray, sp: np.ndarray) -> Stream:
    """A stream that sends the setpoints ``sp`` at the times ``t_sp`` [s] (from the first),
    each held until the next, exchanging back to back."""
    times = t_sp - t_sp[0]

    def setpoint(t: float) -> float:
        return float(sp[max(0, int(np.searchsorted(times, t, side="right")) - 1)])

    return Stream(setpoint, float(times[-1]) + 1e-3, None)


def run_stream(config: Config, device_name: str, stream: Stream, out: Path,
               kind: str) -> dict[str, Any]:
    """Send ``stream`` to ``device_name`` of ``config`` and record the run into ``out``
    (``kind``: ``excite`` or ``replay``, for the events); returns ``metrics.json``'s content.
    A device error is raised after the device was made safe and the files closed."""
    role = role_of(config, device_name)
    spec = config.devices[device_name]
    (out / "config.yaml").write_text(to_yaml(config), encoding="utf-8")
    events = EventLog(out / "events.jsonl")
    clock = [0.0]

    def log(kind_: str, **fields: Any) -> None:
        events.event(kind_, 0, clock[0], **fields)

    _hold_others_safe(config, device_name, log)
    device = open_device(spec.url, spec.name, spec.options, spec.emulator)
    status, extra = "completed", []
    rows: list[list[float]] = []
    try:
        device.open()
        if isinstance(device, Drive):
            device.enable()
        extra = [s for s in device.feedback_signals if s != role.signal]
        log(kind, device=device_name, signal=role.signal, duration_s=stream.duration_s)
        _exchange_loop(device, role.signal, stream, extra, clock, rows, log)
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    except Exception as err:
        status = "faulted"
        log("fault", device=device_name, error=str(err))
        raise
    finally:
        if device.is_open:
            make_safe({device_name: device}, set(), SAFE_TIMEOUT_S, log,
                      signals={device_name: role.signal})
        close_all({device_name: device}, log)
        metrics = _finish(out, config, device_name, role, extra, rows, status, device)
        log("end", status=status)
        events.close()
    return metrics


def _hold_others_safe(config: Config, excited: str, log: Callable[..., None]) -> None:
    """Open every other device of ``config`` only to command its safe state, then close it."""
    others: dict[str, Device] = {}
    try:
        for name, spec in config.devices.items():
            if name != excited:
                others[name] = open_device(spec.url, spec.name, spec.options, spec.emulator)
                others[name].open()
        if others:
            make_safe(others, set(), SAFE_TIMEOUT_S, log)
    finally:
        close_all(others, log)


def _exchange_loop(device: Device, signal: str, stream: Stream, extra: list[str],
                   clock: list[float], rows: list[list[float]], log: Callable[..., None]
                   ) -> None:
    """Exchange until the stream ends, appending one row per answered exchange to ``rows``;
    a missed or bad reply is logged and skipped; failures for :data:`MAX_SILENCE_S` end it."""
    t0 = last_ok = time.monotonic()
    k = missed = 0
    while True:
        due = t0 + k * stream.period_s if stream.period_s else time.monotonic()
        wait = due - time.monotonic()
        if wait > 0.0:
            time.sleep(wait)   # pacing the exchanges, not synchronising with anything
        sent = time.monotonic()
        t = sent - t0
        if t >= stream.duration_s:
            return
        value = float(stream.setpoint(t))
        k += 1
        clock[0] = t
        try:
            fb = device.exchange({signal: value})
        except (DeviceTimeoutError, ProtocolError) as err:
            missed += 1
            log("exchange_missed", device=device.name, error=str(err), in_a_row=missed)
            if time.monotonic() - last_ok > MAX_SILENCE_S:
                raise
            continue
        missed = 0
        last_ok = time.monotonic()
        latency = time.monotonic() - sent
        sent_value = device.sent.get(signal, value)   # what went on the wire, limited
        rows.append([float(len(rows)), t, sent_value, float(fb.get(signal, math.nan)),
                     latency * 1e6, *(float(fb.get(s, math.nan)) for s in extra)])


def _finish(out: Path, config: Config, name: str, role: Role, extra: list[str],
            rows: list[list[float]], status: str, device: Device) -> dict[str, Any]:
    """Write ``ticks.parquet`` and ``metrics.json``; returns the metrics."""
    columns = ["tick", "t", role.columns.setpoint, role.columns.feedback,
               device_latency_column(name), *(f"{name}_{s}" for s in extra)]
    units = {"tick": "1", "t": "s", role.columns.setpoint: role.unit,
             role.columns.feedback: role.unit, device_latency_column(name): "us",
             **{f"{name}_{s}": unit_of(s) for s in extra}}
    writer = ParquetTickWriter(out / "ticks.parquet", columns, units, to_yaml(config))
    for row in rows:
        writer.write(row)
    writer.close(status)
    data = np.asarray(rows, dtype=float).reshape(-1, len(columns))
    span = float(data[-1, 1] - data[0, 1]) if len(data) > 1 else 0.0
    latency = data[:, 4] if len(data) else np.zeros(0)
    metrics = {
        "status": status, "device": name, "actuator": role.actuator, "ticks": len(data),
        "duration_s": span, "exchange_rate_hz": (len(data) - 1) / span if span > 0 else 0.0,
        "latency_p50_us": float(np.percentile(latency, 50)) if len(latency) else None,
        "latency_p99_us": float(np.percentile(latency, 99)) if len(latency) else None,
        "device_stats": device.stats.snapshot()}
    write_json(out / "metrics.json", metrics)
    return metrics
