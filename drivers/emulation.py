"""Run an emulator in a child process, as a real device would be: separate from the driver.

The child (``python -m drivers.emulator_main``: a fresh interpreter that imports only the
emulator's own modules) builds the emulator registered for MODEL (the ``hil.emulators`` entry
point, see :mod:`drivers.plugins`), starts it, sends back the URL its production driver opens
(``s7://127.0.0.1:PORT``, ``/dev/pts/N?...``) and serves until the parent says stop or goes
away (the connection closes). ``close()`` stops and reaps the child; it is idempotent and
bounded in time.

Several devices can share one emulator process (``emu://v90?plc=stern``: two drives behind one
soft-PLC): :func:`share` gives each its :class:`EmulatorShare`. The first device to arrive
starts the process, each later one joins it (the emulator class's ``check_share``, then its
``join`` in the child); the process lives until the last share is closed (reference counted,
thread-safe: the bench builds its devices from a thread pool). A share's ``call`` reaches the
emulator as that device (its ``member``), its ``kill`` kills the whole process.
"""

from __future__ import annotations

import contextlib
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Mapping
from multiprocessing.connection import Connection
from typing import Any

from drivers.errors import ConfigError, DeviceConnectionError, HilError
from drivers.plugins import emulator_class

START_TIMEOUT_S = 20.0
"""How long the child may take to import, bind and report its address [s]."""

STOP_TIMEOUT_S = 5.0


CHILD_MODULE = "drivers.emulator_main"
"""The child's entry point (``python -m``). A multiprocessing ``spawn`` child re-imports the
parent's main module first (the ``hil`` command's or pytest's, ~0.5 s more per emulator); this
one imports what the emulator needs and no more: an emulator starts in ~0.3 s."""


