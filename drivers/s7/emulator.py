"""The soft-PLC: a genuine S7 server (python-snap7's) on 127.0.0.1 hosting the bench's DBs, with
the PLC program and the emulated V90 (:mod:`drivers.models.plc_program`,
:mod:`drivers.models.v90`) running on a scan cycle in a thread.

Options (the ``emulator:`` mapping under the device; all optional): :class:`V90EmulatorOptions`::

    port: 0                     # TCP port; 0 = a free one
    scan_ms: 2                  # PLC scan cycle [ms]
    speed_time_constant_s: 0.05 # speed loop as a first-order lag
    ramp_up_s: 1.0              # p1120, 0 -> max speed; ramp_down_s p1121; ramp_off3_s p1135
    max_speed_rad_s: 314.16     # p1082 (3000 rpm); reference_speed_rad_s p2000 (default: same)
    max_torque_nm: 40           # inertia_kg_m2: 0.01
    load_torque: false          # true: the propeller's Q(n) loads the shaft
    propeller: {diameter_m: 0.2, ...}   # plant.propeller.PropellerParams fields
    sto_active: false           # true: STO terminals open, the drive stays in "switching on
                                # inhibited" (ZSW1 bit 6) and never enables

In a config the PLC program's heartbeat timeout and the tag map are the driver's
(``heartbeat.timeout_s``, ``tags``: :data:`V90Emulator.DERIVED`), so the two ends of the link
cannot disagree; built directly (tests), they are options of their own.

Faults (``inject(kind, **params)``): declared with their parameters in
:attr:`V90Emulator.FAULTS` (``cpu_stop``, ``drive_fault``, ``heartbeat_freeze``,
``link_down``, ``reply_latency``, ``clear``); a ``duration_s`` of 0 or absent lasts until
``clear``.

Two (N) drives behind one PLC: devices whose URL names the same soft-PLC
(``emu://v90?plc=stern``) share one emulator process (:func:`drivers.emulation.share`). The
first device's options build it; each later one joins it (:meth:`V90Emulator.join`) with its
own DB pair (its ``tags``), its own PLC-program instance (heartbeat supervision with its own
timeout, enable sequence) and its own V90 model (its drive keys, ``sto_active``), all on the
one scan thread and S7 server. The PLC's own keys (:data:`PLC_OPTIONS`: ``port``, ``host``,
``scan_ms``) must be the same in every device's ``emulator:`` and their DB bytes must not
overlap (:meth:`V90Emulator.check_share`). Faults through a device (:meth:`V90Emulator.member`):
``drive_fault`` and ``heartbeat_freeze`` hit its drive only; ``cpu_stop``, ``link_down`` and
``reply_latency`` are the PLC's and hit every drive on it; ``clear`` ends the PLC's faults and
that device's drive's.

snap7's server is subclassed in one place (:class:`_TrackingServer`) to keep its client sockets,
which it does not expose: closing the emulator and ``link_down`` must drop them at once.
"""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import math
import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from snap7.datatypes import S7Area
from snap7.server import EVC_DATA_READ, EVC_DATA_WRITE, Server
from snap7.type import SrvArea, SrvEvent

from drivers.contracts import Emulator
from drivers.errors import ConfigError, DeviceConnectionError
from drivers.fault_catalogue import CATALOGUE
from drivers.faultkinds import FaultTable
from drivers.models.plc_program import PlcProgram
from drivers.models.plc_tags import TagMap, TagsOptions
from drivers.models.v90 import V90Drive, V90Params
from drivers.s7.drive_options import V90DriveOptions, load_of
from drivers.schema import field_doc, options_of
from plant.propeller import PropellerParams

HOST = "127.0.0.1"

# snap7's server logs a client's out-of-range read or a dropped connection at WARNING/ERROR;
# with no handler configured Python prints them on stderr, in the middle of the CLI's one-
# sentence errors. The emulator answers those requests with the protocol's error codes and
# the driver reports them, so the server's own log stays silent unless the user configures one.
logging.getLogger("snap7.server").addHandler(logging.NullHandler())



