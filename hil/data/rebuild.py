"""Metrics of a run from the files in its directory, for runs that did not write their own.

A run cut short by Ctrl-C or an error still writes ``metrics.json`` (:func:`sim_metrics` gives
it the MSEs over what ran); a run whose ``hil`` process was killed (``kill -9``, a power cut)
leaves ``config.yaml``, its tick table and ``events.jsonl`` but no ``metrics.json``:
:func:`rebuild_metrics` writes it from those files with status ``lost``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hil.data.rundir import (
    CONFIG_FILE,
    EVENTS_FILE,
    METRICS_FILE,
    RunStatus,
    read_events,
    read_ticks,
    ticks_path,
)

if TYPE_CHECKING:
    from hil.config.loader import Config

MEASURED_X = "x_meas"
"""A column that only a tick table with the measured state beside the true one has."""

LOST = RunStatus.LOST
LOST_REASON = ("the run ended without writing its metrics (its hil process was killed); "
               "rebuilt by hil report from the ticks on disk")


def true_errors(columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``columns`` (a tick table by name) with the path-frame errors x_e, y_e [m], e_psi and
    psi_e [rad] of the true state (the recorded ones are the controller's, from the measured
    state), relative to the same path point (x_F, y_F, psi_F) and desired heading psi_d."""
    columns = dict(columns)
    c, s = np.cos(columns["psi_F"]), np.sin(columns["psi_F"])
    dx, dy = columns["x"] - columns["x_F"], columns["y"] - columns["y_F"]
    columns["x_e"] = c * dx + s * dy
    columns["y_e"] = -s * dx + c * dy
    columns["e_psi"] = _wrap(columns["psi"] - columns["psi_F"])
    columns["psi_e"] = _wrap(columns["psi"] - columns["psi_d"])
    return columns


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped into [-pi, pi): :func:`plant.frames.wrap_angle` on arrays."""
    return np.asarray((a + np.pi) % (2.0 * np.pi) - np.pi)


def sim_metrics(scenario: Any, ticks: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Table 1's MSEs and the input extremes of the ticks ``ticks`` (columns by name) of a run
    of ``scenario`` (:class:`hil.config.scenario.Scenario`), of the true state when the table
    has the measured one beside it (:func:`true_errors`); {} if the columns are missing."""
    from controller.metrics import compute_metrics

    window = (scenario.metrics.window_start_s, scenario.metrics.window_end_s)
    try:
        if MEASURED_X in ticks:
            ticks = true_errors(ticks)
        return dict(compute_metrics(ticks, scenario.limits, window,
                                    1.0 / scenario.controller.rate_hz))
    except (KeyError, ValueError, IndexError):
        return {}


def rebuild_metrics(run_dir: str | Path) -> dict[str, Any]:
    """``metrics.json`` of the run in ``run_dir`` rebuilt from its config, ticks and events,
    with status ``lost`` (what the running process alone knew -- device counters, CPU time,
    the safe state -- is null). Written into ``run_dir`` and returned."""
    from hil.config.loader import load_config
    from hil.data.record import write_json

    run_dir = Path(run_dir)
    config = load_config(run_dir / CONFIG_FILE)
    ticks = read_ticks(ticks_path(run_dir))
    events = read_events(run_dir / EVENTS_FILE) if (run_dir / EVENTS_FILE).exists() else []
    started = next((e for e in events if e.get("kind") in ("started", "start")), {})
    if config.has_devices:
        metrics = _bench(config, ticks, started)
    else:
        n = int(ticks["t"].size) if "t" in ticks else 0
        metrics = {"controller": config.scenario.controller.name, "ticks": n,
                   "duration_s": n / config.scenario.controller.rate_hz,
                   **sim_metrics(config.scenario, ticks)}
    metrics.update({"status": LOST, "reason": LOST_REASON, "exit_code": None,
                    "rebuilt": True})
    write_json(run_dir / METRICS_FILE, metrics)
    return metrics


def _bench(config: Config, ticks: Mapping[str, np.ndarray], started: Mapping[str, Any]
           ) -> dict[str, Any]:
    """The bench runner's metrics of a run from its tick table alone."""
    from hil.bench.runner import bench_metrics
    from hil.bench.supervisor import Outcome

    settings = config.bench  # its control rate is the config's controller.rate_hz
    columns = tuple(ticks)
    rows = (np.column_stack([ticks[c] for c in columns]) if columns and ticks[columns[0]].size
            else np.empty((0, len(columns))))
    planned = float(started.get("duration_s") or config.scenario.duration_s)
    outcome = Outcome(status=LOST, reason=LOST_REASON, rows=rows)
    metrics = bench_metrics(config, settings, planned, outcome, columns)
    for key in ("wall_s", "overruns", "missed_cycles", "overrun_ratio", "plant_overruns",
                "rows_dropped", "safe_state"):
        metrics[key] = None   # known only to the process that was killed
    metrics["cpu_s"], metrics["cpu_percent"] = {}, {}
    return metrics
