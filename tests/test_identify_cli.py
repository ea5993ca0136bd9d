"""``hil excite``, ``hil identify``, profiles and ``hil replay`` over the real transports (the
servo emulator on a pty, the soft-PLC on loopback, each in its own process): the "real"
devices are the project's emulators started with dynamics other than their defaults, which
the identification is not told (it reads the run's ticks only). One excitation of each device
is shared by the module's tests (about 18 s of CI in all)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from hil.cli import main

pytestmark = [pytest.mark.transport, pytest.mark.realtime, pytest.mark.timeout(180)]

COUNT = 2.0 * math.pi / 4096
SERVO = {"slew_rate_rad_s": 2.8, "acceleration_rad_s2": 42.0, "dead_time_s": 0.015,
         "deadband_counts": 8, "position_gain_1_s": 20.0}
"""The "real" servo: 30 % slower than the default (4.0 rad/s, 60 rad/s^2), a 15 ms dead time,
an 8-count dead band and a proportional position loop."""
DRIVE = {"speed_time_constant_s": 0.08, "ramp_up_s": 2.0, "ramp_down_s": 2.0,
         "dead_time_s": 0.02}
"""The "real" drive: a slower speed loop (0.05 s by default), a ramp limit of 157 rad/s^2
(314 by default) and a 20 ms dead time."""


RATE_LIMIT = 20.0
"""The rudder's setpoint rate limit [rad/s] while it is excited: above its speed, so that a step
reaches the servo as a step (at the shipped 4 rad/s it reaches it as a ramp, which blurs the
dead time into the acceleration)."""


def _config(path: Path, servo: dict[str, object] | None, drive: dict[str, object] | None
            ) -> Path:
    """A config of the rudder (``servo``: its emulator's options) and, when ``drive`` is given,
    the propeller."""
    devices: dict[str, object] = {} if drive is None else {
        "propeller": {"url": "emu://v90", "emulator": drive}}
    devices |= {"rudder": {"url": "emu://sm150", "limits": {"rate_rad_s": RATE_LIMIT},
                          "emulator": servo or {}}}
    path.write_text(yaml.safe_dump({"name": path.stem, "devices": devices}), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The real devices' config, one excitation of each, identified."""
    root = tmp_path_factory.mktemp("ident")
    real = _config(root / "real.yaml", SERVO, DRIVE)
    out = {"root": root, "real": real, "servo": root / "servo", "drive": root / "drive"}
    assert main(["excite", str(real), "--device", "rudder", "--amplitude", "0.55",
                 "--duration", "10", "--out", str(out["servo"])]) == 0
    assert main(["excite", str(real), "--device", "propeller", "--duration", "6",
                 "--rate", "250", "--out", str(out["drive"])]) == 0
    for name, device in (("servo", "rudder"), ("drive", "propeller")):
        assert main(["identify", str(out[name]), "--device", device]) == 0
    return out


def _profile(run: Path, device: str) -> dict[str, object]:
    return yaml.safe_load((run / f"profile-{device}.yaml").read_text())


def _period_s(run: Path) -> float:
    return 1.0 / json.loads((run / "metrics.json").read_text())["exchange_rate_hz"]


def test_excite_records_a_run_directory_with_units(bench: dict[str, Path]) -> None:
    run = bench["servo"]
    table = pq.read_table(run / "ticks.parquet")
    units = {f.name: f.metadata[b"unit"].decode() for f in table.schema}
    assert units["rudder_angle_sp_rad"] == "rad" and units["rudder_angle_rad"] == "rad"
    assert units["t"] == "s" and units["rudder_latency_us"] == "us"
    sp = table.column("rudder_angle_sp_rad").to_numpy()
    assert abs(sp).max() <= 0.55 + 1e-9 and table.num_rows > 1000
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["status"] == "completed"
    kinds = [json.loads(line)["kind"] for line in (run / "events.jsonl").read_text().splitlines()]
    assert "excite" in kinds and "safe_state" in kinds and kinds[-1] == "end"


def test_identify_recovers_the_slower_servo(bench: dict[str, Path]) -> None:
    profile = _profile(bench["servo"], "rudder")
    assert profile["model"] == "sm150" and profile["kind"] == "servo"
    got = profile["emulator"]
    assert isinstance(got, dict)
    assert got["dead_time_s"] == pytest.approx(SERVO["dead_time_s"], abs=_period_s(bench["servo"]))
    for key in ("slew_rate_rad_s", "acceleration_rad_s2", "position_gain_1_s"):
        assert got[key] == pytest.approx(SERVO[key], rel=0.10), key
    # the shaft's rest position is read to one count: the band is known to one count
    assert abs(got["deadband_counts"] - SERVO["deadband_counts"]) <= 1
    assert profile["fit"]["validation_percent"] >= 90.0   # type: ignore[index]
    assert (bench["servo"] / "identify-rudder.png").stat().st_size > 10_000


def test_identify_recovers_the_slower_drive(bench: dict[str, Path]) -> None:
    profile = _profile(bench["drive"], "propeller")
    assert profile["model"] == "v90"
    got = profile["emulator"]
    assert isinstance(got, dict)
    assert got["dead_time_s"] == pytest.approx(DRIVE["dead_time_s"], abs=_period_s(bench["drive"]))
    for key in ("speed_time_constant_s", "ramp_up_s"):
        assert got[key] == pytest.approx(DRIVE[key], rel=0.10), key
    assert profile["fit"]["validation_percent"] >= 90.0   # type: ignore[index]


def _replay_fit(capsys: pytest.CaptureFixture[str], run: Path, config: Path, out: Path
                ) -> float:
    capsys.readouterr()
    assert main(["replay", str(run), "--on", str(config), "--device", "rudder",
                 "--duration", "3", "--out", str(out)]) == 0
    line = capsys.readouterr().out
    return float(line.split("recorded ")[1].split(" %")[0])


def test_replay_fits_the_device_that_made_the_recording_and_the_calibrated_twin_not_the_default(
        bench: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    root = bench["root"]
    twin = _config(root / "twin.yaml", {"profile": str(bench["servo"] / "profile-rudder.yaml")},
                   None)
    default = _config(root / "default.yaml", None, None)
    same = _replay_fit(capsys, bench["servo"], bench["real"], root / "replay-same")
    calibrated = _replay_fit(capsys, bench["servo"], twin, root / "replay-twin")
    uncalibrated = _replay_fit(capsys, bench["servo"], default, root / "replay-default")
    print(f"replay fits: same device {same:.1f} %, calibrated twin {calibrated:.1f} %, "
          f"default emulator {uncalibrated:.1f} %")
    assert same >= 95.0 and calibrated >= 95.0
    assert uncalibrated < calibrated - 5.0


def _one_line_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str], *words: str) -> str:
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err, err
    return err


