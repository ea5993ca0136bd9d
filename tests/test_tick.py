"""The tick as named data: each record's fields land at their names' places, whoever writes
them, and the tick's modules hold no literal place of a field."""

from __future__ import annotations

import ast
import math
from array import array
from pathlib import Path

import numpy as np
import pytest

from controller.base import OUTPUT_FIELDS, ControlOutput
from controller.contract import Diagnostic
from hil import tick
from hil.data.parquet_ticks import ParquetTickWriter, read_parquet_ticks
from hil.realtime.shm import RowRing
from hil.tick import (
    APPLIED,
    CLOCK,
    DEMANDED,
    DISTURBANCE,
    GUIDANCE,
    MEASURED,
    SIM_ROW,
    STATE,
    UNITS,
    VEHICLE,
    VEHICLE_STATE,
    ActuatorColumns,
    BenchRow,
    Field,
    Layout,
    SimRow,
    actuators_in,
    bench_fields,
    bench_row,
    device_latency_column,
    feedback_layout,
    pack_state,
    reserved_columns,
    sim_layout,
)

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]

PAPER = (ActuatorColumns("propeller_speed_sp_rad_s", "propeller_speed_rad_s", "rad/s"),
         ActuatorColumns("rudder_angle_sp_rad", "rudder_angle_rad", "rad"))
"""The paper's propeller and rudder as a bench's rows name them."""
BENCH = bench_fields(PAPER)
BENCH_FIELDS = ("propeller_speed_sp_rad_s", "propeller_speed_rad_s", "rudder_angle_sp_rad",
                "rudder_angle_rad", "lateness_us")
"""The bench's fields of the paper's set, in row order: each actuator's setpoint and
feedback, then the lateness."""


def _value(name: str) -> float:
    """A distinct float per field name, so a value in the wrong place is caught."""
    return float(sum((i + 1) * ord(c) for i, c in enumerate(name))) + 0.25


class _Diagnosed(ControlOutput):
    __slots__ = ("d_u_hat", "chi_r")


DIAGNOSTICS = (Diagnostic("d_u_hat", "m/s^2", "an estimate"),
               Diagnostic("chi_r", "rad/s", "a state"))
"""A controller's declared diagnostics, recorded after the standard fields."""


def _output() -> _Diagnosed:
    out = _Diagnosed()
    for name in out.fields:
        setattr(out, name, _value(name))
    return out


def test_a_layout_has_unique_named_fields_with_units_and_an_index_map() -> None:
    layout = Layout(["a", "b", "c"], {"a": "m", "b": "s", "c": "1"})
    assert layout.index == {"a": 0, "b": 1, "c": 2} and layout.indices(["c", "a"]) == (2, 0)
    assert layout.units == {"a": "m", "b": "s", "c": "1"} and list(layout) == ["a", "b", "c"]
    assert layout.getter(["c", "a"])([10.0, 11.0, 12.0]) == (12.0, 10.0)
    both = layout + Layout(["d"], {"d": "N"})
    assert both.names == ("a", "b", "c", "d") and both.units["d"] == "N"
    assert Layout(["a", "b", "c"]) == layout and hash(Layout(["a", "b", "c"])) == hash(layout)
    with pytest.raises(ValueError, match="duplicate"):
        Layout(["a", "a"])
    with pytest.raises(ValueError, match="at least one"):
        Layout([])
    with pytest.raises(ValueError, match=r"no unit for the fields \['b'\]"):
        Layout(["a", "b"], {"a": "m"})
    with pytest.raises(KeyError):
        layout.indices(["z"])


def test_the_simulation_row_records_every_output_with_its_unit_in_the_documented_order() -> None:
    assert SIM_ROW.names[:len(CLOCK) + len(VEHICLE)] == CLOCK + VEHICLE
    assert set(OUTPUT_FIELDS) | set(DISTURBANCE) | set(CLOCK) | set(VEHICLE) == set(SIM_ROW)
    assert len(SIM_ROW) == len(CLOCK) + len(VEHICLE) + len(OUTPUT_FIELDS) + len(DISTURBANCE)
    assert set(SIM_ROW.units) == set(SIM_ROW.names) and set(UNITS) >= set(SIM_ROW.names)
    assert VEHICLE_STATE.names == VEHICLE == ("x", "y", "psi", "u", "v", "r")
    assert STATE.names == ("t", *VEHICLE, *DISTURBANCE, *APPLIED, "tau_v", *MEASURED)
    assert MEASURED == ("x_meas", "y_meas", "psi_meas", "u_meas", "v_meas", "r_meas")
    assert all(STATE.units[f"{n}_meas"] == UNITS[n] for n in VEHICLE)


