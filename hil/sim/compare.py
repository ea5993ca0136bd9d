"""``hil compare``: controllers on one scenario (the shipped three by default, any list of
registered names or import paths), Table 1 beside the paper's.

Each controller runs into its own run directory ``OUT/<controller>/``, in parallel when there
are cores (one worker process per core, at most one per controller, as a campaign's points);
``OUT/comparison.json`` holds every run's metrics, the paper's Table 1 (with the errata's
reading), and the paper's claims checked on our runs; the figures in ``OUT`` overlay the three
runs, drawn from the run directories once every run is over (``hil report OUT`` also draws
each run's own figures into its directory).
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import queue
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rich.table import Table

from controller.spec import SHIPPED
from hil.config.loader import Config
from hil.controllers import controller_names, with_controller
from hil.data.record import METRICS_FILE, read_json, write_json
from hil.data.report import draw_figures, load_run
from hil.data.rundir import RunStatus, run_status
from hil.sim.pool import run_in_pool
from hil.sim.run import cores, report_progress_to, run_in_worker, run_to_dir, with_scenario

COMPARISON_FILE = "comparison.json"

TABLE1_METRICS = ("mse_p", "mse_a", "mse_u", "mse_r")
"""Table 1's columns: MSE of position, attitude, surge velocity, yaw rate."""

TABLE1_SCALE = {"mse_p": 1e-4, "mse_a": 1e-3, "mse_u": 1e-3, "mse_r": 1e-4}
"""The factor Table 1 prints each column in (MSE_p x 1e-4 ...)."""

TABLE1_UNITS = {"mse_p": "m^2", "mse_a": "rad^2", "mse_u": "m^2/s^2", "mse_r": "rad^2/s^2"}

PAPER_TABLE1: dict[str, dict[str, float]] = {
    "proposed": {"mse_p": 9e-4, "mse_a": 5.1e-3, "mse_u": 1.4e-3, "mse_r": 6.1245e-4},
    "backstepping": {"mse_p": 19e-4, "mse_a": 7.1e-3, "mse_u": 2.8e-3, "mse_r": 30e-4},
    "sliding_mode": {"mse_p": 14e-4, "mse_a": 7.5e-3, "mse_u": 11.1e-3, "mse_r": 6.4145e-4},
}
"""Table 1 of the paper, in SI units (as read in paper-errata.md)."""

LABELS = {"proposed": "proposed", "backstepping": "backstepping", "sliding_mode": "sliding mode"}

ProgressFactory = Callable[[str], Callable[[float], None] | None]
"""Given a controller name, the ``progress(fraction)`` callback of its run (or None)."""


Outcome = tuple[str, str, dict[str, np.ndarray]]
"""A run's status, reason and input columns (:func:`hil.sim.run.run_in_worker`)."""


def run_comparison(config: Config, out_dir: str | Path,
                   progress_for: ProgressFactory | None = None,
                   controllers: Sequence[str] = SHIPPED, figures: bool = True,
                   workers: int = 0) -> dict[str, Any]:
    """Run each of ``controllers`` on ``config``'s scenario into ``out_dir/<name>/`` (on
    ``workers`` processes, 0: one per core, at most one per controller; 1: one after the
    other in this process), write ``comparison.json`` and (if ``figures``) the overlaid
    figures into ``out_dir``; returns the comparison."""
    labels = controller_names(controllers)  # all resolve before anything is made
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    configs = {name: with_scenario(config, dataclasses.replace(
        config.scenario, controller=with_controller(config.scenario.controller, given)))
        for given, name in labels.items()}
    workers = min(len(configs), workers or cores())
    outcomes = (_run_parallel(configs, out_dir, progress_for, workers) if workers > 1 else
                {name: _run_here(run_config, out_dir / name, progress_for, name)
                 for name, run_config in configs.items()})
    runs: dict[str, dict[str, Any]] = {}
    for name, run_config in configs.items():
        status, reason, inputs = outcomes[name]
        runs[name] = {"run_dir": name, "metrics": read_json(out_dir / name / METRICS_FILE),
                      "status": status,
                      "clipped_s": clipped_seconds(inputs,
                                                   1.0 / run_config.scenario.controller.rate_hz),
                      **({"reason": reason} if reason else {})}
    comparison = {
        "config": config.file,
        "scenario": config.scenario.name,
        "duration_s": config.scenario.duration_s,
        "limits": dataclasses.asdict(config.scenario.limits),
        "saturate_baselines": config.scenario.controller.saturate_baselines,
        "table1_scale": TABLE1_SCALE,
        "paper": {name: PAPER_TABLE1[name] for name in controllers if name in PAPER_TABLE1},
        "controllers": runs,
        "claims": check_claims({name: run["metrics"] for name, run in runs.items()},
                               config.scenario.limits,
                               {name: run["clipped_s"] for name, run in runs.items()}),
    }
    write_json(out_dir / COMPARISON_FILE, comparison)
    if figures:   # once every run is over, from their directories
        redraw_comparison(out_dir, comparison)
    return comparison


