"""The live dashboard of a bench run: a rich ``Live`` view drawn from a plain snapshot dict.

The supervisor builds a snapshot a few times a second and calls :meth:`Dashboard.update`,
which redraws at most 5 times a second (a human needs no more; a frame is ~3 ms of the
supervisor's CPU, and the real-time processes never see the dashboard). It lays itself out
for the terminal's width: from 80 columns up every value is shown, blocks side by side as far
as they fit. The dashboard is off with ``--no-live`` and whenever stdout is not a terminal
(:func:`live_enabled`); then :meth:`Dashboard.for_cli` gives :class:`ProgressLines`, plain
lines: a start line, a progress line every few seconds of the run and each warning as it
shows.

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
``tau_u``, ``tau_r`` (``tau_v``)     thrust [N] and yaw moment [N m] (sway force [N]) from the
                                     reported actuators
``tau_u_cmd``, ``tau_r_cmd``         thrust and yaw moment the controller demanded
``NAME_<q>_sp_<unit>``, ``NAME_<q>_<unit>``  each actuator's setpoint and actual, e.g.
                                     ``propeller_speed_sp_rad_s`` [rad/s] (shown in rpm),
                                     ``rudder_angle_rad`` [rad] (shown in deg)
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

from rich.console import Console, ConsoleOptions, Group, RenderableType, RenderResult
from rich.live import Live
from rich.panel import Panel
from rich.progress_bar import ProgressBar
from rich.text import Text

from hil.shown_units import RAD_TO_DEG, shown
from hil.tick import actuators_in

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



def _wrapped_deg(value: float | None) -> float | None:
    """An angle [rad] as degrees in [-180, 180)."""
    return None if value is None else (math.degrees(value) + 180.0) % 360.0 - 180.0


Cell = tuple[str, int, str, str]
"""One cell of a text row: (text, width, "<" or ">", rich style)."""

GAP = "   "
MIN_VALUE_W = 8
"""The narrowest value column: a value that grows by a digit does not move the layout."""


def _line(out: Text, cells: list[Cell], sep: str = " ") -> None:
    """Append one row of fixed-width cells, ``sep`` between them, and a newline to ``out``.
    The dashboard is drawn as preformatted text: rich tables re-measure every cell and cost
    ~10x more per frame. Every width is computed from the cells' own texts, so nothing is
    ever cut."""
    for k, (text, width, align, style) in enumerate(cells):
        if k:
            out.append(sep)
        out.append(text.ljust(width) if align == "<" else text.rjust(width), style=style)
    out.append("\n")


Pairs = tuple[str, list[tuple[str, str, str]]]
"""A titled column of (label, value, style) rows."""


def _pairs_width(column: Pairs) -> tuple[int, int]:
    """The label and value widths of one column of pairs: its longest of each."""
    title, rows = column
    label_w = max([len(label) for label, _, _ in rows] or [0])
    value_w = max([MIN_VALUE_W, *(len(value) for _, value, _ in rows)])
    return max(label_w, len(title) - value_w - 1), value_w


def _pairs_block(out: Text, columns: list[Pairs], width: int) -> None:
    """Columns of label/value pairs under a bold title each, side by side as many as fit in
    ``width`` characters, the rest below."""
    sizes = [_pairs_width(c) for c in columns]
    groups: list[list[int]] = [[]]
    used = 0
    for k, (label_w, value_w) in enumerate(sizes):
        need = label_w + 1 + value_w + (len(GAP) if groups[-1] else 0)
        if groups[-1] and used + need > width:
            groups.append([])
            need -= len(GAP)
            used = 0
        groups[-1].append(k)
        used += need
    for n, group in enumerate(groups):
        if n:
            out.append("\n")
        gap: Cell = ("", len(GAP) - 1, "<", "")
        cells: list[Cell] = []
        for k in group:
            cells += [gap] if cells else []
            cells += [(columns[k][0], sizes[k][0] + 1 + sizes[k][1], "<", "bold")]
        _line(out, cells)
        for row in range(max(len(columns[k][1]) for k in group)):
            cells = []
            for k in group:
                label, value, style = (columns[k][1][row] if row < len(columns[k][1])
                                       else ("", "", ""))
                cells += [gap] if cells else []
                cells += [(label, sizes[k][0], "<", "dim"), (value, sizes[k][1], ">", style)]
            _line(out, cells)


def _state_block(out: Text, s: Mapping[str, Any], width: int) -> None:
    """Vehicle, following errors and timing side by side (as many as fit)."""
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
             f"{_fmt(n(s, 'r'), '.2f', RAD_TO_DEG)} / {_fmt(n(s, 'r_d'), '.2f', RAD_TO_DEG)}", ""),
        ]),
        ("following errors", [
            ("along-track x_e [m]", _fmt(n(s, "x_e"), ".3f"), ""),
            ("cross-track y_e [m]", _fmt(n(s, "y_e"), ".3f"), ""),
            ("heading psi_e [deg]", _fmt(n(s, "psi_e"), ".2f", RAD_TO_DEG), ""),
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
    ], width)


Column = tuple[str, str, list[tuple[str, str]]]
"""One column of a table: header, alignment ("<" or ">"), and its (text, style) per row."""


def _table(out: Text, key: Column, columns: list[Column], width: int) -> None:
    """A table whose first column (``key``, the row's name) is repeated in front of each group
    of the other ``columns`` that fits in ``width``: a narrow terminal gets the same cells in
    two or more tables one above the other, never a cut one."""

    def size(column: Column) -> int:
        header, _, cells = column
        return max([len(header), *(len(text) for text, _ in cells)])

    def groups_for(sep: int) -> list[list[Column]]:
        groups: list[list[Column]] = [[]]
        used = size(key)
        for column in columns:
            need = sep + size(column)
            if groups[-1] and used + need > width:
                groups.append([])
                used = size(key)
            groups[-1].append(column)
            used += need
        return groups

    sep = 2   # two spaces between columns when the whole row fits so, else one
    groups = groups_for(sep)
    if len(groups) > 1:
        sep, groups = 1, groups_for(1)
    for n, group in enumerate(groups):
        if n:
            out.append("\n")
        drawn = [key, *group]
        _line(out, [(c[0], size(c), c[1], "bold") for c in drawn], " " * sep)
        for row in range(len(key[2])):
            _line(out, [(c[2][row][0], size(c), c[1], c[2][row][1]) for c in drawn], " " * sep)


_FORMATS = {"rpm": ".0f", "deg": ".2f"}
"""The format of an actuator's value in the unit it is shown in (:func:`shown`); else .3g."""

_AXES = (("surge tau_u", "tau_u", "tau_u_cmd", "N"), ("yaw tau_r", "tau_r", "tau_r_cmd", "N m"),
         ("sway tau_v", "tau_v", "", "N"))


def _actuators_block(out: Text, s: Mapping[str, Any], width: int) -> None:
    """One row per actuator found in the snapshot (setpoint, actual) beside one per axis of
    the generalised forces (produced, demanded; sway only when the snapshot has it)."""
    n = _number
    found = actuators_in(s)
    formats = [(unit, _FORMATS.get(unit, ".3g"), factor)
               for factor, unit in (shown(a.unit) for a in found)]
    axes = [axis for axis in _AXES if axis[1] != "tau_v" or axis[1] in s]
    rows = max(len(found), len(axes))
    blank = ("", "")

    def per_actuator(cell: Any) -> list[tuple[str, str]]:
        cells = [cell(a, *fmt) for a, fmt in zip(found, formats, strict=True)]
        return cells + [blank] * (rows - len(cells))

    def per_axis(cell: Any) -> list[tuple[str, str]]:
        cells = [cell(*axis) for axis in axes]
        return cells + [blank] * (rows - len(cells))

    key: Column = ("actuator", "<", per_actuator(lambda a, unit, f, k: (
        f"{a.actuator} [{unit}]", "dim")))
    _table(out, key, [
        ("setpoint", ">", per_actuator(lambda a, unit, f, k: (_fmt(n(s, a.setpoint), f, k), ""))),
        ("actual", ">", per_actuator(lambda a, unit, f, k: (_fmt(n(s, a.feedback), f, k), ""))),
        ("force", "<", per_axis(lambda label, col, cmd, unit: (label, "dim"))),
        ("produced", ">", per_axis(lambda label, col, cmd, unit: (
            f"{_fmt(n(s, col), '.1f')} {unit}", ""))),
        ("demanded", ">", per_axis(lambda label, col, cmd, unit: (
            f"{_fmt(n(s, cmd), '.1f')} {unit}" if cmd else "", ""))),
    ], width)


def _health(device: Mapping[str, Any]) -> tuple[str, str]:
    """The device's state word and its style: ``ok`` in green, anything else in red."""
    state = str(device.get("state") or ("ok" if device.get("ok", True) else "fault"))
    healthy = bool(device.get("ok", state == "ok"))
    return state, "green" if healthy else "bold red"


_COUNTERS = ("requests", "errors", "retries", "timeouts", "reconnects")


def _devices_block(out: Text, s: Mapping[str, Any], width: int) -> None:
    devices = s.get("devices") or {}
    if not devices:
        _line(out, [("device", 6, "<", "bold"), ("health", 10, "<", "bold")])
        _line(out, [("-", 6, "<", ""), ("no devices", 10, "<", "dim")])
    else:
        health = [_health(device) for device in devices.values()]
        latency = [(f"{_fmt(_number(d, 'latency_p50_us'), '.0f')}/"
                    f"{_fmt(_number(d, 'latency_p99_us'), '.0f')}", "")
                   for d in devices.values()]
        key: Column = ("device", "<", [(str(name), "") for name in devices])
        _table(out, key, [
            ("health", "<", health), ("latency [us]", ">", latency),
            *((counter, ">", [(_fmt(_number(d, counter), ".0f"), "") for d in devices.values()])
              for counter in _COUNTERS)], width)
    window = s.get("stats_window")
    if window:
        note = (f"latency p50/p99 over the {window}; counters over the whole run"
                if window != "whole run" else "latency p50/p99 and counters over the whole run")
        _line(out, [(note, min(len(note), width), "<", "dim")])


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


FRAME_LINES = 4
"""Lines around the body: the panel's two borders, the status line and the progress bar."""


class _Body:
    """The dashboard's text, laid out for the width rich gives it when it draws (so a resized
    terminal gets a new layout at the next frame)."""

    def __init__(self, snapshot: Mapping[str, Any]) -> None:
        self.snapshot = snapshot

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        width = options.max_width
        body = Text(no_wrap=True, overflow="crop")
        _state_block(body, self.snapshot, width)
        body.append("\n")
        _actuators_block(body, self.snapshot, width)
        body.append("\n")
        _devices_block(body, self.snapshot, width)
        lines = list(body.split("\n", allow_blank=True))
        if len(lines) + FRAME_LINES > console.height:   # a short terminal: no blank lines
            body = Text("\n", no_wrap=True, overflow="crop").join(
                line for line in lines if line.plain.strip())
        yield body


def render_dashboard(snapshot: Mapping[str, Any], title: str = "hil bench") -> RenderableType:
    """The whole dashboard for one snapshot (see the module docstring for its keys), laid out
    for the console's width: from 80 columns up every value is shown, the panels side by side
    as far as they fit and one above the other beyond."""
    line, bar = _progress(snapshot)
    return Panel(Group(_Body(snapshot), line, bar), title=Text(title), border_style="blue")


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
        """The view the CLI wants: the live dashboard unless ``--no-live`` or stdout is no
        terminal, and then plain progress lines (:class:`ProgressLines`)."""
        console = console or Console()
        if live_enabled(no_live, console):
            return cls(title, enabled=True, console=console)
        return ProgressLines(title, console=console,
                             why="--no-live" if no_live else "output is not a terminal")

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


PROGRESS_EVERY_S = 2.0
"""Run time between two progress lines without the live view [s]."""

_WARN_COUNTERS = ("errors", "retries", "timeouts", "reconnects")
"""The device counters whose growth is a warning line as it happens."""


class ProgressLines(Dashboard):
    """The view without the dashboard (``--no-live``, or stdout is a file or a pipe): plain
    lines, flushed as they are written, never redrawn. A start line when made and another on
    the first snapshot (the run's length, rate and devices); a progress line every
    ``every_s`` of run time (t, cross-track error, overruns, device errors); a ``warning:``
    line as soon as a snapshot shows new overruns or a device counter of trouble grows
    (errors, retries, timeouts, reconnects), or the run starts to stop; the last state on the
    final (forced) update. Same calls as :class:`Dashboard`, so the runner needs no branch."""

    def __init__(self, title: str = "hil bench", console: Console | None = None,
                 every_s: float = PROGRESS_EVERY_S, why: str = "") -> None:
        super().__init__(title, enabled=True, console=console, min_interval_s=0.0)
        self.every_s = every_s
        self._next_t = -math.inf
        self._seen: dict[str, float] = {}
        self._states: dict[str, str] = {}
        self._status = ""
        self._started = False
        self._write(f"{title}: starting" + (f" (no live view: {why}; a progress line every "
                                             f"{every_s:g} s)" if why else ""))

    def _write(self, line: str) -> None:
        file = self.console.file
        file.write(line + "\n")
        file.flush()

    def start(self) -> None:
        """Nothing to show before the first snapshot (the start line is written already)."""

    def update(self, snapshot: Mapping[str, Any], force: bool = False) -> bool:
        """Write what ``snapshot`` brings: the first one's start line, warnings for what grew
        since the last one, a progress line when one is due (or ``force``); True if it wrote
        a progress line."""
        self._last_snapshot = snapshot
        n = _number
        t = n(snapshot, "t")
        at = f"t {_fmt(t, '.1f')} s"
        if not self._started:
            self._started = True
            devices = ", ".join(map(str, snapshot.get("devices") or {})) or "no devices"
            self._write(f"started: {_fmt(n(snapshot, 'duration_s'), 'g')} s at "
                        f"{_fmt(n(snapshot, 'rate_hz'), 'g')} Hz; devices {devices}")
        for line in self._warnings(snapshot):
            self._write(f"warning: {at}: {line}")
        status = str(snapshot.get("status") or "running")
        changed = status != self._status and self._status != ""
        self._status = status
        if not (force or changed or t is None or t >= self._next_t):
            return False
        if t is not None:
            self._next_t = t + self.every_s
        self._write(self._progress_line(snapshot, status))
        self.redraws += 1
        return True

    def stop(self) -> None:
        """Nothing on screen to leave: every line is written already."""

    def _warnings(self, s: Mapping[str, Any]) -> list[str]:
        lines = []
        overruns = _number(s, "overruns")
        if overruns is not None and overruns > self._seen.get("overruns", 0.0):
            new = overruns - self._seen.get("overruns", 0.0)
            lines.append(f"{new:.0f} new overrun(s), {overruns:.0f} in all")
            self._seen["overruns"] = overruns
        for name, device in (s.get("devices") or {}).items():
            grown = []
            for counter in _WARN_COUNTERS:
                value = _number(device, counter)
                key = f"{name}.{counter}"
                if value is not None and value > self._seen.get(key, 0.0):
                    grown.append(f"{counter} +{value - self._seen.get(key, 0.0):.0f} "
                                 f"({value:.0f} in all)")
                    self._seen[key] = value
            state, _ = _health(device)
            if state != self._states.get(str(name), "ok"):
                grown.append(f"state {state}")
                self._states[str(name)] = state
            if grown:
                lines.append(f"{name}: " + ", ".join(grown))
        return lines

    @staticmethod
    def _progress_line(s: Mapping[str, Any], status: str) -> str:
        n = _number
        errors = {str(name): n(d, "errors") for name, d in (s.get("devices") or {}).items()}
        total = sum(v for v in errors.values() if v is not None)
        per = ", ".join(f"{name} {_fmt(v, '.0f')}" for name, v in errors.items())
        return (f"{status}: t {_fmt(n(s, 't'), '.1f')}/{_fmt(n(s, 'duration_s'), 'g')} s, "
                f"y_e {_fmt(n(s, 'y_e'), '.3f')} m, overruns {_fmt(n(s, 'overruns'), '.0f')}, "
                f"device errors {total:.0f}" + (f" ({per})" if per else ""))
