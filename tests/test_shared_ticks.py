"""A simulation's ticks.parquet written from the loop's own table in shared memory (issue 23):
the file holds what the run computed, each column stored as its layout declares, metrics from
the file equal to those in memory; a run killed with SIGKILL leaves a readable table that ends
at most 0.25 s (here: 1024 ticks) before the kill."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from test_parquet_ticks import _gone

import hil
from hil.bench.rebuild import rebuild_metrics
from hil.config.loader import load_config
from hil.data.parquet_ticks import (
    ENCODINGS,
    EVERY_KEY,
    STATUS_KEY,
    STORED_KEY,
    UNFINISHED,
    ParquetTickWriter,
    read_parquet_ticks,
)
from hil.data.rebuild import sim_metrics
from hil.data.rundir import read_ticks
from hil.data.shared_ticks import PUBLISH_EVERY, SharedTickWriter
from hil.sim.loop import rows_of, simulate
from hil.sim.run import run_to_dir
from hil.tick import Field, Layout

pytestmark = pytest.mark.transport

PAPER = Path(__file__).resolve().parents[1] / "bench_configs" / "sil_paper.yaml"

ARROW = {"float64": pa.float64(), "float32": pa.float32(), "int64": pa.int64(),
         "bool": pa.bool_()}


def _same_metrics(a: dict[str, object], b: dict[str, object]) -> None:
    """Every metric of ``a`` in ``b``, numbers equal to 1e-12 relative."""
    assert set(a) <= set(b), set(a) - set(b)
    for key, value in a.items():
        other = b[key]
        if isinstance(value, float) and isinstance(other, float):
            assert other == pytest.approx(value, rel=1e-12, abs=0.0, nan_ok=True), key
        else:
            assert other == value, key


def _stored_as_declared(path: Path, layout: Layout) -> None:
    """Each column of ``path`` of the type ``layout`` declares (float64 unless said), in its
    type's encoding, zstd, no dictionary; the reason of any other type in its metadata."""
    schema = pq.read_schema(path)
    assert schema.names == list(layout.names)
    meta = pq.read_metadata(path)
    for i, field in enumerate(layout.fields):
        arrow = schema.field(field.name)
        assert arrow.type == ARROW[field.stored], field.name
        reason = (arrow.metadata or {}).get(STORED_KEY, b"").decode()
        assert reason == field.reason, field.name
        for group in range(meta.num_row_groups):
            column = meta.row_group(group).column(i)
            assert column.compression == "ZSTD", field.name
            assert ENCODINGS[field.stored] in column.encodings, (field.name, column.encodings)
            assert not {"PLAIN_DICTIONARY", "RLE_DICTIONARY"} & set(column.encodings)
            assert column.dictionary_page_offset is None, field.name


@pytest.mark.timeout(60)
def test_a_run_s_table_is_the_loop_s_own_stored_as_its_layout_declares(tmp_path: Path) -> None:
    config = load_config(PAPER, ["duration_s=3"])
    result = run_to_dir(config, tmp_path / "run")
    path = tmp_path / "run" / "ticks.parquet"
    columns, _, meta = read_parquet_ticks(path)
    assert meta[STATUS_KEY] == "completed" and EVERY_KEY not in meta
    assert list(columns) == list(result.columns) and len(columns["tick"]) == 3000
    for name in result.columns:   # bit for bit, in its declared type
        assert np.array_equal(columns[name].astype(np.float64), result[name]), name
    assert columns["tick"].dtype == np.int64 and columns["x"].dtype == np.float64
    layout = rows_of(config.scenario).layout
    _stored_as_declared(path, layout)
    assert layout.stored == {"tick": ("int64", layout.fields[0].reason)}  # no float32 here
    from_file = sim_metrics(config.scenario, columns)
    assert {"mse_p", "mse_a", "mse_u", "mse_r", "tau_u_max"} <= set(from_file)
    _same_metrics(from_file, result.metrics)


