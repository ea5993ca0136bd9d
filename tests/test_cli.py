"""The hil command line end to end: a short run writes a complete run directory, report
redraws it, compare reproduces the paper's ranking, Ctrl-C and SIGTERM end cleanly, emulate
serves a device until stopped."""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from hil.cli import main
from hil.config.loader import load_config
from hil.data.rundir import read_events, read_json, read_ticks
from hil.sim.compare import PAPER_TABLE1, run_comparison
from hil.sim.run import cores

pytestmark = [pytest.mark.transport, pytest.mark.usefixtures("matplotlib_fonts_loaded")]

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "bench_configs" / "sil_paper.yaml"
REQUIRED_COLUMNS = ("tick", "t", "x", "y", "psi", "u", "v", "r", "x_e", "y_e", "psi_e",
                    "tau_u_cmd", "tau_r_cmd", "tau_u", "tau_r", "d_u", "d_v", "d_r")
BASELINE_DIAGNOSTICS = ("beta_c", "beta_c_dot", "r_c", "r_c_dot")
"""What a baseline declares beyond the standard columns: its command filters, no ESO."""
REQUIRED_METRICS = ("controller", "status", "ticks", "duration_s", "mse_p", "mse_a", "mse_u",
                    "mse_r", "mse_window_s", "tau_u_min", "tau_u_max", "tau_r_max_abs")
FIGURES = ("fig2_path.png", "fig3_errors.png", "fig4_velocities.png", "fig5_inputs.png",
           "fig6_estimates.png", "fig7_filters.png", "fig8_diagnostics.png")
BASELINE_FIGURES = tuple(f for f in FIGURES if f != "fig6_estimates.png")
"""A baseline has no ESOs, so no estimates to draw."""
PNG = b"\x89PNG\r\n\x1a\n"


def hil(*argv: str, **kwargs: object) -> subprocess.Popen[str]:
    """Start the CLI as a user would, in its own process."""
    return subprocess.Popen([sys.executable, "-m", "hil.cli", *argv], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kwargs)  # type: ignore[call-overload]


def wait_for(condition: object, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():  # type: ignore[operator]
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)  # polling a condition with a deadline


def first_row_group(path: Path) -> bool:
    """Whether the writer of ``path`` (a ticks.parquet) has written a row group: more than
    the 4-byte magic number it opens the file with."""
    return path.exists() and path.stat().st_size > 4


# -- hil run / hil report ------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``hil run --duration 2`` of the paper's scenario with a backstepping controller."""
    out = tmp_path_factory.mktemp("run") / "short"
    code = main(["run", str(PAPER), "--out", str(out), "--duration", "2",
                 "--controller", "backstepping", "--set", "plant.initial.y=-6"])
    assert code == 0
    return out


def test_run_writes_a_complete_run_directory(short_run: Path) -> None:
    names = {p.name for p in short_run.iterdir()}
    assert {"config.yaml", "ticks.parquet", "metrics.json", "events.jsonl",
            *BASELINE_FIGURES} <= names
    assert "fig6_estimates.png" not in names and "ticks.csv" not in names  # csv: an export
    columns = read_ticks(short_run / "ticks.parquet")
    assert set(REQUIRED_COLUMNS) <= set(columns)
    header = list(columns)
    assert header[len(header) - len(BASELINE_DIAGNOSTICS):] == list(BASELINE_DIAGNOSTICS)
    assert "d_u_hat" not in header
    ticks = columns["tick"]
    assert len(ticks) == 2000  # 2 s at 1 kHz
    assert (ticks == range(2000)).all()
    assert columns["t"][1] == pytest.approx(1e-3) and columns["t"][-1] == pytest.approx(1.999)
    assert columns["y"][0] == -6.0 and columns["x"][0] == 8.0  # --set applied to the plant
    metrics = read_json(short_run / "metrics.json")
    assert set(REQUIRED_METRICS) <= set(metrics)
    assert metrics["controller"] == "backstepping" and metrics["status"] == "completed"
    assert metrics["ticks"] == 2000 and metrics["duration_s"] == pytest.approx(2.0)
    assert metrics["tau_u_max"] == pytest.approx(columns["tau_u"].max())
    resolved = yaml.safe_load((short_run / "config.yaml").read_text())
    assert resolved["duration_s"] == 2.0 and resolved["plant"]["initial"]["y"] == -6.0
    assert resolved["controller"]["name"] == "backstepping"
    kinds = [e["kind"] for e in read_events(short_run / "events.jsonl")]
    assert kinds == ["start", "end"]
    for name in BASELINE_FIGURES:
        assert (short_run / name).read_bytes()[:8] == PNG


