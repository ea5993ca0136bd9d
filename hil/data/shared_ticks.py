"""``ticks.parquet`` of a simulation, written by a child process from the run's own table in
shared memory: recording costs the loop one integer store every :data:`PUBLISH_EVERY` ticks.

The loop (:func:`hil.sim.loop.simulate`) fills its tick table, one float64 row per tick, in a
buffer that :class:`SharedTickWriter` maps from an anonymous memory file (``memfd_create``)
the writer child maps too; every :data:`PUBLISH_EVERY` ticks it stores how many rows are
complete (:meth:`SharedTickWriter.publish`) in the buffer's head. The child (``python -m
hil.data.shared_ticks``: its own session, SIGINT ignored, as
:class:`hil.data.parquet_ticks.BackgroundParquetWriter`'s) writes the new complete rows as a
row group every ``flush_interval_s`` [s], and when its pipe closes (the run closed it, or the
run's process died: ``kill -9``) writes the rest of what was published and the footer, then
exits. A killed run so loses only the rows it had not yet published: under
:data:`PUBLISH_EVERY` ticks, a few milliseconds of wall time. No row crosses a pipe.
"""

from __future__ import annotations

import json
import mmap
import os
import select
import signal
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from hil.data.child_writer import end_writer_child
from hil.data.parquet_ticks import (
    FLUSH_INTERVAL_S,
    UNFINISHED,
    ParquetTickWriter,
    Stored,
    end_on_sigterm,
    stored_of,
)
from hil.data.pipe import ending_signals_deferred

PUBLISH_EVERY = 1024
"""Ticks between two publications of the complete rows' count by the loop (~10 ms of wall
time at the simulation's 100,000 ticks/s): what a ``kill -9`` of the run can lose."""

HEAD_BYTES = 64
"""The buffer's head: the count of complete rows (int64), then padding to a cache line."""


def _memory_file() -> int:
    """A file descriptor of an anonymous file in memory (``memfd_create``; where the system
    has none, an unlinked temporary file), close-on-exec: ``pass_fds`` gives it to the
    child."""
    if hasattr(os, "memfd_create"):
        return os.memfd_create("hil-ticks")
    with tempfile.TemporaryFile() as f:
        return os.dup(f.fileno())


