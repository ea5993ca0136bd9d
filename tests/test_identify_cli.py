"""``hil excite``, ``hil identify``, profiles and ``hil replay`` over the real transports (the
servo emulator on a pty, the soft-PLC on loopback, each in its own process): the "real"
devices are the project's emulators started with dynamics other than their defaults, which
the identification is not told (it reads the run's ticks only). One excitation of each device
is shared by the module's tests (about 18 s of CI in all), and the profiles identified from it
are checked in the closed loop: five quiet 4 s runs of the paper's bench (about 45 s more)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from hil.cli import main

SHIPPED = Path(__file__).resolve().parents[1] / "bench_configs" / "v90_sm150.yaml"

pytestmark = [pytest.mark.bench, pytest.mark.realtime, pytest.mark.timeout(180)]

COUNT = 2.0 * math.pi / 4096
SERVO: dict[str, object] = {"slew_rate_rad_s": 2.8, "acceleration_rad_s2": 42.0,
                            "dead_time_s": 0.015, "deadband_counts": 8, "position_gain_1_s": 20.0}
"""The "real" servo: 30 % slower than the default (4.0 rad/s, 60 rad/s^2), a 15 ms dead time,
an 8-count dead band and a proportional position loop."""
DRIVE: dict[str, object] = {"speed_time_constant_s": 0.08, "ramp_up_s": 2.0, "ramp_down_s": 2.0,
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


TABLE_1 = ("mse_p", "mse_a", "mse_u", "mse_r")
"""The paper's Table 1: the mean squared errors of position [m^2], attitude [rad^2], surge
[m^2/s^2] and yaw rate [rad^2/s^2] that ``hil run`` writes into metrics.json."""
CLOSED_LOOP_S = 4.0
"""Each closed-loop run and its MSE window, [0, 4] s: the shipped scenario's start, the
vehicle 11 m off the path, heading across it at 0.1 m/s, turning onto the LOS heading with the
rudder at its stops and the propeller ramping up to 1 m/s. Both devices' dynamics shape it.
After it (about 4 s) the "real" servo's 15 ms dead time and 50 ms position loop make the
shipped yaw gains limit-cycle (the rudder from stop to stop, r ~1 rad/s), which the default
emulator never does; the limit cycle's MSEs differ up to 3x from run to run on the same
device, so no window after 4 s can compare two devices within 10 %."""
TWIN_WITHIN = 0.10
"""How far the calibrated twin's Table 1 metrics may be from the real devices' [fraction]: the
issue's 10 %. On a quiet host one run's metrics differ from the next on the same devices by
under 2 % (mse_r 0.1045-0.1059 rad^2/s^2 over six runs, load 0.2-0.6); the twin's means were
0.4 % from the real devices'. A disturbed run moves mse_r by up to 60 % (see QUIET)."""
DEFAULT_FURTHER = 0.05
"""How much further off the uncalibrated emulator must be than the twin, per metric
[fraction of the real device's value]."""


def _bench_config(path: Path, emulators: dict[str, dict[str, object]]) -> Path:
    """The paper's bench (bench_configs/v90_sm150.yaml) with each named device's emulator
    options set over the shipped ones; with a ``profile``, the shipped keys the profile sets
    are dropped first (a config's own keys win over its profile's)."""
    data = yaml.safe_load(SHIPPED.read_text(encoding="utf-8"))
    for device, options in emulators.items():
        section = data["devices"][device]["emulator"]
        if "profile" in options:
            profile = yaml.safe_load(Path(str(options["profile"])).read_text(encoding="utf-8"))
            for key in profile["emulator"]:
                section.pop(key, None)
        section |= options
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


QUIET = {"overruns": 0, "device_errors": 0, "host_pause_total_s": 0.040}
"""The most a closed-loop run may see of the host and still measure the devices' models: ticks
overrun, missed exchanges, and witnessed pauses of the whole host in all [s]. This 2-core VM is
shared: a rudder reply lost to a pause, or a pause between a command and the emulated servo's
wall-clock dead time, changes the turn (runs with 1-30 overruns and device errors gave mse_r
0.113-0.217 rad^2/s^2 against 0.105 on a quiet host; two overruns and 49 ms of pauses, -7 %);
five pauses of 16 ms in all moved it 1 %.
tests/test_bench_run.py holds the bench's own overrun claim."""
ATTEMPTS = 6
"""Runs of one device set tried until one is quiet (:data:`QUIET`): a clean-clone CI run here
saw four in a row that the host had paused for 0.2-3.4 s each."""
REPEATS = 2
"""Quiet runs of the real devices and of the twins, their metrics averaged: what timing
differences remain below :data:`QUIET` halve their variance."""


