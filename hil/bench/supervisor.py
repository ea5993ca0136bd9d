"""The supervisor: starts the bench's processes in order, watches them, records, stops them.

Order: shared memory; the plant process (publishes the initial state, reports ready) and the
controller process (opens the devices and their emulators, reports ready), started together;
then, once both are ready, ``go`` with a common start time ``t0`` a little ahead. While the
run lasts, every ``POLL_S`` it moves the tick rows from the ring to the writer of
``ticks.parquet`` (a child process in its own session, which finishes the file even when this
one is killed: :class:`hil.data.parquet_ticks.BackgroundParquetWriter`), the
children's events into ``events.jsonl``, checks that
both processes are alive and their heartbeats advance, and turns Ctrl-C into a stop request.
The controller ends the run (its safe sequence) and reports; then the plant is stopped, both
are reaped (killed if they do not exit in time), the shared memory is unlinked.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any

import numpy as np

from hil.bench.child import child_context
from hil.bench.controller_process import controller_main
from hil.bench.layout import (
    WORDS,
    BenchJob,
    ProcState,
    ShmNames,
    Stop,
    feedback_layout,
    roles,
    row_layout,
)
from hil.bench.messages import (
    EXIT_ERROR,
    EXIT_INTERRUPTED,
    EXIT_SAFETY_STOP,
    PLANT_STOPPED,
    ControllerDone,
    Event,
    Failed,
    PlantDone,
    Ready,
    Stats,
)
from hil.bench.plant_process import plant_main
from hil.bench.safety import SAFE_TRIES
from hil.config.bench import BenchSettings
from hil.data.record import RunRecorder
from hil.data.rundir import RunStatus
from hil.realtime.clock import cpu_index
from hil.realtime.shm import RowRing, SeqlockBlock, WordBlock
from hil.realtime.witness import PAUSE_RECORD, HostPauses, PauseWitness, cpus_other_than
from hil.tick import LATENESS, STATE, device_latency_column

if TYPE_CHECKING:
    from drivers.base import Device
    from hil.config.loader import Config, DeviceSpec

POLL_S = 0.05
"""Period of the supervisor's watch [s]: rows, events, liveness, dashboard."""

FLUSH_S = 0.1
"""Longest time a row stays in the supervisor's memory once drained from the ring, before it
is handed to the table's writer process [s]: a ``kill -9`` of the supervisor loses at most this
plus one watch period (``POLL_S``) of rows, 0.15 s, whatever the tick rate (flushed by time,
not volume); the writer keeps what it received and finishes the file."""

REAP_TIMEOUT_S = 5.0
"""How long a child may take to exit once told to, before it is killed [s]."""

CONTROLLER_GRACE_S = 0.5
"""The supervisor declares the controller lost after ``bench.heartbeat_timeout_s`` plus this
[s]: a controller that resumes sooner stops the run itself, naming its stall and what the
devices did meanwhile (their own watchdogs, the PLC's or the drive's, have made them safe
first); one that does not is killed and the devices are made safe from here."""

HOST_PAUSE_EVENT_S = 0.02
"""A host pause at least this long is a ``host_pause`` event (shorter ones, frequent on a
virtual machine, are only counted in ``metrics.json``) [s]."""

@dataclass
class Outcome:
    """How a run ended: ``status`` completed|interrupted|faulted, the one-sentence ``reason``,
    the exit code, and what the processes reported."""

    status: str = RunStatus.FAULTED
    reason: str = ""
    exit_code: int = EXIT_ERROR
    device_stats: dict[str, Any] = field(default_factory=dict)
    cpu_s: dict[str, float | None] = field(default_factory=dict)
    wall_s: float = 0.0
    safe: dict[str, Any] = field(default_factory=dict)
    notices: list[str] = field(default_factory=list)
    rows: np.ndarray | None = None
    overruns: int = 0
    missed_cycles: int = 0
    plant_overruns: int = 0
    rows_dropped: int = 0
    host_pauses: list[tuple[float, float]] | None = None
    """The pauses of the host the witness saw, (start [s, monotonic], length [s]); None when no
    witness watched."""
    t0_monotonic: float | None = None
    """When the first tick was due [s, monotonic]."""
    stalls: list[dict[str, Any]] = field(default_factory=list)
    """The controller's ``stall`` events."""
    excused_overruns: int = 0


Snapshot = Callable[[Mapping[str, Any]], Any]
"""``on_snapshot(snapshot)``: the dashboard's update, a few times a second."""


