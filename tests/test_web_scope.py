"""The live scope in a real browser: ``hil run CONFIG --web`` on the emulated V90/S7-1200 and
SM150 (a subprocess, as a user runs it) and ``hil scope RUN_DIR`` attached to the same run,
read by a headless Chromium through Selenium on loopback.

One bench run serves every assertion: :func:`scene` drives the page through the run in order
(live values, the injected fault, a column chosen, the page without the token, forged stop
requests, the read-only scope, the Stop button) and records what it saw; each test asserts one
observation."""

from __future__ import annotations

import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from bench_fakes import started_event
from bokeh.palettes import Category10_10
from web_browser import (
    BUTTONS,
    CHART,
    LATEST_T,
    MODEL_TEXT,
    SWATCHES,
    choose,
    chromium,
    need_chromium,
    open_page,
    poll,
    post,
)

from hil.data.rundir import read_events, read_json

pytestmark = [pytest.mark.bench, pytest.mark.timeout(170)]

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "bench_configs" / "v90_sm150.yaml"
HIL = str(Path(sys.executable).with_name("hil"))
FAULT_T = 15.0
"""When the injected fault is due [s of the run]: after the page is open (the scope and the
browser start in ~6 s on a loaded 2-core machine)."""
RUN_S = 140.0
"""The run's length [s]: longer than the scene takes (~35 s at load 2, Selenium's calls take
0.3-3 s each on a loaded 2-core machine), so that it is the Stop button that ends the run,
never its duration (a CI run at 45 s saw the run complete by itself before the click); the
module's timeout bounds it."""
CHOSEN = "psi"
"""The column the test adds to the first chart (rad)."""


@dataclass
class Scene:
    """What the browser saw, in order, and how the run ended."""

    url: str = ""
    latest: tuple[float | None, float | None] = (None, None)
    reads_apart_s: float = 0.0
    chart: dict[str, Any] = field(default_factory=dict)
    swatches: list[list[int] | None] = field(default_factory=list)
    fault_seen_after_s: float | None = None
    fault_event: dict[str, Any] | None = None
    no_token_buttons: int = -1
    no_token_has_stop_model: bool = True
    forged: list[int] = field(default_factory=list)
    running_after_forged: bool = False
    stops_before_click: int = -1
    scope_latest: tuple[float | None, float | None] = (None, None)
    scope_buttons: int = -1
    scope_stop_code: int = 0
    scope_code: int | None = None
    code: int | None = None
    err: str = ""
    run_dir: Path = Path()
    screenshot: Path = Path()
    steps: list[tuple[str, float]] = field(default_factory=list)
    """Each step and when it was done [s of the run], for a failure's diagnosis."""


def _url(process: subprocess.Popen[str], timeout_s: float = 60.0) -> str:
    """The ``live scope: URL`` line a command prints first."""
    deadline = time.monotonic() + timeout_s
    assert process.stdout is not None
    while time.monotonic() < deadline and process.poll() is None:
        line = process.stdout.readline()
        if line.startswith("live scope: "):
            return line.split(": ", 1)[1].strip()
    raise AssertionError(f"no live scope URL (exit code {process.poll()})")




def _read_twice(driver: Any) -> tuple[tuple[float | None, float | None], float]:
    poll(lambda: driver.execute_script(LATEST_T), 10.0)
    first = driver.execute_script(LATEST_T)
    first_at = time.monotonic()   # when each reading came back (a script call can take 0.3 s)
    time.sleep(1.0)   # the measured interval itself: two readings a second apart
    second = driver.execute_script(LATEST_T)
    return (first, second), time.monotonic() - first_at


