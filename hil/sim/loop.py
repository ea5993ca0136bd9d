"""The faster-than-real-time simulation of a :class:`hil.config.scenario.Scenario` (no file I/O).

``simulate`` builds plant, path, disturbance and controller, then runs
``n = round(duration_s * rate_hz)`` ticks: at each tick t_k = k dt the controller reads the
state as the sensors measure it (:mod:`plant.sensors`: the exact state unless
``plant.sensors`` adds noise, delay or a slower update; then the measured state is recorded
beside the true one, :data:`hil.tick.MEASURED_ROW`), the disturbance is evaluated at the true
(t_k, u, v, r), the tick is recorded, and the plant is advanced by one RK4 step of dt with the
applied inputs and disturbance held. The metrics are of the true state.

A controller that raises in ``step``, returns something other than a
:class:`~controller.base.ControlOutput`, or an output without the fields the contract names or
with one of them not a finite number (applied or demanded input, guidance, declared
diagnostic: the first such tick) while the state is sane ends the run ``faulted`` with one
sentence in ``SimResult.reason`` naming the field (:func:`hil.controllers.output_fault`); a
state that blew up ends it ``diverged``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from controller.base import ControlOutput
from controller.metrics import MetricValue, compute_metrics
from hil.config.scenario import Scenario
from hil.controllers import build_controller, diagnostics_of, output_fault, step_fault
from hil.data.rebuild import true_errors
from hil.data.rundir import RunStatus
from hil.tick import MEASURED_ROW, SIM_ROW, VEHICLE_STATE, Layout, SimRow, field_runs
from plant.disturbances import Disturbance3, build_disturbance
from plant.model import Coefficients, rk4_step
from plant.params import State
from plant.paths import build_path
from plant.sensors import MEASURED, Sensors

TICK_COLUMNS: tuple[str, ...] = SIM_ROW.names
"""Ordered names of the columns every tick row starts with (:data:`hil.tick.SIM_ROW`); the
measured state (when the sensors are modelled) and the controller's declared diagnostics
follow (:func:`row_of`)."""

COLUMN_UNITS: dict[str, str] = SIM_ROW.units
"""SI unit of each column of :data:`TICK_COLUMNS` (:data:`hil.tick.UNITS`)."""

MEASURED_COLUMNS: tuple[str, ...] = MEASURED
"""The measured state's columns, after :data:`TICK_COLUMNS` when the sensors are modelled."""
MEASURED_UNITS: dict[str, str] = {name: MEASURED_ROW.units[name] for name in MEASURED}
"""SI unit of each column of :data:`MEASURED_COLUMNS` (that of the true channel)."""


def _screen(runs: int) -> Callable[[tuple[tuple[float, ...], ...]], float]:
    """``screen(taken)``: the sum of every field of a tick's output as :attr:`SimRow.take`
    gives it (``runs`` tuples), one C-level ``sum`` per run: NaN or infinite when a field is
    (or when finite fields overflow: :func:`hil.controllers.output_fault` tells). The loop
    inlines the one- and two-run cases (the standard outputs, then the diagnostics)."""
    return lambda taken: sum(map(sum, taken))


def _blown_up(state: State) -> bool:
    """Whether the vehicle state is no longer a state (non-finite or absurdly large)."""
    return not all(map(math.isfinite, state)) or max(map(abs, state)) > 1e12


class Recorder(Protocol):
    """Receives every tick of a run (e.g. a writer calling :meth:`hil.tick.SimRow.row`)."""

    def record(self, tick: int, t: float, state: State, out: ControlOutput,
               d: Disturbance3, measured: State | None = None) -> None:
        """Store tick ``tick`` at time ``t`` [s]; ``out`` is reused, copy what you keep;
        ``measured`` is the sensors' state when they are modelled (else None)."""
        ...


