"""Config loading: every mistake is one sentence with the file and the key, exit code 2;
--set overrides apply; the resolved config round-trips; sections validate."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.feetech.driver import SmsOptions
from hil.cli import main
from hil.config import loader as config_module
from hil.config.loader import load_config, resolve, to_yaml
from hil.config.overrides import apply_overrides
from hil.errors import ConfigError

pytestmark = pytest.mark.transport

PAPER = Path(__file__).resolve().parents[1] / "bench_configs" / "sil_paper.yaml"


def write(tmp_path: Path, text: str, name: str = "cfg.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def check_fails(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """Run ``hil check`` in-process, expect exit 2, return the one line on stderr."""
    code = main(["check", *argv])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# -- each kind of mistake, through the CLI -------------------------------------------------


def test_malformed_yaml_names_file_and_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                            ) -> None:
    path = write(tmp_path, "plant:\n  initial:\n    x: [1, 2\n    y: 3\nduration_s: 5\n")
    line = check_fails(capsys, str(path))
    assert str(path) in line
    assert "valid YAML" in line
    assert "line " in line


def test_unknown_nested_key_lists_the_known_ones(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, "plant:\n  initial:\n    q: 3\n")
    line = check_fails(capsys, str(path))
    assert str(path) in line and "'plant.initial.q'" in line
    assert "x, y, psi, u, v, r" in line


def test_unknown_top_level_section(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    line = check_fails(capsys, str(write(tmp_path, "controler:\n  name: proposed\n")))
    assert "'controler'" in line and "controller" in line and "devices" in line


def test_wrong_type_says_what_was_expected(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, "controller:\n  rate_hz: fast\n")
    line = check_fails(capsys, str(path))
    assert "'controller.rate_hz'" in line and "a number in Hz" in line and "'fast'" in line


def test_out_of_range_value_gives_the_range(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    line = check_fails(capsys, str(write(tmp_path, "duration_s: -5\n")))
    assert "'duration_s'" in line and "from 0" in line and "-5" in line


def test_bad_choice_lists_the_choices(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    line = check_fails(capsys, str(write(tmp_path, "controller: {name: pid}\n")))
    assert "'controller.name'" in line and "'sliding_mode'" in line and "'pid'" in line


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.yaml"
    line = check_fails(capsys, str(missing))
    assert str(missing) in line and "No such file" in line


@pytest.mark.parametrize(("content", "expected"), [
    (None, "must be a readable YAML file, got 'No such file or directory'"),
    ("a directory", "must be a readable YAML file, got 'Is a directory'"),
    (b"duration_s: 5\nname: \xe9t\xe9\n", "must be a readable YAML file, got \"'utf-8' codec "
     "can't decode byte 0xe9 in position 20: invalid continuation byte\""),
    (b"duration_s: [1, 2\nname: x\n",
     "must be valid YAML (expected ',' or ']', but got ':' at line 2, column 5)"),
    (b"scenario:\n\tduration_s: 5\n",
     "must be valid YAML (found character '\\t' that cannot start any token at line 2, column 1)"),
    (b"duration_s: 5\nduration_s: 6\n", "must be valid YAML (duplicate key 'duration_s' at line "
     "2, column 1)"),
    (b"\nduration_s: 5\nname: a\x07b\n", "must be valid YAML (unacceptable character #x0007 "
     "at line 3, column 8)"),
    (b"- duration_s\n- 5\n", "must be a mapping of sections, got 'list'"),
    (b"5\n", "must be a mapping of sections, got 'int'"),
    (b"# duration_s: 5\n", "must be a mapping of sections (the file holds none: it is empty or "
     "only comments)"),
])
def test_an_unreadable_or_malformed_file_is_one_sentence_naming_it(
        tmp_path: Path, content: bytes | str | None, expected: str) -> None:
    """read_yaml's sentence, whole: the file, what it must be, and where YAML found the
    problem (lines and columns counted from 1)."""
    path = tmp_path / "bench.yaml"
    if content == "a directory":
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    with pytest.raises(ConfigError) as caught:
        config_module.read_yaml(path)
    assert str(caught.value) == f"{path}: the document {expected}"


def test_an_override_sets_a_list_element_whole_and_an_empty_value_is_an_empty_string() -> None:
    data: dict[str, object] = {"name": "x", "faults": [{"a": 1}, {"b": 2}]}
    apply_overrides(data, ["faults.1={c: 3}", "name="])
    assert data == {"name": "", "faults": [{"a": 1}, {"c": 3}]}


@pytest.mark.parametrize(("override", "message"), [
    ("faults.x.tick=3", "'faults.x' must be an index from 0 to 1 into the list, got 'x'"),
    ("faults.5=3", "'faults.5' must be an index from 0 to 1 into the list, got '5'"),
    ("faults.-1=3", "'faults.-1' must be an index from 0 to 1 into the list, got '-1'"),
    ("duration_s.x=3", "'duration_s' must be a mapping to hold 'x', got 5"),
    ("duration_s.x.y=3", "'duration_s' must be a mapping to hold 'x', got 5"),
    ("faults.1.b.c=4", "'faults.1.b' must be a mapping to hold 'c', got 2"),
    ("faults.1.b.c.d=4", "'faults.1.b' must be a mapping to hold 'c', got 2"),
    ("nokey", "'--set' must be KEY=VALUE with a dotted KEY (such as plant.initial.x=4), got "
     "'nokey'"),
])
def test_an_override_that_cannot_apply_is_one_sentence_naming_its_path(
        override: str, message: str) -> None:
    data = {"duration_s": 5, "faults": [{"a": 1}, {"b": 2}]}
    with pytest.raises(ConfigError) as caught:
        apply_overrides(data, [override])
    assert str(caught.value) == message


def test_duplicate_key_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    line = check_fails(capsys, str(write(tmp_path, "duration_s: 5\nduration_s: 6\n")))
    assert "duplicate key 'duration_s'" in line and "line 2" in line


@pytest.mark.parametrize(("override", "key"), [
    ("nokey", "'--set'"),
    ("=3", "'--set'"),
    ("plant..x=3", "'--set'"),
    ("plant.initial.q=3", "'plant.initial.q'"),
    ("plant.initial.x.deeper=3", "'plant.initial.x'"),
    ("duration_s=long", "'duration_s'"),
])
def test_bad_set_names_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                               override: str, key: str) -> None:
    path = write(tmp_path, "plant:\n  initial: {x: 8}\n")
    line = check_fails(capsys, str(path), "--set", override)
    assert str(path) in line and key in line


def test_cli_subprocess_error_is_one_sentence(tmp_path: Path) -> None:
    """The installed entry point, as a user runs it: exit 2, one line, no traceback."""
    path = write(tmp_path, "plant:\n  vehicle:\n    m: -1\n")
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(path), "--duration", "1"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert str(path) in proc.stderr and "'plant.vehicle.m'" in proc.stderr
    assert "at least 0.001" in proc.stderr
    assert proc.stdout == ""


def test_check_accepts_the_paper_config(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(PAPER)]) == 0
    out = capsys.readouterr().out
    assert "valid" in out and "proposed" in out and "1000 Hz" in out and "200 s" in out


# -- overrides and the resolved config -----------------------------------------------------


def test_set_overrides_apply_with_yaml_types(tmp_path: Path) -> None:
    path = write(tmp_path, "plant:\n  initial: {x: 8}\n")
    config = load_config(path, ["plant.initial.x=4", "controller.saturate_baselines=true",
                                "controller.name=sliding_mode", "duration_s=1e-3",
                                "path.waypoints.points=[[0, 0], [5, 5], [10, 0]]"])
    s = config.scenario
    assert s.plant.initial.x == 4.0 and isinstance(s.plant.initial.x, float)
    assert s.controller.saturate_baselines is True
    assert s.controller.name == "sliding_mode"
    assert s.duration_s == pytest.approx(1e-3)  # YAML 1.1 reads 1e-3 as a string
    assert s.path.waypoints.points == ((0.0, 0.0), (5.0, 5.0), (10.0, 0.0))
    assert s.plant.initial.y == -8.0  # untouched default


def test_set_takes_device_urls_with_query_strings(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  propeller: {url: emu://v90}\n  rudder: {url: emu://sm150}\n")
    config = load_config(path, ["devices.propeller.url=s7://192.168.0.1?rack=0&slot=1",
                                "devices.rudder.url=/dev/ttyUSB0?baud=115200&id=1",
                                "devices.rudder.emulator.id=2"])
    assert config.devices["propeller"].url == "s7://192.168.0.1?rack=0&slot=1"
    assert config.devices["rudder"].url == "/dev/ttyUSB0?baud=115200&id=1"
    # the options are the backend's, with every default; a real address ignores emulator:
    assert config.devices["rudder"].options == SmsOptions()
    assert config.devices["rudder"].emulator is None


@settings(max_examples=60, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False, width=64))
def test_any_float_written_by_repr_reads_back_exactly(value: float) -> None:
    """``repr`` writes 1e-05 and 1e+16, which YAML 1.1 reads as strings: still numbers here."""
    data = apply_overrides({}, [f"plant.initial.x={value!r}"])
    assert resolve(data).scenario.plant.initial.x == value


def test_later_set_wins_and_indexes_lists(tmp_path: Path) -> None:
    path = write(tmp_path, "faults:\n  - {target: plant, kind: nonfinite, tick: 5}\n")
    config = load_config(path, ["duration_s=3", "duration_s=4", "faults.0.tick=9"])
    assert config.scenario.duration_s == 4.0
    assert config.faults == [{"target": "plant", "kind": "nonfinite", "tick": 9}]
    with pytest.raises(ConfigError, match=r"'faults\.1'.*index from 0 to 0"):
        load_config(path, ["faults.1.tick=9"])


def test_resolved_config_round_trips(tmp_path: Path) -> None:
    source = write(tmp_path, "plant:\n  initial: {x: 3}\ndevices:\n  rudder:\n"
                   "    url: emu://sm150\n    emulator: {id: 3}\n    limits: {angle_rad: 0.5}\n"
                   "faults:\n- {target: plant, kind: nonfinite, tick: 9}\n"
                   "record: {point_table_hz: 5}\n")
    config = load_config(source, ["limits.tau_r_max=300"])
    text = to_yaml(config)
    again = load_config(write(tmp_path, text, "resolved.yaml"))
    assert again.scenario == config.scenario
    assert again.devices == config.devices
    assert [(d.name, d.url) for d in config.devices.values()] == [("rudder", "emu://sm150")]
    assert again.bench == config.bench
    assert again.faults == config.faults == [{"target": "plant", "kind": "nonfinite", "tick": 9}]
    assert again.sections == config.sections and config.sections["record"].point_table_hz == 5
    top = [line.split(":")[0] for line in text.splitlines()[1:] if line[:1].isalpha()]
    assert top == ["name", "plant", "path", "controller", "limits", "duration_s", "metrics",
                   "bench", "actuators", "devices", "record", "faults"]   # as documented
    assert "\nlimits: {tau_u_min: 0.0, tau_u_max: 500.0, " in text   # a leaf mapping on a line
    assert again.scenario.limits.tau_r_max == 300.0
    data = yaml.safe_load(text)
    assert data["plant"]["vehicle"]["m"] == 185.0  # defaults are written out
    rudder = data["devices"]["rudder"]  # the driver's and the emulator's defaults written out
    assert rudder["url"] == "emu://sm150" and rudder["limits"] == {"angle_rad": 0.5,
                                                                   "rate_rad_s": 2.0}
    assert rudder["emulator"]["id"] == 3 and rudder["emulator"]["slew_rate_rad_s"] == 4.0
    assert rudder["direction"] == 1 and rudder["torque_on_open"] is True
    assert again.devices["rudder"].emulator == config.devices["rudder"].emulator


def test_check_resolved_prints_loadable_yaml(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(PAPER), "--resolved", "--set", "duration_s=70"]) == 0
    data = yaml.safe_load(capsys.readouterr().out)
    assert data["duration_s"] == 70.0
    assert data["controller"]["proposed"]["k_chi_r"] == 50.0


def test_run_name_from_file_unless_the_config_names_it(tmp_path: Path) -> None:
    assert load_config(write(tmp_path, "duration_s: 1\n", "trial.yaml")).name == "trial"
    assert load_config(write(tmp_path, "name: mine\n", "other.yaml")).name == "mine"


# -- devices, bench and registered sections ------------------------------------------------


def test_device_url_must_be_a_string(tmp_path: Path) -> None:
    path = write(tmp_path, "devices:\n  rudder:\n    url: 5\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.key == "devices.rudder.url" and str(path) in str(info.value)
    with pytest.raises(ConfigError, match="'devices.rudder'"):
        load_config(write(tmp_path, "devices:\n  rudder: emu://sm150\n"))


def test_check_refuses_an_unknown_emulator(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, "devices:\n  thing:\n    url: emu://warp_drive\n")
    line = check_fails(capsys, str(path))
    assert str(path) in line and "'devices.thing.url'" in line and "sm150" in line


def test_check_validates_the_driver_options_of_an_emulated_device(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The emulator starts for a moment to give its driver an address; the driver then refuses
    the option (and nothing is left running: the leak check)."""
    path = write(tmp_path, "devices:\n  rudder:\n    url: emu://sm150\n"
                 "    limits: {angle_rad: 4}\n")
    line = check_fails(capsys, str(path))
    assert str(path) in line and "'devices.rudder.limits.angle_rad'" in line
    path = write(tmp_path, "devices:\n  rudder:\n    url: emu://sm150\n    colour: red\n")
    assert "'devices.rudder" in check_fails(capsys, str(path))
    assert main(["check", str(write(tmp_path, "devices:\n  rudder: {url: emu://sm150}\n"))]) == 0
    assert "rudder: SmsServo at emulator sm150" in capsys.readouterr().out


