"""A periodic clock for real-time loops, and the process settings that make it keep time.

:class:`PeriodicClock` wakes a loop on absolute deadlines of the monotonic clock
(``t0 + k * period``): it sleeps until ``spin_s`` before the deadline, then spins the last
stretch (or only sleeps, for loops that must leave the CPU alone). A late loop follows
ros2_control's overrun policy: the missed cycles are counted, the clock jumps to the next
deadline still ahead (no burst of catch-up ticks), and a warning is passed to a callback at
most once per ``warn_interval_s``.

:func:`configure_realtime` asks the kernel for SCHED_FIFO, a CPU affinity, locked memory and a
1 ns timer slack; each request that is refused gives back a one-line notice instead of failing.

Time is ``time.monotonic()`` (CLOCK_MONOTONIC on Linux: one time base for all processes).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import os
import select
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

SPIN_S = 200e-6
"""How long before a deadline the clock stops sleeping and spins [s]."""

WARN_INTERVAL_S = 1.0
"""Least time between two overrun warnings [s]."""

_PR_SET_TIMERSLACK = 29
_PR_SET_PDEATHSIG = 1
_MCL_CURRENT = 1
_MCL_FUTURE = 2

OverrunCallback = Callable[[str, int, int], None]
"""``callback(message, tick, missed_total)``: a throttled overrun warning."""


class PeriodicClock:
    """Wakes a loop every ``period_s`` on absolute monotonic deadlines.

    Use: ``clock.start()``, then per tick do the work and call ``clock.wait()``, which returns
    once the next deadline is reached. ``deadline`` is the deadline of the tick being run,
    ``cycle`` its index on the ideal time grid (it jumps over missed cycles), ``ticks`` how many
    ticks ran, ``lateness_s`` how late the last wake-up was. ``clock`` and ``sleep`` are
    ``time.monotonic`` and ``time.sleep`` unless a test gives a simulated time.
    """

    def __init__(self, period_s: float, *, spin_s: float = SPIN_S, spin: bool = True,
                 on_overrun: OverrunCallback | None = None,
                 warn_interval_s: float = WARN_INTERVAL_S,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.period_s = float(period_s)
        self.spin_s = max(0.0, float(spin_s)) if spin else 0.0
        self.on_overrun = on_overrun
        self.warn_interval_s = warn_interval_s
        self.t0 = 0.0
        self.deadline = 0.0
        self.cycle = 0
        self.ticks = 0
        self.overruns = 0
        """How many times the loop missed its next deadline."""
        self.missed_cycles = 0
        """How many deadlines were skipped in all (an overrun skips one or more)."""
        self.lateness_s = 0.0
        self._warned_at = -math.inf
        self._missed_since_warning = 0
        self._clock = clock
        self._sleep = sleep

    def start(self, t0: float | None = None) -> float:
        """Set the time origin (default: now) and wait for the first deadline, ``t0``.

        Returns the lateness of the first wake-up [s]."""
        now = self._clock()
        self.t0 = now if t0 is None else float(t0)
        self.deadline = self.t0
        self.cycle = 0
        self.ticks = 0
        return self._sleep_until(self.deadline)

    def wait(self) -> float:
        """End the current tick: wait for the next deadline and return the lateness [s].

        If that deadline has already passed, count an overrun and the cycles missed, and
        wait for the first deadline still ahead instead (ros2_control's policy)."""
        self.ticks += 1
        self.cycle += 1
        next_deadline = self.t0 + self.cycle * self.period_s
        now = self._clock()
        if now > next_deadline:
            missed = math.ceil((now - next_deadline) / self.period_s)
            self.cycle += missed
            next_deadline = self.t0 + self.cycle * self.period_s
            self._count_overrun(missed, now)
        elif self._missed_since_warning and now - self._warned_at >= self.warn_interval_s:
            self._warn(now)   # the overruns a recent warning held back, once it may speak
        self.deadline = next_deadline
        return self._sleep_until(next_deadline)

    @property
    def elapsed_s(self) -> float:
        """Time of the current deadline since the origin [s] (``cycle * period_s``)."""
        return self.cycle * self.period_s

    def _count_overrun(self, missed: int, now: float) -> None:
        self.overruns += 1
        self.missed_cycles += missed
        self._missed_since_warning += missed
        if now - self._warned_at >= self.warn_interval_s:
            self._warn(now)

    def _warn(self, now: float) -> None:
        """Report the cycles skipped since the last warning (at most one per
        ``warn_interval_s``)."""
        missed, self._missed_since_warning, self._warned_at = self._missed_since_warning, 0, now
        if self.on_overrun is not None:
            rate_hz = 1.0 / self.period_s
            message = (f"overrun: the loop missed its {rate_hz:g} Hz rate, "
                       f"{missed} cycle(s) skipped since the last warning "
                       f"({self.missed_cycles} in all)")
            self.on_overrun(message, self.ticks, self.missed_cycles)

    def _sleep_until(self, deadline: float) -> float:
        """Sleep, then spin the last ``spin_s``, until ``deadline``; return the lateness [s]."""
        monotonic = self._clock
        remaining = deadline - monotonic() - self.spin_s
        if remaining > 0.0:
            self._sleep(remaining)
        if self.spin_s:
            while monotonic() < deadline:
                pass
        self.lateness_s = lateness = monotonic() - deadline
        return lateness


@dataclass(frozen=True)
class RealtimeRequest:
    """What a process asks of the kernel; each field off by default."""

    fifo_priority: int = 0
    """SCHED_FIFO priority 1..99; 0 keeps the normal scheduler."""
    cpu: int | None = None
    """Pin the process to this CPU (None: any)."""
    lock_memory: bool = False
    """mlockall(MCL_CURRENT | MCL_FUTURE): no page faults in the loop."""
    timer_slack: bool = True
    """prctl(PR_SET_TIMERSLACK, 1): sleeps end within 1 ns of their time instead of 50 us."""


def cpu_index(value: int | None) -> int | None:
    """A configured CPU: -1 is the last CPU of the machine, None is no pinning."""
    return (os.cpu_count() or 1) - 1 if value == -1 else value


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name or "libc.so.6", use_errno=True)
    except OSError:
        return None


