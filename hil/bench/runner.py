"""``hil run`` for a config with ``devices:``: the real-time bench, end to end.

:func:`run_bench` makes the run directory, runs the :class:`~hil.bench.supervisor.Supervisor`
with Ctrl-C turned into an orderly stop, writes ``metrics.json`` (status, timing, device
statistics, the simulation's metrics), prints one sentence on how the run ended and returns the
exit code: 0 completed, 130 interrupted, 3 a device fault, 4 a safety stop, 2 a config error.
"""

from __future__ import annotations

import contextlib
import signal
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

import numpy as np

from hil.bench.dashboard import Dashboard
from hil.bench.layout import actuator_set, roles, row_layout
from hil.bench.supervisor import Outcome, Supervisor
from hil.config.bench import BenchSettings
from hil.config.loader import Config, to_yaml
from hil.config.record import record_spec
from hil.controllers import diagnostic_docs
from hil.data.rebuild import sim_metrics
from hil.data.record import RunRecorder, make_run_dir
from hil.data.rundir import RunStatus
from hil.realtime.witness import PauseWitness, classify_overruns, overrun_intervals
from hil.tick import LATENESS, device_latency_column

if TYPE_CHECKING:
    from hil.config.faults import FaultSpec

RUNS_DIR = "runs"


@dataclass(frozen=True)
class RunOptions:
    """How ``hil run`` runs a bench config (what the command line says beside the config)."""

    out: str | None = None
    """The run directory (default a new ``runs/<time>-<name>``)."""
    no_live: bool = False
    """No live dashboard."""
    no_figures: bool = False
    """Do not draw the figures."""
    faults: list[FaultSpec] = field(default_factory=list)
    """The validated faults (:func:`hil.config.checks.validate`: ``faults:`` and ``--fault``)."""
    live_page: LivePage | None = None
    """What serves a live page of the run while it goes (``hil run --web``: the scope)."""


LivePage = Callable[[Path, Supervisor], contextlib.AbstractContextManager[object]]
"""``live_page(run_dir, supervisor)``: a context entered before the run starts (it may refuse
with a :class:`~hil.errors.HilError`) and left once the run's files are finished; it reads
what the run shares and may call ``supervisor.interrupt`` (the orderly stop of Ctrl-C)."""


def run_bench(config: Config, options: RunOptions | None = None) -> int:
    """Run ``config`` (validated, with devices) on the bench in real time, for its
    ``duration_s`` (``--duration`` already applied) at ``controller.rate_hz``; returns the exit
    code."""
    options = options or RunOptions()
    if options.out:
        run_dir = Path(options.out)
        run_dir.mkdir(parents=True, exist_ok=True)
    else:
        run_dir = make_run_dir(RUNS_DIR, config.name)
    layout = row_layout(config)
    recorder = RunRecorder(run_dir, layout.names, background=True, units=layout.units,
                           stored=layout.stored, csv=record_spec(config.sections).csv,
                           docs=diagnostic_docs(config.scenario.controller.name))
    try:
        outcome, problem = _run_recorded(config, options, run_dir, recorder)
    except BaseException:
        recorder.close()   # the writer process and the files, whatever went wrong
        raise
    if outcome.status != RunStatus.COMPLETED:
        return outcome.exit_code or 1   # a tick table lost mid-run is its reason already
    if problem is not None:   # the run completed, but its table could not be finished
        _say(f"error: {problem}")
        return 1
    return 0


def _keep_snapshot(snapshot: Mapping[str, Any]) -> None:
    """No dashboard: the supervisor's snapshots are only kept (``last_snapshot``) for a live
    page."""


def _run_recorded(config: Config, options: RunOptions, run_dir: Path, recorder: RunRecorder
                  ) -> tuple[Outcome, str | None]:
    """The run itself, into ``recorder``: supervised, its metrics, figures and report; the
    outcome, and why the tick table could not be finished (None when it was)."""
    settings, duration = config.bench, config.scenario.duration_s
    recorder.write_config(to_yaml(config))
    dashboard = _dashboard(config, options.no_live)
    snapshots = (dashboard.update if dashboard is not None
                 else _keep_snapshot if options.live_page is not None else None)
    supervisor = Supervisor(config, settings, duration, recorder, options.faults,
                            on_snapshot=snapshots)

    def on_sigint(signum: int, frame: FrameType | None) -> None:
        supervisor.interrupt()

    def on_sigterm(signum: int, frame: FrameType | None) -> None:
        supervisor.interrupt("terminated by SIGTERM")

    with (options.live_page(run_dir, supervisor) if options.live_page is not None
          else contextlib.nullcontext()):
        previous = signal.signal(signal.SIGINT, on_sigint)
        previous_term = signal.signal(signal.SIGTERM, on_sigterm)
        try:
            outcome = supervisor.run()
        except BaseException:
            if dashboard is not None:
                dashboard.stop()
            raise
        finally:
            signal.signal(signal.SIGINT, previous)
            signal.signal(signal.SIGTERM, previous_term)
        return _finish(config, options, run_dir, recorder, supervisor, dashboard, outcome)