def test_run_stops_on_a_driver_option_before_anything_starts(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, "devices:\n  rudder:\n    url: emu://sm150\n"
                 "    limits: {angle_rad: -1}\n")
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-live"]) == 2
    assert "'devices.rudder.limits.angle_rad'" in capsys.readouterr().err
    assert not out.exists()


def test_bench_section_is_validated_by_its_dataclass(tmp_path: Path) -> None:
    import hil.config.bench  # noqa: F401  (the project's own module: never skipped)
    path = write(tmp_path, "bench:\n  control_rate_hz: 0\n")
    with pytest.raises(ConfigError, match=r"cfg.yaml: 'bench.control_rate_hz'"):
        load_config(path)


@dataclasses.dataclass(frozen=True)
class _Telemetry:
    port: int = dataclasses.field(default=9000, metadata={"doc": "UDP port", "unit": "",
                                                          "min": 1024, "max": 65535})
    host: str = "127.0.0.1"
    retries: int | None = dataclasses.field(default=None, metadata={"min": 0})


@pytest.mark.parametrize(("spec", "built"), [
    ((__name__, "_Telemetry"), _Telemetry(port=9100)),     # imported when a config is loaded
    (("no_such_module_of_hil", "Telemetry"), {"port": 9100}),   # not there yet: as given
    ((__name__, "NoSuchClass"), {"port": 9100}),
    (None, {"port": 9100}),
])
def test_a_section_named_by_module_and_class_is_imported_when_a_config_is_loaded(
        monkeypatch: pytest.MonkeyPatch, spec: tuple[str, str] | None, built: object) -> None:
    monkeypatch.setitem(config_module.SECTIONS, "telemetry", None)   # restored afterwards
    if spec is not None:
        config_module.register_section("telemetry", spec)
    assert resolve({"telemetry": {"port": 9100}}).sections["telemetry"] == built
    if not isinstance(built, dict):
        return
    assert resolve({"telemetry": None}).sections["telemetry"] == {}
    with pytest.raises(ConfigError) as caught:
        resolve({"telemetry": 3})
    assert str(caught.value) == "'telemetry' must be a mapping, got 3"