@dataclass(frozen=True)
class V90EmulatorOptions(V90DriveOptions):
    """The soft-PLC and the V90 model behind ``emu://v90`` (the ``emulator:`` mapping): the
    drive's keys (:class:`~drivers.s7.drive_options.V90DriveOptions`) and these."""

    port: int = field_doc(0, "TCP port to listen on (0: a free one)", "", min=0, max=65535)
    host: str = field_doc(HOST, "IP address to listen on (another than 127.0.0.1 exposes the "
                          "emulator to the network)")
    scan_ms: float = field_doc(2.0, "PLC scan cycle", "ms", min=0.1, max=1000.0)
    heartbeat_timeout_s: float = field_doc(
        0.5, "the PLC program stops the drive (OFF1) when the PC's heartbeat stops this long",
        "s", above=0.0, max=3600.0)
    sto_active: bool = field_doc(False, "STO terminals open: the drive stays in 'switching on "
                                 "inhibited' (ZSW1 bit 6) and never enables")
    tags: TagsOptions = field(default_factory=TagsOptions, metadata={
        "doc": "the DB layout the PLC hosts"})

    def __post_init__(self) -> None:
        try:
            ipaddress.ip_address(self.host)
        except ValueError:
            raise ConfigError("host", "an IP address to listen on (default 127.0.0.1; another "
                              "address exposes the emulator to the network)", self.host) from None


CPU_STOP, CPU_RUN = 4, 8

WRITES_KEPT = 1000
"""How many client writes the soft-PLC keeps for :meth:`V90Emulator.writes` (all are counted)."""

CPU_TYPE = "CPU 1214C DC/DC/DC"
"""The CPU the soft-PLC identifies as (SZL 0x001C), the bench's S7-1200."""
ORDER_CODE = "6ES7 214-1AG40-0XB0"
"""Its order number (SZL 0x0011), firmware :data:`FIRMWARE`."""
FIRMWARE = (4, 4, 0)
STATION = "hil soft-PLC"
"""The station name (SZL 0x001C AS name): says that this S7-1200 is the emulator."""


class _TrackingServer(Server):
    """snap7's server, keeping its client sockets so they can be dropped on demand."""

    def __init__(self) -> None:
        super().__init__(log=False)
        self._sockets: set[socket.socket] = set()
        self._sockets_lock = threading.Lock()
        self.refuse_until = 0.0

    def _handle_client(self, client_socket: socket.socket, address: tuple[str, int]) -> None:
        with self._sockets_lock:
            self._sockets.add(client_socket)
        if time.monotonic() < self.refuse_until:
            _shutdown(client_socket)   # the handler sees EOF and cleans up
        try:
            super()._handle_client(client_socket, address)
        finally:
            with self._sockets_lock:
                self._sockets.discard(client_socket)

    def _get_szl_data(self, szl_id: int, szl_index: int) -> bytes | None:
        """snap7's SZL answers with an S7-1200's identity in place of its S7-300 one."""
        data = super()._get_szl_data(szl_id, szl_index)
        if data is None:
            return None
        if szl_id == 0x001C:
            out = bytearray(data)
            for offset, size, text in ((6, 24, STATION), (40, 24, CPU_TYPE),
                                       (176, 32, CPU_TYPE)):
                out[offset:offset + size] = text.encode().ljust(size, b"\x00")[:size]
            return bytes(out)
        if szl_id == 0x0011:
            record = (struct.pack(">H", 1) + ORDER_CODE.encode().ljust(20, b"\x00")
                      + bytes((0, *FIRMWARE)))
            return struct.pack(">HH", len(record), 1) + record
        return data

    def drop_clients(self) -> None:
        """Shut every client connection down; their handler threads then end."""
        with self._sockets_lock:
            sockets = list(self._sockets)
        for sock in sockets:
            _shutdown(sock)

    def db_locks(self, dbs: Mapping[int, bytearray]) -> dict[int, threading.Lock]:
        """DB number -> the lock the server takes around each access to it (what
        ``lock_area`` takes, without its per-call area lookup: the scan runs every 2 ms)."""
        return {db: self.area_locks[(S7Area.DB, db)] for db in dbs}

    def client_threads_alive(self) -> int:
        with self.client_lock:
            return sum(t.is_alive() for t in self.clients)


