"""One point of a campaign into its run directory, and the point's row of the summary.

A point's directory ``OUT/points/NNNN-<key>/`` is a run directory (``config.yaml``, the tick
table: by default every n-th tick only, at ``record.point_table_hz``, the whole table with
``record.point_full_table``; ``events.jsonl``, ``metrics.json``, of every tick) plus
``point.json``: the point's values and seed,
and, written last, its ``status`` (``completed``, ``diverged`` or ``error``), ``error`` and the host
and process that ran it. Each attempt runs in a directory of its own, renamed to the point's
when it is done: a left-over attempt (a killed worker, Ctrl-C) did not finish, and the point
runs again when the campaign is resumed. :func:`run_point` runs in a dask worker: it takes
plain data and never raises for a point that fails.
"""

from __future__ import annotations

import copy
import json
import os
import shutil
import socket
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hil.campaign.points import Point
from hil.config import schema
from hil.config.loader import resolve
from hil.config.overrides import apply_override
from hil.config.record import record_spec
from hil.config.scenario import Scenario
from hil.data.record import METRICS_FILE, read_json, write_json
from hil.errors import HilError
from hil.sim.run import run_to_dir

POINTS_DIR = "points"
POINT_FILE = "point.json"
PART = ".part-"
"""A point runs in ``NNNN-<key>.part-<pid>-<random>`` and is renamed ``NNNN-<key>`` once it
has finished, so a point directory is always a finished run and two attempts never mix."""
COMPLETED, DIVERGED, ERROR, FAULTED = "completed", "diverged", "error", "faulted"
"""A point's status: its run's (``metrics.json``), or ``error`` when it could not run."""
FINISHED = (COMPLETED, DIVERGED, ERROR, FAULTED)
"""Statuses of a point that is done (a resumed campaign does not run it again)."""

SEED_KEYS = ("plant.sensors.seed",)
"""Config keys that take the point's seed when the scenario has them and the point does not
vary them itself (the seeded parts of a run: sensor noise)."""

ROW_KEYS = ("point", "name", "cell", "draw", "seed", "status", "error")
"""The columns every row starts with; then the point's values, then its metrics."""


def point_dir(out_dir: str | Path, point: Point) -> Path:
    """Where ``point`` of the campaign in ``out_dir`` writes its run."""
    return Path(out_dir) / POINTS_DIR / point.name


def point_config_data(base: Mapping[str, Any], point: Point) -> dict[str, Any]:
    """The config data of ``point``: ``base`` with the point's values (and seed) applied."""
    data = copy.deepcopy(dict(base))
    values = dict(point.values)
    for key in SEED_KEYS:
        if key not in values and _has_key(key):
            values[key] = point.seed
    for key, value in values.items():
        apply_override(data, key.split("."), value)
    return data


def _has_key(key: str) -> bool:
    """Whether the scenario schema has the dotted ``key``."""
    cls: Any = Scenario
    for segment in key.split("."):
        fields = schema.fields_of(cls) if isinstance(cls, type) else {}
        if segment not in fields:
            return False
        cls = schema.type_of(cls, segment)
    return True


def run_point(base: Mapping[str, Any], file: str, point: Point, out_dir: str) -> dict[str, Any]:
    """Run ``point`` of the config data ``base`` (read from ``file``) into its directory under
    ``out_dir`` and return its summary row. A point already finished there is not run again
    (dask reruns the finished tasks of a lost worker whose results were not collected). A
    config mistake, an exception or a divergence is the point's status and error, not an
    exception; Ctrl-C propagates (the point stays unfinished)."""
    final = point_dir(out_dir, point)
    done = read_row(final)
    if done is not None:  # another attempt finished it (a worker lost after it finished)
        return done
    where = final.with_name(f"{final.name}{PART}{os.getpid()}-{uuid.uuid4().hex[:8]}")
    where.mkdir(parents=True)
    write_json(where / POINT_FILE, point.to_data())
    status, error = COMPLETED, ""
    try:
        config = resolve(point_config_data(base, point), file)
        every = record_spec(config.sections).every(config.scenario.controller.rate_hz)
        result = run_to_dir(config, where, background=False,  # a killed point reruns
                            every=every)
        if result.status == DIVERGED:
            status = DIVERGED
            error = (f"the state stopped being finite at t = "
                     f"{result.metrics.get('duration_s', 0.0):.3f} s")
    except HilError as err:
        status, error = ERROR, str(err)
    except Exception as err:  # noqa: BLE001 - one broken point must not end the campaign
        status, error = ERROR, f"{type(err).__name__}: {err}"
    if status == ERROR and not (where / METRICS_FILE).is_file():
        write_json(where / METRICS_FILE, {"status": "error", "error": error})
    write_json(where / POINT_FILE, {**point.to_data(), "status": status, "error": error,
                                    "host": socket.gethostname(), "pid": os.getpid()})
    if final.exists():  # left by an older version, or a concurrent attempt won
        shutil.rmtree(final)
    where.rename(final)
    row = read_row(final)
    assert row is not None
    return row


def remove_parts(out_dir: str | Path) -> None:
    """Remove what attempts that never finished left under ``out_dir`` (call only while no
    point of the campaign runs)."""
    for part in (Path(out_dir) / POINTS_DIR).glob(f"*{PART}*"):
        shutil.rmtree(part, ignore_errors=True)


def read_row(where: str | Path) -> dict[str, Any] | None:
    """The summary row of the point in directory ``where``, or None if it did not finish."""
    try:
        described = read_json(Path(where) / POINT_FILE)
        metrics = read_json(Path(where) / METRICS_FILE)
    except (OSError, json.JSONDecodeError):
        return None
    if described.get("status") not in FINISHED:
        return None
    row: dict[str, Any] = {"point": described["index"], "name": described["name"],
                           "cell": described["cell"], "draw": described["draw"],
                           "seed": described["seed"], "status": described["status"],
                           "error": described.get("error", "")}
    row.update(described["values"])
    for key, value in metrics.items():
        if key in ("status", "error"):
            continue
        if isinstance(value, list):
            row.update({f"{key}_{i}": v for i, v in enumerate(value)})
        else:
            row[key] = value
    return row
