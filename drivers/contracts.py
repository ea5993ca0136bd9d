"""What the bench may ask of a device beyond :class:`drivers.base.Device`, as types.

Every device exchanges named signals through :meth:`Device.exchange`, the one door for setpoints
(limits, timeouts, statistics and error wrapping live there). Some devices can do more, and say
so by subclassing a contract here, so that the bench finds a capability with ``isinstance`` and
mypy checks both sides:

- :class:`Drive`: a drive with a switch-on state machine (PROFIdrive: a SINAMICS V90 behind an
  S7-1200, :class:`drivers.s7.driver.S7Drive`): enable, acknowledge a fault, OFF1.
- :class:`Servo`: a position servo whose torque can be switched (a Feetech SMS servo,
  :class:`drivers.feetech.driver.SmsServo`): torque on/off, a full status read.
- a ``hil.devices`` entry point names a Device class (any of these) that provides
  :meth:`Device.from_url`.
- :class:`Emulator`: what a ``hil.emulators`` entry point names: an emulator class with its
  fault kinds (:class:`drivers.faultkinds.FaultTable`).
- :class:`EmulatorHandle`: the emulator a driver owns (:meth:`Device.own`), as fault injection
  reaches it: ``drivers.emulation.EmulatorProcess`` for an ``emu://`` URL.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, Protocol, Self, runtime_checkable

from drivers.base import Device
from drivers.faultkinds import FaultTable


class Drive(Device):
    """A drive that must be switched on before it follows its speed setpoint and that latches
    faults until acknowledged. The bench enables every Drive (at zero setpoint) just before the
    first tick, acknowledges a latched fault first when ``bench.acknowledge_faults`` says so,
    and stops it through :meth:`Device.safe_state` (which, for a drive, is OFF1)."""

    @abstractmethod
    def enable(self, timeout: float = 2.0, on_poll: Callable[[], None] | None = None
               ) -> dict[str, float]:
        """Walk the state machine to "operation enabled" at zero setpoint within ``timeout``
        [s], calling ``on_poll()`` between two polls (the caller's sign of life while it
        waits); return the feedback. Raises DeviceFaultError if the drive is in fault,
        DeviceTimeoutError if it does not get there in time, naming the state it stays in."""

    @abstractmethod
    def acknowledge_fault(self, timeout: float = 1.0, on_poll: Callable[[], None] | None = None
                          ) -> dict[str, float]:
        """Acknowledge a latched fault and wait up to ``timeout`` [s] until none is shown,
        calling ``on_poll()`` between two polls; return the feedback. Raises DeviceFaultError
        if the fault persists."""

    def describe_fault(self, reply: Mapping[str, float], silent_for_s: float | None = None
                       ) -> str:
        """The fault a reply of this drive shows, in words, for the run's reason (a fault
        number and its meaning where the drive reports one). ``silent_for_s`` [s]: how long
        no telegram reached the drive before this reply (a stall of the bench), for a drive
        that can tell which fault that raises. This default names the status word only."""
        return f"a fault (status word 0x{int(reply.get('status_word', 0)):04X})"

    @abstractmethod
    def off1(self, timeout: float | None = None) -> dict[str, float]:
        """Command OFF1: ramp to standstill along the drive's ramp-down, then switch off; one
        exchange (``timeout`` [s], None: the driver's default). Later exchanges keep OFF1 until
        :meth:`enable`."""


class Servo(Device):
    """A position servo whose holding torque can be switched on and off."""

    @abstractmethod
    def torque_enable(self, on: bool, timeout: float | None = None) -> None:
        """Switch the holding torque on (the servo holds its goal) or off (the shaft is free)."""

    @abstractmethod
    def read_status(self, timeout: float | None = None) -> dict[str, Any]:
        """The feedback plus the servo's health in one read: ``voltage_v``,
        ``temperature_c``, ``current_a``, ``moving``, ``error_bits`` and ``errors`` (names)."""


class Emulator(Protocol):
    """A ``hil.emulators`` entry point's instances: an emulator behind a real transport."""

    FAULTS: ClassVar[FaultTable]
    """The fault kinds :meth:`inject` applies, with their parameters."""
    @classmethod
    def from_options(cls, name: str, options: Any) -> Self:
        """Build from the device's ``emulator:`` options (its ``Options`` dataclass, if it
        declares one, or the mapping); ConfigError if invalid; no I/O. Optional class
        attributes the configuration reads: ``Options`` (the options dataclass), ``DERIVED``
        (its options a config takes from the driver's, emulator option -> driver option) and
        ``backend`` (the ``hil.devices`` name of its driver). An emulator several devices
        can share (``emu://MODEL?KEY=GROUP``) declares ``SHARED_BY`` (KEY), a classmethod
        ``check_share(name, options, members)`` (ConfigError naming both devices when
        ``name`` cannot join; no I/O), ``join(name, options)`` (host one more device in the
        running emulator) and ``member(name, method, *args, **kwargs)`` (a call as that
        device sees it): :func:`drivers.emulation.share`."""
        ...

    def planned_url(self) -> str:
        """The URL its production driver will open, with a placeholder port/pty; no I/O."""
        ...

    def start(self) -> str:
        """Bind on 127.0.0.1 / open a pty, serve, and return the URL its driver opens."""
        ...

    def close(self) -> None:
        """Stop serving and free the port, pty and threads; idempotent."""
        ...

    def inject(self, fault: str, *args: Any, **params: Any) -> None:
        """Apply one of :attr:`FAULTS` (``FAULTS.apply(self, fault, args, params)``)."""
        ...


@runtime_checkable
class EmulatorHandle(Protocol):
    """An emulator a driver owns, as fault injection reaches it."""

    def call(self, method: str, *args: Any, **kwargs: Any) -> Any:
        """Call a method of the emulator (``call("inject", kind, **params)``)."""
        ...

    def kill(self) -> None:
        """Make the emulator vanish abruptly (the ``kill_emulator`` fault)."""
        ...

    def close(self) -> None:
        """Stop it in order; idempotent."""
        ...
