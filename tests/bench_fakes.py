"""A tiny in-process device for unit tests of the bench loop only (the bench's end-to-end
tests run on the real emulators over the real transports), and a third-party-style emulator.

``lag://SIGNAL?tau=0.05&fail_after=N&delay=0``: the reported SIGNAL follows the setpoint as a
first-order lag of time constant ``tau`` [s] on the monotonic clock; after ``fail_after``
exchanges every exchange raises DeviceConnectionError (a device that vanished); each exchange
takes ``delay`` [s], as a transport's wait would.

``emu://lagemu``: :class:`LagEmulator`, which serves nothing and hands out a ``lag://`` URL; it
declares one fault kind of its own. Both are registered as entry points by the tests
(:data:`ENTRY_POINTS`, through conftest's ``entry_points`` fixture), as a package would.

:func:`wait_for_ticks`: the end-to-end bench tests' wait for a run in progress.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar
from urllib.parse import parse_qs, urlsplit

from drivers.base import Device
from drivers.contracts import Emulator
from drivers.fault_catalogue import CATALOGUE
from drivers.faultkinds import FaultTable, Param
from hil.data.rundir import EVENTS_FILE, read_events
from hil.errors import DeviceConnectionError

ENTRY_POINTS = (("hil.devices", "lag", "bench_fakes:LagDevice"),
                ("hil.emulators", "lagemu", "bench_fakes:LagEmulator"))
"""(group, name, target) of the fakes, for conftest's ``entry_points`` fixture."""


class LagDevice(Device):
    model: ClassVar[str] = "lag"

    def __init__(self, url: str, name: str, signal: str, tau: float, fail_after: int,
                 delay: float = 0.0) -> None:
        super().__init__(url, name)
        self.signal = signal
        self.setpoint_signals = (signal,)  # type: ignore[misc]
        self.feedback_signals = (signal,)  # type: ignore[misc]
        self.tau = tau
        self.fail_after = fail_after
        self.delay = delay
        self.value = 0.0
        self.setpoint = 0.0
        self._t = time.monotonic()
        self.exchanges = 0

    @classmethod
    def from_url(cls, url: str, name: str, options: Mapping[str, Any] | None = None
                 ) -> LagDevice:
        parts = urlsplit(url)
        query = {k: v[0] for k, v in parse_qs(parts.query).items()}
        return cls(url, name, parts.netloc, float(query.get("tau", 0.05)),
                   int(query.get("fail_after", 0)), float(query.get("delay", 0.0)))

    def _advance(self) -> None:
        now = time.monotonic()
        self.value += (self.setpoint - self.value) * (1.0 - math.exp(-(now - self._t) / self.tau))
        self._t = now

    def _open(self) -> None:
        self._t = time.monotonic()

    def _close(self) -> None:
        pass

    def _clamp(self, setpoints: Mapping[str, float]) -> Mapping[str, float]:
        return dict(setpoints)

    def _exchange(self, setpoints: Mapping[str, float], timeout: float | None
                  ) -> dict[str, float]:
        self.exchanges += 1
        if self.delay:
            time.sleep(self.delay)  # the transport's wait for the reply
        if self.fail_after and self.exchanges > self.fail_after:
            raise DeviceConnectionError(f"{self.name} ({self.url}): the link is down")
        self._advance()
        self.setpoint = setpoints[self.signal]
        return {self.signal: self.value}

    def _read(self, timeout: float | None) -> dict[str, float]:
        if self.fail_after and self.exchanges > self.fail_after:
            raise DeviceConnectionError(f"{self.name} ({self.url}): the link is down")
        self._advance()
        return {self.signal: self.value}

    def _safe_state(self, timeout: float | None) -> None:
        if self.fail_after and self.exchanges > self.fail_after:
            raise DeviceConnectionError(f"{self.name} ({self.url}): the link is down")
        self._advance()
        self.setpoint = 0.0


CATALOGUE.define("stick", "the lag sticks for duration_s",
                 duration_s=Param(float, 0.0, 5.0, default=1.0, unit="s"))
"""A kind of this package's own, defined in the catalogue before its emulator declares it."""


class LagEmulator:
    """An emulator in the shape of :class:`drivers.contracts.Emulator`: its driver is a
    :class:`LagDevice` of the signal named by the ``signal`` option; it records what is
    injected."""

    FAULTS: ClassVar[FaultTable] = FaultTable("lagemu", CATALOGUE)
    Options: ClassVar[type[Any] | None] = None   # options passed as the plain mapping
    DERIVED: ClassVar[Mapping[str, str]] = {}
    backend: ClassVar[str] = "lag"

    def __init__(self, name: str, signal: str) -> None:
        self.name = name
        self.signal = signal
        self.injected: list[tuple[str, dict[str, Any]]] = []
        self.started = False

    @classmethod
    def from_options(cls, name: str, options: Any) -> LagEmulator:
        return cls(name, str(dict(options or {}).get("signal", "angle_rad")))

    def planned_url(self) -> str:
        return f"lag://{self.signal}?tau=0.05"

    def start(self) -> str:
        self.started = True
        return self.planned_url()

    def close(self) -> None:
        self.started = False

    def inject(self, fault: str, *args: Any, **params: Any) -> None:
        self.FAULTS.apply(self, fault, args, params)

    @FAULTS.kind("stick")
    def _fault_stick(self, duration_s: float) -> None:
        self.injected.append(("stick", {"duration_s": duration_s}))

    def injected_faults(self) -> list[tuple[str, dict[str, Any]]]:
        """What was injected so far (for ``EmulatorProcess.call``)."""
        return list(self.injected)

    @staticmethod
    def imported() -> list[str]:
        """The modules its process has imported (for ``EmulatorProcess.call``)."""
        return sorted(sys.modules)


_CONTRACT: type[Emulator] = LagEmulator
"""mypy checks here that the emulator keeps the :class:`~drivers.contracts.Emulator` contract."""


def started_event(run_dir: Path) -> dict[str, Any] | None:
    """The ``started`` event of the bench run writing ``run_dir`` (None before it)."""
    try:
        events = read_events(run_dir / EVENTS_FILE)
    except (OSError, ValueError):  # not there yet, or its last line half written
        return None
    return next((e for e in events if e["kind"] == "started"), None)


def wait_for_ticks(run_dir: Path, ticks: int, running: Callable[[], bool],
                   rate_hz: float = 100.0, timeout_s: float = 60.0) -> dict[str, Any] | None:
    """Wait until the bench run writing ``run_dir`` has run ``ticks`` control ticks at
    ``rate_hz``: its ``started`` event gives the monotonic start ``t0_monotonic`` and tick k is
    due at t0 + k / rate_hz (a ``ticks.parquet`` being written cannot be counted: its row
    count is in the footer). Returns the started event; None when ``running()`` turned false
    or ``timeout_s`` passed first."""
    deadline = time.monotonic() + timeout_s
    started = None
    while time.monotonic() < deadline and running():
        started = started or started_event(run_dir)
        if started is not None and (
                time.monotonic() >= started["t0_monotonic"] + ticks / rate_hz):
            return started
        time.sleep(0.02)  # polling the run's progress, with a deadline
    return None
