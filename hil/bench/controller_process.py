"""The controller process: the real-time control tick, and the only owner of the devices.

Start-up: open every device (``emu://`` URLs start their emulator processes here, as children
of this process), then ask for SCHED_FIFO / affinity / mlockall (and FIFO for the emulators'
threads), report ready, wait for the supervisor's ``go`` and its start time ``t0``; build the
controller, then enable the drives and keep their links alive until ``t0``.

Each tick, on the spinning :class:`~hil.realtime.clock.PeriodicClock`: read the plant state
(seqlock; the controller steers on the measured state, :mod:`hil.bench.plant_process`),
``controller.step``, allocate (tau_u, tau_r) to one setpoint per declared actuator
(:mod:`hil.bench.actuation`), exchange with each actuator's device due this tick (all but the
first in worker threads, overlapping the first one's: :mod:`hil.bench.exchange`), publish what
the devices reported to the plant,
push the tick's row into the ring for the recorder, beat the heartbeat, apply due faults, check
the stop conditions. Any end -- completed, interrupted, a device fault, a stale plant, an
overrun storm, SIGTERM from the death of the supervisor -- runs :func:`hil.bench.safety.make_safe`
and closes the devices before the process reports ``done``.
"""

from __future__ import annotations

import math
import os
import time
import traceback
from array import array
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any

from controller.base import OUTPUT_FIELDS, ControlOutput
from controller.contract import diagnostic_getter
from drivers.base import Device
from drivers.contracts import Drive
from drivers.emulation import EmulatorProcess
from drivers.wire import SerialLineUser
from hil.bench.actuation import build_allocation
from hil.bench.child import enter_child
from hil.bench.exchange import Attempt, BackgroundExchange, attempt
from hil.bench.layout import (
    WORDS,
    BenchJob,
    ProcState,
    Role,
    Stop,
    bench_row_of,
    feedback_layout,
    roles,
)
from hil.bench.messages import (
    EXIT_COMPLETED,
    EXIT_CONTROLLER_FAULT,
    EXIT_ERROR,
    EXIT_INTERRUPTED,
    EXIT_SAFETY_STOP,
    ControllerDone,
    Event,
    Failed,
    Message,
    Ready,
    Stats,
)
from hil.bench.safety import OverrunStorm, close_all, make_safe
from hil.data.rundir import RunStatus
from hil.errors import (
    ControllerError,
    DeviceError,
    DeviceFaultError,
    HeartbeatLostError,
    HilError,
    SafetyStop,
    StallStop,
)
from hil.realtime.clock import (
    PeriodicClock,
    RealtimeRequest,
    configure_realtime,
    cpu_index,
    fifo_for_process,
)
from hil.realtime.shm import RowRing, SeqlockBlock, WordBlock
from hil.realtime.stall import Stall, StallWatch
from hil.realtime.witness import HostPauses, pause_explains_overrun
from hil.tick import STATE

if TYPE_CHECKING:
    from hil.bench.fault_injection import FaultInjector
    from plant.params import State

GO_POLL_S = 0.001

KEEPALIVE_S = 0.02
"""Period of the zero-setpoint exchanges that keep an enabled drive's link alive until the
first tick [s]."""

COMPLETED, INTERRUPTED, FAULTED = RunStatus.COMPLETED, RunStatus.INTERRUPTED, RunStatus.FAULTED

STALL_AFTERMATH_S = 2.0
"""For this long after a stall, a device that fails is reported as the stall's consequence
(a drive's own watchdog, 0.5 s by default, trips during the stall; its fault is read once
the exchanges resume) [s]."""
WITNESS_CATCH_UP_S = 0.01
"""How long a stall that no host pause explains waits for the witness before it is named the
controller's [s]: after a pause of the whole host the controller (SCHED_FIFO) may see its stall
before the witness (on another CPU, waking every 1 ms) has published the pause."""
PAUSE_MARGIN_S = 0.005
"""How far a host pause the witness saw may lie from a stall or an overrun and still explain
it (both are judged by wakes a few milliseconds apart) [s]."""


@dataclass(frozen=True)
class Exchange:
    """One driven actuator's exchange: its place in the setpoint and feedback records
    (``index``), its device's name and driver, the signal exchanged, every how many ticks
    (``divider``) and the worker thread that runs it (None: the control thread)."""

    index: int
    name: str
    device: Device
    signal: str
    divider: int
    worker: BackgroundExchange | None


