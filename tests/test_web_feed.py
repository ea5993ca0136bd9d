"""The live scope without a browser: the read-only peek into a ring, the feed of a run
directory as its events grow, who may stop the run (the server's ``/stop`` over loopback), and
the command line's refusals at start-up (a host other than loopback without a token, Bokeh
missing)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import urllib.request
from array import array
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pytest
from bokeh.document import Document
from web_browser import post

from hil.bench.layout import WORDS, row_layout
from hil.config.loader import load_config
from hil.errors import ConfigError
from hil.realtime.shm import RowRing, WordBlock
from hil.web.access import access, is_loopback
from hil.web.feed import Feed
from hil.web.page import PATH_EVERY, PATH_RATE_HZ, SHOWN_RATE_HZ, Scope
from hil.web.ring import RingPeek

pytestmark = pytest.mark.transport

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "bench_configs" / "v90_sm150.yaml"
HIL = str(Path(sys.executable).with_name("hil"))


def _row(width: int, k: int) -> array[float]:
    return array("d", [float(k) + i / 1000 for i in range(width)])


def test_the_peek_sees_the_rows_the_ring_holds_without_consuming_them() -> None:
    with RowRing.create(3, 8) as ring:
        peek = RingPeek(ring.name, 3, 8)
        try:
            for k in range(5):
                ring.push(_row(3, k))
            rows, seen = peek.since(0)
            assert seen == 5 and rows[:, 0].tolist() == [0, 1, 2, 3, 4]
            assert rows[2].tolist() == [2.0, 2.001, 2.002]
            assert [r[0] for r in ring.drain()] == [0, 1, 2, 3, 4]   # the consumer's, whole
            for k in range(5, 20):   # wrapped round twice: only the last capacity - 1 remain
                ring.push(_row(3, k))
                ring.drain()
            rows, seen = peek.since(seen)
            assert seen == 20 and rows[:, 0].tolist() == list(range(13, 20))
            assert peek.since(seen)[0].shape == (0, 3)
        finally:
            peek.close()


def _run_dir(tmp_path: Path, ring: RowRing, words: WordBlock, width: int,
             rate_hz: float = 100.0) -> Path:
    started = {"kind": "started", "tick": 0, "t": 0.0, "rate_hz": rate_hz, "duration_s": 10.0,
               "shm": ["state", "feedback", words.name, ring.name],
               "ring": {"name": ring.name, "width": width, "capacity": ring.capacity}}
    (tmp_path / "events.jsonl").write_text(json.dumps(started) + "\n")
    return tmp_path


@pytest.fixture
def bench_blocks() -> Iterator[tuple[RowRing, WordBlock, int]]:
    width = len(row_layout(load_config(CONFIG)))
    with RowRing.create(width, 256) as ring, WordBlock.create(WORDS) as words:
        yield ring, words, width


def _push_ticks(ring: RowRing, feed: Feed, names: Sequence[str], ticks: range, rate_hz: float,
                fill: Callable[[array[float], int], None]) -> None:
    """Push the rows of ``ticks`` (``tick``, ``t`` and what ``fill`` sets, the rest 0) and
    take them in, draining the ring and polling the feed every 100 rows as the supervisor and
    the server do."""
    for k in ticks:
        row = array("d", [0.0] * len(names))
        row[names.index("tick")], row[names.index("t")] = k, k / rate_hz
        fill(row, k)
        ring.push(row)
        if k % 100 == 99:
            ring.drain()
            feed.poll()
    ring.drain()
    feed.poll()


def test_the_feed_follows_the_rows_the_overruns_and_the_events_as_they_grow(
        tmp_path: Path, bench_blocks: tuple[RowRing, WordBlock, int]) -> None:
    ring, words, width = bench_blocks
    config = load_config(CONFIG)
    names = row_layout(config).names
    feed = Feed(_run_dir(tmp_path, ring, words, width), config)
    try:
        for k in range(50):
            row = array("d", [0.0] * width)
            row[names.index("tick")], row[names.index("t")] = k, k / 100
            row[names.index("lateness_us")] = 10.0 * k
            ring.push(row)
        words.u[words.slot("overruns")] = 3
        with open(tmp_path / "events.jsonl", "a") as f:   # one event, its line half written
            f.write('{"kind": "fault_injected", "tick": 40, "t": 0.4, "fault": "drop_')
        feed.poll()
        assert feed.count == 50 and feed.state.t == pytest.approx(0.49)
        assert feed.state.overruns == 3 and feed.state.remaining_s == pytest.approx(9.51)
        assert feed.state.lateness_us["max"] == pytest.approx(490.0)
        assert [e["kind"] for e in feed.events] == ["started"]
        with open(tmp_path / "events.jsonl", "a") as f:
            f.write('replies"}\n')
            f.write(json.dumps({"kind": "device_state", "tick": 0, "t": 0.0,
                                "device": "propeller", "status_word": "0xFB37",
                                "operation_enabled": True, "fault": False}) + "\n")
            f.write(json.dumps({"kind": "device_error", "tick": 41, "t": 0.41,
                                "device": "rudder", "error": "timeout", "consecutive": 2})
                    + "\n")
        feed.poll()
        assert feed.state.devices["propeller"]["status"] == "0xFB37 operation enabled"
        assert feed.state.devices["rudder"]["state"] == "error (2 in a row)"
        new, cursor = feed.events_since(1)
        assert [e["kind"] for e in new] == ["fault_injected", "device_state", "device_error"]
        assert new[0]["fault"] == "drop_replies"
        rows, cursor = feed.rows_since(45)
        assert rows[:, names.index("tick")].tolist() == [45, 46, 47, 48, 49] and cursor == 50
        # a display's decimation: the same rows (absolute multiples) whatever the cursor
        rows, cursor = feed.rows_since(0, every=10)
        assert rows[:, names.index("tick")].tolist() == [0, 10, 20, 30, 40] and cursor == 50
        rows, cursor = feed.rows_since(41, every=4)
        assert rows[:, names.index("tick")].tolist() == [44, 48] and cursor == 50
        rows, cursor = feed.rows_since(49, every=4)
        assert rows.shape[0] == 0 and cursor == 50
        # a session's last update while the server stops: after close, a poll reads nothing
        ring.push(array("d", [0.0] * width))
        feed.close()
        feed.poll()
        assert feed.count == 50
    finally:
        feed.close()


def test_a_500_hz_run_s_charts_get_every_fifth_tick_and_its_status_every_tick(
        tmp_path: Path, bench_blocks: tuple[RowRing, WordBlock, int]) -> None:
    """The page sends the browser at most SHOWN_RATE_HZ rows a second of run, the same ticks
    at the first load and at each update; the worst lateness counts every tick."""
    ring, words, width = bench_blocks
    config = load_config(CONFIG, ["controller.rate_hz=500"])
    names = row_layout(config).names
    feed = Feed(_run_dir(tmp_path, ring, words, width, rate_hz=500.0), config)

    def push(first: int, last: int) -> None:
        _push_ticks(ring, feed, names, range(first, last), 500.0,
                    lambda row, k: row.__setitem__(names.index("lateness_us"),
                                                   900.0 if k == 7 else 10.0))

    try:
        push(0, 200)
        scope = Scope(Document(), feed, access(None, None, None))
        assert scope.every == round(500 / SHOWN_RATE_HZ) == 5
        shown = [round(t * 500) for t in scope.source.data["t"]]
        assert shown == list(range(0, 200, 5))
        assert 900.0 not in scope.source.data["lateness_us"]   # tick 7 is not drawn...
        assert "max 900 us" in scope.status.text               # ...but it is the worst
        push(200, 223)
        scope.update()
        shown = [round(t * 500) for t in scope.source.data["t"]]
        assert shown == list(range(0, 225, 5))
        push(223, 240)   # the cursor (223) between two shown ticks
        scope.update()
        shown = [round(t * 500) for t in scope.source.data["t"]]
        assert shown == list(range(0, 240, 5))
    finally:
        feed.close()


def test_the_path_is_sent_every_few_updates_from_a_source_of_its_own(
        tmp_path: Path, bench_blocks: tuple[RowRing, WordBlock, int]) -> None:
    """The trail gets every n-th tick (PATH_RATE_HZ) of the chosen span, every PATH_EVERY
    updates; the marker is the newest row; no renderer of the path reaches the charts' rows
    (the browser would redraw the path at every update)."""
    ring, words, width = bench_blocks
    config = load_config(CONFIG, ["controller.rate_hz=500"])
    names = row_layout(config).names
    feed = Feed(_run_dir(tmp_path, ring, words, width, rate_hz=500.0), config)

    def at(row: array[float], k: int) -> None:
        row[names.index("x")], row[names.index("y")] = float(k), -2.0 * k

    def push(first: int, last: int) -> None:
        _push_ticks(ring, feed, names, range(first, last), 500.0, at)

    try:
        push(0, 20_000)   # 40 s of run: the trail holds the span's last 30 s
        doc = Document()
        scope = Scope(doc, feed, access(None, None, None))
        every = round(500 / PATH_RATE_HZ)
        assert scope.path_every == every == 50
        trail, vehicle = doc.get_model_by_name("trail"), doc.get_model_by_name("vehicle")
        assert list(trail.data["x"]) == list(range(5_000, 20_000, every))
        assert list(trail.data["y"]) == [-2.0 * k for k in range(5_000, 20_000, every)]
        assert (list(vehicle.data["x"]), list(vehicle.data["y"])) == ([19_999.0], [-39_998.0])
        path = doc.get_model_by_name("path")
        assert scope.source not in {r.data_source for r in path.renderers}
        assert PATH_EVERY > 1
        shown = (trail.data["x"][-1], vehicle.data["x"][0])
        for update in range(1, 2 * PATH_EVERY + 1):
            newest = 20_000 + 30 * update - 1
            push(newest - 29, newest + 1)
            scope.update()
            if update % PATH_EVERY == 0:   # the path's update: its trail and marker move on
                shown = (float(newest - newest % every), float(newest))
            assert (trail.data["x"][-1], vehicle.data["x"][0]) == shown
        assert len(trail.data["x"]) == 30 * 500 // every   # the span's rollover
        doc.get_model_by_name("span").value = "10"
        count = newest + 1   # the ticks seen: the last 10 s, every n-th
        assert list(trail.data["x"]) == [k for k in range(count - 10 * 500, count)
                                         if k % every == 0]
        doc.get_model_by_name("span").value = "60"   # longer than the run: all of it, once
        assert list(trail.data["x"]) == list(range(0, count, every))
    finally:
        feed.close()


def test_a_chart_s_legend_reaches_no_streamed_source_and_shows_each_line_s_style(
        tmp_path: Path, bench_blocks: tuple[RowRing, WordBlock, int]) -> None:
    """A legend entry is drawn from a swatch of its line's colour and width on a source that
    never changes: BokehJS rebuilds a legend whenever anything its items reach changes, so
    an item of the streamed line itself rebuilt every legend ten times a second."""
    ring, words, width = bench_blocks
    config = load_config(CONFIG)
    feed = Feed(_run_dir(tmp_path, ring, words, width, rate_hz=100.0), config)
    try:
        doc = Document()
        scope = Scope(doc, feed, access(None, None, None))
        doc.get_model_by_name("chooser0").value = ["u", "r", "psi"]   # a later choice too
        assert [r.name for r in scope.charts[0].renderers][:3] == ["line:u", "line:r",
                                                                   "line:psi"]
        for fig in scope.charts:
            lines = {r.name.removeprefix("line:"): r for r in fig.renderers
                     if r.name.startswith("line:")}
            items = fig.legend[0].items
            assert len(items) == len(lines) >= 1
            for item, (column, line) in zip(items, lines.items(), strict=True):
                assert item.label.value.split(" [")[0] == column
                assert line.data_source is scope.source
                (swatch,) = item.renderers
                assert swatch.data_source is not scope.source
                # one point (BokehJS draws no swatch for a glyph without data), not drawn
                assert [len(v) for v in swatch.data_source.data.values()] == [1, 1]
                assert all(math.isnan(v[0]) for v in swatch.data_source.data.values())
                assert swatch in fig.renderers
                assert (swatch.glyph.line_color, swatch.glyph.line_width) == (
                    line.glyph.line_color, line.glyph.line_width)
    finally:
        feed.close()


def test_loopback_needs_no_token_and_another_interface_is_refused_without_one() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.0.5")
    local = access(None, None, None)
    assert local.host == "127.0.0.1" and not local.token_required
    assert local.url().endswith(f"/?token={local.token}") and len(local.token) >= 16
    with pytest.raises(ConfigError, match="'--host' must be the loopback interface"):
        access("0.0.0.0", None, None)
    remote = access("0.0.0.0", 8000, "a-long-token")
    assert remote.token_required and remote.origins(8000) == ["0.0.0.0:8000"]




@pytest.mark.timeout(30)
def test_a_stop_request_is_carried_out_only_with_the_token(
        tmp_path: Path, bench_blocks: tuple[RowRing, WordBlock, int]) -> None:
    from hil.web.server import ScopeServer

    ring, words, width = bench_blocks
    stops: list[int] = []
    feed = Feed(_run_dir(tmp_path, ring, words, width), load_config(CONFIG),
                stop=lambda: stops.append(1))
    with ScopeServer(feed, access(None, 0, None)) as server:
        base = f"http://127.0.0.1:{server.port}"
        assert post(f"{base}/stop") == 403 and post(f"{base}/stop?token=forged-one") == 403
        assert stops == []
        assert post(f"{base}/stop?token={server.access.token}") == 200 and stops == [1]
        with urllib.request.urlopen(server.url, timeout=10) as page:   # the page itself
            assert b"Bokeh" in page.read()


@pytest.mark.timeout(30)
def test_another_interface_without_a_token_is_refused_at_start_up(tmp_path: Path) -> None:
    out = tmp_path / "never"
    done = subprocess.run([HIL, "run", str(CONFIG), "--out", str(out), "--web", "--host",
                           "0.0.0.0"], capture_output=True, text=True, timeout=20, cwd=ROOT)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "--token" in lines[0] and "0.0.0.0" in lines[0], done.stderr
    assert not out.exists()


BLOCK_BOKEH = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == "bokeh" or name.startswith("bokeh."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Block())
from hil.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.timeout(30)
def test_without_bokeh_web_names_the_extra_to_install(tmp_path: Path) -> None:
    out = tmp_path / "never"
    done = subprocess.run([sys.executable, "-c", BLOCK_BOKEH, "run", str(CONFIG), "--out",
                           str(out), "--web"], capture_output=True, text=True, timeout=20,
                          cwd=ROOT)
    assert done.returncode == 2
    assert done.stderr.strip() == ("hil: hil run --web needs the web extra (bokeh is not "
                                   "installed): pip install 'hil[web]'"), done.stderr
    assert not out.exists()
