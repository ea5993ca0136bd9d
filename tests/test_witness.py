"""The pause witness sees a pause of the host (here: the witness itself frozen by SIGSTOP,
which is what a VM pause does to every process) and tells overruns apart by their cause."""

from __future__ import annotations

import os
import signal
import time

import pytest

from hil.realtime.witness import (
    PauseWitness,
    classify_overruns,
    cpus_other_than,
    overrun_intervals,
)

# realtime: pauses measured against the clock
pytestmark = [pytest.mark.transport, pytest.mark.realtime]


@pytest.mark.timeout(30)
def test_a_pause_of_the_host_is_seen_with_its_time_and_length() -> None:
    witness = PauseWitness(period_s=0.001, threshold_s=0.005)
    with witness:
        time.sleep(0.05)   # lets the witness run before the pause
        assert witness.pid is not None
        os.kill(witness.pid, signal.SIGSTOP)
        paused_at = time.monotonic()
        time.sleep(0.08)   # the pause itself
        os.kill(witness.pid, signal.SIGCONT)
        resumed_at = time.monotonic()
        time.sleep(0.05)
    long_ones = [(start, length) for start, length in witness.pauses if length > 0.05]
    assert len(long_ones) == 1, witness.pauses
    start, length = long_ones[0]
    assert start <= paused_at + 0.005 and start + length >= resumed_at - 0.005
    assert length >= resumed_at - paused_at - 0.005


def test_overruns_are_the_hosts_only_where_a_pause_overlaps_them() -> None:
    t = [0.00, 0.01, 0.02, 0.05, 0.06, 0.09, 0.10]   # skips after 0.02 and 0.06
    intervals = overrun_intervals(t, 100.0, 0.01)
    assert intervals == [(100.02, 100.05), (100.06, 100.09)]
    split = classify_overruns(intervals, [(100.03, 0.01)], 0.01, margin_s=0.001)
    assert split.host == ((100.02, 100.05),) and split.bench == ((100.06, 100.09),)
    assert split.describe() == "2 overruns: 1 during a host pause, 1 not explained by the host"
    assert classify_overruns(intervals, [(100.0905, 0.01)], 0.01, margin_s=0.001).host == (
        (100.06, 100.09),)   # within the margin after the end
    assert classify_overruns(intervals, [(100.095, 0.01)], 0.01, margin_s=0.001).host == ()


@pytest.mark.timeout(30)
def test_the_witness_keeps_off_the_cpu_it_is_told_to_avoid() -> None:
    mine = sorted(os.sched_getaffinity(0))
    if len(mine) < 2:
        pytest.skip("needs two CPUs to keep one free")
    avoided = mine[-1]
    cpus = cpus_other_than(avoided)
    assert cpus == frozenset(mine[:-1])
    assert cpus_other_than(None) is None
    with PauseWitness(cpus=cpus) as witness:
        assert witness.pid is not None
        deadline = time.monotonic() + 10.0
        # the child pins itself first thing; wait (bounded) until it has
        while os.sched_getaffinity(witness.pid) != cpus and time.monotonic() < deadline:
            time.sleep(0.01)
        assert os.sched_getaffinity(witness.pid) == cpus


@pytest.mark.timeout(30)
def test_a_witness_that_dies_starting_is_named_so_not_as_a_timeout() -> None:
    """A child that ends before it watches (here: the shared block it is told to publish
    into does not exist) is reported at once with its exit code, not after the start
    timeout as a slow start."""
    started = time.monotonic()
    with pytest.raises(RuntimeError, match=r"^the pause witness ended while starting "
                                           r"\(exit code 1\)$"):
        PauseWitness(publish="hil-test-no-such-block").start()
    assert time.monotonic() - started < 15.0
