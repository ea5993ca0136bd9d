"""Campaigns (hil sweep): points, serial and distributed execution, resume, failures.

Each point is a short simulation (2-4 s of simulated time at 1 kHz). The distributed runs go
through the ``hil sweep`` command in a child process, so the dask threads and worker processes
live and die there; the test against a real cluster starts a ``dask scheduler`` and two
``dask worker`` processes on 127.0.0.1 and stops them itself.
"""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil.campaign.point_run import POINT_FILE, POINTS_DIR
from hil.campaign.points import build_points
from hil.campaign.spec import CampaignSpec, parse_distribution
from hil.campaign.summary import SUMMARY_CSV, SUMMARY_PARQUET, WALL_TIME_COLUMNS, read_summary
from hil.campaign.sweep import campaign_of, run_campaign
from hil.cli import main
from hil.config.loader import load_config
from hil.data.parquet_ticks import EVERY_KEY, read_parquet_ticks
from hil.errors import ConfigError
from hil.sim.loop import simulate

pytestmark = pytest.mark.transport

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "bench_configs" / "sil_paper.yaml"
HIL = [sys.executable, "-m", "hil.cli"]
DASK = [sys.executable, "-m", "dask"]


def _deterministic(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in WALL_TIME_COLUMNS} for r in rows]


def _wait_for(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)  # polling a condition with a deadline


def _finished_by(out: Path) -> list[int]:
    """The process id that ran each finished point of the campaign in ``out``."""
    pids = []
    for path in (out / POINTS_DIR).glob(f"*/{POINT_FILE}"):
        try:
            described = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # being written
        if "status" in described:
            pids.append(described["pid"])
    return pids


def _finished(out: Path) -> int:
    return len(_finished_by(out))


def _stop(proc: subprocess.Popen[Any]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


# -- points ----------------------------------------------------------------------------------


def test_points_cover_the_grid_and_draws_are_shared_and_reproducible() -> None:
    spec = CampaignSpec(controllers=["proposed", "sliding_mode"],
                        grid={"controller.lookahead_m": [2.0, 4.0, 6.0]}, monte_carlo=5,
                        vary={"plant.disturbance.scale": "uniform(0.5, 3)",
                              "controller.u_d": "choice(0.8, 1.2)"}, seed=7)
    points = build_points(spec)
    assert len(points) == 2 * 3 * 5
    assert len({p.name for p in points}) == len(points)
    cells = {(p.values["controller.name"], p.values["controller.lookahead_m"]) for p in points}
    assert len(cells) == 6
    for j in range(5):  # draw j: the same values and seed in every cell
        same = [p for p in points if p.draw == j]
        assert len({(p.values["plant.disturbance.scale"], p.values["controller.u_d"], p.seed)
                     for p in same}) == 1
    scales = [p.values["plant.disturbance.scale"] for p in points]
    assert all(0.5 <= s <= 3.0 for s in scales) and len(set(scales)) == 5
    assert {p.values["controller.u_d"] for p in points} <= {0.8, 1.2}
    assert [p.to_data() for p in build_points(spec)] == [p.to_data() for p in points]
    other = build_points(CampaignSpec(**{**spec.__dict__, "seed": 8}))
    assert [p.values for p in other] != [p.values for p in points]


def test_normal_draws_have_the_given_statistics() -> None:
    points = build_points(CampaignSpec(monte_carlo=2000, vary={"k": "normal(2, 0.5)"}))
    values = [p.values["k"] for p in points]
    mean = sum(values) / len(values)
    sd = (sum((v - mean) ** 2 for v in values) / len(values)) ** 0.5
    assert abs(mean - 2.0) < 0.05 and abs(sd - 0.5) < 0.05


@pytest.mark.parametrize("text", ["uniform(3, 1)", "normal(0)", "gauss(0, 1)", "choice()",
                                  "uniform(a, b)", "normal(0, -1)"])
def test_a_bad_distribution_names_its_key(text: str) -> None:
    with pytest.raises(ConfigError, match="campaign.vary.k"):
        parse_distribution(text, "campaign.vary.k")


def test_campaign_section_in_yaml_and_flags(tmp_path: Path) -> None:
    config_file = tmp_path / "c.yaml"
    config_file.write_text(CONFIG.read_text() + (
        "campaign:\n  controllers: [proposed]\n  grid: {controller.u_d: [0.8, 1.2]}\n"
        "  seed: 3\n"))
    config = load_config(config_file)
    spec = campaign_of(config, grid=["controller.lookahead_m=2,4"], monte_carlo=2,
                       vary=["plant.disturbance.scale=uniform(0.5,1)"], workers=1)
    assert spec.grid == {"controller.u_d": [0.8, 1.2], "controller.lookahead_m": [2, 4]}
    assert spec.controllers == ["proposed"] and spec.seed == 3 and spec.workers == 1
    assert len(build_points(spec)) == 1 * 2 * 2 * 2


@pytest.mark.parametrize(("args", "expected"), [
    (["--grid", "controller.lookahed_m=1,2"], "campaign.grid.controller.lookahed_m"),
    (["--grid", "controller.lookahead_m=-1,2"], "campaign.grid.controller.lookahead_m"),
    (["--grid", "controller.lookahead_m"], "'--grid'"),
    (["--vary", "plant.disturbance.scale=uniform(2,1)", "--monte-carlo", "2"],
     "--vary plant.disturbance.scale"),
    (["--vary", "plant.disturbance.scale=uniform(1,2)"], "campaign.monte_carlo"),
    (["--scheduler", "localhost:8786"], "campaign.scheduler"),
])
def test_bad_campaign_input_is_one_sentence_and_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
        expected: str) -> None:
    code = main(["sweep", str(CONFIG), "--out", str(tmp_path / "c"), "--workers", "1", *args])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert expected in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert not (tmp_path / "c" / POINTS_DIR).exists()  # nothing ran