def test_report_redraws_the_figures(short_run: Path, capsys: pytest.CaptureFixture[str]
                                    ) -> None:
    for name in BASELINE_FIGURES:
        (short_run / name).unlink()
    assert main(["report", str(short_run)]) == 0
    printed = capsys.readouterr().out.split()
    assert len(printed) == len(BASELINE_FIGURES)
    for name in BASELINE_FIGURES:
        assert str(short_run / name) in printed
        assert (short_run / name).read_bytes()[:8] == PNG


def test_report_of_something_else_is_a_config_error(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "'RUN_DIR'" in err and "ticks.parquet" in err and str(tmp_path) in err


def test_an_unwritable_out_dir_is_one_sentence(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["run", str(PAPER), "--out", str(blocker / "run"), "--duration", "1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(blocker / "run") in err and "Not a directory" in err


# -- hil compare ---------------------------------------------------------------------------

SHORT_COMPARE = ("duration_s=45", "plant.disturbance.switch_time_s=20",
                 "metrics.window_start_s=30", "metrics.window_end_s=45")
"""Section 5 compressed in time: the disturbance switches at 20 s instead of 50 s, and the
MSE window is [30, 45] s instead of [50, 200] s (after convergence and after the switch's
transient, as the paper's window is). Same model, gains and limits."""


@pytest.fixture(scope="module")
def comparison(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("compare") / "cmp"
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "compare", str(PAPER), "--out", str(out),
         "--no-figures", *[arg for s in SHORT_COMPARE for arg in ("--set", s)]],
        capture_output=True, text=True, timeout=120, env={**os.environ, "COLUMNS": "120"})
    assert proc.returncode == 0, proc.stderr
    return out, proc.stdout


@pytest.mark.timeout(120)
def test_compare_ranks_the_proposed_controller_first(comparison: tuple[Path, str]) -> None:
    out, _ = comparison
    data = json.loads((out / "comparison.json").read_text())
    metrics = {name: run["metrics"] for name, run in data["controllers"].items()}
    assert set(metrics) == {"proposed", "backstepping", "sliding_mode"}
    assert metrics["proposed"]["mse_window_s"] == [30.0, pytest.approx(45.0, abs=2e-3)]
    for key in ("mse_p", "mse_a", "mse_u"):
        for baseline in ("backstepping", "sliding_mode"):
            assert metrics["proposed"][key] < metrics[baseline][key], (key, baseline)
        assert data["claims"]["proposed_smallest"][key] is True
    limits = data["limits"]
    proposed = metrics["proposed"]
    assert limits["tau_u_min"] <= proposed["tau_u_min"] <= proposed["tau_u_max"] <= 500.0
    assert proposed["tau_r_max_abs"] <= 400.0
    for baseline in ("backstepping", "sliding_mode"):
        m = metrics[baseline]
        assert m["tau_u_cmd_max"] > limits["tau_u_max"] or m["tau_r_cmd_max_abs"] > 400.0
        assert data["claims"]["demanded_exceeds_limits"][baseline] is True
    assert data["claims"]["proposed_within_limits"] is True
    assert data["paper"] == PAPER_TABLE1
    for name, run in data["controllers"].items():
        assert read_json(out / run["run_dir"] / "metrics.json")["controller"] == name


@pytest.mark.timeout(120)
def test_compare_on_two_processes_is_the_serial_comparison(
        comparison: tuple[Path, str], tmp_path: Path) -> None:
    """The three runs on two worker processes give the comparison (metrics, clipping, claims)
    and the tick tables the runs one after the other give, all but the wall time."""
    out, _ = comparison
    config = load_config(PAPER, list(SHORT_COMPARE))
    both = {}
    for workers in (2, 1):
        both[workers] = run_comparison(config, tmp_path / str(workers), figures=False,
                                       workers=workers)
    wall = ("elapsed_s", "ticks_per_s")
    for run in (*both[2]["controllers"].values(), *both[1]["controllers"].values()):
        assert all(run["metrics"].pop(key) > 0 for key in wall)
    assert both[2] == both[1]
    shipped = json.loads((out / "comparison.json").read_text())
    for run in shipped["controllers"].values():
        assert all(run["metrics"].pop(key) > 0 for key in wall)
    assert {**shipped, "config": None} == {**both[1], "config": None}
    for name in both[1]["controllers"]:
        two = pq.read_table(tmp_path / "2" / name / "ticks.parquet")
        one = pq.read_table(tmp_path / "1" / name / "ticks.parquet")
        assert two.equals(one), name


@pytest.mark.timeout(120)
def test_compare_prints_table_1_beside_the_paper(comparison: tuple[Path, str]) -> None:
    out, stdout = comparison
    data = json.loads((out / "comparison.json").read_text())
    lines = stdout.splitlines()
    assert any("Table 1" in line for line in lines)
    rows = {}
    name = None
    for line in lines:
        cells = [c.strip() for c in line.strip().split("│")[1:-1]]
        if len(cells) == 6 and cells[1] in ("ours", "paper"):
            name = cells[0] or name
            rows[(name, cells[1])] = cells[2:]
    # the paper's figures in Table 1's units (x1e-4, x1e-3, x1e-3, x1e-4), per errata
    assert rows[("proposed", "paper")] == ["9", "5.1", "1.4", "6.12"]
    assert rows[("backstepping", "paper")] == ["19", "7.1", "2.8", "30"]
    assert rows[("sliding mode", "paper")] == ["14", "7.5", "11.1", "6.41"]
    ours = data["controllers"]["proposed"]["metrics"]
    printed = [float(v) for v in rows[("proposed", "ours")]]
    expected = [ours["mse_p"] / 1e-4, ours["mse_a"] / 1e-3, ours["mse_u"] / 1e-3,
                ours["mse_r"] / 1e-4]
    assert printed == pytest.approx(expected, rel=2e-2)
    # every cell in the column's unit, never a second exponent inside an x1e-3 column
    assert not [cell for cells in rows.values() for cell in cells if "e" in cell]
    assert "MSE over t in [30, 45] s;" in stdout  # the last tick is at 44.999 s
    assert ("the shipped baselines (backstepping, sliding mode) run unsaturated, as in the "
            "paper's Fig. 5") in " ".join(stdout.split())
    assert "baselines' demanded inputs exceed the limits: backstepping yes, sliding_mode yes" \
        in stdout


@pytest.mark.timeout(120)
def test_report_redraws_a_comparison(comparison: tuple[Path, str],
                                     capsys: pytest.CaptureFixture[str]) -> None:
    out, _ = comparison  # run with --no-figures
    assert not (out / "fig5_inputs.png").exists()
    assert main(["report", str(out)]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(out / name) for name in FIGURES]
    for name in FIGURES:
        assert (out / name).read_bytes()[:8] == PNG


# -- stopping ------------------------------------------------------------------------------


@pytest.mark.parametrize(("signum", "code", "said"), [
    (signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_a_stopped_run_closes_its_files(tmp_path: Path, signum: int, code: int,
                                        said: str) -> None:
    out = tmp_path / "run"
    proc = hil("run", str(PAPER), "--out", str(out), "--no-figures")
    try:
        wait_for(lambda: first_row_group(out / "ticks.parquet"), 30, "the first ticks on disk")
        proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == code
    assert stderr.strip().splitlines()[-1] == f"hil: {said}" and "Traceback" not in stderr
    metrics = read_json(out / "metrics.json")
    assert metrics["status"] == "interrupted"
    ticks = read_ticks(out / "ticks.parquet")["tick"]
    assert 0 < len(ticks) < 200_000 and metrics["ticks"] == len(ticks)
    assert (ticks == range(len(ticks))).all()
    assert read_events(out / "events.jsonl")[-1]["kind"] == "interrupted"
    # the metrics of what ran, over the part of the MSE window that did (or the whole run)
    for key in ("mse_p", "mse_y", "mse_a", "mse_u", "mse_r", "tau_u_max", "saturated_u_s"):
        assert isinstance(metrics[key], float), key
    start, end = metrics["mse_window_s"]
    assert metrics["mse_window_ticks"] >= 2 and end > start
    assert end <= (len(ticks) - 1) * 1e-3 + 1e-6 and metrics["mse_window_reason"]


# -- hil emulate ---------------------------------------------------------------------------


def test_emulate_serves_until_sigterm(tmp_path: Path) -> None:
    import serial  # a hard dependency: its absence is a failure, not a skip
    config = tmp_path / "emu.yaml"
    config.write_text("devices:\n  rudder:\n    url: emu://sm150\n    emulator: {id: 1}\n")
    proc = hil("emulate", str(config), "--only", "rudder")
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().strip()
        name, url = line.split(": ", 1)
        assert name == "rudder" and url.startswith("/dev/pts/")
        port = serial.serial_for_url(url.split("?")[0], baudrate=115200, timeout=2)
        try:
            port.write(bytes.fromhex("FF FF 01 02 01 FB"))  # PING id 1 (vendor test vector)
            assert port.read(6) == bytes.fromhex("FF FF 01 02 00 FC")
        finally:
            port.close()
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr, stderr   # always (it was skipped once the pty was gone)


def test_emulate_refuses_an_unknown_device(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "emu.yaml"
    config.write_text("devices:\n  rudder:\n    url: emu://sm150\n")
    assert main(["emulate", str(config), "--only", "propeller"]) == 2
    err = capsys.readouterr().err
    assert str(config) in err and "'--only'" in err and "rudder" in err


def test_run_help_says_the_duration_is_real_seconds_on_the_bench(
        capsys: pytest.CaptureFixture[str]) -> None:
    from hil.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "real (wall-clock) seconds on the bench" in text and "simulated time" in text


def test_the_readme_usage_table_names_every_option_of_hil_run() -> None:
    from hil.cli import build_parser

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    row = next(line for line in readme.splitlines() if line.startswith("| `hil run CONFIG"))
    help_text = io.StringIO()
    with contextlib.redirect_stdout(help_text), pytest.raises(SystemExit):
        build_parser().parse_args(["run", "--help"])
    options = set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", help_text.getvalue()))
    assert {"--duration", "--fault", "--no-live"} <= options   # the help was read
    # --set: the paragraph above the table gives it to every command that takes a CONFIG
    assert "also takes `--set KEY=VALUE`" in readme
    missing = sorted(o for o in options - {"--help", "--set"} if o not in row)
    assert not missing, missing


@pytest.mark.skipif(cores() < 2, reason="hil compare runs in parallel on two cores or more")
@pytest.mark.timeout(120)
@pytest.mark.parametrize("to", ["group", "parent"])
def test_ctrl_c_of_a_parallel_compare_stops_every_run_and_starts_no_other(
        tmp_path: Path, to: str) -> None:
    """Ctrl-C (SIGINT to the process group, as a terminal sends it, or to hil's own process
    alone) while two runs go on two workers: both end ``interrupted`` with their metrics, the
    third never starts, hil exits 130 with one line and no process of its session is left."""
    out = tmp_path / "cmp"
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "compare", str(PAPER), "--out",
                             str(out), "--no-figures"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while len(list(out.glob("*/ticks.parquet"))) < 2:   # two runs under way
            assert time.monotonic() < deadline and proc.poll() is None, "no two runs"
            time.sleep(0.05)  # polling the directory with a deadline
        if to == "group":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "hil: interrupted" and "Traceback" not in err, err
    ran = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert ran == ["backstepping", "proposed"], ran
    for name in ran:
        metrics = read_json(out / name / "metrics.json")
        assert metrics["status"] == "interrupted" and 0 < metrics["ticks"] < 200_000, name
    left = subprocess.run(["ps", "-o", "pid=", "-s", str(proc.pid)], capture_output=True,
                          text=True).stdout.split()
    deadline = time.monotonic() + 10
    while left and time.monotonic() < deadline:   # the writers finish their files and exit
        time.sleep(0.05)  # polling the session's processes with a deadline
        left = subprocess.run(["ps", "-o", "pid=", "-s", str(proc.pid)], capture_output=True,
                              text=True).stdout.split()
    assert left == []
