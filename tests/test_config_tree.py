"""The typed configuration tree: one validation for ``hil check`` and ``hil run``, each
setting in one place, every driver default resolved, non-finite numbers refused, the key
reference generated, and the resolved config reproducing a run."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from drivers.feetech.driver import SmsOptions
from drivers.feetech.emulator import SmsEmulatorOptions
from drivers.s7.driver import S7Options
from drivers.s7.emulator import V90EmulatorOptions
from hil.cli import main
from hil.config.loader import load_config, to_data
from hil.config.reference import reference_markdown

pytestmark = pytest.mark.transport

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "bench_configs" / "sil_paper.yaml"
SHIPPED = ROOT / "bench_configs" / "v90_sm150.yaml"
EMULATED = "devices:\n  propeller: {url: emu://v90}\n  rudder: {url: emu://sm150}\n"


def _write(tmp_path: Path, text: str, name: str = "cfg.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _sentence(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """Run ``hil ARGV`` in-process; expect exit 2 and exactly one line on stderr."""
    capsys.readouterr()
    code = main(list(argv))
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code == 2, captured.err
    assert len(lines) == 1, lines
    return lines[0]


def _check_and_run(capsys: pytest.CaptureFixture[str], tmp_path: Path, config: Path,
                   *extra: str) -> tuple[str, str]:
    """The sentence of ``hil check`` and of ``hil run`` (which must start nothing)."""
    checked = _sentence(capsys, "check", str(config), *extra)
    out = tmp_path / "run"
    ran = _sentence(capsys, "run", str(config), "--out", str(out), "--no-live",
                    "--no-figures", *extra)
    assert not out.exists()  # refused before a run directory, a process or a device
    return checked, ran


# -- the cases check accepted and run refused, or both accepted silently ------------------

SILENT_CASES = [
    ("device named thruster, no bench:",
     "devices:\n  thruster: {url: emu://v90}\n", (), "'devices.thruster'"),
    ("tau_u_min above tau_u_max", "limits: {tau_u_min: 600, tau_u_max: 500}\n", (),
     "'limits.tau_u_min'"),
    ("tau_r_min above tau_r_max", "limits: {tau_r_min: 10, tau_r_max: -10}\n", (),
     "'limits.tau_r_min'"),
    ("window after the duration",
     "duration_s: 10\nmetrics: {window_start_s: 20, window_end_s: 30}\n", (),
     "'metrics.window_start_s'"),
    ("window ending before it starts",
     "metrics: {window_start_s: 20, window_end_s: 10}\n", (), "'metrics.window_end_s'"),
    ("fault after the duration", EMULATED + "duration_s: 5\n"
     "faults:\n  - {target: rudder, kind: silent, t: 8}\n", (), "'faults[0]'"),
    ("fault by tick after the duration", EMULATED + "duration_s: 5\n"
     "faults:\n  - {target: rudder, kind: silent, tick: 600}\n", (), "'faults[0]'"),
    ("--fault after the duration", EMULATED + "duration_s: 5\n",
     ("--set", "faults=[rudder:silent@t=7]"), "'faults[0]'"),
    ("empty file", "", (), "empty"),
    ("only comments", "# nothing here\n", (), "empty"),
    ("s7 host that is no address", "devices:\n  propeller: {url: 's7://999.1.1.1'}\n", (),
     "'devices.propeller.url'"),
]


@pytest.mark.parametrize("text, extra, key", [c[1:] for c in SILENT_CASES],
                         ids=[c[0] for c in SILENT_CASES])
def test_check_and_run_refuse_the_same_mistake_in_one_sentence(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str,
        extra: tuple[str, ...], key: str) -> None:
    config = _write(tmp_path, text)
    checked, ran = _check_and_run(capsys, tmp_path, config, *extra)
    assert checked == ran  # one validation function
    assert str(config) in checked and key in checked


def test_a_run_the_flag_cuts_short_inside_its_window_is_not_a_config_error(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--duration`` below the window start is a run cut short on purpose: accepted, and the
    check says the metrics will be over the whole run."""
    config = _write(tmp_path, EMULATED + "duration_s: 30\nmetrics: {window_start_s: 20}\n")
    from hil.config.checks import validate

    loaded = load_config(config, flags=["duration_s=2.0"])
    assert loaded.scenario.duration_s == 2.0 and loaded.flags == {"duration_s": 2.0}
    assert validate(loaded) == []
    capsys.readouterr()
    assert main(["check", str(config), "--duration", "2"]) == 0
    out = capsys.readouterr().out
    assert "for 2 s" in out
    assert ("metrics over [0, 1.99] s as planned: the whole run: it ended at 1.99 s, before the "
            "configured window [20, 200] s began") in out


