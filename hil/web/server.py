"""The pages' server (:class:`PageServer`): Bokeh's server on its own thread and Tornado
loop, bound to the :class:`~hil.web.access.Access`'s host and port, accepting websockets only
from its own origin. The live scope (:class:`ScopeServer`) polls its
:class:`~hil.web.feed.Feed` ten times a second and serves one :class:`~hil.web.page.Scope` per
browser session; ``hil view`` serves :func:`hil.web.views.view_document`.

``POST /stop?token=TOKEN`` asks the run to stop, as the page's Stop button does (Ctrl-C's
orderly stop: the actuators safe first); without the token it is refused with 403.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
import threading
from collections.abc import Callable, Sequence
from typing import Any, Self

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.document import Document
from bokeh.server.server import Server
from tornado.ioloop import IOLoop, PeriodicCallback
from tornado.web import RequestHandler

from hil.web.access import Access
from hil.web.feed import Feed
from hil.web.page import TOKEN_ARG, UPDATE_MS, Scope

START_TIMEOUT_S = 15.0
"""How long the server may take to listen [s]."""

STOP_PATH = "/stop"


class StopHandler(RequestHandler):
    """``POST /stop?token=TOKEN``: the run's orderly stop, only with the token."""

    def initialize(self, feed: Feed, access: Access) -> None:
        self.feed, self.access = feed, access

    def post(self) -> None:
        if self.feed.stop is None:
            self.set_status(405)
            self.finish("this scope is read-only: it cannot stop the run\n")
        elif not self.access.holds_token(self.get_argument(TOKEN_ARG, None)):
            self.set_status(403)
            self.finish("refused: a stop request must carry the run's token\n")
        else:
            self.feed.stop()
            self.finish("stopping: actuators safe first\n")


def free_port(host: str) -> int:
    """A TCP port free on ``host`` now (for ``--port 0``)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


class PageServer:
    """Bokeh's server for the documents ``make(doc)`` builds, at ``access``, on a thread and a
    Tornado loop of its own; ``poll()`` (if given) runs on that loop every ``UPDATE_MS``.
    :meth:`start` returns once it listens (an ``OSError`` when it cannot), :meth:`stop` ends
    it and its thread."""

    def __init__(self, make: Callable[[Document], None], access: Access,
                 extra_patterns: Sequence[tuple[str, type, dict[str, Any]]] = (),
                 poll: Callable[[], None] | None = None) -> None:
        self.make, self.access = make, access
        self.extra_patterns = list(extra_patterns)
        self.poll = poll
        self.port = access.port
        self._loop: IOLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None

    @property
    def url(self) -> str:
        """The page's address, with the token."""
        return self.access.url(self.port)

    def start(self) -> Self:
        """Listen, on a thread of its own; returns self."""
        self.port = self.access.port or free_port(self.access.host)
        for name in ("bokeh", "tornado"):   # the server's own log lines stay out of the run's
            logging.getLogger(name).setLevel(logging.ERROR)
        self._thread = threading.Thread(target=self._serve, name="hil-page", daemon=True)
        self._thread.start()
        if not self._ready.wait(START_TIMEOUT_S):
            raise OSError(f"the page did not listen on {self.access.host}:{self.port} within "
                          f"{START_TIMEOUT_S:g} s")
        if self._error is not None:
            self._thread.join()
            raise OSError(f"cannot serve on {self.access.host}:{self.port} ({self._error})")
        return self

    def _serve(self) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        io_loop = IOLoop.current()
        server: Any = None
        try:
            try:
                server = Server(
                    {"/": Application(FunctionHandler(self.make))}, io_loop=io_loop,
                    address=self.access.host, port=self.port,
                    allow_websocket_origin=self.access.origins(self.port),
                    extra_patterns=self.extra_patterns)
                server.start()
            except (OSError, RuntimeError) as err:
                self._error = err
                return
            poll = PeriodicCallback(self.poll, UPDATE_MS) if self.poll is not None else None
            if poll is not None:
                poll.start()
            self._loop = io_loop
            self._ready.set()
            io_loop.start()
            if poll is not None:
                poll.stop()
        finally:
            if server is not None:
                with contextlib.suppress(Exception):
                    server.stop()
                    server.unlisten()
            self._ready.set()
            with contextlib.suppress(Exception):
                io_loop.close(all_fds=True)
            loop.close()

    def stop(self) -> None:
        """Stop serving and join the thread (idempotent)."""
        if self._loop is not None:
            with contextlib.suppress(RuntimeError):
                self._loop.add_callback(self._loop.stop)
            self._loop = None
        if self._thread is not None:
            self._thread.join(START_TIMEOUT_S)
            self._thread = None

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class ScopeServer(PageServer):
    """The live scope of ``feed`` (module docstring), with its ``/stop``."""

    def __init__(self, feed: Feed, access: Access) -> None:
        super().__init__(lambda doc: self._session(doc), access,
                         [(STOP_PATH, StopHandler, {"feed": feed, "access": access})],
                         poll=feed.refresh)
        self.feed = feed

    def _session(self, doc: Document) -> None:
        Scope(doc, self.feed, self.access)

    def stop(self) -> None:
        """Stop serving, then unmap the run's shared memory."""
        super().stop()
        self.feed.close()


__all__ = ["STOP_PATH", "PageServer", "ScopeServer"]
