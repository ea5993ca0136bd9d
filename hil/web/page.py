"""The live scope's Bokeh document, one per browser session: strip charts of any recorded
column (a chooser per chart with the columns' names and units, several signals per chart, a
time span), the vehicle on the reference path, the devices, the loop's timing, the events as
they come, the time remaining, and a Stop button when the page holds the run's token.

Every session streams the feed's new rows into one ``ColumnDataSource`` of every column
(``ColumnDataSource.stream``, its rollover the chosen span: the browser holds and draws no more
than the charts show) ten times a second, at most :data:`SHOWN_RATE_HZ` rows a second of run;
the path's trail (the same span) has a source of its own, sent less often and less densely
(:data:`PATH_EVERY`, :data:`PATH_RATE_HZ`). Models the tests read carry a ``name``: ``ticks``,
``chart0`` ..., ``chooser0`` ..., ``span``, ``path``, ``trail``, ``vehicle``, ``status``,
``devices``, ``events``, ``stop``.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from functools import partial
from typing import Any

from bokeh.document import Document
from bokeh.layouts import column, row
from bokeh.models.annotations import Legend, LegendItem
from bokeh.models.ranges import DataRange1d
from bokeh.models.sources import ColumnDataSource
from bokeh.models.widgets import Button, Div, MultiChoice, Select
from bokeh.palettes import Category10_10
from bokeh.plotting import figure
from jinja2 import Template

from hil.tick import LATENESS, actuators_in, device_latency_column
from hil.web.access import Access
from hil.web.feed import KEEP_S, Feed, RunState, labels

UPDATE_MS = 100
"""How often a session streams the new rows to its browser [ms] (10 updates a second)."""

TEXT_EVERY = 5
"""The status, devices and events are redrawn every this many updates (twice a second)."""

SPANS_S = ("10", "30", "60", "120")
"""The time spans a chart can show [s]."""

SHOWN_RATE_HZ = 100.0
"""The most rows a second the charts are sent: a faster run's charts show every n-th tick
(n = rate / this, rounded up; 5 at 500 Hz, 10 at 1 kHz). A browser on the bench's machine that
drew every tick of a 500 Hz run took the CPU time the emulated devices needed (54 overruns in
2175 ticks, benchmarks/bench_scope.py); the status line keeps the worst lateness of every tick."""

PATH_RATE_HZ = 10.0
"""The most points a second of run the path's trail is sent (a vehicle at 2 m/s moves 0.2 m
between two)."""

PATH_EVERY = 2
"""The path (its trail and the vehicle's marker) is sent every this many updates (5 a second).
Each figure the browser redraws costs about the same whatever its number of points: drawn at
every update, the path was a fifth of the page's work (benchmarks/bench_page.py)."""

EVENTS_SHOWN = 40
"""Events listed on the page (the newest first)."""

PAGE = Template("""{% extends base %}
{% block contents %}
<style>
  .hil-scope { display: grid; grid-template-columns: minmax(0, 1fr) auto; gap: 4px 16px;
               padding: 4px 8px; font-family: sans-serif; font-size: 13px; }
  .hil-head { grid-column: 1 / span 2; }
  .hil-side h4 { margin: 10px 0 2px; font-size: 13px; }
</style>
<div class="hil-scope">
  <div class="hil-head">{{ embed(roots.head) }}</div>
  <div class="hil-strips">{{ embed(roots.strips) }}</div>
  <div class="hil-side">{{ embed(roots.path) }}<h4>devices</h4>{{ embed(roots.devices) }}
    <h4>events (newest first)</h4>{{ embed(roots.events) }}</div>
</div>
{% endblock %}""")
"""The page: the head line and controls, the strip charts, and beside them the path, the
devices and the events, each its own Bokeh root placed by this grid. BokehJS lays a whole
root out again whenever a text in it changes; in one root, every chart was laid out and
repainted each time a text panel changed (twice a second)."""

TOKEN_ARG = "token"
"""The URL's query argument that carries the token."""


def session_token(doc: Document) -> str | None:
    """The token the page's URL carries (None without one)."""
    request = getattr(doc.session_context, "request", None)
    values = request.arguments.get(TOKEN_ARG) if request is not None else None
    if not values:
        return None
    value = values[0]
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)


