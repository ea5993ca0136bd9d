"""``hil report RUN_DIR``: (re)draw the figures of a run, a comparison or a campaign from its
files, rebuilding the metrics of a killed run."""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path
from typing import Any

from hil.data.rundir import METRICS_FILE, TICKS_FILE, TICKS_PARQUET, ticks_path
from hil.errors import ConfigError
from hil.web.access import WebNotInstalled


def cmd_report(args: argparse.Namespace) -> int:
    """``hil report``: redraw the figures of a run directory, or the overlaid figures of a
    comparison directory, or the figures of a campaign, from its files; a run directory
    without ``metrics.json`` (its process was killed) gets one rebuilt from its ticks, with
    status ``lost``."""
    from hil.bench.rebuild import rebuild_metrics
    from hil.data.report import redraw
    from hil.sim.compare import COMPARISON_FILE, redraw_comparison

    run_dir = Path(args.run_dir)
    if args.html:
        return _html(run_dir)
    written: list[Path] = []
    if (run_dir / COMPARISON_FILE).is_file():
        written += redraw_comparison(run_dir)  # one run's own: hil report RUN_DIR/NAME
    elif (run_dir / "campaign.json").is_file():  # hil sweep's: one point's is under points/
        from hil.campaign.sweep import redraw as redraw_campaign

        written += redraw_campaign(run_dir)
    elif ticks_path(run_dir).is_file():
        if not (run_dir / METRICS_FILE).is_file():  # its hil process was killed
            metrics = rebuild_metrics(run_dir)
            print(f"{run_dir / METRICS_FILE}: rebuilt from the ticks on disk "
                  f"({metrics['ticks']} ticks), status {metrics['status']}")
        written += redraw(run_dir)
        bench_figures = _optional("hil.data.bench_figures")
        if bench_figures is not None:
            written += bench_figures.draw_bench_figures(run_dir)
    else:
        raise ConfigError("RUN_DIR", f"a run directory holding {TICKS_PARQUET}, {TICKS_FILE} or "
                          f"{COMPARISON_FILE}", str(run_dir))
    for path in written:
        print(path)
    return 0


HTML_FILE = "report.html"
"""``hil report DIR --html``'s file, in DIR."""


def _html(directory: Path) -> int:
    """``hil report DIR --html``: one self-contained HTML file of DIR's interactive view."""
    try:
        from hil.web.views import write_html
    except ImportError as err:
        raise WebNotInstalled("hil report --html", err.name or "bokeh") from None
    print(write_html(directory, directory / HTML_FILE))
    return 0


def _optional(module: str) -> Any:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError:
        return None


def add_parser(sub: Any) -> None:
    """Add ``report`` to the sub-parsers ``sub``."""
    report = sub.add_parser("report", help="(re)draw the figures of a run directory (and "
                            "rebuild the metrics of a killed run)")
    report.add_argument("run_dir", metavar="RUN_DIR", help="a run or comparison directory")
    report.add_argument("--html", action="store_true",
                        help=f"write {HTML_FILE}: the interactive figures in one self-contained "
                             "file that opens with no network (pip install 'hil[web]')")
    report.set_defaults(handler=cmd_report)
