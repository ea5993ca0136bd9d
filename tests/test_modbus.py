"""Modbus devices over real transports (pty line, TCP loopback): a plain pymodbus client with
the documented maps, the drivers against the emulators, faults, the shared RS-485 line, and
the register maps' validation."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest
from pymodbus.client import ModbusSerialClient, ModbusTcpClient

from drivers.emulation import EmulatorProcess
from drivers.modbus.bus import CrcError, ModbusExceptionError
from drivers.modbus.driver import ModbusDevice, ModbusDrive, ModbusServo
from drivers.modbus.emulator import ModbusEmulator
from drivers.modbus.maps import shipped
from drivers.modbus.regmap import parse_map
from drivers.models import profidrive as pd
from drivers.models.plc_tags import default_tag_map
from drivers.wire import check_lines, line_seconds
from hil.errors import (
    ConfigError,
    DeviceConfigError,
    DeviceFaultError,
    DeviceTimeoutError,
    HeartbeatLostError,
)
from hil.realtime.witness import PauseWitness

pytestmark = [pytest.mark.transport, pytest.mark.timeout(60),
              pytest.mark.realtime]  # its device tests bound detection and exchange times

DRIVE = {"ramp_up_s": 0.2, "ramp_down_s": 0.2, "telegram_monitoring_s": 0.2}


@contextmanager
def emulator(model: str, **options: Any) -> Iterator[ModbusEmulator]:
    emu = ModbusEmulator.for_model(model, "dev", options)
    emu.start()
    try:
        yield emu
    finally:
        emu.close()


@contextmanager
def device(url: str, **options: Any) -> Iterator[Any]:
    options.setdefault("timeout_s", 0.5)   # bounds for a loaded machine, not claims
    options.setdefault("reply_margin_s", 0.2)
    dev = ModbusDevice.from_url(url, "dev", options)
    with dev:
        yield dev


def wait_for(condition: Any, within: float = 10.0, every: Any = None) -> None:
    """Poll ``condition()`` (calling ``every()`` between polls) until true or the deadline."""
    deadline = time.monotonic() + within
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("condition not met in time")
        if every is not None:
            every()
        else:
            time.sleep(0.005)   # pacing the polls


def pty_of(url: str) -> str:
    return url.split("://", 1)[1].split("?", 1)[0]


# -- a user's plain pymodbus client with the documented maps ----------------------------------

def test_a_plain_pymodbus_client_runs_the_v90_pti_by_its_manual_numbers() -> None:
    with emulator("v90-modbus", **DRIVE) as emu:
        client = ModbusSerialClient(pty_of(emu.url or ""), baudrate=115200, timeout=1)
        assert client.connect()
        try:
            def telegram(stw1: int, nsoll: int) -> list[int]:
                # manual 40100 (STW1), 40101 (NSOLL_A) = wire offsets 99, 100
                client.write_registers(99, [stw1, nsoll], device_id=1)
                return list(client.read_holding_registers(109, count=2, device_id=1).registers)

            wait_for(lambda: telegram(0x047E, 0)[0] & pd.ZSW1_READY_TO_SWITCH_ON)
            half = 0x2000   # 50 % of p2000 = 1500 rpm
            wait_for(lambda: telegram(0x047F, half)[1] > 0.95 * half)
            status = telegram(0x047F, half)
            assert status[0] & pd.ZSW1_OPERATION_ENABLED
            high, low = client.read_holding_registers(113, count=2, device_id=1).registers
            nist_b = high << 16 | low   # 40114 high word, 40115 low word
            assert nist_b / 0x40000000 == pytest.approx(status[1] / 0x4000, abs=0.01)
            assert emu.snapshot()["speed_rad_s"] == pytest.approx(157.08, rel=0.05)
            telegram(0x047E, 0)
        finally:
            client.close()


def test_a_plain_pymodbus_client_reads_the_plc_words_over_tcp() -> None:
    with emulator("s7-modbus", ramp_up_s=0.2) as emu:
        client = ModbusTcpClient("127.0.0.1", port=emu.port, timeout=1)
        assert client.connect()
        try:
            beat = 0

            def exchange(stw1: int, speed: float) -> list[int]:
                nonlocal beat
                beat += 1
                words = client.convert_to_registers(speed, client.DATATYPE.FLOAT32)
                client.write_registers(0, [beat, stw1, *words], device_id=1)   # 40001..40004
                return list(client.read_holding_registers(4, count=10, device_id=1).registers)

            wait_for(lambda: exchange(0x047E, 0.0)[1] & pd.ZSW1_READY_TO_SWITCH_ON)
            wait_for(lambda: client.convert_from_registers(
                exchange(0x047F, 100.0)[2:4], client.DATATYPE.FLOAT32) > 95.0)
            status = exchange(0x047F, 100.0)
            assert status[1] & pd.ZSW1_OPERATION_ENABLED
            assert client.convert_from_registers(status[8:10], client.DATATYPE.FLOAT32) \
                == pytest.approx(100.0, abs=0.1)   # 40013: the setpoint the PLC forwards
        finally:
            client.close()


def test_a_plain_pymodbus_client_moves_the_smsmb_servo() -> None:
    with emulator("sm150-modbus") as emu:
        client = ModbusSerialClient(pty_of(emu.url or ""), baudrate=115200, timeout=1)
        assert client.connect()
        try:
            client.write_register(129, 1, device_id=1)        # torque on
            client.write_register(128, 2048 + 300, device_id=1)
            wait_for(lambda: client.read_holding_registers(257, count=1, device_id=1)
                     .registers[0] == 2348)
            regs = client.read_holding_registers(256, count=8, device_id=1).registers
            assert regs[0] == 0 and regs[4] == 120   # no error bits, 12.0 V
        finally:
            client.close()


def test_the_plc_map_is_the_words_of_db10_then_db11() -> None:
    """The MB_SERVER map and the S7 tag map describe the same bytes (MB_HOLD_REG = one DB
    holding DB10's 8 bytes, then DB11's 20)."""
    regmap, tags = shipped("s7_mb_server"), default_tag_map()
    for block, base in ((tags.command, 0), (tags.status, tags.command.size)):
        for tag in block.tags:
            field = regmap.command.field(tag.name) if base == 0 else \
                regmap.status.field(tag.name)
            assert 2 * field.offset == base + tag.offset - block.start, tag.name


# -- the drive -------------------------------------------------------------------------------

def test_v90_enable_speed_step_off1_fault_and_acknowledge() -> None:
    with emulator("v90-modbus", **DRIVE) as emu, \
            device(emu.url or "", map="v90_pti", max_speed=None) if False else \
            device(emu.url or "", map="v90_pti") as drive:
        assert isinstance(drive, ModbusDrive)
        assert drive.enable()["operation_enabled"] == 1.0
        wait_for(lambda: drive.exchange({"speed_rad_s": 150.0})["speed_rad_s"] > 148.0,
                 every=lambda: None)
        assert emu.snapshot()["state"] == "operation_enabled"
        drive.off1()
        wait_for(lambda: abs(drive.exchange({"speed_rad_s": 0.0})["speed_rad_s"]) < 1.0)
        assert emu.snapshot()["state"] == "ready_to_switch_on"
        emu.inject("drive_fault", code=7900)
        fb = drive.read()
        assert fb["fault"] == 1.0
        with pytest.raises(DeviceFaultError, match="fault"):
            drive.enable()
        assert drive.acknowledge_fault()["fault"] == 0.0
        assert drive.enable()["operation_enabled"] == 1.0


def test_the_drive_faults_on_its_telegram_monitoring_when_frames_stop() -> None:
    with emulator("v90-modbus", **DRIVE) as emu, device(emu.url or "", map="v90_pti") as drive:
        drive.enable()
        wait_for(lambda: drive.exchange({"speed_rad_s": 100.0})["speed_rad_s"] > 95.0)
        stopped = time.monotonic()
        wait_for(lambda: emu.snapshot()["state"] == "fault")
        assert time.monotonic() - stopped >= 0.2 * 0.9
        snap = emu.snapshot()
        assert snap["fault_code"] == pd.FAULT_SETPOINT_TIMEOUT and snap["telegram_timeouts"] == 1
        wait_for(lambda: abs(emu.snapshot()["speed_rad_s"]) < 2.0, within=0.2 + 0.2 + 1.0)
        assert drive.acknowledge_fault()["fault"] == 0.0   # frames again: acknowledgeable


def test_the_plc_map_heartbeats_both_ways() -> None:
    with emulator("s7-modbus", heartbeat_timeout_s=0.2) as emu, \
            device(emu.url or "", map="s7_mb_server", heartbeat={"timeout_s": 0.2}) as drive:
        drive.enable()
        wait_for(lambda: drive.exchange({"speed_rad_s": 50.0})["speed_rad_s"] > 45.0)
        assert emu.snapshot()["link_active"]
        # the PC stops: the PLC program sees its heartbeat freeze and stops the drive
        wait_for(lambda: emu.snapshot()["link_lost"])
        assert emu.snapshot()["fault_code"] == pd.FAULT_SETPOINT_TIMEOUT
        drive.acknowledge_fault()
        # the PLC stops: the driver sees the PLC heartbeat freeze
        emu.inject("heartbeat_freeze")
        with pytest.raises(HeartbeatLostError, match="40005"):
            wait_for(lambda: drive.exchange({"speed_rad_s": 0.0}) is None, within=2.0,
                     every=lambda: None)


# -- the servo -------------------------------------------------------------------------------

def test_the_smsmb_servo_follows_its_goal_in_radians() -> None:
    with emulator("sm150-modbus") as emu, \
            device(emu.url or "", map="smsmb", limits={"rate_rad_s": 10.0}) as servo:
        assert isinstance(servo, ModbusServo)
        assert emu.snapshot()["torque_on"]
        wait_for(lambda: abs(servo.exchange({"angle_rad": 0.3})["angle_rad"] - 0.3) < 0.003)
        assert emu.snapshot()["position_rad"] == pytest.approx(0.3, abs=0.003)
        status = servo.read_status()
        assert status["voltage_v"] == pytest.approx(12.0) and status["error_bits"] == 0
        servo.safe_state()
        wait_for(lambda: abs(servo.read()["angle_rad"]) < 0.003)
        assert servo.exchange({"angle_rad": 5.0})["angle_rad"] < 0.62   # clamped to the limit


# -- faults: typed errors or counted retries within the bound --------------------------------

def test_a_corrupt_reply_is_a_counted_retry_or_a_crc_error() -> None:
    with emulator("v90-modbus", **DRIVE) as emu, \
            device(emu.url or "", map="v90_pti", retries=1) as drive:
        emu.inject("corrupt_replies", n=1)
        drive.read()
        assert drive.stats.errors_by_kind == {"crc": 1} and drive.stats.retries == 1
        emu.inject("corrupt_replies", n=2)
        t0 = time.monotonic()
        with pytest.raises(CrcError):
            drive.read(timeout=0.2)
        assert time.monotonic() - t0 < 0.2 + 0.05
        assert drive.stats.errors_by_kind["crc"] == 3


def test_exception_responses_are_typed_and_busy_is_retried() -> None:
    with emulator("v90-modbus", **DRIVE) as emu, \
            device(emu.url or "", map="v90_pti", retries=1) as drive:
        emu.inject("exception", code=6)
        drive.read()
        assert drive.stats.errors_by_kind == {"busy": 1} and drive.stats.retries == 1
        emu.inject("exception", code=2)
        with pytest.raises(ModbusExceptionError, match="illegal data address") as err:
            drive.read()
        assert err.value.code == 2 and drive.stats.retries == 1   # not retried


def test_silence_is_a_timeout_within_the_exchange_bound() -> None:
    with emulator("sm150-modbus") as emu, \
            device(emu.url or "", map="smsmb", retries=2, reply_margin_s=0.02) as servo:
        emu.inject("silent", duration_s=5.0)
        t0 = time.monotonic()
        with pytest.raises(DeviceTimeoutError):
            servo.exchange({"angle_rad": 0.0}, timeout=0.1)
        assert time.monotonic() - t0 < 0.1 + 0.05   # three attempts, all inside the bound
        assert servo.stats.retries == 2 and servo.stats.timeouts == 3


def test_slow_replies_arrive_late_but_arrive() -> None:
    with emulator("s7-modbus") as emu, device(emu.url or "", map="s7_mb_server") as drive:
        emu.inject("reply_latency", latency_s=0.03)
        t0 = time.monotonic()
        drive.read(timeout=0.5)
        assert time.monotonic() - t0 >= 0.03
        with pytest.raises(DeviceTimeoutError):
            drive.read(timeout=0.02)


def test_a_late_reply_after_a_timeout_does_not_derail_the_next_exchanges() -> None:
    with emulator("v90-modbus", **DRIVE) as emu, \
            device(emu.url or "", map="v90_pti", retries=1) as drive:
        emu.inject("reply_latency", latency_s=0.06)
        with pytest.raises(DeviceTimeoutError):
            drive.exchange({"speed_rad_s": 0.0}, timeout=0.05)
        emu.inject("reply_latency", latency_s=0.0)
        for _ in range(20):   # the late reply arrives meanwhile: discarded, not taken as one
            drive.exchange({"speed_rad_s": 0.0}, timeout=0.5)
        assert drive.read(timeout=0.5)["status_word"] == emu.snapshot()["status_word"]
        assert set(drive.stats.errors_by_kind) <= {"timeout", "stale"}


def test_a_wrong_unit_or_map_fails_at_open_before_any_write() -> None:
    with emulator("v90-modbus", **DRIVE) as emu:
        url = emu.url or ""
        wrong_unit = ModbusDevice.from_url(url.replace("unit=1", "unit=7"), "propeller",
                                           {"map": "v90_pti", "timeout_s": 0.05})
        with pytest.raises(DeviceTimeoutError, match="no device answers at unit 7"):
            wrong_unit.open()
        wrong_map = ModbusDevice.from_url(url, "propeller", {"map": "smsmb", "timeout_s": 0.2})
        with pytest.raises(DeviceConfigError, match="does not fit the device; nothing was"):
            wrong_map.open()
        assert emu.line_counters()["ignored"] >= 1
        assert emu.snapshot()["writes"] == 0


def test_a_passive_open_writes_nothing() -> None:
    """What ``hil probe`` does (the driver's passive_options): read, close, no write."""
    with emulator("sm150-modbus") as emu:
        with device(emu.url or "", map="smsmb", **ModbusDevice.passive_options) as servo:
            assert "voltage_v" in servo.probe()
        assert emu.snapshot()["writes"] == 0 and not emu.snapshot()["torque_on"]
    with emulator("v90-modbus", **DRIVE) as emu:
        with device(emu.url or "", map="v90_pti", **ModbusDevice.passive_options) as drive:
            assert drive.probe()["map"] == "v90_pti"
        assert emu.snapshot()["writes"] == 0


# -- one RS-485 line, two units ---------------------------------------------------------------

def test_two_units_share_one_line_at_30_hz_without_interleaved_frames() -> None:
    """A drive and a servo on one 115200-baud line: 28.4 ms of wire time a tick with the
    spec's silences and turnarounds (docs/modbus.md's table), so 30 Hz (100 Hz before the
    spec's 1.75 ms gap was modelled)."""
    line = EmulatorProcess("modbus-line", "bus", {
        "baud": 115200, "units": {1: {"model": "v90-modbus", **DRIVE},
                                  2: {"model": "sm150-modbus"}}})
    url = line.start()   # in its own process, as a real line's devices
    try:
        # the bound covers a loaded machine's pauses; the median below is the real-time claim
        with device(url, map="v90_pti", timeout_s=0.5) as drive, \
                device(url.replace("unit=1", "unit=2"), map="smsmb", timeout_s=0.5) as servo:
            assert drive.bus is servo.bus    # one bus object for the port
            uses = [u for u in (drive.line_use(), servo.line_use()) if u]
            assert check_lines(uses, 30.0)   # 28.4 ms of the 33.3 ms fit
            wire = line_seconds(uses)
            gap = uses[0].gap.seconds(115200, 10)
            drive.enable()
            before = line.call("line_counters")["requests"]
            requests0 = {1: drive.stats.requests, 2: servo.stats.requests}
            next_t, spans, at = time.monotonic(), [], []
            ticks = 150                        # 5 s at 30 Hz
            with PauseWitness(fifo_priority=79) as witness:
                for tick in range(ticks):
                    next_t += 1.0 / 30.0
                    t0 = time.monotonic()
                    drive.exchange({"speed_rad_s": 50.0})
                    servo.exchange({"angle_rad": 0.2 * (tick % 2)})
                    spans.append(time.monotonic() - t0)
                    at.append(t0)
                    left = next_t - time.monotonic()
                    if left > 0:
                        time.sleep(left)   # the tick's period, not synchronisation
            counters = line.call("line_counters")
            assert counters["collisions"] == 0
            for unit, dev in ((1, drive), (2, servo)):
                assert counters["requests"][unit] - before[unit] == 2 * ticks   # write + read
                assert dev.stats.requests - requests0[unit] == ticks and dev.stats.errors == 0
            # a tick the host paused (the witness, at SCHED_FIFO, saw it) measures the host, not the
            # line: the upper bound is over the others (a suite run on this shared VM saw the
            # median at 1.74x wire time)
            unpaused = sorted(span for start, span in zip(at, spans, strict=True)
                              if not any(p < start + span and p + length > start
                                         for p, length in witness.pauses))
            assert len(unpaused) >= ticks // 2, (len(unpaused), witness.pauses)
            spans.sort()
            # the emulated line pays the wire time, the silences and the turnarounds (the
            # silence before the tick's first request is the idle line between ticks); the
            # emulator's own processing hides inside the turnaround. The upper bound is a
            # ratio (the driver's own cost, a loaded 2-core machine: 1.16x seen in a suite
            # run); benchmarks/bench_modbus.py holds the tight figure (1.05x p50)
            median, median_unpaused = spans[ticks // 2], unpaused[len(unpaused) // 2]
            print(f"shared line: median tick exchange {median * 1e3:.1f} ms "
                  f"({median_unpaused * 1e3:.1f} ms over the {len(unpaused)} ticks no host pause "
                  f"overlapped), wire {wire * 1e3:.1f} ms")
            assert wire - gap <= median, \
                f"median tick exchange {median * 1e3:.1f} ms, wire {wire * 1e3:.1f} ms"
            assert median_unpaused < 1.25 * wire, \
                f"median unpaused exchange {median_unpaused * 1e3:.1f} ms, wire {wire * 1e3:.1f} ms"
    finally:
        line.close()


# -- the map format: the off-by-one cannot pass silently --------------------------------------

@pytest.mark.parametrize(("spec", "message"), [
    ({"register": 100}, "4xxxx form .* 'offset: 100'"),
    ({"register": 40101, "offset": 100}, "exactly one of"),
    ({}, "exactly one of"),
    ({"register": 40101, "type": "word"}, "one of uint16"),
])
def test_a_field_must_name_its_register_unambiguously(spec: dict[str, Any], message: str
                                                      ) -> None:
    raw = {"kind": "drive", "command": {"control_word": {"register": 40100},
                                        "speed_rad_s": spec},
           "status": {"status_word": {"register": 40110}, "speed_rad_s": {"register": 40111}}}
    with pytest.raises(ConfigError, match=message):
        parse_map(raw, "devices.propeller.map")


def test_the_manual_number_and_the_wire_offset_are_the_same_register() -> None:
    a = parse_map({"kind": "drive", "command": {"control_word": {"register": 40100},
                                                "speed_rad_s": {"register": 40101}},
                   "status": {"status_word": {"register": 40110},
                              "speed_rad_s": {"register": 40111}}}, "m")
    assert a.command.start == 99 and a.status.start == 109
    assert shipped("v90_pti").command.field("control_word").offset == 99


def test_a_gap_in_the_command_block_and_overlaps_are_refused() -> None:
    base = {"kind": "drive", "status": {"status_word": {"register": 40110},
                                        "speed_rad_s": {"register": 40111}}}
    with pytest.raises(ConfigError, match="contiguous"):
        parse_map({**base, "command": {"control_word": {"register": 40100},
                                       "speed_rad_s": {"register": 40103}}}, "m")
    with pytest.raises(ConfigError, match="clear of control_word"):
        parse_map({**base, "command": {"control_word": {"register": 40100, "type": "int32"},
                                       "speed_rad_s": {"register": 40101}}}, "m")


def test_urls_and_options_are_checked_without_io() -> None:
    with pytest.raises(ConfigError, match="unknown option 'slave'"):
        ModbusDevice.from_url("modbus+rtu:///dev/ttyUSB0?slave=1", "p", {"map": "v90_pti"})
    with pytest.raises(ConfigError, match="devices.p.map"):
        ModbusDevice.from_url("modbus+tcp://10.0.0.1?unit=1", "p", {})
    with pytest.raises(ConfigError, match="parity"):
        ModbusDevice.from_url("modbus+rtu:///dev/ttyUSB0?parity=X", "p", {"map": "v90_pti"})
    with pytest.raises(ConfigError, match="telegram_monitoring_s"):
        ModbusDevice.from_url("modbus+rtu:///dev/ttyUSB0?unit=1", "p",
                              {"map": "v90_pti", "timeout_s": 0.05,
                               "telegram_monitoring_s": 0.08})


def test_a_line_that_cannot_carry_the_rate_says_the_baud_it_needs() -> None:
    drive = ModbusDevice.from_url("modbus+rtu:///dev/ttyUSB0?baud=19200&unit=1", "propeller",
                                  {"map": "v90_pti"})
    servo = ModbusDevice.from_url("modbus+rtu:///dev/ttyUSB0?baud=19200&unit=2", "rudder",
                                  {"map": "smsmb"})
    uses = [drive.line_use(), servo.line_use()]
    assert uses[0] is not None and uses[1] is not None
    # 38 bytes of 10 bits, t3.5 = 3.5 characters before each of the 4 frames (19200 baud is
    # not above the spec's 19200), the drive's default turnaround after each of 2 requests
    assert uses[0].seconds() == pytest.approx(38 * 10 / 19200 + 4 * 3.5 * 10 / 19200
                                              + 2 * 0.00195)
    with pytest.raises(ConfigError, match=r"propeller and rudder need .* at 19200 baud "
                                          r"\(38400 baud would carry it\)"):
        check_lines([u for u in uses if u], 20.0)
    assert check_lines([uses[0]], 20.0)   # one device alone fits 50 ms


@pytest.mark.parametrize("order", ["big", "little"])
@pytest.mark.parametrize(("rtype", "value"), [("uint16", 1151.0), ("int16", -1234.0),
                                              ("uint32", 70000.0), ("int32", -70000.0),
                                              ("float32", 12.5)])
def test_each_type_round_trips_in_its_word_order(rtype: str, value: float, order: str) -> None:
    regmap = parse_map({"kind": "drive", "command": {
        "control_word": {"offset": 0}, "speed_rad_s": {"offset": 1, "type": rtype,
                                                       "word_order": order}},
        "status": {"status_word": {"offset": 10}, "speed_rad_s": {"offset": 11}}}, "m")
    words = regmap.command.encode({"control_word": 1.0, "speed_rad_s": value})
    assert regmap.command.decode(words)["speed_rad_s"] == value
    if rtype == "float32":   # 12.5 = 0x41480000: high word first unless 'little'
        assert words[1:] == ([0x4148, 0] if order == "big" else [0, 0x4148])


def test_values_saturate_at_their_type_and_nan_is_zero() -> None:
    block = shipped("v90_pti").with_reference(314.16).command
    words = block.encode({"control_word": 1e9, "speed_rad_s": float("nan")})
    assert words == [0xFFFF, 0]
    assert block.decode(block.encode({"speed_rad_s": -1e9}))["speed_rad_s"] == \
        pytest.approx(-32768 * 314.16 / 0x4000)


def test_hil_check_sums_each_serial_line_including_the_feetech_bus() -> None:
    from pathlib import Path

    from hil.config.checks import check_devices
    from hil.config.loader import load_config

    configs = Path(__file__).resolve().parents[1] / "bench_configs"
    lines = check_devices(load_config(configs / "v90modbus_sm150.yaml"))
    assert any("propeller" in line and "wire time per tick at 115200 baud" in line
               for line in lines)
    # the SMS rudder: 31 bytes at 115200 baud, 2.8 ms: too long for 500 Hz
    with pytest.raises(ConfigError, match=r"rudder needs 2\.79 ms .* \(187500 baud would"):
        check_devices(load_config(configs / "v90_sm150.yaml",
                                  ["controller.rate_hz=500"]))
    with pytest.raises(ConfigError, match=r"propeller needs .* at 19200 baud \(57600 baud"):
        check_devices(load_config(configs / "v90modbus_sm150.yaml", [
            "devices.propeller.url=modbus+rtu:///dev/ttyUSB0?baud=19200&unit=1"]))


def test_a_lost_rtu_reply_is_retried_inside_the_exchange_bound() -> None:
    with emulator("sm150-modbus") as emu, \
            device(emu.url or "", map="smsmb", retries=1, timeout_s=0.5,
                   reply_margin_s=0.02) as servo:
        emu.inject("drop_replies", n=1)
        t0 = time.monotonic()
        servo.exchange({"angle_rad": 0.0})   # the attempt waits wire time + 20 ms, then retries
        assert time.monotonic() - t0 < 0.5
        assert servo.stats.retries == 1 and servo.stats.errors_by_kind == {"timeout": 1}
