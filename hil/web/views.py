"""Runs, comparisons and campaigns as interactive Bokeh layouts, for ``hil view DIR`` (served)
and ``hil report DIR --html`` (one self-contained file).

- a run directory: the path, the following errors, the inputs (applied and demanded), each
  actuator's setpoint and feedback, and the metrics;
- a comparison directory (``comparison.json``): the runs overlaid, one colour each, and
  Table 1 (ours beside the paper's);
- a campaign directory (``summary.parquet``): the summary as a sortable table (a click on a
  heading sorts), a scatter of any two of its numeric columns, each point's run directory a
  link away.

Curves are reduced to :data:`hil.data.report.MAX_POINTS` points each (min/max envelope, spikes
kept). Models the tests read carry a ``name``: ``path``, ``errors``, ``inputs``,
``actuator:NAME``, ``metrics``, ``table1``, ``summary``, ``scatter``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from bokeh.embed import file_html
from bokeh.layouts import column, row
from bokeh.models.annotations import Legend
from bokeh.models.layouts import LayoutDOM
from bokeh.models.sources import ColumnDataSource
from bokeh.models.widgets import (
    DataTable,
    Div,
    HTMLTemplateFormatter,
    Select,
    TableColumn,
)
from bokeh.palettes import Category10_10
from bokeh.plotting import figure
from bokeh.resources import INLINE

from hil.campaign.point_run import POINTS_DIR
from hil.campaign.summary import SUMMARY_PARQUET, read_summary
from hil.data.report import RunData, envelope, load_run
from hil.data.rundir import read_json, ticks_path
from hil.errors import ConfigError
from hil.sim.compare import COMPARISON_FILE, LABELS, TABLE1_METRICS, TABLE1_UNITS
from hil.tick import actuators_in
from hil.web.page import session_token

CURVES = (("errors", "following errors", (("y_e", "m"), ("psi_e", "rad"), ("x_e", "m"))),
          ("inputs", "inputs: applied (solid) and demanded", (("tau_u", "N"), ("tau_r", "N m"))))
"""The time charts every run gets: name, title, (column, unit) drawn."""


def kind_of(directory: str | Path) -> str:
    """``comparison``, ``campaign`` or ``run``; a ConfigError for anything else."""
    directory = Path(directory)
    if (directory / COMPARISON_FILE).is_file():
        return "comparison"
    if (directory / SUMMARY_PARQUET).is_file():
        return "campaign"
    if ticks_path(directory).is_file():
        return "run"
    raise ConfigError("DIR", f"a run directory (ticks.parquet), a comparison directory "
                      f"({COMPARISON_FILE}) or a campaign directory ({SUMMARY_PARQUET})",
                      str(directory))


def layout_of(directory: str | Path, served: bool = True) -> LayoutDOM:
    """The interactive view of ``directory`` (:func:`kind_of` says which); ``served``: by a
    Bokeh server (``hil view``), whose Python callbacks choose the scatter's columns (a
    standalone file keeps the first pair)."""
    kind = kind_of(directory)
    if kind == "comparison":
        return comparison_layout(directory)
    if kind == "campaign":
        return campaign_layout(directory, served)
    return runs_layout([load_run(directory)], Path(directory).name)


def _reduced(run: RunData, name: str) -> tuple[np.ndarray, np.ndarray]:
    t, y = np.asarray(run.columns["t"], float), np.asarray(run.columns[name], float)
    return envelope(t, y)


def _time_chart(name: str, title: str, runs: Sequence[RunData],
                curves: Sequence[tuple[str, str]], x_range: Any) -> Any:
    fig = figure(name=name, title=title, height=260, sizing_mode="stretch_width",
                 x_axis_label="t [s]", x_range=x_range,
                 tools="pan,wheel_zoom,box_zoom,reset,save,hover")
    legend = Legend(items=[], location="top_right")
    fig.add_layout(legend)
    k = 0
    for run in runs:
        for column_name, unit in curves:
            for suffix, dash in (("", "solid"), ("_cmd", "dashed")):
                col = column_name + suffix
                if col not in run.columns or (suffix and name != "inputs"):
                    continue
                t, y = _reduced(run, col)
                source = ColumnDataSource({"t": t, "y": y}, name=f"{name}:{run.label}:{col}")
                fig.line("t", "y", source=source, line_dash=dash,
                         color=Category10_10[k % 10],
                         legend_label=f"{run.label}: {col} [{unit}]" if len(runs) > 1
                         else f"{col} [{unit}]")
            k += 1
    return fig


def runs_layout(runs: Sequence[RunData], title: str) -> LayoutDOM:
    """One run, or several overlaid (a comparison): path, errors, inputs, actuators."""
    path = figure(name="path", title="desired (dashed) and actual path", height=480,
                  width=480, match_aspect=True, x_axis_label="y [m]", y_axis_label="x [m]",
                  tools="pan,wheel_zoom,box_zoom,reset,save")
    reference = next((r for r in runs if "x_F" in r.columns and "y_F" in r.columns), None)
    if reference is not None:
        path.line(_reduced(reference, "y_F")[1], _reduced(reference, "x_F")[1],
                  line_dash="dashed", color="black", legend_label="desired")
    for k, run in enumerate(runs):
        source = ColumnDataSource({"x": _reduced(run, "x")[1], "y": _reduced(run, "y")[1]},
                                  name=f"path:{run.label}")
        path.line("y", "x", source=source, color=Category10_10[k % 10], legend_label=run.label)
    t0 = figure().x_range
    charts = [_time_chart(name, chart_title, runs, curves, t0)
              for name, chart_title, curves in CURVES]
    for actuator in actuators_in(runs[0].columns):   # one chart each: their units differ
        charts.append(_time_chart(f"actuator:{actuator.actuator}",
                                  f"{actuator.label}: setpoint and feedback", runs,
                                  [(actuator.setpoint, actuator.unit),
                                   (actuator.feedback, actuator.unit)], t0))
    head = Div(text=f"<h2>{title}</h2>")
    return column(head, row(column(*charts, sizing_mode="stretch_width"),
                            column(path, metrics_table(runs)), sizing_mode="stretch_width"),
                  sizing_mode="stretch_width")


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    if isinstance(value, list | tuple):
        return ", ".join(_text(v) for v in value)
    return "-" if value is None else str(value)


def metrics_table(runs: Sequence[RunData]) -> DataTable:
    """Each run's scalar metrics, one column per run."""
    keys = [k for k, v in runs[0].metrics.items()
            if isinstance(v, int | float | str | list) and not isinstance(v, bool)]
    data: dict[str, list[str]] = {"metric": keys}
    for run in runs:
        data[run.label] = [_text(run.metrics.get(k)) for k in keys]
    columns = [TableColumn(field=c, title=c) for c in data]
    return DataTable(source=ColumnDataSource(data), columns=columns, name="metrics",
                     width=480, height=400, index_position=None)