def serve(model: str, name: str, options: object, conn: Connection) -> None:
    """The emulator's process: build and start the emulator, report ``("ready", url)`` (or
    ``("error", sentence)``) and serve ``call`` requests until ``stop`` or the connection
    closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the supervisor decides when we stop
    try:
        emulator = emulator_class(model, f"devices.{name}.url").from_options(name, options)
        url = emulator.start()
    except HilError as err:
        conn.send(("error", str(err)))
        return
    except Exception as err:  # noqa: BLE001 - reported to the parent as one sentence
        conn.send(("error", f"emulator {model} for {name} failed to start: {err}"))
        return
    try:
        conn.send(("ready", url))
        while True:
            try:
                if conn.poll(0.5):
                    message = conn.recv()
                    if message == "stop":
                        break
                    if isinstance(message, tuple) and message[0] == "call":
                        # ("call", method, args[, kwargs]): used by fault injection and tests
                        kwargs = message[3] if len(message) > 3 else {}
                        try:
                            result = getattr(emulator, message[1])(*message[2], **kwargs)
                        except Exception as err:  # the emulator keeps serving
                            conn.send(("raise", f"{type(err).__name__}: {err}"))
                        else:
                            conn.send(("result", result))
            except (EOFError, OSError):
                break
    finally:
        emulator.close()


class EmulatorProcess:
    """Handle to one emulator running in its own process."""

    def __init__(self, model: str, name: str, options: object = None) -> None:
        """``options``: the emulator's options (its ``Options`` dataclass or their mapping)."""
        self.model = model
        self.name = name
        self.options = dict(options) if isinstance(options, Mapping) else options
        self.url: str | None = None
        self._process: subprocess.Popen[bytes] | None = None
        self._conn: Connection | None = None
        self._call_lock = threading.Lock()   # one request and its answer at a time

    @property
    def pid(self) -> int | None:
        return self._process.pid if self._process else None

    def start(self) -> str:
        """Start the child and return the URL of the emulated device. The child is given
        this process's ``sys.path`` first (an emulator a test or a plug-in put on it), then
        what to build, over a socket pair that is all it inherits."""
        ours, theirs = socket.socketpair()
        with theirs:
            process = subprocess.Popen(
                [sys.executable, "-m", CHILD_MODULE, str(theirs.fileno())],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        conn = Connection(ours.detach())
        self._process, self._conn = process, conn
        try:
            conn.send(list(sys.path))
            conn.send((self.model, self.name, self.options))
            ready = conn.poll(START_TIMEOUT_S)
        except OSError:   # the child died before it read what to build
            ready = True
        if not ready:
            self.close()
            raise DeviceConnectionError(
                f"{self.name}: emulator {self.model} did not start within {START_TIMEOUT_S:g} s")
        try:
            kind, payload = conn.recv()
        except (EOFError, OSError):
            self.close()
            raise DeviceConnectionError(
                f"{self.name}: emulator {self.model} exited during start-up") from None
        if kind != "ready":
            self.close()
            raise DeviceConnectionError(str(payload))
        self.url = str(payload)
        return self.url

    def call(self, method: str, *args: Any, **kwargs: Any) -> Any:
        """Call a method of the emulator in the child (fault injection, test inspection)."""
        with self._call_lock:
            conn = self._conn
            if conn is None:
                raise DeviceConnectionError(
                    f"{self.name}: emulator {self.model} is not running")
            conn.send(("call", method, args, kwargs) if kwargs else ("call", method, args))
            if not conn.poll(STOP_TIMEOUT_S):
                raise DeviceConnectionError(
                    f"{self.name}: emulator {self.model} did not answer")
            kind, result = conn.recv()
        if kind == "raise":
            raise HilError(f"{self.name}: emulator {self.model}.{method} failed: {result}")
        return result

    def kill(self) -> None:
        """Kill the child abruptly (a fault: the device vanishes)."""
        if self._process is not None and self._process.poll() is None:
            self._process.kill()

    def close(self) -> None:
        """Stop and reap the child; idempotent."""
        conn, process = self._conn, self._process
        self._conn = self._process = None
        if conn is not None:
            with contextlib.suppress(OSError, ValueError):
                conn.send("stop")
        if process is not None:
            try:
                process.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(STOP_TIMEOUT_S)
        if conn is not None:
            conn.close()

    def __enter__(self) -> EmulatorProcess:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Shared:
    """One emulator process that several devices use, and who uses it."""

    def __init__(self, model: str, group: str) -> None:
        self.model, self.group = model, group
        self.lock = threading.Lock()        # start, join and stop, one at a time
        self.process: EmulatorProcess | None = None
        self.members: dict[str, object] = {}   # device name -> its emulator options
        self.refs = 0                        # shares handed out or being joined


_SHARED: dict[tuple[str, str], _Shared] = {}
_SHARED_LOCK = threading.Lock()


def share(model: str, group: str, name: str, options: object = None) -> EmulatorShare:
    """Device ``name``'s share of the emulator process of ``model`` that devices naming
    ``group`` use (``emu://MODEL?plc=GROUP``), started by the first of them; the emulator
    class's ``check_share`` refuses a device that cannot join (ConfigError naming it and the
    device it conflicts with), its ``join`` hosts it in the running child. Thread-safe. The
    caller owns the share (``close()`` it)."""
    cls: Any = emulator_class(model, f"devices.{name}.url")
    with _SHARED_LOCK:
        shared = _SHARED.get((model, group))
        if shared is None:
            shared = _SHARED[(model, group)] = _Shared(model, group)
        shared.refs += 1
    try:
        with shared.lock:
            if shared.process is None:
                process = EmulatorProcess(model, name, options)
                process.start()
                shared.process, shared.members = process, {name: options}
            elif name not in shared.members:
                cls.check_share(name, options, shared.members)
                shared.process.call("join", name, options)
                shared.members[name] = options
            elif shared.members[name] != options:
                raise ConfigError(f"devices.{name}", f"the options {name} has on "
                                  f"{model} {group!r} while it is open there")
            process = shared.process
    except BaseException:
        _release(shared)
        raise
    return EmulatorShare(shared, name, options, process)


def _release(shared: _Shared) -> None:
    """Drop one reference to ``shared``; the last one stops its process."""
    with _SHARED_LOCK:
        shared.refs -= 1
    with shared.lock:
        with _SHARED_LOCK:
            if shared.refs > 0:
                return
        process, shared.process, shared.members = shared.process, None, {}
        if process is not None:
            process.close()
        with _SHARED_LOCK:
            if shared.refs == 0 and _SHARED.get((shared.model, shared.group)) is shared:
                del _SHARED[(shared.model, shared.group)]


def shared_emulators() -> dict[tuple[str, str], list[str]]:
    """(model, group) -> the devices on each running shared emulator (for tests and checks)."""
    with _SHARED_LOCK:
        entries = list(_SHARED.values())
    out = {}
    for shared in entries:
        with shared.lock:
            if shared.process is not None:
                out[(shared.model, shared.group)] = list(shared.members)
    return out


class EmulatorShare(EmulatorProcess):
    """One device's share of an emulator process that several devices use (:func:`share`):
    an :class:`EmulatorProcess` for the bench (its ``pid`` is the shared process's), whose
    ``call`` reaches the emulator as this device (``member(name, method, ...)``: a drive's
    faults hit this device's drive), whose ``kill`` kills the shared process (every device on
    it loses it) and whose ``close`` drops this device's reference (the last one stops the
    process)."""

    def __init__(self, shared: _Shared, name: str, options: object,
                 process: EmulatorProcess) -> None:
        super().__init__(shared.model, name, options)
        self.group = shared.group
        self.url = process.url
        self._shared: _Shared | None = shared
        self._shared_process: EmulatorProcess | None = process

    @property
    def pid(self) -> int | None:
        process = self._shared_process
        return process.pid if process is not None else None

    def start(self) -> str:
        """The URL of the shared emulator (started, or joined, by :func:`share`)."""
        if self.url is None:
            raise DeviceConnectionError(f"{self.name}: its share of emulator {self.model} "
                                        f"{self.group!r} is closed")
        return self.url

    def call(self, method: str, *args: Any, **kwargs: Any) -> Any:
        process = self._shared_process
        if process is None:
            raise DeviceConnectionError(f"{self.name}: emulator {self.model} is not running")
        try:
            return process.call("member", self.name, method, *args, **kwargs)
        except DeviceConnectionError as err:   # the process has its first device's name
            raise DeviceConnectionError(self._renamed(err, process, method)) from err
        except HilError as err:
            raise HilError(self._renamed(err, process, method)) from err

    def _renamed(self, err: HilError, process: EmulatorProcess, method: str) -> str:
        """The child's message as this device's (the process bears its first device's name)."""
        text = str(err).replace(f"{self.model}.member failed", f"{self.model}.{method} failed",
                                1)
        return text.replace(f"{process.name}:", f"{self.name}:", 1)

    def kill(self) -> None:
        """Kill the shared process: every device on it loses its emulator."""
        process = self._shared_process
        if process is not None:
            process.kill()

    def close(self) -> None:
        """Drop this device's reference; the last one stops the process. Idempotent."""
        shared, self._shared, self._shared_process = self._shared, None, None
        self.url = None
        if shared is not None:
            _release(shared)
