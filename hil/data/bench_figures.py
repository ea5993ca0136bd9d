"""The semi-physical figures of a bench run: the paper's Figures 13-15 from its tick table.

- Figure 13: the desired path (the virtual target's trace ``x_F, y_F``) and the actual path.
- Figure 14: the path-following errors (``x_e, y_e, psi_e``) and the velocity following
  (``u`` vs ``u_d``, ``v``, ``r`` vs ``r_d``).
- Figure 15: the actual control inputs: each declared actuator's setpoint vs what its device
  reported (the paper's propeller shaft speed and rudder angle), and the thrust and yaw moment
  the controller demanded vs what the reported actuators produced (and the sway force they
  gave, for a set with one).

The actuators are found in the tick table by their column pairs (:func:`hil.tick.actuators_in`:
``NAME_<quantity>_sp_<unit>`` beside ``NAME_<quantity>_<unit>``), so the figures need nothing
but the table and the run's ``config.yaml`` for the limits. Only a bench run (one with actuator
columns, :func:`has_device_columns`) has these figures;
``hil report`` calls :func:`draw_bench_figures` for it. Plotting uses matplotlib's object API
(``Figure``, no pyplot), so it needs no display and leaves no global state behind.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from hil.config.actuators import DEVICE_LIMITS, PAPER_PROPELLER, PAPER_RUDDER
from hil.data.rundir import CONFIG_FILE, read_config, read_ticks, ticks_path
from hil.shown_units import RAD_TO_DEG, shown
from hil.tick import actuators_in

FIGURE_FILES = ("fig13_bench_path.png", "fig14_bench_errors.png", "fig15_bench_inputs.png")

DPI = 120

Ticks = Mapping[str, np.ndarray]


LEGACY_COLUMNS = {"speed_sp_rad_s": "propeller_speed_sp_rad_s",
                  "speed_rad_s": "propeller_speed_rad_s",
                  "angle_sp_rad": "rudder_angle_sp_rad", "angle_rad": "rudder_angle_rad"}
"""The paper's actuator columns as bench runs before issue 20 named them, and their names
since (each actuator's columns carry its name)."""


def with_actuator_names(ticks: Ticks) -> Ticks:
    """``ticks`` with a run directory's pre-issue-20 actuator columns under today's names
    (:data:`LEGACY_COLUMNS`), so its figures are drawn as a new run's; a table that has
    today's names is returned as it is."""
    if not any(old in ticks and new not in ticks for old, new in LEGACY_COLUMNS.items()):
        return ticks
    return {LEGACY_COLUMNS.get(name, name) if LEGACY_COLUMNS.get(name) not in ticks else name:
            values for name, values in ticks.items()}


def has_device_columns(columns: Sequence[str] | Mapping[str, object]) -> bool:
    """Whether a tick table (its column names) comes from a bench run with actuators."""
    return bool(actuators_in(columns))


def _column(ticks: Ticks, name: str) -> np.ndarray | None:
    values = ticks.get(name)
    return None if values is None or values.size == 0 else values


def _plot(ax: Axes, ticks: Ticks, name: str, label: str, scale: float = 1.0,
          **style: object) -> None:
    """Plot column ``name`` against time if the table has it."""
    t, values = _column(ticks, "t"), _column(ticks, name)
    if t is not None and values is not None:
        ax.plot(t, values * scale, label=label, **style)  # type: ignore[arg-type]


def read_limits(path: str | Path) -> dict[str, float]:
    """The limits a run's resolved ``config.yaml`` gives, for the figures: ``tau_u_min``,
    ``tau_u_max``, ``tau_r_min``, ``tau_r_max`` [N, N m] and each actuator's setpoint range
    as ``NAME.min``, ``NAME.max`` [its unit] (a list's ``limits``; for the paper's mapping the
    devices' ``limits.max_speed_rad_s`` and ``limits.angle_rad``, symmetric). Missing ones are
    left out; a missing or unreadable file gives none."""
    data = read_config(path)
    found: dict[str, float] = {}

    def take(section: object, key: str) -> None:
        value = section.get(key) if isinstance(section, Mapping) else None
        if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(
                value):
            found[key] = float(value)

    limits = data.get("limits") if isinstance(data, Mapping) else None
    for key in ("tau_u_min", "tau_u_max", "tau_r_min", "tau_r_max"):
        take(limits, key)
    devices = data.get("devices") if isinstance(data, Mapping) else None
    devices = devices if isinstance(devices, Mapping) else {}

    actuators = data.get("actuators") if isinstance(data, Mapping) else None
    if isinstance(actuators, list):
        for entry in actuators:
            if isinstance(entry, Mapping) and isinstance(entry.get("limits"), Mapping):
                bounds: dict[str, float] = {}
                for end in ("min", "max"):
                    take(entry["limits"], end)
                    if end in found:
                        bounds[end] = found.pop(end)
                found.update({f"{entry.get('name')}.{end}": v for end, v in bounds.items()})
        return found
    paper = ((PAPER_PROPELLER, DEVICE_LIMITS["speed_rad_s"]),
             (PAPER_RUDDER, DEVICE_LIMITS["angle_rad"]))
    for device, option in paper:  # "limits.max_speed_rad_s", "limits.angle_rad"
        section = devices.get(device)
        group, key = option.split(".")
        take(section.get(group) if isinstance(section, Mapping) else None, key)
        if key in found:
            bound = found.pop(key)
            found[f"{device}.min"], found[f"{device}.max"] = -bound, bound
    return found


def _limit_lines(ax: Axes, values: Sequence[float | None], scale: float = 1.0) -> None:
    """Dotted horizontal lines at the given limits (None: not known)."""
    first = True
    for value in values:
        if value is not None:
            ax.axhline(value * scale, color="k", linestyle=":", linewidth=1,
                       label="limit" if first else None)
            first = False


def _finish(ax: Axes, ylabel: str) -> None:
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize="small")


