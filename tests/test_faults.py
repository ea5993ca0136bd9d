"""Fault specs, their validation, the scheduler's due-at-tick logic and the dispatcher's routing,
without devices (milliseconds)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.base import DeviceStats
from hil.bench.fault_audit import WATCH_HORIZON_S, audit_run
from hil.bench.fault_injection import FaultDispatcher, FaultInjector, ProcessHooks
from hil.bench.fault_schedule import FaultScheduler
from hil.config.checks import validate
from hil.config.faults import (
    KILL_EMULATOR,
    FaultSpec,
    check_fault,
    device_kinds,
    device_model,
    load_faults,
    parse_fault,
    parse_fault_entry,
)
from hil.config.loader import DeviceSpec, resolve
from hil.data.record import RunRecorder
from hil.errors import ConfigError, DeviceConnectionError

pytestmark = pytest.mark.transport

DEVICES = {"rudder": {"url": "emu://sm150"}, "propeller": {"url": "emu://v90?x=1"},
           "real": {"url": "/dev/ttyUSB0?baud=115200&id=1"}}
MODELS = {"rudder": "sm150", "propeller": "v90", "real": None}


# -- grammar --------------------------------------------------------------------------------------

def test_parse_examples_of_the_grammar() -> None:
    spec = parse_fault("rudder:drop_replies@t=12:n=1")
    assert (spec.target, spec.kind, spec.t_s, spec.tick, dict(spec.params)) == (
        "rudder", "drop_replies", 12.0, None, {"n": 1})
    spec = parse_fault("propeller:link_down@tick=500:duration_s=2.5")
    assert (spec.tick, spec.t_s, dict(spec.params)) == (500, None, {"duration_s": 2.5})
    spec = parse_fault("plant:nonfinite@t=0.25:value=inf")
    assert spec.params == {"value": "inf"} and spec.t_s == 0.25


def test_spec_prints_back_in_the_grammar() -> None:
    for text in ("rudder:drop_replies@t=12:n=1", "propeller:link_down@tick=500:duration_s=2"):
        assert str(parse_fault(text)) == text
        assert parse_fault(str(parse_fault(text))) == parse_fault(text)


@pytest.mark.parametrize("text, key", [
    ("rudder", "--fault"),                         # no kind, no time
    ("rudder:drop_replies", "--fault"),            # no time
    ("rudder:drop_replies@12", "--fault"),         # time without t=/tick=
    ("rudder:drop_replies@when=12", "--fault"),    # unknown time word
    ("rudder:drop_replies@t=", "--fault"),         # empty time
    ("rudder:drop_replies@t=1:n", "--fault"),      # parameter without value
    ("rudder:drop_replies@t=1:n=1:n=2", "--fault"),  # repeated parameter
    ("rudder:drop_replies@t=1:t=2", "--fault"),    # two times
    ("rudder:drop_replies@tick=1.5", "--fault.tick"),  # fractional tick
    ("rudder:drop_replies@tick=-1", "--fault.tick"),
    ("rudder:drop_replies@t=-1", "--fault.t"),
    ("rudder:drop_replies@t=nan", "--fault.t"),
    ("rudder:drop_replies@t=inf", "--fault.t"),
])
def test_malformed_specs_name_the_key(text: str, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_fault(text)
    assert err.value.key == key
    assert "\n" not in str(err.value) and err.value.got is not None


def test_mapping_entry_equals_string_entry() -> None:
    as_map = parse_fault_entry({"target": "propeller", "kind": "link_down", "tick": 500,
                                "duration_s": 2}, "faults[1]")
    as_text = parse_fault_entry("propeller:link_down@tick=500:duration_s=2", "faults[1]")
    assert as_map == as_text and as_map.key == "faults[1]"


@pytest.mark.parametrize("entry, key", [
    (12, "faults[3]"),
    ({"kind": "silent", "t": 1}, "faults[3].target"),
    ({"target": "rudder", "t": 1}, "faults[3].kind"),
    ({"target": "rudder", "kind": "silent"}, "faults[3]"),
    ({"target": "rudder", "kind": "silent", "t": 1, "tick": 2}, "faults[3]"),
    ({"target": "rudder", "kind": "silent", "t": "soon"}, "faults[3].t"),
    ({"target": "rudder", "kind": "silent", "tick": True}, "faults[3].tick"),
])
def test_bad_mapping_entries(entry: object, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_fault_entry(entry, "faults[3]")
    assert err.value.key == key


# -- validation -----------------------------------------------------------------------------------

def test_check_fills_defaults_and_converts() -> None:
    spec = check_fault(parse_fault("rudder:drop_replies@t=1"), MODELS)
    assert spec.params == {"n": 1}
    spec = check_fault(parse_fault("controller:stall@tick=3"), MODELS)
    assert spec.params == {"factor": 5.0}
    spec = check_fault(parse_fault("propeller:reply_latency@t=1:latency_s=1"), MODELS)
    assert spec.params["latency_s"] == 1.0 and isinstance(spec.params["latency_s"], float)


def test_unknown_kind_lists_the_accepted_kinds_of_that_model() -> None:
    with pytest.raises(ConfigError) as err:
        check_fault(parse_fault("rudder:cpu_stop@t=1", key="faults[0]"), MODELS)
    assert err.value.key == "faults[0].kind"
    for kind in [*device_kinds("sm150"), KILL_EMULATOR]:
        assert kind in err.value.expected
    assert "cpu_stop" not in err.value.expected  # a PLC fault is not offered on the servo


def test_unknown_target_lists_devices_and_processes() -> None:
    with pytest.raises(ConfigError) as err:
        check_fault(parse_fault("ruder:silent@t=1"), MODELS)
    assert err.value.key == "--fault.target"
    assert all(name in err.value.expected for name in ("rudder", "propeller", "plant"))


def test_device_fault_on_a_real_address_is_refused() -> None:
    with pytest.raises(ConfigError) as err:
        check_fault(parse_fault("real:silent@t=1"), MODELS)
    assert "emu://" in str(err.value)


@pytest.mark.parametrize("text, key", [
    ("rudder:drop_replies@t=1:n=0", "--fault.n"),
    ("rudder:drop_replies@t=1:n=1.5", "--fault.n"),
    ("rudder:drop_replies@t=1:n=lots", "--fault.n"),
    ("rudder:drop_replies@t=1:m=1", "--fault.m"),
    ("propeller:link_down@t=1:duration_s=-2", "--fault.duration_s"),
    ("propeller:link_down@t=1:duration_s=nan", "--fault.duration_s"),
    ("propeller:cpu_stop@t=1:duration_s=inf", "--fault.duration_s"),
    ("controller:stall@t=1:factor=0.5", "--fault.factor"),
    ("plant:nonfinite@t=1:value=zero", "--fault.value"),
    ("rudder:kill_emulator@t=1:n=1", "--fault.n"),
])
def test_bad_parameters_name_the_parameter(text: str, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        check_fault(parse_fault(text), MODELS)
    assert err.value.key == key


def test_load_faults_merges_config_then_cli_with_their_keys() -> None:
    specs = load_faults(["rudder:silent@t=2"], ["propeller:cpu_stop@tick=7"], DEVICES)
    assert [(s.key, s.kind) for s in specs] == [("faults[0]", "silent"), ("--fault[0]", "cpu_stop")]
    assert load_faults(None, [], DEVICES) == []
    as_urls = {"rudder": "emu://sm150", "propeller": DeviceSpec("propeller", "emu://v90")}
    assert load_faults(["rudder:silent@t=2"], ["propeller:cpu_stop@tick=7"], as_urls) == specs
    with pytest.raises(ConfigError) as err:
        load_faults({"rudder": "silent"}, [], DEVICES)
    assert err.value.key == "faults"
    with pytest.raises(ConfigError) as err:
        load_faults([], ["rudder:silent@t=1", "rudder:nope@t=1"], DEVICES)
    assert err.value.key == "--fault[1].kind"


def test_device_model_from_url() -> None:
    assert device_model("emu://SM150?x=1") == "sm150"
    assert device_model("emu:///v90") == "v90"
    assert device_model("s7://127.0.0.1:1102") is None
    assert device_model(None) is None


# -- scheduler ------------------------------------------------------------------------------------

def _specs(*texts: str) -> list[FaultSpec]:
    return [check_fault(parse_fault(t), MODELS) for t in texts]


def test_tick_faults_fire_once_on_their_tick_in_order() -> None:
    sched = FaultScheduler(_specs("rudder:silent@tick=5", "rudder:clear@tick=3",
                                  "propeller:cpu_stop@tick=5"))
    fired = {tick: [s.kind for s in sched.due(tick, tick * 0.01)] for tick in range(10)}
    assert fired[3] == ["clear"]
    assert sorted(fired[5]) == ["cpu_stop", "silent"]
    assert all(not v for k, v in fired.items() if k not in (3, 5))
    assert sched.pending == 0


def test_time_faults_fire_on_first_tick_at_or_after_their_time() -> None:
    sched = FaultScheduler(_specs("rudder:silent@t=0.05", "rudder:clear@t=0.1"))
    period = 0.01
    fired = [(tick, s.kind) for tick in range(20) for s in sched.due(tick, tick * period + 1e-9)]
    assert fired == [(5, "silent"), (10, "clear")]


def test_time_fault_survives_skipped_ticks() -> None:
    """An overrun skips deadlines: the tick after it sees a time past the fault's; it fires."""
    sched = FaultScheduler(_specs("rudder:silent@t=0.05"))
    assert sched.due(4, 0.04) == []
    assert [s.kind for s in sched.due(5, 0.09)] == ["silent"]  # 0.05 was skipped over
    assert sched.due(6, 0.10) == []


