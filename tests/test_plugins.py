"""Controllers as plug-ins: the example package (examples/los_pid, its own distribution) found
by its entry point and by its import path, run in simulation, on the emulated bench and in
``hil compare`` beside the shipped three; classes that break the contract end the run with one
sentence, status faulted, the actuators safe; the Python API's run round trip.

The example is installed into the test environment as README's test command does
(``pip install -e examples/los_pid``); if it is missing, the fixture installs it the same way
(``--no-deps``) and says so.
"""

from __future__ import annotations

import importlib.metadata as metadata
import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
from plugin_fakes import PARENT_PID

import hil
from controller.spec import SHIPPED
from hil import controllers
from hil.cli import main
from hil.data.record import read_events, read_json
from hil.data.report import DIAGNOSTICS_FIGURE, diagnostics_figure, load_run
from hil.data.rundir import read_ticks, ticks_path
from hil.errors import ConfigError, ControllerError

pytestmark = pytest.mark.transport

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "bench_configs" / "sil_paper.yaml"
BENCH = ROOT / "bench_configs" / "v90_sm150.yaml"
EXAMPLE = ROOT / "examples" / "los_pid"
DISTRIBUTION = "hil-los-pid"


@pytest.fixture(scope="module")
def los_pid() -> str:
    """The example, installed as its own distribution; returns its registered name."""
    try:
        metadata.distribution(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        done = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "-e",
                               str(EXAMPLE)], capture_output=True, text=True, timeout=240,
                              check=False)
        assert done.returncode == 0, f"pip install -e {EXAMPLE} failed: {done.stderr}"
        controllers.refresh()
    return "los_pid"


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    capsys.readouterr()
    code = main(list(argv))
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    return code, captured.err.strip()


# -- discovery -----------------------------------------------------------------------------


def test_the_shipped_three_are_registered_through_the_entry_point_group() -> None:
    entries = controllers.registered()
    assert set(SHIPPED) <= set(entries)
    for name in SHIPPED:
        assert entries[name].dist is not None and entries[name].dist.name == "hil"
        assert controllers.controller_class(name).name == name


def test_the_example_is_found_by_entry_point_and_by_import_path(los_pid: str) -> None:
    entry = controllers.registered()[los_pid]
    assert entry.dist is not None and entry.dist.name == DISTRIBUTION  # its own distribution
    by_name = controllers.controller_class(los_pid)
    assert by_name is controllers.controller_class("los_pid:LosPid")
    assert by_name.__module__ == "los_pid" and by_name.name == "los_pid"
    assert str(EXAMPLE) in str(Path(sys.modules["los_pid"].__file__ or "").resolve())


def test_the_example_options_section_is_validated_by_its_own_schema(los_pid: str) -> None:
    config = hil.load(PAPER, overrides={"controller.name": los_pid,
                                        "controller.los_pid.kp_psi": 6.0})
    options = config.scenario.controller.sections["los_pid"]
    assert type(options).__name__ == "LosPidOptions" and options.kp_psi == 6.0
    assert options.ki_u == 0.5  # the defaults it declares fill the rest
    with pytest.raises(ConfigError, match=r"'controller\.los_pid\.kp_psi'.*at least 0, got -1"):
        hil.load(PAPER, overrides={"controller.name": los_pid, "controller.los_pid.kp_psi": -1})
    with pytest.raises(ConfigError, match=r"'controller\.los_pid\.k_typo'"):
        hil.load(PAPER, overrides={"controller.name": los_pid, "controller.los_pid.k_typo": 1})


def test_a_controller_registered_through_the_entry_point_group_is_found_by_its_name(
        entry_points: Callable[[str, str, str], None], capsys: pytest.CaptureFixture[str],
        tmp_path: Path) -> None:
    entry_points(controllers.GROUP, "raises_at_100", "plugin_fakes:RaisesAtTick100")
    assert controllers.controller_class("raises_at_100").__name__ == "RaisesAtTick100"
    code, err = run_cli(capsys, "run", str(PAPER), "--controller", "raises_at_100",
                        "--duration", "0.5", "--no-figures", "--out", str(tmp_path / "run"))
    assert code == 4 and err.endswith("controller raises_at_100 raised RuntimeError at tick "
                                      "100 (t = 0.100 s): the gain schedule ran out"), err
    entry_points(controllers.GROUP, "other_name", "plugin_fakes:RaisesAtTick100")
    with pytest.raises(ConfigError, match="registered as 'other_name' but its name is "
                                          "'raises_at_100'"):
        controllers.controller_class("other_name")


