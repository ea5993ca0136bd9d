"""``hil scope RUN_DIR``: the live scope of a bench run already going, attached read-only
through its run directory; and the flags and the page ``hil run --web`` shares with it."""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.config.loader import load_config
from hil.data.rundir import EVENTS_FILE
from hil.errors import ConfigError
from hil.web.access import Access, WebNotInstalled, access

if TYPE_CHECKING:
    from hil.bench.supervisor import Supervisor
    from hil.web.server import ScopeServer

ATTACH_TIMEOUT_S = 60.0
"""How long ``hil scope`` waits for the run's ``started`` event [s]."""

LINGER_S = 3.0
"""How long ``hil scope`` keeps serving after the run finished, for the page to show it [s]."""


def add_web_flags(parser: argparse.ArgumentParser) -> None:
    """``--host``, ``--port``, ``--token``: where the scope serves and who may stop the run."""
    parser.add_argument("--host", metavar="ADDR",
                        help="interface the page is served on (default 127.0.0.1; another "
                             "one needs --token)")
    parser.add_argument("--port", metavar="N", type=int,
                        help="TCP port of the page (default 5006; 0: any free port)")
    parser.add_argument("--token", metavar="TOKEN",
                        help="the page's token (default a random one; the printed URL "
                             "carries it): it holds the Stop button")


def web_access(args: argparse.Namespace) -> Access:
    """The scope's access from the flags (a host other than loopback without a token: exit 2)."""
    return access(args.host, args.port, args.token)


def _server_class(what: str) -> type[ScopeServer]:
    try:
        from hil.web.server import ScopeServer
    except ImportError as err:
        raise WebNotInstalled(what, err.name or "bokeh") from None
    return ScopeServer


def say_url(server: ScopeServer) -> None:
    """Print the page's address (with its token) on stdout, at once."""
    sys.stdout.write(f"live scope: {server.url}\n")
    sys.stdout.flush()


def live_page(page: Access) -> Any:
    """``hil run --web``'s :data:`hil.bench.runner.LivePage`: the scope of the run, served from
    this process; its Stop button interrupts the supervisor as Ctrl-C does."""
    server_class = _server_class("hil run --web")
    from hil.web.feed import Feed

    @contextlib.contextmanager
    def serve(run_dir: Path, supervisor: Supervisor) -> Iterator[None]:
        feed = Feed(run_dir, supervisor.config, extras=lambda: supervisor.last_snapshot,
                    stop=lambda: supervisor.interrupt(
                        "stopped from the live scope (its Stop button)"))
        server = server_class(feed, page)
        try:
            server.start()
        except OSError as err:
            raise ConfigError("--port", f"a port free on {page.host} ({err})",
                              page.port) from None
        say_url(server)
        try:
            yield
        finally:
            server.stop()

    return serve


def cmd_scope(args: argparse.Namespace) -> int:
    """``hil scope RUN_DIR``: serve the live scope of the run writing RUN_DIR until it ends."""
    page = web_access(args)
    run_dir = Path(args.run_dir)
    config_file = run_dir / "config.yaml"
    if not config_file.is_file() or not (run_dir / EVENTS_FILE).is_file():
        raise ConfigError("RUN_DIR", "the run directory of a bench run (config.yaml and "
                          "events.jsonl)", str(run_dir))
    if (run_dir / "metrics.json").is_file():
        raise ConfigError("RUN_DIR", "a bench run still going (its metrics.json says it "
                          "has ended: hil report shows it)", str(run_dir))
    config = load_config(config_file)
    if not config.has_devices:
        raise ConfigError("RUN_DIR", "a bench run (its config has no devices:)", str(run_dir))
    server_class = _server_class("hil scope")
    from hil.web.feed import Feed

    feed = Feed(run_dir, config)
    with server_class(feed, page) as server:
        say_url(server)
        deadline = time.monotonic() + ATTACH_TIMEOUT_S
        while feed.started is None and time.monotonic() < deadline:
            time.sleep(0.1)   # the server's loop polls the feed; waiting for the start
        if feed.started is None:
            raise ConfigError("RUN_DIR", f"a bench run that starts within "
                              f"{ATTACH_TIMEOUT_S:g} s (no started event)", str(run_dir))
        while not feed.finished:
            time.sleep(0.1)   # serving until the run's finished event
        time.sleep(LINGER_S)  # the page shows how it ended
    return 0


def add_parser(sub: Any) -> None:
    """Add ``scope`` to the sub-parsers ``sub``."""
    scope = sub.add_parser("scope", help="the live scope of a bench run already going, "
                                         "read-only, in a browser")
    scope.add_argument("run_dir", metavar="RUN_DIR", help="the run directory of a bench run")
    add_web_flags(scope)
    scope.set_defaults(handler=cmd_scope)