# -- execution -------------------------------------------------------------------------------

SIXTEEN = ["--duration", "2", "--controllers", "proposed,backstepping",
           "--grid", "controller.lookahead_m=1.5,3,4.5,6", "--grid", "controller.u_d=0.8,1.2",
           "--no-figures"]


@pytest.mark.timeout(240)
def test_sixteen_points_on_a_local_cluster_match_the_serial_run(tmp_path: Path) -> None:
    serial, cluster = tmp_path / "serial", tmp_path / "cluster"
    assert main(["sweep", str(CONFIG), "--out", str(serial), "--workers", "1", *SIXTEEN]) == 0
    done = subprocess.run([*HIL, "sweep", str(CONFIG), "--out", str(cluster), "--workers", "2",
                           "--dashboard", *SIXTEEN], capture_output=True, text=True, timeout=200)
    assert done.returncode == 0, done.stderr
    [dashboard] = [line for line in done.stderr.splitlines() if line.startswith("dask dash")]
    assert re.fullmatch(r"dask dashboard: http://127\.0\.0\.1:\d+/status", dashboard)
    a, b = read_summary(serial), read_summary(cluster)
    assert len(a) == 16 and all(r["status"] == "completed" for r in a)
    assert _deterministic(a) == _deterministic(b)
    assert {r["mse_p"] for r in a}.__len__() == 16  # the points really differ
    pids = {json.loads(p.read_text())["pid"] for p in (cluster / POINTS_DIR).glob(
        f"*/{POINT_FILE}")}
    assert len(pids) == 2 and os.getpid() not in pids  # two worker processes did the work
    header = next(csv.reader((cluster / SUMMARY_CSV).read_text().splitlines()))
    assert header[:8] == ["point", "name", "cell", "draw", "seed", "status", "error",
                          "controller.name"]
    assert "mse_p" in header and "controller.u_d" in header


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[tuple[str, list[subprocess.Popen[bytes]]]]:
    """A real ``dask scheduler`` and two ``dask worker`` processes (no nanny) on 127.0.0.1."""
    file = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen[bytes]] = []
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    try:
        procs.append(subprocess.Popen([*DASK, "scheduler", "--host", "127.0.0.1", "--port", "0",
                                       "--no-dashboard", "--scheduler-file", str(file)],
                                      **quiet))  # type: ignore[call-overload]
        _wait_for(lambda: file.is_file() and file.stat().st_size > 0, 30, "the scheduler")
        address = json.loads(file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen(
                [*DASK, "worker", address, "--nthreads", "1", "--no-nanny", "--host",
                 "127.0.0.1", "--no-dashboard", "--death-timeout", "30"],
                **quiet))  # type: ignore[call-overload]
        yield address, procs
    finally:
        for proc in reversed(procs):
            _stop(proc)


