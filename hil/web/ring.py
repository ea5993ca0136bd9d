"""A read-only look into a running bench's shared memory: the tick rows of its
:class:`~hil.realtime.shm.RowRing` and the words of its :class:`~hil.realtime.shm.WordBlock`,
mapped from ``/dev/shm`` with ``mmap.ACCESS_READ``.

The supervisor is the ring's one consumer; the peek never moves its ``tail``, it copies the
rows the ring still holds (the last ``capacity`` pushed: a slot is overwritten only by the row
``capacity`` later) and checks ``head`` again after the copy, dropping any row the producer may
have overwritten meanwhile. Nothing is written, nothing is registered with the resource
tracker: when the run ends and unlinks the blocks, the mapping stays valid until :meth:`close`.
"""

from __future__ import annotations

import mmap
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hil.realtime.shm import RowRing

SHM_DIR = Path("/dev/shm")
"""Where POSIX shared memory blocks are (Linux)."""

_WORD = 8


def _map(name: str) -> mmap.mmap:
    """Map the block ``name`` read-only (a missing block is a FileNotFoundError)."""
    fd = os.open(SHM_DIR / name.lstrip("/"), os.O_RDONLY)
    try:
        return mmap.mmap(fd, 0, access=mmap.ACCESS_READ)
    finally:
        os.close(fd)


class RingPeek:
    """The rows of ring ``name`` (``width`` float64 each, ``capacity`` slots) pushed since a
    given count, without consuming them."""

    def __init__(self, name: str, width: int, capacity: int) -> None:
        self.width, self.capacity = width, capacity
        self._map = _map(name)
        rows_bytes = _WORD * width * capacity
        header = RowRing.size_for(width, capacity) - rows_bytes  # the counters' cache lines
        if len(self._map) < header + rows_bytes:
            self._map.close()
            raise ValueError(f"shared block {name} is smaller than a ring of {capacity} rows "
                             f"of {width}")
        self._head = np.frombuffer(self._map, dtype=np.uint64, count=1)   # word 0: rows pushed
        self._rows = np.frombuffer(self._map, dtype=np.float64, count=width * capacity,
                                   offset=header).reshape(capacity, width)

    @property
    def head(self) -> int:
        """Rows pushed so far."""
        return int(self._head[0])

    def since(self, count: int) -> tuple[np.ndarray, int]:
        """The rows pushed after the first ``count`` (as many of them as the ring still holds),
        oldest first, as an array of shape (n, width), and the new count to pass next time."""
        head = self.head
        first = max(count, head - self.capacity + 1)
        if first >= head:
            return np.empty((0, self.width)), max(count, head)
        slots = np.arange(first, head) % self.capacity
        rows = self._rows[slots].copy()
        after = self.head   # a row the producer overwrote during the copy is dropped
        keep = np.arange(first, head) > after - self.capacity
        return rows[keep], head

    def close(self) -> None:
        """Unmap the block (idempotent)."""
        if not self._map.closed:
            del self._head, self._rows
            self._map.close()


class WordsPeek:
    """The words of block ``name`` (laid out as ``names``), read-only."""

    def __init__(self, name: str, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self._map = _map(name)
        self._u = np.frombuffer(self._map, dtype=np.uint64, count=len(self.names))

    def u(self, name: str) -> int:
        """Word ``name`` as an unsigned integer (a counter, a flag)."""
        return int(self._u[self.names.index(name)])

    def close(self) -> None:
        """Unmap the block (idempotent)."""
        if not self._map.closed:
            del self._u
            self._map.close()
