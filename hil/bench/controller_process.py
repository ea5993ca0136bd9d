"""The controller process: the real-time control tick, and the only owner of the devices.

Start-up: open every device (``emu://`` URLs start their emulator processes here, as children
of this process), then ask for SCHED_FIFO / affinity / mlockall (and FIFO for the emulators'
threads), report ready, wait for the supervisor's ``go`` and its start time ``t0``; build the
controller, then enable the drives and keep their links alive until ``t0``.

Each tick, on the spinning :class:`~hil.realtime.clock.PeriodicClock`: read the plant state
(seqlock),
``controller.step``, allocate (tau_u, tau_r) to a propeller speed and a rudder angle setpoint,
exchange with each device due this tick (the rudder's in a worker thread, overlapping the
propeller's: :mod:`hil.bench.exchange`), publish the reported speed and angle to the plant,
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
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

from drivers.base import Device
from drivers.contracts import Drive
from drivers.emulation import EmulatorProcess
from hil.bench.actuation import build_actuation
from hil.bench.child import enter_child
from hil.bench.exchange import Attempt, BackgroundExchange, attempt
from hil.bench.layout import (
    DEVICE_SIGNALS,
    FEEDBACK,
    PROPELLER,
    RUDDER,
    STATE,
    WORDS,
    BenchJob,
    ProcState,
    Stop,
    tick_columns,
)
from hil.bench.safety import OverrunStorm, close_all, make_safe
from hil.errors import DeviceError, DeviceFaultError, HeartbeatLostError, HilError
from hil.realtime.clock import (
    PeriodicClock,
    RealtimeRequest,
    configure_realtime,
    cpu_index,
    fifo_for_process,
)
from hil.realtime.shm import RowRing, SeqlockBlock, WordBlock

GO_POLL_S = 0.001

KEEPALIVE_S = 0.02
"""Period of the zero-setpoint exchanges that keep an enabled drive's link alive until the
first tick [s]."""

COMPLETED, INTERRUPTED, FAULTED = "completed", "interrupted", "faulted"


class Outbox:
    """Messages to the supervisor over a pipe; a dead supervisor makes sending a no-op."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn
        self.alive = True
        self.tick = 0
        self.t = 0.0

    def send(self, message: tuple[Any, ...]) -> None:
        if not self.alive:
            return
        try:
            self.conn.send(message)
        except (OSError, ValueError):
            self.alive = False

    def event(self, kind: str, tick: int | None = None, t: float | None = None,
              **fields: Any) -> None:
        """An event for ``events.jsonl`` at ``tick``/``t`` (default: the current tick)."""
        self.send(("event", kind, self.tick if tick is None else tick,
                   self.t if t is None else t, fields))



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
        feedback = SeqlockBlock.attach(job.shm.feedback, FEEDBACK)
        ring = RowRing.attach(job.shm.ring, job.shm.ring_width, job.shm.ring_capacity)
        blocks += [state_block, feedback, ring]
        loop = ControlLoop(job, outbox, words, state_block, feedback, ring, devices, terminated)
        loop.run()
    except Exception as err:  # noqa: BLE001 - reported to the supervisor as one sentence
        words.u[words.slot("controller_state")] = ProcState.FAILED
        code = err.exit_code if isinstance(err, HilError) else 1
        outbox.send(("error", str(err) if isinstance(err, HilError)
                     else f"the controller process failed: {err!r}", code,
                     traceback.format_exc()))
        close_all(devices, lambda kind, **f: outbox.event(kind, **f))
    finally:
        for block in blocks:
            block.close()
        conn.close()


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
        self.exit_code = 0

    # -- start-up -------------------------------------------------------------------------

    def open_devices(self) -> None:
        """Open every configured device; a failure closes those already open and raises."""
        from drivers.registry import open_device

        for name, spec in self.job.config.devices.items():
            device = open_device(spec.url, name, spec.options)
            self.devices[name] = device
            device.open()
            wanted = DEVICE_SIGNALS.get(name)
            if wanted is not None and wanted not in device.setpoint_signals:
                raise DeviceError(f"{name} ({spec.url}) takes {list(device.setpoint_signals)}, "
                                  f"not the bench's '{wanted}'")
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
                signal_name = DEVICE_SIGNALS.get(name, device.setpoint_signals[0])
                device.exchange({signal_name: 0.0}, self.settings.reply_timeout_s)
            self.beat()
            time.sleep(min(KEEPALIVE_S, max(0.0, t0 - KEEPALIVE_S - time.monotonic())))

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
            for name, pid in self.emulator_pids().items():
                notices += fifo_for_process(pid, rt.emulator_fifo_priority, f"emulator {name}")
        u[i_state] = ProcState.READY
        outbox.send(("ready", notices, os.getpid(), self.emulator_pids()))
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
        except DeviceError as err:
            self.stop(FAULTED, str(err), err.exit_code)
        except Exception as err:  # noqa: BLE001 - any failure of the tick ends in the safe state
            self.stop(FAULTED, f"the control tick failed: {err!r}", 1)
            outbox.event("traceback", text=traceback.format_exc())
        u[i_state] = ProcState.STOPPING
        emulator_cpu = {f"emulator:{n}": _process_cpu_s(p)
                        for n, p in self.emulator_pids().items()}
        outcome = make_safe(self.devices, self.failed, settings.safe_timeout_s,
                            lambda kind, **f: outbox.event(kind, **f), settings.reply_timeout_s)
        self.finish(cpu_s=emulator_cpu, safe=outcome)

    def stop(self, status: str, reason: str, exit_code: int) -> None:
        """Record why the loop ends; the first reason given wins."""
        if not self.reason:
            self.status, self.reason, self.exit_code = status, reason, exit_code

    def finish(self, cpu_s: dict[str, float | None], safe: dict[str, Any] | None = None) -> None:
        """Close the devices, then report the outcome to the supervisor."""
        stats = {name: device.stats.snapshot() for name, device in self.devices.items()}
        close_all(self.devices, lambda kind, **f: self.outbox.event(kind, **f))
        cpu_s = {"controller": time.process_time(), **cpu_s}
        self.words.u[self.words.slot("controller_state")] = ProcState.DONE
        self.outbox.send(("done", self.status, self.reason, self.exit_code, stats, cpu_s,
                          safe or {}))

    def settle(self, name: str, signal_name: str, outcome: Attempt, row: array[float],
               latency_index: int) -> float:
        """Account for one device's exchange of this tick: store its latency [us] in ``row``
        and return the reported value. Failed exchanges are ridden through on the last
        reported value (an event each) until none has succeeded for
        ``bench.device_error_budget_s``; then, or at once on a drive fault or a lost PLC
        heartbeat, the device is marked failed and the error raised."""
        err = outcome.error
        if err is None:
            reply = outcome.reply
            assert reply is not None
            row[latency_index] = (outcome.done - outcome.started) * 1e6
            if self.misses.get(name):
                self.outbox.event("device_recovered", device=name, after=self.misses[name])
            self.misses[name] = 0
            self.last_ok[name] = outcome.done
            self._watch_state(name, reply)
            self.last_replies[name] = reply
            return reply[signal_name]
        if isinstance(err, DeviceFaultError | HeartbeatLostError) or not isinstance(
                err, DeviceError):
            self.failed.add(name)
            raise err
        misses = self.misses[name] = self.misses.get(name, 0) + 1
        self.outbox.event("device_error", device=name, error=str(err), consecutive=misses)
        last_ok = self.last_ok.setdefault(name, outcome.started)
        if outcome.done - last_ok > self.settings.device_error_budget_s:
            self.failed.add(name)
            raise err
        return self.last_replies.get(name, {}).get(signal_name, 0.0)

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

    def loop(self) -> None:
        """The control ticks, until a stop condition (see the module docstring)."""
        from controller import build_controller
        from hil.bench.faults import FaultDispatcher, FaultInjector, ProcessHooks
        from plant.paths import build_path

        job, settings, outbox = self.job, self.settings, self.outbox
        scenario = job.config.scenario
        dt = 1.0 / settings.control_rate_hz
        path = build_path(scenario.path)
        ctrl = build_controller(scenario.controller, scenario.plant.vehicle, path,
                                scenario.limits, dt)
        actuation = build_actuation(job.config)
        words, u, f = self.words, self.words.u, self.words.f
        i_stop, i_beat = words.slot("stop"), words.slot("controller_heartbeat")
        i_tick, i_over = words.slot("controller_tick"), words.slot("overruns")
        i_missed, i_plant = words.slot("missed_cycles"), words.slot("plant_state")
        i_nonfinite = words.slot("nonfinite")

        names = list(job.config.devices)
        propeller = self.devices.get(PROPELLER)
        rudder = self.devices.get(RUDDER)
        divider = {name: settings.device_divider(name) for name in names}
        latency_col = {name: len(tick_columns(names)) - len(names) + i
                       for i, name in enumerate(names)}
        row = array("d", bytes(8 * job.shm.ring_width))
        st = array("d", bytes(8 * len(STATE)))
        fb = array("d", bytes(8 * len(FEEDBACK)))
        base = len(tick_columns([])) - 5  # the simulation's columns come first
        i_sp_speed, i_speed, i_sp_angle, i_angle, i_late = range(base, base + 5)
        get_a, get_b = _column_getters()

        stats_every = max(1, int(settings.control_rate_hz))
        storm = OverrunStorm(settings.overrun_storm, settings.overrun_window_s)

        def on_overrun(message: str, tick: int, missed_total: int) -> None:
            outbox.event("overrun_warning", message=message, missed_cycles=missed_total)

        def stall(seconds: float) -> None:
            time.sleep(seconds)

        def nonfinite(value: float) -> None:
            f[i_nonfinite] = value

        injector = FaultInjector(job.faults, FaultDispatcher(
            self.devices, dt, lambda kind, tick, t, **fl: outbox.event(kind, tick, t, **fl),
            ProcessHooks(stall=stall, nonfinite=nonfinite))) if job.faults else None

        clock = PeriodicClock(dt, spin_s=settings.realtime.spin_us * 1e-6, on_overrun=on_overrun)
        heartbeat_s = settings.heartbeat_timeout_s
        reply_timeout = settings.reply_timeout_s
        speed_sp = angle_sp = 0.0
        speed = angle = 0.0
        last_seq = -1
        last_fresh = 0.0
        last_overruns = 0
        duration = job.duration_s
        n_ticks = max(1, int(round(duration * settings.control_rate_hz)))

        worker = (BackgroundExchange(RUDDER, rudder)
                  if rudder is not None and propeller is not None
                  and settings.parallel_exchange else None)
        self.state_block.read_into(st)
        ctrl.reset(0.0, (st[1], st[2], st[3], st[4], st[5], st[6]))
        t0 = f[words.slot("t0")]
        self.enable_devices(t0)  # everything else is set up: the drive's enable comes last
        lateness = clock.start(t0)
        try:
            while True:
                now = time.monotonic()
                tick, t = clock.ticks, clock.elapsed_s
                outbox.tick, outbox.t = tick, t
                seq = self.state_block.read_into(st)
                if seq != last_seq:
                    last_seq, last_fresh = seq, now
                elif now - last_fresh > heartbeat_s:
                    self.stop(FAULTED, f"the plant process stopped publishing its state for "
                              f"{now - last_fresh:.2f} s", 4)
                    break
                state = (st[1], st[2], st[3], st[4], st[5], st[6])
                out = ctrl.step(t, state)
                speed_sp, angle_sp = actuation.setpoints(out.tau_u, out.tau_r, st[4])
                for name in names:
                    row[latency_col[name]] = math.nan
                rudder_due = rudder is not None and tick % divider[RUDDER] == 0
                if rudder_due and worker is not None:
                    worker.submit({"angle_rad": angle_sp}, reply_timeout)
                prop_outcome = None
                if propeller is not None and tick % divider[PROPELLER] == 0:
                    prop_outcome = attempt(propeller, {"speed_rad_s": speed_sp}, reply_timeout)
                rudder_outcome = None
                if rudder is not None and rudder_due:
                    rudder_outcome = (worker.wait() if worker is not None else
                                      attempt(rudder, {"angle_rad": angle_sp}, reply_timeout))
                if prop_outcome is not None:  # both exchanges are over: now errors may raise
                    speed = self.settle(PROPELLER, "speed_rad_s", prop_outcome, row,
                                        latency_col[PROPELLER])
                    _check_drive(prop_outcome.reply, self.failed)
                if rudder_outcome is not None:
                    angle = self.settle(RUDDER, "angle_rad", rudder_outcome, row,
                                        latency_col[RUDDER])
                if tick % stats_every == 0:
                    outbox.send(("stats", tick, {n: _counters(d) for n, d in self.devices.items()}))
                fb[0], fb[1] = speed, angle
                self.feedback.write(fb)

                row[0:base] = array("d", (float(tick), t, *state, *get_a(out),
                                          st[7], st[8], st[9], *get_b(out)))
                row[_TAU_U], row[_TAU_R] = st[10], st[11]  # what the reported actuators produced
                row[i_sp_speed], row[i_speed] = speed_sp, speed
                row[i_sp_angle], row[i_angle] = angle_sp, angle
                row[i_late] = lateness * 1e6
                if not self.ring.push(row) and self.ring.dropped == 1:
                    outbox.event("rows_dropped", message="the recorder fell behind; rows dropped")
                u[i_beat] += 1
                u[i_tick] = tick

                if injector is not None:
                    injector.on_tick(tick, t)
                if self.terminated:
                    self.stop(FAULTED, "the supervisor died (SIGTERM); the controller stopped", 4)
                    break
                stop = u[i_stop]
                if stop:
                    if stop == Stop.INTERRUPTED:
                        self.stop(INTERRUPTED, "interrupted by the user (Ctrl-C)", 130)
                    else:
                        self.stop(FAULTED, "stopped by the supervisor", 4)
                    break
                if u[i_plant] == ProcState.FAILED:
                    self.stop(FAULTED, "the plant process failed", 4)
                    break
                if tick + 1 >= n_ticks:
                    self.stop(COMPLETED, f"completed {n_ticks} ticks", 0)
                    break
                lateness = clock.wait()
                if clock.overruns != last_overruns:
                    last_overruns = clock.overruns
                    u[i_over], u[i_missed] = clock.overruns, clock.missed_cycles
                    if storm.add(time.monotonic()):
                        self.stop(FAULTED, f"overrun storm: {settings.overrun_storm} overruns "
                                  f"within {settings.overrun_window_s:g} s at "
                                  f"{settings.control_rate_hz:g} Hz", 4)
                        break
        finally:
            if worker is not None:
                worker.close()
        u[i_over], u[i_missed] = clock.overruns, clock.missed_cycles