@pytest.mark.timeout(240)
def test_a_real_cluster_finishes_the_campaign_when_a_worker_is_killed(
        tmp_path: Path, dask_cluster: tuple[str, list[subprocess.Popen[bytes]]]) -> None:
    address, procs = dask_cluster
    out = tmp_path / "camp"
    sweep = subprocess.Popen([*HIL, "sweep", str(CONFIG), "--out", str(out), "--scheduler",
                              address, "--duration", "4", "--no-figures",
                              "--grid", "controller.lookahead_m=1,2,3,4,5,6",
                              "--controllers", "proposed,sliding_mode"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        victim = procs[1]
        _wait_for(lambda: {victim.pid, procs[2].pid} <= set(_finished_by(out))
                  or sweep.poll() is not None, 150, "a finished point on each worker")
        finished_at_kill = _finished(out)
        victim.kill()  # SIGKILL: the worker dies with whatever point it was running
        victim.wait()
        _, err = sweep.communicate(timeout=180)
    finally:
        _stop(sweep)
    assert sweep.returncode in (0, 1), err.decode()
    assert finished_at_kill < 12, "the campaign ended before the kill"
    rows = read_summary(out)
    assert sorted(r["point"] for r in rows) == list(range(12))
    for row in rows:  # retried on the surviving worker, or recorded as lost
        assert row["status"] == "completed" or "KilledWorker" in row["error"], row
    survivor_pid = procs[2].pid
    pids = _finished_by(out)  # the victim's finished points are kept, not run again
    assert survivor_pid in pids and victim.pid in pids
    assert sum(1 for r in rows if r["status"] == "completed") >= 12 - 1


@pytest.mark.timeout(180)
def test_resume_runs_only_the_missing_points(tmp_path: Path) -> None:
    config = load_config(CONFIG, ["duration_s=2"])
    spec = CampaignSpec(grid={"controller.lookahead_m": [1.5, 3.0, 4.5, 6.0]}, workers=1)
    out = tmp_path / "camp"
    first = run_campaign(config, spec, out)
    assert first.ran == 4 and first.resumed == 0
    dirs = sorted((out / POINTS_DIR).iterdir())
    # half-finished: one point never ran, one was killed before it wrote its status
    for path in dirs[1].iterdir():
        path.unlink()
    dirs[1].rmdir()
    described = json.loads((dirs[2] / POINT_FILE).read_text())
    del described["status"]
    (dirs[2] / POINT_FILE).write_text(json.dumps(described))
    kept = {d.name: (d / "metrics.json").stat().st_mtime_ns for d in (dirs[0], dirs[3])}
    second = run_campaign(config, spec, out)
    assert second.ran == 2 and second.resumed == 2
    assert {d.name: (d / "metrics.json").stat().st_mtime_ns for d in (dirs[0], dirs[3])} == kept
    assert _deterministic(read_summary(out)) == _deterministic(first.rows)


@pytest.mark.parametrize(("sets", "every"), [([], 20), (["record.point_table_hz=100"], 10),
                                              (["record.point_full_table=true"], 1)],
                         ids=["default 50 Hz", "100 Hz", "full table"])
def test_a_point_records_its_table_decimated_unless_asked_for_the_whole(
        tmp_path: Path, sets: list[str], every: int) -> None:
    """By default a point's ticks.parquet keeps every 20th tick (50 Hz of a 1 kHz run), its
    metrics of every tick: those of the same run in memory; the whole table when asked."""
    config = load_config(CONFIG, ["duration_s=2", *sets])
    spec = CampaignSpec(grid={"controller.lookahead_m": [3.0]}, workers=1)
    result = run_campaign(config, spec, tmp_path / "camp")
    (point,) = (tmp_path / "camp" / POINTS_DIR).iterdir()
    columns, _, meta = read_parquet_ticks(point / "ticks.parquet")
    assert np.array_equal(columns["tick"], np.arange(0, 2000, every))
    assert meta.get(EVERY_KEY, "1") == str(every)
    memory = simulate(load_config(CONFIG, ["duration_s=2", "controller.lookahead_m=3.0",
                                           *sets]).scenario)
    assert np.array_equal(columns["y_e"], memory["y_e"][::every])
    (row,) = result.rows
    for key in ("mse_p", "mse_a", "mse_u", "mse_r", "tau_u_max"):
        assert row[key] == pytest.approx(memory.metrics[key], rel=1e-12, abs=0.0), key


@pytest.mark.timeout(180)
def test_a_diverging_or_broken_point_is_recorded_and_not_fatal(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "camp"
    code = main(["sweep", str(CONFIG), "--out", str(out), "--workers", "1", "--duration", "2",
                 "--set", "controller.name=backstepping", "--no-figures",
                 "--grid", "controller.backstepping.k_u=20,20000"])
    assert code == 1
    rows = {r["controller.backstepping.k_u"]: r for r in read_summary(out)}
    assert rows[20]["status"] == "completed" and rows[20]["error"] == ""
    assert rows[20000]["status"] == "diverged"
    assert "stopped being finite" in rows[20000]["error"]
    assert rows[20000]["ticks"] < 2000
    assert "diverged" in capsys.readouterr().err
    # a drawn value the config refuses: that point's error, naming the key
    out2 = tmp_path / "camp2"
    code = main(["sweep", str(CONFIG), "--out", str(out2), "--workers", "1", "--duration", "1",
                 "--no-figures", "--monte-carlo", "12",
                 "--vary", "controller.proposed.k_u=normal(1, 3)"])
    rows2 = read_summary(out2)
    assert code == 1 and len(rows2) == 12
    broken = [r for r in rows2 if r["status"] == "error"]
    assert broken and all("controller.proposed.k_u" in r["error"] for r in broken)
    assert all(r["controller.proposed.k_u"] < 0 for r in broken)
    assert all(r["status"] == "completed" for r in rows2 if r["controller.proposed.k_u"] >= 0)


@pytest.mark.timeout(180)
def test_ctrl_c_keeps_the_finished_points(tmp_path: Path) -> None:
    config = load_config(CONFIG, ["duration_s=1"])
    spec = CampaignSpec(grid={"controller.lookahead_m": [1.0, 2.0, 3.0, 4.0, 5.0]}, workers=1)
    out = tmp_path / "camp"

    def progress(done: int, total: int) -> None:
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(config, spec, out, progress)
    rows = read_summary(out)
    assert [r["point"] for r in rows] == [0, 1]
    assert (out / SUMMARY_PARQUET).is_file()
    resumed = run_campaign(config, spec, out)
    assert resumed.resumed == 2 and resumed.ran == 3


@pytest.mark.timeout(240)
def test_sigint_cancels_a_distributed_campaign_and_keeps_its_points(tmp_path: Path) -> None:
    out = tmp_path / "camp"
    sweep = subprocess.Popen([*HIL, "sweep", str(CONFIG), "--out", str(out), "--workers", "2",
                              "--duration", "3", "--no-figures",
                              "--grid", "controller.lookahead_m=1,2,3,4,5,6,7,8,9,10,11,12"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             start_new_session=True)
    try:
        _wait_for(lambda: _finished(out) >= 2 or sweep.poll() is not None, 150,
                  "two finished points")
        os.killpg(sweep.pid, signal.SIGINT)  # what Ctrl-C sends: the whole process group
        _, err = sweep.communicate(timeout=60)
    finally:
        _stop(sweep)
    assert sweep.returncode == 130, err.decode()
    rows = read_summary(out)
    assert 2 <= len(rows) < 12
    assert all(r["status"] == "completed" for r in rows)
    _wait_for(lambda: not _group_alive(sweep.pid), 30, "the workers to exit")


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.fixture(scope="module")
def log_axis_fonts_loaded(matplotlib_fonts_loaded: None) -> None:
    """A log axis' tick labels (mathtext) open another font file, kept open by matplotlib's
    cache like the first: open it before the leak check counts."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.set_yscale("log")
    ax.plot([1, 2], [1e-6, 1e-2])
    fig.canvas.draw()
    plt.close(fig)


@pytest.mark.usefixtures("log_axis_fonts_loaded")
@pytest.mark.timeout(180)
def test_figures_of_a_monte_carlo_study(tmp_path: Path) -> None:
    out = tmp_path / "camp"
    code = main(["sweep", str(CONFIG), "--out", str(out), "--workers", "1", "--duration", "1",
                 "--controllers", "proposed,backstepping", "--monte-carlo", "3",
                 "--grid", "controller.lookahead_m=2,4",
                 "--vary", "plant.disturbance.scale=uniform(0.5,2)"])
    assert code == 0
    names = ("fig_vs_controller_lookahead_m.png", "fig_distributions.png",
             "fig_drawn_plant_disturbance_scale.png")
    for name in names:
        assert (out / name).stat().st_size > 10_000
        (out / name).unlink()
    assert main(["report", str(out)]) == 0  # redrawn from the campaign's files
    assert all((out / name).is_file() for name in names)


BENCH = ROOT / "bench_configs" / "v90_sm150.yaml"


@pytest.mark.realtime   # bench runs that must complete
@pytest.mark.timeout(240)
def test_a_bench_campaign_runs_its_points_in_turn_and_stops_on_a_device_fault(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "bench.yaml"
    config.write_text(BENCH.read_text() + "\nfaults:\n  - {target: rudder, kind: kill_emulator, "
                      "t: 0.5}\n")
    out = tmp_path / "camp"
    # each point is checked as hil run checks it: --duration 1.5 cuts it short inside the
    # metrics window [20, 120] s (not a mistake), its fault at 0.5 s is within it
    code = main(["sweep", str(config), "--out", str(out), "--duration", "1.5",
                 "--set", "bench.realtime.controller_fifo_priority=0",
                 "--grid", "faults.0.kind=drop_replies,kill_emulator,drop_replies",
                 "--grid", "controller.u_d=1.0"])
    err = capsys.readouterr().err
    assert code == 3, err
    assert "ended faulted" in err and "Traceback" not in err
    rows = read_summary(out)
    assert [(r["point"], r["status"]) for r in rows] == [(0, "completed"), (1, "faulted")]
    assert "rudder" in rows[1]["error"]
    first = out / POINTS_DIR / rows[0]["name"]
    events = [json.loads(line) for line in (first / "events.jsonl").read_text().splitlines()]
    safe = {e["device"] for e in events if e["kind"] == "safe_state"}
    assert safe == {"propeller", "rudder"}  # the actuators made safe at the end of the point
    assert rows[0]["ticks"] > 0
