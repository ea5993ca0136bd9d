"""Figures of a run (or several overlaid), drawn from the files of their run directories.

The figures follow the paper's Figures 2-6, plus the command filters of Figure 6's second half:

- ``fig2_path.png``: desired and actual path in the x-y plane,
- ``fig3_errors.png``: path-following errors x_e, y_e, psi_e,
- ``fig4_velocities.png``: surge u (with u_d), sway v, yaw rate r,
- ``fig5_inputs.png``: tau_u and tau_r, demanded and applied, with the saturation limits,
- ``fig6_estimates.png``: the ESOs' estimates against the true lumped disturbances,
- ``fig7_filters.png``: the command filters' outputs against their inputs,
- ``fig8_diagnostics.png``: every other diagnostic the controller declares (a plug-in's own),
  one panel each, labelled with the unit and titled with the doc it declared
  (:class:`controller.contract.Diagnostic`, as ``ticks.parquet`` records them).

A diagnostic is drawn in a panel of Figures 6 and 7 only when its recorded unit is the
panel's; one in another unit is drawn in Figure 8 under its own.

A curve whose columns are not in a run's ``ticks.csv`` is left out, and a figure with nothing
to show is not written, so the figures work for the bench's tables too. Long runs are reduced to
a min/max envelope per pixel column, which keeps short spikes (the demanded inputs at start-up)
visible.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402 - the backend must be chosen first
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

from hil.data.parquet_ticks import column_meanings  # noqa: E402
from hil.data.rundir import read_config, read_metrics, read_ticks, ticks_path  # noqa: E402
from hil.tick import actuators_in, reserved_columns  # noqa: E402

MAX_POINTS = 3000
"""Points per curve after envelope reduction (about two per pixel column of a figure)."""

LIMIT_KEYS = ("tau_u_min", "tau_u_max", "tau_r_min", "tau_r_max")


@dataclass
class RunData:
    """What the figures need from one run directory."""

    label: str
    columns: dict[str, np.ndarray]
    metrics: dict[str, Any]
    config: dict[str, Any]
    units: dict[str, str] = field(default_factory=dict)
    """Each column's unit, where known (``ticks.parquet`` records them; a CSV does not)."""
    docs: dict[str, str] = field(default_factory=dict)
    """Each column's meaning, where known (a diagnostic's is the one its controller
    declared)."""

    def has(self, *names: str) -> bool:
        return all(n in self.columns for n in names)

    def diagnostics(self) -> list[str]:
        """The columns that are its controller's declared diagnostics, in recorded order
        (neither a column hil records itself, an actuator's nor a device's latency)."""
        own = reserved_columns()
        actuators = {c for pair in actuators_in(self.columns)
                     for c in (pair.setpoint, pair.feedback)}
        return [c for c in self.columns if c not in own and c not in actuators
                and not c.endswith("_latency_us")]


@dataclass(frozen=True)
class Curve:
    """One curve of a panel: a column, or ``column`` against ``reference`` (dashed)."""

    column: str
    label: str
    reference: str | None = None
    reference_label: str = ""
    optional: bool = False
    """A run whose controller lacks this signal records zeros: leave its line out."""


@dataclass(frozen=True)
class Panel:
    """One subplot: its curves against time and the y-axis label with its unit."""

    ylabel: str
    curves: tuple[Curve, ...]
    limits: tuple[str, str] | None = None
    title: str = ""
    """Said above the panel (a diagnostic's doc)."""

    @property
    def unit(self) -> str | None:
        """The unit in the y label's brackets (``d_u [m/s^2]``), None without one."""
        head, mark, rest = self.ylabel.partition(" [")
        return rest[:-1] if mark and rest.endswith("]") else None


@dataclass(frozen=True)
class Figure:
    """A figure of stacked panels against time; ``zoom`` adds a right-hand column over
    ``"start"`` (the first :data:`START_ZOOM_S` seconds) or ``"window"`` (the MSE window)."""

    title: str
    panels: tuple[Panel, ...]
    zoom: str | None = None


START_ZOOM_S = 3.0
"""Length of the start-up zoom [s]: where the demanded inputs spike and saturate."""

