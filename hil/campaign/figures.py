"""Figures of a campaign, drawn from its summary rows (a point that did not end
``completed`` is left out of every curve):

- ``fig_vs_<param>.png`` for each numeric grid axis: each metric of :data:`FIGURE_METRICS`
  against the axis' values, one line per controller (mean over the other axes and the draws,
  with the range of the draws as a band);
- ``fig_distributions.png`` when grid cells hold several draws: each metric's distribution per
  controller (box plots over the draws of every cell);
- ``fig_drawn_<param>.png`` for each numeric drawn key: each metric against the drawn value,
  one colour per controller.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402 - the backend must be chosen first
import numpy as np  # noqa: E402

from hil.campaign.point_run import COMPLETED  # noqa: E402
from hil.campaign.points import CONTROLLER_KEY  # noqa: E402

FIGURE_METRICS = (("mse_p", "MSE_p [m^2]"), ("mse_a", "MSE_a [rad^2]"),
                  ("mse_u", "MSE_u [m^2/s^2]"), ("mse_r", "MSE_r [rad^2/s^2]"),
                  ("rms_y_e", "RMS cross-track y_e [m]"), ("saturated_r_s", "tau_r saturated [s]"))

Row = Mapping[str, Any]


def _numeric(values: Sequence[Any]) -> bool:
    return bool(values) and all(isinstance(v, int | float) and not isinstance(v, bool)
                                for v in values)


def _safe(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", key)


def _controller_of(row: Row) -> str:
    return str(row.get(CONTROLLER_KEY) or row.get("controller") or "?")


def _grid(n: int) -> tuple[Any, np.ndarray]:
    fig, axes = plt.subplots(2, (n + 1) // 2, figsize=(4.2 * ((n + 1) // 2), 7.0),
                             squeeze=False)
    return fig, axes.ravel()


def _log_if_wide(ax: Any, values: Sequence[float]) -> None:
    """A log y axis when the values are positive and span more than two decades."""
    finite = [v for v in values if np.isfinite(v)]
    if finite and min(finite) > 0 and max(finite) > 100 * min(finite):
        ax.set_yscale("log")


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def draw_campaign_figures(rows: Sequence[Row], grid: Mapping[str, Sequence[Any]],
                          drawn: Sequence[str], out_dir: str | Path,
                          title: str = "campaign") -> list[Path]:
    """Draw the figures of the module docstring into ``out_dir``; returns the files written."""
    out = Path(out_dir)
    ok = [r for r in rows if r.get("status") == COMPLETED]
    controllers = sorted({_controller_of(r) for r in ok})
    written = []
    for key, values in grid.items():
        if key != CONTROLLER_KEY and _numeric(values) and len(values) > 1:
            written.append(_against(ok, controllers, key, sorted(values),
                                    out / f"fig_vs_{_safe(key)}.png", title))
    cells: dict[Any, int] = {}
    for row in rows:
        cells[row.get("cell")] = cells.get(row.get("cell"), 0) + 1
    if ok and any(n > 1 for n in cells.values()):
        written.append(_distributions(ok, controllers, out / "fig_distributions.png", title))
        for key in drawn:
            if _numeric([r.get(key) for r in ok]):
                written.append(_scatter(ok, controllers, key,
                                        out / f"fig_drawn_{_safe(key)}.png", title))
    return written


def _against(rows: Sequence[Row], controllers: Sequence[str], key: str, values: list[Any],
             path: Path, title: str) -> Path:
    fig, axes = _grid(len(FIGURE_METRICS))
    for ax, (metric, label) in zip(axes, FIGURE_METRICS, strict=False):
        plotted: list[float] = []
        for name in controllers:
            xs, mean, low, high = [], [], [], []
            for value in values:
                ys = [float(r[metric]) for r in rows if _controller_of(r) == name
                      and r.get(key) == value and isinstance(r.get(metric), int | float)]
                if ys:
                    xs.append(value)
                    mean.append(float(np.mean(ys)))
                    low.append(min(ys))
                    high.append(max(ys))
            if xs:
                plotted += low + high
                line = ax.plot(xs, mean, marker="o", label=name)[0]
                if any(h > lo for h, lo in zip(high, low, strict=True)):
                    ax.fill_between(xs, low, high, color=line.get_color(), alpha=0.2)
        _log_if_wide(ax, plotted)
        ax.set_xlabel(key)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend()
    fig.suptitle(f"{title}: metrics against {key}")
    return _save(fig, path)


def _distributions(rows: Sequence[Row], controllers: Sequence[str], path: Path,
                   title: str) -> Path:
    fig, axes = _grid(len(FIGURE_METRICS))
    for ax, (metric, label) in zip(axes, FIGURE_METRICS, strict=False):
        data = [[float(r[metric]) for r in rows if _controller_of(r) == name
                 and isinstance(r.get(metric), int | float)] for name in controllers]
        ax.boxplot(data, tick_labels=controllers)
        _log_if_wide(ax, [v for values in data for v in values])
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{title}: distributions over the draws ({len(rows)} points)")
    return _save(fig, path)


def _scatter(rows: Sequence[Row], controllers: Sequence[str], key: str, path: Path,
             title: str) -> Path:
    fig, axes = _grid(len(FIGURE_METRICS))
    for ax, (metric, label) in zip(axes, FIGURE_METRICS, strict=False):
        for name in controllers:
            chosen = [r for r in rows if _controller_of(r) == name
                      and isinstance(r.get(metric), int | float)]
            ax.scatter([r[key] for r in chosen], [r[metric] for r in chosen], s=10,
                       label=name, alpha=0.7)
        _log_if_wide(ax, [float(r[metric]) for r in rows
                          if isinstance(r.get(metric), int | float)])
        ax.set_xlabel(key)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend()
    fig.suptitle(f"{title}: metrics against the drawn {key}")
    return _save(fig, path)
