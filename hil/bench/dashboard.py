"""The live dashboard of a bench run: a rich ``Live`` view drawn from a plain snapshot dict.

The supervisor builds a snapshot a few times a second and calls :meth:`Dashboard.update`,
which redraws at most 5 times a second (a human needs no more; a frame is ~3 ms of the
supervisor's CPU, and the real-time processes never see the dashboard). The dashboard is off
with ``--no-live`` and whenever stdout is not a terminal (:func:`live_enabled`); then
``update`` does nothing.

Snapshot keys, SI units; the names of the vehicle and controller keys are those of the tick
columns (``hil.sim.loop.TICK_COLUMNS``), so the last tick row as a dict is most of a snapshot. Every
key is optional: a missing, ``None`` or NaN value shows as ``-``.

===================================  ==========================================================
``t``, ``duration_s``                time into the run and its planned length [s]
``tick``, ``rate_hz``                control tick counter and control rate [Hz]
``x``, ``y``, ``psi``                position [m] and heading [rad]
``u``, ``v``, ``r``                  surge, sway [m/s], yaw rate [rad/s]
``u_d``, ``r_d``                     desired surge [m/s] and yaw rate [rad/s]
``x_e``, ``y_e``, ``psi_e``          along-track, cross-track [m] and heading error [rad]
``tau_u``, ``tau_r``                 thrust [N] and yaw moment [N m] from the reported actuators
``tau_u_cmd``, ``tau_r_cmd``         thrust and yaw moment the controller demanded
``speed_sp_rad_s``, ``speed_rad_s``  propeller shaft speed setpoint and actual [rad/s]
``angle_sp_rad``, ``angle_rad``      rudder angle setpoint and actual [rad]
``overruns``                         missed control cycles so far
``lateness_p50_us`` ... ``_max_us``  control tick lateness percentiles [us]
``devices``                          ``{NAME: {ok, state, latency_p50_us, latency_p99_us,
                                     requests, errors, retries, timeouts, reconnects}}``
``stats_window``                     what the lateness and latency figures cover (``last 1.0
                                     s`` while running, ``whole run`` at the end); the
                                     counters are always whole-run totals
``status``                           one word on the run (``running``, ``stopping``, ...)
===================================  ==========================================================
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from types import TracebackType
from typing import Any

from rich.console import Console, Group, RenderableType
from rich.live import Live
from rich.panel import Panel
from rich.progress_bar import ProgressBar
from rich.text import Text

RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
"""Shaft speed [rad/s] -> [rpm]."""

DEFAULT_MIN_INTERVAL_S = 0.2
"""Fastest redraw the dashboard does, whatever the caller's rate [s] (5 Hz: a frame costs
~3 ms of the supervisor's CPU, which it shares with the emulators on a small machine)."""


def live_enabled(no_live: bool, console: Console) -> bool:
    """Whether to draw the live view: not asked off and stdout is a terminal."""
    return not no_live and console.is_terminal


def _number(snapshot: Mapping[str, Any], key: str) -> float | None:
    """The snapshot's value under ``key`` as a finite float, or None."""
    value = snapshot.get(key)
    if value is None or isinstance(value, bool):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _fmt(value: float | None, spec: str, scale: float = 1.0) -> str:
    """``value * scale`` formatted with ``spec``, or ``-`` when unknown."""
    return "-" if value is None else format(value * scale, spec)


