"""``hil export RUN_DIR --tdms`` and ``--mcap`` (issue 21, item 5): each file read back with its
own format's reader (npTDMS, mcap) equals ``ticks.parquet``, channel by channel and tick by tick,
with the units; for a simulation run, a bench run (the real bench layout of shipped configs)
and a bench run from before the actuators were named; bad input is one sentence and exit 2."""

from __future__ import annotations

import json
import math
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from nptdms import TdmsFile
from packaging.requirements import Requirement

from hil.bench.layout import row_layout
from hil.cli import main
from hil.config.loader import load_config, to_yaml
from hil.data import export_formats
from hil.data.bench_figures import LEGACY_COLUMNS
from hil.data.parquet_ticks import ParquetTickWriter, column_meanings, read_parquet_ticks
from hil.tick import Layout

pytestmark = pytest.mark.transport

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "bench_configs" / "sil_paper.yaml"
TUNNEL = ROOT / "bench_configs" / "v90_sm150_tunnel.yaml"
TICKS = 300


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 1 s simulation of the paper's scenario (1000 ticks), through ``hil run``."""
    out = tmp_path_factory.mktemp("sim") / "run"
    assert main(["run", str(PAPER), "--out", str(out), "--duration", "1", "--no-figures"]) == 0
    return out


def write_bench_table(run_dir: Path, layout: Layout, config_yaml: str,
                      rename: dict[str, str] | None = None) -> dict[str, np.ndarray]:
    """A bench run's ``ticks.parquet`` with ``layout``'s columns and units (``rename``: the
    names it had then), ticks at 100 Hz with one missed cycle, random values, the devices'
    latencies NaN on some ticks; returns the columns as written."""
    run_dir.mkdir(parents=True)
    rng = np.random.default_rng(21)
    tick = np.arange(TICKS, dtype=float)
    tick[150:] += 1.0                        # a missed cycle: t is not uniform
    columns = {name: rng.normal(0.0, 10.0 ** rng.integers(-3, 4), TICKS)
               for name in layout.names}
    columns["tick"], columns["t"] = np.arange(TICKS, dtype=float), tick / 100.0
    for name in columns:
        if name.endswith("_latency_us"):
            columns[name][rng.random(TICKS) < 0.2] = np.nan
    rename = rename or {}
    names = [rename.get(n, n) for n in layout.names]
    units = {rename.get(n, n): u for n, u in layout.units.items()}
    writer = ParquetTickWriter(run_dir / "ticks.parquet", names, units, config_yaml)
    for row in np.column_stack([columns[n] for n in layout.names]):
        writer.write(row.tolist())
    writer.close("completed")
    (run_dir / "config.yaml").write_text(config_yaml)
    (run_dir / "metrics.json").write_text(json.dumps(
        {"controller": "proposed", "status": "completed", "ticks": TICKS, "mse_p": 0.25,
         "mse_window_s": [0.0, 3.0], "overruns": None}))
    return {rename.get(n, n): v for n, v in columns.items()}


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bench run directory of the tunnel-thruster set (propeller, rudder, bow: its real
    layout, ``hil.bench.layout.row_layout``) whose rudder is driven by a device of another
    name (``servo``), as a config may declare it."""
    data = yaml.safe_load(TUNNEL.read_text())
    data["devices"]["servo"] = data["devices"].pop("rudder")
    data["actuators"][1]["device"] = "servo"
    path = tmp_path_factory.mktemp("cfg") / "tunnel_servo.yaml"
    path.write_text(yaml.safe_dump(data))
    config = load_config(path)
    out = tmp_path_factory.mktemp("bench") / "run"
    write_bench_table(out, row_layout(config), to_yaml(config))
    return out


def export(run_dir: Path, *flags: str) -> None:
    assert main(["export", str(run_dir), *flags]) == 0


def read_tdms(run_dir: Path) -> TdmsFile:
    return TdmsFile.read(run_dir / "ticks.tdms")


def read_mcap(run_dir: Path) -> tuple[dict[str, list[Any]], dict[str, Any], dict[str, Any]]:
    """The messages of each topic (log time, publish time, sequence, decoded JSON), each
    topic's (schema, channel), and the metadata records by name."""
    messages: dict[str, list[Any]] = {}
    channels: dict[str, Any] = {}
    with open(run_dir / "ticks.mcap", "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            channels[channel.topic] = (schema, channel)
            messages.setdefault(channel.topic, []).append(
                (message.log_time, message.publish_time, message.sequence,
                 json.loads(message.data)))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return messages, channels, metadata


def as_float(value: float | None) -> float:
    return math.nan if value is None else float(value)


def check_tdms_equals_parquet(run_dir: Path, expected_groups: dict[str, list[str]]) -> None:
    """Every column of ticks.parquet in its group, equal, with its unit and meaning."""
    columns, units, meta = read_parquet_ticks(run_dir / "ticks.parquet")
    docs = column_meanings(run_dir / "ticks.parquet")[1]
    tdms = read_tdms(run_dir)
    assert {g.name: [c.name for c in g.channels()] for g in tdms.groups()} == expected_groups
    for group in tdms.groups():
        for channel in group.channels():
            name = channel.name
            assert np.array_equal(channel[:], columns[name], equal_nan=True), name
            assert channel.properties["unit_string"] == units[name], name
            assert channel.properties["description"] == docs[name], name
    seen = {c.name for g in tdms.groups() for c in g.channels()}
    assert seen == set(columns)
    assert tdms.properties["hil.status"] == meta["hil.status"]
    assert tdms.properties["hil.config"] == meta["hil.config"]
    assert tdms.properties["ticks"] == len(columns["t"])


def check_mcap_equals_parquet(run_dir: Path, expected_topics: dict[str, list[str]]) -> None:
    """Every tick on every channel, at its time, with the values of ticks.parquet; the units
    in each channel's JSON schema."""
    columns, units, meta = read_parquet_ticks(run_dir / "ticks.parquet")
    messages, channels, metadata = read_mcap(run_dir)
    assert {topic: list(json.loads(schema.data)["properties"])
            for topic, (schema, _) in channels.items()} == expected_topics
    want_ns = [round(t * 1e9) for t in columns["t"].tolist()]
    for topic, received in messages.items():
        schema, channel = channels[topic]
        assert (schema.encoding, channel.message_encoding) == ("jsonschema", "json")
        fields = json.loads(schema.data)["properties"]
        assert {name: f["unit"] for name, f in fields.items()} == {
            name: units[name] for name in fields}
        assert [m[0] for m in received] == want_ns and [m[1] for m in received] == want_ns
        assert [m[2] for m in received] == list(range(len(want_ns)))
        for name in fields:
            got = np.array([as_float(m[3][name]) for m in received])
            assert np.array_equal(got, columns[name], equal_nan=True), (topic, name)
    assert metadata["hil"]["hil.status"] == meta["hil.status"]
    assert metadata["hil"]["hil.config"] == meta["hil.config"]


def test_a_simulation_exports_to_tdms_and_mcap_equal_to_its_parquet(
        sim_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    export(sim_run, "--tdms", "--mcap")
    assert capsys.readouterr().out.splitlines() == [
        f"wrote {sim_run / 'ticks.tdms'}", f"wrote {sim_run / 'ticks.mcap'}"]
    assert not (sim_run / "ticks.csv").exists()   # CSV only when asked, or when nothing is
    names = list(read_parquet_ticks(sim_run / "ticks.parquet")[0])
    assert len(names) > 30 and "chi_r" in names   # the proposed law's diagnostics too
    check_tdms_equals_parquet(sim_run, {"vehicle": names})
    check_mcap_equals_parquet(sim_run, {"/vehicle": names})
    metrics = json.loads((sim_run / "metrics.json").read_text())
    tdms = read_tdms(sim_run)
    assert tdms.properties["metrics.mse_p"] == metrics["mse_p"]
    assert tdms.properties["metrics.status"] == metrics["status"] == "completed"
    assert json.loads(tdms.properties["metrics.mse_window_s"]) == metrics["mse_window_s"]
    assert read_tdms(sim_run)["vehicle"]["psi"].properties["unit_string"] == "rad"


BENCH_GROUPS = {
    "propeller": ["t", "propeller_speed_sp_rad_s", "propeller_speed_rad_s",
                  "propeller_latency_us"],
    "rudder": ["t", "rudder_angle_sp_rad", "rudder_angle_rad", "servo_latency_us"],
    "bow": ["t", "bow_speed_sp_rad_s", "bow_speed_rad_s", "bow_latency_us"]}


def test_a_bench_run_has_a_group_and_a_channel_per_actuator(
        bench_run: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(export_formats, "MESSAGE_BLOCK", 64)   # blocks of 64, the last short
    export(bench_run, "--tdms", "--mcap", "--csv")
    names = list(read_parquet_ticks(bench_run / "ticks.parquet")[0])
    vehicle = [n for n in names if n == "t" or all(n not in g for g in BENCH_GROUPS.values())]
    assert {"tau_v", "lateness_us", "chi_r"} <= set(vehicle)
    check_tdms_equals_parquet(bench_run, {"vehicle": vehicle, **BENCH_GROUPS})
    tdms = read_tdms(bench_run)
    assert tdms["rudder"].properties["device"] == "servo"
    assert tdms["rudder"]["rudder_angle_rad"].properties["unit_string"] == "rad"
    assert tdms["bow"]["bow_speed_rad_s"].properties["unit_string"] == "rad/s"
    assert tdms["bow"]["bow_latency_us"].properties["unit_string"] == "us"
    assert np.isnan(tdms["bow"]["bow_latency_us"][:]).any()   # ticks without an exchange
    topics = {"/vehicle": vehicle, **{f"/actuators/{k}": v for k, v in BENCH_GROUPS.items()}}
    check_mcap_equals_parquet(bench_run, topics)
    messages, channels, metadata = read_mcap(bench_run)
    assert any(m[3]["servo_latency_us"] is None for m in messages["/actuators/rudder"])
    assert channels["/actuators/rudder"][1].metadata["device"] == "servo"
    assert metadata["hil"]["metrics.mse_p"] == "0.25"
    assert "metrics.overruns" not in metadata["hil"]   # null: left out
    assert (bench_run / "ticks.csv").is_file()


def test_a_bench_run_from_before_the_actuators_were_named_exports_under_todays_names(
        tmp_path: Path) -> None:
    config = load_config(ROOT / "bench_configs" / "v90_sm150.yaml")
    layout = row_layout(config)
    old = {new: old for old, new in LEGACY_COLUMNS.items()}
    written = write_bench_table(tmp_path / "run", layout, "", rename=old)
    assert "angle_rad" in read_parquet_ticks(tmp_path / "run" / "ticks.parquet")[0]
    export(tmp_path / "run", "--tdms", "--mcap")
    tdms = read_tdms(tmp_path / "run")
    rudder = tdms["rudder"]
    assert [c.name for c in rudder.channels()] == [
        "t", "rudder_angle_sp_rad", "rudder_angle_rad", "rudder_latency_us"]
    assert np.array_equal(rudder["rudder_angle_rad"][:], written["angle_rad"])
    assert rudder["rudder_angle_sp_rad"].properties["unit_string"] == "rad"
    assert tdms["propeller"]["propeller_speed_rad_s"].properties["unit_string"] == "rad/s"
    assert not any(name in LEGACY_COLUMNS for g in tdms.groups() for name in
                   (c.name for c in g.channels()))
    messages, _, _ = read_mcap(tmp_path / "run")
    got = [m[3]["propeller_speed_sp_rad_s"] for m in messages["/actuators/propeller"]]
    assert np.array_equal(got, written["speed_sp_rad_s"])


def one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


@pytest.mark.parametrize("flag", ["--tdms", "--mcap"])
def test_bad_input_is_one_sentence_and_exit_2(
        tmp_path: Path, flag: str, capsys: pytest.CaptureFixture[str],
        sim_run: Path) -> None:
    assert main(["export", str(tmp_path / "nowhere"), flag]) == 2
    assert "'RUN_DIR' must be a run directory holding ticks.parquet" in one_error_line(capsys)
    (tmp_path / "ticks.csv").write_text("tick,t\n0,0\n")
    assert main(["export", str(tmp_path), flag]) == 2
    assert "it holds only ticks.csv" in one_error_line(capsys)
    (tmp_path / "ticks.parquet").write_bytes(b"not a parquet file at all")
    assert main(["export", str(tmp_path), flag]) == 2
    assert "ticks.parquet is a readable tick table" in one_error_line(capsys)
    out = sim_run / f"ticks.{flag[2:]}"
    out.unlink(missing_ok=True)
    out.mkdir()                                    # the output cannot be written
    try:
        assert main(["export", str(sim_run), flag]) == 2
        assert "'output' must be a file hil can write" in one_error_line(capsys)
        assert sorted(p.name for p in sim_run.iterdir() if p.name.startswith(".")) == []
    finally:
        out.rmdir()


@pytest.mark.parametrize(("flag", "package"), [("--tdms", "nptdms"), ("--mcap", "mcap")])
def test_without_the_extra_the_format_names_it_and_nothing_is_written(
        sim_run: Path, flag: str, package: str, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    for name in list(sys.modules):
        if name == package or name.startswith(package + "."):
            monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, package, None)   # as if not installed
    before = sorted(p.name for p in sim_run.iterdir())
    assert main(["export", str(sim_run), "--csv", flag]) == 2
    assert one_error_line(capsys) == (
        f"hil: hil export {flag} needs the {package} package, which is not installed: "
        "pip install 'hil[export]'")
    assert sorted(p.name for p in sim_run.iterdir()) == before


def test_the_test_extra_includes_the_export_extra() -> None:
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    export_extra = {str(Requirement(r)) for r in extras["export"]}
    assert {"npTDMS", "mcap"} == {Requirement(r).name for r in extras["export"]}
    assert export_extra <= {str(Requirement(r)) for r in extras["test"]}


def test_a_run_stopped_before_its_first_tick_exports_empty_channels(tmp_path: Path) -> None:
    writer = ParquetTickWriter(tmp_path / "ticks.parquet", ["tick", "t", "x"],
                               {"tick": "1", "t": "s", "x": "m"})
    writer.close("interrupted")
    export(tmp_path, "--tdms", "--mcap")
    tdms = read_tdms(tmp_path)
    assert [(c.name, len(c[:])) for c in tdms["vehicle"].channels()] == [
        ("tick", 0), ("t", 0), ("x", 0)]
    assert tdms.properties["hil.status"] == "interrupted" and tdms.properties["ticks"] == 0
    messages, _, metadata = read_mcap(tmp_path)
    assert messages == {} and metadata["hil"]["hil.status"] == "interrupted"


def test_a_device_that_drives_no_actuator_in_the_table_has_its_own_group() -> None:
    names = ["tick", "t", "x", "rudder_angle_sp_rad", "rudder_angle_rad", "rudder_latency_us",
             "plc_latency_us", "lateness_us"]
    found = export_formats.groups(names)
    assert [(g.topic, g.columns, g.device) for g in found] == [
        ("/vehicle", ("tick", "t", "x", "lateness_us"), None),
        ("/actuators/rudder", ("t", "rudder_angle_sp_rad", "rudder_angle_rad",
                               "rudder_latency_us"), "rudder"),
        ("/devices/plc", ("t", "plc_latency_us"), "plc")]
