"""Shared state: seqlock records never read torn across processes under load, the row ring
keeps order and counts what it drops, and nothing is left in /dev/shm."""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from array import array

import pytest

from hil.realtime.shm import RowRing, SeqlockBlock, WordBlock
from hil.tick import Layout

pytestmark = pytest.mark.transport

WIDE = Layout([f"f{i}" for i in range(256)])
"""A 2 KiB record: a plain copy of it is easily caught half-written."""


def _shm_names() -> set[str]:
    return set(os.listdir("/dev/shm"))


def _writer(name: str, width: int, stop_name: str) -> None:
    """Child: write records whose every field is the same counter, as fast as it can."""
    block = SeqlockBlock.attach(name, Layout([f"f{i}" for i in range(width)]))
    stop = WordBlock.attach(stop_name, ["stop"])
    row = array("d", bytes(8 * width))
    k = 0.0
    try:
        while not stop.u[0]:
            k += 1.0
            for i in range(width):
                row[i] = k
            block.write(row)
    finally:
        block.close()
        stop.close()


def _producer(name: str, width: int, capacity: int, count: int) -> None:
    """Child: push ``count`` rows ``[i, i, ...]`` into the ring without waiting."""
    ring = RowRing.attach(name, width, capacity)
    row = array("d", bytes(8 * width))
    try:
        for i in range(count):
            for j in range(width):
                row[j] = float(i)
            ring.push(row)
    finally:
        ring.close()


def _naive_copy(block: SeqlockBlock, out: array[float]) -> None:
    """Read the fields without the sequence check (what the seqlock protects against)."""
    memoryview(out)[:] = block._data  # noqa: SLF001 - the test's control experiment


def _hammer(check_seqlock: bool, enough: int, max_s: float = 20.0
            ) -> tuple[int, int, int, list[float]]:
    """Read a record while another process rewrites it, until ``enough`` reads have seen the
    writer's progress (the two really ran at the same time; a loaded host may give them the
    CPU in turns for a while) and, without the seqlock, one read was torn, or ``max_s`` [s].
    Returns (reads, reads that saw a new record, torn reads, first values)."""
    block = SeqlockBlock.create(WIDE)
    stop = WordBlock.create(["stop"])
    ctx = mp.get_context("spawn")
    child = ctx.Process(target=_writer, args=(block.name, len(WIDE), stop.name))
    child.start()
    out = array("d", bytes(8 * len(WIDE)))
    reads = torn = advanced = 0
    last = -1.0
    firsts: list[float] = []
    try:
        deadline = time.monotonic() + 10.0
        while block.sequence < 100 and time.monotonic() < deadline:
            pass  # the writer is running
        end = time.monotonic() + max_s
        while time.monotonic() < end:
            if check_seqlock:
                block.read_into(out)
            else:
                _naive_copy(block, out)
            reads += 1
            if min(out) != max(out):
                torn += 1
            if out[0] != last:
                advanced += 1
                last = out[0]
            if len(firsts) < 10_000:
                firsts.append(out[0])
            if advanced >= enough and (check_seqlock or torn > 0):
                break
    finally:
        stop.u[0] = 1
        child.join(10)
        block.close()
        stop.close()
    return reads, advanced, torn, firsts


@pytest.mark.timeout(60)
def test_no_torn_read_across_processes_under_load() -> None:
    reads, advanced, torn, firsts = _hammer(check_seqlock=True, enough=2_000)
    assert advanced >= 2_000, (reads, advanced)   # concurrent long enough to tell
    assert torn == 0
    assert firsts == sorted(firsts)  # a reader never sees the record go back in time


@pytest.mark.timeout(60)
def test_the_same_load_does_tear_a_copy_without_the_sequence_check() -> None:
    """Control experiment: proves the torn-read test above can fail."""
    reads, advanced, torn, _ = _hammer(check_seqlock=False, enough=1)
    assert torn > 0, (reads, advanced)


def test_record_round_trip_and_sequence_counts_writes() -> None:
    layout = Layout(["x", "y", "psi"])
    with SeqlockBlock.create(layout) as block:
        assert block.sequence == 0
        assert block.read() == (0.0, 0.0, 0.0)
        block.write([1.5, -2.0, 3.25])
        block.write(array("d", [4.0, 5.0, 6.0]))
        assert block.sequence == 4
        with SeqlockBlock.attach(block.name, layout) as other:
            out = array("d", [0.0] * 3)
            assert other.read_into(out) == 4
            assert list(out) == [4.0, 5.0, 6.0]


def _slow_writer(name: str, cpu: int, stalled_name: str) -> None:
    """Child on the normal scheduler, pinned to ``cpu``: begin a write (the sequence odd), say
    so, lose the CPU for 20 ms (as a writer preempted mid-write does), then finish it."""
    os.sched_setaffinity(0, {cpu})
    block = SeqlockBlock.attach(name, Layout(["a"]))
    stalled = WordBlock.attach(stalled_name, ["odd", "reader_ready"])
    try:
        while not stalled.u[1]:
            time.sleep(0.001)   # the reader is pinned and at its priority
        seq = block._seq  # noqa: SLF001 - a write held open mid-way, on purpose
        seq[0] += 1
        stalled.u[0] = 1
        time.sleep(0.02)
        seq[0] += 1
    finally:
        block.close()
        stalled.close()


