"""State shared between the bench's processes, without allocation or pickling per tick.

Three kinds of ``multiprocessing.shared_memory`` blocks, each a fixed layout of 8-byte words:

- :class:`SeqlockBlock`: one record of named float64 fields (a :class:`hil.tick.Layout`), one
  writer, any number of readers. Word 0 is a sequence counter: the writer makes it odd,
  writes the fields, makes it even; a reader copies the fields between two reads of the
  counter and retries when the counter was odd or changed. The counter is stored through a
  ``memoryview`` cast to ``"Q"``, a single aligned 8-byte store (``struct.pack_into`` is
  not, and a reader can see it torn).
- :class:`WordBlock`: independent 8-byte words, each with a single writer (flags, heartbeat
  counters, a start time); a lone aligned word needs no seqlock.
- :class:`RowRing`: a single-producer single-consumer ring of fixed-width float64 rows (the
  controller hands each tick's row to the recorder): ``head`` and ``tail`` counters in their own
  cache lines, a slot written before ``head`` publishes it.

The process that creates a block owns it: ``close()`` there also unlinks it. Others ``attach``
by name and only ``close()``.
"""

from __future__ import annotations

import contextlib
import time
from array import array
from collections.abc import Sequence
from multiprocessing import shared_memory
from typing import Self

from hil.tick import Layout

_WORD = 8
RETRY_SLEEP_S = 50e-6
"""How long a seqlock reader sleeps after each burst of 256 tries that found the record
mid-write [s]: a write takes microseconds, so only a writer that lost its CPU is waited for."""
_CACHE_LINE = 64


class _Block:
    """A shared-memory block with the owner-unlinks rule."""

    def __init__(self, shm: shared_memory.SharedMemory, owner: bool) -> None:
        self._shm = shm
        self._name = shm.name
        self._owner = owner
        self._views: list[memoryview[int] | memoryview[float]] = []

    @property
    def name(self) -> str:
        """The block's name in /dev/shm, to attach from another process."""
        return self._name

    def _bytes(self, start: int, stop: int) -> memoryview:
        buf = self._shm.buf
        if buf is None:
            raise ValueError("shared block is closed")
        return buf[start:stop]

    def _words(self, start: int, stop: int) -> memoryview[int]:
        """Unsigned 64-bit words over bytes ``start:stop``, released on close."""
        view = self._bytes(start, stop).cast("Q")
        self._views.append(view)
        return view

    def _floats(self, start: int, stop: int) -> memoryview[float]:
        """float64 values over bytes ``start:stop``, released on close."""
        view = self._bytes(start, stop).cast("d")
        self._views.append(view)
        return view

    def close(self) -> None:
        """Release the mapping; the owner also unlinks the block. Idempotent."""
        while self._views:
            self._views.pop().release()
        if self._shm is None:
            return
        shm, self._shm = self._shm, None  # type: ignore[assignment]
        shm.close()
        if self._owner:
            with contextlib.suppress(FileNotFoundError):
                shm.unlink()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _create(size: int, name: str | None) -> shared_memory.SharedMemory:
    """A new block of ``size`` bytes; ftruncate gives it zero-filled."""
    return shared_memory.SharedMemory(name=name, create=True, size=size)


class SeqlockBlock(_Block):
    """One record of float64 fields guarded by a sequence counter (see the module doc)."""

    def __init__(self, shm: shared_memory.SharedMemory, layout: Layout, owner: bool) -> None:
        super().__init__(shm, owner)
        self.layout = layout
        n = len(layout)
        self._seq = self._words(0, _WORD)
        self._data = self._floats(_WORD, _WORD * (1 + n))

    @staticmethod
    def size_for(layout: Layout) -> int:
        """Bytes a block of ``layout`` takes."""
        return _WORD * (1 + len(layout))

    @classmethod
    def create(cls, layout: Layout, name: str | None = None) -> SeqlockBlock:
        """Create a zeroed block (sequence 0, every field 0.0); the caller owns it."""
        return cls(_create(cls.size_for(layout), name), layout, owner=True)

    @classmethod
    def attach(cls, name: str, layout: Layout) -> SeqlockBlock:
        """Map an existing block created with the same layout."""
        shm = shared_memory.SharedMemory(name=name)
        if shm.size < cls.size_for(layout):
            shm.close()
            raise ValueError(f"shared block {name} holds {shm.size} bytes, "
                             f"{cls.size_for(layout)} needed for {layout!r}")
        return cls(shm, layout, owner=False)

    @property
    def sequence(self) -> int:
        """The counter: even when stable, odd while being written; +2 per write."""
        return int(self._seq[0])

    def write(self, values: Sequence[float] | array[float]) -> None:
        """Publish a whole record (``len(layout)`` floats, in layout order)."""
        seq = self._seq
        start = seq[0]
        seq[0] = start + 1
        self._data[:] = values if isinstance(values, array) else array("d", values)
        seq[0] = start + 2

    def read_into(self, out: array[float], timeout_s: float = 0.5) -> int:
        """Copy a consistent record into ``out`` (an ``array('d')`` of the layout's length);
        return the sequence it was read at (0: never written). Retries while the writer is
        mid-write, sleeping :data:`RETRY_SLEEP_S` between bursts of tries; raises TimeoutError
        after ``timeout_s`` [s] without a consistent copy (the writer died mid-write).

        A sleep, not ``sched_yield``: a SCHED_FIFO reader that preempted a writer of a lower
        priority (or of the normal scheduler) on the writer's CPU would yield only to tasks
        of its own priority, and spin out its timeout while the writer never got the CPU to
        finish its write."""
        seq, data, dest = self._seq, self._data, memoryview(out)
        deadline = 0.0
        tries = 0
        try:
            while True:
                before = seq[0]
                if not before & 1:
                    dest[:] = data
                    if seq[0] == before:
                        return int(before)
                tries += 1
                if tries % 256 == 0:
                    now = time.monotonic()
                    if not deadline:
                        deadline = now + timeout_s
                    elif now > deadline:
                        break
                    time.sleep(RETRY_SLEEP_S)
        finally:
            dest.release()
        raise TimeoutError(f"shared block {self.name}: no consistent read in {timeout_s:g} s")

    def read(self) -> tuple[float, ...]:
        """A consistent copy of the record as a tuple (allocates; for non-tick code)."""
        out = array("d", bytes(_WORD * len(self.layout)))
        self.read_into(out)
        return tuple(out)