class Outbox:
    """Messages to the supervisor over a pipe; a dead supervisor makes sending a no-op."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn
        self.alive = True
        self.tick = 0
        self.t = 0.0

    def send(self, message: Message) -> None:
        if not self.alive:
            return
        try:
            self.conn.send(message)
        except (OSError, ValueError):
            self.alive = False

    def event(self, kind: str, tick: int | None = None, t: float | None = None,
              **fields: Any) -> None:
        """An event for ``events.jsonl`` at ``tick``/``t`` (default: the current tick)."""
        self.send(Event(kind, self.tick if tick is None else tick, self.t if t is None else t,
                        fields))



def _process_cpu_s(pid: int) -> float | None:
    """CPU time (user + system) of process ``pid`` so far [s], from /proc."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def controller_main(job: BenchJob, conn: Connection) -> None:
    """Entry point of the controller process."""
    terminated = enter_child(job.supervisor_pid)
    if terminated is None:
        return
    outbox = Outbox(conn)
    words = WordBlock.attach(job.shm.words, WORDS)
    blocks: list[WordBlock | SeqlockBlock | RowRing] = [words]
    devices: dict[str, Device] = {}
    try:
        state_block = SeqlockBlock.attach(job.shm.state, STATE)
        feedback = SeqlockBlock.attach(job.shm.feedback, feedback_layout(job.config))
        ring = RowRing.attach(job.shm.ring, job.shm.ring_width, job.shm.ring_capacity)
        blocks += [state_block, feedback, ring]
        loop = ControlLoop(job, outbox, words, state_block, feedback, ring, devices, terminated)
        loop.run()
    except Exception as err:  # noqa: BLE001 - reported to the supervisor as one sentence
        words.u[words.slot("controller_state")] = ProcState.FAILED
        outbox.send(Failed(str(err), traceback.format_exc(), err.exit_code)
                    if isinstance(err, HilError) else
                    Failed(f"the controller process failed: {err!r}", traceback.format_exc(),
                           EXIT_ERROR))
        close_all(devices, lambda kind, **f: outbox.event(kind, **f))
    finally:
        for block in blocks:
            block.close()
        conn.close()


def _longest_on_the_wire(devices: Sequence[Device]) -> int:
    """Index of the device with the longest wire time per exchange (its serial line's,
    :class:`drivers.wire.SerialLineUser`; none for a network device), the first on a tie."""
    seconds = []
    for device in devices:
        use = device.line_use() if isinstance(device, SerialLineUser) else None
        seconds.append(0.0 if use is None else use.seconds())
    return max(range(len(seconds)), key=lambda k: (seconds[k], -k)) if seconds else 0