def test_each_value_of_a_simulation_row_is_at_its_names_place() -> None:
    out = _output()
    state = tuple(_value(n) for n in VEHICLE)
    d = tuple(_value(n) for n in DISTURBANCE)
    for rows, names in ((SimRow(), SIM_ROW.names), (SimRow(DIAGNOSTICS), SIM_ROW.names + (
            "d_u_hat", "chi_r"))):
        layout = rows.layout
        assert layout.names == names and layout == sim_layout(
            DIAGNOSTICS if len(names) > len(SIM_ROW) else ())
        row = rows.row(7, 0.5, state, out, d)
        assert all(type(value) is float for value in row)  # the tick too, as a float64 is
        packed = np.zeros(2 * len(layout))
        rows.pack(packed.data.cast("B"), 8 * len(layout), 7, 0.5, state, out, d)
        assert tuple(packed[len(layout):]) == row and not packed[:len(layout)].any()
        expected = {"tick": 7.0, "t": 0.5} | {n: _value(n) for n in layout.names[2:]}
        assert {name: row[i] for name, i in layout.index.items()} == expected
    assert SimRow(DIAGNOSTICS).layout.units["chi_r"] == "rad/s"  # the unit it declares


def test_each_value_of_a_state_record_is_at_its_names_place() -> None:
    record = array("d", bytes(8 * len(STATE)))
    pack_state(record, 1.5, tuple(_value(n) for n in VEHICLE),
               tuple(_value(n) for n in DISTURBANCE), _value("tau_u"), _value("tau_r"),
               _value("tau_v"), tuple(_value(n) for n in MEASURED))
    assert {name: record[i] for name, i in STATE.index.items()} == (
        {"t": 1.5} | {n: _value(n) for n in STATE.names[1:]})


def test_the_bench_row_takes_the_applied_forces_from_the_plant_and_its_own_fields() -> None:
    devices = ["propeller", "rudder"]
    row = BenchRow(devices, PAPER, DIAGNOSTICS)
    assert tuple(f.name for f in BENCH) == BENCH_FIELDS
    assert row.layout == bench_row(devices, BENCH, DIAGNOSTICS)
    assert row.layout.names == SIM_ROW.names + ("d_u_hat", "chi_r") + BENCH_FIELDS + tuple(
        device_latency_column(n) for n in devices) + ("exchange_us",)
    assert BenchRow(devices, PAPER).layout.names == SIM_ROW.names + BENCH_FIELDS + tuple(
        device_latency_column(n) for n in devices) + ("exchange_us",)
    record = array("d", [100.0 + i for i in range(len(STATE))])
    out = _output()
    row.values[row.latency["propeller"]] = math.nan  # what the exchange steps write
    row.values[row.latency["rudder"]] = 812.0
    row.values[row.exchange] = 640.0
    bench = dict(zip(BENCH_FIELDS, (11.0, 12.0, 13.0, 14.0, 15.0), strict=True))
    values = row.write(3, 0.03, record, out, (11.0, 13.0), array("d", (12.0, 14.0)), 15.0)
    got = {name: values[i] for name, i in row.layout.index.items()}
    state = {name: record[i] for name, i in STATE.index.items()}
    assert {n: got[n] for n in VEHICLE + DISTURBANCE + APPLIED} == {
        n: state[n] for n in VEHICLE + DISTURBANCE + APPLIED}  # tau_* as the plant applied
    assert got["tau_u"] != out.tau_u and got["tau_u_cmd"] == out.tau_u_cmd
    assert (got["d_u_hat"], got["chi_r"]) == (out.d_u_hat, out.chi_r)  # the diagnostics
    assert (got["tick"], got["t"]) == (3.0, 0.03)
    assert {n: got[n] for n in BENCH_FIELDS} == bench
    assert math.isnan(got["propeller_latency_us"]) and got["rudder_latency_us"] == 812.0
    assert got["exchange_us"] == 640.0   # the exchange step's, left as it wrote it
    assert row.vehicle(record) == tuple(state[n] for n in VEHICLE)
    assert row.sensed(record) == tuple(state[n] for n in MEASURED)
    assert not set(MEASURED) & set(row.layout.names)  # exact sensors: no measured columns
    assert feedback_layout(PAPER).names == ("propeller_speed_rad_s", "rudder_angle_rad")
    assert "tau_v" not in row.layout.names  # the paper's set gives no sway force
    # a set with a sway force records the one the plant applied, from its record
    sway = BenchRow(["bow"], PAPER[:1], sway=True)
    got = dict(zip(sway.layout.names, sway.write(3, 0.03, record, out, (1.0,), (2.0,), 3.0),
                   strict=True))
    assert got["tau_v"] == state["tau_v"] and got["propeller_speed_sp_rad_s"] == 1.0
    assert actuators_in(row.layout.names) == list(PAPER)  # the readers find the pairs again