def configure_realtime(request: RealtimeRequest, who: str = "process") -> list[str]:
    """Apply ``request`` to the calling process; return one notice per refused part."""
    notices: list[str] = []
    libc = _libc()
    if request.timer_slack and (libc is None or libc.prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0)):
        notices.append(f"{who}: timer slack not set to 1 ns (prctl refused); "
                       "sleeps may end up to 50 us late")
    if request.cpu is not None:
        try:
            os.sched_setaffinity(0, {request.cpu})
        except (OSError, ValueError) as err:
            notices.append(f"{who}: not pinned to CPU {request.cpu} ({err}); running on any CPU")
    if request.lock_memory and (libc is None or libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0):
        err_no = ctypes.get_errno()
        notices.append(f"{who}: memory not locked (mlockall: {os.strerror(err_no)}); "
                       "page faults may delay ticks")
    if request.fifo_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(request.fifo_priority))
        except (OSError, AttributeError) as err:
            notices.append(f"{who}: SCHED_FIFO {request.fifo_priority} not permitted ({err}); "
                           "running with the normal scheduler")
    return notices


def fifo_for_process(pid: int, priority: int, who: str) -> list[str]:
    """Give every thread of process ``pid`` SCHED_FIFO ``priority``; one notice if refused."""
    try:
        tids = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except OSError as err:
        return [f"{who}: SCHED_FIFO {priority} not set ({err.strerror})"]
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except ProcessLookupError:
            continue  # a thread that just ended
        except (OSError, AttributeError) as err:
            return [f"{who}: SCHED_FIFO {priority} not permitted ({err}); running with the "
                    "normal scheduler"]
    return []


def die_with_parent(signal_number: int, parent_pid: int) -> bool:
    """Ask the kernel to send ``signal_number`` to this process when its parent dies
    (PR_SET_PDEATHSIG). Returns False if the parent is already gone.

    ``parent_pid`` is the process that started this one: its parent, or the parent of its
    parent when a fork server of ``parent_pid``'s forked it. That server outlives
    ``parent_pid`` for as long as a process it forked is alive (each holds its end of the
    server's liveness pipe), so there a thread of this process waits on ``parent_pid`` itself
    (a pidfd) and sends the signal when it ends."""
    libc = _libc()
    if libc is not None:
        libc.prctl(_PR_SET_PDEATHSIG, signal_number, 0, 0, 0)
    parent = os.getppid()
    if parent == parent_pid:
        return True
    try:   # opened before the check below: then the pid cannot be another process's
        pidfd = os.pidfd_open(parent_pid)
    except ProcessLookupError:
        return False
    if _parent_of(parent) != parent_pid:
        os.close(pidfd)
        return False
    threading.Thread(target=_signal_when_gone, args=(pidfd, signal_number),
                     name="hil-parent-watch", daemon=True).start()
    return True


def _signal_when_gone(pidfd: int, signal_number: int) -> None:
    """Block until the process of ``pidfd`` ends, then send ``signal_number`` to this one."""
    poller = select.poll()
    poller.register(pidfd, select.POLLIN)
    while not poller.poll():
        pass
    os.close(pidfd)
    os.kill(os.getpid(), signal_number)


def _parent_of(pid: int) -> int | None:
    """The parent of process ``pid`` (from /proc), None when it is gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read()
    except OSError:
        return None
    # "pid (comm) state ppid ...": comm may hold spaces and parentheses, so split after it
    return int(stat[stat.rindex(b")") + 2:].split()[1])


def percentile(sorted_values: list[float], q: float) -> float | None:
    """The ``q`` quantile (0..1) of an ascending list, nearest rank; None when empty."""
    if not sorted_values:
        return None
    return sorted_values[min(len(sorted_values) - 1, int(q * (len(sorted_values) - 1) + 0.5))]
