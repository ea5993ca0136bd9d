"""The safe sequence that ends every bench run, and the watch that decides when to run it.

:func:`make_safe` puts every device in its safe state (a drive's OFF1 ramp to zero speed,
a servo to centre) -- each device tried even when another fails --, waits a bounded time
for them to get there, and reports what each one reached. :class:`OverrunStorm` counts overruns
in a sliding window, less those a pause of the host accounts for
(:func:`hil.realtime.witness.pause_explains_overrun`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

from drivers.base import Device
from drivers.contracts import Drive

SETTLED = {"speed_rad_s": 2.1, "angle_rad": 0.01}
"""How close to zero a reported signal must be for its device to count as safe [SI units]. A
drive (:class:`drivers.contracts.Drive`) must also report its pulses off (not "operation
enabled"): OFF1 has ended, and what turns is a shaft coasting with no torque. 2.1 rad/s is a
SINAMICS drive's standstill threshold (p1226, 20 rpm by default); the emulated V90 switches off
below 1.57 rad/s. (Waiting for the coasting shaft to reach 1 rad/s took 1.7 s of every run's
end.)"""

SAFE_TRIES = 3
"""Attempts at the safe-state command of a device whose link was not known dead."""

POLL_S = 0.02
"""Time between two reads while waiting for the devices to settle [s]."""

EventFn = Callable[..., None]
"""``events(kind, **fields)``: how the safe sequence reports what it did."""


def _signal_of(name: str, device: Device, signals: Mapping[str, str]) -> str | None:
    """The signal by which device ``name`` is judged safe: its actuator's (``signals``) when
    :data:`SETTLED` knows it, else the first of its feedback signals that it knows; None
    when it knows none (a plug-in kind's ``command``): the device then counts as safe once it
    took the safe-state command and answered a read."""
    signal_name = signals.get(name)
    if signal_name in device.feedback_signals and signal_name in SETTLED:
        return signal_name
    return next((s for s in device.feedback_signals if s in SETTLED), None)


def _settled(device: Device, signal_name: str | None, reading: Mapping[str, float]) -> bool:
    """Whether ``reading`` shows ``device`` in its safe state (see :data:`SETTLED`)."""
    if isinstance(device, Drive) and reading.get("operation_enabled"):
        return False
    return signal_name is None or abs(reading.get(signal_name, 0.0)) <= SETTLED[signal_name]


def make_safe(devices: Mapping[str, Device], failed: set[str], timeout_s: float,
              events: EventFn, reply_timeout_s: float | None = None,
              signals: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Command the safe state on every open device, then wait up to ``timeout_s`` [s] for the
    reported signal of each (``signals``: device -> the signal of the actuator it drives;
    default: the first its feedback has that :data:`SETTLED` knows) to reach
    :data:`SETTLED`. ``failed`` names devices whose link is known dead: they are still tried
    once, without waiting. Returns, per device, whether the command was delivered and the last
    reading."""
    signals = signals or {}
    outcome: dict[str, Any] = {}
    for name, device in devices.items():
        tries = 1 if name in failed else SAFE_TRIES
        for attempt in range(1, tries + 1):
            try:
                device.safe_state(reply_timeout_s)
            except Exception as err:  # noqa: BLE001 - every other device must still be made safe
                outcome[name] = {"delivered": False, "error": str(err)}
                events("safe_state_failed", device=name, error=str(err), attempt=attempt)
                continue
            outcome[name] = {"delivered": True}
            events("safe_state_sent", device=name, attempt=attempt)
            break
        if not outcome[name]["delivered"]:
            failed.add(name)
    waiting = {name for name, o in outcome.items() if o["delivered"] and name not in failed}
    deadline = time.monotonic() + timeout_s
    while waiting:
        for name in sorted(waiting):
            device = devices[name]
            signal_name = _signal_of(name, device, signals)
            try:  # an exchange of the safe setpoint keeps the link's heartbeat alive
                reading = (device.exchange({signal_name: 0.0}, reply_timeout_s)
                           if signal_name in device.setpoint_signals
                           else device.read(reply_timeout_s))
            except Exception as err:  # noqa: BLE001 - a read failure ends the wait for it
                outcome[name]["read_error"] = str(err)
                waiting.discard(name)
                continue
            outcome[name]["reading"] = reading
            if _settled(device, signal_name, reading):
                outcome[name]["settled"] = True
                waiting.discard(name)
        if not waiting or time.monotonic() > deadline:
            break
        time.sleep(POLL_S)  # the devices move on their own; this paces the polling only
    for name in waiting:
        outcome[name]["settled"] = False
    for name, o in outcome.items():
        if o.get("delivered"):
            events("safe_state", device=name, settled=o.get("settled", False),
                   reading=o.get("reading"))
    return outcome


def close_all(devices: Mapping[str, Device], events: EventFn) -> None:
    """Close every device (and the emulator it owns); never raises."""
    for name, device in devices.items():
        try:
            device.close()
        except Exception as err:  # noqa: BLE001 - closing must go on
            events("close_failed", device=name, error=str(err))
        else:
            events("device_closed", device=name)


class OverrunStorm:
    """True once ``limit`` overruns happened within ``window_s`` [s]. ``excuse(start, end)``,
    when given, says whether an overrun's tick [start, end] [s] is explained by something
    outside the bench (a pause of the host): such overruns are not counted. It is asked only
    when the count reaches the limit, so that the newest overruns' explanations (which the
    host-pause witness publishes a few milliseconds after the fact) have come in for all but
    the last."""

    def __init__(self, limit: int, window_s: float,
                 excuse: Callable[[float, float], bool] | None = None) -> None:
        self.limit = limit
        self.window_s = window_s
        self.excuse = excuse
        self.excused = 0
        """How many overruns the excuse took out of the count."""
        self._ticks: deque[tuple[float, float]] = deque()

    def add(self, start: float, end: float) -> bool:
        """Count an overrun whose tick ran from ``start`` to ``end`` [s]; True when the storm
        threshold is crossed."""
        ticks = self._ticks
        ticks.append((start, end))
        while ticks and end - ticks[0][1] > self.window_s:
            ticks.popleft()
        if len(ticks) >= self.limit and self.excuse is not None:
            kept = [tick for tick in ticks if not self.excuse(*tick)]
            self.excused += len(ticks) - len(kept)
            ticks.clear()
            ticks.extend(kept)
        return len(ticks) >= self.limit
