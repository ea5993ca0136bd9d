"""A pause witness: a small process beside a real-time run that wakes every millisecond and
records each wake that comes late, i.e. each stretch in which the host ran none of it (the VM
paused, or every CPU was busy). Overruns of the run that fall in such a stretch are the host's,
not the bench's: :func:`classify_overruns` tells them apart.

Timestamps are ``time.monotonic()`` (CLOCK_MONOTONIC), comparable across processes. The
witness sleeps between wakes (it costs a few percent of one core, not a spinning core). Keep it
off the controller's CPU (``cpus=cpus_other_than(controller_cpu)``): a wake every millisecond on
the CPU the controller spins on delays the controller's own wakes. A VM pause stops every vCPU,
so the witness sees it from any CPU; what it cannot see from another CPU is the host taking the
controller's vCPU alone.

    with PauseWitness() as witness:
        run_the_bench()
    pauses = witness.pauses      # [(start [s, monotonic], length [s]), ...]

While it watches it can also publish what it sees (``publish=``, the name of a
:class:`~hil.realtime.shm.SeqlockBlock` of :data:`PAUSE_RECORD`, which the caller creates):
the count and total of the pauses so far and the last :data:`RECENT` of them, so that a
real-time loop can tell a pause of the whole host from its own stall as they happen
(:class:`HostPauses` reads it).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import time
from array import array
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from types import TracebackType
from typing import TYPE_CHECKING

from hil.realtime.clock import die_with_parent
from hil.realtime.shm import SeqlockBlock
from hil.tick import Layout

if TYPE_CHECKING:
    from multiprocessing.context import ForkServerContext, SpawnContext

MAX_PAUSES = 100_000
"""The witness keeps at most this many pauses (the first ones)."""

START_TIMEOUT_S = 30.0
"""How long :meth:`PauseWitness.start` waits for the child to be watching [s]."""

ENDED_WAIT_S = 1.0
"""How long :meth:`PauseWitness.start` waits for a child that did not start to end [s]."""

RECENT = 16
"""How many of the latest pauses the published record holds."""
PAUSE_RECORD = Layout(
    ("count", "total_s", "longest_s",
     *(f"{part}_{i}" for i in range(RECENT) for part in ("start", "length"))),
    {"count": "", "total_s": "s", "longest_s": "s",
     **{f"{part}_{i}": "s" for i in range(RECENT) for part in ("start", "length")}})
"""What a publishing witness writes: how many pauses so far, their total and the longest
[s], and the latest :data:`RECENT` as (start [s, monotonic], length [s]), pause ``k`` (from 0)
at place ``k % RECENT``."""


def cpus_other_than(cpu: int | None) -> frozenset[int] | None:
    """The CPUs this process may run on except ``cpu`` (None when that leaves none, or when
    ``cpu`` is None: no pinning)."""
    if cpu is None:
        return None
    others = frozenset(os.sched_getaffinity(0)) - {cpu}
    return others or None


def _watch(period_s: float, threshold_s: float, fifo_priority: int | None,
           cpus: Collection[int] | None, publish: str | None, parent_pid: int,
           stop: Connection, report: Connection) -> None:
    """The witness's loop: sleep ``period_s``, record a wake later than ``threshold_s``
    (and publish it when ``publish`` names a block)."""
    die_with_parent(signal.SIGKILL, parent_pid)   # nothing to tidy: it owns no resource
    if cpus:
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, cpus)
    if fifo_priority:   # so that other processes' CPU use does not count as a pause; when
        # not permitted, the witness also reports CPU starvation as pauses
        with contextlib.suppress(OSError, AttributeError):
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo_priority))
    block = SeqlockBlock.attach(publish, PAUSE_RECORD) if publish else None
    record = array("d", bytes(8 * len(PAUSE_RECORD)))
    pauses: list[tuple[float, float]] = []
    count, total, longest = 0, 0.0, 0.0
    prev = time.monotonic()   # before "watching": a pause right after the start is seen too
    report.send("watching")
    try:
        while not stop.poll():
            time.sleep(period_s)
            now = time.monotonic()
            if now - prev - period_s > threshold_s:
                length = now - prev
                if len(pauses) < MAX_PAUSES:
                    pauses.append((prev, length))
                if block is not None:
                    place = 3 + 2 * (count % RECENT)
                    count, total, longest = count + 1, total + length, max(longest, length)
                    record[0], record[1], record[2] = count, total, longest
                    record[place], record[place + 1] = prev, length
                    block.write(record)
            prev = now
    finally:
        if block is not None:
            block.close()
    report.send(pauses)
    report.close()


class HostPauses:
    """Reads what a publishing witness has seen (:data:`PAUSE_RECORD`), from any process."""

    def __init__(self, name: str) -> None:
        self.block = SeqlockBlock.attach(name, PAUSE_RECORD)
        self._record = array("d", bytes(8 * len(PAUSE_RECORD)))

    def close(self) -> None:
        self.block.close()

    def read(self) -> tuple[int, float, float, list[tuple[float, float]]]:
        """(count, total [s], longest [s], the latest pauses as (start [s, monotonic], length
        [s]), oldest first)."""
        record = self._record
        self.block.read_into(record)
        count = int(record[0])
        first = max(0, count - RECENT)
        recent = [(record[3 + 2 * (k % RECENT)], record[4 + 2 * (k % RECENT)])
                  for k in range(first, count)]
        return count, record[1], record[2], recent

    def count(self) -> int:
        """How many pauses the witness has seen so far."""
        return self.read()[0]

    def overlapping(self, start: float, end: float, margin_s: float = 0.002
                    ) -> tuple[float, float] | None:
        """The longest of the latest pauses that overlaps [start - margin, end + margin]
        [s, monotonic], as (start, length); None if none does."""
        lo, hi = start - margin_s, end + margin_s
        hits = [(p, length) for p, length in self.read()[3] if p < hi and p + length > lo]
        return max(hits, key=lambda pause: pause[1]) if hits else None


class PauseWitness:
    """Records host pauses longer than ``threshold_s`` [s] beyond its ``period_s`` [s] sleep,
    from :meth:`start` to :meth:`stop`, in a child process. With ``fifo_priority`` (SCHED_FIFO,
    when permitted; give it one below the run's) busy CPUs do not stop it: what it then sees
    is the host itself pausing (or work of a higher real-time priority). ``cpus``: the CPUs
    it runs on (None: any; see :func:`cpus_other_than`). ``context``: how its child is started
    (multiprocessing's ``spawn`` by default; the bench gives its fork server, whose children
    start in milliseconds and, like spawned ones, hold none of this process's descriptors)."""

    def __init__(self, period_s: float = 0.001, threshold_s: float = 0.002,
                 fifo_priority: int | None = None,
                 cpus: Collection[int] | None = None, publish: str | None = None,
                 context: SpawnContext | ForkServerContext | None = None) -> None:
        self.context = context
        self.period_s = period_s
        self.threshold_s = threshold_s
        self.fifo_priority = fifo_priority
        self.cpus = frozenset(cpus) if cpus else None
        self.publish = publish
        self.pauses: list[tuple[float, float]] = []
        self._process: mp.process.BaseProcess | None = None
        self._stop: Connection | None = None
        self._report: Connection | None = None

    @property
    def pid(self) -> int | None:
        return None if self._process is None else self._process.pid

    def start(self) -> PauseWitness:
        """Start watching (returns once the child watches). The child is spawned (or forked
        by the given context's fork server), not forked from this process: a fork would
        inherit its descriptors, such as the write end of a tick table writer's pipe, and hold
        them open while it lives."""
        ctx = self.context or mp.get_context("spawn")
        stop_rx, self._stop = ctx.Pipe(duplex=False)
        self._report, report_tx = ctx.Pipe(duplex=False)
        self._process = ctx.Process(target=_watch, name="hil-pause-witness", daemon=True,
                                    args=(self.period_s, self.threshold_s, self.fifo_priority,
                                          self.cpus, self.publish, os.getpid(), stop_rx,
                                          report_tx))
        self._process.start()
        stop_rx.close()
        report_tx.close()
        try:
            watching = self._report.poll(START_TIMEOUT_S) and self._report.recv() == "watching"
        except (EOFError, OSError):   # the child died starting
            watching = False
        if not watching:
            process = self._process
            process.join(ENDED_WAIT_S)
            self.stop()
            if process.exitcode is not None:   # its own traceback is on its stderr
                raise RuntimeError(f"the pause witness ended while starting (exit code "
                                   f"{process.exitcode})")
            raise RuntimeError(f"the pause witness did not start within {START_TIMEOUT_S:g} s")
        return self

    def stop(self, timeout_s: float = 10.0) -> list[tuple[float, float]]:
        """Stop watching; the pauses seen, as (start [monotonic s], length [s])."""
        process, stop, report = self._process, self._stop, self._report
        if process is None or stop is None or report is None:
            return self.pauses
        try:
            stop.send(True)
            if report.poll(timeout_s):
                self.pauses = list(report.recv())
        except (EOFError, OSError):
            pass
        finally:
            stop.close()
            report.close()
            process.join(timeout_s)
            if process.is_alive():
                process.kill()
                process.join()
            self._process = self._stop = self._report = None
        return self.pauses

    def __enter__(self) -> PauseWitness:
        return self.start()

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()


@dataclass(frozen=True)
class Overruns:
    """The overruns of a run split by cause: ``host`` a host pause explains
    (:func:`pause_explains_overrun`), ``bench`` none does;
    each is the (start, end) [monotonic s] of the tick that ran past its next deadline."""

    host: tuple[tuple[float, float], ...]
    bench: tuple[tuple[float, float], ...]

    def describe(self) -> str:
        return (f"{len(self.host) + len(self.bench)} overruns: {len(self.host)} during a host "
                f"pause, {len(self.bench)} not explained by the host")


def overrun_intervals(t: Sequence[float], t0_monotonic: float,
                      period_s: float) -> list[tuple[float, float]]:
    """From a run's tick times ``t`` [s since the first tick; the clock skips the deadlines an
    overrun missed]: (due, next due) [monotonic s] of each tick followed by a skip."""
    return [(t0_monotonic + a, t0_monotonic + b) for a, b in zip(t, t[1:], strict=False)
            if b - a > 1.5 * period_s]


def pause_explains_overrun(start: float, end: float, period_s: float, pause_length_s: float,
                           margin_s: float) -> bool:
    """Whether a host pause of ``pause_length_s`` [s] that overlaps an overrun's tick
    accounts for the overrun. The tick is due at ``start`` and the next one at ``end`` [s]:
    it ran (1 + missed) periods and so lost more than (missed - 1) periods past its deadline;
    the pause explains it when it lasted at least that, less ``margin_s``. A short pause of
    the host inside a long stall of the controller does not: in noisy minutes the witness
    here sees ten pauses of 3-8 ms a second, and one fell across most 40 ms stalls."""
    return end - start - 2.0 * period_s <= pause_length_s + margin_s


def classify_overruns(intervals: Iterable[tuple[float, float]],
                      pauses: Iterable[tuple[float, float]], period_s: float,
                      margin_s: float = 0.002) -> Overruns:
    """An overrun in [start, end] is the host's when a pause overlaps [start - margin,
    end + margin] and accounts for it (:func:`pause_explains_overrun`); the others are the
    bench's."""
    spans = sorted(pauses)
    host, bench = [], []
    for start, end in intervals:
        lo, hi = start - margin_s, end + margin_s
        if any(p < hi and p + length > lo
               and pause_explains_overrun(start, end, period_s, length, margin_s)
               for p, length in spans):
            host.append((start, end))
        else:
            bench.append((start, end))
    return Overruns(tuple(host), tuple(bench))
