"""The shared-memory layouts of a bench run and the job each process is started with.

Four blocks (see ``docs/bench.md``); the fields of the records are the tick's named data
(:mod:`hil.tick`):

- ``state`` (:data:`hil.tick.STATE`, seqlock, written by the plant): time, vehicle state, the
  disturbance and the forces the plant applied;
- ``feedback`` (:func:`feedback_layout`, seqlock, written by the controller): what each
  actuator's device reported, which the plant turns into forces;
- ``words`` (:data:`WORDS`, one writer per word): start time, go/stop requests, process states,
  heartbeats, overrun counters;
- ``ring`` (:class:`~hil.realtime.shm.RowRing`): one row of :func:`hil.tick.bench_row` per
  control tick, from the controller to the supervisor's recorder (:func:`row_layout`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING, Any

from hil.config.bench import BenchSettings
from hil.controllers import diagnostics_of
from hil.tick import ActuatorColumns, BenchRow, bench_fields, bench_row
from hil.tick import feedback_layout as _feedback_layout

if TYPE_CHECKING:
    from hil.config.loader import Config
    from hil.tick import Layout
    from plant.actuator import Actuator
    from plant.actuator_set import ActuatorSet


@dataclass(frozen=True)
class Role:
    """One declared actuator as the bench drives it: the device that drives it (None when the
    config has none for it: it then stays at its safe setpoint), the signal exchanged with
    that device (``speed_rad_s``, ``angle_rad``, in ``unit``), its row columns and its place
    in the setpoint and feedback records (``index``)."""

    actuator: str
    device: str | None
    signal: str
    unit: str
    columns: ActuatorColumns
    index: int
    safe_setpoint: float


def actuator_columns(actuator: Actuator) -> ActuatorColumns:
    """The setpoint and feedback columns of ``actuator`` in the bench's rows:
    ``NAME_<quantity>_sp_<unit>`` and ``NAME_<signal>`` (``rudder_angle_sp_rad`` and
    ``rudder_angle_rad`` for the rudder's ``angle_rad``; a signal without a unit suffix,
    ``command``: ``NAME_command_sp`` and ``NAME_command``)."""
    quantity, _, unit = actuator.signal.partition("_")
    setpoint = (f"{actuator.name}_{quantity}_sp_{unit}" if unit
                else f"{actuator.name}_{quantity}_sp")
    return ActuatorColumns(setpoint, f"{actuator.name}_{actuator.signal}", actuator.unit)


def actuator_set(config: Config) -> ActuatorSet:
    """The declared actuators of ``config`` (:mod:`hil.config.actuators`), built."""
    return config.actuators.build()


def roles(config: Config, actuators: ActuatorSet | None = None) -> tuple[Role, ...]:
    """Each declared actuator of ``config`` as the bench drives it, in declaration order."""
    built = actuator_set(config) if actuators is None else actuators
    out = []
    for i, (decl, a) in enumerate(zip(config.actuators.decls, built, strict=True)):
        device = decl.device if decl.device in config.devices else None
        out.append(Role(a.name, device, a.signal, a.unit, actuator_columns(a), i,
                        a.safe_setpoint))
    return tuple(out)


def has_sway(actuators: ActuatorSet) -> bool:
    """Whether an actuator of the set gives a sway force (the rows then record ``tau_v``)."""
    return any(a.axis[1] != 0.0 for a in actuators)


def feedback_layout(config: Config) -> Layout:
    """The ``feedback`` block's record: what each actuator's device reported."""
    return _feedback_layout([r.columns for r in roles(config)])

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


@dataclass(frozen=True)
class ShmNames:
    """Names of the run's shared-memory blocks, for the children to attach."""

    state: str
    feedback: str
    words: str
    ring: str
    ring_width: int
    ring_capacity: int
    pauses: str | None = None
    """The host-pause witness's record (:data:`hil.realtime.witness.PAUSE_RECORD`), when one
    watches."""


@dataclass(frozen=True)
class BenchJob:
    """What a bench child process needs: picklable, passed at spawn."""

    config: Config
    """The resolved configuration."""
    settings: BenchSettings
    shm: ShmNames
    duration_s: float
    supervisor_pid: int
    faults: list[Any] = field(default_factory=list)
    """Validated :class:`hil.config.faults.FaultSpec` list, applied by the controller."""


def sensors_modelled(config: Config) -> bool:
    """Whether ``plant.sensors`` models anything (noise, delay, a slower update): the plant
    process then publishes the measured state apart and the rows record it."""
    return not config.scenario.plant.sensors.exact


def row_layout(config: Config) -> Layout:
    """The layout of the bench's tick rows for ``config``: :func:`hil.tick.bench_row` of its
    devices, its actuators' columns, its controller's diagnostics and, when
    :func:`sensors_modelled`, the measured state."""
    built = actuator_set(config)
    bench = bench_fields([r.columns for r in roles(config, built)], has_sway(built))
    return bench_row(list(config.devices), bench,
                     diagnostics_of(config.scenario.controller.name), sensors_modelled(config))


def bench_row_of(config: Config) -> BenchRow:
    """The :class:`BenchRow` the controller process writes for ``config`` (its layout is
    :func:`row_layout`'s)."""
    built = actuator_set(config)
    return BenchRow(list(config.devices), [r.columns for r in roles(config, built)],
                    diagnostics_of(config.scenario.controller.name), sensors_modelled(config),
                    has_sway(built))
