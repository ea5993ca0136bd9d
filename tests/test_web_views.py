"""``hil view DIR`` and ``hil report DIR --html`` in a real browser (headless Chromium,
Selenium): a comparison's three runs overlaid with Table 1, a campaign's summary rows, and a
self-contained HTML file that renders with no network and holds each figure's data."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from web_browser import NETWORK, SOURCE_LENGTHS, TEXT, chromium, need_chromium, open_page, poll

from hil.data.report import envelope
from hil.data.rundir import read_ticks, ticks_path

pytestmark = [pytest.mark.transport, pytest.mark.timeout(120)]

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "bench_configs" / "sil_paper.yaml"
HIL = str(Path(sys.executable).with_name("hil"))
RUNS = ("proposed", "backstepping", "sliding mode")


def _hil(*args: str) -> subprocess.CompletedProcess[str]:
    done = subprocess.run([HIL, *args], capture_output=True, text=True, timeout=90, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return done


@pytest.fixture(scope="module")
def dirs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    need_chromium()
    tmp = tmp_path_factory.mktemp("views")
    _hil("compare", str(CONFIG), "--duration", "4", "--no-figures", "--out", str(tmp / "cmp"))
    _hil("sweep", str(CONFIG), "--grid", "controller.u_d=0.8,1.0,1.2", "--duration", "2",
         "--no-figures", "--workers", "1", "--out", str(tmp / "camp"))
    return {"comparison": tmp / "cmp", "campaign": tmp / "camp", "tmp": tmp}


@pytest.fixture
def view(request: pytest.FixtureRequest, dirs: dict[str, Path]) -> Iterator[str]:
    """``hil view`` of the directory the test's parameter names; its URL."""
    process = subprocess.Popen([HIL, "view", str(dirs[request.param]), "--port", "0"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               cwd=ROOT)
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        assert line.startswith(f"{request.param} view: "), (line, process.poll())
        yield line.split(": ", 1)[1].strip()
        process.send_signal(signal.SIGINT)
        process.communicate(timeout=15)
        assert process.returncode == 130
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()


@pytest.mark.parametrize("view", ["comparison"], indirect=True)
def test_the_view_of_a_comparison_shows_the_three_runs_and_table_1(
        view: str, tmp_path: Path) -> None:
    with chromium(tmp_path / "profile") as driver:
        assert open_page(driver, view, model="path")
        lengths = driver.execute_script(SOURCE_LENGTHS)
        assert {f"path:{run}" for run in RUNS} <= set(lengths)
        assert all(lengths[f"path:{run}"] > 100 for run in RUNS)
        assert lengths["table1:source"] == 3
        text = poll(lambda: (lambda t: t if "sliding mode" in t and "mse_p" in t else "")(
            driver.execute_script(TEXT)), 10.0)
        assert all(run in text for run in RUNS)


@pytest.mark.parametrize("view", ["campaign"], indirect=True)
def test_the_view_of_a_campaign_shows_the_summary_rows(view: str, dirs: dict[str, Path],
                                                       tmp_path: Path) -> None:
    with chromium(tmp_path / "profile") as driver:
        assert open_page(driver, view, model="summary")
        assert driver.execute_script(SOURCE_LENGTHS)["summary:source"] == 3
        text = poll(lambda: (lambda t: t if "1.2" in t and "controller.u_d" in t else "")(
            driver.execute_script(TEXT)), 10.0)
        assert "0.8" in text and "1.2" in text
        driver.save_screenshot(str(dirs["tmp"] / "campaign.png"))
    assert (dirs["tmp"] / "campaign.png").stat().st_size > 10_000


def test_report_html_renders_with_no_network_and_holds_each_figure_s_data(
        dirs: dict[str, Path], tmp_path: Path) -> None:
    written = Path(_hil("report", str(dirs["comparison"]), "--html").stdout.strip())
    assert written == dirs["comparison"] / "report.html"
    with chromium(tmp_path / "profile") as driver:
        started = time.monotonic()
        assert open_page(driver, written.as_uri(), model="path")
        assert time.monotonic() - started < 30
        assert driver.execute_script(NETWORK) == []
        lengths = driver.execute_script(SOURCE_LENGTHS)
    ticks = read_ticks(ticks_path(dirs["comparison"] / "proposed"))
    t, x = envelope(np.asarray(ticks["t"], float), np.asarray(ticks["x"], float))
    assert lengths["path:proposed"] == len(x)
    for chart in ("errors", "inputs"):   # each figure's curves, every run's
        assert all(lengths.get(f"{chart}:{run}:tau_u" if chart == "inputs"
                               else f"{chart}:{run}:y_e", 0) == len(t) for run in RUNS)
