"""``ticks.parquet``: a run's tick table as columns (pyarrow), one column per field, float64
unless its field declares another type (:attr:`hil.tick.Field.stored`, with its reason), each in
its type's encoding, zstd-compressed (:func:`writer_options`).

Each column's unit and meaning are in its field's metadata (``unit``, ``doc``); the run's
resolved config is in the file's metadata at ``hil.config`` and its end state at
``hil.status`` (written when the table is closed). Rows are written in row groups, one every
``flush_interval_s`` of wall time (0.25 s), so memory stays bounded and the file grows as the
run goes.

A Parquet file is only readable once its footer is written, so :class:`BackgroundParquetWriter`
keeps the file in a child process (``python -m hil.data.parquet_ticks``) that ignores Ctrl-C,
runs in its own session (so a signal to the run's process group, a Ctrl-C or a ``kill -9
-PGID``, does not reach it) and writes the footer when its pipe closes, then exits: when the
run's own process is killed (``kill -9``, alone or with its group) the child still finishes the
file, with ``hil.status: unfinished``, and only the rows the run had not yet sent are lost (at
most ``flush_interval_s`` of ticks). :class:`ParquetTickWriter` writes
in this process (a campaign's points, which rerun when killed, write their table once the run
is over: :meth:`ParquetTickWriter.write_block`). A simulation's table is written from shared
memory instead (:mod:`hil.data.shared_ticks`).
"""

from __future__ import annotations

import base64
import contextlib
import fcntl
import json
import os
import signal
import struct
import subprocess
import sys
import time
from array import array
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from hil.data.child_writer import end_writer_child
from hil.data.pipe import ending_signals_deferred
from hil.tick import actuators_in

TICKS_PARQUET = "ticks.parquet"
TICKS_CSV = "ticks.csv"

FLUSH_INTERVAL_S = 0.25
"""Longest wall time between two row groups (and two sends to the child) [s]."""

COMPRESSION = "zstd"
"""The columns' compression, after their encoding (:func:`writer_options`)."""

ENCODINGS = {"float64": "BYTE_STREAM_SPLIT", "float32": "BYTE_STREAM_SPLIT",
             "int64": "DELTA_BINARY_PACKED", "bool": "RLE"}
"""Each stored type's Parquet encoding, with no dictionary: byte-stream split for floats
(each value's bytes grouped by place, so the sign, exponent and high mantissa bytes of a
signal compress), deltas for integers (a tick count costs nothing), runs for flags."""

STORED_KEY = b"stored"
"""A field's metadata key for why its column is stored as it is, when not as float64
(:attr:`hil.tick.Field.reason`)."""

ARROW_TYPES = {"float64": pa.float64(), "float32": pa.float32(), "int64": pa.int64(),
               "bool": pa.bool_()}

Stored = Mapping[str, tuple[str, str]]
"""The columns not stored as float64: what each is stored as and why
(:attr:`hil.tick.Layout.stored`)."""


def writer_options(table_schema: pa.Schema) -> dict[str, object]:
    """The :class:`pyarrow.parquet.ParquetWriter` options of a tick table: each column in
    its type's encoding (:data:`ENCODINGS`), no dictionary, :data:`COMPRESSION`."""
    names = {str(t): name for name, t in ARROW_TYPES.items()}
    return {"compression": COMPRESSION, "use_dictionary": False,
            "column_encoding": {f.name: ENCODINGS[names.get(str(f.type), "float64")]
                                for f in table_schema}}


CONFIG_KEY = "hil.config"
STATUS_KEY = "hil.status"
EVERY_KEY = "hil.every"
"""The file's metadata key for the decimation of a table that keeps every n-th tick only (a
campaign's point by default: ``campaign.full_table``); absent in a full table."""
UNFINISHED = "unfinished"
"""The status of a table whose run never closed it (its process was killed)."""

_CHECK_EVERY = 64
"""Rows between two looks at the clock."""