@pytest.mark.parametrize(("data", "message"), [
    ({"devices": [1]}, "'devices' must be a mapping of device names to {url: ..., options}, "
     "got [1]"),
    ({"devices": {"rudder": "emu://sm150"}}, "'devices.rudder' must be a mapping with at least "
     "a 'url', got 'emu://sm150'"),
    ({"devices": {"rudder": {"url": "  "}}}, "'devices.rudder.url' must be a device URL string "
     "(s7://..., /dev/tty..., emu://MODEL), got '  '"),
    ({"devices": {"rudder": {"url": 7}}}, "'devices.rudder.url' must be a device URL string "
     "(s7://..., /dev/tty..., emu://MODEL), got 7"),
    ({"faults": {"at": 1}}, "'faults' must be a list, got {'at': 1}"),
    ({"duration_s": math.nan}, "'duration_s' must be a finite number, got nan"),
    ({"plant": {"initial": {"u0": math.inf}}}, "'plant.initial.u0' must be a finite number, "
     "got inf"),
    ({"nosuch": 1}, "'nosuch' must be one of the sections name, plant, path, controller, "
     "limits, duration_s, metrics, bench, actuators, devices, faults, campaign, record, got "
     "'nosuch'"),
])
def test_a_misshapen_section_is_one_sentence_naming_its_key(
        data: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        resolve(data)
    assert str(caught.value) == message


def test_a_registered_section_is_built_and_validated(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(config_module.SECTIONS, "telemetry", _Telemetry)
    config = load_config(write(tmp_path, "telemetry: {port: 9100}\n"))
    assert config.sections["telemetry"] == _Telemetry(port=9100)
    with pytest.raises(ConfigError, match=r"'telemetry.port' must be an integer from 1024"):
        load_config(write(tmp_path, "telemetry: {port: 80}\n"))
    with pytest.raises(ConfigError, match=r"'telemetry.hots'.*port, host, retries"):
        load_config(write(tmp_path, "telemetry: {hots: x}\n"))
    with pytest.raises(ConfigError, match=r"'telemetry.retries' must be an integer or null of "
                                          r"at least 0, got 1.5"):
        load_config(write(tmp_path, "telemetry: {retries: 1.5}\n"))
    assert load_config(write(tmp_path, "telemetry: {retries: null}\n")).sections[
        "telemetry"].retries is None
    for taken in ("devices", "plant", "duration_s"):   # the module's own, the scenario's
        with pytest.raises(ValueError, match=f"section '{taken}' is already taken"):
            config_module.register_section(taken, _Telemetry)
    assert config_module.flag_name("duration_s") == "--duration"
    assert config_module.flag_name("plant.initial.x") == "--set plant.initial.x"
