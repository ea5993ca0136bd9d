"""The device interface every driver implements.

A device is opened from a URL (``s7://127.0.0.1:1102?rack=0&slot=1``,
``/dev/ttyUSB0?baud=115200&id=1``, ``emu://sm150``), opened and closed explicitly (both
idempotent, or as a context manager), and exchanges *named signals in SI units* once per tick.

The public methods live here and own what every backend must get right: argument checks,
setpoint limits, the monotonic-clock timeout, statistics and the wrapping of foreign
exceptions. A backend fills in the private hooks (``_open``, ``_close``, ``_exchange``,
``_read``, ``_safe_state``, ``_probe``, ``_clamp``); each hook's docstring says who calls it and
what it returns (python-can's ``recv`` -> ``_recv_internal`` pattern).

Signal names carry their unit as a suffix: ``speed_rad_s``, ``angle_rad``, ``torque_nm``,
``voltage_v``, ``temperature_c``. Raw words keep their protocol name (``status_word``).
"""

from __future__ import annotations

import contextlib
import math
import time
from abc import ABC, abstractmethod
from array import array
from collections.abc import Mapping
from types import TracebackType
from typing import Any, ClassVar, Protocol, Self

from drivers.errors import (
    ConfigError,
    DeviceConnectionError,
    DeviceError,
    DeviceTimeoutError,
    ProtocolError,
)

LATENCY_WINDOW = 8192
"""How many recent exchange latencies a device keeps for its percentiles."""


class Closeable(Protocol):
    """A resource a device owns (:meth:`Device.own`): it has a ``close()``."""

    def close(self) -> None: ...


class DeviceStats:
    """Counters and a latency window for one device; cheap to update inside a tick."""

    __slots__ = ("requests", "errors", "retries", "timeouts", "reconnects", "errors_by_kind",
                 "_lat", "_n")

    def __init__(self) -> None:
        self.requests = 0
        self.errors = 0
        self.retries = 0
        self.timeouts = 0
        self.reconnects = 0
        self.errors_by_kind: dict[str, int] = {}
        self._lat = array("d", bytes(8 * LATENCY_WINDOW))
        self._n = 0

    def record_latency(self, seconds: float) -> None:
        """Store one exchange's duration [s] in the ring buffer (no allocation)."""
        self._lat[self._n % LATENCY_WINDOW] = seconds
        self._n += 1

    def count_error(self, kind: str) -> None:
        """Count one error of ``kind`` (``timeout``, ``checksum``, ``wrong_id``, ...)."""
        self.errors += 1
        self.errors_by_kind[kind] = self.errors_by_kind.get(kind, 0) + 1
        if kind == "timeout":
            self.timeouts += 1

    def latencies(self) -> list[float]:
        """The stored latencies [s], oldest first."""
        n = min(self._n, LATENCY_WINDOW)
        start = self._n % LATENCY_WINDOW if self._n > LATENCY_WINDOW else 0
        return [self._lat[(start + i) % LATENCY_WINDOW] for i in range(n)]

    def snapshot(self) -> dict[str, Any]:
        """A JSON-ready summary: counters and latency p50/p99 in microseconds."""
        lat = sorted(self.latencies())

        def pct(q: float) -> float | None:
            if not lat:
                return None
            return round(lat[min(len(lat) - 1, int(q * (len(lat) - 1) + 0.5))] * 1e6, 1)

        return {
            "requests": self.requests,
            "errors": self.errors,
            "retries": self.retries,
            "timeouts": self.timeouts,
            "reconnects": self.reconnects,
            "errors_by_kind": dict(self.errors_by_kind),
            "latency_p50_us": pct(0.50),
            "latency_p99_us": pct(0.99),
        }


def limit_setpoint(device: str, signal: str, setpoints: Mapping[str, float], previous: float,
                   previous_t: float, limit: float, max_rate: float | None
                   ) -> tuple[float, float]:
    """The one setpoint a single-signal actuator may be sent, and when [s, monotonic]: only
    ``signal`` is accepted (ConfigError on ``devices.DEVICE.setpoints`` otherwise), a missing
    one keeps ``previous``, a non-finite one becomes 0 (the safe value), then it is clamped to
    +-``limit`` and its change since ``previous_t`` to ``max_rate`` [per s] times the elapsed
    time (None: no rate limit). Units are the signal's (rad/s, rad)."""
    for name in setpoints:
        if name != signal:
            raise ConfigError(f"devices.{device}.setpoints", f"only {signal}", name)
    value = float(setpoints.get(signal, previous))
    if not math.isfinite(value):
        value = 0.0
    value = min(max(value, -limit), limit)
    now = time.monotonic()
    if max_rate is not None:
        step = max_rate * (now - previous_t)
        value = min(max(value, previous - step), previous + step)
    return value, now