def _clock(seconds: float | None) -> str:
    """Seconds as ``M:SS`` (or ``H:MM:SS``)."""
    if seconds is None:
        return "-:--"
    total = max(0, int(seconds + 0.5))
    hours, rest = divmod(total, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


DEG = math.degrees(1.0)


def _wrapped_deg(value: float | None) -> float | None:
    """An angle [rad] as degrees in [-180, 180)."""
    return None if value is None else (math.degrees(value) + 180.0) % 360.0 - 180.0


Cell = tuple[str, int, str, str]
"""One cell of a text row: (text, width, "<" or ">", rich style)."""

LABEL_W, VALUE_W, GAP = 24, 14, "   "


def _line(out: Text, cells: list[Cell]) -> None:
    """Append one row of fixed-width cells and a newline to ``out``. The dashboard is drawn
    as preformatted text: rich tables re-measure every cell and cost ~10x more per frame."""
    for k, (text, width, align, style) in enumerate(cells):
        if k:
            out.append(" ")
        clipped = text if len(text) <= width else text[: width - 1] + "~"
        out.append(clipped.ljust(width) if align == "<" else clipped.rjust(width), style=style)
    out.append("\n")


def _pairs_block(out: Text, columns: list[tuple[str, list[tuple[str, str, str]]]]) -> None:
    """Side-by-side columns of label/value pairs under a bold title each."""
    gap: Cell = ("", len(GAP) - 1, "<", "")
    cells: list[Cell] = []
    for title, _ in columns:
        cells += [gap] if cells else []
        cells += [(title, LABEL_W + 1 + VALUE_W, "<", "bold")]
    _line(out, cells)
    for k in range(max(len(rows) for _, rows in columns)):
        cells = []
        for _, rows in columns:
            label, value, style = rows[k] if k < len(rows) else ("", "", "")
            cells += [gap] if cells else []
            cells += [(label, LABEL_W, "<", "dim"), (value, VALUE_W, ">", style)]
        _line(out, cells)


def _state_block(out: Text, s: Mapping[str, Any]) -> None:
    """Vehicle, following errors and timing side by side."""
    n = _number
    u, u_d = n(s, "u"), n(s, "u_d")
    overruns = n(s, "overruns")
    tick = n(s, "tick")
    _pairs_block(out, [
        ("vehicle", [
            ("position x, y [m]", f"{_fmt(n(s, 'x'), '.2f')}, {_fmt(n(s, 'y'), '.2f')}", ""),
            ("heading [deg]", _fmt(_wrapped_deg(n(s, "psi")), ".1f"), ""),
            ("surge u / u_d [m/s]", f"{_fmt(u, '.3f')} / {_fmt(u_d, '.2f')}", ""),
            ("sway v [m/s]", _fmt(n(s, "v"), ".3f"), ""),
            ("yaw rate r / r_d [deg/s]",
             f"{_fmt(n(s, 'r'), '.2f', DEG)} / {_fmt(n(s, 'r_d'), '.2f', DEG)}", ""),
        ]),
        ("following errors", [
            ("along-track x_e [m]", _fmt(n(s, "x_e"), ".3f"), ""),
            ("cross-track y_e [m]", _fmt(n(s, "y_e"), ".3f"), ""),
            ("heading psi_e [deg]", _fmt(n(s, "psi_e"), ".2f", DEG), ""),
            ("surge u - u_d [m/s]",
             _fmt(None if u is None or u_d is None else u - u_d, ".3f"), ""),
        ]),
        ("timing", [
            ("rate [Hz]", _fmt(n(s, "rate_hz"), ".0f"), ""),
            ("ticks done", _fmt(None if tick is None else tick + 1, ".0f"), ""),
            ("overruns", _fmt(overruns, ".0f"), "bold yellow" if overruns else "green"),
            ("lateness p50/p99 [us]",
             f"{_fmt(n(s, 'lateness_p50_us'), '.0f')}/{_fmt(n(s, 'lateness_p99_us'), '.0f')}",
             ""),
            ("lateness max [us]", _fmt(n(s, "lateness_max_us"), ".0f"), ""),
            ("lateness, latency over", str(s.get("stats_window") or "-"), "dim"),
        ]),
    ])


def _actuators_block(out: Text, s: Mapping[str, Any]) -> None:
    n = _number
    w = 12
    _line(out, [("actuator", 18, "<", "bold"), ("setpoint", w, ">", "bold"),
                ("actual", w, ">", "bold"), ("force", w, ">", "bold"),
                ("demanded", w, ">", "bold")])
    _line(out, [("propeller [rpm]", 18, "<", "dim"),
                (_fmt(n(s, "speed_sp_rad_s"), ".0f", RAD_S_TO_RPM), w, ">", ""),
                (_fmt(n(s, "speed_rad_s"), ".0f", RAD_S_TO_RPM), w, ">", ""),
                (f"{_fmt(n(s, 'tau_u'), '.1f')} N", w, ">", ""),
                (f"{_fmt(n(s, 'tau_u_cmd'), '.1f')} N", w, ">", "")])
    _line(out, [("rudder [deg]", 18, "<", "dim"),
                (_fmt(n(s, "angle_sp_rad"), ".2f", DEG), w, ">", ""),
                (_fmt(n(s, "angle_rad"), ".2f", DEG), w, ">", ""),
                (f"{_fmt(n(s, 'tau_r'), '.1f')} N m", w, ">", ""),
                (f"{_fmt(n(s, 'tau_r_cmd'), '.1f')} N m", w, ">", "")])


def _health(device: Mapping[str, Any]) -> tuple[str, str]:
    """The device's state word and its style: ``ok`` in green, anything else in red."""
    state = str(device.get("state") or ("ok" if device.get("ok", True) else "fault"))
    healthy = bool(device.get("ok", state == "ok"))
    return state, "green" if healthy else "bold red"


_COUNTERS = ("requests", "errors", "retries", "timeouts", "reconnects")


def _devices_block(out: Text, s: Mapping[str, Any]) -> None:
    _line(out, [("device", 18, "<", "bold"), ("health", 12, "<", "bold"),
                ("lat p50/p99 [us]", 17, ">", "bold"),
                *((name, 10, ">", "bold") for name in _COUNTERS)])
    devices = s.get("devices") or {}
    for name, device in devices.items():
        state, style = _health(device)
        latency = (f"{_fmt(_number(device, 'latency_p50_us'), '.0f')}/"
                   f"{_fmt(_number(device, 'latency_p99_us'), '.0f')}")
        _line(out, [(str(name), 18, "<", ""), (state, 12, "<", style), (latency, 17, ">", ""),
                    *((_fmt(_number(device, key), ".0f"), 10, ">", "") for key in _COUNTERS)])
    if not devices:
        _line(out, [("-", 18, "<", ""), ("no devices", 12, "<", "dim")])
    window = s.get("stats_window")
    if window:
        _line(out, [(f"latency over the {window}; counters over the whole run"
                     if window != "whole run" else "latency and counters over the whole run",
                     78, "<", "dim")])


def _progress(s: Mapping[str, Any]) -> tuple[Text, ProgressBar]:
    """The run's status with its elapsed and remaining time, and a progress bar."""
    t, duration = _number(s, "t"), _number(s, "duration_s")
    done = 0.0 if t is None else max(0.0, t)
    total = duration if duration and duration > 0 else None
    remaining = None if total is None else max(0.0, total - done)
    line = Text()
    line.append(str(s.get("status") or "running"), style="bold")
    line.append(f"   elapsed {_clock(done)}  remaining {_clock(remaining)}")
    bar = ProgressBar(total=total if total is not None else 1.0,
                      completed=min(done, total) if total is not None else 0.0)
    return line, bar


def render_dashboard(snapshot: Mapping[str, Any], title: str = "hil bench") -> RenderableType:
    """The whole dashboard for one snapshot (see the module docstring for its keys)."""
    body = Text(no_wrap=True, overflow="crop")
    _state_block(body, snapshot)
    body.append("\n")
    _actuators_block(body, snapshot)
    body.append("\n")
    _devices_block(body, snapshot)
    line, bar = _progress(snapshot)
    return Panel(Group(body, line, bar), title=Text(title), border_style="blue")


class Dashboard:
    """The live view of one run; a context manager. ``update`` redraws at most every
    ``min_interval_s`` and does nothing when the view is disabled. No thread is started: the
    caller's ``update`` calls are the only redraws."""

    def __init__(self, title: str = "hil bench", enabled: bool = True,
                 console: Console | None = None,
                 min_interval_s: float = DEFAULT_MIN_INTERVAL_S) -> None:
        self.title = title
        self.console = console or Console()
        self.enabled = enabled
        self.min_interval_s = min_interval_s
        self.redraws = 0
        self._live: Live | None = None
        self._last_draw = -math.inf
        self._last_snapshot: Mapping[str, Any] = {}

    @classmethod
    def for_cli(cls, title: str, no_live: bool, console: Console | None = None) -> Dashboard:
        """The dashboard the CLI wants: enabled unless ``--no-live`` or stdout is no terminal."""
        console = console or Console()
        return cls(title, enabled=live_enabled(no_live, console), console=console)

    def start(self) -> None:
        """Show the view (idempotent)."""
        if not self.enabled or self._live is not None:
            return
        self._live = Live(render_dashboard(self._last_snapshot, self.title),
                          console=self.console, auto_refresh=False, transient=False)
        self._live.start()

    def update(self, snapshot: Mapping[str, Any], force: bool = False) -> bool:
        """Redraw from ``snapshot`` unless the last redraw is too recent; True if it drew."""
        self._last_snapshot = snapshot
        if not self.enabled:
            return False
        now = time.monotonic()
        if not force and now - self._last_draw < self.min_interval_s:
            return False
        if self._live is None:
            self.start()
        assert self._live is not None
        self._live.update(render_dashboard(snapshot, self.title), refresh=True)
        self._last_draw = now
        self.redraws += 1
        return True

    def stop(self) -> None:
        """Draw the last snapshot and leave it on screen (idempotent)."""
        live, self._live = self._live, None
        if live is None:
            return
        live.update(render_dashboard(self._last_snapshot, self.title), refresh=True)
        live.stop()

    def __enter__(self) -> Dashboard:
        self.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()
