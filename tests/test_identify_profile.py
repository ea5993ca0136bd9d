"""Emulator profiles in a config, checked without I/O: the profile's values are laid under the
keys the config gives (which win), from ``devices.NAME.emulator.profile`` (relative to the
config's folder) or the ``emu://`` URL's ``profile=``; ``hil check --resolved`` says where each
came from; a profile for another device model, or with keys the emulator lacks, is one
sentence and exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from drivers.profile import FORMAT
from hil.cli import main
from hil.config.loader import load_config

pytestmark = [pytest.mark.unit, pytest.mark.timeout(60)]

SERVO_PROFILE = {"format": FORMAT, "model": "sm150", "kind": "servo",
                 "emulator": {"slew_rate_rad_s": 2.8, "dead_time_s": 0.015,
                              "deadband_counts": 8}}


def _write(path: Path, data: object) -> Path:
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def _servo_config(tmp_path: Path, emulator: dict[str, object], url: str = "emu://sm150"
                  ) -> Path:
    sub = tmp_path / "configs"
    sub.mkdir(exist_ok=True)
    _write(sub / "servo.yaml", SERVO_PROFILE)
    return _write(sub / "bench.yaml", {"devices": {"rudder": {"url": url,
                                                              "emulator": emulator}}})


def test_a_profile_sets_the_emulator_keys_the_config_does_not_give(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    config_file = _servo_config(tmp_path, {"profile": "servo.yaml", "deadband_counts": 3})
    monkeypatch.chdir(tmp_path)   # the profile is found from the config's folder, not here
    emulator = load_config(config_file).devices["rudder"].emulator
    assert emulator.slew_rate_rad_s == 2.8 and emulator.dead_time_s == 0.015
    assert emulator.deadband_counts == 3                      # the config's own wins
    assert emulator.acceleration_rad_s2 == 60.0               # neither: the default


def test_the_url_names_a_profile_too(tmp_path: Path) -> None:
    profile = _write(tmp_path / "p.yaml", SERVO_PROFILE)
    config_file = _write(tmp_path / "b.yaml", {"devices": {"rudder": {
        "url": f"emu://sm150?profile={profile}"}}})
    assert load_config(config_file).devices["rudder"].emulator.dead_time_s == 0.015


def test_check_resolved_says_where_each_value_came_from(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config_file = _servo_config(tmp_path, {"profile": "servo.yaml", "deadband_counts": 3})
    assert main(["check", str(config_file), "--resolved",
                 "--set", "devices.rudder.emulator.dead_time_s=0.01"]) == 0
    out = capsys.readouterr().out
    provenance = [line for line in out.splitlines() if line.startswith("# devices.rudder")]
    assert provenance == [
        f"# devices.rudder.emulator: slew_rate_rad_s from profile "
        f"{tmp_path / 'configs' / 'servo.yaml'}; dead_time_s, deadband_counts from the config; "
        "the others are defaults"]
    resolved = yaml.safe_load(out)["devices"]["rudder"]["emulator"]
    assert resolved["dead_time_s"] == 0.01 and resolved["slew_rate_rad_s"] == 2.8


@pytest.mark.parametrize(("profile", "words"), [
    ({**SERVO_PROFILE, "model": "v90", "kind": "drive"},
     ("'devices.rudder.emulator.profile' must be a profile for this device's model sm150",
      "identified on a v90")),
    ({**SERVO_PROFILE, "emulator": {"ramp_up_s": 2.0}}, ("it has no ramp_up_s",)),
    ({"model": "sm150"}, ("of format hil-profile/1",)),
])
def test_a_profile_that_does_not_fit_the_device_is_one_sentence(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], profile: dict[str, object],
        words: tuple[str, ...]) -> None:
    config_file = _servo_config(tmp_path, {"profile": "bad.yaml"})
    _write(config_file.parent / "bad.yaml", profile)
    assert main(["check", str(config_file)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(config_file) in err
    for word in words:
        assert word in err, err
