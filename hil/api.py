"""The Python API for scripts and notebooks: load a config, simulate, compare, read runs.

    import hil
    config = hil.load("bench_configs/sil_paper.yaml", overrides={"duration_s": 60})
    run = hil.simulate(config)
    run.metrics["mse_p"], run.ticks["y_e"], run.ticks.units["y_e"]
    run.save("runs/mine")
    again = hil.open_run("runs/mine")           # a simulation's or a bench run's directory
    runs = hil.compare(config, controllers=["proposed", "los_pid"])
    runs = hil.compare(config, workers=0)       # one process per core, as hil compare

Nothing here prints or exits: mistakes are the project's exceptions (:mod:`hil.errors`),
a ConfigError for a config, a controller or a directory that is not what was expected.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from controller.spec import SHIPPED
from hil.config.loader import Config, load_config, to_yaml
from hil.controllers import controller_names, diagnostic_docs, diagnostics_of, with_controller
from hil.data.record import RunRecorder, json_ready  # json_ready: what metrics.json holds
from hil.data.rundir import (
    EVENTS_FILE,
    METRICS_FILE,
    TICKS_PARQUET,
    read_config,
    read_events,
    read_metrics,
    read_ticks,
    ticks_path,
)
from hil.errors import ConfigError
from hil.sim.loop import simulate as run_scenario
from hil.sim.pool import raise_if_stopped, run_in_pool
from hil.sim.run import cores
from hil.tick import MEASURED_ROW, UNITS


class Ticks(Mapping[str, np.ndarray]):
    """A run's tick table: each column by name as a numpy array, in recorded order, with its
    SI unit in :attr:`units`."""

    def __init__(self, columns: Mapping[str, np.ndarray], units: Mapping[str, str]) -> None:
        self._columns = dict(columns)
        self.units: dict[str, str] = {name: units.get(name, "") for name in self._columns}

    def __getitem__(self, name: str) -> np.ndarray:
        return self._columns[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)

    @property
    def rows(self) -> int:
        """Number of ticks recorded."""
        return len(next(iter(self._columns.values()))) if self._columns else 0

    def __repr__(self) -> str:
        return f"Ticks({self.rows} rows: {', '.join(self._columns)})"


@dataclasses.dataclass
class Run:
    """One run: its ``metrics`` (as ``metrics.json`` holds them), its ``ticks``, the resolved
    ``config`` (plain data, as ``config.yaml`` holds it) and its ``events``."""

    metrics: dict[str, Any]
    ticks: Ticks
    config: dict[str, Any]
    events: list[dict[str, Any]] = dataclasses.field(default_factory=list)

    @property
    def status(self) -> str:
        """How the run ended (:class:`hil.data.rundir.RunStatus`: ``completed``,
        ``diverged``, ``faulted``, ...)."""
        return str(self.metrics.get("status", ""))

    def save(self, run_dir: str | Path) -> Path:
        """Write the run directory ``run_dir`` as ``hil run`` does (config.yaml, ticks.parquet
        with each column's unit, events.jsonl, metrics.json; no figures: ``hil report DIR``
        draws them)."""
        recorder = RunRecorder(run_dir, tuple(self.ticks), units=self.ticks.units,
                               docs=_docs(self.config), stored=_stored(self.ticks))
        try:
            recorder.write_config(yaml.safe_dump(self.config, sort_keys=False))
            if len(self.ticks):   # one row group, each column cast back to its stored type
                recorder.ticks.write_block(np.column_stack(
                    [np.asarray(self.ticks[c], dtype=np.float64) for c in self.ticks]))
            for event in self.events:
                fields = {k: v for k, v in event.items() if k not in ("kind", "tick", "t")}
                recorder.event(event["kind"], event["tick"], event["t"], **fields)
        finally:
            recorder.finish(self.metrics)
        return Path(run_dir)


def load(path: str | Path, overrides: Mapping[str, Any] | Iterable[str] = ()) -> Config:
    """The typed config of the YAML file ``path`` with ``overrides`` applied: a mapping of
    dotted keys to values (``{"plant.initial.x": 4}``) or ``"KEY=VALUE"`` strings as
    ``--set`` takes them."""
    if isinstance(overrides, Mapping):
        overrides = [f"{key}={json.dumps(value)}" for key, value in overrides.items()]
    return load_config(path, list(overrides))


def _config(config: Config | str | Path) -> Config:
    return config if isinstance(config, Config) else load(config)


def simulate(config: Config | str | Path) -> Run:
    """Run ``config``'s scenario faster than real time, in memory (no files)."""
    return _simulate(_config(config))


def _simulate_in_worker(config: Config) -> Run:
    """:func:`simulate` on a pool's worker, ending at its next progress report when the pool
    is stopped (:mod:`hil.sim.pool`)."""
    return _simulate(config, raise_if_stopped)


