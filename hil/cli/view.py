"""``hil view DIR``: a run, a comparison or a campaign directory in the browser (a Bokeh
server page on 127.0.0.1 by default), until Ctrl-C."""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any

from hil.cli.scope import add_web_flags, web_access
from hil.web.access import WebNotInstalled


def cmd_view(args: argparse.Namespace) -> int:
    """``hil view DIR``: serve the interactive view of DIR; prints its URL."""
    page = web_access(args)
    try:
        from hil.web.server import PageServer
        from hil.web.views import kind_of, view_document
    except ImportError as err:
        raise WebNotInstalled("hil view", err.name or "bokeh") from None
    directory = Path(args.dir)
    kind = kind_of(directory)   # a directory of none of the three kinds: exit 2
    with PageServer(partial(view_document, directory=directory, access=page), page) as server:
        sys.stdout.write(f"{kind} view: {server.url}\n")
        sys.stdout.flush()
        while True:
            time.sleep(0.5)   # serving until Ctrl-C (130) or SIGTERM (143)


def add_parser(sub: Any) -> None:
    """Add ``view`` to the sub-parsers ``sub``."""
    view = sub.add_parser("view", help="a run, comparison or campaign directory in the "
                                       "browser (interactive figures, sortable tables)")
    view.add_argument("dir", metavar="DIR", help="a run, comparison or campaign directory")
    add_web_flags(view)
    view.set_defaults(handler=cmd_view)