class SharedTickWriter:
    """``ticks.parquet`` at ``path`` for a run of at most ``capacity`` ticks of ``columns``:
    :attr:`rows` is the table the run fills (float64, ``capacity x len(columns)``, in shared
    memory), :meth:`publish` says how many rows are complete, :meth:`close` sends the run's
    ``status`` and waits for the child to finish the file. ``units``, ``docs``, ``stored``
    as :class:`hil.data.parquet_ticks.ParquetTickWriter` takes them."""

    def __init__(self, path: str | Path, columns: Sequence[str], units: Mapping[str, str],
                 capacity: int, config_yaml: str = "",
                 flush_interval_s: float = FLUSH_INTERVAL_S,
                 docs: Mapping[str, str] | None = None, stored: Stored | None = None) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        if not self.columns or len(set(self.columns)) != len(self.columns):
            raise ValueError(f"a tick table needs distinct column names, got {self.columns}")
        self.flush_interval_s = flush_interval_s
        self.capacity = max(0, int(capacity))
        size = HEAD_BYTES + 8 * len(self.columns) * max(1, self.capacity)
        fd = _memory_file()
        try:
            os.ftruncate(fd, size)
            self._map = mmap.mmap(fd, size)
            self._child: subprocess.Popen[bytes] | None = subprocess.Popen(
                [sys.executable, "-m", "hil.data.shared_ticks", str(self.path), str(fd)],
                stdin=subprocess.PIPE, pass_fds=(fd,), start_new_session=True)
        finally:
            os.close(fd)
        self.pid: int = self._child.pid
        """The writer child's process id (also its session and process group id)."""
        self._count = np.ndarray((1,), np.int64, self._map, 0)
        self._count[0] = 0
        self.rows: np.ndarray = np.ndarray((self.capacity, len(self.columns)), np.float64,
                                           self._map, HEAD_BYTES)
        """The table the run fills in place, row k for tick k (only published rows are
        read)."""
        self.rows_written = 0
        self._send({"columns": self.columns, "units": dict(units), "docs": dict(docs or {}),
                    "config": config_yaml, "stored": dict(stored or {}),
                    "capacity": self.capacity, "flush_interval_s": flush_interval_s})

    def _send(self, message: Mapping[str, object]) -> None:
        child = self._child
        if child is None or child.stdin is None:
            raise OSError(f"the writer of {self.path} is closed")
        try:
            with ending_signals_deferred():   # a line is sent whole or not at all
                child.stdin.write(json.dumps(message).encode() + b"\n")
                child.stdin.flush()
        except BrokenPipeError:
            raise OSError(f"the writer of {self.path} exited (code {child.poll()})") from None

    def set_config(self, config_yaml: str) -> None:
        """The run's resolved config, for the file's metadata."""
        self._send({"config": config_yaml})

    def publish(self, rows: int) -> None:
        """Rows ``0 .. rows - 1`` of :attr:`rows` are complete (never fewer than before)."""
        self._count[0] = rows
        self.rows_written = rows

    def write(self, row: Sequence[float]) -> None:
        """Append one tick's values (for a caller that does not fill :attr:`rows` itself)."""
        k = self.rows_written
        if k >= self.capacity:
            raise ValueError(f"the tick table {self.path} holds {self.capacity} ticks")
        self.rows[k] = row
        self.publish(k + 1)

    def flush(self) -> None:
        """Nothing to send: the child reads the published rows itself."""

    def close(self, status: str = UNFINISHED) -> None:
        """Send ``status``, close the pipe, wait for the file; idempotent."""
        child = self._child
        if child is None:
            return
        try:
            self._send({"status": status, "rows": int(self._count[0])})
        finally:
            self._child = None
            code = end_writer_child(child, self.path)
        if code != 0:
            raise OSError(f"the writer of {self.path} failed (exit code {code})")


def _child(path: str, fd: int) -> None:
    """Entry point of :class:`SharedTickWriter`'s child: JSON lines on stdin (the header,
    the config, the status), the rows in the memory file ``fd``; the footer when the pipe
    closes, whatever closed it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when the table ends
    signal.signal(signal.SIGTERM, end_on_sigterm)
    buffer = mmap.mmap(fd, os.fstat(fd).st_size)
    os.close(fd)
    stdin = os.fdopen(0, "rb", buffering=0)
    header = json.loads(stdin.readline() or b"{}")
    if "columns" not in header:
        return
    writer = ParquetTickWriter(path, header["columns"], header["units"], header["config"],
                               header["flush_interval_s"], header["docs"], stored_of(header))
    width, capacity = len(writer.columns), int(header["capacity"])
    count = np.ndarray((1,), np.int64, buffer, 0)
    rows = np.ndarray((capacity, width), np.float64, buffer, HEAD_BYTES)
    status, written, pending = UNFINISHED, 0, b""

    def write_published(limit: int | None = None) -> int:
        ready = min(int(count[0]) if limit is None else limit, capacity)
        if ready > written:
            writer.write_block(rows[written:ready])
        return max(ready, written)

    try:
        while True:
            readable, _, _ = select.select([stdin], [], [], writer.flush_interval_s)
            if readable:
                data = stdin.read(1 << 16)
                if not data:
                    break
                pending += data
                *lines, pending = pending.split(b"\n")
                for line in lines:
                    message = json.loads(line)
                    if "config" in message:
                        writer.set_config(message["config"])
                    if "status" in message:
                        status = message["status"]
                        written = write_published(int(message["rows"]))
                continue
            written = write_published()
    finally:
        if status == UNFINISHED:   # the run died: what it published is the table
            written = write_published()
        writer.close(status)


if __name__ == "__main__":
    _child(sys.argv[1], int(sys.argv[2]))
