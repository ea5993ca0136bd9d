"""The plant process: integrates the vehicle in real time from what the devices report.

At each of its deadlines (``bench.plant_rate_hz``, sleeping, never spinning) it integrates
the vehicle up to the deadline's time with the forces held since the last one (several RK4
steps when deadlines were missed, so plant time stays locked to wall time), publishes the
state, then reads what each declared actuator's device reported and turns it into the surge
force, sway force and yaw moment for the next interval (zero-order hold), the sum of the
actuators' forces (:meth:`plant.actuator_set.ActuatorSet.forces`).

The vehicle's navigation sensors live here too (:mod:`plant.sensors`, from ``plant.sensors``,
the simulation's model): every plant step (missed ones included, so the delay and the update
period stay in plant time whatever the host does) samples the true state, and the published
record carries the measured state beside the true one (:data:`hil.tick.STATE`). The controller
steers on the measured state and records the true one only; with exact sensors the measured
state is the true state. It stops when the supervisor sets
``plant_stop``, on SIGTERM (its supervisor died), or when the state is no longer finite.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
import traceback
from array import array
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, cast

from hil.bench.child import enter_child
from hil.bench.layout import (
    WORDS,
    BenchJob,
    ProcState,
    actuator_set,
    feedback_layout,
    sensors_modelled,
)
from hil.bench.messages import PLANT_STOPPED, Failed, Message, PlantDone, Ready
from hil.realtime.clock import (
    PeriodicClock,
    RealtimeRequest,
    configure_realtime,
    cpu_index,
)
from hil.realtime.shm import SeqlockBlock, WordBlock
from hil.tick import STATE, VEHICLE_STATE, pack_state
from plant.disturbances import build_disturbance
from plant.model import Coefficients, rk4_step
from plant.sensors import Sensors

if TYPE_CHECKING:
    from plant.params import State

GO_POLL_S = 0.001
"""Sleep between two looks at the ``go`` word while waiting for the start [s]."""



def _exact(step: int, state: State) -> State:
    """The measurement of exact sensors: the true state."""
    return state


def plant_main(job: BenchJob, conn: Connection) -> None:
    """Entry point of the plant process."""
    terminated = enter_child(job.supervisor_pid)
    if terminated is None:
        return
    state_block = SeqlockBlock.attach(job.shm.state, STATE)
    feedback = SeqlockBlock.attach(job.shm.feedback, feedback_layout(job.config))
    words = WordBlock.attach(job.shm.words, WORDS)
    try:
        _run(job, conn, state_block, feedback, words, terminated)
    except Exception as err:  # noqa: BLE001 - reported to the supervisor as one sentence
        words.u[words.slot("plant_state")] = ProcState.FAILED
        _send(conn, Failed(f"the plant process failed: {err}", traceback.format_exc()))
    finally:
        state_block.close()
        feedback.close()
        words.close()
        conn.close()


def _send(conn: Connection, message: Message) -> None:
    with contextlib.suppress(OSError, ValueError):  # the supervisor is gone: nothing to tell
        conn.send(message)


def _run(job: BenchJob, conn: Connection, state_block: SeqlockBlock, feedback: SeqlockBlock,
         words: WordBlock, terminated: list[int]) -> None:
    scenario = job.config.scenario
    settings = job.settings
    coeffs = Coefficients(scenario.plant.vehicle)
    disturbance = build_disturbance(scenario.plant.disturbance)
    forces = actuator_set(job.config).forces
    dt = 1.0 / settings.plant_rate_hz
    rt = settings.realtime
    notices = configure_realtime(RealtimeRequest(
        fifo_priority=rt.plant_fifo_priority, cpu=cpu_index(rt.plant_cpu),
        lock_memory=rt.lock_memory, timer_slack=True), who="plant")

    state = scenario.plant.initial.state()
    sensors = (Sensors(scenario.plant.sensors, dt, state) if sensors_modelled(job.config)
               else None)
    measure = sensors.measure if sensors is not None else _exact
    measured = measure(0, state)
    out = array("d", bytes(8 * len(STATE)))
    fb = array("d", bytes(8 * len(feedback.layout)))
    i_u, i_v, i_r = VEHICLE_STATE.indices(("u", "v", "r"))
    d = disturbance(0.0, state[i_u], state[i_v], state[i_r])
    pack_state(out, 0.0, state, d, 0.0, 0.0, 0.0, measured)
    state_block.write(out)

    u = words.u
    i_go, i_stop, i_state = words.slot("go"), words.slot("plant_stop"), words.slot("plant_state")
    i_beat, i_over = words.slot("plant_heartbeat"), words.slot("plant_overruns")
    i_nonfinite = words.slot("nonfinite")
    u[i_state] = ProcState.READY
    _send(conn, Ready(notices, os.getpid()))
    while not u[i_go]:
        if u[i_stop] or terminated:
            u[i_state] = ProcState.DONE
            _send(conn, PlantDone("stopped before the start", time.process_time()))
            return
        time.sleep(GO_POLL_S)

    clock = PeriodicClock(dt, spin=False)
    clock.start(words.f[words.slot("t0")])
    u[i_state] = ProcState.RUNNING
    tau_u = tau_r = tau_v = 0.0
    last_cycle = 0
    reason = PLANT_STOPPED
    while True:
        for step in range(last_cycle + 1, clock.cycle + 1):
            state = rk4_step(coeffs, state, tau_u, tau_r, d, dt, tau_v)
            measured = measure(step, state)
        last_cycle = clock.cycle
        t = clock.cycle * dt
        injected = words.f[i_nonfinite]
        if injected:  # fault injection: a value put into the surge speed u
            state = cast("State", tuple(injected if i == i_u else x
                                        for i, x in enumerate(state)))
        u_m_s = state[i_u]
        d = disturbance(t, u_m_s, state[i_v], state[i_r])
        pack_state(out, t, state, d, tau_u, tau_r, tau_v, measured)
        state_block.write(out)
        u[i_beat] += 1
        if not all(map(math.isfinite, state)):
            u[i_state] = ProcState.FAILED
            reason = f"the plant state became non-finite at t = {t:.3f} s"
            break
        feedback.read_into(fb)
        tau_u, tau_v, tau_r = forces(fb, u_m_s)
        if u[i_stop] or terminated:
            break
        clock.wait()
        u[i_over] = clock.overruns
    if u[i_state] != ProcState.FAILED:
        u[i_state] = ProcState.DONE
    _send(conn, PlantDone(reason, time.process_time()))
