"""``hil export RUN_DIR [--csv] [--tdms] [--mcap]``: a run's tick table in other formats, each
file beside its ``ticks.parquet``: CSV (the default), TDMS (LabVIEW, DIAdem, VeriStand) and MCAP
(Foxglove, PlotJuggler); the last two need the ``export`` extra (:mod:`hil.data.export_formats`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hil.data.rundir import TICKS_FILE, TICKS_PARQUET
from hil.errors import ConfigError


def _first_sentence(err: Exception) -> str:
    text = (err.strerror if isinstance(err, OSError) and err.strerror else str(err)).strip()
    return text.split(". ")[0].rstrip(".")


def cmd_export(args: argparse.Namespace) -> int:
    """``hil export RUN_DIR``: write each format asked for (``ticks.csv`` when none is) from a
    run's ``ticks.parquet``; one line per file, the path written."""
    from hil.data.export_formats import FORMATS, read_run_table, require
    from hil.data.parquet_ticks import TICKS_CSV, count_parquet_rows, export_csv

    run_dir = Path(args.run_dir)
    table_path = run_dir / TICKS_PARQUET
    if not run_dir.is_dir():
        raise ConfigError("RUN_DIR", "a run directory holding ticks.parquet", str(run_dir))
    if not table_path.is_file():
        older = " (it holds only ticks.csv, from before ticks.parquet)" if (
            run_dir / TICKS_FILE).is_file() else ""
        raise ConfigError("RUN_DIR", f"a run directory holding {TICKS_PARQUET}{older}",
                          str(run_dir))
    formats = [name for name in FORMATS if getattr(args, name)]
    for name in formats:
        require(name)   # before anything is written
    try:
        count_parquet_rows(table_path)   # its footer: a Parquet file, written to the end
        if formats:
            table = read_run_table(run_dir)
    except (OSError, ValueError) as err:  # unreadable, not Parquet (ArrowInvalid), no 't'
        raise ConfigError("RUN_DIR", f"a run directory whose {TICKS_PARQUET} is a readable "
                          f"tick table ({_first_sentence(err)})", str(run_dir)) from None
    out = run_dir / TICKS_CSV
    try:
        if args.csv or not formats:
            print(f"wrote {export_csv(run_dir)}")
        for name in formats:
            file_name, write = FORMATS[name]
            out = run_dir / file_name
            print(f"wrote {write(table, out)}")
    except OSError as err:
        raise ConfigError("output", f"a file hil can write ({_first_sentence(err)})",
                          str(out)) from None
    return 0


def add_parser(sub: Any) -> None:
    """Add ``export`` to the sub-parsers ``sub``."""
    export = sub.add_parser("export", help="write a run's tick table in other formats")
    export.add_argument("run_dir", metavar="RUN_DIR", help="a run directory")
    export.add_argument("--csv", action="store_true",
                        help="write ticks.csv beside ticks.parquet (the default when no "
                             "format is given)")
    export.add_argument("--tdms", action="store_true",
                        help="write ticks.tdms (LabVIEW, DIAdem, VeriStand): a group for the "
                             "vehicle and one per actuator, each channel's unit in its "
                             "unit_string (needs pip install 'hil[export]')")
    export.add_argument("--mcap", action="store_true",
                        help="write ticks.mcap (Foxglove, PlotJuggler): a JSON channel for "
                             "the vehicle and one per actuator, a message per tick at its "
                             "time (needs pip install 'hil[export]')")
    export.set_defaults(handler=cmd_export)
