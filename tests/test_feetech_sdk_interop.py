"""The vendor's own SDK (``scservo_sdk``) takes the emulator for a servo, over a real pty."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

pytestmark = pytest.mark.transport

scs = pytest.importorskip("scservo_sdk")

from drivers.feetech.emulator import SmsServoEmulator  # noqa: E402
from drivers.feetech.memory import REGISTERS  # noqa: E402

Sdk = tuple[SmsServoEmulator, Any, Any]


SDK_LATENCY_TIMER_MS = 100
"""The SDK waits twice its USB adapter's latency timer (16 ms) plus the frame for a reply, then
parses what came: an emulator thread that a loaded machine (the suite's parallel workers on
2 cores) kept from the CPU for 35 ms gave it a partial reply, and an IndexError inside the SDK.
The SDK's own setting for a slow adapter, so the tests check the protocol, not the load."""


@pytest.fixture
def sdk(monkeypatch: pytest.MonkeyPatch) -> Iterator[Sdk]:
    monkeypatch.setattr(scs.port_handler, "LATENCY_TIMER", SDK_LATENCY_TIMER_MS)
    emulator = SmsServoEmulator.from_options("rudder", {"id": 3, "model_number": 0x0C09,
                                                        "slew_rate_rad_s": 8.0,
                                                        "acceleration_rad_s2": 5000.0})
    url = emulator.start()
    port = scs.PortHandler(url.split("?", 1)[0])
    handler = scs.PacketHandler(0)  # little-endian, for the whole process (SDK global)
    try:
        assert port.openPort() and port.setBaudRate(115200)
        yield emulator, port, handler
    finally:
        if port.ser is not None:
            port.closePort()
        emulator.close()


def test_sdk_ping_and_documented_values(sdk: Sdk) -> None:
    emulator, port, ph = sdk
    model, result, error = ph.ping(port, 3)
    assert (result, error, model) == (scs.COMM_SUCCESS, 0, 0x0C09)
    for name in ("id", "baud_index", "response_level", "max_angle_limit", "lock",
                 "present_position", "present_voltage"):
        reg = REGISTERS[name]
        read = ph.read1ByteTxRx if reg.size == 1 else ph.read2ByteTxRx
        value, result, error = read(port, 3, reg.address)
        assert result == scs.COMM_SUCCESS and error == 0
        assert value == emulator.register(name), name
    assert emulator.register("id") == 3 and emulator.register("max_angle_limit") == 4095
    _, result, _ = ph.ping(port, 4)
    assert result == scs.COMM_RX_TIMEOUT  # nobody else on the bus


def test_sdk_write_moves_the_servo(sdk: Sdk) -> None:
    emulator, port, ph = sdk
    assert ph.write1ByteTxRx(port, 3, 40, 1) == (scs.COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 3, 42, 2548) == (scs.COMM_SUCCESS, 0)
    assert emulator.register("goal_position") == 2548
    deadline = time.monotonic() + 5.0
    position = None
    while position != 2548 and time.monotonic() < deadline:
        value, result, _ = ph.read2ByteTxRx(port, 3, 56)
        # the SDK's 34 ms wall-clock timeout can expire while this VM is paused: poll on
        if result == scs.COMM_SUCCESS:
            position = value
    assert position == 2548


# the vendor's read_write example for SMS/STS servos (SCServo_Python), as it is written:
# goal acceleration and speed, then per goal a write of the goal position and reads of present
# position + speed until within its moving threshold; no torque write anywhere
ADDR_STS_GOAL_ACC, ADDR_STS_GOAL_POSITION, ADDR_STS_GOAL_SPEED = 41, 42, 46
ADDR_STS_PRESENT_POSITION, ADDR_TORQUE_ENABLE, ADDR_MOVING = 56, 40, 66
SCS_MOVING_STATUS_THRESHOLD = 20


def _present(ph: Any, port: Any) -> int | None:
    """Present position by the example's read4ByteTxRx (position low word, speed high word);
    None when the SDK's 34 ms wall-clock timeout expired (this VM can pause that long)."""
    value, result, error = ph.read4ByteTxRx(port, 3, ADDR_STS_PRESENT_POSITION)
    return int(scs.SCS_LOWORD(value)) if result == scs.COMM_SUCCESS and error == 0 else None


def test_the_vendor_example_moves_the_servo_from_power_on(sdk: Sdk) -> None:
    emulator, port, ph = sdk
    assert emulator.torque_enabled  # an STS/SMS servo powers up with torque on
    assert ph.write1ByteTxRx(port, 3, ADDR_STS_GOAL_ACC, 0) == (scs.COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 3, ADDR_STS_GOAL_SPEED, 0) == (scs.COMM_SUCCESS, 0)
    for goal in (1500, 2600):
        assert ph.write2ByteTxRx(port, 3, ADDR_STS_GOAL_POSITION, goal) == (scs.COMM_SUCCESS, 0)
        deadline = time.monotonic() + 5.0
        position = _present(ph, port)
        while (position is None or abs(goal - position) > SCS_MOVING_STATUS_THRESHOLD) and (
                time.monotonic() < deadline):
            position = _present(ph, port)
        assert position is not None and abs(goal - position) <= SCS_MOVING_STATUS_THRESHOLD