class ControlLoop:
    """One bench run as seen by the controller process (see the module docstring)."""

    def __init__(self, job: BenchJob, outbox: Outbox, words: WordBlock,
                 state_block: SeqlockBlock, feedback: SeqlockBlock, ring: RowRing,
                 devices: dict[str, Device], terminated: list[int]) -> None:
        self.job = job
        self.settings = job.settings
        self.outbox = outbox
        self.words = words
        self.state_block = state_block
        self.feedback = feedback
        self.ring = ring
        self.devices = devices
        self.terminated = terminated
        self.failed: set[str] = set()
        self.last_replies: dict[str, dict[str, float]] = {}
        self.misses: dict[str, int] = {}
        self.last_ok: dict[str, float] = {}
        self.reconnects: dict[str, int] = {}
        self.status = COMPLETED
        self.reason = ""
        self.exit_code = EXIT_COMPLETED
        self.stall_watch: StallWatch | None = None
        self.host_pauses: HostPauses | None = None
        self.stalls_seen = 0
        self.last_stall: tuple[Stall, str] | None = None
        """The latest stall, with the sentence that says what it was."""
        self.roles: tuple[Role, ...] = roles(job.config)
        """The declared actuators, in order, each with the device that drives it."""
        self.signal_of = {r.device: r.signal for r in self.roles if r.device is not None}
        """The setpoint signal exchanged with each device."""

    # -- start-up -------------------------------------------------------------------------

    def open_devices(self) -> None:
        """Build every configured device's driver, all at once (an ``emu://`` one starts its
        emulator process, ~1.5 s each: one after the other, those waits added up), then open
        them one by one in the config's order, so that a device that fails to open stops the
        start before any later one is connected or commanded (each one's signals are checked
        before any is opened; a stop asked meanwhile opens nothing more). What was built is in
        ``self.devices``, which the caller closes on a failure (with the emulators)."""
        from drivers.registry import open_device

        specs = self.job.config.devices
        with ThreadPoolExecutor(max_workers=max(1, len(specs)),
                                thread_name_prefix="hil-build") as pool:
            futures = {name: pool.submit(open_device, spec.url, name, spec.options,
                                         spec.emulator) for name, spec in specs.items()}
        errors: list[BaseException] = []
        for name, future in futures.items():
            error = future.exception()
            if error is None:
                self.devices[name] = future.result()
            else:
                errors.append(error)
        if errors:
            raise errors[0]
        for name, device in self.devices.items():
            wanted = self.signal_of.get(name)
            if wanted is not None and wanted not in device.setpoint_signals:
                actuator = next(r.actuator for r in self.roles if r.device == name)
                raise DeviceError(f"{name} ({specs[name].url}) takes "
                                  f"{list(device.setpoint_signals)}, not the '{wanted}' of the "
                                  f"actuator {actuator} it drives")
        for name, device in self.devices.items():
            if self.terminated or self.words.u[self.words.slot("stop")]:
                return   # stopped during start-up: open nothing more (run() then ends it)
            device.open()
            self.outbox.event("device_opened", tick=0, t=0.0, device=name, url=device.url,
                              model=device.model)

    def beat(self) -> None:
        """Advance the controller's heartbeat: the supervisor sees this process alive while it
        waits on something slow (a drive's enable, the keep-alive before the first tick)."""
        self.words.u[self.words.slot("controller_heartbeat")] += 1

    def enable_devices(self, t0: float) -> None:
        """Walk each drive's state machine to "operation enabled" (at zero setpoint), then
        keep exchanging the zero setpoint with it until the first deadline ``t0`` [s,
        monotonic]: a drive's PLC watches the PC heartbeat, which only exchanges advance.
        Every poll beats the heartbeat, so a drive that never enables ends in the driver's
        diagnosis (exit 3) and a hang in between still stops the beats."""
        drives = {name: device for name, device in self.devices.items()
                  if isinstance(device, Drive)}
        for name, device in drives.items():
            if self.settings.acknowledge_faults:
                state = device.read(self.settings.reply_timeout_s)
                self.beat()
                if state.get("fault"):
                    device.acknowledge_fault(on_poll=self.beat)
                    self.outbox.event("fault_acknowledged", tick=0, t=0.0, device=name,
                                      fault_code=state.get("fault_code"))
            try:
                device.enable(on_poll=self.beat)
            except DeviceFaultError as err:
                raise DeviceFaultError(f"{err} (--set bench.acknowledge_faults=true lets the "
                                       "bench do it at the start)") from err
            self.beat()
            self.outbox.event("device_enabled", tick=0, t=0.0, device=name)
        while drives and time.monotonic() < t0 - KEEPALIVE_S:
            for name, device in drives.items():
                signal_name = self.signal_of.get(name, device.setpoint_signals[0])
                device.exchange({signal_name: 0.0}, self.settings.reply_timeout_s)
            self.beat()
            time.sleep(min(KEEPALIVE_S, max(0.0, t0 - KEEPALIVE_S - time.monotonic())))

    def emulators(self) -> dict[int, list[str]]:
        """Each emulator process (pid) with the devices it serves: several for a shared one
        (two drives behind one soft-PLC), whose CPU and priority count once."""
        by_pid: dict[int, list[str]] = {}
        for name, pid in self.emulator_pids().items():
            by_pid.setdefault(pid, []).append(name)
        return by_pid

    def emulator_pids(self) -> dict[str, int]:
        """Process ids of the emulators the devices own."""
        pids = {}
        for name, device in self.devices.items():
            for resource in device.owned:
                if isinstance(resource, EmulatorProcess) and resource.pid is not None:
                    pids[name] = resource.pid
        return pids

    # -- the run ----------------------------------------------------------------------------

    def run(self) -> None:
        words, outbox, settings = self.words, self.outbox, self.settings
        u = words.u
        i_state = words.slot("controller_state")
        self.open_devices()
        rt = settings.realtime
        notices = configure_realtime(RealtimeRequest(
            fifo_priority=rt.controller_fifo_priority, cpu=cpu_index(rt.controller_cpu),
            lock_memory=rt.lock_memory, timer_slack=True), who="controller")
        if rt.emulator_fifo_priority:
            for pid, names in self.emulators().items():
                notices += fifo_for_process(pid, rt.emulator_fifo_priority,
                                            f"emulator {', '.join(names)}")
        u[i_state] = ProcState.READY
        outbox.send(Ready(notices, os.getpid(), self.emulator_pids()))
        while not u[words.slot("go")]:
            if u[words.slot("stop")] or self.terminated:
                self.status, self.reason = INTERRUPTED, "the run was stopped before it started"
                self.finish(cpu_s={})
                return
            self.beat()
            time.sleep(GO_POLL_S)
        u[i_state] = ProcState.RUNNING
        try:
            self.loop()
        except ControllerError as err:   # built or reset: the run has no tick of it
            self.controller_fault(str(err))
        except (DeviceError, SafetyStop) as err:
            self.stop(FAULTED, str(err), err.exit_code)
        except Exception as err:  # noqa: BLE001 - any failure of the tick ends in the safe state
            self.stop(FAULTED, f"the control tick failed: {err!r}", EXIT_ERROR)
            outbox.event("traceback", text=traceback.format_exc())
        u[i_state] = ProcState.STOPPING
        emulator_cpu = {f"emulator:{'+'.join(names)}": _process_cpu_s(p)
                        for p, names in self.emulators().items()}
        outcome = make_safe(self.devices, self.failed, settings.safe_timeout_s,
                            lambda kind, **f: outbox.event(kind, **f), settings.reply_timeout_s,
                            self.signal_of)
        self.finish(cpu_s=emulator_cpu, safe=outcome)

    def stop(self, status: RunStatus, reason: str, exit_code: int) -> None:
        """Record why the loop ends; the first reason given wins."""
        if not self.reason:
            self.status, self.reason, self.exit_code = status, reason, exit_code

    def finish(self, cpu_s: dict[str, float | None], safe: dict[str, Any] | None = None) -> None:
        """Close the devices, then report the outcome to the supervisor."""
        stats = {name: device.stats.snapshot() for name, device in self.devices.items()}
        close_all(self.devices, lambda kind, **f: self.outbox.event(kind, **f))
        cpu_s = {"controller": time.process_time(), **cpu_s}
        self.words.u[self.words.slot("controller_state")] = ProcState.DONE
        self.outbox.send(ControllerDone(self.status, self.reason, self.exit_code, stats, cpu_s,
                                        safe or {}))

    def settle(self, name: str, signal_name: str, outcome: Attempt) -> float:
        """Account for one device's exchange of this tick: store its latency [us] in the row
        (NaN when it failed) and return the reported value. Failed exchanges are ridden
        through on the last reported value (an event each) until none has succeeded for
        ``bench.device_error_budget_s``; then, or at once on a drive fault or a lost PLC
        heartbeat, the device is marked failed and the error raised."""
        err = outcome.error
        if err is None:
            reply = outcome.reply
            assert reply is not None
            self.row.values[self.row.latency[name]] = (outcome.done - outcome.started) * 1e6
            if self.misses.get(name):
                self.outbox.event("device_recovered", device=name, after=self.misses[name])
            self.misses[name] = 0
            self.last_ok[name] = outcome.done
            self._watch_state(name, reply)
            self.last_replies[name] = reply
            return reply[signal_name]
        self.row.values[self.row.latency[name]] = math.nan
        if isinstance(err, DeviceFaultError | HeartbeatLostError) or not isinstance(
                err, DeviceError):
            raise self.device_failed(name, err)
        misses = self.misses[name] = self.misses.get(name, 0) + 1
        self.outbox.event("device_error", device=name, error=str(err), consecutive=misses)
        last_ok = self.last_ok.setdefault(name, outcome.started)
        if outcome.done - last_ok > self.settings.device_error_budget_s:
            raise self.device_failed(name, err)
        return self.last_replies.get(name, {}).get(signal_name, 0.0)

    def device_failed(self, name: str, err: BaseException) -> BaseException:
        """Mark device ``name`` failed; the error that ends the run: ``err`` itself, or, within
        :data:`STALL_AFTERMATH_S` of a stall of the bench, a :class:`StallStop` that names the
        stall first and the device's failure as what followed it."""
        self.failed.add(name)
        stall = self.last_stall
        if stall is None or time.monotonic() - stall[0].end > STALL_AFTERMATH_S:
            return err
        return StallStop(f"{stall[1]}; meanwhile {err}")

    def check_stalls(self, t0: float) -> None:
        """Account for the stalls the watch saw since the last call (``t0``: the run's start
        [s, monotonic]): each is an event, the host's when the witness saw a pause of the
        whole host across it that accounts for it (:meth:`Stall.explained_by`), the
        controller process's otherwise; the devices' error budgets start again at its end,
        also for an exchange begun before it (the stall, not the devices, left the exchanges
        without time);
        with a real device, one longer than ``bench.max_stall_s`` stops the run."""
        watch = self.stall_watch
        assert watch is not None
        for stall in watch.since(self.stalls_seen):
            self.stalls_seen += 1
            pause = self._pause_across(stall, watch.threshold_s)
            at = stall.start - t0
            if pause is not None:
                sentence = (f"the host paused for {pause[1]:.2f} s at t = {at:.2f} s (every "
                            "process of the bench stopped: seen by the host-pause witness)")
            else:
                witness = ("the host-pause witness saw no pause" if self.host_pauses
                           is not None else "no host-pause witness watched")
                sentence = (f"the controller process stalled for {stall.length_s:.2f} s at "
                            f"t = {at:.2f} s ({witness}; no setpoint reached the devices "
                            "meanwhile)")
            self.outbox.event("stall", process="host" if pause is not None else "controller",
                              length_s=round(stall.length_s, 4), at_s=round(at, 4),
                              message=sentence)
            self.last_stall = (stall, sentence)
            for name in self.devices:
                self.last_ok[name] = max(self.last_ok.get(name, stall.end), stall.end)
            limit = self.settings.max_stall_s
            if self.real_devices and stall.length_s > limit:
                raise StallStop(f"{sentence}: with real actuators a stall longer than "
                                f"bench.max_stall_s = {limit:g} s stops the run")

    def _pause_across(self, stall: Stall, threshold_s: float) -> tuple[float, float] | None:
        """The host pause the witness saw that explains ``stall`` (start, length [s]), None
        when none does within :data:`WITNESS_CATCH_UP_S` of asking (no witness: None)."""
        if self.host_pauses is None:
            return None
        give_up = time.monotonic() + WITNESS_CATCH_UP_S
        while True:
            pause = self.host_pauses.overlapping(stall.start, stall.end, PAUSE_MARGIN_S)
            if pause is not None and stall.explained_by(pause[1], threshold_s):
                return pause
            if time.monotonic() >= give_up:
                return None
            time.sleep(0.0005)   # the witness publishes within its period once it runs

    def _host_paused(self, start: float, end: float) -> bool:
        """Whether the witness saw a host pause across the overrun's tick [start, end] [s,
        monotonic] that accounts for the time it lost (:func:`pause_explains_overrun`)."""
        pause = (self.host_pauses.overlapping(start, end, PAUSE_MARGIN_S)
                 if self.host_pauses is not None else None)
        return pause is not None and pause_explains_overrun(
            start, end, self.clock.period_s, pause[1], PAUSE_MARGIN_S)

    def check_drive(self, name: str, device: Device, reply: dict[str, float] | None) -> None:
        """Raise (:meth:`device_failed`) when the drive's status word reports a fault, named
        by the drive (:meth:`drivers.contracts.Drive.describe_fault`; after a stall, with how
        long no telegram reached it)."""
        if not (reply and reply.get("fault")):
            return
        stall = self.last_stall
        silent = (stall[0].length_s if stall is not None
                  and time.monotonic() - stall[0].end <= STALL_AFTERMATH_S else None)
        text = (device.describe_fault(reply, silent) if isinstance(device, Drive)
                else f"a fault (status word 0x{int(reply.get('status_word', 0)):04X})")
        raise self.device_failed(name, DeviceFaultError(f"{name}: the drive reports {text}"))

    def _watch_state(self, name: str, reply: dict[str, float]) -> None:
        """Events for what changes rarely: a reconnect of the link, a new drive state."""
        device = self.devices[name]
        reconnects = device.stats.reconnects
        if reconnects != self.reconnects.get(name, 0):
            self.reconnects[name] = reconnects
            self.outbox.event("device_reconnected", device=name, reconnects=reconnects)
        status = reply.get("status_word")
        before = self.last_replies.get(name, {}).get("status_word")
        # ZSW1 bits 0-7: the PROFIdrive state and the fault/alarm bits (8 and up flicker with
        # the speed tolerance)
        if status is not None and (before is None or (int(status) ^ int(before)) & 0xFF):
            self.outbox.event("device_state", device=name, status_word=f"0x{int(status):04X}",
                              operation_enabled=bool(reply.get("operation_enabled")),
                              fault=bool(reply.get("fault")))

    # -- the ticks --------------------------------------------------------------------------

    def loop(self) -> None:
        """The control ticks, until a stop condition (see the module docstring)."""
        self.prepare()
        try:
            self.tick_until_stopped()
        finally:   # also when the enable fails: prepare's worker and readers are released
            if self.stall_watch is not None:
                self.stall_watch.stop()
            for worker in self.workers:
                worker.close()
            if self.host_pauses is not None:
                self.host_pauses.close()
        clock = self.clock
        self.u[self.i_overruns], self.u[self.i_missed] = clock.overruns, clock.missed_cycles

    def tick_until_stopped(self) -> None:
        """Enable the devices, then run the ticks until a stop condition."""
        clock = self.clock
        t0 = self.words.f[self.words.slot("t0")]
        self.enable_devices(t0)  # everything else is set up: the drive's enable comes last
        late_s = time.monotonic() - t0
        if late_s > 0.0:
            self.outbox.event("notice", tick=0, t=0.0, message=(
                f"the controller was ready for its first tick {late_s:.3f} s after the start "
                "time: building the law and enabling the drives took longer than "
                f"bench.start_lead_s = {self.settings.start_lead_s:g} s, so the first ticks "
                "were late (raise bench.start_lead_s)"))
        # the steps, bound once (a method looked up per tick costs as much as a field write)
        outbox, st, i_surge = self.outbox, self.st, self.i_surge
        read_state, control = self.read_state, self.control
        allocate, exchange, settle = self.allocation.setpoints, self.exchange, self.settle_exchanges
        record, check_stops = self.record, self.check_stops
        wait, check_overruns = clock.wait, self.check_overruns
        watch = self.stall_watch = StallWatch().start()
        poll_stalls, check_stalls = watch.poll, self.check_stalls
        lateness = clock.start(t0)
        while True:
            tick, t = clock.ticks, clock.elapsed_s
            outbox.tick, outbox.t = tick, t
            state = read_state()
            if state is None:
                break
            out = control(tick, t, state)
            if out is None:
                break
            setpoints = allocate(out.tau_u, out.tau_r, st[i_surge])
            outcomes = exchange(tick, setpoints)
            if poll_stalls() != self.stalls_seen:   # before the outcomes are judged
                check_stalls(t0)
            settle(outcomes)
            if not record(tick, t, out, setpoints, lateness) or check_stops(tick, t):
                break
            lateness = wait()
            if check_overruns():
                break

    def prepare(self) -> None:
        """Build what the ticks use: the controller and its allocation, the clock, the
        exchange workers, the tick's records and their precomputed places; reset the controller
        on the plant's first state."""
        from hil.controllers import build_controller, output_fault, step_fault
        from plant.paths import build_path

        self.step_fault, self.output_fault = step_fault, output_fault
        self.output_class = ControlOutput
        job, settings = self.job, self.settings
        scenario = job.config.scenario
        self.dt = dt = 1.0 / settings.control_rate_hz
        self.controller_name = scenario.controller.name
        self.controller = build_controller(scenario.controller, scenario.plant.vehicle,
                                           build_path(scenario.path), scenario.limits, dt)
        self.allocation = build_allocation(job.config)
        words = self.words
        self.u = words.u
        """The words as unsigned integers (bound once: the ticks write them)."""
        self.i_stop, self.i_beat = words.slot("stop"), words.slot("controller_heartbeat")
        self.i_tick, self.i_overruns = words.slot("controller_tick"), words.slot("overruns")
        self.i_missed, self.i_plant = words.slot("missed_cycles"), words.slot("plant_state")
        self.row = bench_row_of(job.config)
        if len(self.row.layout) != job.shm.ring_width:
            raise ValueError(f"the ring's rows have {job.shm.ring_width} fields, the tick's "
                             f"{len(self.row.layout)}")
        outputs = frozenset((*OUTPUT_FIELDS, *(d[0] for d in self.controller.diagnostics)))
        self.outputs = tuple(n for n in self.row.layout.names if n in outputs)
        """The fields of the controller's output, in the row's order (the applied tau_u,
        tau_r of the row are the plant's; the output's are screened all the same)."""
        get = diagnostic_getter(self.outputs)
        self.screen: Callable[[Any], float] = lambda out: sum(get(out))
        """``screen(out)``: the sum of every field of the output (one attrgetter and one
        C-level sum): NaN or infinite when a field is."""
        self.checked: object = None
        """The output object last found to be a ControlOutput (the contract's is one object
        overwritten in place: checked once)."""
        self.st = array("d", bytes(8 * len(STATE)))
        self.fb = array("d", self.allocation.safe_setpoints)
        """What each actuator's device last reported (its safe setpoint until then, and for
        good when no device drives it)."""
        self.i_surge = STATE.index["u_meas"]  # the allocation's advance speed, as measured
        self.stats_every = max(1, int(settings.control_rate_hz))
        self.real_devices = settings.treat_devices_as_real or any(
            not spec.url.startswith("emu://") for spec in job.config.devices.values())
        """Whether a real actuator is in the loop (or the config says to act as if): a stall
        of the bench is then dangerous in itself."""
        self.host_pauses = HostPauses(job.shm.pauses) if job.shm.pauses else None
        excuse = (self._host_paused if self.host_pauses is not None and not self.real_devices
                  else None)
        self.storm = OverrunStorm(settings.overrun_storm, settings.overrun_window_s, excuse)
        self.injector = self._fault_injector() if job.faults else None
        self.clock = PeriodicClock(dt, spin_s=settings.realtime.spin_us * 1e-6,
                                   on_overrun=self._on_overrun)
        self.n_ticks = max(1, int(round(job.duration_s * settings.control_rate_hz)))
        driven = [r for r in self.roles if r.device is not None and r.device in self.devices]
        parallel = settings.parallel_exchange and len(driven) > 1
        here = _longest_on_the_wire([self.devices[r.device] for r in driven if r.device])
        self.workers: list[BackgroundExchange] = []
        plan: list[Exchange] = []
        for k, r in enumerate(driven):
            assert r.device is not None
            device = self.devices[r.device]
            worker = BackgroundExchange(r.device, device) if parallel and k != here else None
            if worker is not None:
                self.workers.append(worker)
            plan.append(Exchange(r.index, r.device, device, r.signal,
                                 settings.device_divider(r.device), worker))
        self.plan: tuple[Exchange, ...] = tuple(plan)
        """Each driven actuator's exchange, in declaration order: the one whose device has the
        longest wire time per exchange (a serial line's; the first when none has one) in this
        thread, the others each in a worker of its own when ``bench.parallel_exchange``, so
        that the tick waits on a worker only when a faster device took longer than the
        slowest."""
        self.last_seq, self.last_fresh, self.last_overruns = -1, 0.0, 0
        self.state_block.read_into(self.st)
        try:
            self.controller.reset(0.0, self.row.sensed(self.st))
        except Exception as err:  # noqa: BLE001 - the controller's own failure, one sentence
            raise ControllerError(self.step_fault(self.controller_name, 0, 0.0, err)) from err

    def _fault_injector(self) -> FaultInjector:
        from hil.bench.fault_injection import FaultDispatcher, FaultInjector, ProcessHooks

        outbox, f = self.outbox, self.words.f
        i_nonfinite = self.words.slot("nonfinite")

        def stall(seconds: float) -> None:
            time.sleep(seconds)

        def nonfinite(value: float) -> None:
            f[i_nonfinite] = value

        return FaultInjector(self.job.faults, FaultDispatcher(
            self.devices, self.dt, lambda kind, tick, t, **fl: outbox.event(kind, tick, t, **fl),
            ProcessHooks(stall=stall, nonfinite=nonfinite)))

    def _on_overrun(self, message: str, tick: int, missed_total: int) -> None:
        self.outbox.event("overrun_warning", message=message, missed_cycles=missed_total)

    def read_state(self) -> State | None:
        """The plant's latest vehicle state as its sensors measured it (seqlock; the true
        state stays in :attr:`st` for the row only), or None after stopping the run when the
        plant has not published a new one for ``bench.heartbeat_timeout_s``."""
        now = time.monotonic()
        seq = self.state_block.read_into(self.st)
        if seq != self.last_seq:
            self.last_seq, self.last_fresh = seq, now
        elif now - self.last_fresh > self.settings.heartbeat_timeout_s:
            self.stop(FAULTED, f"the plant process stopped publishing its state for "
                      f"{now - self.last_fresh:.2f} s", EXIT_SAFETY_STOP)
            return None
        state: State = self.row.sensed(self.st)
        return state

    def control(self, tick: int, t: float, state: State) -> ControlOutput | None:
        """The controller's output for this tick, or None after stopping the run faulted
        (:meth:`controller_fault`) when it raised, returned something other than a
        ControlOutput, or an output lacking a field the contract names or holding one that is
        not a finite number: applied or demanded input, guidance, declared diagnostic (one
        sentence naming it: :func:`hil.controllers.output_fault`). The fields are screened
        with one C-level sum (:attr:`screen`) before the allocation sees the inputs, so no
        device receives this tick's setpoints."""
        try:
            out = self.controller.step(t, state)
        except Exception as err:  # noqa: BLE001 - the controller's own failure
            self.controller_fault(self.step_fault(self.controller_name, tick, t, err))
            return None
        try:
            if out is not self.checked:
                if not isinstance(out, self.output_class):
                    raise TypeError
                self.checked = out
            total = self.screen(out)   # NaN or infinite when a field is (or an overflow)
            sane = total - total == 0.0
        except Exception:  # noqa: BLE001 - a missing or non-number field: named just below
            sane = False
        if not sane:
            problem = self.output_fault(self.controller_name, tick, t, out, self.outputs)
            if problem is not None:
                self.controller_fault(problem)
                return None
        return out

    def controller_fault(self, sentence: str) -> None:
        """Stop the run faulted (exit 4) for the controller's failure ``sentence``, written
        as a ``controller_fault`` event at this tick, as the simulation writes it."""
        self.stop(FAULTED, sentence, EXIT_CONTROLLER_FAULT)
        self.outbox.event("controller_fault", message=sentence)

    def exchange(self, tick: int, setpoints: tuple[float, ...]) -> list[Attempt | None]:
        """Send each actuator's setpoint to its device when due this tick, the workers' first
        so that their exchanges overlap the one run here; the outcomes in :attr:`plan` order,
        None where not due. Nothing raises here: every exchange is over before
        :meth:`settle_exchanges`."""
        reply_timeout = self.settings.reply_timeout_s
        plan = self.plan
        outcomes: list[Attempt | None] = [None] * len(plan)
        started = time.perf_counter()
        for x in plan:
            if x.worker is not None and tick % x.divider == 0:
                x.worker.submit({x.signal: setpoints[x.index]}, reply_timeout)
        for k, x in enumerate(plan):
            if x.worker is None and tick % x.divider == 0:
                outcomes[k] = attempt(x.device, {x.signal: setpoints[x.index]}, reply_timeout)
        for k, x in enumerate(plan):
            if x.worker is not None and tick % x.divider == 0:
                outcomes[k] = x.worker.wait()
        took_us = (time.perf_counter() - started) * 1e6
        self.row.values[self.row.exchange] = (took_us if outcomes.count(None) < len(outcomes)
                                              else math.nan)
        return outcomes

    def settle_exchanges(self, outcomes: list[Attempt | None]) -> None:
        """Take what each device reported this tick (:meth:`settle`; a drive fault raises; a
        device not due keeps its last value and a NaN latency) and publish it to the plant
        (seqlock)."""
        fb, values, latency = self.fb, self.row.values, self.row.latency
        for x, outcome in zip(self.plan, outcomes, strict=True):
            if outcome is None:
                values[latency[x.name]] = math.nan
                continue
            fb[x.index] = self.settle(x.name, x.signal, outcome)
            self.check_drive(x.name, x.device, outcome.reply)
        self.feedback.write(fb)

    def record(self, tick: int, t: float, out: ControlOutput, setpoints: tuple[float, ...],
               lateness_s: float) -> bool:
        """Push the tick's row into the ring for the recorder (a full ring drops it: one
        event), beat the heartbeat, and send the devices' counters once a second. False after
        stopping the run faulted when the output lacks a field the contract names."""
        try:
            row = self.row.write(tick, t, self.st, out, setpoints, self.fb, lateness_s * 1e6)
        except AttributeError as err:  # the controller's output breaks its contract
            self.controller_fault(self.step_fault(self.controller_name, tick, t, err))
            return False
        if not self.ring.push(row) and self.ring.dropped == 1:
            self.outbox.event("rows_dropped", message="the recorder fell behind; rows dropped")
        u = self.u
        u[self.i_beat] += 1
        u[self.i_tick] = tick
        if tick % self.stats_every == 0:
            self.outbox.send(Stats(tick, {n: _counters(d) for n, d in self.devices.items()}))
        return True

    def check_stops(self, tick: int, t: float) -> bool:
        """Apply the faults due this tick, then whether the run ends here: the supervisor's
        death or stop request, a failed plant, the last planned tick (the reason recorded)."""
        if self.injector is not None:
            self.injector.on_tick(tick, t)
        if self.terminated:
            self.stop(FAULTED, "the supervisor died (SIGTERM); the controller stopped",
                      EXIT_SAFETY_STOP)
            return True
        u = self.u
        stop = u[self.i_stop]
        if stop:
            if stop == Stop.INTERRUPTED:
                self.stop(INTERRUPTED, "interrupted by the user (Ctrl-C)", EXIT_INTERRUPTED)
            else:
                self.stop(FAULTED, "stopped by the supervisor", EXIT_SAFETY_STOP)
            return True
        if u[self.i_plant] == ProcState.FAILED:
            self.stop(FAULTED, "the plant process failed", EXIT_SAFETY_STOP)
            return True
        if tick + 1 >= self.n_ticks:
            self.stop(COMPLETED, f"completed {self.n_ticks} ticks", EXIT_COMPLETED)
            return True
        return False

    def check_overruns(self) -> bool:
        """Publish the clock's overrun counters when they moved; whether that makes an
        overrun storm (the run then stops)."""
        clock = self.clock
        if clock.overruns == self.last_overruns:
            return False
        self.last_overruns = clock.overruns
        u = self.u
        missed = clock.missed_cycles - int(u[self.i_missed])
        u[self.i_overruns], u[self.i_missed] = clock.overruns, clock.missed_cycles
        now = time.monotonic()
        if not self.storm.add(now - (1 + missed) * clock.period_s, now):
            return False
        settings = self.settings
        self.stop(FAULTED, f"overrun storm: {settings.overrun_storm} overruns within "
                  f"{settings.overrun_window_s:g} s at {settings.control_rate_hz:g} Hz",
                  EXIT_SAFETY_STOP)
        return True


def _counters(device: Device) -> dict[str, int]:
    """The device's counters, without the latency percentiles (cheap enough for a tick)."""
    s = device.stats
    return {"requests": s.requests, "errors": s.errors, "retries": s.retries,
            "timeouts": s.timeouts, "reconnects": s.reconnects}