def test_late_start_fires_everything_overdue_at_once() -> None:
    sched = FaultScheduler(_specs("rudder:silent@tick=0", "rudder:clear@t=0",
                                  "plant:nonfinite@t=9"))
    assert len(sched.due(0, 0.0)) == 2
    assert sched.pending == 1


# -- dispatcher -----------------------------------------------------------------------------------

class FakeEmulatorProcess:
    """Stands in for drivers.emulation.EmulatorProcess: records calls and kills."""

    def __init__(self, fail: Exception | None = None) -> None:
        self.calls: list[tuple[Any, ...]] = []
        self.killed = 0
        self.fail = fail

    def call(self, method: str, *args: Any, **kwargs: Any) -> Any:
        if self.fail:
            raise self.fail
        self.calls.append((method, *args, kwargs))
        return None

    def kill(self) -> None:
        self.killed += 1

    def close(self) -> None:
        pass


class FakeDevice:
    def __init__(self, *owned: object) -> None:
        self.owned = owned
        self.stats = DeviceStats()


Events = list[tuple[str, dict[str, Any]]]


def _dispatcher(devices: Mapping[str, object], hooks: ProcessHooks | None = None
                ) -> tuple[FaultDispatcher, Events]:
    events: Events = []

    def sink(kind: str, tick: int, t: float, **fields: Any) -> None:
        events.append((kind, {"tick": tick, "t": t, **fields}))

    return FaultDispatcher(devices, 0.01, sink, hooks), events


