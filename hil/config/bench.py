"""The ``bench:`` section of a config: rates, real-time settings, supervision and safety limits
(the bench's actuators and the devices that drive them are the ``actuators:`` section:
:mod:`hil.config.actuators`).

Every field has a default, so a config needs no ``bench:`` section to run on emulators. The
control rate is ``controller.rate_hz`` (the loader fills :attr:`BenchSettings.control_rate_hz`
from it); the run's length is ``duration_s`` (``hil run --duration`` overrides it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from hil.errors import ConfigError


def _f(default: Any, doc: str, unit: str = "", **limits: Any) -> Any:
    """A field whose metadata documents it for the config validator."""
    return field(default=default, metadata={"doc": doc, "unit": unit, **limits})


@dataclass(frozen=True)
class RealtimeSettings:
    """What the controller, plant and emulator processes ask of the kernel (each refusal is a
    one-line notice, not an error). Only the controller spins; the others sleep or block."""

    controller_fifo_priority: int = _f(
        80, "SCHED_FIFO priority of the controller process (0: normal scheduler)", "",
        min=0, max=99)
    plant_fifo_priority: int = _f(
        60, "SCHED_FIFO priority of the plant process, which sleeps between its steps "
        "(0: normal scheduler)", "", min=0, max=99)
    emulator_fifo_priority: int = _f(
        70, "SCHED_FIFO priority of the threads of each emu:// emulator process, so that an "
        "emulated device answers like hardware with its own CPU (0: normal scheduler)", "",
        min=0, max=99)
    controller_cpu: int | None = _f(
        -1, "CPU the controller process is pinned to (-1: the last CPU; null: not pinned)", "",
        min=-1)
    plant_cpu: int | None = _f(
        None, "CPU the plant process is pinned to (-1: the last CPU; null: not pinned)", "",
        min=-1)
    lock_memory: bool = _f(True, "mlockall() the controller and plant processes")
    spin_us: float = _f(200.0, "the controller sleeps until this long before each deadline, "
                        "then spins", "us", min=0.0, max=5000.0)


@dataclass(frozen=True)
class BenchSettings:
    """Rates, supervision and safety of a real-time bench run (``hil run`` with ``devices:``)."""

    MOVED: ClassVar[Mapping[str, str]] = {"duration_s": "duration_s"}

    control_rate_hz: float = _f(100.0, "rate of the control tick (device exchange, recording): "
                                "controller.rate_hz, which the loader gives here", "Hz",
                                min=1.0, max=2000.0)
    plant_rate_hz: float = _f(500.0, "rate at which the plant process integrates the vehicle",
                              "Hz", min=1.0, max=5000.0)
    device_rates_hz: dict[str, float] = field(default_factory=dict, metadata={
        "doc": "exchange rate per device name (default: every control tick); the control rate "
               "must be a whole multiple of it", "unit": "Hz"})
    acknowledge_faults: bool = _f(
        False, "acknowledge a fault a drive reports at the start (STW1 bit 7) before enabling "
        "it, with an event; off: a drive in fault ends the run before anything moves")
    allocation_priority: tuple[str, str] = field(default=("yaw", "surge"), metadata={
        "doc": "which demand a constrained allocation (any actuator set but the paper's "
               "propeller + rudder) meets first when the actuators cannot meet both: yaw, "
               "surge or surge, yaw (docs/allocation.md)", "unit": ""})
    parallel_exchange: bool = _f(
        True, "exchange with every device but the first in a worker thread of its own while the "
        "first one's exchange runs, so a tick waits for the longest instead of their sum")
    reply_timeout_s: float | None = _f(
        None, "bound on one device exchange (null: the driver's default)", "s", min=1e-4,
        max=10.0)
    device_error_budget_s: float = _f(
        0.25, "how long a device's exchanges may keep failing (the ticks meanwhile use its last "
        "reported value) before the run stops", "s", min=0.0, max=10.0)
    heartbeat_timeout_s: float = _f(
        0.5, "a process whose heartbeat stops this long is declared lost: the plant by the "
        "controller; the controller by the supervisor after 0.5 s more, so that a controller "
        "which resumes names its own stall and what the devices did meanwhile (their own "
        "watchdogs, the PLC's heartbeat supervision or p2040, act first)", "s",
        min=0.01, max=60.0)
    overrun_storm: int = _f(
        20, "this many control overruns within overrun_window_s stop the run", "", min=1)
    overrun_window_s: float = _f(1.0, "window of the overrun-storm count", "s", min=0.01)
    host_pause_witness: bool = _f(
        True, "watch for pauses of the whole host from a small process off the controller's "
        "CPU (events, metrics.json, and the overrun storm below)")
    max_stall_s: float = _f(
        0.25, "with a real device, a stall of the controller process or a pause of the host "
        "longer than this stops the run (no setpoint reached the actuators meanwhile); with "
        "emulated devices only it is reported and the run goes on", "s", min=0.0, max=60.0)
    treat_devices_as_real: bool = _f(
        False, "apply the rules for real devices to emulated ones too (tests, rehearsals): a "
        "host pause then counts towards the overrun storm and max_stall_s stops the run")
    safe_timeout_s: float = _f(
        3.0, "how long the safe sequence waits for the propeller to ramp down and the rudder "
        "to centre", "s", min=0.0, max=60.0)
    start_timeout_s: float = _f(
        30.0, "how long the processes (and emulators) may take to start", "s", min=1.0)
    start_lead_s: float = _f(
        0.2, "how far ahead of the go signal, once every process is ready, the first tick is "
        "due: time for the controller to build its law and enable the drives (a start later "
        "than this is a notice: raise it for a drive slower to enable)", "s", min=0.0,
        max=10.0)
    ring_s: float = _f(10.0, "seconds of tick rows the controller can hand over before the "
                       "recorder must have written them", "s", min=1.0, max=600.0)
    realtime: RealtimeSettings = field(default_factory=RealtimeSettings, metadata={
        "doc": "scheduler, CPU affinity and memory locking"})

    def device_divider(self, name: str) -> int:
        """Exchange device ``name`` every this many control ticks."""
        rate = self.device_rates_hz.get(name)
        if rate is None:
            return 1
        return max(1, round(self.control_rate_hz / rate))


def check_settings(settings: BenchSettings, device_names: list[str]) -> None:
    """Cross-field checks the schema cannot express; ConfigError on ``bench.<key>`` or
    ``devices.<name>``."""
    if sorted(settings.allocation_priority) != ["surge", "yaw"]:
        raise ConfigError("bench.allocation_priority", "the two demands in the order they are "
                          "met, [yaw, surge] or [surge, yaw]", list(settings.allocation_priority))
    for name, rate in settings.device_rates_hz.items():
        key = f"bench.device_rates_hz.{name}"
        if name not in device_names:
            raise ConfigError(key, f"the name of a device ({', '.join(device_names)})", name)
        ratio = settings.control_rate_hz / rate if rate > 0 else 0.0
        if rate <= 0 or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(key, f"a rate that divides the control rate "
                              f"{settings.control_rate_hz:g} Hz", rate)