def _shutdown(sock: socket.socket) -> None:
    with contextlib.suppress(OSError):
        sock.shutdown(socket.SHUT_RDWR)


class _Station:
    """One drive of the soft-PLC: its DB pair (its tag map), its own instance of the PLC
    program (heartbeat supervision, enable sequence), its V90 model and its timed faults."""

    __slots__ = ("name", "tags", "drive", "program", "until")

    def __init__(self, name: str, tags: TagMap, params: V90Params,
                 propeller: PropellerParams | None, sto_active: bool,
                 heartbeat_timeout_s: float) -> None:
        self.name = name
        self.tags = tags
        self.drive = V90Drive(params, load_of(propeller))
        self.drive.sto_active = sto_active
        self.program = PlcProgram(tags, self.drive, heartbeat_timeout_s)
        self.until: dict[str, float] = {}   # active timed drive fault -> monotonic end


def tag_overlap(a: TagMap, b: TagMap) -> str | None:
    """The DB bytes two tag maps both use (``DB11.DBB0..19``), else None: two drives on one PLC
    must each have their own."""
    for x in (a.command, a.status):
        for y in (b.command, b.status):
            lo, hi = max(x.start, y.start), min(x.start + x.size, y.start + y.size)
            if x.db == y.db and lo < hi:
                return f"DB{x.db}.DBB{lo}..{hi - 1}"
    return None


#: the emulator options that belong to the PLC, not to one of its drives: every device on one
#: shared soft-PLC must give the same
PLC_OPTIONS = ("port", "host", "scan_ms")

#: what a device sharing the PLC may call through :meth:`V90Emulator.member`
MEMBER_METHODS = frozenset({"inject", "shaft_speed_rad_s", "state", "writes", "db_bytes",
                            "snapshot", "drives"})

