"""Run one scenario without devices (faster than real time) into a run directory.

Glue between :func:`hil.sim.loop.simulate` and the writers of :mod:`hil.data.record`: every tick
goes to ``ticks.parquet`` while the run goes on; ``events.jsonl`` gets ``start`` and ``end`` (or
``interrupted`` / ``error``); ``metrics.json`` is written even when the run is cut short.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from controller.base import ControlOutput
from hil.config.loader import Config, to_yaml
from hil.config.record import record_spec
from hil.config.scenario import Scenario
from hil.controllers import diagnostic_docs
from hil.data.rebuild import sim_metrics
from hil.data.record import BackgroundTickWriter, RunRecorder, TickWriter
from hil.data.rundir import RunStatus, count_rows, read_ticks
from hil.errors import ControllerError
from hil.sim.loop import SimResult, rows_of, simulate
from hil.sim.pool import raise_if_stopped
from hil.tick import SimRow
from plant.disturbances import Disturbance3
from plant.params import State


class CsvRecorder:
    """:class:`hil.sim.loop.Recorder` that appends each tick to a tick table's writer (CSV or
    Parquet: anything with ``write(row)``)."""

    def __init__(self, writer: TickWriter | BackgroundTickWriter | Any, rows: SimRow) -> None:
        self._write = writer.write
        self._row = rows.row

    def record(self, tick: int, t: float, state: State, out: ControlOutput,
               d: Disturbance3, measured: State | None = None) -> None:
        """Write tick ``tick`` (time ``t`` [s]) as one row of the run's layout
        (:func:`hil.sim.loop.rows_of`: with the ``measured`` state when the sensors are
        modelled, then the controller's diagnostics)."""
        self._write(self._row(tick, t, state, out, d, () if measured is None else measured))


def with_scenario(config: Config, scenario: Scenario) -> Config:
    """``config`` with its scenario replaced (for ``--controller``, ``compare``)."""
    return dataclasses.replace(config, scenario=scenario)


def run_to_dir(config: Config, run_dir: str | Path,
               progress: Callable[[float], None] | None = None,
               background: bool = True, every: int = 1) -> SimResult:
    """Simulate ``config.scenario`` and write the complete run directory ``run_dir``, its tick
    table as ``ticks.parquet``, and ``ticks.csv`` beside it at the end when the config says
    ``record.csv: true``. The table is written as the run goes by a child process that reads
    it from the loop's own table in shared memory and finishes the file even when this one is
    killed (:mod:`hil.data.shared_ticks`); ``background=False`` (a campaign's points, which
    rerun when killed): in this process once the run is over, every ``every``-th tick only
    when ``every`` > 1 (the metrics are of every tick all the same).

    ``progress(fraction)`` is called as the run advances. On Ctrl-C (or any exception) the
    files written so far are closed, ``metrics.json`` says ``status: interrupted`` (or
    ``faulted`` with its ``reason`` when the controller failed while it was built or reset,
    ``error`` for any other exception) and the exception propagates.
    """
    scenario = config.scenario
    rows = rows_of(scenario)
    planned = int(round(scenario.duration_s * scenario.controller.rate_hz))
    recorder = RunRecorder(run_dir, rows.layout.names, background=background,
                           units=rows.layout.units, csv=record_spec(config.sections).csv,
                           docs=diagnostic_docs(scenario.controller.name),
                           stored=rows.layout.stored, capacity=planned if background else None,
                           every=1 if background else max(1, every))
    recorder.write_config(to_yaml(config))
    rate_hz = scenario.controller.rate_hz
    recorder.event("start", 0, 0.0, controller=scenario.controller.name,
                   duration_s=scenario.duration_s, rate_hz=rate_hz)
    started = time.perf_counter()
    try:
        if background:
            result = simulate(scenario, progress=progress, table=recorder.ticks)
        else:
            result = simulate(scenario, progress=progress)
            recorder.ticks.write_block(result.data[::max(1, every)])
    except BaseException as err:
        status = (RunStatus.INTERRUPTED if isinstance(err, KeyboardInterrupt) else
                  RunStatus.FAULTED if isinstance(err, ControllerError) else RunStatus.ERROR)
        _finish_cut_short(recorder, scenario, status, err)
        raise
    wall_s = time.perf_counter() - started
    if result.reason:
        recorder.event("controller_fault", result.ticks, result.ticks / rate_hz,
                       message=result.reason)
    recorder.event("end", max(result.ticks - 1, 0), max(result.ticks - 1, 0) / rate_hz,
                   status=result.status)
    metrics: dict[str, Any] = {**result.metrics, "elapsed_s": wall_s,
                               "ticks_per_s": result.ticks / wall_s if wall_s > 0 else None}
    recorder.finish(metrics)
    return result


def _finish_cut_short(recorder: RunRecorder, scenario: Scenario, status: RunStatus,
                      err: BaseException) -> None:
    """Close the files of a run that did not finish and say why in events and metrics."""
    with contextlib.suppress(OSError, ValueError):
        recorder.close_ticks(status)
    ticks = count_rows(recorder.ticks.path)  # the file is the truth, whatever was cut short
    t = max(ticks - 1, 0) / scenario.controller.rate_hz
    tick = max(ticks - 1, 0)
    if isinstance(err, ControllerError):   # the law failed (built, reset): the run's reason
        detail = {"reason": str(err)}
        recorder.event("controller_fault", ticks, t, message=str(err))
        recorder.event("end", tick, t, status=status)
    else:
        detail = {} if isinstance(err, KeyboardInterrupt) else {"error": repr(err)}
        recorder.event(status, tick, t, **detail)
    try:  # the metrics of what ran (over the part of the MSE window that did)
        metrics = sim_metrics(scenario, read_ticks(recorder.ticks.path))
    except (OSError, ValueError):
        metrics = {}
    recorder.finish({**metrics, "controller": scenario.controller.name, "status": status,
                     "ticks": ticks, "duration_s": ticks / scenario.controller.rate_hz,
                     **detail})


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


_progress_queue: Any = None
"""Where :func:`run_in_worker` reports its progress: the queue of the pool it runs in."""


def report_progress_to(queue: Any) -> None:
    """A worker process's initializer: :func:`run_in_worker` puts ``(run_dir, fraction)`` on
    ``queue`` (a :mod:`multiprocessing` queue) as its run advances."""
    global _progress_queue
    _progress_queue = queue


def run_in_worker(config: Config, run_dir: str, columns: Sequence[str] = ()
                  ) -> tuple[str, str, dict[str, np.ndarray]]:
    """:func:`run_to_dir` in a worker process (``hil compare`` on several cores): the run's
    status, its reason and its ``columns`` (what the caller reads of the table beyond the
    files), its progress on the queue :func:`report_progress_to` gave; it ends
    ``interrupted`` at its next progress report once the pool is stopped."""
    queue = _progress_queue

    def progress(fraction: float) -> None:
        raise_if_stopped()   # Ctrl-C, here rather than wherever the signal came (hil.sim.pool)
        if queue is not None:
            queue.put((run_dir, fraction))

    result = run_to_dir(config, run_dir, progress)
    return result.status, result.reason, {c: np.array(result[c]) for c in columns}
