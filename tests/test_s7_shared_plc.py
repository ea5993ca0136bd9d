"""Two SINAMICS V90 drives behind one S7-1200, over the real transport: two production S7Drive
drivers (python-snap7 clients on loopback TCP) against one soft-PLC (one real emulator process,
``emu://v90?plc=NAME``), each drive with its own DB pair, PLC-program instance and V90 model.
The drives run independently, a heartbeat stop of one stops only that one, closing one driver
leaves the other running and closing both leaves nothing behind; a device whose tags overlap
another's, or whose PLC options differ, is refused naming both."""

from __future__ import annotations

import os
import signal
import socket
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
import yaml

from drivers.base import Device
from drivers.emulation import EmulatorProcess, EmulatorShare, shared_emulators
from drivers.models import profidrive as pd
from drivers.models.plc_tags import default_tags
from drivers.registry import check_shared, device_options, open_device
from drivers.s7.driver import S7Drive
from drivers.s7.emulator import V90Emulator, V90EmulatorOptions
from hil.errors import ConfigError

pytestmark = [pytest.mark.transport, pytest.mark.timeout(90)]

URL = "emu://v90?plc=stern"


def tags(command_db: int, status_db: int) -> dict[str, Any]:
    """The bench's tag map (docs/s7_v90.md) in DB ``command_db`` / ``status_db``."""
    return default_tags(command_db, status_db)


def section(command_db: int, status_db: int, **emulator: Any) -> dict[str, Any]:
    """A ``devices.NAME`` mapping of one drive on the shared PLC."""
    return {"url": URL, "tags": tags(command_db, status_db), "timeout_s": 1.0,
            "heartbeat": {"timeout_s": 0.4},
            "emulator": {"ramp_up_s": 0.2, "ramp_down_s": 0.2, **emulator}}


PORT = section(10, 11)
STARBOARD = section(12, 13, speed_time_constant_s=0.02)


def handle(device: Device) -> EmulatorShare:
    """The device's share of the emulator process (what fault injection and the bench use)."""
    shares = [r for r in device.owned if isinstance(r, EmulatorProcess)]
    assert len(shares) == 1 and isinstance(shares[0], EmulatorShare), device.owned
    return shares[0]


def until(what: Callable[[], Any], timeout: float, step: Callable[[], None] | None = None
          ) -> Any:
    """Poll ``what()`` (after ``step()``, a tick of the drives) until truthy, within a deadline."""
    deadline = time.monotonic() + timeout
    while True:
        if step is not None:
            step()
        value = what()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(0.005)   # pacing the ticks


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.fixture
def build() -> Iterator[Callable[..., dict[str, Device]]]:
    """Build devices as the bench does (open_device from a thread pool, all at once); every
    driver built is closed at the end."""
    built: list[Device] = []

    def make(**sections: dict[str, Any]) -> dict[str, Device]:
        with ThreadPoolExecutor(max_workers=len(sections)) as pool:
            futures = {name: pool.submit(open_device, s["url"], name, s)
                       for name, s in sections.items()}
        devices = {}
        errors = []
        for name, future in futures.items():
            if future.exception() is None:
                devices[name] = future.result()
                built.append(devices[name])
            else:
                errors.append(future.exception())
        if errors:
            raise errors[0]  # type: ignore[misc]
        return devices

    yield make
    for device in built:
        device.close()
    assert shared_emulators() == {}


def enabled(build: Callable[..., dict[str, Device]]) -> dict[str, Device]:
    """Port and starboard built together, opened and enabled (at zero speed)."""
    devices = build(port=PORT, starboard=STARBOARD)
    for device in devices.values():
        device.open()
    for device in devices.values():
        assert isinstance(device, S7Drive)
        device.enable(timeout=3.0)
    return devices


def run(devices: Mapping[str, Device], speeds: dict[str, float]) -> Callable[[], None]:
    """One tick of each named drive at its speed."""
    def tick() -> None:
        for name, speed in speeds.items():
            devices[name].exchange({"speed_rad_s": speed})
    return tick