FIGURES: dict[str, Figure] = {
    "fig3_errors.png": Figure("Path-following errors (right: the MSE window)", (
        Panel("x_e [m]", (Curve("x_e", "x_e"),)),
        Panel("y_e [m]", (Curve("y_e", "y_e"),)),
        Panel("psi_e [rad]", (Curve("psi_e", "psi_e"),)),
    ), zoom="window"),
    "fig4_velocities.png": Figure("Velocities (dashed: desired; right: the MSE window)", (
        Panel("u [m/s]", (Curve("u", "u", "u_d", "u_d"),)),
        Panel("v [m/s]", (Curve("v", "v"),)),
        Panel("r [rad/s]", (Curve("r", "r", "r_d", "r_d"),)),
    ), zoom="window"),
    "fig5_inputs.png": Figure("Control inputs (solid: applied, dashed: demanded; right: start)", (
        Panel("tau_u [N]", (Curve("tau_u", "applied", "tau_u_cmd", "demanded"),),
              ("tau_u_min", "tau_u_max")),
        Panel("tau_r [N m]", (Curve("tau_r", "applied", "tau_r_cmd", "demanded"),),
              ("tau_r_min", "tau_r_max")),
    ), zoom="start"),
    "fig6_estimates.png": Figure("Lumped disturbances (solid: ESO estimate, dashed: true)", (
        Panel("d_u [m/s^2]", (Curve("d_u_hat", "estimate", "d_u", "true", optional=True),)),
        Panel("d_v [m/s^2]", (Curve("d_v_hat", "estimate", "d_v", "true", optional=True),)),
        Panel("d_r [rad/s^2]", (Curve("d_r_hat", "estimate", "d_r", "true", optional=True),)),
    )),
    "fig7_filters.png": Figure("Command filters (solid: output, dashed: command; right: start)", (
        Panel("beta [rad]", (Curve("beta_c", "beta_c", "beta", "beta"),)),
        Panel("r_d [rad/s]", (Curve("r_c", "r_c", "r_d", "r_d"),)),
        Panel("r_d' [rad/s^2]", (Curve("r_c_dot", "r_c'", "r_d_dot", "r_d'"),)),
    ), zoom="start"),
}


DIAGNOSTICS_FIGURE = "fig8_diagnostics.png"

PLOTTED = frozenset(name for figure in FIGURES.values() for panel in figure.panels
                    for curve in panel.curves for name in (curve.column, curve.reference)
                    if name)
"""The columns Figures 3-7 draw."""


def diagnostics_figure(runs: Sequence[RunData]) -> Figure | None:
    """Figure 8: one panel per declared diagnostic of ``runs`` that Figures 6 and 7 do not
    draw in its unit, labelled ``name [unit]`` and titled with its doc (the first run's that
    has one); None when there is none."""
    panels: dict[tuple[str, str], Panel] = {}
    for run in runs:
        for name in run.diagnostics():
            unit = run.units.get(name, "")
            if name in PLOTTED and (not unit or _panel_unit(name) == unit):
                continue   # drawn in its place in Figures 6-7 (a CSV run records no unit)
            key = (name, unit)
            doc = run.docs.get(name, "")
            if key not in panels or (doc and not panels[key].title):
                panels[key] = Panel(f"{name} [{unit}]" if unit else name,
                                    (Curve(name, name),), title=doc)
    if not panels:
        return None
    return Figure("Declared diagnostics (each panel titled with its doc)",
                  tuple(panels.values()))


def _panel_unit(column: str) -> str | None:
    """The unit of the panel of Figures 3-7 that draws ``column``."""
    return next((panel.unit for figure in FIGURES.values() for panel in figure.panels
                 for curve in panel.curves if column in (curve.column, curve.reference)), None)


def load_run(run_dir: str | Path, label: str | None = None) -> RunData:
    """Read the ticks, metrics and resolved config of ``run_dir`` (:mod:`hil.data.rundir`),
    and from a ``ticks.parquet`` each column's unit and doc."""
    run_dir = Path(run_dir)
    metrics = read_metrics(run_dir)
    config = read_config(run_dir)
    name = label or str(metrics.get("controller") or run_dir.name)
    path = ticks_path(run_dir)
    units: dict[str, str] = {}
    docs: dict[str, str] = {}
    if path.suffix == ".parquet":
        units, docs = column_meanings(path)
    return RunData(name, read_ticks(path), metrics, config, units, docs)