def _fifo_reader(name: str, cpu: int, stalled_name: str, result_name: str) -> None:
    """Child at SCHED_FIFO on ``cpu``: read the record once the writer is mid-write; the
    result word: 1 read, 2 timed out, 3 SCHED_FIFO refused."""
    result = WordBlock.attach(result_name, ["code", "waited_us"])
    block = SeqlockBlock.attach(name, Layout(["a"]))
    stalled = WordBlock.attach(stalled_name, ["odd", "reader_ready"])
    try:
        os.sched_setaffinity(0, {cpu})
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        except PermissionError:
            result.u[0] = 3
            return
        stalled.u[1] = 1
        while not stalled.u[0]:
            time.sleep(0.0005)   # until the writer holds the record odd
        start = time.monotonic()
        try:
            block.read_into(array("d", [0.0]), timeout_s=0.5)
            result.u[0] = 1
        except TimeoutError:
            result.u[0] = 2
        result.u[1] = int((time.monotonic() - start) * 1e6)
    finally:
        block.close()
        stalled.close()
        result.close()


@pytest.mark.realtime   # a wait measured against a timeout
@pytest.mark.timeout(60)
def test_a_fifo_reader_lets_a_lower_priority_writer_on_its_cpu_finish() -> None:
    cpu = max(os.sched_getaffinity(0))
    ctx = mp.get_context("spawn")
    with SeqlockBlock.create(Layout(["a"])) as block, \
            WordBlock.create(["odd", "reader_ready"]) as stalled, \
            WordBlock.create(["code", "waited_us"]) as result:
        writer = ctx.Process(target=_slow_writer, args=(block.name, cpu, stalled.name))
        reader = ctx.Process(target=_fifo_reader,
                             args=(block.name, cpu, stalled.name, result.name))
        writer.start()
        reader.start()
        reader.join(30)
        if result.u[0] == 3:
            stalled.u[1] = stalled.u[0] = 1
        writer.join(30)
        if result.u[0] == 3:
            pytest.skip("SCHED_FIFO is refused to this user")
        # the reader spun, then slept: the writer got the CPU and finished within its 20 ms
        assert result.u[0] == 1, f"timed out after {result.u[1]} us"
        assert result.u[1] < 300_000, result.u[1]
        assert block.sequence == 2


def test_a_writer_dead_mid_write_is_a_timeout_not_a_hang() -> None:
    layout = Layout(["a"])
    with SeqlockBlock.create(layout) as block:
        block._seq[0] = 7  # noqa: SLF001 - odd: a write that never finished
        with pytest.raises(TimeoutError, match=block.name):
            block.read_into(array("d", [0.0]), timeout_s=0.05)


def test_attach_refuses_a_block_too_small_for_the_layout() -> None:
    with SeqlockBlock.create(Layout(["a"])) as block, pytest.raises(ValueError, match="needed"):
        SeqlockBlock.attach(block.name, Layout(["a", "b", "c", "d"]))


def test_layout_refuses_duplicates_and_emptiness() -> None:
    with pytest.raises(ValueError, match="duplicate"):
        Layout(["a", "a"])
    with pytest.raises(ValueError, match="at least one"):
        Layout([])
    assert Layout(["a", "b"]).index["b"] == 1


def test_word_block_holds_integers_and_floats_by_name() -> None:
    with WordBlock.create(["heartbeat", "t0"]) as words:
        words.u[words.slot("heartbeat")] = 2**63 + 5
        words.f[words.slot("t0")] = 12.5
        with WordBlock.attach(words.name, ["heartbeat", "t0"]) as other:
            assert other.u[0] == 2**63 + 5
            assert other.f[1] == 12.5


def test_ring_keeps_order_across_wrap_around_and_counts_drops() -> None:
    with RowRing.create(width=2, capacity=4) as ring:
        out = array("d", [0.0, 0.0])
        received = []
        for i in range(10):                 # wraps the 4 slots several times
            assert ring.push(array("d", [i, -i]))
            assert ring.pop_into(out)
            received.append(tuple(out))
        assert received == [(float(i), float(-i)) for i in range(10)]
        assert not ring.pop_into(out)
        for i in range(6):
            ring.push(array("d", [i, i]))
        assert ring.dropped == 2
        assert ring.drain(limit=3) == [(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)]
        assert ring.drain() == [(3.0, 3.0)]
        assert (ring.head, ring.tail) == (14, 14)


@pytest.mark.timeout(30)
def test_ring_across_processes_delivers_every_row_in_order_or_counts_it_dropped() -> None:
    width, capacity, count = 8, 256, 50_000
    with RowRing.create(width, capacity) as ring:
        child = mp.get_context("spawn").Process(target=_producer,
                                                args=(ring.name, width, capacity, count))
        child.start()
        got: list[float] = []
        deadline = time.monotonic() + 20
        while (child.is_alive() or ring.tail < ring.head) and time.monotonic() < deadline:
            for row in ring.drain():
                assert min(row) == max(row)  # a slot is never read while being written
                got.append(row[0])
        child.join(10)
        got.extend(row[0] for row in ring.drain())
        assert child.exitcode == 0
        assert got == sorted(set(got))
        assert len(got) + ring.dropped == count
        assert got[0] == 0.0 and len(got) > capacity


def test_closing_the_owner_unlinks_and_a_reader_does_not() -> None:
    before = _shm_names()
    block = SeqlockBlock.create(Layout(["a"]))
    ring = RowRing.create(3, 10)
    words = WordBlock.create(["w"])
    created = {block.name.lstrip("/"), ring.name.lstrip("/"), words.name.lstrip("/")}
    assert created <= _shm_names()
    reader = SeqlockBlock.attach(block.name, Layout(["a"]))
    reader.close()
    assert block.name.lstrip("/") in _shm_names()
    for owned in (block, ring, words):
        owned.close()
        owned.close()  # idempotent
    assert _shm_names() == before
    with pytest.raises(FileNotFoundError):
        SeqlockBlock.attach(block.name, Layout(["a"]))