def comparison_layout(directory: str | Path) -> LayoutDOM:
    """The runs of a comparison overlaid, with Table 1."""
    directory = Path(directory)
    comparison = read_json(directory / COMPARISON_FILE)
    runs = [load_run(directory / run["run_dir"], LABELS.get(name, name))
            for name, run in comparison["controllers"].items()]
    scale = comparison.get("table1_scale") or {}
    paper = comparison.get("paper") or {}
    data: dict[str, list[Any]] = {"controller": []}
    for key in TABLE1_METRICS:
        data[key] = []
        data[f"{key}_paper"] = []
    for name, run in comparison["controllers"].items():
        data["controller"].append(LABELS.get(name, name))
        for key in TABLE1_METRICS:
            factor = float(scale.get(key, 1.0))
            value = run["metrics"].get(key)
            data[key].append(None if value is None else float(value) / factor)
            given = (paper.get(name) or {}).get(key)
            data[f"{key}_paper"].append(None if given is None else float(given) / factor)
    columns = [TableColumn(field="controller", title="controller")]
    for key in TABLE1_METRICS:
        unit = f"{TABLE1_UNITS[key]} x {float(scale.get(key, 1.0)):g}"
        columns += [TableColumn(field=key, title=f"{key} [{unit}]"),
                    TableColumn(field=f"{key}_paper", title=f"{key} paper")]
    table = DataTable(source=ColumnDataSource(data, name="table1:source"), columns=columns,
                      name="table1", height=40 + 28 * len(runs), sizing_mode="stretch_width",
                      index_position=None)
    return column(Div(text="<h3>Table 1 (ours beside the paper's)</h3>"), table,
                  runs_layout(runs, f"comparison: {directory.name}"),
                  sizing_mode="stretch_width")