def find_limits(config: Mapping[str, Any]) -> dict[str, float]:
    """The input limits (``tau_u_min`` ... ``tau_r_max``) wherever the config keeps them."""
    found: dict[str, float] = {}

    def walk(node: Any) -> None:
        if isinstance(node, Mapping):
            for key, value in node.items():
                if key in LIMIT_KEYS and isinstance(value, int | float):
                    found.setdefault(key, float(value))
                else:
                    walk(value)

    walk(config)
    return found


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS
             ) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` reduced to at most ``max_points`` points: the min and the max of each
    bucket of samples, in time order, so that spikes survive."""
    n = len(t)
    buckets = max_points // 2
    if n <= max_points or buckets < 1:
        return t, y
    size = n // buckets
    m = size * buckets
    tb = t[:m].reshape(buckets, size)
    yb = y[:m].reshape(buckets, size)
    rows = np.arange(buckets)
    lo, hi = yb.argmin(axis=1), yb.argmax(axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    t_out = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    y_out = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return np.concatenate([t_out, t[m:]]), np.concatenate([y_out, y[m:]])


def draw_figures(runs: Sequence[RunData], out_dir: str | Path) -> list[Path]:
    """Draw every figure for ``runs`` (overlaid, one colour each) into ``out_dir``; returns
    the files written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    colours = {run.label: f"C{i}" for i, run in enumerate(runs)}
    written = []
    path_file = _draw_path(runs, colours, out_dir / "fig2_path.png")
    if path_file:
        written.append(path_file)
    figures = dict(FIGURES)
    diagnostics = diagnostics_figure(runs)
    if diagnostics is not None:
        figures[DIAGNOSTICS_FIGURE] = diagnostics
    for name, figure in figures.items():
        target = _draw_panels(runs, colours, figure, out_dir / name)
        if target:
            written.append(target)
    return written


def redraw(run_dir: str | Path) -> list[Path]:
    """(Re)draw the figures of one run directory from its files, into the same directory."""
    return draw_figures([load_run(run_dir)], run_dir)


def _draw_path(runs: Sequence[RunData], colours: Mapping[str, str], target: Path
               ) -> Path | None:
    drawable = [run for run in runs if run.has("x", "y")]
    if not drawable:
        return None
    fig, ax = plt.subplots(figsize=(7, 6))
    try:
        reference = next((run for run in drawable if run.has("x_F", "y_F")), None)
        if reference is not None:
            ax.plot(reference.columns["y_F"], reference.columns["x_F"], "k--", lw=1.2,
                    label="desired")
        for run in drawable:
            ax.plot(run.columns["y"], run.columns["x"], color=colours[run.label], lw=1.0,
                    label=run.label)
            ax.plot(run.columns["y"][:1], run.columns["x"][:1], "o", color=colours[run.label])
        ax.set_xlabel("y [m]")
        ax.set_ylabel("x [m]")
        ax.set_title("Desired and actual path")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        fig.subplots_adjust(left=0.11, right=0.97, top=0.93, bottom=0.09)
        fig.savefig(target, dpi=110)
    finally:
        plt.close(fig)
    return target


def _zoom_span(figure: Figure, runs: Sequence[RunData]) -> tuple[float, float] | None:
    """The time span [s] of the figure's right-hand column, or None for no zoom."""
    if figure.zoom == "start":
        return (0.0, START_ZOOM_S)
    if figure.zoom == "window":
        window = next((run.metrics.get("mse_window_s") for run in runs
                       if run.metrics.get("mse_window_s")), None)
        if window and float(window[1]) > float(window[0]):
            return (float(window[0]), float(window[1]))
    return None


def _draw_panels(runs: Sequence[RunData], colours: Mapping[str, str], figure: Figure,
                 target: Path) -> Path | None:
    several = len(runs) > 1
    shown = [p for p in figure.panels
             if any(any(_lines(run, c, several, p.unit)) for run in runs for c in p.curves)]
    if not shown:
        return None
    span = _zoom_span(figure, runs)
    ncols = 1 if span is None else 2
    width, height = 8.0 + 4.0 * (ncols - 1), 2.4 * len(shown) + 0.9
    fig, axes = plt.subplots(len(shown), ncols, figsize=(width, height), sharex="col",
                             squeeze=False, gridspec_kw={"width_ratios": [2, 1][:ncols]})
    # fixed margins [in]: tight_layout would cost more than drawing the figure itself
    fig.subplots_adjust(left=0.85 / width, right=1 - 0.2 / width, top=1 - 0.5 / height,
                        bottom=0.5 / height, hspace=0.12, wspace=0.14)
    try:
        for row, panel in enumerate(shown):
            _draw_panel(axes[row, 0], panel, runs, colours, None, legend=True)
            if span is not None:
                _draw_panel(axes[row, 1], panel, runs, colours, span, legend=False)
        for col in range(ncols):
            axes[-1, col].set_xlabel("t [s]")
        fig.suptitle(figure.title)
        fig.savefig(target, dpi=110)
    finally:
        plt.close(fig)
    return target


def _draw_panel(ax: Axes, panel: Panel, runs: Sequence[RunData], colours: Mapping[str, str],
                span: tuple[float, float] | None, legend: bool) -> None:
    """One subplot: every run's curves over the whole run, or only over ``span`` [s]."""
    several = len(runs) > 1
    drawing = [run for run in runs
               if any(any(_lines(run, c, several, panel.unit)) for c in panel.curves)]
    for run in drawing:
        t = run.columns["t"]
        keep = slice(None) if span is None else slice(*np.searchsorted(t, span))
        for curve in panel.curves:
            for column, style, label in _lines(run, curve, several, panel.unit):
                # alone in its panel, a run's reference is black so the two lines differ
                colour = "k" if style == "--" and len(drawing) == 1 else colours[run.label]
                ax.plot(*envelope(t[keep], run.columns[column][keep]), style, color=colour,
                        lw=0.9, label=label, zorder=1.5 if style == "--" else 2)
    if span is not None:
        ax.set_xlim(*span)
    if panel.limits:
        limits = {}
        for run in runs:
            limits.update(find_limits(run.config))
        for key in panel.limits:
            if key in limits:
                ax.axhline(limits[key], color="red", ls=":", lw=1.0)
        if any(key in limits for key in panel.limits):
            ax.plot([], [], color="red", ls=":", label="limits")
            _clip_view(ax, panel.limits, limits)
    if span is None:
        ax.set_ylabel(panel.ylabel)
        if panel.title:
            ax.set_title(panel.title, fontsize="small", loc="left")
    ax.grid(True, alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize="x-small", ncol=2)


def _lines(run: RunData, curve: Curve, several: bool, unit: str | None = None
           ) -> Iterator[tuple[str, str, str]]:
    """(column, line style, legend label) of the lines one curve draws for one run, in a
    panel of ``unit`` (a column the run records in another unit is not drawn there). With
    several runs the legend names the runs (the title says what the styles mean)."""
    if not run.has("t", curve.column) or not _in_unit(run, curve.column, unit):
        return
    if curve.optional and not np.any(run.columns[curve.column]):
        return  # this run's controller has no such signal: nothing to compare its truth with
    yield curve.column, "-", run.label if several else curve.label
    if curve.reference and run.has("t", curve.reference) and _in_unit(run, curve.reference,
                                                                       unit):
        yield curve.reference, "--", "_nolegend_" if several else curve.reference_label


def _in_unit(run: RunData, column: str, unit: str | None) -> bool:
    """Whether ``run`` records ``column`` in ``unit`` (or either is unknown)."""
    recorded = run.units.get(column)
    return unit is None or not recorded or recorded == unit


def _clip_view(ax: Axes, keys: tuple[str, str], limits: Mapping[str, float]) -> None:
    """Keep the limits readable: demanded inputs can spike to 20x the limit for a fraction of
    a second, so the view is bounded to three times the limit band (spikes run off the top)."""
    low = min(limits.get(k, 0.0) for k in keys)
    high = max(limits.get(k, 0.0) for k in keys)
    band = max(high - low, 1e-9)
    data_low, data_high = ax.get_ylim()
    ax.set_ylim(max(data_low, low - band), min(data_high, high + band))
