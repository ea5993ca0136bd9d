"""The device interface's template methods: limits applied before the wire, statistics, error
wrapping, idempotent open/close, owned resources; and URL-to-backend routing."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping

import numpy as np
import pytest

import drivers.feetech.driver
import drivers.modbus.driver
import drivers.s7.driver  # noqa: F401 - their error classes, for the kind check
from drivers.base import LATENCY_WINDOW, Device, DeviceStats, limit_setpoint
from drivers.errors import DeviceConfigError, DeviceError, DeviceFaultError, HeartbeatLostError
from drivers.feetech.protocol import ChecksumError, WrongIdError
from drivers.limits import ServoLimits, ServoMounting
from drivers.modbus.bus import CrcError
from drivers.models.servo import CENTRE_COUNTS, RAD_PER_COUNT
from drivers.registry import backend_class, emulator_class, scheme_of
from hil.errors import (
    ConfigError,
    DeviceConnectionError,
    DeviceTimeoutError,
    HilError,
    ProtocolError,
)

pytestmark = pytest.mark.transport


class Recorder(Device):
    """An in-memory device that records what reached its 'wire' (the _exchange hook)."""

    model = "test"
    setpoint_signals = ("angle_rad",)

    def __init__(self, fail_open: Exception | None = None) -> None:
        super().__init__("test://", "dev")
        self.wire: list[float] = []
        self.fail_open = fail_open
        self.raise_next: Exception | None = None
        self.closed = 0

    def _open(self) -> None:
        if self.fail_open:
            raise self.fail_open

    def _close(self) -> None:
        self.closed += 1

    def _clamp(self, setpoints: Mapping[str, float]) -> Mapping[str, float]:
        a = setpoints["angle_rad"]
        return {"angle_rad": 0.0 if a != a else max(-0.5, min(0.5, a))}

    def _exchange(self, setpoints: Mapping[str, float], timeout: float | None
                  ) -> dict[str, float]:
        if self.raise_next:
            err, self.raise_next = self.raise_next, None
            raise err
        self.wire.append(setpoints["angle_rad"])
        return {"angle_rad": setpoints["angle_rad"]}

    def _read(self, timeout: float | None) -> dict[str, float]:
        return {"angle_rad": self.wire[-1] if self.wire else 0.0}

    def _safe_state(self, timeout: float | None) -> None:
        self.wire.append(0.0)


class Closeable:
    def __init__(self) -> None:
        self.closed = False

    def close(self) -> None:
        self.closed = True


def test_setpoints_are_clamped_before_the_wire_and_counted() -> None:
    with Recorder() as dev:
        dev.exchange({"angle_rad": 3.0})
        assert dev.sent == {"angle_rad": 0.5}   # what the wire got, for the tick's record
        dev.exchange({"angle_rad": float("nan")})
        dev.exchange({"angle_rad": -0.2})
        assert dev.sent == {"angle_rad": -0.2}
    assert dev.wire == [0.5, 0.0, -0.2]
    snap = dev.stats.snapshot()
    assert snap["requests"] == 3 and snap["errors"] == 0
    assert snap["latency_p50_us"] is not None and 0 <= snap["latency_p50_us"] < 1e6


def test_errors_are_counted_by_kind_and_propagate_typed() -> None:
    dev = Recorder()
    dev.open()
    dev.raise_next = DeviceTimeoutError("dev: no reply")
    with pytest.raises(TimeoutError):
        dev.exchange({"angle_rad": 0.1})
    dev.raise_next = ProtocolError("dev: bad checksum")
    with pytest.raises(HilError):
        dev.exchange({"angle_rad": 0.1})
    dev.raise_next = DeviceFaultError("dev: drive fault F07900")
    with pytest.raises(DeviceError):
        dev.exchange({"angle_rad": 0.1})
    dev.close()
    assert dev.stats.timeouts == 1
    assert dev.stats.errors_by_kind == {"timeout": 1, "protocol": 1, "device": 1}
    assert dev.stats.errors == 3


def test_exchange_on_a_closed_device_is_a_clear_error_and_sends_nothing() -> None:
    dev = Recorder()
    with pytest.raises(DeviceConnectionError, match="dev .* is not open"):
        dev.exchange({"angle_rad": 0.1})
    assert dev.wire == []


def test_open_failure_is_wrapped_and_cleans_up() -> None:
    dev = Recorder(fail_open=FileNotFoundError(2, "No such file", "/dev/ttyUSB9"))
    owned = Closeable()
    dev.own(owned)
    with pytest.raises(DeviceConnectionError, match=r"dev \(test://\): cannot open") as info:
        dev.open()
    assert isinstance(info.value.__cause__, FileNotFoundError)
    assert not dev.is_open and owned.closed and dev.closed == 1


def test_close_is_idempotent_and_closes_owned_resources() -> None:
    dev = Recorder()
    owned = Closeable()
    dev.own(owned)
    dev.open()
    dev.open()
    dev.close()
    dev.close()
    assert owned.closed and not dev.is_open


def test_latency_percentiles_match_numpy_and_the_window_wraps() -> None:
    stats = DeviceStats()
    rng = np.random.default_rng(1)
    samples = rng.exponential(200e-6, LATENCY_WINDOW + 500)
    for s in samples:
        stats.record_latency(float(s))
    kept = samples[-LATENCY_WINDOW:]
    assert stats.latencies() == pytest.approx(list(kept))
    snap = stats.snapshot()
    assert snap["latency_p50_us"] == pytest.approx(np.percentile(kept, 50) * 1e6, rel=0.01)
    assert snap["latency_p99_us"] == pytest.approx(np.percentile(kept, 99) * 1e6, rel=0.02)


@pytest.mark.parametrize(("url", "scheme"), [
    ("s7://192.168.0.1?rack=0&slot=1", "s7"),
    ("S7://127.0.0.1:1102", "s7"),
    ("/dev/ttyUSB0?baud=115200&id=1", "feetech"),
    ("socket://127.0.0.1:7000", "feetech"),
    ("loop://", "feetech"),
    ("emu://sm150", "emu"),
])
def test_urls_route_to_their_backend(url: str, scheme: str) -> None:
    assert scheme_of(url) == scheme


def test_unknown_scheme_or_model_is_a_config_error_naming_the_key() -> None:
    with pytest.raises(ConfigError, match=r"'devices.rudder.url' must be one of .*'modbus9'"):
        backend_class("modbus9", "devices.rudder.url")
    with pytest.raises(ConfigError, match="sm150"):
        emulator_class("sm15", "devices.rudder.url")


def test_a_failing_emulator_call_is_an_error_and_the_emulator_keeps_serving() -> None:
    from drivers.emulation import EmulatorProcess

    with EmulatorProcess("v90", "propeller") as emu:
        with pytest.raises(HilError, match=r"propeller: emulator v90.inject failed"):
            emu.call("inject", "no_such_fault")
        assert isinstance(emu.call("shaft_speed_rad_s"), float)


def _error_classes() -> list[type[DeviceError]]:
    """Every DeviceError class of the shipped drivers (their modules are imported above)."""
    found: list[type[DeviceError]] = []
    todo: list[type[DeviceError]] = [DeviceError]
    while todo:
        cls = todo.pop()
        found.append(cls)
        todo.extend(cls.__subclasses__())
    return found


def test_every_device_error_declares_its_kind_on_the_class() -> None:
    """The statistics count errors by ``kind``, read from the class (no getattr default):
    the transport's base classes name theirs, and each driver's own error names its own."""
    assert {cls: cls.kind for cls in (DeviceError, DeviceConnectionError, DeviceTimeoutError,
                                      HeartbeatLostError, ProtocolError, DeviceFaultError,
                                      DeviceConfigError)} == {
        DeviceError: "device", DeviceConnectionError: "connection",
        DeviceTimeoutError: "timeout", HeartbeatLostError: "heartbeat",
        ProtocolError: "protocol", DeviceFaultError: "fault", DeviceConfigError: "config"}
    assert (CrcError("x").kind, ChecksumError("x").kind, WrongIdError("x").kind) == (
        "crc", "checksum", "wrong_id")
    classes = _error_classes()
    assert len(classes) >= 12
    assert all(isinstance(cls.kind, str) and cls.kind for cls in classes)


def test_a_setpoint_is_limited_in_value_and_slope_and_a_bad_one_made_safe() -> None:
    now = time.monotonic()
    value, at = limit_setpoint("prop", "speed_rad_s", {"speed_rad_s": 500.0}, 0.0, now - 1.0,
                               300.0, None)
    assert value == 300.0 and now <= at <= time.monotonic()
    assert limit_setpoint("prop", "speed_rad_s", {"speed_rad_s": -500.0}, 0.0, now, 300.0,
                          None)[0] == -300.0
    assert limit_setpoint("prop", "speed_rad_s", {"speed_rad_s": math.inf}, 100.0, now, 300.0,
                          None)[0] == 0.0                      # non-finite: the safe value
    assert limit_setpoint("prop", "speed_rad_s", {}, 42.0, now, 300.0, None)[0] == 42.0
    slope, _ = limit_setpoint("prop", "speed_rad_s", {"speed_rad_s": 300.0}, 10.0,
                              time.monotonic() - 0.1, 300.0, 1000.0)
    assert 10.0 + 100.0 <= slope <= 10.0 + 100.0 + 1000.0 * 0.05   # 0.1 s at 1000 /s
    down, _ = limit_setpoint("prop", "speed_rad_s", {"speed_rad_s": -300.0}, 10.0,
                             time.monotonic() - 0.1, 300.0, 1000.0)
    assert 10.0 - 100.0 - 1000.0 * 0.05 <= down <= 10.0 - 100.0
    with pytest.raises(ConfigError) as caught:
        limit_setpoint("prop", "speed_rad_s", {"angle_rad": 0.1}, 0.0, now, 300.0, None)
    assert str(caught.value) == "'devices.prop.setpoints' must be only speed_rad_s, got 'angle_rad'"


@pytest.mark.parametrize(("centre", "accepted"), [
    (1000.5, True), (999.5, False), (3094.5, True), (3095.5, False), (2048.0, True)])
def test_a_servo_mounting_keeps_the_rudder_s_travel_inside_one_encoder_turn(
        centre: float, accepted: bool) -> None:
    """A travel of 1000 counts either side of centre: from 1000 the low end is count 0, at
    3095 the high end is 4095, the encoder's last count."""
    limits = ServoLimits(angle_rad=1000 * RAD_PER_COUNT)
    offset = (centre - CENTRE_COUNTS) * RAD_PER_COUNT
    if accepted:
        mounting = ServoMounting(zero_offset_rad=offset, limits=limits)
        assert mounting.centre_counts == pytest.approx(centre)
        return
    with pytest.raises(ConfigError) as caught:
        ServoMounting(zero_offset_rad=offset, limits=limits)
    assert str(caught.value) == (
        "'zero_offset_rad' must be an offset whose rudder travel (centre +- limits.angle_rad) "
        "stays inside one turn of the encoder, counts 0..4095: move the 0/4095 seam with the "
        f"servo's position offset (address 31) instead, got {offset!r}")


def test_safe_state_and_read_reach_an_open_device_only() -> None:
    with Recorder() as dev:
        dev.exchange({"angle_rad": 0.3})
        assert dev.read() == {"angle_rad": 0.3}
        dev.safe_state()
        assert dev.wire == [0.3, 0.0]   # the actuator's safe command went out
    for call in (dev.safe_state, dev.read):
        with pytest.raises(DeviceConnectionError, match="dev .* is not open"):
            call()
    assert dev.wire == [0.3, 0.0]
