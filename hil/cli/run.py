"""``hil run CONFIG``: simulate a config without devices, or run a bench config in real time."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from typing import Any

from rich.console import Console
from rich.table import Table

from hil.cli.common import add_config, add_run_flags, cli_overrides, load, out_dir, progress
from hil.cli.scope import add_web_flags, live_page, web_access
from hil.config.checks import validate
from hil.config.loader import to_data
from hil.data.rundir import RunStatus, read_metrics
from hil.errors import ConfigError, ControllerError

SUMMARY_METRICS = (
    ("ticks", ""), ("duration_s", "s"), ("mse_window_s", "s"), ("mse_p", "m^2"),
    ("mse_a", "rad^2"), ("mse_u", "m^2/s^2"), ("mse_r", "rad^2/s^2"), ("rms_y_e", "m"),
    ("tau_u_min", "N"), ("tau_u_max", "N"), ("tau_r_max_abs", "N m"), ("tau_u_cmd_max", "N"),
    ("tau_r_cmd_max_abs", "N m"), ("saturated_u_s", "s"), ("saturated_r_s", "s"),
    ("ticks_per_s", "1/s"))
"""The metrics ``hil run`` prints, with their units (all of them: metrics.json)."""


def window_note(metrics: Mapping[str, Any], say: Callable[..., None]) -> None:
    """Say which window the MSEs of ``metrics`` cover when it is not the configured one."""
    reason = metrics.get("mse_window_reason")
    if reason and reason != "the configured window":
        say(f"MSEs over {reason}", markup=False)


def _metrics_table(metrics: dict[str, Any]) -> Table:
    table = Table(title=f"{metrics.get('controller', '?')}: {metrics.get('status', '?')}",
                  show_header=False)
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for key, unit in SUMMARY_METRICS:
        if key in metrics:
            value = metrics[key]
            if isinstance(value, float):
                text = f"{value:.4g}"
            elif isinstance(value, list | tuple):
                text = ", ".join(f"{v:g}" for v in value)
            else:
                text = str(value)
            table.add_row(key, text, unit)
    return table


def cmd_run(args: argparse.Namespace) -> int:
    """``hil run``: simulate without devices, or hand a bench config to the bench runner."""
    page = web_access(args) if args.web else None   # before anything: a host, a token
    config = load(args, cli_overrides(args))
    faults = validate(config, args.fault)  # every config mistake stops here, before anything
    if page is not None and not config.has_devices:
        raise ConfigError("--web", "given with a bench config (with devices:): a simulation "
                          "runs faster than real time, hil report draws it")
    if config.has_devices:
        from hil.bench.runner import RunOptions, run_bench

        return run_bench(config, RunOptions(
            out=args.out, no_live=args.no_live, no_figures=args.no_figures, faults=faults,
            live_page=live_page(page) if page is not None else None))
    from hil.controllers import diagnostic_docs
    from hil.data.report import RunData, draw_figures
    from hil.sim.run import run_to_dir

    console, err_console = Console(), Console(stderr=True)
    run_dir = out_dir(args, config.name)   # named once, when written ("wrote ...")
    if config.faults:
        err_console.print("note: faults: are applied only on a bench run (with devices)")
    with progress(err_console) as make:
        result = run_to_dir(config, run_dir, make(config.scenario.controller.name))
    metrics = read_metrics(run_dir)
    if not args.no_figures:
        columns = {name: result[name] for name in result.columns}
        name = config.scenario.controller.name
        draw_figures([RunData(name, columns, metrics, to_data(config), result.units,
                              diagnostic_docs(name))], run_dir)
    console.print(_metrics_table(metrics))
    window_note(metrics, console.print)
    console.print(f"wrote {run_dir}", markup=False, soft_wrap=True)
    if result.status == RunStatus.FAULTED:
        raise ControllerError(result.reason)
    return 0 if result.status == RunStatus.COMPLETED else 1


def add_parser(sub: Any) -> None:
    """Add ``run`` to the sub-parsers ``sub``."""
    run = sub.add_parser("run", help="run a config: simulation, or the bench if it has devices")
    add_config(run)
    run.add_argument("--out", metavar="DIR", help="run directory (default runs/<time>-<name>)")
    add_run_flags(run)
    run.add_argument("--no-live", action="store_true", help="no live dashboard (bench runs)")
    run.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    run.add_argument("--web", action="store_true",
                     help="serve a live scope of the bench run in a browser (prints its URL; "
                          "pip install 'hil[web]')")
    add_web_flags(run)
    run.set_defaults(handler=cmd_run)
