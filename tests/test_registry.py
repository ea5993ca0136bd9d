"""Backends and emulators are found through the ``hil.devices`` / ``hil.emulators`` entry points,
hil's own and a third party's alike; fakes are registered the way a package registers them
(conftest's ``entry_points`` fixture), never by editing a table. And the device contracts:
what the bench finds by type."""

from __future__ import annotations

import importlib.metadata as metadata
import os
import subprocess
import sys
from pathlib import Path

import pytest
from bench_fakes import ENTRY_POINTS, LagDevice
from conftest import RegisterEntryPoint

from drivers import registry
from drivers.contracts import Drive, EmulatorHandle, Servo
from drivers.emulation import EmulatorProcess
from drivers.faultkinds import Param
from drivers.feetech.driver import SmsServo
from drivers.feetech.emulator import SmsServoEmulator
from drivers.s7.driver import S7Drive
from hil.config.checks import check_devices
from hil.config.faults import check_fault, device_kinds, load_faults, parse_fault
from hil.config.loader import resolve
from hil.errors import BackendNotAvailable, ConfigError

pytestmark = pytest.mark.transport


def _register_fakes(register: RegisterEntryPoint) -> None:
    for group, name, target in ENTRY_POINTS:
        register(group, name, target)


def test_hils_own_backends_and_emulators_are_entry_points_of_the_hil_distribution() -> None:
    for group, names in ((registry.DEVICES_GROUP, ("s7", "feetech")),
                         (registry.EMULATORS_GROUP, ("v90", "sm150"))):
        entries = registry.registered(group)
        for name in names:
            assert entries[name].dist is not None and entries[name].dist.name == "hil"
    assert registry.backend_class("s7") is S7Drive
    assert registry.backend_class("S7") is S7Drive  # the scheme is case-insensitive
    assert registry.emulator_class("sm150") is SmsServoEmulator


def test_a_fake_backend_registered_as_an_entry_point_is_found_by_its_url_scheme(
        entry_points: RegisterEntryPoint) -> None:
    with pytest.raises(ConfigError, match=r"'devices.rudder.url' must be one of feetech, "
                                          r"modbus\+rtu, modbus\+tcp, s7, got 'lag'"):
        registry.open_device("lag://angle_rad", "rudder")
    _register_fakes(entry_points)
    device = registry.open_device("lag://angle_rad?tau=0.05", "rudder")
    assert isinstance(device, LagDevice) and device.signal == "angle_rad"
    with device:
        assert device.exchange({"angle_rad": 0.1}) == {"angle_rad": 0.0}
    # hil check goes through the same door
    config = resolve({"devices": {"rudder": {"url": "lag://angle_rad"}}})
    assert check_devices(config) == ["rudder: LagDevice at lag://angle_rad"]


def test_a_fake_emulator_registered_as_an_entry_point_is_found_by_its_model(
        entry_points: RegisterEntryPoint) -> None:
    _register_fakes(entry_points)
    # the emulator process (started apart) finds it through the same entry point, and hands the
    # registered lag backend its URL
    device = registry.open_device("emu://lagemu", "rudder", {"emulator": {"signal": "angle_rad"}})
    try:
        assert isinstance(device, LagDevice) and device.url == "lag://angle_rad?tau=0.05"
        (process,) = device.owned
        assert isinstance(process, EmulatorProcess) and isinstance(process, EmulatorHandle)
        # the bench learns the emulator's fault kinds from its own declaration ...
        assert device_kinds("lagemu") == {"stick": {"duration_s": Param(float, 0.0, 5.0, 1.0,
                                                                       unit="s")}}
        spec = check_fault(parse_fault("rudder:stick@t=1"), {"rudder": "lagemu"})
        assert spec.params == {"duration_s": 1.0}
        with pytest.raises(ConfigError, match=r"'--fault.duration_s' must be a number in "
                                              r"\[0, 5\], got 9"):
            check_fault(parse_fault("rudder:stick@t=1:duration_s=9"), {"rudder": "lagemu"})
        # ... and the emulator applies it through that declaration
        process.call("inject", "stick", **spec.params)
        process.call("inject", "stick", 0.5)
        assert process.call("injected_faults") == [("stick", {"duration_s": 1.0}),
                                                   ("stick", {"duration_s": 0.5})]
        # its process imported the emulator's modules, not this process's main (pytest's)
        imported = set(process.call("imported"))
        assert {"bench_fakes", "drivers.emulation"} <= imported
        assert not {"pytest", "_pytest"} & imported
    finally:
        device.close()
    assert process.pid is None  # closing the driver stopped its emulator


def test_hil_check_validates_faults_against_a_fake_emulators_kinds(
        entry_points: RegisterEntryPoint) -> None:
    _register_fakes(entry_points)
    with pytest.raises(ConfigError, match=r"one of kill_emulator, stick for rudder"):
        load_faults(["rudder:drop_replies@t=1"], [], {"rudder": "emu://lagemu"})


def test_an_unknown_emulator_model_is_a_config_error_listing_the_known_ones() -> None:
    with pytest.raises(ConfigError, match=r"'devices.rudder.url' must be one of modbus-line, "
                                          r"s7-modbus, sm150, sm150-modbus, v90, v90-modbus, "
                                          r"got 'sm15'"):
        registry.open_device("emu://sm15", "rudder")
    with pytest.raises(ConfigError, match=r"'devices.rudder.url' must be one of .*sm150, "
                                          r"sm150-modbus, v90, v90-modbus"):
        load_faults(["rudder:silent@t=1"], [], {"rudder": "emu://sm15"})