_FRAME = struct.Struct("<cI")
"""A frame to the child: kind (b"H" header JSON, b"R" float64 rows, b"C" the config's YAML,
b"T" trailer JSON) and the payload's length [bytes]."""

_CHUNK_BYTES = 1 << 20
_PIPE_SIZE_BYTES = 1 << 20

DOCS: dict[str, str] = {
    "tick": "control tick number, from 0, contiguous", "t": "time of the tick",
    "x": "vehicle position x (earth frame)", "y": "vehicle position y (earth frame)",
    "psi": "heading", "u": "surge velocity (body frame)", "v": "sway velocity (body frame)",
    "r": "yaw rate", "w": "path parameter of the virtual target", "w_dot": "its rate (Eq. 8)",
    "x_F": "virtual target on the path, x", "y_F": "virtual target on the path, y",
    "psi_F": "path tangent angle at the target (Eq. 3)", "kappa": "path curvature at the target",
    "x_e": "along-track error (path frame)", "y_e": "cross-track error (path frame)",
    "psi_e": "heading error psi - psi_d", "e_psi": "heading error psi - psi_F",
    "psi_d": "LOS desired heading (Eq. 5)", "beta": "sideslip angle atan2(v, u)",
    "u_d": "desired surge velocity", "r_d": "virtual yaw rate (Eq. 8)",
    "r_d_dot": "its derivative", "tau_u_cmd": "surge force demanded (before saturation)",
    "tau_r_cmd": "yaw moment demanded (before saturation)", "tau_u": "surge force applied",
    "tau_r": "yaw moment applied", "d_u": "true lumped surge disturbance",
    "d_v": "true lumped sway disturbance", "d_r": "true lumped yaw disturbance",
    "x_meas": "x as the sensors measured it", "y_meas": "y as the sensors measured it",
    "psi_meas": "psi as the sensors measured it", "u_meas": "u as the sensors measured it",
    "v_meas": "v as the sensors measured it", "r_meas": "r as the sensors measured it",
    "tau_v": "sway force the reported actuators produced",
    "lateness_us": "how late the tick woke",
    "exchange_us": "how long the tick's device exchanges took together",
}
"""What each column hil records itself means, whatever the controller
(docs/run-directory.md has them with their units); a controller's declared diagnostics bring
their own (:class:`controller.contract.Diagnostic`, the ``docs`` of :func:`schema`)."""


def schema(columns: Sequence[str], units: Mapping[str, str],
           metadata: Mapping[str, str] | None = None,
           docs: Mapping[str, str] | None = None, stored: Stored | None = None) -> pa.Schema:
    """The schema of a tick table: each field float64 unless ``stored`` says otherwise (then
    with the reason at :data:`STORED_KEY`), with its ``unit`` and ``doc`` (from ``docs``, the
    controller's declared diagnostics', then :data:`DOCS` and the actuators' columns)."""
    stored = stored or {}
    docs = {**DOCS, **(docs or {})}
    for pair in actuators_in(columns):
        docs[pair.setpoint] = f"{pair.label} setpoint sent to the device of {pair.actuator}"
        docs[pair.feedback] = f"{pair.label} the device of {pair.actuator} reported"
    fields = [pa.field(name, ARROW_TYPES[stored[name][0]] if name in stored else pa.float64(),
                       metadata={
        "unit": units.get(name, ""),
        "doc": docs.get(name, "exchange latency of a device" if name.endswith("_latency_us")
                        else ""),
        **({STORED_KEY.decode(): stored[name][1]} if name in stored else {})})
              for name in columns]
    return pa.schema(fields, metadata=dict(metadata or {}))


ARROW_SCHEMA_KEY = "ARROW:schema"
"""Where a Parquet file keeps its Arrow schema (base64 of the IPC-serialized schema), which
``pq.read_table`` reads its ``schema.metadata`` and the fields' metadata from."""