# -- running it ----------------------------------------------------------------------------


@pytest.mark.timeout(120)
def test_the_example_runs_in_simulation_and_follows_the_path(
        los_pid: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code, err = run_cli(capsys, "run", str(PAPER), "--controller", "los_pid:LosPid",
                        "--duration", "40", "--no-figures", "--out", str(out))
    assert code == 0, err
    metrics = read_json(out / "metrics.json")
    assert metrics["status"] == "completed" and metrics["ticks"] == 40000
    ticks = read_ticks(ticks_path(out))
    assert {"i_u", "i_psi", "beta_c", "r_c"} <= set(ticks)  # its declared diagnostics
    late = ticks["t"] > 30.0
    assert np.max(np.abs(ticks["y_e"][late])) < 0.3   # from 11 m off to within 0.3 m
    assert np.max(np.abs(ticks["u"][late] - 1.0)) < 0.1
    assert np.max(ticks["tau_u"]) <= 500.0 and np.max(np.abs(ticks["tau_r"])) <= 400.0
    resolved = yaml.safe_load((out / "config.yaml").read_text(encoding="utf-8"))
    assert resolved["controller"]["los_pid"]["kp_psi"] == 4.0  # its section, defaults filled
    again = hil.load(out / "config.yaml").scenario.controller  # and it loads back as typed
    options = controllers.controller_class("los_pid").Options()
    assert again.name == "los_pid:LosPid" and again.sections["los_pid"] == options


def _meaning(run_dir: Path, column: str) -> tuple[str, str]:
    """The (unit, doc) ``ticks.parquet`` of ``run_dir`` records for ``column``."""
    meta = pq.read_schema(ticks_path(run_dir)).field(column).metadata or {}
    return meta.get(b"unit", b"").decode(), meta.get(b"doc", b"").decode()


EXAMPLE_MEANINGS = {"i_u": ("m", "integral of u_d - u"), "i_psi": ("rad s", "integral of psi_e"),
                    "beta_c": ("rad", "command-filter output for beta (Eq. 10)")}
"""What the example declares for three of its diagnostics (examples/los_pid)."""


@pytest.mark.timeout(120)
@pytest.mark.usefixtures("matplotlib_fonts_loaded")   # it draws the figures
def test_the_example_s_diagnostics_keep_their_unit_and_doc_in_the_table_and_figures(
        los_pid: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code, err = run_cli(capsys, "run", str(PAPER), "--controller", los_pid, "--duration", "2",
                        "--out", str(out))
    assert code == 0, err
    for column, meaning in EXAMPLE_MEANINGS.items():
        assert _meaning(out, column) == meaning, column
    assert _meaning(out, "y_e") == ("m", "cross-track error (path frame)")  # hil's own
    # its own diagnostics get a figure of their own, each panel its unit and doc
    assert (out / DIAGNOSTICS_FIGURE).read_bytes()[:4] == b"\x89PNG"
    figure = diagnostics_figure([load_run(out)])
    assert figure is not None
    panels = {p.ylabel: p.title for p in figure.panels}
    assert panels["i_psi [rad s]"] == "integral of psi_e"
    assert panels["i_u [m]"] == "integral of u_d - u"
    assert "beta_c [rad]" not in panels   # drawn in Figure 7, in its unit
    # a run saved again through the Python API keeps them
    saved = hil.open_run(out).save(tmp_path / "again")
    assert _meaning(saved, "i_psi") == EXAMPLE_MEANINGS["i_psi"]


@pytest.mark.realtime   # a bench run that must complete: alone, or it may storm
@pytest.mark.timeout(120)
def test_the_example_runs_on_the_emulated_bench(
        los_pid: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench"
    code, err = run_cli(capsys, "run", str(BENCH), "--set", f"controller.name={los_pid}",
                        "--duration", "3", "--no-live", "--no-figures", "--out", str(out),
                        "--set", "bench.realtime.controller_fifo_priority=0")
    assert code == 0, err
    metrics = read_json(out / "metrics.json")
    assert metrics["status"] == "completed" and metrics["controller"] == los_pid
    ticks = read_ticks(ticks_path(out))
    assert len(ticks["tick"]) == 300 and {"i_u", "i_psi", "propeller_speed_rad_s"} <= set(ticks)
    assert np.all(np.isfinite(ticks["tau_u"])) and np.max(ticks["propeller_speed_rad_s"]) > 1.0
    for column, meaning in EXAMPLE_MEANINGS.items():   # the bench's table says what they mean
        assert _meaning(out, column) == meaning, column


@pytest.mark.timeout(180)
def test_hil_compare_runs_the_example_beside_the_shipped_three(
        los_pid: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "compare"
    code, err = run_cli(capsys, "compare", str(PAPER), "--duration", "4", "--no-figures",
                        "--out", str(out), "--controllers", ",".join([*SHIPPED, los_pid]))
    assert code == 0, err
    comparison = json.loads((out / "comparison.json").read_text(encoding="utf-8"))
    assert list(comparison["controllers"]) == [*SHIPPED, los_pid]
    for name, run in comparison["controllers"].items():
        assert run["status"] == "completed" and run["metrics"]["controller"] == name
        assert ticks_path(out / name).is_file()
        # each law's clipping, read from its own applied and demanded columns
        ticks = read_ticks(ticks_path(out / name))
        differs = np.abs(ticks["tau_u"] - ticks["tau_u_cmd"]) > 1e-6 * np.maximum(
            1.0, np.abs(ticks["tau_u_cmd"]))
        assert run["clipped_s"]["u"] == pytest.approx(np.count_nonzero(differs) * 1e-3)
        assert comparison["claims"]["clipped"][name] == any(
            v > 0 for v in run["clipped_s"].values())
    assert "los_pid" not in comparison["paper"]  # no paper row for a law the paper lacks


@pytest.mark.timeout(180)
def test_a_campaign_takes_the_example_as_a_controller_axis(
        los_pid: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hil.campaign.summary import read_summary

    out = tmp_path / "campaign"
    code, err = run_cli(capsys, "sweep", str(PAPER), "--out", str(out), "--workers", "1",
                        "--duration", "2", "--no-figures", "--controllers", f"proposed,{los_pid}",
                        "--grid", "controller.lookahead_m=2,4")
    assert code == 0, err
    rows = read_summary(out)
    assert sorted((r["controller.name"], r["controller.lookahead_m"]) for r in rows) == [
        (los_pid, 2.0), (los_pid, 4.0), ("proposed", 2.0), ("proposed", 4.0)]
    assert all(r["status"] == "completed" for r in rows)
    code, err = run_cli(capsys, "sweep", str(PAPER), "--out", str(tmp_path / "bad"),
                        "--workers", "1", "--controllers", "proposed,plugin_fakes:OldSignature")
    assert code == 2 and "'campaign.controllers.1'" in err and "(options, setup)" in err, err


# -- contract breakers ---------------------------------------------------------------------


@pytest.mark.parametrize(("name", "words"), [
    ("plugin_fakes:OldSignature", "(options, setup) is not how its constructor is called"),
    ("plugin_fakes:NoOptions", "Options must be a dataclass"),
    ("plugin_fakes:StepWithoutState", "StepWithoutState.step(t, state) is not how it is "
                                      "called ((self, t: 'float')"),
    ("plugin_fakes:ResetWithoutTarget", "ResetWithoutTarget.reset(t0, state, w0=0.0) is not "
                                        "how it is called"),
    ("plugin_fakes:Missing", "has no 'Missing'"),
    ("no_such_package.law:Law", "module 'no_such_package.law' cannot be imported"),
    ("pid", "'proposed'"),
])
def test_a_wrong_name_or_a_class_that_breaks_the_contract_is_one_sentence_exit_2(
        name: str, words: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for command in ("check", "run"):
        argv = [command, str(PAPER), "--set", f"controller.name={name}"]
        if command == "run":
            argv += ["--out", str(tmp_path / "run"), "--no-figures"]
        code, err = run_cli(capsys, *argv)
        assert code == 2, err
        assert len(err.splitlines()) == 1 and "'controller.name'" in err and words in err, err
    assert not (tmp_path / "run").exists()  # refused before anything was written


@pytest.mark.timeout(60)
@pytest.mark.parametrize(("name", "words"), [
    ("plugin_fakes:RaisesAtTick100", "raised RuntimeError at tick 100 (t = 0.100 s): the gain "
                                     "schedule ran out"),
    ("plugin_fakes:NonFiniteAtTick100", "returned a non-finite input at tick 100 "
                                        "(t = 0.100 s): tau_r = nan"),
    ("plugin_fakes:UndeclaredOutput", "raised AttributeError at tick 0 (t = 0.000 s): "
                                      "'ProposedOutput' object has no attribute 'i_psi'"),
    ("plugin_fakes:NaNDemandAtTick100", "returned a non-finite input at tick 100 "
                                        "(t = 0.100 s): tau_r_cmd = nan"),
    ("plugin_fakes:NaNGuidanceAtTick100", "returned a non-finite guidance output at tick 100 "
                                          "(t = 0.100 s): y_e = nan"),
    ("plugin_fakes:InfiniteDiagnosticAtTick100", "returned a non-finite diagnostic at tick 100 "
                                                 "(t = 0.100 s): d_r_hat = inf"),
    ("plugin_fakes:ReturnsNoneAtTick100", "returned None, not a ControlOutput, at tick 100 "
                                          "(t = 0.100 s)"),
])
def test_a_controller_failing_in_a_simulation_ends_it_faulted_with_one_sentence(
        name: str, words: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code, err = run_cli(capsys, "run", str(PAPER), "--set", f"controller.name={name}",
                        "--duration", "1", "--no-figures", "--out", str(out))
    assert code == 4, err
    sentence = f"controller {name} {words}"
    assert err.splitlines()[-1] == f"hil: {sentence}"  # after the run directory and progress
    metrics = read_json(out / "metrics.json")
    assert metrics["status"] == "faulted" and metrics["reason"] == sentence
    at = 0 if "tick 0 " in words else 100
    assert metrics["ticks"] == at == len(read_ticks(ticks_path(out))["tick"])
    [fault] = [e for e in read_events(out / "events.jsonl") if e["kind"] == "controller_fault"]
    assert fault["tick"] == at and fault["message"] == sentence


@pytest.mark.timeout(60)
@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the ESO metrics
def test_finite_outputs_whose_sum_overflows_are_no_fault(tmp_path: Path) -> None:
    """The per-tick screen sums the output's fields; a sum that overflows on finite values
    sends the tick to the field-by-field check, which lets it pass."""
    config = hil.load(PAPER, overrides={"duration_s": 0.2,
                                        "controller.name": "plugin_fakes:HugeDiagnostics"})
    run = hil.simulate(config)
    assert (run.status, run.ticks.rows) == ("completed", 200), run.metrics.get("reason")
    assert np.all(run.ticks["d_u_hat"] == 1.5e308)


def test_a_controller_failing_while_it_is_built_is_one_sentence_exit_4(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code, err = run_cli(capsys, "run", str(PAPER), "--controller", "plugin_fakes:RaisesInInit",
                        "--duration", "1", "--no-figures", "--out", str(out))
    assert code == 4, err
    sentence = ("controller plugin_fakes:RaisesInInit: building it raised ValueError: no gain "
                "table for this vehicle")
    assert err.splitlines()[-1] == f"hil: {sentence}"
    metrics = read_json(out / "metrics.json")
    assert metrics["ticks"] == 0 and metrics["status"] == "faulted"   # exit 4 <-> faulted
    assert metrics["reason"] == sentence and "error" not in metrics
    events = read_events(out / "events.jsonl")
    [fault] = [e for e in events if e["kind"] == "controller_fault"]
    assert fault["message"] == sentence
    assert events[-1]["kind"] == "end" and events[-1]["status"] == "faulted"


@pytest.mark.realtime   # a bench run that must reach tick 100 before its fault
@pytest.mark.timeout(120)
@pytest.mark.parametrize(("name", "words"), [
    ("plugin_fakes:RaisesAtTick100", "raised RuntimeError at tick 100 (t = 1.000 s): the gain "
                                     "schedule ran out"),
    ("plugin_fakes:NonFiniteAtTick100", "returned a non-finite input at tick 100 (t = 1.000 s): "
                                        "tau_r = nan"),
    ("plugin_fakes:NaNDemandAtTick100", "returned a non-finite input at tick 100 "
                                        "(t = 1.000 s): tau_r_cmd = nan"),
    ("plugin_fakes:ReturnsNoneAtTick100", "returned None, not a ControlOutput, at tick 100 "
                                          "(t = 1.000 s)"),
])
def test_a_controller_failing_on_the_bench_stops_it_safely(
        name: str, words: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench"
    code, err = run_cli(capsys, "run", str(BENCH), "--set", f"controller.name={name}",
                        "--duration", "3", "--no-live", "--no-figures", "--out", str(out),
                        "--set", "bench.realtime.controller_fifo_priority=0")
    assert code == 4, err
    metrics = read_json(out / "metrics.json")
    assert metrics["status"] == "faulted"
    # tick 100's time is its deadline: 1.000 s, later by a period per cycle the clock skipped
    # before it (a host pause); the run ends there, so the run's count is the count before it
    t_fault = (100 + metrics["missed_cycles"]) * 0.01
    sentence = f"controller {name} {words.replace('(t = 1.000 s)', f'(t = {t_fault:.3f} s)')}"
    assert f"faulted: {sentence}" in err, err
    assert "propeller safe" in err and "rudder safe" in err, err
    events = read_events(out / "events.jsonl")
    [fault] = [e for e in events if e["kind"] == "controller_fault"]   # as a simulation's
    assert (fault["tick"], fault["message"]) == (100, sentence)
    safe = [e for e in events if e["kind"] == "safe_state"]
    assert {e["device"] for e in safe} == {"propeller", "rudder"}
    assert len(read_ticks(ticks_path(out))["tick"]) == 100  # nothing after the failing tick


@pytest.mark.realtime   # a bench run
@pytest.mark.timeout(120)
def test_a_controller_failing_while_the_bench_builds_it_writes_its_fault(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench"
    name = "plugin_fakes:RaisesInInit"
    code, err = run_cli(capsys, "run", str(BENCH), "--set", f"controller.name={name}",
                        "--duration", "3", "--no-live", "--no-figures", "--out", str(out),
                        "--set", "bench.realtime.controller_fifo_priority=0")
    sentence = (f"controller {name}: building it raised ValueError: no gain table for this "
                "vehicle")
    assert code == 4 and f"faulted: {sentence}" in err, err
    assert read_json(out / "metrics.json")["status"] == "faulted"
    [fault] = [e for e in read_events(out / "events.jsonl") if e["kind"] == "controller_fault"]
    assert fault["message"] == sentence and fault["tick"] == 0
    assert len(read_ticks(ticks_path(out))["tick"]) == 0


@pytest.mark.realtime   # a bench run
@pytest.mark.timeout(120)
def test_an_output_without_its_declared_fields_stops_the_bench_safely(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The bench screens the output's fields before the allocation sees its inputs: a missing
    one stops the run at that tick, faulted, with both actuators safe and no row for it."""
    out = tmp_path / "bench"
    name = "plugin_fakes:UndeclaredOutput"
    code, err = run_cli(capsys, "run", str(BENCH), "--set", f"controller.name={name}",
                        "--duration", "3", "--no-live", "--no-figures", "--out", str(out),
                        "--set", "bench.realtime.controller_fifo_priority=0")
    assert code == 4, err
    assert (f"faulted: controller {name} raised AttributeError at tick 0 (t = 0.000 s): "
            "'ProposedOutput' object has no attribute 'i_psi'") in err, err
    assert "propeller safe" in err and "rudder safe" in err, err
    assert read_json(out / "metrics.json")["status"] == "faulted"
    assert len(read_ticks(ticks_path(out))["tick"]) == 0


# -- the Python API ------------------------------------------------------------------------


def test_the_api_round_trip_gives_the_same_metrics_and_columns(tmp_path: Path) -> None:
    config = hil.load(PAPER, overrides={"duration_s": 3.0, "metrics.window_start_s": 1.0})
    run = hil.simulate(config)
    assert run.status == "completed" and run.ticks.rows == 3000
    assert run.ticks.units["y_e"] == "m" and run.ticks.units["d_u_hat"] == "m/s^2"
    saved = run.save(tmp_path / "run")
    again = hil.open_run(saved)
    assert again.metrics == run.metrics
    assert list(again.ticks) == list(run.ticks) and again.ticks.units == run.ticks.units
    for name in run.ticks:
        np.testing.assert_allclose(again.ticks[name], run.ticks[name], rtol=1e-11, atol=1e-300)
    assert again.config == run.config
    # a directory the CLI wrote reads the same way, with the same metrics as the API's run
    code = main(["run", str(PAPER), "--set", "duration_s=3", "--set", "metrics.window_start_s=1",
                 "--no-figures", "--out", str(tmp_path / "cli")])
    assert code == 0
    cli = hil.open_run(tmp_path / "cli")
    assert list(cli.ticks) == list(run.ticks)
    assert (cli.metrics["status"], cli.metrics["ticks"]) == ("completed", 3000)
    for key in ("mse_p", "mse_a", "mse_u", "mse_r"):
        assert cli.metrics[key] == pytest.approx(run.metrics[key], rel=1e-12), key


def test_the_api_compare_and_its_errors(tmp_path: Path) -> None:
    config = hil.load(PAPER, overrides=["duration_s=0.5"])
    runs = hil.compare(config, controllers=["proposed", "sliding_mode"])
    assert list(runs) == ["proposed", "sliding_mode"]
    assert "d_u_hat" in runs["proposed"].ticks and "d_u_hat" not in runs["sliding_mode"].ticks
    with pytest.raises(ConfigError, match=r"'controller\.name'"):
        hil.compare(config, controllers=["pid"])
    with pytest.raises(ConfigError, match="a run directory"):
        hil.open_run(tmp_path)
    with pytest.raises(ConfigError, match="devices"):
        hil.simulate(hil.load(BENCH))


def test_the_api_compare_on_two_processes_is_the_serial_comparison(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """hil.compare(workers=2) runs each law in a spawned process of its own and gives the
    runs that one process gives one after the other, bit for bit, in the order asked."""
    config = hil.load(PAPER, overrides=["duration_s=0.5"])
    monkeypatch.setenv(PARENT_PID, str(os.getpid()))
    elsewhere = ["proposed", "plugin_fakes:ElsewhereOnly"]
    with pytest.raises(ControllerError, match="built in the process that asked for the run"):
        hil.compare(config, controllers=elsewhere)
    away = hil.compare(config, controllers=elsewhere, workers=2)["elsewhere_only"]
    assert (away.status, away.ticks.rows) == ("completed", 500), away.metrics.get("reason")
    laws = ["sliding_mode", "proposed", "backstepping"]
    serial = hil.compare(config, controllers=laws)
    parallel = hil.compare(config, controllers=laws, workers=2)
    assert list(parallel) == list(serial) == laws
    for name in laws:
        assert parallel[name].metrics.keys() == serial[name].metrics.keys()
        for key, value in serial[name].metrics.items():
            if key != "elapsed_s":   # the wall time of the run
                assert parallel[name].metrics[key] == value, (name, key)
        assert list(parallel[name].ticks) == list(serial[name].ticks)
        for column in serial[name].ticks:
            np.testing.assert_array_equal(parallel[name].ticks[column],
                                          serial[name].ticks[column])
        assert parallel[name].config == serial[name].config
    assert serial["proposed"].metrics["mse_p"] != serial["sliding_mode"].metrics["mse_p"]
    for wrong in (-1, 1.5, True):
        with pytest.raises(ValueError, match="workers must be a whole number"):
            hil.compare(config, controllers=laws, workers=wrong)   # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="controllers of different names"):
        hil.compare(config, controllers=["los_pid", "los_pid:LosPid"], workers=2)


def test_import_hil_stays_light() -> None:
    code = ("import sys, hil, hil.errors; "
            "print(sorted(m for m in ('numpy', 'hil.api', 'hil.sim.loop') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=True)
    assert done.stdout.strip() == "[]"