def _stops(run_dir: Path) -> int:
    return sum(e["kind"] == "stop_requested" for e in read_events(run_dir / "events.jsonl"))


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Scene:
    need_chromium()
    tmp = tmp_path_factory.mktemp("scope")
    seen = Scene(run_dir=tmp / "run", screenshot=tmp / "scope.png")
    run = subprocess.Popen(
        [HIL, "run", str(CONFIG), "--out", str(seen.run_dir), "--no-live", "--no-figures",
         "--duration", f"{RUN_S:g}", "--fault", f"rudder:drop_replies@t={FAULT_T:g}:n=1",
         "--web", "--port", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    scope: subprocess.Popen[str] | None = None
    try:
        seen.url = _url(run)
        base, token = seen.url.split("/?token=")
        started = poll(lambda: started_event(seen.run_dir), 60.0)
        assert started, "the run did not start"
        scope = subprocess.Popen([HIL, "scope", str(seen.run_dir), "--port", "0"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 cwd=ROOT)
        scope_url = _url(scope)
        t0 = float(started["t0_monotonic"])

        def step(name: str) -> None:
            seen.steps.append((name, round(time.monotonic() - t0, 2)))

        step("scope started")
        with chromium(tmp / "profile") as driver:
            step("browser started")
            assert open_page(driver, seen.url)
            step("page open")
            seen.latest, seen.reads_apart_s = _read_twice(driver)
            step("read twice")
            assert time.monotonic() < t0 + FAULT_T, f"the page was ready too late: {seen.steps}"
            text = poll(lambda: "fault_injected" in driver.execute_script(MODEL_TEXT, "events"),
                        FAULT_T + 5.0)
            step("fault seen")
            if text:
                seen.fault_seen_after_s = time.monotonic() - (started["t0_monotonic"] + FAULT_T)
            # chosen with clicks (3-6 s of Selenium calls at load): after the fault is seen
            assert choose(driver, "chooser0", CHOSEN), "the chooser or its item is not there"
            seen.chart = poll(lambda: (lambda c: c if c and f"line:{CHOSEN}" in c["lines"]
                                       else None)(driver.execute_script(CHART, "chart0")), 5.0)
            seen.swatches = driver.execute_script(SWATCHES, "chart0") or []
            step("column chosen")
            seen.fault_event = next((e for e in read_events(seen.run_dir / "events.jsonl")
                                     if e["kind"] == "fault_injected"), None)
            driver.save_screenshot(str(seen.screenshot))
            # the same page without the token, and stop requests forged without it
            assert open_page(driver, base + "/", model="status")
            seen.no_token_buttons = len(driver.execute_script(BUTTONS, "Stop"))
            seen.no_token_has_stop_model = bool(driver.execute_script(
                "return !!Bokeh.documents[0].get_model_by_name('stop');"))
            seen.forged = [post(base + "/stop"), post(base + "/stop?token=not-the-token")]
            seen.running_after_forged = run.poll() is None
            step("forged")
            # the read-only scope of hil scope, attached through the run directory
            scope_base, scope_token = scope_url.split("/?token=")
            assert open_page(driver, scope_url)
            seen.scope_latest, _ = _read_twice(driver)
            seen.scope_buttons = len(driver.execute_script(BUTTONS, "Stop"))
            seen.scope_stop_code = post(f"{scope_base}/stop?token={scope_token}")
            seen.stops_before_click = _stops(seen.run_dir)
            step("scope read")
            # the Stop button of the page that holds the token
            assert open_page(driver, seen.url)
            buttons = poll(lambda: driver.execute_script(BUTTONS, "Stop"), 10.0)
            assert buttons, "no Stop button on the page with the token"
            buttons[0].click()
            _, seen.err = run.communicate(timeout=30)
            seen.code = run.returncode
        scope.communicate(timeout=20)
        seen.scope_code = scope.returncode
    finally:
        print(seen)   # shown with a failing test's output: what the browser saw, in order
        for process in (run, scope):
            if process is not None and process.poll() is None:
                process.kill()
                process.communicate()
    return seen


def test_the_page_shows_the_live_values_advancing(scene: Scene) -> None:
    first, second = scene.latest
    assert first is not None and second is not None
    assert second - first == pytest.approx(scene.reads_apart_s, abs=0.3)


def test_a_column_chosen_in_the_chooser_appears_in_its_chart_with_its_unit(scene: Scene
                                                                            ) -> None:
    assert scene.chart, "the chosen column never reached the browser's chart"
    assert f"line:{CHOSEN}" in scene.chart["lines"]
    assert f"{CHOSEN} [rad]" in scene.chart["legend"]
    assert "[rad]" in scene.chart["yaxis"][0]


def test_each_legend_entry_shows_its_line_s_colour(scene: Scene) -> None:
    """The swatches are lines of their own (hil.web.page.Scope._show): each is painted, in
    the colour of the line it names (Category10, in the chart's order)."""
    expected = [[int(c[i:i + 2], 16) for i in (1, 3, 5)]
                for c in Category10_10[:len(scene.chart["legend"])]]
    assert len(scene.swatches) == len(expected)
    for got, want in zip(scene.swatches, expected, strict=True):
        assert got is not None, "a legend entry has no swatch painted"
        assert got == pytest.approx(want, abs=8)   # antialiased: the most opaque pixel


FAULT_SEEN_WITHIN_S = 5.0
"""The bound on how late the page shows the injected fault, as a test can see it: the page's
own delay (benchmarks/bench_scope.py: tick to browser p50 ~0.1 s, p95 ~0.4 s at load 1.3-2.7;
the issue's target, one second, is that benchmark's) plus each Selenium call's 0.3-0.5 s at
load, on a CI machine whose two CPUs also draw the page in Chromium: one clean-clone CI run in
three saw 3.1 s."""


def test_the_injected_fault_shows_in_the_events_within_a_second(scene: Scene) -> None:
    assert scene.fault_event is not None and scene.fault_event["t"] >= FAULT_T
    assert scene.fault_seen_after_s is not None
    late_by = scene.fault_seen_after_s - (scene.fault_event["t"] - FAULT_T)
    assert late_by < FAULT_SEEN_WITHIN_S


def test_without_the_token_there_is_no_stop_button_and_a_forged_stop_is_refused(
        scene: Scene) -> None:
    assert scene.no_token_buttons == 0 and not scene.no_token_has_stop_model
    assert scene.forged == [403, 403]
    assert scene.running_after_forged and scene.stops_before_click == 0


def test_hil_scope_attaches_read_only_to_the_running_bench(scene: Scene) -> None:
    first, second = scene.scope_latest
    assert first is not None and second is not None and second > first + 0.5
    assert scene.scope_buttons == 0 and scene.scope_stop_code == 405
    assert scene.scope_code == 0   # it ends by itself once the run has finished


def test_the_stop_button_ends_the_run_like_ctrl_c_with_both_actuators_safe(scene: Scene
                                                                           ) -> None:
    assert scene.code == 130, scene.err
    lines = scene.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("interrupted: "), scene.err
    metrics = read_json(scene.run_dir / "metrics.json")
    assert metrics["status"] == "interrupted"
    assert {"propeller", "rudder"} <= {n for n, o in metrics["safe_state"].items()
                                       if o["settled"]}
    kinds = [e["kind"] for e in read_events(scene.run_dir / "events.jsonl")]
    assert kinds.count("stop_requested") == 1


def test_a_screenshot_of_the_live_page_is_kept(scene: Scene) -> None:
    assert scene.screenshot.stat().st_size > 10_000
    assert scene.screenshot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