def footer_metadata(table_schema: pa.Schema, metadata: Mapping[str, str]) -> dict[str, str]:
    """The file metadata to write with the footer: ``metadata`` itself (what
    ``ParquetFile.metadata`` shows) and the Arrow schema again with ``metadata`` in it, so that
    ``pq.read_table(path).schema.metadata`` shows it too (the writer stored the schema as it
    was when the file was opened, before the status was known)."""
    full = table_schema.with_metadata({**(table_schema.metadata or {}), **metadata})
    encoded = base64.b64encode(full.serialize().to_pybytes()).decode("ascii")
    return {**metadata, ARROW_SCHEMA_KEY: encoded}


class ParquetTickWriter:
    """Writes ``ticks.parquet`` in this process: ``write(row)`` buffers one tick (floats in
    column order); a row group goes to the file every ``flush_interval_s`` [s] of wall time, on
    :meth:`flush` and on :meth:`close`, which writes the footer with the run's ``status``.
    ``docs``: the meaning of columns :data:`DOCS` does not know (a controller's
    diagnostics); ``stored``: the columns not stored as float64 (:attr:`hil.tick.Layout.stored`);
    ``every``: the table keeps every n-th tick only (:data:`EVERY_KEY`)."""

    def __init__(self, path: str | Path, columns: Sequence[str], units: Mapping[str, str],
                 config_yaml: str = "", flush_interval_s: float = FLUSH_INTERVAL_S,
                 docs: Mapping[str, str] | None = None, stored: Stored | None = None,
                 every: int = 1) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        if not self.columns or len(set(self.columns)) != len(self.columns):
            raise ValueError(f"a tick table needs distinct column names, got {self.columns}")
        self.flush_interval_s = flush_interval_s
        self.rows_written = 0
        self._width = len(self.columns)
        self._schema = schema(self.columns, units, docs=docs, stored=stored)
        self._config = config_yaml
        self._every = every
        self._writer: pq.ParquetWriter | None = pq.ParquetWriter(
            self.path, self._schema, **writer_options(self._schema))
        self._buffer = array("d")
        self._rows = 0
        self._last_flush = time.monotonic()

    def set_config(self, config_yaml: str) -> None:
        """The run's resolved config, for the file's metadata (written with the footer)."""
        self._config = config_yaml

    def write(self, row: Sequence[float]) -> None:
        """Buffer one tick's values, in column order."""
        if len(row) != self._width:
            raise ValueError(f"a tick row has {len(row)} values for {self._width} columns")
        self._buffer.extend(row)
        self._rows += 1
        if self._rows % _CHECK_EVERY == 0 and (
                time.monotonic() - self._last_flush >= self.flush_interval_s):
            self.flush()

    def write_bytes(self, data: bytes) -> None:
        """Buffer whole rows given as native float64 bytes (what the child receives)."""
        self._buffer.frombytes(data)
        self._rows = len(self._buffer) // self._width
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def write_block(self, values: np.ndarray) -> None:
        """Write the rows ``values`` (float64, one row per tick in column order) as one row
        group, each column cast to its stored type."""
        if self._writer is None:
            raise ValueError(f"the tick table {self.path} is closed")
        if values.ndim != 2 or values.shape[1] != self._width:
            raise ValueError(f"a block of {values.shape} for {self._width} columns")
        if not len(values):
            return
        arrays = [pa.array(values[:, i].astype(field.type.to_pandas_dtype(), copy=False))
                  for i, field in enumerate(self._schema)]
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self._schema),
                                 row_group_size=len(values))
        self.rows_written += len(values)

    def flush(self) -> None:
        """Write the buffered rows as one row group."""
        if self._writer is None:
            return
        if self._buffer:
            self.write_block(np.frombuffer(self._buffer, dtype=np.float64).reshape(
                -1, self._width))
            self._buffer = array("d")
            self._rows = 0
        self._last_flush = time.monotonic()

    def close(self, status: str = UNFINISHED) -> None:
        """Write the last row group and the footer (with ``hil.status: status``); idempotent."""
        writer = self._writer
        if writer is None:
            return
        try:
            self.flush()
            writer.add_key_value_metadata(footer_metadata(self._schema, {
                CONFIG_KEY: self._config, STATUS_KEY: status,
                **({EVERY_KEY: str(self._every)} if self._every != 1 else {})}))
        finally:
            self._writer = None
            writer.close()