def _numeric(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    names = list(rows[0]) if rows else []
    return [n for n in names if n != "point" and all(
        isinstance(r.get(n), int | float) and not isinstance(r.get(n), bool)
        for r in rows if r.get(n) is not None) and any(r.get(n) is not None for r in rows)]


def campaign_layout(directory: str | Path, served: bool = True) -> LayoutDOM:
    """A campaign's summary as a sortable table, a scatter of two columns chosen, and each
    point's run a link away."""
    directory = Path(directory)
    rows = sorted(read_summary(directory), key=lambda r: int(r["point"]))
    names = list(rows[0]) if rows else ["point"]
    data: dict[str, list[Any]] = {n: [r.get(n) for r in rows] for n in names}
    data["run"] = [str((directory / POINTS_DIR / str(r.get("name"))).resolve().as_uri())
                   for r in rows]
    source = ColumnDataSource(data, name="summary:source")
    link = HTMLTemplateFormatter(template='<a href="<%= run %>" target="_blank">run</a>')
    columns = [TableColumn(field="run", title="run", formatter=link, width=50)]
    columns += [TableColumn(field=n, title=n) for n in names]
    table = DataTable(source=source, columns=columns, name="summary", sortable=True,
                      height=min(600, 40 + 26 * len(rows)), sizing_mode="stretch_width")
    numeric = _numeric(rows)
    x_name = next((n for n in numeric if "." in n), numeric[0] if numeric else "point")
    y_name = next((n for n in ("mse_p", "rms_y_e") if n in numeric),
                  numeric[-1] if numeric else "point")
    data["_x"], data["_y"] = list(data.get(x_name, [])), list(data.get(y_name, []))
    source.data = data
    scatter = figure(name="scatter", height=420, width=520, x_axis_label=x_name,
                     y_axis_label=y_name, tools="pan,wheel_zoom,box_zoom,reset,save,tap,hover",
                     title="a point per run (x, y chosen below)")
    scatter.scatter("_x", "_y", source=source, size=9)
    options: list[str | tuple[Any, str]] = list(numeric)
    choose_x = Select(title="x", value=x_name, options=options, name="scatter_x")
    choose_y = Select(title="y", value=y_name, options=options, name="scatter_y")

    def axis(which: str, chosen: str) -> None:
        source.data = {**source.data, f"_{which}": list(source.data[chosen])}
        (scatter.xaxis if which == "x" else scatter.yaxis).axis_label = chosen

    head = Div(text=f"<h2>campaign: {directory.name}</h2>"
               f"<p>{len(rows)} points; a heading sorts the table</p>")
    if not served:
        return column(head, table, scatter, sizing_mode="stretch_width")
    choose_x.on_change("value", lambda attr, old, new: axis("x", new))
    choose_y.on_change("value", lambda attr, old, new: axis("y", new))
    return column(head, table, row(scatter, column(choose_x, choose_y)),
                  sizing_mode="stretch_width")


def write_html(directory: str | Path, target: str | Path) -> Path:
    """One self-contained HTML file of :func:`layout_of` ``directory`` (BokehJS inline: it
    renders with no network)."""
    target = Path(target)
    layout = layout_of(directory, served=False)
    target.write_text(file_html(layout, INLINE, title=f"hil: {Path(directory).name}"),
                      encoding="utf-8")
    return target


def view_document(doc: Any, directory: Path, access: Any) -> None:
    """``hil view``'s session: :func:`layout_of` ``directory``, or a refusal on another
    interface without the token."""
    if access.token_required and not access.holds_token(session_token(doc)):
        doc.add_root(Div(name="refused", text="This view serves only the address it printed, "
                         "with its token."))
        return
    doc.add_root(layout_of(directory))
    doc.title = f"hil view: {directory.name}"