def _stopped(pid: int | None) -> bool:
    """Whether process ``pid`` is stopped (state ``T``: SIGSTOP, a debugger), from /proc."""
    if pid is None:
        return False
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("T", "t")
    except (OSError, IndexError):
        return False


class Supervisor:
    """Runs one bench (see the module docstring). ``run()`` returns the :class:`Outcome`."""

    def __init__(self, config: Config, settings: BenchSettings, duration_s: float,
                 recorder: RunRecorder, faults: list[Any] | None = None,
                 on_snapshot: Snapshot | None = None) -> None:
        self.config = config
        self.settings = settings
        self.duration_s = duration_s
        self.recorder = recorder
        self.faults = list(faults or [])
        self.on_snapshot = on_snapshot
        self.device_names = list(config.devices)
        self.layout = row_layout(config)
        self.columns = self.layout.names
        self._i_tick, self._i_t = self.layout.indices(("tick", "t"))
        self.kept_columns = self.layout.kept
        """The columns kept in memory for the end-of-run metrics (:attr:`hil.tick.Field.kept`:
        what the metrics read, the lateness and the latencies; every column is in the tick
        table, and only there: a long 500 Hz run stays small in memory)."""
        self._keep = [self.columns.index(c) for c in self.kept_columns]
        self.outcome = Outcome()
        self.interrupted = False
        self.interrupt_reason = ""
        self._stop_sent = False
        self._chunks: list[np.ndarray] = []
        self._last_row: tuple[float, ...] | None = None
        self._device_counters: dict[str, Any] = {}
        self._controller_done = False
        self._plant_done = False
        self._pids: dict[str, int] = {}
        writer_pid = recorder.writer_pid
        if writer_pid is not None:  # the tick table's writer process (the started event's)
            self._pids["writer"] = writer_pid
        self._flushed_at = time.monotonic()
        self._table_error: str | None = None
        """Why the tick table could not be written (its writer died), once it could not."""
        self._fallback_done = False
        self._started = False
        self._controller_hung = False
        """The controller stayed silent and RUNNING after the stop request: it is killed at
        once and the supervisor commands the safe state itself."""
        self.last_snapshot: dict[str, Any] = {}
        """The last snapshot given to ``on_snapshot`` (the dashboard)."""

    # -- public -----------------------------------------------------------------------------

    def interrupt(self, reason: str = "interrupted by the user (Ctrl-C)") -> None:
        """Ask for an orderly stop (Ctrl-C, SIGTERM); safe to call from a signal handler."""
        if not self.interrupted:
            self.interrupt_reason = reason
        self.interrupted = True

    def run(self) -> Outcome:
        """Start, watch and stop everything; always returns with every child reaped and the
        shared memory unlinked."""
        started = time.monotonic()
        cpu_started = time.process_time()
        settings = self.settings
        capacity = max(64, int(settings.ring_s * settings.control_rate_hz))
        blocks: list[Any] = []
        procs: dict[str, mp.process.BaseProcess] = {}
        conns: dict[str, Connection] = {}
        self.witness: PauseWitness | None = None
        try:
            state = SeqlockBlock.create(STATE)
            blocks.append(state)
            feedback = SeqlockBlock.create(feedback_layout(self.config))
            blocks.append(feedback)
            words = WordBlock.create(WORDS)
            blocks.append(words)
            ring = RowRing.create(len(self.columns), capacity)
            blocks.append(ring)
            self.words, self.ring = words, ring
            pauses_name = None
            if settings.host_pause_witness:
                pauses = SeqlockBlock.create(PAUSE_RECORD)
                blocks.append(pauses)
                pauses_name = pauses.name
            job = BenchJob(self.config, settings,
                           ShmNames(state.name, feedback.name, words.name, ring.name,
                                    len(self.columns), capacity, pauses_name),
                           self.duration_s, os.getpid(), self.faults)
            self._start_and_watch(job, procs, conns)
        finally:
            self._reap(procs, conns)
            if self.witness is not None:
                self.outcome.host_pauses = self.witness.stop()
                self._pause_events()
                if self._pause_reader is not None:
                    self._pause_reader.close()
            if self.ring is not None:
                self._drain_rows()
                self.outcome.rows_dropped = self.ring.dropped
            for conn in conns.values():
                conn.close()
            for block in reversed(blocks):
                block.close()
            self.outcome.wall_s = time.monotonic() - started
            self.outcome.cpu_s["supervisor"] = time.process_time() - cpu_started
            self.outcome.rows = (np.vstack(self._chunks) if self._chunks
                                 else np.empty((0, len(self.kept_columns))))
        return self.outcome

    # -- start-up -----------------------------------------------------------------------------

    words: WordBlock
    ring: RowRing | None = None

    def _spawn(self, name: str, target: Callable[..., None], job: BenchJob,
               procs: dict[str, mp.process.BaseProcess], conns: dict[str, Connection]) -> None:
        ctx = child_context()   # forked by a server that ignores Ctrl-C for its children
        parent, child = ctx.Pipe(duplex=False)
        process = ctx.Process(target=target, args=(job, child), name=f"hil-{name}")
        process.start()
        child.close()
        procs[name], conns[name] = process, parent
        self._pids[name] = process.pid or 0
        self.event("process_started", process=name, pid=process.pid)

    def _await_ready(self, name: str, process: mp.process.BaseProcess, conn: Connection,
                     timeout_s: float) -> Ready | None:
        """The child's ``ready`` message, or None after recording why it never came."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.interrupted:
                self.fail(RunStatus.INTERRUPTED, f"{self.interrupt_reason} during start-up",
                          EXIT_INTERRUPTED)
                return None
            if conn.poll(POLL_S):
                try:
                    message = conn.recv()
                except (EOFError, OSError):
                    break
                if isinstance(message, Ready):
                    return message
                if isinstance(message, Event):
                    self._child_event(message)
                    continue
                if isinstance(message, Failed):
                    self.fail(RunStatus.FAULTED, message.reason, EXIT_ERROR
                              if message.exit_code is None else message.exit_code)
                    if name == "controller":
                        self._controller_done = True  # it reported, and closed its devices
                        self.event("traceback", process=name, text=message.traceback)
                    return None
            elif not process.is_alive():
                break
        if not process.is_alive():
            self.fail(RunStatus.FAULTED, f"the {name} process exited during start-up "
                      f"(exit code {process.exitcode})", EXIT_SAFETY_STOP)
        else:
            self.fail(RunStatus.FAULTED, f"the {name} process did not get ready within "
                      f"{timeout_s:g} s", EXIT_SAFETY_STOP)
        return None

    def _start_and_watch(self, job: BenchJob, procs: dict[str, mp.process.BaseProcess],
                         conns: dict[str, Connection]) -> None:
        settings = self.settings
        # both start at once (their imports take the time); the controller touches the plant's
        # state only after go, which waits for both
        self._spawn("plant", plant_main, job, procs, conns)
        self._spawn("controller", controller_main, job, procs, conns)
        if job.shm.pauses is not None:
            self._start_witness(job.shm.pauses)
        ready = self._await_ready("plant", procs["plant"], conns["plant"],
                                  settings.start_timeout_s)
        if ready is None:
            return
        self._notices(ready.notices)
        ready = self._await_ready("controller", procs["controller"], conns["controller"],
                                  settings.start_timeout_s)
        if ready is None:
            return
        self._notices(ready.notices)
        for device, pid in ready.emulator_pids.items():
            self._pids[f"emulator:{device}"] = pid
        words = self.words
        t0 = time.monotonic() + settings.start_lead_s
        self.outcome.t0_monotonic = t0
        words.f[words.slot("t0")] = t0
        words.u[words.slot("go")] = 1
        self._started = True
        shm = job.shm
        blocks = [shm.state, shm.feedback, shm.words, shm.ring]
        if shm.pauses is not None:   # every block the run holds, for a cleanup after kill -9
            blocks.append(shm.pauses)
        self.event("started", rate_hz=settings.control_rate_hz, duration_s=self.duration_s,
                   pids=dict(self._pids), shm=blocks, t0_monotonic=t0,
                   ring={"name": shm.ring, "width": shm.ring_width,
                         "capacity": shm.ring_capacity})  # for a read-only peek (hil scope)
        self._watch(procs, conns)

    _pause_reader: HostPauses | None = None
    _pauses_reported = 0

    def _start_witness(self, block: str) -> None:
        """Start the host-pause witness off the controller's CPU, one SCHED_FIFO priority
        below the controller's (it sleeps 1 ms at a time), publishing into ``block``."""
        rt = self.settings.realtime
        priority = max(1, rt.controller_fifo_priority - 1) if rt.controller_fifo_priority \
            else None
        witness = PauseWitness(fifo_priority=priority,
                               cpus=cpus_other_than(cpu_index(rt.controller_cpu)),
                               publish=block, context=child_context())
        witness.start()
        self.witness = witness
        if witness.pid is not None:
            self._pids["witness"] = witness.pid
        self._pause_reader = HostPauses(block)

    def _pause_events(self) -> None:
        """A ``host_pause`` event for each new pause of at least :data:`HOST_PAUSE_EVENT_S`
        the witness published since the last call."""
        reader = self._pause_reader
        if reader is None:
            return
        count, _, _, recent = reader.read()
        new = recent[max(0, len(recent) - (count - self._pauses_reported)):]
        self._pauses_reported = count
        t0 = self.outcome.t0_monotonic
        for start, length in new:
            if length >= HOST_PAUSE_EVENT_S:
                self.event("host_pause", length_s=round(length, 4),
                           at_s=None if t0 is None else round(start - t0, 4))

    def _notices(self, notices: list[str]) -> None:
        for notice in notices:
            self.outcome.notices.append(notice)
            self.event("notice", message=notice)

    # -- the watch --------------------------------------------------------------------------

    def _watch(self, procs: dict[str, mp.process.BaseProcess],
               conns: dict[str, Connection]) -> None:
        settings, words = self.settings, self.words
        i_beat = words.slot("controller_heartbeat")
        last_beat, beat_at = -1, time.monotonic()
        give_up_at = (time.monotonic() + self.settings.start_lead_s + self.duration_s
                      + 30.0)
        stop_deadline: float | None = None
        stop_sent_at = float("inf")
        watched_at = time.monotonic()
        while not self._controller_done:
            now = time.monotonic()
            if now - watched_at > settings.heartbeat_timeout_s:
                # this process itself did not run for that long (the host paused): it cannot
                # tell how long the controller was silent, so its silence counts from now
                beat_at = max(beat_at, now)
            watched_at = now
            self._drain_rows()
            self._drain(conns)
            self._pause_events()
            if self._controller_done:
                break
            if self.interrupted:
                self.request_stop(Stop.INTERRUPTED, self.interrupt_reason)
            if not self._plant_done and not procs["plant"].is_alive():
                self.request_stop(Stop.FAULT, f"the plant process died (exit code "
                                  f"{procs['plant'].exitcode})")
            if not procs["controller"].is_alive():
                self._drain(conns)
                if not self._controller_done:
                    self.fail(RunStatus.FAULTED, f"the controller process died (exit code "
                              f"{procs['controller'].exitcode})", EXIT_SAFETY_STOP)
                    self._fallback_safe()
                break
            beat = int(words.u[i_beat])
            running = words.u[words.slot("controller_state")] == ProcState.RUNNING
            if beat != last_beat:
                last_beat, beat_at = beat, now
            elif now - beat_at > settings.heartbeat_timeout_s + CONTROLLER_GRACE_S and running:
                self.request_stop(Stop.FAULT, f"the controller's heartbeat stopped for "
                                  f"{now - beat_at:.2f} s")
            if self._stop_sent and stop_deadline is None:
                stop_deadline = now + settings.safe_timeout_s + REAP_TIMEOUT_S
                stop_sent_at = now
            if (self._stop_sent and running and beat_at < stop_sent_at
                    and now - stop_sent_at > settings.heartbeat_timeout_s):
                # silent since before the stop request and still not STOPPING: hung, not busy
                # with its safe sequence, so waiting for it only leaves the actuators where
                # they are
                self._controller_hung = True
                self.fail(RunStatus.FAULTED, self.outcome.reason
                          or "the controller hung and was killed", EXIT_SAFETY_STOP)
                break
            if now > give_up_at:
                self.request_stop(Stop.FAULT, "the run did not end in time")
            if stop_deadline is not None and now > stop_deadline:
                self.fail(RunStatus.FAULTED, self.outcome.reason
                          or "the controller did not stop in time and was killed",
                          EXIT_SAFETY_STOP)
                break
            self._snapshot("stopping" if self._stop_sent else "running")
            time.sleep(POLL_S)  # the watch's pace; children report through pipes and shm

    def request_stop(self, code: Stop, reason: str) -> None:
        """Ask the controller to end the run (once); the first reason is kept."""
        if self._stop_sent:
            return
        self._stop_sent = True
        status = RunStatus.INTERRUPTED if code == Stop.INTERRUPTED else RunStatus.FAULTED
        exit_code = EXIT_INTERRUPTED if code == Stop.INTERRUPTED else EXIT_SAFETY_STOP
        self.fail(status, reason, exit_code)
        self.words.u[self.words.slot("stop")] = code
        self.event("stop_requested", reason=reason)

    def fail(self, status: str, reason: str, exit_code: int) -> None:
        """Record the outcome unless one is already recorded."""
        if not self.outcome.reason:
            self.outcome.status, self.outcome.reason = status, reason
            self.outcome.exit_code = exit_code

    # -- messages and rows ------------------------------------------------------------------

    def event(self, kind: str, **fields: Any) -> None:
        """An event of the supervisor, at the last tick recorded."""
        last = self._last_row
        tick, t = (int(last[self._i_tick]), last[self._i_t]) if last is not None else (0, 0.0)
        self.recorder.event(kind, tick, t, source="supervisor",
                            monotonic_s=round(time.monotonic(), 6), **fields)

    def _child_event(self, message: Event) -> None:
        if message.kind == "stall":
            self.outcome.stalls.append({"tick": int(message.tick), **message.fields})
        elif message.kind == "notice":
            self.outcome.notices.append(str(message.fields.get("message", "")))
        self.recorder.event(message.kind, int(message.tick), float(message.t), **message.fields)

    def _drain(self, conns: Mapping[str, Connection]) -> None:
        for name, conn in conns.items():
            try:
                while conn.poll(0):
                    self._handle(name, conn.recv())
            except (EOFError, OSError):
                continue

    def _handle(self, name: str, message: object) -> None:
        if isinstance(message, Event):
            self._child_event(message)
        elif isinstance(message, Stats):
            self._device_counters = message.counters
        elif isinstance(message, Failed):
            self.fail(RunStatus.FAULTED, message.reason, EXIT_SAFETY_STOP
                      if message.exit_code is None else message.exit_code)
            self.event("process_failed", process=name, reason=message.reason,
                       text=message.traceback)
            if name == "controller":
                self._controller_done = True
        elif isinstance(message, PlantDone):
            self._plant_done = True
            self.outcome.cpu_s["plant"] = message.cpu_s
            self.event("process_done", process="plant", reason=message.reason)
            if not self._stop_sent and message.reason != PLANT_STOPPED:
                self.request_stop(Stop.FAULT, message.reason)
        elif isinstance(message, ControllerDone):
            self._controller_done = True
            if (self._stop_sent and message.status != RunStatus.COMPLETED
                    and self.outcome.reason):
                pass  # the supervisor's reason for the stop is the run's reason
            else:
                self.outcome.status, self.outcome.reason = message.status, message.reason
                self.outcome.exit_code = message.exit_code
            self.outcome.device_stats = message.stats
            self.outcome.cpu_s.update(message.cpu_s)
            self.outcome.safe = message.safe
            self.event("process_done", process="controller", status=message.status,
                       reason=message.reason)

    def _drain_rows(self) -> None:
        ring = self.ring
        if ring is None:
            return
        rows = ring.drain()
        if self._table_error is None:
            try:
                for row in rows:
                    self.recorder.tick(row)
                now = time.monotonic()
                if now - self._flushed_at >= FLUSH_S:  # crash safety: rows reach the OS
                    self.recorder.ticks.flush()
                    self._flushed_at = now
            except OSError as err:   # the writer died: stop, the rows stay for the metrics
                self._table_error = str(err)
                self.event("tick_table_lost", error=str(err))
                self.request_stop(Stop.FAULT, f"the tick table could not be written: {err}")
        if not rows:
            return
        self._last_row = rows[-1]
        self._chunks.append(np.array(rows)[:, self._keep])

    def _snapshot(self, status: str) -> None:
        if self.on_snapshot is None or self._last_row is None:
            return
        snapshot: dict[str, Any] = dict(zip(self.columns, self._last_row, strict=True))
        words = self.words
        recent = self._chunks[-20:]
        kept = self.kept_columns
        lateness = (np.concatenate([c[:, kept.index(LATENESS)] for c in recent])
                    if recent else np.empty(0))
        i_t = kept.index("t")
        dt = 1.0 / self.settings.control_rate_hz
        span_s = float(recent[-1][-1, i_t] - recent[0][0, i_t]) + dt if recent else 0.0
        devices = {}
        for name in self.device_names:
            lat = np.concatenate([c[:, kept.index(device_latency_column(name))]
                                  for c in recent]) if recent else np.empty(0)
            lat = lat[np.isfinite(lat)]
            devices[name] = {"ok": True, "state": "ok", **self._device_counters.get(name, {}),
                             "latency_p50_us": float(np.percentile(lat, 50)) if lat.size
                             else None,
                             "latency_p99_us": float(np.percentile(lat, 99)) if lat.size
                             else None}
        snapshot.update({
            "duration_s": self.duration_s, "rate_hz": self.settings.control_rate_hz,
            "overruns": int(words.u[words.slot("overruns")]),
            "lateness_p50_us": float(np.percentile(lateness, 50)) if lateness.size else None,
            "lateness_p99_us": float(np.percentile(lateness, 99)) if lateness.size else None,
            "lateness_max_us": float(np.max(lateness)) if lateness.size else None,
            "devices": devices, "status": status, "stats_window": f"last {span_s:.1f} s"})
        self.last_snapshot = snapshot
        self.on_snapshot(snapshot)

    # -- shutdown ---------------------------------------------------------------------------

    def _fallback_safe(self) -> None:
        """The controller died owning the devices after the start: open each real device once
        more from here and command its safe state. (An emulator of an ``emu://`` device was the dead
        controller's child and stopped with it.)"""
        from hil.bench.safety import close_all, make_safe

        if self._fallback_done or not self._started:
            return  # before go, nothing was commanded: nothing to make safe
        self._fallback_done = True
        devices: dict[str, Device] = {}
        for name, spec in self.config.devices.items():
            if spec.url.lower().startswith("emu://"):
                continue
            device = self._open_for_safe_state(name, spec)
            if device is not None:
                devices[name] = device
        if not devices:
            return

        def events(kind: str, **fields: Any) -> None:
            self.event(kind, **fields)

        signals = {r.device: r.signal for r in roles(self.config) if r.device is not None}
        self.outcome.safe = make_safe(devices, set(), self.settings.safe_timeout_s, events,
                                      self.settings.reply_timeout_s, signals)
        close_all(devices, events)

    def _open_for_safe_state(self, name: str, spec: DeviceSpec) -> Device | None:
        """Open one real device for the fallback safe state, up to :data:`SAFE_TRIES` times: the
        dead owner's last request may still be answered on the line (a servo's late reply),
        which spoils the first open's identity check but not a second one."""
        from drivers.registry import open_device

        for attempt in range(1, SAFE_TRIES + 1):
            device = open_device(spec.url, name, spec.options, spec.emulator)
            try:
                device.open()
            except Exception as err:  # noqa: BLE001 - every device must be tried
                self.event("safe_state_failed", device=name, error=str(err), attempt=attempt)
                with contextlib.suppress(Exception):  # it did not open: only release the port
                    device.close()
                continue
            return device
        return None

    def _reap(self, procs: Mapping[str, mp.process.BaseProcess],
              conns: Mapping[str, Connection]) -> None:
        """Stop the controller first (it makes the devices safe), then the plant; kill what
        does not exit in time."""
        words = getattr(self, "words", None)
        if words is not None:
            words.u[words.slot("stop")] = words.u[words.slot("stop")] or Stop.COMPLETED
        controller = procs.get("controller")
        if controller is not None and self._controller_hung and controller.is_alive():
            self.event("process_killed", process="controller", pid=controller.pid,
                       reason="hung: no heartbeat and no safe sequence after the stop request")
            controller.kill()
            controller.join(REAP_TIMEOUT_S)
        if controller is not None:
            deadline = time.monotonic() + self.settings.safe_timeout_s + REAP_TIMEOUT_S
            while controller.is_alive() and time.monotonic() < deadline:
                self._drain_rows()
                self._drain(conns)
                controller.join(POLL_S)
            self._drain(conns)
        if words is not None:
            words.u[words.slot("plant_stop")] = 1
            self.outcome.overruns = int(words.u[words.slot("overruns")])
            self.outcome.missed_cycles = int(words.u[words.slot("missed_cycles")])
            self.outcome.plant_overruns = int(words.u[words.slot("plant_overruns")])
        for name, process in procs.items():
            if not _stopped(process.pid):   # a stopped process cannot exit: no wait for it
                process.join(REAP_TIMEOUT_S)
            if process.is_alive():
                self.event("process_killed", process=name, pid=process.pid,
                           **({"reason": "stopped (SIGSTOP): it could not exit"}
                              if _stopped(process.pid) else {}))
                process.kill()
                process.join(REAP_TIMEOUT_S)
            self._drain(conns)
            if name == "controller" and not self._controller_done:
                self.fail(RunStatus.FAULTED, f"the controller process ended without reporting "
                          f"(exit code {process.exitcode})", EXIT_SAFETY_STOP)
                self._fallback_safe()
            process.close()