def test_device_fault_goes_to_the_emulator_with_its_params() -> None:
    emu = FakeEmulatorProcess()
    disp, events = _dispatcher({"rudder": FakeDevice(object(), emu)})
    [spec] = _specs("rudder:drop_replies@t=1:n=2")
    assert disp.apply(spec, 100, 1.0)
    assert emu.calls == [("inject", "drop_replies", {"n": 2})]
    assert events == [("fault_injected", {"tick": 100, "t": 1.0, "target": "rudder",
                                          "fault": "drop_replies", "params": {"n": 2},
                                          "spec": "rudder:drop_replies@t=1:n=2"})]


def test_kill_emulator_kills_the_process_and_injects_nothing() -> None:
    emu = FakeEmulatorProcess()
    disp, events = _dispatcher({"propeller": FakeDevice(emu)})
    disp.apply(_specs("propeller:kill_emulator@tick=4")[0], 4, 0.04)
    assert (emu.killed, emu.calls, events[0][0]) == (1, [], "fault_injected")


def test_process_faults_use_the_hooks() -> None:
    stalls: list[float] = []
    values: list[float] = []
    disp, events = _dispatcher({}, ProcessHooks(stall=stalls.append, nonfinite=values.append))
    for spec in _specs("controller:stall@tick=1:factor=5", "plant:nonfinite@tick=2:value=-inf"):
        disp.apply(spec, 1, 0.0)
    assert stalls == [pytest.approx(0.05)]
    assert values == [-math.inf]
    assert disp.injected == 2


