"""What every bench child process (plant, controller) does first, and how it is started."""

from __future__ import annotations

import functools
import importlib.metadata as metadata
import multiprocessing as mp
import signal
from multiprocessing import forkserver
from multiprocessing.context import ForkServerContext
from types import FrameType

from hil.realtime.clock import die_with_parent

CHILD_MODULES = ("hil.bench.forkserver_preload", "hil.bench.plant_process",
                 "hil.bench.controller_process", "hil.cli")
"""What the fork server imports once, before it forks any child: the children's own modules
(and so numpy, the plant, the drivers' interfaces), so that a child starts in tens of
milliseconds instead of an interpreter's start and its imports; and ``hil.cli``, which a child
of the ``hil`` command imports again when multiprocessing re-runs that script in it. The
first one makes the server's children start with Ctrl-C ignored (see
:mod:`hil.bench.forkserver_preload`). :func:`preloaded_modules` adds the shipped plug-ins."""

SHIPPED_GROUPS = ("hil.controllers", "hil.devices", "hil.actuators")
"""The entry-point groups whose modules a bench child imports while it starts (its controller,
its devices' drivers, its actuator kinds): those that hil itself registers are preloaded too
(the controllers pull in scipy, the drivers python-snap7 and pyserial: ~0.4 s a run when each
child imported them itself). Another package's plug-ins are not: a server that failed to
import one would fail every run; they are imported in the child, as before."""

DISTRIBUTION = "hil"
"""The distribution whose entry points are the shipped ones (pyproject.toml's name)."""


@functools.cache
def preloaded_modules() -> tuple[str, ...]:
    """:data:`CHILD_MODULES`, then the modules of the entry points that :data:`DISTRIBUTION`
    registers in :data:`SHIPPED_GROUPS`, in order, each once."""
    shipped = (entry.module for group in SHIPPED_GROUPS
               for entry in metadata.entry_points(group=group)
               if entry.dist is not None and entry.dist.name == DISTRIBUTION)
    return tuple(dict.fromkeys((*CHILD_MODULES, *shipped)))


def child_context() -> ForkServerContext:
    """The start method of the bench's children: multiprocessing's fork server, with
    :func:`preloaded_modules` preloaded. Forked from the server (a single-threaded process that
    holds nothing of the run), never from the supervisor with its threads; one server per
    process that starts runs, started with the first run (or by :func:`start_fork_server`)
    and ending with that process."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(preloaded_modules()))
    return ctx


def start_fork_server() -> None:
    """Start the fork server now rather than with the first run (a process that counts its
    children, as the test suite does, sees it from the start)."""
    child_context()
    forkserver.ensure_running()


def enter_child(supervisor_pid: int) -> list[int] | None:
    """Ignore Ctrl-C (the supervisor decides when the bench stops), record SIGTERM in the
    returned list (the loop polls it and ends in order), and have the kernel send SIGTERM when
    the supervisor dies. Returns None if the supervisor is already gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    terminated: list[int] = []

    def on_term(signum: int, frame: FrameType | None) -> None:
        terminated.append(signum)

    signal.signal(signal.SIGTERM, on_term)
    if not die_with_parent(signal.SIGTERM, supervisor_pid):
        return None
    return terminated
