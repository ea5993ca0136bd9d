"""What the live scope shows of one bench run, gathered from what the run shares: its
``started`` event (rate, duration, the shared-memory blocks), the tick rows peeked from the
ring (:class:`~hil.web.ring.RingPeek`), the overrun counter of the ``words`` block, the events
as ``events.jsonl`` grows, and optionally the supervisor's last snapshot (``extras``: the
device counters, known only to the process that runs the bench).

:meth:`Feed.poll` is called by the server's loop (10 times a second); the page's sessions
read the feed on the same loop, so nothing here is shared between threads but ``extras()``,
a dict the supervisor replaces whole.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil.bench.layout import WORDS, row_layout
from hil.config.loader import Config
from hil.data.rundir import EVENTS_FILE
from hil.tick import LATENESS, device_latency_column
from hil.web.ring import RingPeek, WordsPeek
from plant.paths import build_path

KEEP_S = 120.0
"""Seconds of rows the feed keeps for a page that opens late (the longest time span) [s]."""

EVENTS_KEPT = 500
"""Events the feed keeps (the newest)."""

STATS_S = 1.0
"""The window of the lateness and latency figures while the run goes on [s]."""

MIN_POLL_S = 0.02
"""The shortest time between two polls of the run's files and memory [s]."""

QUIET = frozenset({"process_started"})
"""Event kinds the page leaves out (start-up detail)."""


@dataclass
class RunState:
    """The run as the page shows it: how far, its counters, its devices, how it ended."""

    t: float | None = None
    tick: int | None = None
    duration_s: float | None = None
    rate_hz: float | None = None
    overruns: int | None = None
    host_pauses: int = 0
    lateness_us: dict[str, float | None] = field(default_factory=dict)
    devices: dict[str, dict[str, Any]] = field(default_factory=dict)
    status: str = "waiting for the run to start"

    @property
    def remaining_s(self) -> float | None:
        """Seconds of the planned run still to go."""
        if self.t is None or self.duration_s is None:
            return None
        return max(0.0, self.duration_s - self.t)


DEVICE_EVENTS = frozenset({"device_state", "device_error", "device_recovered",
                           "device_reconnected"})
"""The events that say how a device is (its status word decoded, its errors, reconnects)."""


def device_news(event: Mapping[str, Any]) -> dict[str, Any]:
    """What a device event says of its device, as the page's devices table shows it:
    ``status`` (a drive's status word decoded: operation enabled, fault), ``state``, and
    ``reconnects``."""
    kind = event.get("kind")
    if kind == "device_state":
        words = ["fault" if event.get("fault") else
                 "operation enabled" if event.get("operation_enabled") else "not enabled"]
        return {"status": f"{event.get('status_word')} {words[0]}",
                "state": "fault" if event.get("fault") else "ok"}
    if kind == "device_error":
        return {"state": f"error ({event.get('consecutive')} in a row)"}
    if kind == "device_recovered":
        return {"state": "ok"}
    return {"reconnects": event.get("reconnects")}


def _pct(values: np.ndarray, q: float) -> float | None:
    values = values[np.isfinite(values)]
    return float(np.percentile(values, q)) if values.size else None


