"""The run directory: where everything a run did is written down.

A run directory (default ``runs/<YYYYmmdd-HHMMSS>-<name>/``) holds

- ``config.yaml``: the resolved configuration the run used,
- ``ticks.parquet``: one row per control tick, each column with its unit
  (:mod:`hil.data.parquet_ticks`; ``docs/run-directory.md``), and ``ticks.csv`` beside it when
  the config says ``record.csv: true`` (:class:`~hil.config.record.RecordSpec`),
- ``events.jsonl``: one JSON object per line (``kind``, ``tick``, ``t`` and free fields),
- ``metrics.json``: the run's summary (controller, status, MSEs, input extremes, ...),
- ``fig*.png``: the figures drawn by :mod:`hil.data.report`.

:mod:`hil.data.rundir` reads them back.

The writers are generic over column names so that the bench can add its own columns. They
buffer in memory and push to the operating system at least every ``flush_interval_s`` of wall
time (checked every few rows); the bench's supervisor also flushes by time, every 0.1 s, to its
table's writer process, so a ``kill -9`` of a bench run loses at most 0.15 s of ticks.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from array import array
from collections.abc import Mapping, Sequence
from datetime import datetime
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self

from hil.data.child_writer import end_writer_child
from hil.data.pipe import ending_signals_deferred
from hil.data.rundir import CONFIG_FILE, EVENTS_FILE, METRICS_FILE, TICKS_FILE, TICKS_PARQUET
from hil.data.rundir import count_rows as count_rows  # the readers, where callers used to look
from hil.data.rundir import read_events as read_events
from hil.data.rundir import read_json as read_json

FLUSH_INTERVAL_S = 0.5
"""Longest wall time buffered ticks wait before they are handed to the OS [s]."""

FLOAT_FORMAT = "%.12g"
"""Tick values are written with 12 significant digits: well past sensor resolution, and the
formatting costs half of ``repr`` (the dominant cost of recording at 1 kHz)."""

PIPE_CHUNK_BYTES = 32 * 1024
"""What :class:`BackgroundTickWriter` sends at once: well under a pipe's capacity."""

PIPE_SIZE_BYTES = 1 << 20
"""Pipe capacity asked for (Linux' default ceiling), so the child can lag ~1 MB of rows."""

_CHECK_EVERY = 64
"""Rows between two looks at the clock (reading it costs as much as buffering a row)."""

def make_run_dir(base: str | Path, name: str, now: datetime | None = None) -> Path:
    """Create and return ``base/<YYYYmmdd-HHMMSS>-<name>`` (with ``-2``, ``-3``... appended
    when that directory already exists). ``name`` is reduced to ``[A-Za-z0-9_.-]``."""
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "run"
    base = Path(base)
    base.mkdir(parents=True, exist_ok=True)
    candidate = base / f"{stamp}-{safe}"
    n = 1
    while True:
        try:
            candidate.mkdir()
            return candidate
        except FileExistsError:
            n += 1
            candidate = base / f"{stamp}-{safe}-{n}"