class BackgroundParquetWriter:
    """A :class:`ParquetTickWriter` in a child process; this process packs each row into a
    float64 buffer and sends it every ``flush_interval_s`` [s] (or 1 MB). :meth:`close` sends
    the ``status`` and waits for the child to finish the file. The child is the leader of its
    own session and process group (:attr:`pid`); it exits when its pipe closes."""

    def __init__(self, path: str | Path, columns: Sequence[str], units: Mapping[str, str],
                 config_yaml: str = "", flush_interval_s: float = FLUSH_INTERVAL_S,
                 docs: Mapping[str, str] | None = None, stored: Stored | None = None) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self.flush_interval_s = flush_interval_s
        self.rows_written = 0
        self._width = len(self.columns)
        self._buffer = array("d")
        self._rows = 0
        self._child: subprocess.Popen[bytes] | None = subprocess.Popen(
            [sys.executable, "-m", "hil.data.parquet_ticks", str(self.path)],
            stdin=subprocess.PIPE, close_fds=True, start_new_session=True)
        self.pid: int = self._child.pid
        """The writer child's process id (also its session and process group id)."""
        if self._child.stdin is not None and hasattr(fcntl, "F_SETPIPE_SZ"):
            with contextlib.suppress(OSError):
                fcntl.fcntl(self._child.stdin.fileno(), fcntl.F_SETPIPE_SZ, _PIPE_SIZE_BYTES)
        self._send(b"H", json.dumps({"columns": self.columns, "units": dict(units),
                                     "docs": dict(docs or {}), "config": config_yaml,
                                     "stored": dict(stored or {}),
                                     "flush_interval_s": flush_interval_s}).encode())
        self._last_flush = time.monotonic()

    def set_config(self, config_yaml: str) -> None:
        """The run's resolved config, for the file's metadata."""
        self._send(b"C", config_yaml.encode())

    def _send(self, kind: bytes, payload: bytes) -> None:
        child = self._child
        if child is None or child.stdin is None:
            raise OSError(f"the writer of {self.path} is closed")
        try:
            with ending_signals_deferred():   # a frame is sent whole or not at all
                child.stdin.write(_FRAME.pack(kind, len(payload)) + payload)
                child.stdin.flush()
        except BrokenPipeError:
            raise OSError(f"the writer of {self.path} exited (code {child.poll()})") from None

    def write(self, row: Sequence[float]) -> None:
        """Buffer one tick's values, in column order."""
        if len(row) != self._width:
            raise ValueError(f"a tick row has {len(row)} values for {self._width} columns")
        self._buffer.extend(row)
        self._rows += 1
        if len(self._buffer) * 8 >= _CHUNK_BYTES or (self._rows % _CHECK_EVERY == 0 and (
                time.monotonic() - self._last_flush >= self.flush_interval_s)):
            self.flush()

    def flush(self) -> None:
        """Send the buffered rows to the child."""
        if self._buffer and self._child is not None:
            with ending_signals_deferred():   # the rows are sent and counted, or neither
                self._send(b"R", self._buffer.tobytes())
                self.rows_written += self._rows
                self._buffer, self._rows = array("d"), 0
        self._last_flush = time.monotonic()

    def close(self, status: str = UNFINISHED) -> None:
        """Send the rest and ``status``, close the pipe, wait for the file; idempotent."""
        child = self._child
        if child is None:
            return
        try:
            self.flush()
            self._send(b"T", json.dumps({"status": status}).encode())
        finally:
            self._child = None
            code = end_writer_child(child, self.path)
        if code != 0:
            raise OSError(f"the writer of {self.path} failed (exit code {code})")