def default_charts(columns: Sequence[str]) -> list[list[str]]:
    """What the three charts show at first: the cross-track and heading errors, then each of
    the first two actuators' setpoint and feedback."""
    charts = [[c for c in ("y_e", "psi_e") if c in columns]]
    for actuator in actuators_in(columns)[:2]:
        charts.append([actuator.setpoint, actuator.feedback])
    while len(charts) < 3:
        charts.append([c for c in ("u", "u_d") if c in columns])
    return charts


def _fmt(value: float | None, spec: str = ".3g", unit: str = "") -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:{spec}}{(' ' + unit) if unit else ''}"


def status_html(name: str, state: RunState) -> str:
    """The page's head line: the run, its status, its time, what remains, its timing."""
    late = state.lateness_us
    return (f"<b>hil scope: {html.escape(name)}</b> &mdash; {html.escape(state.status)}"
            f" &nbsp; t = {_fmt(state.t, '.1f', 's')}"
            f" &nbsp; remaining {_fmt(state.remaining_s, '.1f', 's')}"
            f" &nbsp; rate {_fmt(state.rate_hz, '.0f', 'Hz')}"
            f" &nbsp; ticks {'-' if state.tick is None else state.tick + 1}"
            f"<br>loop: overruns {'-' if state.overruns is None else state.overruns},"
            f" lateness p50 {_fmt(late.get('p50'), '.0f', 'us')},"
            f" p99 {_fmt(late.get('p99'), '.0f', 'us')}, max {_fmt(late.get('max'), '.0f', 'us')}"
            f" (last second), host pauses {state.host_pauses}")


DEVICE_KEYS = (("state", "state", ""), ("status", "status word", ""),
               ("latency_us", "latency", "us"),
               ("latency_p50_us", "p50", "us"), ("latency_p99_us", "p99", "us"),
               ("requests", "requests", ""), ("errors", "errors", ""),
               ("retries", "retries", ""), ("timeouts", "timeouts", ""),
               ("reconnects", "reconnects", ""))
"""The devices table's columns: snapshot key, heading, unit."""


def devices_html(devices: Mapping[str, Mapping[str, Any]]) -> str:
    """The devices as a table: state, latency (last, p50, p99 over the last second), counters
    (the whole run's; known only inside ``hil run --web``)."""
    head = "".join(f"<th>{h}{f' [{u}]' if u else ''}</th>" for _, h, u in DEVICE_KEYS)
    body = []
    for name, device in devices.items():
        cells = []
        for key, _, _ in DEVICE_KEYS:
            value = device.get(key)
            if key == "state" and value is None:
                value = "ok" if device.get("ok", True) else "fault"
            text = (_fmt(float(value), ".0f") if isinstance(value, int | float)
                    and not isinstance(value, bool) else "-" if value is None else str(value))
            cells.append(f"<td>{html.escape(text)}</td>")
        body.append(f"<tr><td><b>{html.escape(name)}</b></td>{''.join(cells)}</tr>")
    return (f"<table style='border-spacing:8px 2px'><tr><th>device</th>{head}</tr>"
            f"{''.join(body)}</table>")


def event_line(event: Mapping[str, Any]) -> str:
    """One event as a line: ``t = 12.00 s  fault_injected  target=rudder ...``."""
    details = " ".join(f"{k}={v}" for k, v in event.items()
                       if k not in ("kind", "t", "tick", "source", "monotonic_s", "pids", "shm",
                                    "ring", "text"))
    t = event.get("t")
    when = f"t = {float(t):7.2f} s" if isinstance(t, int | float) else "t = -"
    return (f"<div><code>{when}</code> <b>{html.escape(str(event.get('kind')))}</b> "
            f"{html.escape(details[:300])}</div>")