def _mean_table_1(root: Path, name: str, emulators: dict[str, dict[str, object]],
                  runs: int) -> dict[str, float]:
    """Table 1's metrics averaged over ``runs`` closed-loop runs (:func:`_table_1`), each
    printed."""
    each = [_table_1(root, f"{name}-{k}", emulators) for k in range(runs)]
    for k, metrics in enumerate(each):
        print(f"  {name} run {k}: " + ", ".join(f"{key} {metrics[key]:.4g}" for key in TABLE_1))
    return {key: sum(m[key] for m in each) / runs for key in TABLE_1}


def _disturbance(metrics: dict[str, Any]) -> str | None:
    """What of the host a run's metrics.json shows beyond :data:`QUIET`, or None."""
    seen = {"overruns": metrics["overruns"],
            "device_errors": sum(device["errors"] for device in metrics["devices"].values()),
            "host_pause_total_s": metrics["host_pauses"]["total_s"]}
    beyond = [f"{key} {value}" for key, value in seen.items() if float(value) > QUIET[key]]
    return ", ".join(beyond) or None


def _table_1(root: Path, name: str, emulators: dict[str, dict[str, object]]
             ) -> dict[str, float]:
    """Table 1's metrics of one quiet closed-loop run (:data:`QUIET`) on ``emulators`` (see
    :func:`_bench_config`), of at most :data:`ATTEMPTS`; fails naming the host's disturbances
    when none was quiet."""
    config = _bench_config(root / f"bench-{name}.yaml", emulators)
    seen = []
    for attempt in range(ATTEMPTS):
        out = root / f"closed-loop-{name}-{attempt}"
        assert main(["run", str(config), "--duration", str(CLOSED_LOOP_S), "--no-live",
                     "--no-figures", "--out", str(out), "--set", "metrics.window_start_s=0",
                     "--set", f"metrics.window_end_s={CLOSED_LOOP_S}"]) == 0
        metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
        assert metrics["status"] == "completed"
        assert metrics["mse_window_reason"] == "the configured window", metrics
        assert all(metrics[key] is not None for key in TABLE_1), metrics
        disturbance = _disturbance(metrics)
        if disturbance is None:
            return {key: float(metrics[key]) for key in TABLE_1}
        print(f"{name}: the host disturbed run {attempt} ({disturbance})")
        seen.append(disturbance)
    pytest.fail(f"{name}: no quiet run in {ATTEMPTS}: the host disturbed each ({'; '.join(seen)})")


@pytest.mark.timeout(360)   # five quiet runs of at most ATTEMPTS each (~7 s a run), the fixture
def test_the_calibrated_twin_gives_the_real_devices_table_1_metrics_and_the_default_does_not(
        bench: dict[str, Path]) -> None:
    """Closed-loop runs of the paper's bench on the "real" devices and on the twins their
    identified profiles make (REPEATS quiet runs each, averaged), one on the shipped emulators
    (60-85 % off: one run tells); margins: TWIN_WITHIN and DEFAULT_FURTHER."""
    root = bench["root"]
    real = _mean_table_1(root, "real", {"rudder": SERVO, "propeller": DRIVE}, REPEATS)
    twin = _mean_table_1(root, "calibrated", {
        "rudder": {"profile": str(bench["servo"] / "profile-rudder.yaml")},
        "propeller": {"profile": str(bench["drive"] / "profile-propeller.yaml")}}, REPEATS)
    default = _mean_table_1(root, "uncalibrated", {}, 1)
    print(f"Table 1 over [0, {CLOSED_LOOP_S:g}] s: real, calibrated twin (off by), "
          f"uncalibrated emulator (off by); the first two the means of {REPEATS} runs")
    for key in TABLE_1:
        print(f"  {key}: {real[key]:.4g}, {twin[key]:.4g} ({twin[key] / real[key] - 1:+.1%}), "
              f"{default[key]:.4g} ({default[key] / real[key] - 1:+.1%})")
    for key in TABLE_1:
        twin_off = abs(twin[key] / real[key] - 1)
        default_off = abs(default[key] / real[key] - 1)
        assert twin_off <= TWIN_WITHIN, (key, real[key], twin[key])
        assert default_off >= twin_off + DEFAULT_FURTHER, (key, real[key], twin[key],
                                                           default[key])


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