def _simulate(config: Config, progress: Callable[[float], None] | None = None) -> Run:
    if config.has_devices:
        raise ConfigError("devices", "absent for hil.simulate (a config with devices is a "
                          "bench run: hil run CONFIG)", ", ".join(config.devices), config.file)
    result = run_scenario(config.scenario, progress=progress)
    metrics = json.loads(json.dumps(json_ready(
        {**result.metrics, "elapsed_s": result.elapsed_s})))
    ticks = Ticks({name: result[name] for name in result.columns}, result.units)
    events = [{"kind": "start", "tick": 0, "t": 0.0,
               "controller": config.scenario.controller.name}]
    if result.reason:
        events.append({"kind": "controller_fault", "tick": result.ticks,
                       "t": result.ticks / config.scenario.controller.rate_hz,
                       "message": result.reason})
    return Run(metrics, ticks, _plain(to_yaml(config)), events)


def compare(config: Config | str | Path, controllers: Sequence[str] = (),
            workers: int = 1) -> dict[str, Run]:
    """Each of ``controllers`` (registered names or import paths; default: the shipped three)
    on ``config``'s scenario, by the controller's name, on ``workers`` processes: 1 (the
    default) one after the other in this process, 0 one per core (at most one per
    controller), as ``hil compare`` runs them. The processes are spawned, so a script that
    asks for more than one runs its own code under ``if __name__ == "__main__":``."""
    config = _config(config)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ValueError(f"workers must be a whole number of processes, 0 for one per core, "
                         f"not {workers!r}")
    configs = {name: dataclasses.replace(config, scenario=dataclasses.replace(
        config.scenario, controller=with_controller(config.scenario.controller, given)))
        for given, name in controller_names(controllers or SHIPPED).items()}
    workers = min(len(configs), workers or cores())
    if workers <= 1:
        return {name: simulate(run_config) for name, run_config in configs.items()}
    return run_in_pool({name: (_simulate_in_worker, (run_config,))
                        for name, run_config in configs.items()}, workers)


def open_run(run_dir: str | Path) -> Run:
    """Read the run directory ``run_dir`` (of ``hil run``, a bench run or :meth:`Run.save`)
    through the one reader of run directories (:mod:`hil.data.rundir`; an old ``ok`` status
    reads as ``completed``)."""
    run_dir = Path(run_dir)
    if not ticks_path(run_dir).is_file() or not (run_dir / METRICS_FILE).is_file():
        raise ConfigError("", f"a run directory with {TICKS_PARQUET} (or ticks.csv) and "
                          f"{METRICS_FILE}", None, str(run_dir))
    config = read_config(run_dir)
    events = read_events(run_dir / EVENTS_FILE) if (run_dir / EVENTS_FILE).is_file() else []
    columns = read_ticks(ticks_path(run_dir))
    return Run(read_metrics(run_dir), Ticks(columns, _units(columns, config)), config, events)


def _units(columns: Iterable[str], config: Mapping[str, Any]) -> dict[str, str]:
    """The unit of each column: the tick's named fields (:data:`hil.tick.UNITS`, the bench's
    included; a device's latency in us), the controller's declared diagnostics when its class
    can be found here, else none."""
    units = dict(UNITS)
    name = (config.get("controller") or {}).get("name")
    if isinstance(name, str):
        with contextlib.suppress(ConfigError):  # not installed here: no units for its columns
            units.update({d.name: d.unit for d in diagnostics_of(name)})
    return {c: units.get(c, "us" if c.endswith("_latency_us") else "") for c in columns}


def _docs(config: Mapping[str, Any]) -> dict[str, str]:
    """The meaning of the controller's declared diagnostics when its class can be found here
    (else none: ``ticks.parquet`` then records them without)."""
    name = (config.get("controller") or {}).get("name")
    if isinstance(name, str):
        with contextlib.suppress(ConfigError):
            return diagnostic_docs(name)
    return {}


def _stored(ticks: Ticks) -> dict[str, tuple[str, str]]:
    """The columns of ``ticks`` not stored as float64, and why: as the tick's layout declares
    them (:attr:`hil.tick.Layout.stored`), else as they were read back (a float32 column of a
    bench run)."""
    declared = MEASURED_ROW.stored
    kinds = {np.dtype(np.int64): "int64", np.dtype(np.float32): "float32",
             np.dtype(np.bool_): "bool"}
    out = {}
    for name in ticks:
        kind = kinds.get(np.asarray(ticks[name]).dtype)
        if name in declared:
            out[name] = declared[name]
        elif kind is not None:
            out[name] = (kind, f"stored as {kind} in the run directory it was read from")
    return out


def _plain(yaml_text: str) -> dict[str, Any]:
    """The resolved config as the plain data ``config.yaml`` holds."""
    data = yaml.safe_load(yaml_text)
    return data if isinstance(data, dict) else {}


__all__ = ["Run", "Ticks", "compare", "load", "open_run", "simulate"]