def _run_here(config: Config, run_dir: Path, progress_for: ProgressFactory | None,
              name: str) -> Outcome:
    result = run_to_dir(config, run_dir, progress_for(name) if progress_for else None)
    return result.status, result.reason, {c: np.array(result[c]) for c in INPUT_PAIRS_FLAT}


def _run_parallel(configs: Mapping[str, Config], out_dir: Path,
                  progress_for: ProgressFactory | None, workers: int) -> dict[str, Outcome]:
    """Each run of ``configs`` on a pool of ``workers`` spawned processes (no thread of this
    process is copied, and none outlives the runs; Ctrl-C: :mod:`hil.sim.pool`), their
    progress relayed to ``progress_for``'s callbacks from this process."""
    progress = {str(out_dir / name): progress_for(name) if progress_for else None
                for name in configs}
    reports = multiprocessing.get_context("spawn").Queue()
    calls = {name: (run_in_worker, (run_config, str(out_dir / name), INPUT_PAIRS_FLAT))
             for name, run_config in configs.items()}
    return run_in_pool(calls, workers, initializer=report_progress_to, initargs=(reports,),
                       every=lambda: _relay(reports, progress))


def _relay(reports: Any, progress: Mapping[str, Callable[[float], None] | None]) -> None:
    """Call each run's progress callback with what its worker reported since."""
    while True:
        try:
            run_dir, fraction = reports.get_nowait()
        except queue.Empty:
            return
        callback = progress.get(run_dir)
        if callback is not None:
            callback(fraction)


def redraw_comparison(out_dir: str | Path, comparison: Mapping[str, Any] | None = None
                      ) -> list[Path]:
    """Draw the overlaid figures of a comparison directory from its files."""
    out_dir = Path(out_dir)
    comparison = comparison or read_json(out_dir / COMPARISON_FILE)
    runs = [load_run(out_dir / run["run_dir"], LABELS.get(name, name))
            for name, run in comparison["controllers"].items()]
    return draw_figures(runs, out_dir)


def _exceeds(metrics: Mapping[str, Any], limits: Any) -> bool:
    """Whether the demanded inputs of a run left the saturation limits."""
    cmd_min = metrics.get("tau_u_cmd_min")
    cmd_max = metrics.get("tau_u_cmd_max")
    cmd_r = metrics.get("tau_r_cmd_max_abs")
    r_limit = min(abs(limits.tau_r_min), abs(limits.tau_r_max))
    return bool((cmd_min is not None and cmd_min < limits.tau_u_min)
                or (cmd_max is not None and cmd_max > limits.tau_u_max)
                or (cmd_r is not None and cmd_r > r_limit))


def _within(metrics: Mapping[str, Any], limits: Any) -> bool:
    """Whether the applied inputs of a run stayed inside the saturation limits."""
    r_limit = max(abs(limits.tau_r_min), abs(limits.tau_r_max))
    return bool(metrics.get("tau_u_min", 0.0) >= limits.tau_u_min - 1e-9
                and metrics.get("tau_u_max", 0.0) <= limits.tau_u_max + 1e-9
                and metrics.get("tau_r_max_abs", 0.0) <= r_limit + 1e-9)


CLIP_TOLERANCE = 1e-6
"""Relative difference between a demanded and an applied extreme that counts as clipping."""


INPUT_PAIRS = {"u": ("tau_u", "tau_u_cmd"), "r": ("tau_r", "tau_r_cmd")}
"""Each input axis: its applied and its demanded column."""
INPUT_PAIRS_FLAT = tuple(c for pair in INPUT_PAIRS.values() for c in pair)