def _check_drive(reply: dict[str, float] | None, failed: set[str]) -> None:
    """Raise DeviceFaultError when the drive's status word reports a fault."""
    if reply and reply.get("fault"):
        failed.add(PROPELLER)
        raise DeviceFaultError(
            f"{PROPELLER}: the drive reports a fault (ZSW1 0x"
            f"{int(reply.get('status_word', 0)):04X}, fault code "
            f"{int(reply.get('fault_code', 0))})")


def _counters(device: Device) -> dict[str, int]:
    """The device's counters, without the latency percentiles (cheap enough for a tick)."""
    s = device.stats
    return {"requests": s.requests, "errors": s.errors, "retries": s.retries,
            "timeouts": s.timeouts, "reconnects": s.reconnects}


def _column_getters() -> tuple[Callable[[Any], tuple[float, ...]],
                               Callable[[Any], tuple[float, ...]]]:
    """attrgetters of the controller output in tick-column order (from :mod:`hil.sim.loop`)."""
    from hil.sim import loop

    return loop._get_a, loop._get_b  # noqa: SLF001 - the one definition of the column order


def _index(name: str) -> int:
    from hil.sim.loop import TICK_COLUMNS

    return TICK_COLUMNS.index(name)


_TAU_U = _index("tau_u")
_TAU_R = _index("tau_r")