def test_two_drives_on_one_soft_plc_run_at_their_own_speeds(build: Any) -> None:
    devices = build(port=PORT, starboard=STARBOARD)
    port, starboard = devices["port"], devices["starboard"]
    assert isinstance(port, S7Drive) and isinstance(starboard, S7Drive)
    assert handle(port).pid == handle(starboard).pid is not None   # one process
    assert port.url == starboard.url                              # one S7 server
    assert {k: sorted(v) for k, v in shared_emulators().items()} == {
        ("v90", "stern"): ["port", "starboard"]}   # in the order they joined (chance)
    for device in devices.values():
        device.open()
    port.enable(timeout=3.0)
    starboard.enable(timeout=3.0)
    tick = run(devices, {"port": 60.0, "starboard": -120.0})
    fb: dict[str, dict[str, float]] = {}

    def both_there() -> bool:
        # the feedback, and each drive's own model seen through each device's share of the
        # one emulator, read while the drives are still ticking: a pause of the test process
        # longer than the heartbeat timeout after the last tick lets the PLC drop the link
        fb["port"] = port.read()
        fb["starboard"] = starboard.read()
        fb["models"] = {"port": handle(port).call("shaft_speed_rad_s"),
                        "starboard": handle(starboard).call("shaft_speed_rad_s")}
        return (abs(fb["port"]["speed_rad_s"] - 60.0) < 1.0
                and abs(fb["starboard"]["speed_rad_s"] + 120.0) < 1.0
                and abs(fb["models"]["port"] - 60.0) < 1.0
                and abs(fb["models"]["starboard"] + 120.0) < 1.0)

    assert until(both_there, 5.0, tick), fb
    assert fb["port"]["operation_enabled"] == fb["starboard"]["operation_enabled"] == 1.0
    assert sorted(handle(port).call("drives")) == ["port", "starboard"]
    # each driver wrote its setpoint into its own command DB (REAL at DBD4)
    for db, speed in ((10, 60.0), (12, -120.0)):
        assert struct.unpack_from(">f", handle(port).call("db_bytes", db), 4)[0] == speed


def test_a_heartbeat_stop_of_one_drive_stops_only_that_drive(build: Any) -> None:
    devices = enabled(build)
    port, starboard = devices["port"], devices["starboard"]
    both = run(devices, {"port": 50.0, "starboard": 80.0})
    assert until(lambda: abs(starboard.read()["speed_rad_s"] - 80.0) < 1.0
                 and abs(port.read()["speed_rad_s"] - 50.0) < 1.0, 5.0, both)
    # the PC stops beating on port's link only: port's PLC program drops it (F01910)
    only_starboard = run(devices, {"starboard": 80.0})
    snap = until(lambda: (s := handle(port).call("snapshot"))["link_lost"] and s, 3.0,
                 only_starboard)
    assert snap and snap["state"] == "fault" and snap["fault_code"] == 1910, snap
    other = handle(starboard).call("snapshot")
    assert other["state"] == "operation_enabled" and not other["link_lost"], other
    assert starboard.exchange({"speed_rad_s": 80.0})["speed_rad_s"] == pytest.approx(80.0,
                                                                                   abs=1.0)


def test_closing_one_driver_leaves_the_other_running_and_the_last_stops_the_process(
        build: Any) -> None:
    devices = enabled(build)
    port, starboard = devices["port"], devices["starboard"]
    share, port_share = handle(starboard), handle(port)
    pid = share.pid
    assert pid is not None
    plc_port = int(str(starboard.url).rsplit(":", 1)[1].split("?")[0])
    tick = run(devices, {"starboard": 100.0})
    assert until(lambda: abs(starboard.read()["speed_rad_s"] - 100.0) < 1.0, 5.0, tick)
    port.close()
    assert port.owned == () and port_share.pid is None and pid_alive(pid)
    # starboard runs on at its speed for twice the heartbeat timeout (0.4 s)
    worst, t_end = 0.0, time.monotonic() + 0.8
    while time.monotonic() < t_end:
        tick()
        worst = max(worst, abs(starboard.read()["speed_rad_s"] - 100.0))
        time.sleep(0.005)   # pacing the ticks
    assert worst < 1.0
    assert share.call("state") == "operation_enabled"
    assert sorted(shared_emulators()[("v90", "stern")]) == ["port", "starboard"]  # DBs stay
    starboard.close()
    assert share.pid is None and not pid_alive(pid)    # reaped: no process left
    assert shared_emulators() == {}
    with socket.socket() as sock:   # and its port is free again
        sock.bind(("127.0.0.1", plc_port))