class SharedTable(Protocol):
    """Where the loop fills its tick table for a writer that reads it as it grows
    (:class:`hil.data.shared_ticks.SharedTickWriter`): :attr:`rows`, float64, one row per
    planned tick in the run's layout, and :meth:`publish`."""

    rows: np.ndarray

    def publish(self, rows: int) -> None:
        """Rows ``0 .. rows - 1`` are complete."""
        ...


PUBLISH_MASK = 1023
"""The loop publishes the complete rows' count to its :class:`SharedTable` on each tick k
with ``k & PUBLISH_MASK == PUBLISH_MASK`` (every 1024 ticks) and at the end."""


def rows_of(scenario: Scenario) -> SimRow:
    """The tick rows of ``scenario``: :data:`hil.tick.SIM_ROW` (:data:`hil.tick.MEASURED_ROW`
    when its sensors are modelled), then its controller's declared diagnostics."""
    return SimRow(diagnostics_of(scenario.controller.name), not scenario.plant.sensors.exact)


def row_of(scenario: Scenario) -> Layout:
    """The layout of a tick row of ``scenario`` (:func:`rows_of`)."""
    return rows_of(scenario).layout


def columns_of(scenario: Scenario) -> tuple[str, ...]:
    """The tick table's columns for ``scenario`` (:func:`row_of`)."""
    return row_of(scenario).names


def units_of(scenario: Scenario) -> dict[str, str]:
    """The SI unit of each column of :func:`columns_of` ``(scenario)``."""
    return row_of(scenario).units


@dataclass
class SimResult:
    """The recorded series of a run (``data[k]`` is tick k in ``columns`` order) and its
    metrics. ``status`` is ``completed``, ``diverged`` (then ``data`` stops at the last finite
    tick) or ``faulted`` (the controller failed: ``reason`` says how; ``data`` stops before
    that tick; :class:`hil.data.rundir.RunStatus`)."""

    scenario: Scenario
    data: np.ndarray
    metrics: dict[str, MetricValue]
    status: str = RunStatus.COMPLETED
    elapsed_s: float = 0.0
    columns: tuple[str, ...] = field(default=TICK_COLUMNS)
    units: dict[str, str] = field(default_factory=lambda: dict(COLUMN_UNITS))
    reason: str = ""

    def __getitem__(self, name: str) -> np.ndarray:
        """The series of column ``name`` (a view); KeyError for a column the run lacks."""
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(name) from None

    @property
    def ticks(self) -> int:
        """Number of recorded ticks."""
        return int(self.data.shape[0])