class Feed:
    """One run's rows, events and state for the page (module docstring). ``stop`` asks the
    run to stop (None: a read-only scope)."""

    def __init__(self, run_dir: str | Path, config: Config,
                 extras: Callable[[], Mapping[str, Any]] | None = None,
                 stop: Callable[[], None] | None = None) -> None:
        self.run_dir = Path(run_dir)
        self.config = config
        layout = row_layout(config)
        self.columns: tuple[str, ...] = layout.names
        self.units: dict[str, str] = dict(layout.units)
        self.devices: tuple[str, ...] = tuple(config.devices)
        self.extras = extras
        self.stop = stop
        self.state = RunState(duration_s=config.scenario.duration_s,
                              rate_hz=config.bench.control_rate_hz)
        capacity = int(KEEP_S * config.bench.control_rate_hz)
        self._buf = np.full((capacity, len(self.columns)), np.nan)
        self.count = 0
        """Rows seen so far (the absolute index of the next one)."""
        self.events: list[dict[str, Any]] = []
        self.events_seen = 0
        """Events seen so far (the absolute index of the next one)."""
        self.started: dict[str, Any] | None = None
        self.finished = False
        self._ring: RingPeek | None = None
        self._words: WordsPeek | None = None
        self._ring_count = 0
        self._events_at = 0
        self._partial = b""
        self._polled_at = -math.inf
        self._device_news: dict[str, dict[str, Any]] = {}
        self._i_t, self._i_tick = self.columns.index("t"), self.columns.index("tick")

    # -- polling -----------------------------------------------------------------------------

    def refresh(self) -> None:
        """:meth:`poll`, unless that was less than :data:`MIN_POLL_S` ago: the server's loop
        refreshes, and each session before its update (a tick reaches the browser one update
        period after it is pushed, not two)."""
        now = time.monotonic()
        if now - self._polled_at >= MIN_POLL_S:
            self.poll()

    def poll(self) -> None:
        """Take in what the run published since the last poll."""
        self._polled_at = time.monotonic()
        self._read_events()
        if self._ring is not None:
            rows, self._ring_count = self._ring.since(self._ring_count)
            self._append(rows)
        self._update_state()

    def _read_events(self) -> None:
        path = self.run_dir / EVENTS_FILE
        try:
            with open(path, "rb") as f:
                f.seek(self._events_at)
                chunk = f.read()
        except OSError:
            return
        self._events_at += len(chunk)
        lines = (self._partial + chunk).split(b"\n")
        self._partial = lines.pop()       # a line still being written
        for line in lines:
            if line.strip():
                self._event(json.loads(line))

    def _event(self, event: dict[str, Any]) -> None:
        kind = event.get("kind")
        if kind == "started" and self.started is None:
            self.started = event
            self._attach(event)
        elif kind == "host_pause":
            self.state.host_pauses += 1
        elif kind == "finished":
            self.finished = True
            self.state.status = f"finished: {event.get('status')}"
            if event.get("reason"):
                self.state.status += f" ({event['reason']})"
        elif kind in DEVICE_EVENTS and event.get("device") in self.devices:
            self._device_news.setdefault(str(event["device"]), {}).update(device_news(event))
        elif kind == "stop_requested" and not self.finished:
            self.state.status = "stopping"
        if kind in QUIET:
            return
        self.events.append(event)
        self.events_seen += 1
        del self.events[:-EVENTS_KEPT]

    def _attach(self, started: Mapping[str, Any]) -> None:
        """Map the run's ring and words, named by its ``started`` event."""
        self.state.rate_hz = float(started.get("rate_hz") or self.state.rate_hz or 0.0)
        self.state.duration_s = float(started.get("duration_s") or self.state.duration_s or 0)
        ring = started.get("ring")
        blocks = started.get("shm") or []
        try:
            if ring:
                if int(ring["width"]) != len(self.columns):
                    raise ValueError(f"the ring's rows have {ring['width']} columns, the "
                                     f"config's {len(self.columns)}")
                self._ring = RingPeek(str(ring["name"]), int(ring["width"]),
                                      int(ring["capacity"]))
            if len(blocks) > 2:
                self._words = WordsPeek(str(blocks[2]), WORDS)
        except (OSError, ValueError) as err:   # the run ended before the page looked
            self.events.append({"kind": "scope", "t": 0.0,
                                "message": f"the run's shared memory is gone ({err})"})
        if not self.finished:
            self.state.status = "running"

    def _append(self, rows: np.ndarray) -> None:
        n = rows.shape[0]
        if not n:
            return
        capacity = self._buf.shape[0]
        rows = rows[-capacity:]
        slots = np.arange(self.count + n - rows.shape[0], self.count + n) % capacity
        self._buf[slots] = rows
        self.count += n

    def _update_state(self) -> None:
        state = self.state
        if self.count:
            last = self._buf[(self.count - 1) % self._buf.shape[0]]
            state.t, state.tick = float(last[self._i_t]), int(last[self._i_tick])
        if self._words is not None:
            state.overruns = self._words.u("overruns")
        rate = state.rate_hz or 100.0
        recent, _ = self.rows_since(self.count - max(1, int(STATS_S * rate)))
        late = recent[:, self.columns.index(LATENESS)]
        state.lateness_us = {"p50": _pct(late, 50), "p99": _pct(late, 99),
                             "max": _pct(late, 100)}
        counters = (self.extras() if self.extras is not None else {}).get("devices") or {}
        for name in self.devices:
            lat = recent[:, self.columns.index(device_latency_column(name))]
            finite = lat[np.isfinite(lat)]
            device = {k: v for k, v in dict(counters.get(name) or {}).items()
                      if not k.startswith("latency")}
            device.update(self._device_news.get(name, {}))
            device.update({"latency_us": float(finite[-1]) if finite.size else None,
                           "latency_p50_us": _pct(lat, 50), "latency_p99_us": _pct(lat, 99)})
            state.devices[name] = device

    # -- reading ------------------------------------------------------------------------------

    def rows_since(self, cursor: int, every: int = 1) -> tuple[np.ndarray, int]:
        """The rows after the first ``cursor`` seen (as many as kept), and the new cursor;
        with ``every`` n > 1 only the rows whose absolute index is a multiple of n (the same
        rows whatever the cursors: a display's decimation)."""
        capacity = self._buf.shape[0]
        first = max(0, cursor, self.count - capacity)
        first += -first % every
        if first >= self.count:
            return np.empty((0, len(self.columns))), self.count
        return self._buf[np.arange(first, self.count, every) % capacity].copy(), self.count

    def events_since(self, cursor: int) -> tuple[list[dict[str, Any]], int]:
        """The events after the first ``cursor`` seen (as many as kept), and the new cursor."""
        missing = self.events_seen - cursor
        return (self.events[-missing:] if missing > 0 else []), self.events_seen

    def reference_path(self, points: int = 400) -> tuple[list[float], list[float]]:
        """The desired path's x, y [m] over what the run can cover: from the path parameter's
        start over the planned duration at twice the desired speed."""
        scenario = self.config.scenario
        path = build_path(scenario.path)
        w0 = float(getattr(scenario.plant.initial, "w0", 0.0))
        u_d = float(getattr(scenario.controller, "u_d", 1.0) or 1.0)
        span = 2.0 * u_d * max(1.0, float(scenario.duration_s))
        ws = np.linspace(w0, w0 + span, points)
        xs, ys = [], []
        for w in ws:
            p = path.eval(float(w))
            if math.isfinite(p.x) and math.isfinite(p.y):
                xs.append(p.x)
                ys.append(p.y)
        return xs, ys

    def close(self) -> None:
        """Unmap the run's shared memory; a poll after it (a session's last update while the
        server stops) reads no more rows."""
        for block in (self._ring, self._words):
            if block is not None:
                block.close()
        self._ring = self._words = None


def labels(columns: Sequence[str], units: Mapping[str, str]) -> list[tuple[str, str]]:
    """The chooser's options: (column, ``column [unit]``)."""
    return [(c, f"{c} [{units[c]}]" if units.get(c) else c) for c in columns]