def figure_path(ticks: Ticks) -> Figure:
    """Figure 13: the desired and the actual path in the horizontal plane."""
    fig = Figure(figsize=(7, 6), layout="constrained")
    ax = fig.add_subplot()
    x, y = _column(ticks, "x"), _column(ticks, "y")
    x_f, y_f = _column(ticks, "x_F"), _column(ticks, "y_F")
    if x_f is not None and y_f is not None:
        ax.plot(x_f, y_f, "r--", label="desired path")
    if x is not None and y is not None:
        ax.plot(x, y, "b-", label="actual path")
        ax.plot(x[:1], y[:1], "ko", label="start")
    ax.set_xlabel("x [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("Fig. 13: desired and actual path (bench)")
    _finish(ax, "y [m]")
    return fig


def figure_errors(ticks: Ticks) -> Figure:
    """Figure 14: path-following errors (left) and velocity following (right)."""
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
    deg = RAD_TO_DEG
    _plot(axes[0, 0], ticks, "x_e", "x_e")
    _finish(axes[0, 0], "x_e [m]")
    _plot(axes[1, 0], ticks, "y_e", "y_e")
    _finish(axes[1, 0], "y_e [m]")
    _plot(axes[2, 0], ticks, "psi_e", "psi_e", deg)
    _finish(axes[2, 0], "psi_e [deg]")
    _plot(axes[0, 1], ticks, "u_d", "u_d", 1.0, linestyle="--", color="r")
    _plot(axes[0, 1], ticks, "u", "u", 1.0, color="b")
    _finish(axes[0, 1], "u [m/s]")
    _plot(axes[1, 1], ticks, "v", "v", 1.0, color="b")
    _finish(axes[1, 1], "v [m/s]")
    _plot(axes[2, 1], ticks, "r_d", "r_d", deg, linestyle="--", color="r")
    _plot(axes[2, 1], ticks, "r", "r", deg, color="b")
    _finish(axes[2, 1], "r [deg/s]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Fig. 14: path-following errors and velocity following (bench)")
    return fig


def figure_inputs(ticks: Ticks, limits: Mapping[str, float] | None = None) -> Figure:
    """Figure 15: each actuator's setpoint vs its reported value (top row), and the demanded
    vs produced forces (bottom row), with the limits (see :func:`read_limits`) as dotted
    lines."""
    lim = dict(limits or {})
    pairs = actuators_in(ticks)
    forces = [("tau_u", "thrust tau_u [N]", "tau_u_cmd"), ("tau_r", "yaw moment tau_r [N m]",
                                                          "tau_r_cmd")]
    if _column(ticks, "tau_v") is not None:
        forces.append(("tau_v", "sway force tau_v [N]", ""))
    width = max(len(pairs), len(forces))
    fig = Figure(figsize=(5.5 * width, 7), layout="constrained")
    axes = fig.subplots(2, width, sharex=True, squeeze=False)
    for k, pair in enumerate(pairs):
        ax = axes[0, k]
        scale, unit_shown = shown(pair.unit)
        _plot(ax, ticks, pair.setpoint, "setpoint", scale, linestyle="--", color="r")
        _plot(ax, ticks, pair.feedback, "actual (device)", scale, color="b")
        _limit_lines(ax, [lim.get(f"{pair.actuator}.min"), lim.get(f"{pair.actuator}.max")],
                     scale)
        _finish(ax, f"{pair.label} [{unit_shown}]")
    for k, (column, ylabel, demanded) in enumerate(forces):
        ax = axes[1, k]
        if demanded:
            _plot(ax, ticks, demanded, "demanded", 1.0, linestyle="--", color="r")
        _plot(ax, ticks, column, "from the reported actuators", 1.0, color="b")
        axis = column.removeprefix("tau_")
        _limit_lines(ax, [lim.get(f"tau_{axis}_min"), lim.get(f"tau_{axis}_max")])
        _finish(ax, ylabel)
    for row in range(2):
        for k in range(len(pairs) if row == 0 else len(forces), width):
            axes[row, k].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Fig. 15: actual control inputs, setpoint vs actual (bench)")
    return fig


def draw_bench_figures(run_dir: str | Path) -> list[Path]:
    """Draw Figures 13-15 of the bench run in ``run_dir`` from its tick table into PNGs
    beside it; returns their paths (none when the run has no device columns or no ticks)."""
    run_dir = Path(run_dir)
    ticks = with_actuator_names(read_ticks(ticks_path(run_dir)))
    pairs = actuators_in(ticks)
    if not pairs or not len(ticks[pairs[0].setpoint]):
        return []
    limits = read_limits(run_dir / CONFIG_FILE)
    figures = (figure_path(ticks), figure_errors(ticks), figure_inputs(ticks, limits))
    written = []
    for name, fig in zip(FIGURE_FILES, figures, strict=True):
        path = run_dir / name
        fig.savefig(path, dpi=DPI)
        written.append(path)
    return written
