"""The ``hil`` command line: run, scope, view, compare, check, report, export, emulate, probe,
sweep, excite, identify, replay.

Every command that takes a CONFIG accepts ``--set KEY=VALUE`` (repeatable). A mistake the user
can make ends as one sentence on stderr and the error's exit code (config 2, device 3, safety
stop 4), never a traceback; Ctrl-C ends with 130 (SIGTERM with 143) after the files are closed.

One module per command (``hil/cli/run.py`` ... ``hil/cli/sweep.py``: its ``add_parser`` and
its handler, which imports what the command runs when it runs, so that ``hil --help`` stays
fast) and :mod:`hil.cli.common` for what they share.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from hil.cli import (
    check,
    compare,
    emulate,
    excite,
    export,
    identify,
    probe,
    replay,
    report,
    run,
    schema,
    scope,
    sweep,
    view,
)
from hil.cli.common import error, import_working_directory, installed_version, run_handler

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hil`` and its sub-commands."""
    parser = argparse.ArgumentParser(
        prog="hil", description="Hardware-in-the-loop bench for AUV path following.")
    parser.add_argument("--version", action="version", version=f"hil {installed_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in (run, scope, view, compare, check, schema, report, export, emulate, probe,
                    sweep, excite, identify, replay):
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hil`` console script (and ``python -m hil``); returns the exit
    code. The working directory is on the import path for ``controller.name``
    (:func:`~hil.cli.common.import_working_directory`)."""
    args = build_parser().parse_args(argv)
    note = import_working_directory()
    if note:
        error(note)
    return run_handler(args)