class Scope:
    """One session's page (module docstring)."""

    def __init__(self, doc: Document, feed: Feed, access: Access) -> None:
        self.doc, self.feed = doc, feed
        self.holds_token = access.holds_token(session_token(doc))
        if access.token_required and not self.holds_token:
            doc.add_root(Div(name="refused", text="This scope serves only the address it "
                             "printed, with its token."))
            return
        self.columns = feed.columns
        self.shown: dict[int, list[str]] = {}
        """The columns each chart draws (by the chart's id)."""
        self.base = ["t", LATENESS, *(device_latency_column(d) for d in feed.devices)]
        self.streamed: list[str] = []
        """The columns the browser holds for the charts: those they draw and the timing's
        (a column chosen later is loaded with its history)."""
        self.source = ColumnDataSource({}, name="ticks")
        self.rate = feed.state.rate_hz or 100.0
        self.every = max(1, math.ceil(self.rate / SHOWN_RATE_HZ - 1e-9))
        """The charts show every n-th tick (:data:`SHOWN_RATE_HZ`)."""
        self.rollover = 0
        self.cursor = 0
        self.path_every = max(1, math.ceil(self.rate / PATH_RATE_HZ - 1e-9))
        """The path's trail shows every n-th tick (:data:`PATH_RATE_HZ`)."""
        self.path_cursor = 0
        self.trail_rollover = 10
        """The trail's points the browser holds (the span's, set with it)."""
        self.trail = ColumnDataSource({"x": [], "y": []}, name="trail")
        self.vehicle = ColumnDataSource({"x": [], "y": []}, name="vehicle")
        self.events_cursor = 0
        self.event_lines: list[str] = []
        self.updates = 0
        spans: list[str | tuple[Any, str]] = list(SPANS_S)
        self.span = Select(title="time span [s]", value=SPANS_S[1], options=spans,
                           name="span", width=120)
        self.span.on_change("value", lambda attr, old, new: self._set_span(float(new)))
        self.status = Div(name="status", text=status_html(feed.config.name, feed.state),
                          sizing_mode="stretch_width")
        self.charts: list[Any] = []
        self.x_range = DataRange1d(follow="end", follow_interval=float(SPANS_S[1]),
                                   range_padding=0.0)
        choosers = []
        options: list[str | tuple[str, str]] = list(labels(self.columns, feed.units))
        for k, chosen in enumerate(default_charts(self.columns)):
            fig = figure(name=f"chart{k}", height=210, sizing_mode="stretch_width",
                         x_range=self.x_range,
                         x_axis_label="t [s]", tools="pan,wheel_zoom,box_zoom,reset,save")
            fig.add_layout(Legend(items=[], location="top_left"))
            chooser = MultiChoice(name=f"chooser{k}", options=options, value=chosen,
                                  title=f"chart {k + 1}: columns", sizing_mode="stretch_width")
            chooser.on_change("value", partial(self._chosen, fig))
            self._show(fig, chosen)
            self.charts.append(fig)
            choosers.append(chooser)
        timing = figure(name="timing", height=180, sizing_mode="stretch_width",
                        x_range=self.x_range, x_axis_label="t [s]",
                        y_axis_label="[us]", title="loop lateness and device latency")
        timing.add_layout(Legend(items=[], location="top_left"))
        self.charts.append(timing)
        self._show(timing, [LATENESS, *(device_latency_column(d) for d in feed.devices)])
        path = figure(name="path", height=420, width=420, match_aspect=True,
                      title="path: vehicle (blue) on the reference (dashed)",
                      x_axis_label="y [m]", y_axis_label="x [m]")
        ref_x, ref_y = feed.reference_path()
        path.line(ref_y, ref_x, line_dash="dashed", color="black")
        path.line("y", "x", source=self.trail, color=Category10_10[0], line_width=2)
        path.scatter("y", "x", source=self.vehicle, size=10, color="red")
        self.devices = Div(name="devices", text=devices_html(feed.state.devices))
        self.events = Div(name="events", text="", height=260, width=520,
                          styles={"overflow-y": "auto"})
        controls: list[Any] = [self.span]
        if self.holds_token and feed.stop is not None:
            self.stop = Button(label="Stop the run (actuators safe first)", name="stop",
                               button_type="danger", width=260)
            self.stop.on_click(self._stop)
            controls.append(self.stop)
        strips = column([item for pair in zip(choosers, self.charts, strict=False)
                         for item in pair] + [timing], sizing_mode="stretch_width",
                        name="strips")
        for root in (column(self.status, row(*controls), sizing_mode="stretch_width",
                            name="head"), strips, path, self.devices, self.events):
            doc.add_root(root)
        doc.template = PAGE
        doc.title = f"hil scope: {feed.config.name}"
        self._text()
        doc.add_periodic_callback(self.update, UPDATE_MS)

    def _show(self, fig: Any, chosen: Sequence[str]) -> None:
        """Draw ``chosen`` columns in ``fig``, one line each, labelled with their units.

        Each legend entry shows a swatch, a line of the same style on a source of its own
        that never changes (one NaN point: nothing drawn, no range widened, but BokehJS
        draws no swatch for a glyph without data). BokehJS rebuilds a legend's entries
        (their DOM and a canvas each) whenever anything its items reach changes, and an
        item of the streamed line reaches the streamed source: 10 rebuilds a second of
        every chart's legend, a quarter of the page's work (benchmarks/bench_page.py)."""
        units = self.feed.units
        items, renderers = [], []
        chosen = [c for c in chosen if c in self.columns]
        self.shown[id(fig)] = chosen
        wanted = list(dict.fromkeys([*self.base, *(c for cs in self.shown.values() for c in cs)]))
        if set(wanted) - set(self.streamed):
            self.streamed = wanted
            self._load(float(self.span.value))
        swatches = []
        for k, name in enumerate(chosen):
            label = f"{name} [{units[name]}]" if units.get(name) else name
            style = {"line_width": 1.5, "color": Category10_10[k % len(Category10_10)]}
            renderers.append(fig.line("t", name, source=self.source, name=f"line:{name}",
                                      **style))
            swatch = fig.line([math.nan], [math.nan], name=f"swatch:{name}", **style)
            swatches.append(swatch)
            items.append(LegendItem(label=label, renderers=[swatch]))
        fig.renderers = renderers + swatches
        fig.legend[0].items = items
        fig.yaxis.axis_label = ", ".join(sorted({f"[{units[c]}]" for c in chosen
                                                 if units.get(c)}))

    def _chosen(self, fig: Any, attr: str, old: list[str], new: list[str]) -> None:
        self._show(fig, new)

    def _load(self, span_s: float) -> None:
        """Keep ``span_s`` of rows in the browser (the rollover), starting with the feed's
        last ``span_s``: the browser draws no more than the chart shows."""
        shown_hz = self.rate / self.every
        self.rollover = max(10, min(int(KEEP_S * shown_hz), int(span_s * shown_hz)))
        rows, self.cursor = self.feed.rows_since(
            self.feed.count - self.rollover * self.every, self.every)
        self.source.data = self._columns(rows)
        self.trail_rollover = max(10, int(span_s * self.rate / self.path_every))
        self.path_cursor = max(0, self.feed.count - self.trail_rollover * self.path_every)
        self.trail.data = {"x": [], "y": []}
        self._path()

    def _columns(self, rows: Any) -> dict[str, Any]:
        index = self.columns.index
        return {c: rows[:, index(c)] for c in self.streamed}

    def _set_span(self, span_s: float) -> None:
        self.x_range.follow_interval = span_s
        self._load(span_s)

    def _stop(self) -> None:
        if self.holds_token and self.feed.stop is not None:
            self.feed.stop()
            self.stop.disabled = True
            self.stop.label = "stopping: actuators safe first"

    def update(self) -> None:
        """Send the browser the rows since the last update (every :data:`UPDATE_MS`), the
        path every :data:`PATH_EVERY` updates and the text panels every :data:`TEXT_EVERY`."""
        self.feed.refresh()
        rows, self.cursor = self.feed.rows_since(self.cursor, self.every)
        if rows.shape[0]:
            self.source.stream(self._columns(rows), rollover=self.rollover)
        self.updates += 1
        if self.updates % PATH_EVERY == 0:
            self._path()
        if self.updates % TEXT_EVERY == 0:
            self._text()

    def _path(self) -> None:
        """Send the trail's new points and move the vehicle's marker to the newest row."""
        if self.path_cursor >= self.feed.count:
            return
        i_x, i_y = self.columns.index("x"), self.columns.index("y")
        rows, self.path_cursor = self.feed.rows_since(self.path_cursor, self.path_every)
        if rows.shape[0]:
            self.trail.stream({"x": rows[:, i_x], "y": rows[:, i_y]},
                              rollover=self.trail_rollover)
        latest, _ = self.feed.rows_since(self.feed.count - 1)
        self.vehicle.data = {"x": [latest[-1, i_x]], "y": [latest[-1, i_y]]}

    def _text(self) -> None:
        feed = self.feed
        self.status.text = status_html(feed.config.name, feed.state)
        self.devices.text = devices_html(feed.state.devices)
        new, self.events_cursor = feed.events_since(self.events_cursor)
        if new:
            self.event_lines[:0] = [event_line(e) for e in reversed(new[-EVENTS_SHOWN:])]
            del self.event_lines[EVENTS_SHOWN:]
            self.events.text = "".join(self.event_lines)
        if feed.finished and self.holds_token and feed.stop is not None:
            self.stop.disabled = True