class _Closing:
    """``with obj:`` closes ``obj`` on the way out."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _check_columns(columns: Sequence[str]) -> tuple[str, ...]:
    if not columns:
        raise ValueError("a tick table needs at least one column")
    if len(set(columns)) != len(columns):
        raise ValueError(f"duplicate column names in {list(columns)}")
    return tuple(columns)


def _row_format(width: int) -> str:
    return ",".join([FLOAT_FORMAT] * width) + "\n"


def _write_header(path: Path, columns: Sequence[str]) -> None:
    with open(path, "w", encoding="ascii", newline="") as f:
        f.write(",".join(columns) + "\n")


class TickWriter(_Closing):
    """Writes ``ticks.csv``: a header of column names, then one row of numbers per tick.

    ``write(row)`` only buffers the row (a tuple of floats or ints in column order); the rows
    are formatted and written when the buffer is older than ``flush_interval_s`` [s], on
    :meth:`flush` and on :meth:`close`. Formatting costs ~10 us per row of 40 columns in this
    process; :class:`BackgroundTickWriter` moves it to another process.
    """

    def __init__(self, path: str | Path, columns: Sequence[str],
                 flush_interval_s: float = FLUSH_INTERVAL_S) -> None:
        self.path = Path(path)
        self.columns = _check_columns(columns)
        self.flush_interval_s = flush_interval_s
        self.rows_written = 0
        self._format = _row_format(len(self.columns))
        self._buffer: list[Sequence[float]] = []
        _write_header(self.path, self.columns)
        self._file: IO[str] | None = open(  # noqa: SIM115 - closed by close()
            self.path, "a", encoding="ascii", newline="")
        self._last_flush = time.monotonic()

    def write(self, row: Sequence[float]) -> None:
        """Buffer one tick's values, in column order."""
        buffer = self._buffer
        buffer.append(row)
        if len(buffer) % _CHECK_EVERY == 0 and (
                time.monotonic() - self._last_flush >= self.flush_interval_s):
            self.flush()

    def flush(self) -> None:
        """Format the buffered rows and hand them to the OS."""
        if self._file is None:
            return
        rows, self._buffer = self._buffer, []
        if rows:
            width = len(self.columns)
            bad = next((r for r in rows if len(r) != width), None)
            if bad is not None:
                raise ValueError(f"a tick row has {len(bad)} values for {width} columns")
            fmt = self._format
            self._file.write("".join([fmt % tuple(r) for r in rows]))
            self.rows_written += len(rows)
        self._file.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Flush and close; idempotent."""
        if self._file is None:
            return
        try:
            self.flush()
        finally:
            self._file.close()
            self._file = None


class BackgroundTickWriter(_Closing):
    """A :class:`TickWriter` whose formatting runs in a child process (``python -m
    hil.data.record``), for loops that tick faster than the ~100,000 rows/s one core can format.

    This process only packs each row into a float64 buffer (~2 us per row) and pipes it to the
    child every ``PIPE_CHUNK_BYTES`` or ``flush_interval_s`` [s], whichever comes first; the
    child formats and writes each chunk as it arrives. A chunk fits in the pipe, so this
    process blocks only when the child falls a whole pipe (~1 MB) behind. The child ignores
    SIGINT and writes what it has received when the pipe closes, so Ctrl-C or a ``kill -9`` of
    this process loses at most the unsent chunk. :meth:`close` waits for the child to finish
    the file.
    """

    def __init__(self, path: str | Path, columns: Sequence[str],
                 flush_interval_s: float = FLUSH_INTERVAL_S) -> None:
        self.path = Path(path)
        self.columns = _check_columns(columns)
        self.flush_interval_s = flush_interval_s
        self.rows_written = 0
        self._width = len(self.columns)
        self._chunk = max(self._width, PIPE_CHUNK_BYTES // 8)
        self._buffer = array("d")
        _write_header(self.path, self.columns)
        self._child: subprocess.Popen[bytes] | None = subprocess.Popen(
            [sys.executable, "-m", "hil.data.record", str(self.path), str(self._width)],
            stdin=subprocess.PIPE, close_fds=True)
        if self._child.stdin is not None and hasattr(fcntl, "F_SETPIPE_SZ"):
            with contextlib.suppress(OSError):  # over /proc/sys/fs/pipe-max-size: keep 64 KB
                fcntl.fcntl(self._child.stdin.fileno(), fcntl.F_SETPIPE_SZ, PIPE_SIZE_BYTES)
        self._last_flush = time.monotonic()
        self._rows_buffered = 0

    def write(self, row: Sequence[float]) -> None:
        """Buffer one tick's values, in column order."""
        if len(row) != self._width:
            raise ValueError(f"a tick row has {len(row)} values for {self._width} columns")
        buffer = self._buffer
        buffer.extend(row)
        self._rows_buffered += 1
        if len(buffer) >= self._chunk or (self._rows_buffered % _CHECK_EVERY == 0 and (
                time.monotonic() - self._last_flush >= self.flush_interval_s)):
            self.flush()

    def flush(self) -> None:
        """Send the buffered rows to the child (blocks while the child is a pipe-full behind)."""
        child = self._child
        if child is None or child.stdin is None:
            return
        if self._buffer:
            with ending_signals_deferred():   # the rows are sent and counted, or neither
                try:
                    child.stdin.write(self._buffer.tobytes())
                    child.stdin.flush()
                except BrokenPipeError:
                    raise OSError(f"the writer of {self.path} exited "
                                  f"(code {child.poll()})") from None
                self._buffer = array("d")
                self.rows_written += self._rows_buffered
                self._rows_buffered = 0
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Send the rest, close the pipe and wait for the child to write it; idempotent."""
        child = self._child
        if child is None:
            return
        try:
            self.flush()
        finally:
            self._child = None
            code = end_writer_child(child, self.path)
        if code != 0:
            raise OSError(f"the writer of {self.path} failed (exit code {code})")


def _child_writer(path: str, width: int) -> None:
    """Entry point of :class:`BackgroundTickWriter`'s child: float64 rows on stdin, CSV lines
    appended to ``path``, flushed per chunk."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when the table ends
    row_bytes = 8 * width
    fmt = _row_format(width)
    pending = b""
    with open(path, "a", encoding="ascii", newline="") as f:
        while True:
            data = os.read(0, 1 << 20)
            if not data:
                break
            data = pending + data
            whole = len(data) - len(data) % row_bytes
            pending = data[whole:]
            values = array("d")
            values.frombytes(data[:whole])
            f.write("".join([fmt % tuple(values[i:i + width])
                             for i in range(0, len(values), width)]))
            f.flush()