def test_failures_are_events_not_exceptions() -> None:
    dead = FakeEmulatorProcess(fail=DeviceConnectionError("rudder: emulator sm150 did not answer"))
    disp, events = _dispatcher({"rudder": FakeDevice(dead), "propeller": FakeDevice()},
                               ProcessHooks(nonfinite=None))
    for spec in _specs("rudder:silent@t=0", "propeller:cpu_stop@t=0", "plant:nonfinite@t=0"):
        assert not disp.apply(spec, 0, 0.0)
    reasons = [f["reason"] for name, f in events if name == "fault_not_applied"]
    assert len(reasons) == 3 and "did not answer" in reasons[0]
    assert "no emulator" in reasons[1] and "no hook" in reasons[2]
    assert (disp.injected, disp.failed) == (0, 3)


def test_injector_applies_due_faults_each_tick() -> None:
    emu = FakeEmulatorProcess()
    disp, events = _dispatcher({"rudder": FakeDevice(emu)})
    injector = FaultInjector(_specs("rudder:silent@tick=3", "rudder:clear@t=0.055"), disp)
    for tick in range(10):
        injector.on_tick(tick, tick * 0.01)
    assert [(f["tick"], f["fault"]) for _, f in events] == [(3, "silent"), (6, "clear")]


# -- round trip, property -------------------------------------------------------------------------

@settings(max_examples=200, deadline=None)
@given(model=st.sampled_from(["sm150", "v90"]), data=st.data(),
       when=st.one_of(st.integers(0, 10**7).map(lambda n: ("tick", n)),
                      st.floats(0, 1e5, allow_nan=False).map(lambda x: ("t", x))))
def test_every_valid_spec_prints_and_parses_back(model: str, data: st.DataObject,
                                                 when: tuple[str, float]) -> None:
    name = "rudder" if model == "sm150" else "propeller"
    kinds = device_kinds(model)
    kind = data.draw(st.sampled_from(sorted(kinds)))
    params: dict[str, int | float | str] = {}
    for pname, rule in kinds[kind].items():
        if data.draw(st.booleans()):
            params[pname] = (data.draw(st.integers(int(rule.low), int(min(rule.high, 1e6))))
                             if rule.kind is int else
                             data.draw(st.floats(rule.low, rule.high, allow_nan=False)))
    text = f"{name}:{kind}@{when[0]}={when[1]!r}"
    text += "".join(f":{k}={v!r}" for k, v in params.items())
    spec = check_fault(parse_fault(text), MODELS)
    assert check_fault(parse_fault(str(spec)), MODELS) == spec
    for pname, value in params.items():
        assert spec.params[pname] == value


# -- detection watch ------------------------------------------------------------------------------

CountingDevice = FakeDevice


def test_a_device_fault_is_detected_on_the_first_tick_its_counters_change() -> None:
    emu = FakeEmulatorProcess()
    rudder = CountingDevice(emu)
    disp, events = _dispatcher({"rudder": rudder})
    injector = FaultInjector(_specs("rudder:drop_replies@tick=10:n=1", "rudder:clear@tick=11"),
                             disp)
    for tick in range(20):
        if tick == 13:
            rudder.stats.retries += 1  # the driver retried the dropped reply
        injector.on_tick(tick, tick * 0.01)
    detected = [f for name, f in events if name == "fault_detected"]
    assert len(detected) == 1  # clear is not watched
    assert (detected[0]["tick"], detected[0]["after_ticks"], detected[0]["fault"]) == (
        13, 3, "drop_replies")
    assert detected[0]["after_s"] == pytest.approx(0.03)
    assert injector.detected == 1