def test_a_drive_fault_hits_one_drive_and_a_cpu_stop_both(build: Any) -> None:
    devices = enabled(build)
    port, starboard = devices["port"], devices["starboard"]
    tick = run(devices, {"port": 0.0, "starboard": 0.0})
    handle(port).call("inject", "drive_fault", code=7900)
    assert until(lambda: port.read()["fault_code"] == 7900, 2.0, tick)
    assert handle(starboard).call("state") == "operation_enabled"
    handle(starboard).call("inject", "cpu_stop")   # the PLC's: it stops both drives
    states = until(lambda: (s := [handle(d).call("snapshot") for d in (port, starboard)])
                   and not any(x["cpu_running"] for x in s) and s, 2.0)
    assert states and [s["state"] for s in states] == ["fault", "fault"], states
    assert [s["fault_code"] for s in states] == [7900, 1910]   # port's first fault stays
    handle(starboard).call("inject", "clear")   # a PLC fault ends through either device
    assert until(lambda: all(handle(d).call("snapshot")["cpu_running"]
                             for d in (port, starboard)), 2.0)


def test_tags_overlapping_another_drive_s_are_refused_naming_both(build: Any) -> None:
    clash = section(12, 11)   # its status block is port's
    with pytest.raises(ConfigError, match=r"'devices.starboard.tags' must be clear of "
                       r"devices.port.tags on the same PLC .*DB11.DBB0..19"):
        check_shared({"port": (URL, device_options("port", URL, PORT).emulator),
                      "starboard": (URL, device_options("starboard", URL, clash).emulator)})
    devices = build(port=PORT)
    with pytest.raises(ConfigError, match=r"devices.starboard.tags' must be clear of "
                       r"devices.port.tags"):
        build(starboard=clash)
    assert shared_emulators() == {("v90", "stern"): ["port"]}   # port is not disturbed
    devices["port"].open()
    devices["port"].enable(timeout=3.0)


def test_plc_options_that_differ_are_refused_naming_both_devices(build: Any) -> None:
    slow = section(12, 13, scan_ms=5.0)
    message = (r"'devices.starboard.emulator.scan_ms' must be 2.0 like "
               r"devices.port.emulator.scan_ms \(the devices of one soft-PLC share its port, "
               r"host, scan_ms\), got 5.0")
    with pytest.raises(ConfigError, match=message):
        check_shared({"port": (URL, device_options("port", URL, PORT).emulator),
                      "starboard": (URL, device_options("starboard", URL, slow).emulator)})
    with pytest.raises(ConfigError, match=message):
        _sequential(build, PORT, slow)


def _sequential(build: Any, first: dict[str, Any], second: dict[str, Any]) -> None:
    """Port first, then starboard (which of two concurrent devices joins second is chance)."""
    build(port=first)
    build(starboard=second)


def test_a_shared_plc_device_is_checked_without_io_and_a_wrong_url_option_refused() -> None:
    checked = device_options("starboard", URL, STARBOARD)
    assert checked.backend == "s7" and checked.driver_url.startswith("s7://127.0.0.1:")
    assert isinstance(checked.emulator, V90EmulatorOptions)
    assert checked.emulator.tags.command["pc_heartbeat"].db == 12
    with pytest.raises(ConfigError, match=r"'devices.p.url' must be emu://v90\?plc=NAME"):
        device_options("p", "emu://v90?pcl=stern", {})
    with pytest.raises(ConfigError, match=r"'devices.p.url' must be emu://v90\?plc=NAME"):
        device_options("p", "emu://v90?plc=", {})
    with pytest.raises(ConfigError, match=r"'devices.r.url' must be emu://sm150 without "
                       r"options"):
        device_options("r", "emu://sm150?plc=stern", {})
    check_shared({"port": (URL, device_options("port", URL, PORT).emulator),
                  "starboard": (URL, checked.emulator),
                  "alone": ("emu://v90", device_options("alone", "emu://v90", {}).emulator)})


