"""``hil sweep CONFIG``: the campaign sub-command, its arguments and what it prints.

``hil sweep CONFIG [--out DIR] [--grid KEY=a,b,c] [--monte-carlo N --vary KEY=DIST]
[--controllers a,b] [--seed S] [--workers N] [--scheduler tcp://HOST:8786]`` runs the campaign
of the config's ``campaign:`` section with the flags applied (:mod:`hil.campaign.sweep`), with a
progress bar over points; then prints the summary table and writes the figures. Exit code 0
when every point ended ``completed``, 1 when some diverged or failed, 130 on Ctrl-C (the finished
points and their summary are kept; running the same command again resumes).
"""

from __future__ import annotations

import argparse
from typing import Any

from rich.console import Console
from rich.measure import Measurement
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from hil.cli.common import add_config, cli_overrides, load, out_dir
from hil.errors import ConfigError


def _controllers(text: str) -> list[str]:
    """``a,b`` as names (each checked as campaign.controllers.N by the campaign's spec)."""
    return [n.strip() for n in text.split(",") if n.strip()]


def add_parser(sub: Any) -> None:
    """Add ``sweep`` to the sub-parsers ``sub``."""
    sweep = sub.add_parser("sweep", help="a campaign: parameter grid and Monte Carlo draws")
    add_config(sweep)
    sweep.add_argument("--out", metavar="DIR",
                       help="campaign directory (default runs/<time>-<name>-sweep); an "
                            "existing one is resumed")
    sweep.add_argument("--grid", metavar="KEY=a,b,c", action="append", default=[],
                       help="a grid axis: a dotted key and its values; repeatable")
    sweep.add_argument("--monte-carlo", metavar="N", type=int,
                       help="Monte Carlo draws per grid cell")
    sweep.add_argument("--vary", metavar="KEY=DIST", action="append", default=[],
                       help="what each draw samples: uniform(a,b), normal(mu,sigma), "
                            "choice(a,b,...); repeatable")
    sweep.add_argument("--controllers", metavar="A,B", type=_controllers,
                       help="the controllers as an axis (comma-separated)")
    sweep.add_argument("--seed", type=int, help="the campaign's seed")
    sweep.add_argument("--workers", metavar="N", type=int,
                       help="dask workers (default one per core; 1: in this process)")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="an existing dask scheduler (tcp://HOST:8786)")
    sweep.add_argument("--dashboard", action="store_true", default=None,
                       help="serve dask's dashboard of the embedded cluster on 127.0.0.1 "
                       "and print its address")
    sweep.add_argument("--duration", metavar="S", type=float, help="simulated duration [s]")
    sweep.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    sweep.set_defaults(handler=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``hil sweep``: run (or resume) a campaign and print its summary."""
    from hil.campaign.figures import draw_campaign_figures
    from hil.campaign.points import axes
    from hil.campaign.summary import SUMMARY_CSV, SUMMARY_PARQUET
    from hil.campaign.sweep import (
        CAMPAIGN_FILE,
        campaign_of,
        check_campaign,
        point_dir,
        run_campaign,
    )

    config = load(args, cli_overrides(args))
    for flag, value in (("--monte-carlo", args.monte_carlo), ("--workers", args.workers),
                        ("--seed", args.seed)):
        if value is not None and value < 0:
            raise ConfigError(flag, "a whole number >= 0", value, config.file)
    spec = campaign_of(config, args.grid, args.vary, args.monte_carlo, args.controllers,
                       args.seed, args.workers, args.scheduler, args.dashboard)
    check_campaign(config, spec)  # a mistake stops here, before a directory is made
    console, err_console = Console(), Console(stderr=True)
    target = out_dir(args, f"{config.name}-sweep")
    err_console.print(f"campaign directory: {target}", markup=False)
    columns = (TextColumn("points"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=err_console) as bar:
        task = bar.add_task("points", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        def dashboard(address: str) -> None:
            err_console.print(f"dask dashboard: {address}", markup=False)

        result = run_campaign(config, spec, target, progress, dashboard)
    if result.resumed:
        err_console.print(f"resumed: {result.resumed} point(s) already finished, "
                          f"ran {result.ran}", markup=False)
    console.print(fitting_table(console, result.rows, result.params, config.name))
    for row in result.failed:
        err_console.print(f"point {row['name']}: {row['status']}: {row['error']}",
                          markup=False)
    points_dir = point_dir(target, result.points[0]).parent if result.points else target
    written = [target / CAMPAIGN_FILE, points_dir, target / SUMMARY_PARQUET,
               target / SUMMARY_CSV]
    if not args.no_figures:
        written += draw_campaign_figures(result.rows, axes(spec), list(spec.vary), target,
                                         config.name)
    for path in written:
        suffix = f" ({len(result.points)} run directories)" if path == points_dir else ""
        console.print(f"wrote {path}{suffix}", markup=False, soft_wrap=True)
    return 1 if result.failed else 0


def fitting_table(console: Console, rows: list[dict[str, Any]], params: list[str],
                  title: str) -> Table:
    """The summary table with as many of its metrics as fit ``console``'s width without a
    cell wrapping (the swept keys and the status always; at least the first metric); the
    caption names the files that hold every metric."""
    from hil.campaign.summary import SUMMARY_CSV, TABLE_METRICS, summary_table

    for count in range(len(TABLE_METRICS), 0, -1):
        shown = TABLE_METRICS[:count]
        rest = len(TABLE_METRICS) - count
        caption = (f"every metric of every point: {SUMMARY_CSV}"
                   + (f" ({rest} more than here)" if rest else ""))
        table = summary_table(rows, params, title, shown, caption)
        natural = Measurement.get(console, console.options.update_width(10_000), table)
        if natural.maximum <= console.width:
            return table
    return table