class Device(ABC):
    """One device behind one URL. Not thread-safe: a device has exactly one owner."""

    #: model name, for messages and ``probe`` (``"v90"``, ``"sm150"``)
    model: ClassVar[str] = "device"
    #: setpoint names ``exchange`` accepts, with units in the suffix
    setpoint_signals: ClassVar[tuple[str, ...]] = ()
    #: feedback names ``exchange`` and ``read`` return
    feedback_signals: ClassVar[tuple[str, ...]] = ()
    #: options (the ``devices.NAME`` keys) under which ``open()`` commands no motion; ``hil
    #: probe`` merges them over the device's own (a servo: leave its torque as found)
    passive_options: ClassVar[Mapping[str, Any]] = {}

    def __init__(self, url: str, name: str | None = None) -> None:
        self.url = url
        self.name = name or self.model
        self.stats = DeviceStats()
        self._is_open = False
        self._owned: list[Closeable] = []
        self.sent: dict[str, float] = {}
        """The setpoints the last :meth:`exchange` put on the wire, after the limits."""

    #: the dataclass of the backend's options (``devices.NAME`` beside ``url``), built by
    #: :func:`drivers.schema.build`; None: the options are passed as the plain mapping
    Options: ClassVar[type[Any] | None] = None
    #: a backend whose keys depend on the value of one of them (the kind of a Modbus map):
    #: each case (in words) -> its options dataclass, the one :meth:`options_class` picks;
    #: ``hil schema`` documents each
    OPTIONS_BY: ClassVar[Mapping[str, type[Any]]] = {}

    @classmethod
    def options_class(cls, section: Mapping[str, Any], key: str) -> type[Any] | None:
        """The dataclass the ``devices.NAME`` mapping ``section`` (at ``key``) is built into:
        :attr:`Options`, unless the backend picks one of :attr:`OPTIONS_BY` by its value
        (ConfigError on the key that decides); no I/O."""
        return cls.Options

    @classmethod
    def from_url(cls, url: str, name: str, options: Any = None) -> Device:
        """Build the device from its URL and its options (an instance of :attr:`Options`, or
        the ``devices.NAME`` mapping, which it builds into one), refusing unknown ones with a
        ConfigError on ``devices.NAME.<key>``; no I/O (``hil check`` calls it). Every backend
        registered under ``hil.devices`` provides it."""
        raise NotImplementedError(f"{cls.__name__} is not built from a URL")

    def own(self, resource: Closeable) -> None:
        """Tie a resource with a ``close()`` (an emulator this device started) to the device:
        it is closed after the transport, in :meth:`close`."""
        self._owned.append(resource)

    @property
    def owned(self) -> tuple[Closeable, ...]:
        """The resources tied to this device with :meth:`own` (e.g. its emulator process)."""
        return tuple(self._owned)

    # -- public API (not to be overridden) ---------------------------------------------------

    @property
    def is_open(self) -> bool:
        return self._is_open

    def open(self) -> None:
        """Connect and verify the device; idempotent. Raises a :class:`DeviceError` that names
        the device; nothing is written to the device before the checks pass."""
        if self._is_open:
            return
        try:
            self._open()
        except DeviceError:
            self._close_quietly()
            raise
        except OSError as err:
            self._close_quietly()
            raise DeviceConnectionError(f"{self.name} ({self.url}): cannot open: {err}") from err
        self._is_open = True

    def close(self) -> None:
        """Release the transport (and an owned emulator); idempotent, never raises."""
        self._is_open = False
        self._close_quietly()

    def exchange(self, setpoints: Mapping[str, float], timeout: float | None = None
                 ) -> dict[str, float]:
        """One tick: write the (clamped) setpoints, read the feedback. ``timeout`` [s] bounds
        the whole exchange on the monotonic clock (None: the driver's default)."""
        self._require_open()
        clamped = self._clamp(setpoints)
        self.sent = dict(clamped)
        t0 = time.perf_counter()
        self.stats.requests += 1
        try:
            feedback = self._exchange(clamped, timeout)
        except DeviceTimeoutError:
            self.stats.count_error("timeout")
            raise
        except ProtocolError:
            self.stats.count_error("protocol")
            raise
        except DeviceError:
            self.stats.count_error("device")
            raise
        self.stats.record_latency(time.perf_counter() - t0)
        return feedback

    def read(self, timeout: float | None = None) -> dict[str, float]:
        """Read the feedback signals without commanding anything."""
        self._require_open()
        return self._read(timeout)

    def safe_state(self, timeout: float | None = None) -> None:
        """Bring the actuator to its safe state (propeller: OFF1 ramp to zero; rudder: centre).
        Best effort on a failing link: raises only if the command could not be delivered."""
        self._require_open()
        self._safe_state(timeout)

    def probe(self) -> dict[str, Any]:
        """Identity and feedback for ``hil probe``; commands no motion."""
        self._require_open()
        return self._probe()

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "open" if self._is_open else "closed"
        return f"<{type(self).__name__} {self.name} {self.url} {state}>"

    # -- hooks for backends -----------------------------------------------------------------

    @abstractmethod
    def _open(self) -> None:
        """Called by :meth:`open` once: connect, check identity/layout, raise DeviceError."""

    @abstractmethod
    def _close(self) -> None:
        """Called by :meth:`close`: release everything; may be called on a half-open device."""

    @abstractmethod
    def _clamp(self, setpoints: Mapping[str, float]) -> Mapping[str, float]:
        """Called by :meth:`exchange` before anything is sent: enforce the configured limits
        (magnitude, rate), map NaN/inf to the safe value, refuse unknown names. Returns the
        setpoints that will go on the wire."""

    @abstractmethod
    def _exchange(self, setpoints: Mapping[str, float], timeout: float | None
                  ) -> dict[str, float]:
        """Called by :meth:`exchange` with clamped setpoints: one write + one read."""

    @abstractmethod
    def _read(self, timeout: float | None) -> dict[str, float]:
        """Called by :meth:`read`: feedback only."""

    @abstractmethod
    def _safe_state(self, timeout: float | None) -> None:
        """Called by :meth:`safe_state`."""

    def _probe(self) -> dict[str, Any]:
        """Called by :meth:`probe`; default: the feedback signals."""
        return {"model": self.model, "url": self.url, **self._read(None)}

    # -- helpers ----------------------------------------------------------------------------

    def _require_open(self) -> None:
        if not self._is_open:
            raise DeviceConnectionError(f"{self.name} ({self.url}) is not open")

    def _close_quietly(self) -> None:
        # close must never raise: it runs on error paths and in the safe-stop sequence
        with contextlib.suppress(Exception):
            self._close()
        while self._owned:
            with contextlib.suppress(Exception):
                self._owned.pop().close()
