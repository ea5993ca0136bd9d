"""Unit tests of the bench's pieces, in-process and in milliseconds: the overlapped exchange,
the safe sequence, the overrun-storm count, the bench settings."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import pytest
from bench_fakes import LagDevice

from drivers.contracts import Drive
from hil.bench.exchange import BackgroundExchange, attempt
from hil.bench.safety import OverrunStorm, close_all, make_safe
from hil.config.bench import BenchSettings, check_settings
from hil.config.loader import resolve
from hil.errors import ConfigError, DeviceConnectionError
from hil.realtime.witness import classify_overruns, pause_explains_overrun
from hil.tick import SIM_ROW, ActuatorColumns, bench_fields, bench_row

pytestmark = pytest.mark.unit


def _device(query: str, name: str = "rudder", signal: str = "angle_rad") -> LagDevice:
    device = LagDevice.from_url(f"lag://{signal}?{query}", name, {})
    device.open()
    return device


@pytest.mark.realtime   # the overlap is timed
def test_two_exchanges_overlap_when_one_runs_in_the_worker() -> None:
    rudder = _device("delay=0.05")
    propeller = _device("delay=0.05", "propeller", "speed_rad_s")
    # the same two exchanges one after the other, measured here as the baseline
    started = time.perf_counter()
    attempt(rudder, {"angle_rad": 0.0}, None)
    attempt(propeller, {"speed_rad_s": 0.0}, None)
    in_sequence = time.perf_counter() - started
    worker = BackgroundExchange("rudder", rudder)
    try:
        started = time.perf_counter()
        worker.submit({"angle_rad": 0.2}, None)
        prop = attempt(propeller, {"speed_rad_s": 100.0}, None)
        rud = worker.wait()
        elapsed = time.perf_counter() - started
    finally:
        worker.close()
    assert prop.error is None and rud.error is None
    assert rud.reply == {"angle_rad": pytest.approx(0.0, abs=1e-6)}  # lag starts from 0
    assert rudder.setpoint == 0.2 and propeller.setpoint == 100.0
    # both 50 ms waits at once: about half the sequential time (1.0 if they did not overlap)
    assert elapsed < 0.75 * in_sequence, (elapsed, in_sequence)
    assert not worker._thread.is_alive()  # noqa: SLF001 - the worker stopped its own thread


def test_an_exchange_error_is_captured_not_raised_in_the_worker() -> None:
    rudder = _device("fail_after=1")
    worker = BackgroundExchange("rudder", rudder)
    try:
        worker.submit({"angle_rad": 0.1}, None)
        assert worker.wait().error is None
        worker.submit({"angle_rad": 0.1}, None)
        outcome = worker.wait()
    finally:
        worker.close()
    assert isinstance(outcome.error, DeviceConnectionError) and outcome.reply is None
    assert outcome.done >= outcome.started


def test_closing_a_worker_collects_a_pending_exchange_first() -> None:
    rudder = _device("delay=0.03")
    worker = BackgroundExchange("rudder", rudder)
    worker.submit({"angle_rad": 0.3}, None)
    worker.close()
    worker.close()  # idempotent
    assert rudder.exchanges == 1 and rudder.setpoint == 0.3


def _recorder() -> tuple[list[tuple[str, dict[str, Any]]], Any]:
    events: list[tuple[str, dict[str, Any]]] = []
    return events, lambda kind, **fields: events.append((kind, fields))


def test_the_safe_sequence_reaches_every_device_it_can_and_reports_the_others() -> None:
    propeller = _device("tau=0.02", "propeller", "speed_rad_s")
    rudder = _device("tau=0.02&fail_after=1")
    propeller.exchange({"speed_rad_s": 200.0})
    propeller.value = 200.0  # spinning
    rudder.exchange({"angle_rad": 0.3})
    rudder.exchanges = 2  # its link has just died
    events, sink = _recorder()
    failed: set[str] = set()
    outcome = make_safe({"propeller": propeller, "rudder": rudder}, failed, 2.0, sink)
    assert outcome["propeller"]["delivered"] and outcome["propeller"]["settled"]
    # settled at the drive's standstill threshold, 20 rpm = 2.1 rad/s (a SINAMICS p1226)
    assert abs(outcome["propeller"]["reading"]["speed_rad_s"]) <= 2.1
    assert outcome["rudder"]["delivered"] is False and "link is down" in outcome["rudder"]["error"]
    assert failed == {"rudder"}
    kinds = [kind for kind, _ in events]
    assert kinds.count("safe_state_failed") == 3  # tried SAFE_TRIES times
    assert ("safe_state_sent", {"device": "propeller", "attempt": 1}) in events
    close_all({"propeller": propeller, "rudder": rudder}, sink)
    assert not propeller.is_open and not rudder.is_open


def test_the_safe_sequence_gives_up_waiting_after_its_timeout() -> None:
    propeller = _device("tau=100", "propeller", "speed_rad_s")  # ramps far too slowly
    propeller.value = 300.0
    events, sink = _recorder()
    started = time.monotonic()
    outcome = make_safe({"propeller": propeller}, set(), 0.1, sink)
    assert time.monotonic() - started < 1.0
    assert outcome["propeller"]["delivered"] and outcome["propeller"]["settled"] is False


def test_an_overrun_storm_is_a_count_within_a_sliding_window() -> None:
    storm = OverrunStorm(limit=3, window_s=1.0)
    assert not storm.add(-0.01, 0.0)
    assert not storm.add(0.49, 0.5)
    assert storm.add(0.89, 0.9)
    spread = OverrunStorm(limit=3, window_s=1.0)
    assert not any(spread.add(t - 0.01, t) for t in (0.0, 0.5, 1.6))  # never 3 within 1 s
    assert not spread.add(1.69, 1.7)
    assert spread.add(1.79, 1.8)


def test_overruns_the_host_explains_are_not_counted_towards_a_storm() -> None:
    pauses = [(0.40, 0.2)]   # the host paused from 0.40 s to 0.60 s

    def host_paused(start: float, end: float) -> bool:
        return any(p < end and p + length > start for p, length in pauses)

    storm = OverrunStorm(limit=3, window_s=1.0, excuse=host_paused)
    assert not storm.add(0.00, 0.01)
    assert not storm.add(0.39, 0.61)   # across the pause: excused once the limit is reached
    assert not storm.add(0.62, 0.63)
    assert storm.excused == 1
    assert storm.add(0.70, 0.71)       # three the host does not explain
    plain = OverrunStorm(limit=3, window_s=1.0)   # real devices: no excuse
    assert not plain.add(0.00, 0.01)
    assert not plain.add(0.39, 0.61)
    assert plain.add(0.62, 0.63)


def test_a_pause_explains_an_overrun_only_as_far_as_it_lasted() -> None:
    """Each tick ran three periods (two deadlines skipped): it lost more than one period,
    10 ms, which a pause of 4 ms does not account for, even across it; 9 ms does (within the
    1 ms margin). A tick that skipped one deadline lost less than a period: any pause."""
    intervals = [(100.02, 100.05)]
    assert classify_overruns(intervals, [(100.03, 0.004)], 0.01, margin_s=0.001).host == ()
    assert classify_overruns(intervals, [(100.03, 0.0095)], 0.01, margin_s=0.001).host == (
        (100.02, 100.05),)
    assert not pause_explains_overrun(100.02, 100.05, 0.01, 0.0085, 0.001)
    assert pause_explains_overrun(100.02, 100.04, 0.01, 0.003, 0.001)
    # the bench's 40 ms stall at 100 Hz (five periods): a 3-8 ms pause is not the host's
    assert not pause_explains_overrun(0.0, 0.05, 0.01, 0.008, 0.005)
    assert pause_explains_overrun(0.0, 0.05, 0.01, 0.026, 0.005)


DEVICES = {"propeller": {"url": "emu://v90"}, "rudder": {"url": "emu://sm150"}}


def test_bench_settings_default_to_100_hz_and_validate_through_the_loader() -> None:
    assert BenchSettings().control_rate_hz == 100.0
    bench = resolve({"devices": DEVICES})  # a bench config's rate defaults to 100 Hz
    assert bench.bench == BenchSettings()
    assert bench.scenario.controller.rate_hz == 100.0 == bench.bench.control_rate_hz
    config = resolve({"controller": {"rate_hz": 200}, "devices": DEVICES,
                      "bench": {"device_rates_hz": {"rudder": 50}}})
    settings = config.bench
    assert settings.control_rate_hz == 200.0 and settings.device_divider("rudder") == 4
    assert settings.device_divider("propeller") == 1
    with pytest.raises(ConfigError, match="'controller.rate_hz' must be"):
        resolve({"controller": {"rate_hz": 0}, "devices": DEVICES})
    with pytest.raises(ConfigError, match="'controller.rate_hz' must be .* to 2000"):
        resolve({"controller": {"rate_hz": 5000}, "devices": DEVICES})  # beyond the bench's
    with pytest.raises(ConfigError, match="'bench.control_rate_hz' must be left out: it is "
                                          "derived from 'controller.rate_hz'"):
        resolve({"bench": {"control_rate_hz": 200}})
    with pytest.raises(ConfigError, match="'bench.duration_s' must be given as 'duration_s'"):
        resolve({"bench": {"duration_s": 20}})
    with pytest.raises(ConfigError, match="bench.realtime.spin_u"):
        resolve({"bench": {"realtime": {"spin_u": 5}}})


def test_device_rates_must_name_a_device_and_divide_the_control_rate() -> None:
    with pytest.raises(ConfigError, match="divides the control rate 100 Hz"):
        check_settings(BenchSettings(device_rates_hz={"rudder": 30.0}), ["propeller", "rudder"])
    with pytest.raises(ConfigError, match="bench.device_rates_hz.sonar"):
        check_settings(BenchSettings(device_rates_hz={"sonar": 50.0}), ["propeller", "rudder"])
    check_settings(BenchSettings(device_rates_hz={"rudder": 50.0}), ["propeller", "rudder"])
    with pytest.raises(ConfigError, match="'devices.thruster' must be one of the paper's "
                       "actuators' devices, propeller or rudder"):
        resolve({"devices": {"thruster": {"url": "emu://v90"}, "rudder": {"url": "emu://sm150"}}})


def test_the_tick_table_adds_setpoints_actuals_lateness_and_latencies() -> None:
    from hil.sim.loop import TICK_COLUMNS

    paper = [ActuatorColumns("propeller_speed_sp_rad_s", "propeller_speed_rad_s", "rad/s"),
             ActuatorColumns("rudder_angle_sp_rad", "rudder_angle_rad", "rad")]
    layout = bench_row(["propeller", "rudder"], bench_fields(paper))
    columns = layout.names
    assert columns[: len(TICK_COLUMNS)] == TICK_COLUMNS == SIM_ROW.names
    assert layout.units["rudder_latency_us"] == "us"
    assert layout.units["propeller_speed_rad_s"] == "rad/s"
    assert columns[len(TICK_COLUMNS):] == (
        "propeller_speed_sp_rad_s", "propeller_speed_rad_s", "rudder_angle_sp_rad",
        "rudder_angle_rad", "lateness_us", "propeller_latency_us", "rudder_latency_us",
        "exchange_us")
    # a set with a sideways force records the sway force the plant applied first
    sway = bench_row(["bow"], bench_fields(paper[:1], sway=True))
    assert sway.names[len(TICK_COLUMNS):len(TICK_COLUMNS) + 1] == ("tau_v",)
    assert sway.units["tau_v"] == "N"


class _PulsesOnDrive(LagDevice, Drive):
    """A drive at standstill that keeps its pulses on ("operation enabled") for its first
    ``on_for`` reads after OFF1 (all of them when None)."""

    def __init__(self, on_for: int | None) -> None:
        super().__init__("lag://speed_rad_s", "propeller", "speed_rad_s", 0.02, 0)
        self.on_for = on_for
        self.reads = 0

    def _exchange(self, setpoints: Mapping[str, float], timeout: float | None
                  ) -> dict[str, float]:
        reply = super()._exchange(setpoints, timeout)
        self.reads += 1
        on = self.on_for is None or self.reads <= self.on_for
        return {**reply, "operation_enabled": 1.0 if on else 0.0}

    def enable(self, timeout: float = 2.0, on_poll: Callable[[], None] | None = None
               ) -> dict[str, float]:
        return {}

    def acknowledge_fault(self, timeout: float = 1.0, on_poll: Callable[[], None] | None = None
                          ) -> dict[str, float]:
        return {}

    def off1(self, timeout: float | None = None) -> dict[str, float]:
        return {}


def test_a_drive_is_safe_only_once_its_pulses_are_off_not_merely_at_zero_speed() -> None:
    drive = _PulsesOnDrive(on_for=3)
    drive.open()
    outcome = make_safe({"propeller": drive}, set(), 2.0, _recorder()[1])
    assert outcome["propeller"]["settled"] is True
    assert outcome["propeller"]["reading"]["operation_enabled"] == 0.0 and drive.reads == 4
    stuck = _PulsesOnDrive(on_for=None)   # standing still, still driven: never safe
    stuck.open()
    outcome = make_safe({"propeller": stuck}, set(), 0.1, _recorder()[1])
    assert outcome["propeller"]["settled"] is False