class V90Emulator:
    """An S7-1200 with its program and a V90 behind it, on a loopback port (another address
    only when the ``host`` option names it, with a warning). More drives join it with
    :meth:`join` (devices ``emu://v90?plc=NAME`` that name the same PLC): each its own DB pair,
    program instance and V90 model, all on one scan thread and one S7 server."""

    model = "v90"

    def __init__(self, name: str, tags: TagMap, params: V90Params, *, port: int = 0,
                 host: str = HOST, scan_s: float = 0.002, heartbeat_timeout_s: float = 0.5,
                 propeller: PropellerParams | None = None, sto_active: bool = False) -> None:
        self.name = name
        self.tags = tags
        self.port = port
        self.host = host
        self.scan_s = scan_s
        self.url: str | None = None
        self._lock = threading.Lock()           # model and fault state
        self._until: dict[str, float] = {}       # active timed PLC fault -> monotonic end
        self._latency_s = 0.0
        self._server: _TrackingServer | None = None
        self._area_locks: dict[int, threading.Lock] = {}
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._dbs: dict[int, bytearray] = {}
        self._stations: dict[str, _Station] = {}
        self._target: str | None = None          # the drive a member's call addresses
        self._member_lock = threading.Lock()
        self._writes: deque[dict[str, Any]] = deque(maxlen=WRITES_KEPT)
        self._write_count = 0
        self._writes_lock = threading.Lock()   # not the model's: a write never waits a scan
        self._host(_Station(name, tags, params, propeller, sto_active, heartbeat_timeout_s))

    Options: ClassVar[type[Any] | None] = V90EmulatorOptions
    DERIVED: ClassVar[Mapping[str, str]] = {"heartbeat_timeout_s": "heartbeat.timeout_s",
                                         "tags": "tags"}
    """Options a config takes from the driver's options (emulator option -> driver option)."""
    backend: ClassVar[str] = "s7"
    """The backend (registry key) that drives this emulator."""
    SHARED_BY: ClassVar[str] = "plc"
    """The ``emu://v90`` URL option that names a soft-PLC several devices share
    (``emu://v90?plc=stern``): :meth:`check_share`, :meth:`join`, :meth:`member`."""

    @classmethod
    def from_options(cls, name: str, options: V90EmulatorOptions | Mapping[str, Any] | None
                     ) -> V90Emulator:
        """Build from the device's ``emulator:`` options (:class:`V90EmulatorOptions` or its
        mapping); checks them, does no I/O."""
        key = f"devices.{name}.emulator"
        opts: V90EmulatorOptions = options_of(V90EmulatorOptions, options, key)
        return cls(name, TagMap.from_options(opts.tags, f"{key}.tags"),
                   opts.v90_params(),
                   port=opts.port, host=str(ipaddress.ip_address(opts.host)),
                   scan_s=opts.scan_ms / 1000.0,
                   heartbeat_timeout_s=opts.heartbeat_timeout_s,
                   propeller=opts.load_propeller(),
                   sto_active=opts.sto_active)

    # -- several drives on one PLC ----------------------------------------------------------------

    @classmethod
    def check_share(cls, name: str, options: V90EmulatorOptions | Mapping[str, Any] | None,
                    members: Mapping[str, V90EmulatorOptions | Mapping[str, Any] | None]
                    ) -> None:
        """Can device ``name`` (its ``emulator:`` options) join the soft-PLC that hosts
        ``members`` (device name -> their options)? ConfigError naming
        ``devices.NAME.emulator.KEY`` when one of :data:`PLC_OPTIONS` differs from a member's,
        or ``devices.NAME.tags`` when its DB bytes overlap a member's (naming both devices).
        No I/O."""
        key = f"devices.{name}"
        opts: V90EmulatorOptions = options_of(V90EmulatorOptions, options, f"{key}.emulator")
        tags = TagMap.from_options(opts.tags, f"{key}.tags")
        for other, raw in members.items():
            theirs: V90EmulatorOptions = options_of(V90EmulatorOptions, raw,
                                                    f"devices.{other}.emulator")
            for option in PLC_OPTIONS:
                mine, given = getattr(opts, option), getattr(theirs, option)
                if mine != given:
                    raise ConfigError(
                        f"{key}.emulator.{option}",
                        f"{given!r} like devices.{other}.emulator.{option} (the devices of one "
                        f"soft-PLC share its {', '.join(PLC_OPTIONS)})", mine)
            where = tag_overlap(tags, TagMap.from_options(theirs.tags, f"devices.{other}.tags"))
            if where is not None:
                raise ConfigError(
                    f"{key}.tags", f"clear of devices.{other}.tags on the same PLC (each drive "
                    f"its own DB bytes; both use {where})", where)

    def join(self, name: str, options: V90EmulatorOptions | Mapping[str, Any] | None) -> None:
        """Host drive ``name`` too (a device that names this soft-PLC): its DB pair, its own
        program instance and V90 model, from its ``emulator:`` options (its
        :data:`PLC_OPTIONS` are this PLC's; :meth:`check_share` checks them and the tags).
        A name already hosted is that drive again (a device reopened): nothing changes."""
        if name in self._stations:
            return
        key = f"devices.{name}"
        opts: V90EmulatorOptions = options_of(V90EmulatorOptions, options, f"{key}.emulator")
        tags = TagMap.from_options(opts.tags, f"{key}.tags")
        for station in self._stations.values():
            where = tag_overlap(tags, station.tags)
            if where is not None:
                raise ConfigError(f"{key}.tags", f"clear of devices.{station.name}.tags on the "
                                  f"same PLC (each drive its own DB bytes; both use {where})",
                                  where)
        self._host(_Station(name, tags, opts.v90_params(), opts.load_propeller(),
                            opts.sto_active, opts.heartbeat_timeout_s))

    def _host(self, station: _Station) -> None:
        """Give ``station`` its DB bytes (a new DB registered with the running server, one
        another drive uses lengthened in place under its lock) and add it to the scan."""
        with self._lock:
            server = self._server
            for db, size in station.tags.needed_sizes().items():
                buf = self._dbs.get(db)
                if buf is None:
                    buf = self._dbs[db] = bytearray(size)
                    if server is not None:
                        server.register_area(SrvArea.DB, db, buf)
                elif len(buf) < size:
                    lock = self._area_locks.get(db)
                    with lock if lock is not None else contextlib.nullcontext():
                        buf.extend(bytes(size - len(buf)))
            if server is not None:
                self._area_locks = server.db_locks(self._dbs)
            if "cpu_stop" in self._until:
                self._stop_program(station)
            self._stations[station.name] = station

    def member(self, name: str, method: str, *args: Any, **kwargs: Any) -> Any:
        """Call ``method`` (one of :data:`MEMBER_METHODS`) as hosted drive ``name`` sees it:
        ``inject`` applies drive_fault and heartbeat_freeze to that drive only (the PLC's
        kinds, cpu_stop, link_down, reply_latency, hit every drive; ``clear`` ends those and
        this drive's), the accessors report that drive. What a device sharing the PLC reaches
        through its :class:`drivers.emulation.EmulatorShare`."""
        if name not in self._stations:
            raise KeyError(f"{name} is not a drive of this PLC ({', '.join(self._stations)})")
        if method not in MEMBER_METHODS:
            raise AttributeError(f"{method} (a drive reaches {', '.join(sorted(MEMBER_METHODS))})")
        with self._member_lock:
            self._target = name
            try:
                return getattr(self, method)(*args, **kwargs)
            finally:
                self._target = None

    def _addressed(self) -> _Station:
        """The drive a call addresses: a member's (:meth:`member`), else the first one."""
        target = self._target
        return self._stations[target] if target is not None else next(
            iter(self._stations.values()))

    def drives(self) -> list[str]:
        """The names of the drives this PLC hosts, in the order they joined."""
        with self._lock:
            return list(self._stations)

    # -- life cycle -------------------------------------------------------------------------

    def _client_host(self) -> str:
        """Where the driver connects: the bound address, or loopback for a wildcard bind."""
        return HOST if ipaddress.ip_address(self.host).is_unspecified else self.host

    def planned_url(self) -> str:
        """The URL the production driver will open, without starting anything (no I/O): the
        port is a placeholder until :meth:`start` has bound one. ``hil check`` uses it."""
        return self.url or f"s7://{self._client_host()}:{self.port or 1102}?rack=0&slot=1"

    def start(self) -> str:
        """Bind 127.0.0.1, start the scan, return ``s7://127.0.0.1:PORT?rack=0&slot=1``."""
        if self.url is not None:
            return self.url
        server = _TrackingServer()
        with self._lock:
            for db, buf in self._dbs.items():
                server.register_area(SrvArea.DB, db, buf)
        server.set_events_callback(self._on_event)
        try:
            server.start_to(self.host, self.port)
        except Exception as err:
            raise DeviceConnectionError(
                f"{self.name}: the V90 emulator cannot listen on {self.host}:{self.port}: {err}"
            ) from err
        assert server.server_socket is not None
        self.port = server.server_socket.getsockname()[1]
        with self._lock:
            self._server = server
            self._area_locks = server.db_locks(self._dbs)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"hil-v90-scan-{self.name}",
                                        daemon=True)
        self._thread.start()
        if not ipaddress.ip_address(self.host).is_loopback:
            logging.getLogger("hil.emulator").warning(
                "hil: warning: the %s V90 emulator listens on %s:%d, reachable from other "
                "machines (devices.%s.emulator.host)", self.name, self.host, self.port,
                self.name)
        self.url = f"s7://{self._client_host()}:{self.port}?rack=0&slot=1"
        return self.url

    def close(self) -> None:
        """Stop the scan and the server, drop clients, free the port; idempotent."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(5.0)
        with self._lock:
            server, self._server = self._server, None
            self._area_locks = {}
        if server is not None:
            server.refuse_until = math.inf
            server.drop_clients()
            server.stop()
            deadline = time.monotonic() + 5.0
            while server.client_threads_alive() and time.monotonic() < deadline:
                server.drop_clients()
                time.sleep(0.005)   # waiting for handler threads to exit, bounded
        self.url = None

    def __enter__(self) -> V90Emulator:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the scan -----------------------------------------------------------------------------

    def _run(self) -> None:
        last = next_t = time.monotonic()
        while not self._stop.wait(max(0.0, next_t - time.monotonic())):
            now = time.monotonic()
            self._scan(now, now - last)
            last = now
            next_t += self.scan_s
            if next_t < now:          # overran (the VM paused): skip, do not catch up
                next_t = now + self.scan_s

    def _scan(self, now: float, dt: float) -> None:
        """One PLC cycle: each drive's program instance in turn, on its own DB pair."""
        with self._lock:
            locks = self._area_locks
            if not locks:
                return
            self._expire(now)
            dbs = self._dbs
            for station in self._stations.values():
                program = station.program
                if not program.cpu_running:
                    program.idle(dt)
                    continue
                cmd_block, sts_block = station.tags.command, station.tags.status
                with locks[cmd_block.db]:   # the lock the server holds while it reads/writes
                    command = bytes(dbs[cmd_block.db][cmd_block.start:
                                                      cmd_block.start + cmd_block.size])
                status = program.scan(command, now, dt)
                with locks[sts_block.db]:
                    dbs[sts_block.db][sts_block.start:sts_block.start + sts_block.size] = status

    def _on_event(self, event: SrvEvent) -> None:
        """Runs in the server's client thread before each reply: records each write (what a
        client wrote where) and adds the injected latency."""
        if event.EvtCode == EVC_DATA_WRITE:
            self._record_write(event.EvtParam2, event.EvtParam3, event.EvtParam4)
        latency = self._latency_s
        if latency > 0.0 and event.EvtCode in (EVC_DATA_READ, EVC_DATA_WRITE):
            time.sleep(latency)   # the injected fault itself, not synchronisation

    def _record_write(self, db: int, start: int, size: int) -> None:
        buf = self._dbs.get(db)
        lock = self._area_locks.get(db)
        data = b""
        if buf is not None and lock is not None:
            with lock:
                data = bytes(buf[start:start + size])
        with self._writes_lock:
            self._write_count += 1
            self._writes.append({"db": db, "start": start, "size": size, "data": data})

    # -- faults --------------------------------------------------------------------------------

    FAULTS: ClassVar[FaultTable] = FaultTable("v90", CATALOGUE)
    """The faults this emulator applies (``inject``), read by :mod:`hil.config.faults` too. A
    ``duration_s`` of 0 or absent lasts until ``clear``. drive_fault and heartbeat_freeze are
    a drive's (the addressed one, :meth:`member`); cpu_stop, link_down and reply_latency the
    PLC's, so they hit every drive it hosts."""

    def inject(self, fault: str, *args: Any, **params: Any) -> None:
        """Apply fault ``fault`` with its parameters (:data:`FAULTS`, positional or by name)."""
        self.FAULTS.apply(self, fault, args, params)

    @staticmethod
    def _timed(until: dict[str, float], kind: str, duration_s: float) -> None:
        """Mark fault ``kind`` active in ``until`` for ``duration_s`` [s] (0: until ``clear``)."""
        now = time.monotonic()
        until[kind] = now + duration_s if duration_s > 0.0 else math.inf

    @staticmethod
    def _stop_program(station: _Station) -> None:
        station.program.cpu_running = False
        station.drive.raise_fault(1910, persistent=True)

    @FAULTS.kind("cpu_stop")
    def _fault_cpu_stop(self, duration_s: float = 0.0) -> None:
        with self._lock:
            for station in self._stations.values():
                self._stop_program(station)
            if self._server is not None:
                self._server.set_cpu_status(CPU_STOP)
            self._timed(self._until, "cpu_stop", duration_s)

    @FAULTS.kind("drive_fault", "code")
    def _fault_drive_fault(self, code: int) -> None:
        with self._lock:
            self._addressed().drive.raise_fault(code)

    @FAULTS.kind("heartbeat_freeze", "duration_s")
    def _fault_heartbeat_freeze(self, duration_s: float = 0.0) -> None:
        with self._lock:
            station = self._addressed()
            station.program.heartbeat_frozen = True
            self._timed(station.until, "heartbeat_freeze", duration_s)

    @FAULTS.kind("link_down")
    def _fault_link_down(self, duration_s: float = 0.0) -> None:
        with self._lock:
            self._timed(self._until, "link_down", duration_s)
            if self._server is not None:
                self._server.refuse_until = self._until["link_down"]
                self._server.drop_clients()

    @FAULTS.kind("reply_latency")
    def _fault_reply_latency(self, latency_s: float, duration_s: float = 0.0) -> None:
        with self._lock:
            self._latency_s = latency_s
            self._timed(self._until, "reply_latency", duration_s)

    @FAULTS.kind("clear")
    def _fault_clear(self) -> None:
        """End the PLC's faults and the addressed drive's (every drive's, called directly)."""
        with self._lock:
            for kind in list(self._until):
                self._end(kind)
            stations = (list(self._stations.values()) if self._target is None
                        else [self._addressed()])
            for station in stations:
                for kind in list(station.until):
                    self._end_drive(station, kind)
                station.drive.release_fault()

    def _expire(self, now: float) -> None:
        for kind, until in list(self._until.items()):
            if now >= until:
                self._end(kind)
        for station in self._stations.values():
            for kind, until in list(station.until.items()):
                if now >= until:
                    self._end_drive(station, kind)

    def _end(self, kind: str) -> None:
        del self._until[kind]
        if kind == "cpu_stop":
            for station in self._stations.values():
                station.program.cpu_running = True
                station.program.restart()
                station.drive.release_fault()
            if self._server is not None:
                self._server.set_cpu_status(CPU_RUN)
        elif kind == "link_down" and self._server is not None:
            self._server.refuse_until = 0.0
        elif kind == "reply_latency":
            self._latency_s = 0.0

    @staticmethod
    def _end_drive(station: _Station, kind: str) -> None:
        del station.until[kind]
        if kind == "heartbeat_freeze":
            station.program.heartbeat_frozen = False

    # -- read-only accessors (methods, so EmulatorProcess.call reaches them) -------------------

    def shaft_speed_rad_s(self) -> float:
        """The emulated shaft's actual speed [rad/s]."""
        with self._lock:
            return self._addressed().drive.speed_rad_s

    def state(self) -> str:
        """The drive's PROFIdrive state (``operation_enabled``, ``fault``, ...)."""
        with self._lock:
            return self._addressed().drive.state.value

    def writes(self) -> dict[str, Any]:
        """Every client write so far: ``count`` and the last :data:`WRITES_KEPT` of them
        (``db``, ``start``, ``size``, the ``data`` as it stood after the write); for a member
        (:meth:`member`), the writes to its command block's DB only."""
        with self._writes_lock:
            count, last = self._write_count, list(self._writes)
        if self._target is None:
            return {"count": count, "last": last}
        db = self._stations[self._target].tags.command.db
        mine = [w for w in last if w["db"] == db]
        return {"count": len(mine), "last": mine}

    def db_bytes(self, db: int) -> bytes:
        """The present content of data block ``db`` (the whole mapped part)."""
        lock = self._area_locks.get(db)
        with lock if lock is not None else contextlib.nullcontext():
            return bytes(self._dbs[db])

    def snapshot(self) -> dict[str, Any]:
        """Everything a test may want to look at, as plain values (the addressed drive's)."""
        with self._lock:
            station = self._addressed()
            d, p = station.drive, station.program
            return {"state": d.state.value, "speed_rad_s": d.speed_rad_s,
                    "torque_nm": d.torque_nm, "rfg_rad_s": d.rfg_rad_s,
                    "fault_code": d.fault_code, "status_word": d.status_word(),
                    "link_active": p.link_active, "link_lost": p.link_lost,
                    "cpu_running": p.cpu_running, "plc_heartbeat": p.heartbeat,
                    "faults": sorted({*self._until, *station.until})}


_CONTRACT: type[Emulator] = V90Emulator
"""mypy checks here that the emulator keeps the :class:`~drivers.contracts.Emulator` contract."""