def test_a_fault_nothing_reveals_stops_being_watched_after_the_horizon() -> None:
    rudder = CountingDevice(FakeEmulatorProcess())
    disp, events = _dispatcher({"rudder": rudder})
    injector = FaultInjector(_specs("rudder:corrupt_replies@t=0:n=1"), disp)
    period = 0.5
    for tick in range(int(WATCH_HORIZON_S / period) + 3):
        injector.on_tick(tick, tick * period)
    rudder.stats.errors += 1  # too late to be this fault's detection
    injector.on_tick(100, 100 * period)
    assert [name for name, _ in events] == ["fault_injected"]


# -- run audit ------------------------------------------------------------------------------------

def _write_run(run: Path, ticks: list[int], planned: int, events: list[tuple[str, int, float,
                                                                              dict[str, Any]]],
               status: str = "completed") -> None:
    recorder = RunRecorder(run, ("tick", "t"))
    recorder.write_config("name: x\n")
    for tick in ticks:
        recorder.tick((tick, tick * 0.01))
    for kind, tick, t, fields in events:
        recorder.event(kind, tick, t, **fields)
    recorder.finish({"status": status, "ticks": planned})


def test_audit_counts_gaps_and_missing_rows_as_lost(tmp_path: Path) -> None:
    _write_run(tmp_path / "ok", list(range(50)), 50, [])
    ok = audit_run(tmp_path / "ok")
    assert (ok.contiguous, ok.rows_lost, ok.ticks, ok.missing_files) == (True, 0, 50, [])
    _write_run(tmp_path / "gap", [*range(20), *range(23, 50)], 50, [])
    gap = audit_run(tmp_path / "gap")
    assert (gap.contiguous, gap.rows_lost) == (False, 3)
    _write_run(tmp_path / "short", list(range(40)), 50, [])
    assert audit_run(tmp_path / "short").rows_lost == 10
    (tmp_path / "short" / "metrics.json").unlink()
    assert audit_run(tmp_path / "short").missing_files == ["metrics.json"]


def test_audit_pairs_each_injection_with_what_revealed_it(tmp_path: Path) -> None:
    drop = {"target": "rudder", "fault": "drop_replies", "spec": "rudder:drop_replies@t=0.1:n=1"}
    stall = {"target": "controller", "fault": "stall", "spec": "controller:stall@t=0.2"}
    cut = {"target": "propeller", "fault": "link_down", "spec": "propeller:link_down@t=0.3"}
    events = [("fault_injected", 10, 0.1, drop),
              ("device_error", 11, 0.11, {"device": "propeller"}),   # another device
              ("fault_detected", 12, 0.12, {**drop, "after_ticks": 2}),
              ("fault_injected", 20, 0.2, stall),
              ("overrun_warning", 20, 0.2, {"missed_cycles": 4}),
              ("fault_injected", 30, 0.3, cut),
              ("finished", 55, 0.55, {"status": "faulted", "reason": "propeller: link down"})]
    _write_run(tmp_path, list(range(56)), 56, events, status="faulted")
    audit = audit_run(tmp_path)
    by = {d.fault: (d.by, d.after_ticks, d.after_s) for d in audit.faults}
    assert by["drop_replies"] == ("fault_detected", 2, pytest.approx(0.02))
    assert by["stall"] == ("overrun_warning", 0, 0.0)
    assert by["link_down"][0] == "stop: propeller: link down"
    assert audit.stop_t == 0.55 and (audit.injected, audit.detected) == (3, 3)


def test_audit_leaves_a_fault_undetected_past_the_horizon(tmp_path: Path) -> None:
    drop = {"target": "rudder", "fault": "drop_replies", "spec": "rudder:drop_replies@t=0"}
    _write_run(tmp_path, [0, 1], 2, [("fault_injected", 0, 0.0, drop),
                                     ("device_error", 1, 50.0, {"device": "rudder"})])
    [found] = audit_run(tmp_path, horizon_s=10.0).faults
    assert found.by is None and audit_run(tmp_path, horizon_s=60.0).detected == 1


SPEC_GRAMMAR = ("TARGET:KIND@t=SECONDS|tick=N[:NAME=VALUE...] (e.g. "
                "rudder:drop_replies@t=12:n=1)")