def clipped_seconds(columns: Mapping[str, np.ndarray], dt: float) -> dict[str, float]:
    """How long each input of a run was applied other than demanded [s] (``u``, ``r``),
    read tick by tick from the run's own applied and demanded columns (a law that clips, a
    rate limit, a dead band: any tick where the two differ by more than
    :data:`CLIP_TOLERANCE` relative)."""
    out = {}
    for axis, (applied, demanded) in INPUT_PAIRS.items():
        a, d = np.asarray(columns[applied]), np.asarray(columns[demanded])
        differs = np.abs(a - d) > CLIP_TOLERANCE * np.maximum(1.0, np.abs(d))
        out[axis] = float(np.count_nonzero(differs)) * dt
    return out


def clipped(metrics: Mapping[str, Any]) -> bool | None:
    """Whether a run's applied inputs differ from its demands (the law, or the bench's
    limits, clipped them), read from its own extremes: applied tau_u max/min and |tau_r| max
    against the demanded ones; None when the metrics lack them."""
    pairs = (("tau_u_max", "tau_u_cmd_max"), ("tau_u_min", "tau_u_cmd_min"),
             ("tau_r_max_abs", "tau_r_cmd_max_abs"))
    known: list[tuple[float, float]] = []
    for applied_key, demanded_key in pairs:
        a, d = metrics.get(applied_key), metrics.get(demanded_key)
        if (isinstance(a, int | float) and isinstance(d, int | float) and math.isfinite(a)
                and math.isfinite(d)):
            known.append((float(a), float(d)))
    if not known:
        return None
    return any(abs(a - d) > CLIP_TOLERANCE * max(1.0, abs(d)) for a, d in known)


def check_claims(metrics: Mapping[str, Mapping[str, Any]], limits: Any,
                 clipped_s: Mapping[str, Mapping[str, float]] | None = None
                 ) -> dict[str, Any]:
    """The paper's Section 5 claims, checked on our runs: the proposed controller has the
    smallest MSE in each column (and, for a column where it has not, which laws have one no
    larger: ``not_larger_than_proposed``); its applied inputs stay inside the limits; the
    others' demanded inputs exceed them; and whether each run's applied inputs were clipped
    from its demands (``clipped``: from its own columns, :func:`clipped_seconds`, where
    ``clipped_s`` has the run; else from its metrics' extremes, :func:`clipped`)."""
    claims: dict[str, Any] = {}
    proposed = metrics.get("proposed")
    others = {n: m for n, m in metrics.items() if n != "proposed"}
    if proposed is not None and others:
        claims["proposed_smallest"] = {
            key: all(proposed[key] < m[key] for m in others.values())
            for key in TABLE1_METRICS if key in proposed}
        claims["not_larger_than_proposed"] = {
            key: [n for n, m in others.items() if not proposed[key] < m[key]]
            for key, ok in claims["proposed_smallest"].items() if not ok}
        claims["proposed_within_limits"] = _within(proposed, limits)
    claims["demanded_exceeds_limits"] = {n: _exceeds(m, limits) for n, m in metrics.items()}
    seconds = clipped_s or {}
    claims["clipped"] = {n: any(v > 0.0 for v in seconds[n].values()) if n in seconds
                         else clipped(m) for n, m in metrics.items()}
    return claims


METRIC_MEANING = {
    "mse_p": "x_e^2 + y_e^2, the distance to the path, the same for every law",
    "mse_a": "psi against each law's own desired heading psi_d",
    "mse_u": "u against each law's own desired surge u_d",
    "mse_r": "r against each law's own desired yaw rate r_d",
}
"""What each Table 1 column measures, as the sentence explaining an ordering says it."""


def others_word(names: Sequence[str]) -> str:
    """How the laws beside ``proposed`` are spoken of: ``the baselines`` when they are the
    shipped ones, ``the others`` otherwise."""
    return "the baselines" if set(names) <= set(SHIPPED) - {"proposed"} else "the others"


