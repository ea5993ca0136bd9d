"""The shared-memory layouts of a bench run and the job each process is started with.

Four blocks (see ``docs/bench.md``):

- ``state`` (:data:`STATE`, seqlock, written by the plant): time, vehicle state, the
  disturbance and the forces the plant applied;
- ``feedback`` (:data:`FEEDBACK`, seqlock, written by the controller): what the devices
  reported, which the plant turns into forces;
- ``words`` (:data:`WORDS`, one writer per word): start time, go/stop requests, process states,
  heartbeats, overrun counters;
- ``ring`` (:class:`~hil.realtime.shm.RowRing`): one row of :func:`tick_columns` per control tick,
  from the controller to the supervisor's recorder.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

from hil.bench.settings import BENCH_DEVICES, BenchSettings
from hil.realtime.shm import Layout

SPEED_SETPOINT = "speed_sp_rad_s"
SPEED_ACTUAL = "speed_rad_s"
ANGLE_SETPOINT = "angle_sp_rad"
ANGLE_ACTUAL = "angle_rad"
LATENESS = "lateness_us"

PROPELLER, RUDDER = BENCH_DEVICES
"""Device names under ``devices:`` of the propeller drive (its signal ``speed_rad_s``) and the
rudder servo (``angle_rad``)."""
DEVICE_SIGNALS = {PROPELLER: "speed_rad_s", RUDDER: "angle_rad"}
"""The setpoint (and feedback) signal the bench exchanges with each device."""

STATE = Layout(["t", "x", "y", "psi", "u", "v", "r", "d_u", "d_v", "d_r", "tau_u", "tau_r"])
"""Plant -> controller: time since the start [s], (x, y, psi, u, v, r), disturbance
(d_u, d_v, d_r) and the applied thrust [N] and yaw moment [N m]."""

FEEDBACK = Layout([SPEED_ACTUAL, ANGLE_ACTUAL])
"""Controller -> plant: the propeller speed [rad/s] and rudder angle [rad] the devices
reported."""

WORDS = ("t0", "go", "stop", "plant_stop", "plant_state", "controller_state",
         "plant_heartbeat", "controller_heartbeat", "controller_tick", "overruns",
         "missed_cycles", "plant_overruns", "nonfinite")
"""Single-writer words: ``t0`` (f, supervisor: monotonic start time), ``go`` / ``stop`` /
``plant_stop`` (u, supervisor: 1 = go; a :class:`Stop` code), ``*_state`` (u, each process: a
:class:`ProcState`), heartbeats, tick and overrun counters (u, their process), ``nonfinite``
(f, controller: a value the plant puts into its state, for fault injection; 0 = none)."""


class ProcState(IntEnum):
    """Life of a bench process, as published in its ``*_state`` word."""

    STARTING = 0
    READY = 1
    RUNNING = 2
    STOPPING = 3
    DONE = 4
    FAILED = 5


class Stop(IntEnum):
    """Why the supervisor asks the controller to stop (the ``stop`` word)."""

    NONE = 0
    COMPLETED = 1
    INTERRUPTED = 2
    FAULT = 3


def device_latency_column(name: str) -> str:
    """Tick column of device ``name``'s exchange latency [us] (NaN on ticks it was not
    exchanged)."""
    return f"{name}_latency_us"


def tick_columns(device_names: Sequence[str]) -> tuple[str, ...]:
    """The columns of a bench ``ticks.csv``: the simulation's, then setpoints and actuals,
    tick lateness and each device's exchange latency."""
    from hil.sim.loop import TICK_COLUMNS

    return (TICK_COLUMNS + (SPEED_SETPOINT, SPEED_ACTUAL, ANGLE_SETPOINT, ANGLE_ACTUAL, LATENESS)
            + tuple(device_latency_column(n) for n in device_names))


@dataclass(frozen=True)
class ShmNames:
    """Names of the run's shared-memory blocks, for the children to attach."""

    state: str
    feedback: str
    words: str
    ring: str
    ring_width: int
    ring_capacity: int


@dataclass(frozen=True)
class BenchJob:
    """What a bench child process needs: picklable, passed at spawn."""

    config: Any
    """The resolved :class:`hil.config.loader.Config`."""
    settings: BenchSettings
    shm: ShmNames
    duration_s: float
    supervisor_pid: int
    faults: list[Any] = field(default_factory=list)
    """Validated :class:`hil.bench.faults.FaultSpec` list, applied by the controller."""