def _finish(config: Config, options: RunOptions, run_dir: Path, recorder: RunRecorder,
            supervisor: Supervisor, dashboard: Dashboard | None, outcome: Outcome
            ) -> tuple[Outcome, str | None]:
    """After the run: its metrics, the dashboard's last screen, the files finished, the
    figures and the report."""
    settings, duration = config.bench, config.scenario.duration_s
    metrics = bench_metrics(config, settings, duration, outcome, supervisor.kept_columns)
    if dashboard is not None:
        if supervisor.last_snapshot:
            dashboard.update(final_snapshot(supervisor.last_snapshot, metrics), force=True)
        dashboard.stop()
    recorder.event("finished", int(metrics["ticks"]), float(metrics["duration_s"]),
                   source="supervisor", status=outcome.status, reason=outcome.reason)
    problem = recorder.finish(metrics)
    if not options.no_figures:
        _draw_figures(run_dir)
    _report(outcome, metrics, run_dir)
    return outcome, problem


def final_snapshot(last: Mapping[str, Any], metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The dashboard's last screen: the last tick's values with the whole run's lateness and
    latency figures (while running they cover the last second), the run's status and its
    last tick (``ticks done`` = ``metrics['ticks']``)."""
    snapshot = {**last, "status": metrics["status"], "stats_window": "whole run",
                "overruns": metrics["overruns"]}
    for key in ("lateness_p50_us", "lateness_p99_us", "lateness_max_us"):
        snapshot[key] = metrics.get(key)
    if metrics.get("ticks"):
        snapshot["tick"] = int(metrics["ticks"]) - 1
    devices = dict(last.get("devices") or {})
    for name, stats in (metrics.get("devices") or {}).items():
        devices[name] = {**devices.get(name, {"ok": True, "state": "ok"}),
                         **{k: v for k, v in stats.items() if v is not None}}
    snapshot["devices"] = devices
    return snapshot



def _dashboard(config: Config, no_live: bool) -> Dashboard | None:
    dashboard = Dashboard.for_cli(f"hil bench: {config.name}", no_live)
    return dashboard if dashboard.enabled else None


def _pct_us(values: np.ndarray, q: float) -> float | None:
    values = values[np.isfinite(values)]
    return round(float(np.percentile(values, q)), 1) if values.size else None


def _extreme(values: np.ndarray, pick: Any) -> float | None:
    values = values[np.isfinite(values)]
    return float(pick(values)) if values.size else None


def actuator_metrics(config: Config, rows: np.ndarray, columns: tuple[str, ...],
                     rate_hz: float) -> dict[str, Any]:
    """Per declared actuator, for ``metrics.json``: its device, unit and setpoint limits, the
    extremes of the setpoints sent and of what the device reported, and how long the
    setpoint sat at a limit (``at_limit_s`` [s]: the allocation saturated it)."""
    out: dict[str, Any] = {}
    built = actuator_set(config)
    for role, actuator in zip(roles(config, built), built, strict=True):
        sp_col, fb_col = role.columns.setpoint, role.columns.feedback
        sp = rows[:, columns.index(sp_col)] if rows.size else np.empty(0)
        fb = rows[:, columns.index(fb_col)] if rows.size else np.empty(0)
        lo, hi = actuator.setpoint_min, actuator.setpoint_max
        tol = 1e-9 * max(1.0, abs(lo), abs(hi))
        at_limit = int(np.count_nonzero((np.abs(sp - lo) <= tol) | (np.abs(sp - hi) <= tol)))
        out[role.actuator] = {
            "kind": actuator.kind, "device": role.device, "unit": role.unit,
            "limits": [lo, hi],
            "setpoint_min": _extreme(sp, np.min), "setpoint_max": _extreme(sp, np.max),
            "feedback_min": _extreme(fb, np.min), "feedback_max": _extreme(fb, np.max),
            "at_limit_s": round(at_limit / rate_hz, 6),
        }
    return out


def bench_metrics(config: Config, settings: BenchSettings, duration_s: float, outcome: Outcome,
                  columns: tuple[str, ...]) -> dict[str, Any]:
    """``metrics.json`` of a bench run: status, timing, devices, and the simulation's
    metrics computed from the recorded ticks (``outcome.rows``, whose columns are
    ``columns``)."""
    rows = outcome.rows if outcome.rows is not None else np.empty((0, len(columns)))
    rate = settings.control_rate_hz
    lateness = rows[:, columns.index(LATENESS)] if rows.size else np.empty(0)
    ticks = int(rows.shape[0])
    metrics: dict[str, Any] = {
        "controller": config.scenario.controller.name,
        "status": outcome.status,
        "reason": outcome.reason,
        "exit_code": 0 if outcome.status == RunStatus.COMPLETED else outcome.exit_code,
        "ticks": ticks,
        "duration_s": float(rows[-1, columns.index("t")]) + 1.0 / rate if ticks else 0.0,
        "planned_duration_s": duration_s,
        "wall_s": round(outcome.wall_s, 3),
        "rate_hz": rate,
        "plant_rate_hz": settings.plant_rate_hz,
        "overruns": outcome.overruns,
        "missed_cycles": outcome.missed_cycles,
        "overrun_ratio": outcome.overruns / ticks if ticks else 0.0,
        "plant_overruns": outcome.plant_overruns,
        "lateness_p50_us": _pct_us(lateness, 50),
        "lateness_p99_us": _pct_us(lateness, 99),
        "lateness_max_us": round(float(np.max(lateness)), 1) if lateness.size else None,
        "rows_dropped": outcome.rows_dropped,
        "devices": {},
        "cpu_s": outcome.cpu_s,
        "cpu_percent": {name: round(100.0 * cpu / outcome.wall_s, 1)
                        for name, cpu in outcome.cpu_s.items()
                        if cpu is not None and outcome.wall_s > 0},
        "notices": outcome.notices,
        "safe_state": outcome.safe,
        "stalls": outcome.stalls,
        "host_pauses": _host_pauses(outcome, rows, columns, rate),
    }
    for name in config.devices:
        stats = dict(outcome.device_stats.get(name, {}))
        lat = rows[:, columns.index(device_latency_column(name))] if rows.size else np.empty(0)
        stats.setdefault("latency_p50_us", _pct_us(lat, 50))
        stats.setdefault("latency_p99_us", _pct_us(lat, 99))
        for key in ("requests", "errors", "retries", "timeouts", "reconnects"):
            stats.setdefault(key, None)
        metrics["devices"][name] = stats
    metrics["actuators"] = actuator_metrics(config, rows, columns, rate)
    if ticks:  # config is at the bench's rate: controller.rate_hz is bench.control_rate_hz
        metrics.update(sim_metrics(config.scenario,
                                   {name: rows[:, i] for i, name in enumerate(columns)}))
    return metrics


def _host_pauses(outcome: Outcome, rows: np.ndarray, columns: tuple[str, ...],
                 rate_hz: float) -> dict[str, Any] | None:
    """What the host-pause witness saw (None when none watched): the pauses' count, total and
    longest [s], the longest few, and the run's overruns split into those a pause explains and
    those it does not (:func:`hil.realtime.witness.classify_overruns`)."""
    pauses = outcome.host_pauses
    if pauses is None:
        return None
    t0 = outcome.t0_monotonic
    during = [(start, length) for start, length in pauses
              if t0 is None or start + length >= t0]
    split = None
    if t0 is not None and rows.size:
        intervals = overrun_intervals(list(rows[:, columns.index("t")]), t0, 1.0 / rate_hz)
        split = classify_overruns(intervals, during, 1.0 / rate_hz)
    longest = sorted(during, key=lambda pause: -pause[1])[:5]
    return {
        "threshold_s": PauseWitness().threshold_s,
        "count": len(during),
        "total_s": round(sum(length for _, length in during), 4),
        "longest_s": round(max((length for _, length in during), default=0.0), 4),
        "longest": [{"at_s": None if t0 is None else round(start - t0, 4),
                     "length_s": round(length, 4)} for start, length in longest],
        "overruns_during_pauses": None if split is None else len(split.host),
        "overruns_not_explained": None if split is None else len(split.bench),
    }


def _draw_figures(run_dir: Path) -> None:
    """The run's figures (``hil report`` can redraw them); a plotting failure is a notice."""
    try:
        from hil.data.bench_figures import draw_bench_figures
        from hil.data.report import redraw

        redraw(run_dir)               # the simulation's figures (Figures 2-7)
        draw_bench_figures(run_dir)   # the semi-physical ones (Figures 13-15)
    except Exception as err:  # noqa: BLE001 - the run itself is complete and recorded
        _say(f"note: the figures of {run_dir} were not drawn ({err}); try hil report {run_dir}")


def _say(sentence: str) -> None:
    sys.stderr.write(sentence.rstrip() + "\n")
    sys.stderr.flush()


def _report(outcome: Outcome, metrics: dict[str, Any], run_dir: Path) -> None:
    if outcome.status == RunStatus.COMPLETED:
        sys.stdout.write(
            f"completed {metrics['ticks']} ticks at {metrics['rate_hz']:g} Hz, "
            f"{metrics['overruns']} overruns, lateness p99 {metrics['lateness_p99_us']} us; "
            f"run directory {run_dir}\n")
        reason = metrics.get("mse_window_reason")
        if reason and reason != "the configured window":   # a run --duration cut short
            sys.stdout.write(f"MSEs over {reason}\n")
        sys.stdout.flush()
        return
    safe = (_safe_words(outcome.safe) if metrics["ticks"] or outcome.safe
            else "no device was commanded")
    _say(f"{outcome.status}: {outcome.reason}; {safe}; run directory {run_dir}")


def _safe_words(safe: dict[str, Any]) -> str:
    """What the safe sequence reached, as a clause: ``propeller safe, rudder not reached``."""
    if not safe:
        return "no device was reachable for the safe state"
    parts = []
    for name, outcome in safe.items():
        if not outcome.get("delivered"):
            parts.append(f"{name} unreachable")
        elif outcome.get("settled"):
            parts.append(f"{name} safe")
        else:
            parts.append(f"{name} commanded safe")
    return "safe state: " + ", ".join(parts)