def json_ready(value: Any) -> Any:
    """``value`` with non-finite floats as None and tuples as lists (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return json_ready(value.item())
    return value


class EventLog(_Closing):
    """Writes ``events.jsonl``: one JSON object per event, written through at once (events are
    rare and each one matters after a crash). Safe to call from several threads. A new log
    replaces an old file unless ``append``."""

    def __init__(self, path: str | Path, append: bool = False) -> None:
        self.path = Path(path)
        self.count = 0
        self._lock = threading.Lock()
        self._file: IO[str] | None = open(  # noqa: SIM115 - closed by close()
            self.path, "a" if append else "w", encoding="utf-8")

    def event(self, kind: str, tick: int, t: float, **fields: Any) -> None:
        """Record that ``kind`` happened at control tick ``tick``, simulated time ``t`` [s];
        ``fields`` are any JSON-ready details (``device="rudder"``, ``latency_us=812``)."""
        record = {"kind": kind, "tick": tick, "t": t, **fields}
        line = json.dumps(json_ready(record), allow_nan=False) + "\n"
        with self._lock:
            if self._file is None:
                raise ValueError(f"event log {self.path} is closed")
            self._file.write(line)
            self._file.flush()
            self.count += 1

    def close(self) -> None:
        """Close the file; idempotent."""
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None


def write_json(path: str | Path, data: Mapping[str, Any]) -> None:
    """Write ``data`` as indented strict JSON (NaN and inf become null)."""
    text = json.dumps(json_ready(data), indent=2, allow_nan=False)
    Path(path).write_text(text + "\n", encoding="utf-8")


class RunRecorder(_Closing):
    """Everything one run writes into its directory: ticks, events, metrics, config.

    ``tick(row)`` and ``event(...)`` during the run; ``finish(metrics)`` at the end writes
    ``metrics.json`` and closes the files (``close()`` alone closes without metrics).
    ``background=True`` writes the tick table in a child process (simulations, the bench).
    Given the columns' ``units``, the table is ``ticks.parquet`` (:mod:`hil.data.parquet_ticks`:
    row groups every 0.25 s at most, the config and the status in its metadata; with ``csv``,
    ``ticks.csv`` is exported beside it when it is closed), else ``ticks.csv``; ``docs`` gives
    the Parquet table the meaning of the columns hil does not know (a controller's declared
    diagnostics: :func:`hil.data.parquet_ticks.schema`) and ``stored`` the columns not
    stored as float64 (:attr:`hil.tick.Layout.stored`). ``background`` with a ``capacity`` (the
    run's planned ticks: a simulation) writes from the run's own table in shared memory
    (:class:`hil.data.shared_ticks.SharedTickWriter`: the loop fills ``ticks.rows``); without
    one, from rows piped to the child (the bench).
    """

    def __init__(self, run_dir: str | Path, columns: Sequence[str],
                 flush_interval_s: float = FLUSH_INTERVAL_S, background: bool = False,
                 units: Mapping[str, str] | None = None, csv: bool = False,
                 docs: Mapping[str, str] | None = None,
                 stored: Mapping[str, tuple[str, str]] | None = None,
                 capacity: int | None = None, every: int = 1) -> None:
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self._csv = csv and units is not None
        self.ticks: Any
        if units is not None:
            from hil.data import parquet_ticks, shared_ticks

            path, flush = self.run_dir / TICKS_PARQUET, min(flush_interval_s,
                                                            parquet_ticks.FLUSH_INTERVAL_S)
            if background and capacity is not None:
                self.ticks = shared_ticks.SharedTickWriter(
                    path, columns, units, capacity, flush_interval_s=flush, docs=docs,
                    stored=stored)
            elif background:
                self.ticks = parquet_ticks.BackgroundParquetWriter(
                    path, columns, units, flush_interval_s=flush, docs=docs, stored=stored)
            else:
                self.ticks = parquet_ticks.ParquetTickWriter(
                    path, columns, units, flush_interval_s=flush, docs=docs, stored=stored,
                    every=every)
        else:
            writer = BackgroundTickWriter if background else TickWriter
            self.ticks = writer(self.run_dir / TICKS_FILE, columns, flush_interval_s)
        self.events = EventLog(self.run_dir / EVENTS_FILE)
        self.tick = self.ticks.write
        self.event = self.events.event

    @property
    def columns(self) -> tuple[str, ...]:
        return self.ticks.columns

    @property
    def writer_pid(self) -> int | None:
        """The process id of the tick table's writer, when it writes in a child process."""
        pid = getattr(self.ticks, "pid", None)
        return pid if isinstance(pid, int) else None

    def write_config(self, yaml_text: str) -> None:
        """Write the resolved configuration as ``config.yaml`` (and into a Parquet table's
        metadata)."""
        (self.run_dir / CONFIG_FILE).write_text(yaml_text, encoding="utf-8")
        if hasattr(self.ticks, "set_config"):
            self.ticks.set_config(yaml_text)

    def finish(self, metrics: Mapping[str, Any]) -> str | None:
        """Close the tick table and the event log, then write ``metrics.json`` -- also when
        the table could not be finished (its writer died) or exported: that sentence is then
        in ``metrics.json`` at ``recording_error`` and returned (None when all went well)."""
        problem = None
        try:
            self.close(metrics.get("status"))
        except OSError as err:
            problem = f"the tick table of {self.run_dir} could not be finished: {err}"
        write_json(self.run_dir / METRICS_FILE,
                   metrics if problem is None else {**metrics, "recording_error": problem})
        return problem

    def close_ticks(self, status: str | None = None) -> None:
        """Close the tick table (a Parquet one records ``status``; with ``csv``, then export
        ``ticks.csv``); idempotent."""
        if status is not None and hasattr(self.ticks, "set_config"):
            self.ticks.close(str(status))
        else:
            self.ticks.close()
        if self._csv:
            from hil.data.parquet_ticks import export_csv

            self._csv = False
            try:
                export_csv(self.run_dir)
            except Exception as err:  # noqa: BLE001 - pyarrow's errors are not all OSError
                raise OSError(f"ticks.csv could not be exported: {err}") from err

    def close(self, status: str | None = None) -> None:
        """Flush and close the files; idempotent."""
        try:
            self.close_ticks(status)
        finally:
            self.events.close()


if __name__ == "__main__":
    _child_writer(sys.argv[1], int(sys.argv[2]))