def test_bad_input_is_one_sentence_and_exit_2(bench: dict[str, Path],
                                              capsys: pytest.CaptureFixture[str]) -> None:
    root = bench["root"]
    no_columns = root / "no-columns"
    shutil.copytree(bench["servo"], no_columns)
    table = pq.read_table(no_columns / "ticks.parquet")
    pq.write_table(table.drop_columns(["rudder_angle_rad"]), no_columns / "ticks.parquet")
    _one_line_exit_2(capsys, ["identify", str(no_columns), "--device", "rudder"],
                     "rudder's columns", "missing rudder_angle_rad")

    short = root / "short"
    shutil.copytree(bench["servo"], short)
    pq.write_table(table.slice(0, 60), short / "ticks.parquet")
    _one_line_exit_2(capsys, ["identify", str(short), "--device", "rudder"],
                     "--device rudder", "excite it longer")

    flat = root / "flat"
    shutil.copytree(bench["servo"], flat)
    columns = {n: table.column(n) for n in table.column_names}
    columns["rudder_angle_sp_rad"] = pa.array([0.0] * table.num_rows)
    pq.write_table(pa.table(columns), flat / "ticks.parquet")
    _one_line_exit_2(capsys, ["identify", str(flat), "--device", "rudder"],
                     "changes 0 times", "larger amplitude")

    wrong = _config(root / "wrong.yaml",
                    {"profile": str(bench["drive"] / "profile-propeller.yaml")}, None)
    _one_line_exit_2(capsys, ["check", str(wrong)], "devices.rudder.emulator.profile",
                     "identified on a v90")