def test_two_s7_drivers_with_one_url_and_their_own_tags_share_one_plc_as_on_the_bench(
        ) -> None:
    """The real bench's form: two devices with the same s7:// URL and a DB pair each."""
    plc = V90Emulator.from_options("port", {"tags": tags(10, 11), "ramp_up_s": 0.0})
    plc.join("starboard", {"tags": tags(12, 13), "ramp_up_s": 0.0})
    url = plc.start()
    drives = [S7Drive.from_url(url, name, {"tags": tags(c, s), "timeout_s": 1.0})
              for name, c, s in (("port", 10, 11), ("starboard", 12, 13))]
    try:
        for drive in drives:
            drive.open()
            drive.enable(timeout=3.0)
        devices = {"port": drives[0], "starboard": drives[1]}
        tick = run(devices, {"port": 30.0, "starboard": 90.0})
        assert until(lambda: abs(drives[0].read()["speed_rad_s"] - 30.0) < 1.0
                     and abs(drives[1].read()["speed_rad_s"] - 90.0) < 1.0, 5.0, tick)
        assert plc.member("starboard", "state") == "operation_enabled"
    finally:
        for drive in drives:
            drive.close()
        plc.close()


def test_hil_emulate_serves_devices_naming_one_plc_with_one_soft_plc(tmp_path: Path) -> None:
    config = tmp_path / "twin.yaml"
    config.write_text(yaml.safe_dump({
        "actuators": [{"name": "port", "kind": "propeller"},
                      {"name": "starboard", "kind": "propeller"}],
        "devices": {"port": PORT, "starboard": STARBOARD}}))
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "emulate", str(config)],
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert proc.stdout is not None
        lines = [proc.stdout.readline().strip() for _ in range(2)]
        urls = dict(line.split(": ", 1) for line in lines)
        assert urls["starboard"] == f"{urls['port']} (shared with port, starboard)", lines
        drives = [S7Drive.from_url(urls["port"], name, {"tags": tags(c, s), "timeout_s": 1.0})
                  for name, c, s in (("port", 10, 11), ("starboard", 12, 13))]
        try:
            for drive in drives:
                drive.open()   # each finds its DB pair and its own PLC heartbeat running
                assert int(drive.read()["status_word"]) & pd.ZSW1_SWITCHING_ON_INHIBITED
        finally:
            for drive in drives:
                drive.close()
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr


def test_four_drives_built_and_closed_at_once_share_one_process_and_leave_none() -> None:
    """The sharing is thread-safe: four devices built together get one process; closed
    together from four threads, the last close stops it (the leak check sees no child)."""
    # eight connections at once to one soft-PLC (each driver's reachability probe, then its
    # client), whose server (python-snap7's) listens with a backlog of 5: under load its accept
    # thread lags, the kernel drops a SYN and TCP sends it again after 1 s, the default bound
    sections = {f"d{i}": section(10 + 2 * i, 11 + 2 * i) | {"reconnect": {
        "connect_timeout_s": 3.0}} for i in range(4)}
    with ThreadPoolExecutor(max_workers=4) as pool:
        devices = list(pool.map(lambda item: open_device(URL, item[0], item[1]),
                                sections.items()))
    try:
        pids = {handle(device).pid for device in devices}
        assert len(pids) == 1
        pid = pids.pop()
        assert pid is not None
        assert sorted(shared_emulators()[("v90", "stern")]) == list(sections)
        with ThreadPoolExecutor(max_workers=4) as pool:
            list(pool.map(lambda device: device.open(), devices))
    finally:
        with ThreadPoolExecutor(max_workers=4) as pool:
            list(pool.map(lambda device: device.close(), devices))
    assert shared_emulators() == {}
    assert not pid_alive(pid)
