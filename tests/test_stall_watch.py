"""The stall watch (hil/realtime/stall.py) on a simulated clock, the host-pause witness's live
record read from another process's view (a real witness process, stopped with SIGSTOP to make
it see a pause), and the drives' fault sentences (drivers/drive_control.py)."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from drivers.modbus.driver import ModbusDrive
from drivers.s7.driver import S7Drive
from hil.realtime.shm import SeqlockBlock
from hil.realtime.stall import Stall, StallWatch
from hil.realtime.witness import PAUSE_RECORD, RECENT, HostPauses, PauseWitness

pytestmark = [pytest.mark.unit, pytest.mark.timeout(30),
              pytest.mark.realtime]  # stalls measured against the clock


class FakeTime:
    def __init__(self) -> None:
        self.now = 100.0

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


def test_a_late_wake_beyond_the_threshold_is_a_stall_and_an_on_time_one_is_not() -> None:
    fake = FakeTime()
    watch = StallWatch(period_s=0.01, threshold_s=0.05, clock=fake.clock, sleep=fake.sleep)
    previous = watch.watch_once(fake.now)          # on time
    fake.now += 0.049                              # late, but within the threshold
    previous = watch.watch_once(previous)
    assert watch.count == 0 and watch.stalls == []
    start = previous
    fake.now += 0.5                                # the process did not run for 0.5 s
    watch.watch_once(previous)
    assert watch.count == 1
    [stall] = watch.since(0)
    assert stall == Stall(start, pytest.approx(0.51))
    assert stall.end == pytest.approx(start + 0.51)
    assert watch.since(1) == []


def test_poll_sees_a_stall_the_thread_has_not_yet_woken_from_and_it_is_counted_once() -> None:
    fake = FakeTime()
    watch = StallWatch(period_s=0.01, threshold_s=0.05, clock=fake.clock, sleep=fake.sleep)
    watch.last_wake = fake.now
    fake.now += 0.03
    assert watch.poll() == 0                       # 30 ms since the thread woke: nothing
    fake.now += 0.47
    assert watch.poll() == 1                       # 0.5 s: the caller ran first after it
    # the thread then wakes from the same sleep: the same stall, lengthened, not a second
    fake.now += 0.02
    watch._record(watch.last_wake, fake.now)  # noqa: SLF001 - the thread's own record
    assert watch.count == 1 and watch.stalls[0].length_s == pytest.approx(0.52)


def test_a_host_pause_accounts_for_a_stall_only_when_it_covers_all_but_less_than_a_stall(
        ) -> None:
    """A 0.5 s SIGSTOP of the controller with a 10 ms hiccup of the host inside it is the
    controller's stall; a 0.4 s host pause seen as a 0.42 s stall is the host's."""
    assert not Stall(10.0, 0.5).explained_by(0.01, threshold_s=0.05)
    assert Stall(10.0, 0.42).explained_by(0.40, threshold_s=0.05)
    assert Stall(10.0, 0.45).explained_by(0.40, threshold_s=0.05)      # the edge: 0.05 left
    assert not Stall(10.0, 0.4501).explained_by(0.40, threshold_s=0.05)


def test_a_thread_blocked_on_io_is_not_a_stall_of_the_process() -> None:
    with StallWatch(period_s=0.01, threshold_s=0.05) as watch:
        done = threading.Event()
        done.wait(0.3)    # this thread waits, as on a device; the watch goes on waking
        polled = watch.poll()
    assert polled == 0 and watch.count == 0


def test_stall_watch_refuses_a_zero_period() -> None:
    with pytest.raises(ValueError, match="period_s and threshold_s must be > 0"):
        StallWatch(period_s=0.0)


def test_the_witness_publishes_a_pause_of_its_own_process_as_it_happens() -> None:
    block = SeqlockBlock.create(PAUSE_RECORD)
    try:
        with PauseWitness(publish=block.name) as witness:
            reader = HostPauses(block.name)
            try:
                assert witness.pid is not None
                before = time.monotonic()
                os.kill(witness.pid, signal.SIGSTOP)
                time.sleep(0.2)   # the length of the pause itself
                os.kill(witness.pid, signal.SIGCONT)
                deadline = time.monotonic() + 5.0
                # until the stop's pause is published: a few-ms hiccup of the host before the
                # stop may have been published already (count 1, longest 3 ms)
                while reader.read()[2] < 0.19 and time.monotonic() < deadline:
                    time.sleep(0.01)   # polling the record, with a deadline
                count, total, longest, recent = reader.read()
                assert count >= 1 and longest >= 0.19 and total >= longest
                hit = reader.overlapping(before, time.monotonic())
                assert hit is not None and hit[1] == longest
                assert reader.overlapping(before - 10.0, before - 9.0) is None
            finally:
                reader.close()
        assert max(length for _, length in witness.pauses) == pytest.approx(longest)
    finally:
        block.close()


def test_the_published_record_keeps_the_latest_pauses_in_order() -> None:
    block = SeqlockBlock.create(PAUSE_RECORD)
    try:
        reader = HostPauses(block.name)
        values = [0.0] * len(PAUSE_RECORD)
        n = RECENT + 3
        values[0], values[1], values[2] = n, sum(range(n)) * 0.001, (n - 1) * 0.001
        for k in range(n):                 # written as the witness writes pause k
            place = 3 + 2 * (k % RECENT)
            values[place], values[place + 1] = 10.0 + k, k * 0.001
        block.write(values)
        count, _, longest, recent = reader.read()
        assert count == n and longest == pytest.approx((n - 1) * 0.001)
        assert [start for start, _ in recent] == [10.0 + k for k in range(3, n)]
        reader.close()
    finally:
        block.close()


def test_a_drive_fault_is_named_by_its_number_where_the_link_reads_one() -> None:
    drive = S7Drive.from_url("s7://127.0.0.1:1102?rack=0&slot=1", "propeller", {})
    text = drive.describe_fault({"status_word": 0xFA38, "fault": 1.0, "fault_code": 1910.0})
    assert text.startswith("fault F01910 (setpoint timeout, telegram monitoring")
    assert "ZSW1 0xFA38: bit 3 fault present" in text
    assert drive.describe_fault({"status_word": 0x0238, "fault_code": 0.0}).startswith(
        "fault (no fault code)")
    assert drive.describe_fault({"status_word": 0x0238, "fault_code": 7901.0}).startswith(
        "fault F07901 (motor overspeed)")


def test_a_map_without_a_fault_number_says_so_and_infers_f01910_only_past_p2040() -> None:
    url = "modbus+rtu:///dev/null?baud=115200&unit=1"
    pti = ModbusDrive.from_url(url, "propeller", {"map": "v90_pti",
                                                  "telegram_monitoring_s": 0.3})
    reply = {"status_word": float(0xFB38), "fault": 1.0}
    plain = pti.describe_fault(reply)
    assert "the v90_pti map has no fault number register" in plain
    assert "F01910" not in plain and "fault code 0" not in plain
    assert "F01910" not in pti.describe_fault(reply, silent_for_s=0.2)
    inferred = pti.describe_fault(reply, silent_for_s=0.51)
    assert ("no telegram reached it for 0.51 s, longer than its telegram monitoring "
            "(p2040 = 0.3 s), which raises F01910") in inferred
    unknown = ModbusDrive.from_url(url, "propeller", {"map": "v90_pti"})
    assert "F01910" not in unknown.describe_fault(reply, silent_for_s=5.0)
    mb = ModbusDrive.from_url("modbus+tcp://127.0.0.1:5020?unit=1", "propeller",
                              {"map": "s7_mb_server"})
    assert mb.describe_fault({**reply, "fault_code": 1910.0}).startswith("fault F01910")