def test_with_sensors_modelled_the_bench_row_records_the_measured_state_beside_the_true() -> None:
    devices = ["propeller", "rudder"]
    row = BenchRow(devices, PAPER, DIAGNOSTICS, measured=True)
    assert row.layout == bench_row(devices, BENCH, DIAGNOSTICS, measured=True)
    assert row.layout.names == SIM_ROW.names + MEASURED + ("d_u_hat", "chi_r") + (
        BENCH_FIELDS + tuple(device_latency_column(n) for n in devices) + ("exchange_us",))
    assert row.layout.units["psi_meas"] == "rad" and row.layout.units["u_meas"] == "m/s"
    record = array("d", [100.0 + i for i in range(len(STATE))])
    out = _output()
    values = row.write(3, 0.03, record, out, (11.0, 13.0), (12.0, 14.0), 15.0)
    got = {name: values[i] for name, i in row.layout.index.items()}
    state = {name: record[i] for name, i in STATE.index.items()}
    assert {n: got[n] for n in VEHICLE + DISTURBANCE + APPLIED + MEASURED} == {
        n: state[n] for n in VEHICLE + DISTURBANCE + APPLIED + MEASURED}
    assert (got["d_u_hat"], got["chi_r"]) == (out.d_u_hat, out.chi_r)
    assert {n: got[n] for n in BENCH_FIELDS} == dict(zip(
        BENCH_FIELDS, (11.0, 12.0, 13.0, 14.0, 15.0), strict=True))


def test_a_generated_packer_reads_each_field_from_the_first_source_that_has_it() -> None:
    # one field of a record, a record read whole, fields out of their record's order, one
    # attribute, several attributes, a field's own value; "a" from the first record that has it
    src = Layout(["a", "b", "c", "d"], dict.fromkeys("abcd", "1"))
    whole = Layout(["e", "f"], dict.fromkeys("ef", "1"))
    target = Layout(["c", "e", "f", "d", "a", "g", "h", "i", "j"])

    class Obj:
        g, h, i, a = 7.0, 8.0, 9.0, -1.0

    sources = (tick.RecordArg("rec", src), tick.RecordArg("two", whole),
               tick.AttrsArg("obj", frozenset("ghia")), tick.ValueArg("j"))
    as_tuple = tick.generate_packer("row", target, ("rec", "two", "obj", "j"), sources)
    assert as_tuple([1.0, 2.0, 3.0, 4.0], (5.0, 6.0), Obj(), 10) == (
        3.0, 5.0, 6.0, 4.0, 1.0, 7.0, 8.0, 9.0, 10.0)
    buffer = array("d", bytes(8 * (len(target) + 1)))
    pack = tick.generate_packer("pack", target, ("buffer", "rec", "two", "obj", "j"), sources,
                          into="buffer, 8", returns="buffer")
    assert pack(buffer, [1.0, 2.0, 3.0, 4.0], (5.0, 6.0), Obj(), 10.0) is buffer
    assert list(buffer) == [0.0, 3.0, 5.0, 6.0, 4.0, 1.0, 7.0, 8.0, 9.0, 10.0]
    single = tick.generate_packer("one", Layout(["b", "h"]), ("rec", "obj"), sources[::2])
    assert single([1.0, 2.0, 3.0, 4.0], Obj()) == (2.0, 8.0)
    with pytest.raises(ValueError, match="no argument of the packer gives the field 'z'"):
        tick.generate_packer("row", Layout(["a", "z"]), ("rec",), sources[:1])
    with pytest.raises(ValueError, match="has no parameter"):
        tick.generate_packer("row", src, ("other",), sources[:1])
    with pytest.raises(ValueError, match="distinct plain names"):
        BenchRow(["propeller"], PAPER, extra=(Field("torque-nm", "N m"),))
    # a record's fields taken from an object in runs of consecutive fields, splatted whole
    runs = tick.field_runs(target, "ghiaf")
    assert runs == (("f",), ("a", "g", "h", "i"))
    obj = Obj()
    obj.f = 6.5  # type: ignore[attr-defined]
    taken = tick.runs_getter(runs)(obj)
    assert taken == ((6.5,), (-1.0, 7.0, 8.0, 9.0))
    by_runs = (tick.RunsArg("taken", runs), tick.RecordArg("rec", src), tick.ValueArg("j"),
               tick.RecordArg("two", whole))
    pack_runs = tick.generate_packer("row", target, ("rec", "taken", "two", "j"), by_runs)
    assert pack_runs([1.0, 2.0, 3.0, 4.0], taken, (5.0, 6.0), 10) == (
        3.0, 5.0, 6.5, 4.0, -1.0, 7.0, 8.0, 9.0, 10.0)
    with pytest.raises(ValueError, match="not one of taken's runs"):
        tick.generate_packer("row", Layout(["g", "h"]), ("taken",), by_runs[:1])
    with pytest.raises(AttributeError, match="'f'"):
        tick.runs_getter(runs)(Obj())