def _scaled(value: Any, key: str) -> str:
    """``value`` in the column's unit (x TABLE1_SCALE), three significant digits, never in
    exponent notation (``0.000177`` in an x1e-3 column, not ``1.77e-04``)."""
    if not isinstance(value, int | float) or not math.isfinite(value):
        return "-"
    scaled = value / TABLE1_SCALE[key]
    return str(np.format_float_positional(scaled, precision=3, unique=False, fractional=False,
                                          trim="-"))


def _seconds(value: float) -> str:
    """A window bound [s] as printed: to 10 ms (the last tick of a 200 s run at 1 kHz is at
    199.999 s, and its window ends with the run: 200)."""
    return f"{round(float(value), 2):g}"


def table1(comparison: Mapping[str, Any]) -> Table:
    """Table 1 as a rich table: for each controller a row of ours and a row of the paper's,
    in Table 1's scaled units."""
    runs: list[Mapping[str, Any]] = list(comparison["controllers"].values())
    window = runs[0].get("metrics", {}).get("mse_window_s") if runs else None
    caption = (f"MSE over t in [{_seconds(window[0])}, {_seconds(window[1])}] s; the paper's "
               "over a window it does not state" if window else None)
    table = Table(title=f"Table 1: {comparison['scenario']}, ours and the paper's",
                  caption=caption)
    table.add_column("controller")
    table.add_column("")
    for key in TABLE1_METRICS:
        exponent = round(math.log10(TABLE1_SCALE[key]))
        table.add_column(f"MSE_{key[4:]} x1e{exponent}\n{TABLE1_UNITS[key]}", justify="right")
    for name, run in comparison["controllers"].items():
        metrics = run["metrics"]
        paper = comparison.get("paper", {}).get(name, {})
        status = run_status(run.get("status", RunStatus.COMPLETED))
        status = "" if status == RunStatus.COMPLETED else f" ({status})"
        table.add_row(LABELS.get(name, name) + status, "ours",
                      *[_scaled(metrics.get(key), key) for key in TABLE1_METRICS])
        table.add_row("", "paper", *[_scaled(paper.get(key), key) for key in TABLE1_METRICS],
                      style="dim", end_section=True)
    return table


def inputs_table(comparison: Mapping[str, Any]) -> Table:
    """Each run's demanded and applied input extremes beside the saturation limits, and
    whether its applied inputs were clipped from its demands (read from its own extremes)."""
    limits = comparison["limits"]
    runs = comparison["controllers"]
    shipped = [n for n in runs if n in SHIPPED and n != "proposed"]
    caption = ("clipped: how long the applied inputs differed from the demanded ones, tick by "
               "tick in each law's own columns")
    if shipped and not comparison.get("saturate_baselines", True):
        caption = (f"the shipped baselines ({', '.join(LABELS.get(n, n) for n in shipped)}) "
                   "run unsaturated, as in the paper's Fig. 5 (controller.saturate_baselines: "
                   f"false); {caption}")
    table = Table(title=f"Inputs: tau_u in [{limits['tau_u_min']:g}, {limits['tau_u_max']:g}] N,"
                        f" tau_r in [{limits['tau_r_min']:g}, {limits['tau_r_max']:g}] N m",
                  caption=caption)
    for header in ("controller", "tau_u max\n[N]\ndemanded", "\n\napplied",
                   "|tau_r| max\n[N m]\ndemanded", "\n\napplied", "demanded\noutside\ns",
                   "clipped"):
        table.add_column(header, justify="left" if header == "controller" else "right")
    for name, run in runs.items():
        m = run["metrics"]

        def num(key: str, m: Mapping[str, Any] = m) -> str:
            value = m.get(key)
            return f"{value:.4g}" if isinstance(value, int | float) else "-"

        outside = (m.get("saturated_u_s") or 0.0) + (m.get("saturated_r_s") or 0.0)
        seconds = run.get("clipped_s")
        if isinstance(seconds, Mapping):   # from its own columns
            held = [f"{axis} {v:.3g} s" for axis, v in seconds.items() if v > 0.0]
            cell = f"yes: {', '.join(held)}" if held else "no"
        else:                              # an older comparison: its extremes
            was = clipped(m)
            cell = "-" if was is None else ("yes" if was else "no")
        table.add_row(LABELS.get(name, name), num("tau_u_cmd_max"), num("tau_u_max"),
                      num("tau_r_cmd_max_abs"), num("tau_r_max_abs"), f"{outside:.3g}", cell)
    return table