def test_a_duration_set_below_the_window_is_the_configs_mistake(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--set duration_s`` edits the config (the flag cuts a run short): refused, and the
    sentence says what cuts a run short."""
    config = _write(tmp_path, EMULATED + "duration_s: 30\nmetrics: {window_start_s: 20}\n")
    sentence = _sentence(capsys, "check", str(config), "--set", "duration_s=2")
    assert "'metrics.window_start_s'" in sentence and "duration_s = 2 s" in sentence
    assert "--duration" in sentence


SOAK_FAULT = "controller:stall@t=135:factor=5"


def test_a_fault_before_the_flags_duration_is_accepted_past_the_files() -> None:
    """The soak's run: the file says 120 s, ``--duration 180``, a fault at 135 s."""
    from hil.config.checks import validate

    config = load_config(SHIPPED, flags=["duration_s=180"])
    faults = validate(config, [SOAK_FAULT, "controller:stall@tick=17999:factor=5"])
    assert [(f.key, f.t_s, f.tick) for f in faults] == [("--fault[0]", 135.0, None),
                                                        ("--fault[1]", None, 17999)]


def test_hil_check_takes_the_run_flags_and_accepts_the_soaks_run(
        capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    assert main(["check", str(SHIPPED), "--duration", "180", "--fault", SOAK_FAULT]) == 0
    out = capsys.readouterr().out
    assert "for 180 s" in out and "1 fault(s)" in out
    assert "metrics over [20, 120] s as planned: the configured window" in out


@pytest.mark.parametrize("flags, key, when", [
    (("--fault", SOAK_FAULT), "'--fault[0]'", "'t = 135 s'"),
    (("--fault", "rudder:drop_replies@t=1:n=1", "--fault", "controller:stall@tick=12000"),
     "'--fault[1]'", "'tick 12000 = 120 s at 100 Hz'"),
])
def test_a_fault_at_or_after_the_flags_duration_is_refused_naming_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: tuple[str, ...], key: str,
        when: str) -> None:
    """``--duration 120`` on the file's 120 s is the same end; 20 s ends before 135 s."""
    duration = "20" if SOAK_FAULT in flags else "120"
    checked, ran = _check_and_run(capsys, tmp_path, SHIPPED, "--duration", duration, *flags)
    assert checked == ran
    assert checked == (f"hil: {SHIPPED}: {key} must be a fault within the run, before its end "
                       f"at --duration {duration} s, got {when}")


def test_a_fault_of_the_file_after_the_flags_duration_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The file's own fault at 25 s never fires in a run ``--duration 2`` cuts to 2 s."""
    config = _write(tmp_path, EMULATED + "duration_s: 30\n"
                    "faults:\n  - {target: rudder, kind: silent, t: 25}\n")
    checked, ran = _check_and_run(capsys, tmp_path, config, "--duration", "2")
    assert checked == ran and "'faults[0]'" in checked and "--duration 2 s" in checked


def test_the_controller_flag_wins_over_the_files_controller(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A controller the file names but this computer lacks does not stop a run of another one
    (the config is built once, with the flag applied)."""
    config = _write(tmp_path, EMULATED + "controller: {name: 'no_such_package.law:Law'}\n")
    capsys.readouterr()
    assert main(["check", str(config), "--controller", "backstepping"]) == 0
    assert "backstepping controller" in capsys.readouterr().out
    assert load_config(config, flags=["controller.name=backstepping"]).flags == {
        "controller.name": "backstepping"}
    sentence = _sentence(capsys, "check", str(config))
    assert "'controller.name'" in sentence and "no_such_package" in sentence


# -- one place per setting; moved keys name their new place ---------------------------------

MOVED = [
    ("bench:\n  control_rate_hz: 100\n", "'bench.control_rate_hz'", "'controller.rate_hz'"),
    ("bench:\n  duration_s: 5\n", "'bench.duration_s'", "'duration_s'"),
    ("actuators:\n  rudder: {max_angle_rad: 0.5}\n", "'actuators.rudder.max_angle_rad'",
     "'devices.rudder.limits.angle_rad'"),
    (EMULATED.replace("{url: emu://v90}", "{url: emu://v90, emulator: "
                      "{heartbeat_timeout_s: 0.5}}"),
     "'devices.propeller.emulator.heartbeat_timeout_s'",
     "'devices.propeller.heartbeat.timeout_s'"),
    (EMULATED.replace("{url: emu://sm150}", "{url: emu://sm150, emulator: "
                      "{byte_order: big}}"),
     "'devices.rudder.emulator.byte_order'", "'devices.rudder.byte_order'"),
]


@pytest.mark.parametrize("text, old, new", MOVED)
def test_a_moved_key_is_refused_naming_its_new_place(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, old: str,
        new: str) -> None:
    checked, ran = _check_and_run(capsys, tmp_path, _write(tmp_path, text))
    assert checked == ran
    assert old in checked and new in checked


def test_dependent_values_are_derived_from_their_one_place(tmp_path: Path) -> None:
    config = load_config(_write(tmp_path, "controller: {rate_hz: 50}\ndevices:\n"
                                "  propeller: {url: emu://v90, heartbeat: {timeout_s: 0.8}}\n"
                                "  rudder: {url: emu://sm150, limits: {angle_rad: 0.4},"
                                " byte_order: big, echo: true}\n"), flags=["duration_s=3"])
    assert config.bench.control_rate_hz == 50.0          # the one control rate
    assert config.scenario.duration_s == 3.0             # the flag wins
    assert config.actuators.paper is not None
    assert config.actuators.paper.rudder.max_angle_rad == 0.4  # the one travel limit
    propeller, rudder = config.devices["propeller"], config.devices["rudder"]
    assert isinstance(propeller.emulator, V90EmulatorOptions)
    assert propeller.emulator.heartbeat_timeout_s == 0.8  # one link timeout, both ends
    assert propeller.emulator.tags == propeller.options.tags  # type: ignore[attr-defined]
    assert isinstance(rudder.emulator, SmsEmulatorOptions)
    assert (rudder.emulator.byte_order, rudder.emulator.echo) == ("big", True)
    # without devices the simulation keeps its 1 kHz default, and may go beyond the bench's
    sim = _write(tmp_path, "name: sim\n", "sim.yaml")
    assert load_config(sim).scenario.controller.rate_hz == 1000.0
    assert load_config(sim, ["controller.rate_hz=5000"]).scenario.controller.rate_hz == 5000.0


# -- non-finite numbers ----------------------------------------------------------------------

NONFINITE = [
    ("plant:\n  initial: {x: .nan}\n", (), "'plant.initial.x'"),
    ("limits: {tau_u_max: -.inf}\n", (), "'limits.tau_u_max'"),
    ("plant:\n  initial: {x: 1e999}\n", (), "'plant.initial.x'"),
    ("plant:\n  initial: {x: 1.0e+999}\n", (), "'plant.initial.x'"),
    ("name: x\n", ("--set", "plant.initial.x=.inf"), "'plant.initial.x'"),
    ("name: x\n", ("--set", "controller.proposed.k_x=1e999"), "'controller.proposed.k_x'"),
    (EMULATED.replace("{url: emu://v90}", "{url: emu://v90, limits: "
                      "{max_accel_rad_s2: .inf}}"), (),
     "'devices.propeller.limits.max_accel_rad_s2'"),
    (EMULATED.replace("{url: emu://sm150}", "{url: emu://sm150, emulator: "
                      "{voltage_v: .nan}}"), (), "'devices.rudder.emulator.voltage_v'"),
    (EMULATED + "faults:\n  - {target: rudder, kind: silent, t: .inf}\n", (),
     "'faults.0.t'"),
]


@pytest.mark.parametrize("text, extra, key", NONFINITE)
def test_a_non_finite_number_anywhere_is_refused_naming_the_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str,
        extra: tuple[str, ...], key: str) -> None:
    checked, ran = _check_and_run(capsys, tmp_path, _write(tmp_path, text), *extra)
    assert checked == ran
    assert key in checked and "finite" in checked


# -- the resolved config: every value, accepted back, reproducing the run --------------------


def _leaves(data: Any, path: str = "") -> set[str]:
    if isinstance(data, dict):
        return set().union(*(_leaves(v, f"{path}.{k}" if path else str(k))
                             for k, v in data.items())) if data else {path}
    return {path}


def _default_leaves(options: Any, prefix: str) -> set[str]:
    from drivers.schema import dump

    return {f"{prefix}.{leaf}" for leaf in _leaves(dump(options))}


def test_resolved_holds_every_driver_and_emulator_default(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(SHIPPED), "--resolved"]) == 0
    data = yaml.safe_load(capsys.readouterr().out)
    leaves = _leaves(data)
    for expected in (_default_leaves(S7Options(), "devices.propeller")
                     | _default_leaves(SmsOptions(), "devices.rudder")):
        assert expected in leaves, expected
    emulators = (_default_leaves(V90EmulatorOptions(), "devices.propeller.emulator")
                 | _default_leaves(SmsEmulatorOptions(), "devices.rudder.emulator"))
    derived = {"devices.propeller.emulator.heartbeat_timeout_s",
               "devices.rudder.emulator.byte_order", "devices.rudder.emulator.echo"}
    for expected in emulators - derived:
        if not expected.startswith("devices.propeller.emulator.tags"):
            assert expected in leaves, expected
    rudder = data["devices"]["rudder"]
    assert (rudder["direction"], rudder["zero_offset_rad"], rudder["torque_on_open"]) == (
        1, 0.0, True)
    assert data["devices"]["propeller"]["reconnect"]["enabled"] is True
    assert data["devices"]["propeller"]["tags"]["status"]["status_word"]["offset"] == 2
    assert data["controller"]["rate_hz"] == 100.0 and "control_rate_hz" not in data["bench"]
    # fed back, it is the same tree
    again = load_config(_write(tmp_path, yaml.safe_dump(data), "resolved.yaml"))
    assert to_data(again) == data


def test_resolved_output_fed_back_to_run_reproduces_the_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source = _write(tmp_path, PAPER.read_text(encoding="utf-8").replace(
        "duration_s: 200.0", "duration_s: 3.0").replace("window_start_s: 50.0",
                                                         "window_start_s: 1.0"), "short.yaml")
    assert main(["check", str(source), "--resolved", "--set", "controller.rate_hz=200"]) == 0
    resolved = _write(tmp_path, capsys.readouterr().out, "resolved.yaml")
    metrics = []
    for config, extra in ((source, ["--set", "controller.rate_hz=200"]), (resolved, [])):
        out = tmp_path / f"run-{config.stem}"
        assert main(["run", str(config), "--out", str(out), "--no-figures", *extra]) == 0
        metrics.append(json.loads((out / "metrics.json").read_text()))
    first, second = metrics
    assert first["ticks"] == second["ticks"] == 600
    for key in ("mse_p", "mse_a", "mse_u", "mse_r", "tau_u_max", "tau_r_max_abs"):
        assert second[key] == pytest.approx(first[key], rel=1e-12, abs=1e-15), key


# -- the reference and the version ------------------------------------------------------------


def test_docs_config_md_is_the_generated_reference() -> None:
    """Fails when a key, default, unit or doc changed without
    ``hil schema --no-plugins > docs/config.md``."""
    assert (ROOT / "docs" / "config.md").read_text(encoding="utf-8") == reference_markdown()


def test_the_reference_names_every_key_of_the_resolved_bench_config() -> None:
    text = reference_markdown()
    data = to_data(load_config(SHIPPED))
    for leaf in _leaves(data):
        generic = leaf.replace("devices.propeller", "devices.NAME").replace(
            "devices.rudder", "devices.NAME")
        parts = generic.split(".")
        if "tags" in parts:  # devices.NAME.tags.status.<tag>.db -> ...status.NAME.db
            parts[parts.index("tags") + 2] = "NAME"
        key = ".".join(parts)
        if key in ("devices.NAME.url",):
            continue
        assert f"`{key}`" in text, key


def test_version_prints_the_installed_version(capsys: pytest.CaptureFixture[str]) -> None:
    from importlib.metadata import version

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"hil {version('hil')}"