def simulate(scenario: Scenario, recorder: Recorder | None = None,
             progress: Callable[[float], None] | None = None,
             table: SharedTable | None = None) -> SimResult:
    """Run ``scenario`` faster than real time; call ``recorder.record`` every tick and
    ``progress(fraction)`` at most ~100 times; fill the tick table in ``table.rows`` (its
    shape that of the run's planned ticks and columns) and publish its complete rows as it
    goes (:data:`PUBLISH_MASK`), when given, instead of in memory of its own."""
    spec = scenario.controller
    dt = 1.0 / spec.rate_hz
    n = int(round(scenario.duration_s * spec.rate_hz))
    coeffs = Coefficients(scenario.plant.vehicle)
    path = build_path(scenario.path)
    disturbance = build_disturbance(scenario.plant.disturbance)
    controller = build_controller(spec, scenario.plant.vehicle, path, scenario.limits, dt)
    rows = rows_of(scenario)
    initial = scenario.plant.initial
    state: State = initial.state()
    fault = ""
    try:
        controller.reset(0.0, state, initial.w0)
    except Exception as err:  # noqa: BLE001 - the controller's failure, said in one sentence
        fault = step_fault(spec.name, 0, 0.0, err)
    sensors = None if scenario.plant.sensors.exact else Sensors(scenario.plant.sensors, dt, state)

    if table is None:
        data = np.empty((n, len(rows.layout)))
        publish: Callable[[int], None] | None = None
    else:
        data, publish = table.rows, table.publish
        if data.shape != (n, len(rows.layout)) or data.dtype != np.float64:
            raise ValueError(f"a shared tick table of {data.shape} {data.dtype} for {n} "
                             f"ticks of {len(rows.layout)} columns")
    pack, take = rows.pack_taken, rows.take  # in place, ~3x faster than data[k]
    row_bytes = 8 * len(rows.layout)
    measured: State | None = None
    raw = data.data.cast("B")  # the array's own bytes, C order
    i_u, i_v, i_r = VEHICLE_STATE.indices(("u", "v", "r"))
    step, advance = controller.step, rk4_step
    every = max(1, n // 100)
    ticks = 0 if fault else n
    started = time.perf_counter()
    outputs, checked = rows.outputs, None
    runs = len(field_runs(rows.layout, outputs))   # 1, or 2 with declared diagnostics
    screen = _screen(runs)   # for more runs (the loop inlines one and two)
    for k in range(0 if fault else n):
        t = k * dt
        try:
            if sensors is not None:
                measured = sensors.measure(k, state)
            out = step(t, state if measured is None else measured)
        except Exception as err:  # noqa: BLE001 - math domain/overflow of a blown-up state,
            ticks = k             # or the controller's own failure
            if not _blown_up(state):
                fault = step_fault(spec.name, k, t, err)
            break
        try:   # the output has what the contract says, every field a finite number
            if out is not checked:
                if not isinstance(out, ControlOutput):
                    raise TypeError
                checked = out
            taken = take(out)   # then one C-level sum per run of fields (no call of ours):
            total = (sum(taken[1], sum(taken[0])) if runs == 2 else sum(taken[0])
                     if runs == 1 else screen(taken))  # NaN or infinite when a field is
            sane = total - total == 0.0                  # (or when finite ones overflow)
        except Exception:  # noqa: BLE001 - a missing or non-number field: named just below
            sane = False
        if not sane:
            problem = output_fault(spec.name, k, t, out, outputs)
            if problem is not None:
                ticks = k
                if not _blown_up(state):
                    fault = problem
                break
        tau_u, tau_r = out.tau_u, out.tau_r
        try:
            d = disturbance(t, state[i_u], state[i_v], state[i_r])
        except (ArithmeticError, ValueError):  # math domain/overflow: the state blew up
            ticks = k
            break
        pack(raw, k * row_bytes, k, t, state, taken, d, measured)
        if k & PUBLISH_MASK == PUBLISH_MASK and publish is not None:
            publish(k + 1)
        if recorder is not None:
            if measured is None:
                recorder.record(k, t, state, out, d)
            else:
                recorder.record(k, t, state, out, d, measured)
        try:
            state = advance(coeffs, state, tau_u, tau_r, d, dt)
        except (ArithmeticError, ValueError):
            ticks = k + 1
            break
        if k % every == 0:
            if not all(map(math.isfinite, state)):
                ticks = k + 1
                break
            if progress is not None:
                progress(k / n)
    elapsed = time.perf_counter() - started
    status = (RunStatus.FAULTED if fault else RunStatus.COMPLETED if ticks == n
              else RunStatus.DIVERGED)
    data = data[:ticks]
    if publish is not None:
        publish(ticks)
    if progress is not None:
        progress(1.0)
    result = SimResult(scenario, data, {}, status, elapsed, rows.layout.names,
                       rows.layout.units, fault)
    window = (scenario.metrics.window_start_s, scenario.metrics.window_end_s)
    series = result if sensors is None else true_errors(
        {name: result[name] for name in result.columns})
    result.metrics = {"controller": spec.name, "status": status, "ticks": result.ticks,
                      "duration_s": result.ticks * dt, "rate_hz": spec.rate_hz,
                      **({"reason": fault} if fault else {}),
                      **compute_metrics(series, scenario.limits, window, dt)}
    return result