@pytest.mark.parametrize(("spec", "message"), [
    ("rudder:drop_replies", f"'--fault' must be a fault spec {SPEC_GRAMMAR}, got "
     "'rudder:drop_replies'"),
    (5, f"'--fault' must be a fault spec {SPEC_GRAMMAR}, got 5"),
    ("rudder:drop_replies@when=3", "'--fault' must be a fault time t=SECONDS or tick=N after "
     "'@', got 'when=3'"),
    ("rudder:drop_replies@t=3=4", "'--fault.t' must be a finite number of seconds >= 0, got "
     "'3=4'"),
    ("rudder:drop_replies@t=3:=5", "'--fault' must be NAME=VALUE parameters after the time, "
     "got '=5'"),
    ("rudder:drop_replies@t=3:n=", "'--fault' must be NAME=VALUE parameters after the time, "
     "got 'n='"),
    ("rudder:drop_replies@t=3:n", "'--fault' must be NAME=VALUE parameters after the time, "
     "got 'n'"),
    ("rudder:drop_replies@t=3:n=1:n=2", "'--fault' must be a fault spec naming 'n' once, got "
     "'rudder:drop_replies@t=3:n=1:n=2'"),
    ("rudder:drop_replies@tick=-1", "'--fault.tick' must be an integer >= 0, got -1"),
    ("rudder:drop_replies@t=nan", "'--fault.t' must be a finite number of seconds >= 0, got "
     "'nan'"),
])
def test_a_malformed_fault_spec_is_one_sentence(spec: object, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse_fault(spec, "--fault")  # type: ignore[arg-type]
    assert str(caught.value) == message


@pytest.mark.parametrize(("entry", "message"), [
    (5, f"'faults.0' must be a fault spec string {SPEC_GRAMMAR} or a mapping, got 5"),
    ({"target": 3, "kind": "drop_replies", "t": 1}, "'faults.0.target' must be a string, got 3"),
    ({"target": "rudder", "kind": "drop_replies"},
     "'faults.0' must be given exactly one of t (seconds) or tick, got {}"),
    ({"target": "rudder", "kind": "drop_replies", "t": 1, "tick": 3},
     "'faults.0' must be given exactly one of t (seconds) or tick, got {'t': 1, 'tick': 3}"),
    ({"target": "rudder", "kind": "drop_replies", "tick": 1.5},
     "'faults.0.tick' must be an integer >= 0, got 1.5"),
])
def test_a_malformed_fault_entry_is_one_sentence(entry: object, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse_fault_entry(entry, "faults.0")
    assert str(caught.value) == message


def test_a_parameter_s_value_may_hold_an_equals_sign() -> None:
    spec = parse_fault("rudder:drop_replies@t=3:note=a=b", "--fault")
    assert (spec.t_s, spec.tick, spec.params) == (3.0, None, {"note": "a=b"})


@pytest.mark.parametrize(("fault", "message"), [
    ("sonar:drop_replies@t=1", "'faults[0].target' must be one of propeller, rudder, controller, "
     "plant, got 'sonar'"),
    ("rudder:drop_replies@t=1", "'faults[0].target' must be a device with an emu:// URL (faults "
     "are applied by the emulator; 'rudder' is a real address), got 'rudder'"),
    ("propeller:no_such@t=1", "'faults[0].kind' must be one of clear, cpu_stop, drive_fault, "
     "heartbeat_freeze, kill_emulator, link_down, reply_latency for propeller, got 'no_such'"),
    ("propeller:link_down@t=1:n=3", "'faults[0].n' must be a parameter of link_down "
     "(duration_s), got 3"),
])
def test_a_fault_the_bench_cannot_inject_is_one_sentence(fault: str, message: str) -> None:
    devices = {"propeller": {"url": "emu://v90"}, "rudder": {"url": "/dev/ttyUSB0"}}
    with pytest.raises(ConfigError) as caught:
        validate(resolve({"duration_s": 10, "devices": devices, "faults": [fault]}))
    assert str(caught.value) == f"<config>: {message}"