def test_a_new_bench_column_is_one_field_and_every_packer_and_reader_carries_it(
        tmp_path: Path) -> None:
    # what docs/develop.md says a new column is: one more Field in hil.tick.bench_fields
    # (here given as its extra fields) and its value passed to BenchRow.write by name
    torque = Field("torque_nm", "N m", kept=True)
    bench = bench_fields(PAPER, extra=(torque,))
    devices = ["propeller", "rudder"]
    latencies = tuple(device_latency_column(n) for n in devices)
    row = BenchRow(devices, PAPER, DIAGNOSTICS, measured=True, extra=(torque,))
    layout = row.layout
    assert layout == bench_row(devices, bench, DIAGNOSTICS, measured=True)
    assert layout.names == SIM_ROW.names + MEASURED + ("d_u_hat", "chi_r") + BENCH_FIELDS + (
        "torque_nm",) + latencies + ("exchange_us",)
    assert layout.units["torque_nm"] == "N m"
    assert layout.kept[-4:] == ("torque_nm", *latencies, "exchange_us")
    record = array("d", [100.0 + i for i in range(len(STATE))])
    out = _output()
    row.values[row.latency["rudder"]] = 812.0
    values = row.write(3, 0.03, record, out, (11.0, 13.0), (12.0, 14.0), 15.0, torque_nm=16.0)
    state = {name: record[i] for name, i in STATE.index.items()}
    expected = {"tick": 3.0, "t": 0.03} | {n: state[n] for n in VEHICLE + DISTURBANCE + APPLIED
                                           + MEASURED} | {
        n: _value(n) for n in GUIDANCE + DEMANDED + ("d_u_hat", "chi_r")} | dict(zip(
            (*BENCH_FIELDS, "torque_nm"), (11.0, 12.0, 13.0, 14.0, 15.0, 16.0), strict=True))
    got = {name: values[i] for name, i in layout.index.items()}
    assert got == expected | {"propeller_latency_us": 0.0, "rudder_latency_us": 812.0,
                              "exchange_us": 0.0}
    # the readers: the ring to the supervisor, the tick table, the names a diagnostic may take
    with RowRing.create(len(layout), 4) as ring:
        assert ring.push(values)
        (drained,) = ring.drain()
    assert dict(zip(layout.names, drained, strict=True)) == got
    writer = ParquetTickWriter(tmp_path / "ticks.parquet", layout.names, layout.units)
    writer.write(drained)
    writer.close("completed")
    columns, units, _ = read_parquet_ticks(tmp_path / "ticks.parquet")
    assert list(columns) == list(layout.names) and units == layout.units
    assert {n: float(c[0]) for n, c in columns.items()} == got
    assert "torque_nm" in reserved_columns(bench) and "torque_nm" not in reserved_columns()
    with pytest.raises(TypeError, match="torque_nm"):  # a packer that is not given it refuses
        row.write(3, 0.03, record, out, (11.0, 13.0), (12.0, 14.0), 15.0)


TICK_MODULES = ("hil/sim/loop.py", "hil/bench/plant_process.py",
                "hil/bench/controller_process.py", "hil/bench/supervisor.py",
                "hil/bench/runner.py")
RECORDS = {"st", "state", "out", "fb", "row", "values", "record", "last", "rows"}
"""Names the tick's modules give to records of hil.tick's layouts."""


def _literal_places(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if not isinstance(node, ast.Subscript):
            continue
        target = node.value
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        parts = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        literal = any(isinstance(p, ast.Constant) and isinstance(p.value, int)
                      or isinstance(p, ast.Slice) and any(
                          isinstance(b, ast.Constant) for b in (p.lower, p.upper))
                      for p in parts)
        if name in RECORDS and literal:
            found.append(f"{path.name}:{node.lineno} {ast.unparse(node)}")
    return found


def test_the_check_for_literal_places_sees_them(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text("a = st[1]\nb = self.row[0:5]\nc = rows[:, 1]\nd = st[i]\ne = msg[0]\n")
    assert [line.split(" ", 1)[1] for line in _literal_places(probe)] == [
        "st[1]", "self.row[0:5]", "rows[:, 1]"]


@pytest.mark.parametrize("module", TICK_MODULES)
def test_the_tick_modules_index_records_only_by_name(module: str) -> None:
    assert _literal_places(ROOT / module) == []