def test_a_float32_column_needs_its_reason_and_carries_it(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="reason"):
        Field("shaft_rad_s", "rad/s", stored="float32")
    with pytest.raises(ValueError, match="stored as one of"):
        Field("shaft_rad_s", "rad/s", stored="float16", reason="half")
    layout = Layout((Field("tick", "1", stored="int64", reason="a count"), Field("t", "s"),
                     Field("shaft_rad_s", "rad/s", stored="float32",
                           reason="the drive reports a REAL"),
                     Field("enabled", "1", stored="bool", reason="a flag")))
    path = tmp_path / "ticks.parquet"
    writer = ParquetTickWriter(path, layout.names, layout.units, stored=layout.stored)
    rows = np.array([[k, k * 1e-3, np.float32(0.1 * k), k % 2] for k in range(3000)])
    writer.write_block(rows)
    writer.close("completed")
    _stored_as_declared(path, layout)
    columns = read_parquet_ticks(path)[0]
    assert columns["shaft_rad_s"].dtype == np.float32
    assert np.array_equal(columns["shaft_rad_s"], rows[:, 2].astype(np.float32))
    assert np.array_equal(columns["enabled"], rows[:, 3].astype(bool))


def test_a_decimated_table_keeps_every_nth_tick_and_says_so(tmp_path: Path) -> None:
    config = load_config(PAPER, ["duration_s=1"])
    result = run_to_dir(config, tmp_path / "run", background=False, every=20)
    columns, _, meta = read_parquet_ticks(tmp_path / "run" / "ticks.parquet")
    assert meta[EVERY_KEY] == "20"
    assert np.array_equal(columns["tick"], np.arange(0, 1000, 20))
    assert np.array_equal(columns["y_e"], result["y_e"][::20])
    full = simulate(config.scenario)   # the metrics are of every tick all the same
    _same_metrics(full.metrics, result.metrics)


KILLED_SIMULATION = textwrap.dedent("""
    import dataclasses, sys, time
    from hil.config.loader import load_config
    from hil.data.shared_ticks import SharedTickWriter
    from hil.sim.loop import rows_of, simulate
    scenario = load_config(sys.argv[2]).scenario
    layout = rows_of(scenario).layout
    writer = SharedTickWriter(sys.argv[1], layout.names, layout.units, 200_000,
                              stored=layout.stored)
    print(writer.pid, flush=True)
    def progress(fraction):
        print(round(fraction * 200_000), time.monotonic(), flush=True)
    simulate(scenario, progress=progress, table=writer)
    time.sleep(60)   # never closed: the test kills this process before
""")


@pytest.mark.timeout(90)
def test_a_simulation_killed_with_sigkill_leaves_its_table_to_the_last_published_rows(
        tmp_path: Path) -> None:
    """The paper's 200 s run, killed with SIGKILL while it computes: its writer, in a
    session of its own, writes what the loop had published (all but the last 1024 ticks at
    most, ~10 ms of wall time; the issue's bound is 0.25 s) and the footer; the file's rows
    are those of the same run in memory, and so are their metrics."""
    path = tmp_path / "ticks.parquet"
    run = subprocess.Popen([sys.executable, "-c", KILLED_SIMULATION, str(path), str(PAPER)],
                           stdout=subprocess.PIPE, text=True, start_new_session=True)
    assert run.stdout is not None
    try:
        writer = int(run.stdout.readline())
        assert os.getsid(writer) == writer != os.getpgid(run.pid)
        seen: list[tuple[int, float]] = []
        while not seen or seen[-1][0] < 60_000:   # 30 % of the run, then kill -9
            line = run.stdout.readline()
            assert line, "the run ended by itself"
            k, at = line.split()
            seen.append((int(k), float(at)))
        os.kill(run.pid, 9)
        killed_at = time.monotonic()
        run.wait()
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
        run.stdout.close()
    assert _gone(writer), "the writer did not exit when its pipe closed"
    columns, _, meta = read_parquet_ticks(path)
    assert meta[STATUS_KEY] == UNFINISHED and np.array_equal(
        columns["tick"], np.arange(len(columns["tick"])))
    kept = len(columns["tick"])
    assert kept >= seen[-1][0] + 1 - PUBLISH_EVERY, (kept, seen[-1])
    computed_by = [k for k, at in seen if at <= killed_at - 0.25]   # 0.25 s before the kill
    assert not computed_by or kept >= computed_by[-1]
    scenario = load_config(PAPER).scenario
    same = simulate(dataclasses.replace(scenario, duration_s=kept / 1000.0))
    for name in same.columns:
        assert np.array_equal(columns[name].astype(np.float64), same[name]), name
    from_file = sim_metrics(same.scenario, columns)
    assert {"mse_p", "mse_a", "mse_u", "mse_r"} <= set(from_file)
    _same_metrics(from_file, same.metrics)


