"""Runs on a pool of spawned worker processes (``hil compare``, ``hil.compare``), each handed
out only when a worker is free, and stopped in order on Ctrl-C.

Ctrl-C is the parent's to act on: while :func:`run_in_pool` waits, SIGINT sets a flag instead of
raising where it lands (a KeyboardInterrupt raised inside concurrent.futures' own locking, in
``wait`` or ``submit``, can leave a future's lock held, and the pool's shutdown then waits for
ever: a CI run here saw ``hil compare`` hang after a Ctrl-C once in nine). The workers ignore
SIGINT (Ctrl-C in a terminal reaches the whole process group); on the flag the parent hands
out no more runs and sends each worker :data:`STOP_SIGNAL` once (a worker still starting, as
soon as it has told its pid). That signal too only sets a flag, which keeps the worker from
starting another run and which the run polls at a point of its own choosing: its progress
callback, :func:`raise_if_stopped`, raises KeyboardInterrupt there (the run closes its files
and says ``interrupted``; raised from the signal handler, it could land inside the progress
queue's own lock in the same way). Once every run handed out has ended, :func:`run_in_pool`
raises KeyboardInterrupt. A SIGINT sent to the parent alone stops the runs the same way.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import signal
from collections.abc import Callable, Mapping
from types import FrameType
from typing import Any

STOP_SIGNAL = signal.SIGUSR1
"""What the parent sends a worker to interrupt its run."""

WAIT_S = 0.05
"""How often the parent looks at the stop flag and calls its ``every`` callback [s]."""

_stopping = False
"""In a worker: whether :data:`STOP_SIGNAL` came (no run starts after it, and the one going
ends at its next :func:`raise_if_stopped`)."""


def _start_worker(pids: Any, initializer: Callable[..., None] | None,
                  initargs: tuple[Any, ...]) -> None:
    """A worker's initializer: SIGINT ignored, :data:`STOP_SIGNAL` handled, its pid told to
    the parent, then the caller's own initializer."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(STOP_SIGNAL, _note_the_stop)
    pids.put(os.getpid())
    if initializer is not None:
        initializer(*initargs)


def _note_the_stop(signum: int, frame: FrameType | None) -> None:
    global _stopping
    _stopping = True


def raise_if_stopped(fraction: float = 0.0) -> None:
    """KeyboardInterrupt when this worker was told to stop (in any other process: never); a
    run's progress callback (``fraction`` is not used)."""
    if _stopping:
        raise KeyboardInterrupt


def _call(fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    """One run in a worker, refused once :data:`STOP_SIGNAL` came."""
    raise_if_stopped()
    return fn(*args)


def run_in_pool(calls: Mapping[str, tuple[Callable[..., Any], tuple[Any, ...]]], workers: int,
                initializer: Callable[..., None] | None = None,
                initargs: tuple[Any, ...] = (),
                every: Callable[[], None] | None = None) -> dict[str, Any]:
    """``fn(*args)`` of each of ``calls`` (by name) on ``workers`` spawned processes, each
    handed out when a worker is free, their results by name in the order given; a call's
    exception is raised here. A ``fn`` that is to stop on Ctrl-C calls
    :func:`raise_if_stopped` now and then (a run: from its progress callback).
    ``initializer(*initargs)`` runs in each worker as it starts, ``every()`` here about every
    :data:`WAIT_S` while the runs go and once after. On Ctrl-C: the module's docstring."""
    context = multiprocessing.get_context("spawn")
    pids = context.SimpleQueue()
    stop: list[bool] = []   # appended to by the SIGINT handler (no lock taken in a handler)
    previous = _catch_sigint(stop)
    todo = list(calls.items())
    futures: dict[concurrent.futures.Future[Any], str] = {}   # in the order of ``calls``
    try:
        with concurrent.futures.ProcessPoolExecutor(
                workers, mp_context=context, initializer=_start_worker,
                initargs=(pids, initializer, initargs)) as pool:
            pending: set[concurrent.futures.Future[Any]] = set()
            while todo or pending:
                if stop:
                    todo.clear()
                    _stop_workers(pids)
                while todo and len(pending) < workers:
                    name, (fn, args) = todo.pop(0)
                    future = pool.submit(_call, fn, args)
                    futures[future] = name
                    pending.add(future)
                _, pending = concurrent.futures.wait(
                    pending, timeout=WAIT_S, return_when=concurrent.futures.FIRST_COMPLETED)
                if every is not None:
                    every()
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if every is not None:
        every()   # the workers have exited: whatever they reported is in
    if stop:
        raise KeyboardInterrupt
    return {name: future.result() for future, name in futures.items()}


def _catch_sigint(stop: list[bool]) -> Any:
    """SIGINT appends to ``stop`` (the previous handler is returned); None, leaving signals
    alone, outside the main thread."""
    try:
        return signal.signal(signal.SIGINT, lambda signum, frame: stop.append(True))
    except ValueError:   # not the main thread
        return None


def _stop_workers(pids: Any) -> None:
    """Send :data:`STOP_SIGNAL` to each worker that has told its pid since the last call (each
    tells it once, as it starts)."""
    while not pids.empty():
        with contextlib.suppress(ProcessLookupError):   # it has ended
            os.kill(pids.get(), STOP_SIGNAL)