def test_a_backend_whose_package_is_missing_says_what_to_install(
        entry_points: RegisterEntryPoint, tmp_path: Path) -> None:
    # the backend's module is there, a package it imports is not
    (tmp_path / "site" / "hil_ghost_backend.py").write_text("import hil_ghost_dependency\n")
    entry_points("hil.devices", "ghost", "hil_ghost_backend:GhostDrive")
    with pytest.raises(BackendNotAvailable, match=r"^the ghost backend needs the "
                                                  r"'hil_ghost_dependency' package: pip install "
                                                  r"hil_ghost_dependency$"):
        registry.open_device("ghost://10.0.0.1", "propeller")
    # the registering package's own module is gone: reinstall that package
    entry_points("hil.emulators", "phantom", "hil_phantom.emulator:Phantom")
    with pytest.raises(BackendNotAvailable, match=r"^the phantom emulator needs the "
                                                  r"'hil-test-fakes' package: pip install "
                                                  r"hil-test-fakes$"):
        registry.open_device("emu://phantom", "rudder")


def test_an_entry_point_that_is_not_a_backend_is_refused(
        entry_points: RegisterEntryPoint) -> None:
    entry_points("hil.devices", "table", "bench_fakes:ENTRY_POINTS")
    entry_points("hil.emulators", "lagdev", "bench_fakes:LagDevice")
    entry_points("hil.devices", "typo", "bench_fakes:NoSuchClass")
    with pytest.raises(BackendNotAvailable, match="not a drivers.base.Device class"):
        registry.backend_class("table")
    with pytest.raises(BackendNotAvailable, match="not a class with from_options"):
        registry.emulator_class("lagdev")
    with pytest.raises(BackendNotAvailable, match="bench_fakes:NoSuchClass cannot be loaded"):
        registry.backend_class("typo")


def test_the_registry_reads_entry_points_once_until_refreshed(
        entry_points: RegisterEntryPoint) -> None:
    before = registry.registered(registry.DEVICES_GROUP)
    assert registry.registered(registry.DEVICES_GROUP) is before  # cached
    entry_points("hil.devices", "lag", "bench_fakes:LagDevice")  # refreshes
    assert "lag" in registry.registered(registry.DEVICES_GROUP) and "lag" not in before
    names = {e.name for e in metadata.entry_points(group=registry.DEVICES_GROUP)}
    assert set(registry.registered(registry.DEVICES_GROUP)) == names


# -- the contracts ---------------------------------------------------------------------------

def test_the_drivers_declare_their_contracts() -> None:
    assert issubclass(S7Drive, Drive) and not issubclass(S7Drive, Servo)
    assert issubclass(SmsServo, Servo) and not issubclass(SmsServo, Drive)
    assert not issubclass(LagDevice, Drive | Servo)  # a plain device: the bench enables none
    # opening a servo for hil probe leaves its torque alone
    assert SmsServo.passive_options == {"torque_on_open": False}
    assert S7Drive.passive_options == {}


def test_an_emulators_inject_is_checked_against_its_declared_kinds() -> None:
    emulator = SmsServoEmulator.from_options("rudder", {})  # no I/O until start()
    with pytest.raises(ConfigError, match=r"'fault' must be one of drop_replies, .*clear for "
                                          r"sm150, got 'meteor'"):
        emulator.inject("meteor")
    with pytest.raises(ConfigError, match=r"'fault.drop_replies.n' must be an integer in "
                                          r"\[1, 1e\+06\], got 0"):
        emulator.inject("drop_replies", n=0)
    with pytest.raises(ConfigError, match=r"'fault.drop_replies.times' must be a parameter "
                                          r"of drop_replies \(n\)"):
        emulator.inject("drop_replies", times=2)
    with pytest.raises(ConfigError, match=r"'fault.drop_replies.count' must be named n \(the "
                                          r"parameter of drop_replies once called count\)"):
        emulator.inject("drop_replies", count=2)   # the catalogue's old name, named
    with pytest.raises(ConfigError, match=r"'fault.silent' must be at most 1 parameters"):
        emulator.inject("silent", 1.0, 2.0)
    with pytest.raises(ConfigError, match=r"'fault.error_bits.bits' must be one of voltage, "
                                          r"angle_sensor, overheat, overcurrent, overload or "
                                          r"an integer in \[1, 255\], got 'meteor'"):
        emulator.inject("error_bits", "meteor")


MAIN = """
import os, sys
with open(os.environ["HIL_TEST_MAIN_RUNS"], "a") as runs:
    runs.write(__name__ + "\\n")
if __name__ == "__main__":
    from drivers.emulation import EmulatorProcess
    with EmulatorProcess("sm150", "rudder") as emulator:
        print(emulator.url)
"""
"""A program's main script that records each time it is run (as ``__main__``, or again as
``__mp_main__`` in a child that multiprocessing's ``spawn`` started) and starts an emulator."""


@pytest.mark.timeout(30)
def test_an_emulator_s_process_does_not_run_the_program_s_main_script_again(tmp_path: Path
                                                                            ) -> None:
    script, runs = tmp_path / "main.py", tmp_path / "runs.txt"
    script.write_text(MAIN, encoding="utf-8")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=20, env={**os.environ, "HIL_TEST_MAIN_RUNS": str(runs)})
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("/dev/pts/")   # the emulator started and served its pty
    assert runs.read_text().split() == ["__main__"]