class WordBlock(_Block):
    """Named independent 8-byte words, each written by one process: ``u`` as unsigned
    integers (counters, flags), ``f`` as float64 (times)."""

    def __init__(self, shm: shared_memory.SharedMemory, names: Sequence[str], owner: bool
                 ) -> None:
        super().__init__(shm, owner)
        self.names = tuple(names)
        self.index = {name: i for i, name in enumerate(self.names)}
        size = _WORD * len(self.names)
        self.u = self._words(0, size)
        self.f = self._floats(0, size)

    @classmethod
    def create(cls, names: Sequence[str], name: str | None = None) -> WordBlock:
        """Create a zeroed block; the caller owns it."""
        return cls(_create(_WORD * len(names), name), names, owner=True)

    @classmethod
    def attach(cls, name: str, names: Sequence[str]) -> WordBlock:
        """Map an existing block created with the same names."""
        return cls(shared_memory.SharedMemory(name=name), names, owner=False)

    def slot(self, name: str) -> int:
        """Index of word ``name`` in ``u`` and ``f``."""
        return self.index[name]


class RowRing(_Block):
    """A single-producer single-consumer ring of rows of ``width`` float64 (module doc).

    ``push`` never blocks: when the ring is full the row is dropped and counted in
    ``dropped`` (a consumer that falls ``capacity`` rows behind loses rows, the producer never
    waits for it)."""

    _HEAD, _TAIL, _DROPPED = 0, _CACHE_LINE // _WORD, 2 * _CACHE_LINE // _WORD
    _HEADER = 3 * _CACHE_LINE

    def __init__(self, shm: shared_memory.SharedMemory, width: int, capacity: int,
                 owner: bool) -> None:
        super().__init__(shm, owner)
        self.width = width
        self.capacity = capacity
        self._counters = self._words(0, self._HEADER)
        self._rows = self._floats(self._HEADER, self._HEADER + _WORD * width * capacity)

    @classmethod
    def size_for(cls, width: int, capacity: int) -> int:
        """Bytes a ring of ``capacity`` rows of ``width`` floats takes."""
        return cls._HEADER + _WORD * width * capacity

    @classmethod
    def create(cls, width: int, capacity: int, name: str | None = None) -> RowRing:
        """Create an empty ring; the caller owns it."""
        if width < 1 or capacity < 1:
            raise ValueError(f"width and capacity must be >= 1, got {width}, {capacity}")
        return cls(_create(cls.size_for(width, capacity), name), width, capacity, owner=True)

    @classmethod
    def attach(cls, name: str, width: int, capacity: int) -> RowRing:
        """Map an existing ring created with the same width and capacity."""
        return cls(shared_memory.SharedMemory(name=name), width, capacity, owner=False)

    @property
    def head(self) -> int:
        """Rows pushed so far."""
        return int(self._counters[self._HEAD])

    @property
    def tail(self) -> int:
        """Rows consumed so far."""
        return int(self._counters[self._TAIL])

    @property
    def dropped(self) -> int:
        """Rows the producer dropped because the ring was full."""
        return int(self._counters[self._DROPPED])

    def push(self, row: array[float]) -> bool:
        """Producer: append ``row`` (an ``array('d')`` of ``width``); False if it was dropped."""
        counters = self._counters
        head = counters[self._HEAD]
        if head - counters[self._TAIL] >= self.capacity:
            counters[self._DROPPED] += 1
            return False
        start = (head % self.capacity) * self.width
        self._rows[start:start + self.width] = row
        counters[self._HEAD] = head + 1
        return True

    def pop_into(self, out: array[float]) -> bool:
        """Consumer: move the oldest row into ``out``; False if the ring is empty."""
        counters = self._counters
        tail = counters[self._TAIL]
        if tail == counters[self._HEAD]:
            return False
        start = (tail % self.capacity) * self.width
        dest = memoryview(out)
        dest[:] = self._rows[start:start + self.width]
        dest.release()
        counters[self._TAIL] = tail + 1
        return True

    def drain(self, limit: int | None = None) -> list[tuple[float, ...]]:
        """Consumer: take every row available (at most ``limit``), oldest first."""
        counters = self._counters
        tail, head = counters[self._TAIL], counters[self._HEAD]
        if limit is not None:
            head = min(head, tail + limit)
        rows: list[tuple[float, ...]] = []
        width, rows_view = self.width, self._rows
        for index in range(tail, head):
            start = (index % self.capacity) * width
            rows.append(tuple(rows_view[start:start + width].tolist()))
        counters[self._TAIL] = head
        return rows