def stored_of(header: Mapping[str, object]) -> dict[str, tuple[str, str]]:
    """The ``stored`` of a writer child's JSON header (lists back to pairs)."""
    given = header.get("stored") or {}
    assert isinstance(given, dict)
    return {name: (str(pair[0]), str(pair[1])) for name, pair in given.items()}


def _read_exactly(stream: IO[bytes], n: int) -> bytes:
    chunks, left = [], n
    while left:
        chunk = stream.read(left)
        if not chunk:
            break
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def end_on_sigterm(signum: int, frame: object) -> None:
    raise SystemExit(0)   # unwinds through the child's finally, which writes the footer


def _child(path: str) -> None:
    """Entry point of :class:`BackgroundParquetWriter`'s child: frames on stdin, the file at
    ``path``; the footer when the pipe closes, whatever closed it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when the table ends
    # SIGTERM (a service manager stopping everything) ends the table as EOF does: footer first
    signal.signal(signal.SIGTERM, end_on_sigterm)
    stdin = os.fdopen(0, "rb", buffering=1 << 20)
    writer: ParquetTickWriter | None = None
    status = UNFINISHED
    width_bytes = 8
    pending = b""
    try:
        while True:
            head = _read_exactly(stdin, _FRAME.size)
            if len(head) < _FRAME.size:
                break
            kind, length = _FRAME.unpack(head)
            payload = _read_exactly(stdin, length)
            if len(payload) < length and kind != b"R":  # the parent died mid-frame
                break
            if kind == b"H":
                header = json.loads(payload)
                writer = ParquetTickWriter(path, header["columns"], header["units"],
                                           header["config"], header["flush_interval_s"],
                                           header.get("docs"), stored_of(header))
                width_bytes = 8 * len(writer.columns)
            elif kind == b"R" and writer is not None:
                data = pending + payload
                whole = len(data) - len(data) % width_bytes
                pending = data[whole:]
                writer.write_bytes(data[:whole])
            elif kind == b"C" and writer is not None:
                writer.set_config(payload.decode())
            elif kind == b"T":
                status = json.loads(payload)["status"]
    finally:
        if writer is not None:
            writer.close(status)


def read_parquet_ticks(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, str],
                                                  dict[str, str]]:
    """The columns of a ``ticks.parquet`` by name, each column's unit, and the file's metadata
    (``hil.config``, ``hil.status``)."""
    table = pq.read_table(path)
    columns = {name: table.column(name).to_numpy() for name in table.column_names}
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in table.schema}
    meta = {k.decode(): v.decode() for k, v in (pq.read_metadata(path).metadata or {}).items()
            if not k.startswith(b"ARROW:")}
    return columns, units, meta


def column_meanings(path: str | Path) -> tuple[dict[str, str], dict[str, str]]:
    """Each column's ``unit`` and ``doc`` as a ``ticks.parquet`` records them (its schema
    alone: no row is read)."""
    fields = list(pq.read_schema(path))
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in fields}
    docs = {f.name: (f.metadata or {}).get(b"doc", b"").decode() for f in fields}
    return units, docs


def count_parquet_rows(path: str | Path) -> int:
    """How many ticks a finished ``ticks.parquet`` holds (from its footer)."""
    return int(pq.read_metadata(path).num_rows)


def export_csv(run_dir: str | Path) -> Path:
    """Write ``ticks.csv`` beside the ``ticks.parquet`` of ``run_dir``; returns its path."""
    run_dir = Path(run_dir)
    table = pq.read_table(run_dir / TICKS_PARQUET)
    out = run_dir / TICKS_CSV
    pa_csv.write_csv(table, out, pa_csv.WriteOptions(quoting_header="none"))
    return out


if __name__ == "__main__":
    _child(sys.argv[1])