def test_torque_off_frees_the_shaft_and_a_goal_write_does_not_move_it(sdk: Sdk) -> None:
    emulator, port, ph = sdk
    start = emulator.register("present_position")
    assert ph.write1ByteTxRx(port, 3, ADDR_TORQUE_ENABLE, 0) == (scs.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 3, ADDR_TORQUE_ENABLE)[:2] == (0, scs.COMM_SUCCESS)
    assert ph.write2ByteTxRx(port, 3, ADDR_STS_GOAL_POSITION, start + 600) == (
        scs.COMM_SUCCESS, 0)
    assert emulator.register("goal_position") == start + 600  # the write was taken...
    # ... and nothing moves: watched for 0.5 s, at 8 rad/s the goal is ~0.46 rad (0.06 s) away
    deadline = time.monotonic() + 0.5
    seen: set[int] = set()
    while time.monotonic() < deadline:
        position = _present(ph, port)
        if position is not None:
            seen.add(position)
        moving, result, _ = ph.read1ByteTxRx(port, 3, ADDR_MOVING)
        assert result != scs.COMM_SUCCESS or moving == 0
    assert seen == {start}
    # torque back on: it goes to the goal it was given
    assert ph.write1ByteTxRx(port, 3, ADDR_TORQUE_ENABLE, 1) == (scs.COMM_SUCCESS, 0)
    deadline = time.monotonic() + 5.0
    position = _present(ph, port)
    while position != start + 600 and time.monotonic() < deadline:  # settles on the goal
        position = _present(ph, port)
    assert position == start + 600


def test_sdk_sync_read_and_sync_write(sdk: Sdk) -> None:
    emulator, port, ph = sdk
    # torque off: the goal below is taken but the shaft stays, so present position is still
    assert ph.write1ByteTxRx(port, 3, ADDR_TORQUE_ENABLE, 0) == (scs.COMM_SUCCESS, 0)
    writer = scs.GroupSyncWrite(port, ph, 42, 2)
    assert writer.addParam(3, [0x10, 0x07])  # 1808 little-endian
    assert writer.txPacket() == scs.COMM_SUCCESS
    reader = scs.GroupSyncRead(port, ph, 42, 2)
    assert reader.addParam(3)
    assert reader.txRxPacket() == scs.COMM_SUCCESS
    assert reader.getData(3, 42, 2) == 1808 == emulator.register("goal_position")
    reader = scs.GroupSyncRead(port, ph, 56, 6)
    reader.addParam(3)
    assert reader.txRxPacket() == scs.COMM_SUCCESS
    assert reader.getData(3, 56, 2) == emulator.register("present_position")


def test_sdk_reg_write_waits_for_action(sdk: Sdk) -> None:
    emulator, port, ph = sdk
    assert ph.regWriteTxRx(port, 3, 42, 2, [0x00, 0x09]) == (scs.COMM_SUCCESS, 0)
    assert emulator.register("goal_position") == 2048
    ph.action(port, scs.BROADCAST_ID)
    for _ in range(100):  # the broadcast ACTION has no reply: poll its effect
        if emulator.register("goal_position") == 0x0900:
            break
        ph.ping(port, 3)
    assert emulator.register("goal_position") == 0x0900


def test_sdk_sees_eeprom_lock_and_response_level(sdk: Sdk
                                                 ) -> None:
    emulator, port, ph = sdk
    # locked (factory): an EEPROM write takes effect but is lost at restart
    assert ph.write2ByteTxRx(port, 3, 11, 3000) == (scs.COMM_SUCCESS, 0)
    assert emulator.register("max_angle_limit") == 3000
    _restart(ph, port, 3)
    assert emulator.register("max_angle_limit") == 4095
    # unlocked: kept
    ph.write1ByteTxRx(port, 3, 55, 0)
    ph.write2ByteTxRx(port, 3, 11, 3000)
    _restart(ph, port, 3)
    assert emulator.register("max_angle_limit") == 3000
    # response level 0: writes are silent, reads still answer
    ph.write1ByteTxRx(port, 3, 8, 0)
    result, _ = ph.write1ByteTxRx(port, 3, 41, 10)
    assert result == scs.COMM_RX_TIMEOUT and emulator.register("acceleration") == 10
    assert ph.read1ByteTxRx(port, 3, 41)[1] == scs.COMM_SUCCESS


def _restart(ph: Any, port: Any, servo_id: int) -> None:
    """RESTART (0x08) through the SDK's generic transaction, which waits for the status."""
    _, result, _ = ph.txRxPacket(port, [0xFF, 0xFF, servo_id, 2, 0x08, 0])
    assert result == scs.COMM_SUCCESS


def test_sdk_and_driver_agree_on_the_same_emulator(sdk: Sdk) -> None:
    """The driver commands, the SDK reads the goal; the SDK commands, the driver reads it."""
    from drivers.feetech.driver import SmsServo
    from drivers.feetech.memory import RAD_PER_COUNT

    emulator, port, ph = sdk
    assert emulator.url is not None
    with SmsServo.from_url(emulator.url, "rudder", {"limits": {"rate_rad_s": 50.0},
                                                    "timeout_margin_s": 0.05}) as driver:
        deadline = time.monotonic() + 3.0
        while abs(driver.exchange({"angle_rad": 0.3})["angle_rad"] - 0.3) > RAD_PER_COUNT:
            assert time.monotonic() < deadline
        goal, result, _ = ph.read2ByteTxRx(port, 3, 42)
        assert result == scs.COMM_SUCCESS and goal == 2048 + round(0.3 / RAD_PER_COUNT)
        driver.torque_enable(False)
        torque, result, _ = ph.read1ByteTxRx(port, 3, 40)
        assert result == scs.COMM_SUCCESS and torque == 0
        assert ph.write1ByteTxRx(port, 3, 40, 1) == (scs.COMM_SUCCESS, 0)
        assert ph.write2ByteTxRx(port, 3, 42, 2048 - 200) == (scs.COMM_SUCCESS, 0)
        deadline = time.monotonic() + 3.0
        while abs(driver.read()["angle_rad"] + 200 * RAD_PER_COUNT) > RAD_PER_COUNT:
            assert time.monotonic() < deadline