def test_the_writer_refuses_a_table_the_loop_cannot_fill(tmp_path: Path) -> None:
    scenario = load_config(PAPER, ["duration_s=0.1"]).scenario
    layout = rows_of(scenario).layout
    writer = SharedTickWriter(tmp_path / "ticks.parquet", layout.names, layout.units, 99)
    try:
        with pytest.raises(ValueError, match="for 100 ticks"):
            simulate(scenario, table=writer)
    finally:
        writer.close("error")
    assert pq.read_metadata(tmp_path / "ticks.parquet").num_rows == 0


@pytest.mark.timeout(60)
def test_a_run_directory_written_before_the_stored_types_still_reads(tmp_path: Path) -> None:
    """A table as hil wrote it before issue 23 (every column float64, LZ4, the tick a double):
    read, opened, rebuilt (its metrics those of the run in memory) and written back today."""
    config = load_config(PAPER, ["duration_s=2"])
    run = tmp_path / "old"
    result = run_to_dir(config, run)
    table = pq.read_table(run / "ticks.parquet")
    old = table.cast(pa.schema([f.with_type(pa.float64()) for f in table.schema],
                               metadata=table.schema.metadata))
    pq.write_table(old, run / "ticks.parquet", compression="lz4", use_dictionary=False,
                   use_byte_stream_split=True)
    assert pq.read_schema(run / "ticks.parquet").field("tick").type == pa.float64()
    columns = read_ticks(run / "ticks.parquet")
    assert np.array_equal(columns["tick"], np.arange(2000))
    (run / "metrics.json").unlink()
    rebuilt = rebuild_metrics(run)
    assert rebuilt["status"] == "lost" and rebuilt["ticks"] == 2000
    _same_metrics(sim_metrics(config.scenario, columns), rebuilt)
    _same_metrics(sim_metrics(config.scenario, columns), result.metrics)
    opened = hil.open_run(run)
    again = opened.save(tmp_path / "new")
    assert pq.read_schema(again / "ticks.parquet").field("tick").type == pa.int64()
    back = read_parquet_ticks(again / "ticks.parquet")[0]
    assert all(np.array_equal(back[name], columns[name]) for name in columns)


def test_rows_written_one_by_one_are_published_and_bounded(tmp_path: Path) -> None:
    """``write(row)`` (what ``RunRecorder.tick`` calls) fills the next row and publishes it;
    a row past the capacity is refused."""
    writer = SharedTickWriter(tmp_path / "ticks.parquet", ("tick", "t"), {"tick": "1", "t": "s"},
                              3, stored={"tick": ("int64", "a count")})
    try:
        for k in range(3):
            writer.write((k, k / 10))
        assert writer.rows_written == 3
        with pytest.raises(ValueError, match="holds 3 ticks"):
            writer.write((3, 0.3))
    finally:
        writer.close("completed")
    columns, _, meta = read_parquet_ticks(tmp_path / "ticks.parquet")
    assert meta[STATUS_KEY] == "completed"
    assert columns["tick"].tolist() == [0, 1, 2] and columns["t"].tolist() == [0.0, 0.1, 0.2]
