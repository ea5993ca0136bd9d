"""A run's tick table in the formats other tools read: TDMS (LabVIEW, DIAdem, VeriStand; written
with npTDMS) and MCAP (Foxglove, PlotJuggler; written with the ``mcap`` package).

Both are made from the run directory's ``ticks.parquet`` through its public readers
(:func:`hil.data.parquet_ticks.read_parquet_ticks`, ``column_meanings``), its columns split
the same way (:func:`groups`): one group for the vehicle (every column the simulation
records: time, state, guidance, inputs, disturbances, the controller's diagnostics, the
bench's loop timing), then one per declared actuator (its setpoint, what its device reported,
that device's exchange latency), then one per device that drives no actuator found in the
table. A bench run directory from before the actuators were named (``speed_rad_s``,
``angle_rad``, ...) is exported under today's names
(:func:`hil.data.bench_figures.with_actuator_names`).

- TDMS (:func:`write_tdms`): one TDMS group per group, ``t`` [s] its first channel, each
  column one float64 channel named as in ``ticks.parquet``, with the properties
  ``unit_string`` (the unit, as DIAdem and LabVIEW read it) and ``description``; the file's
  properties are the run's metadata (:func:`run_properties`).
- MCAP (:func:`write_mcap`): one channel per group (``/vehicle``, ``/actuators/NAME``,
  ``/devices/NAME``), JSON messages with a JSON schema (``jsonschema``: Foxglove and
  PlotJuggler decode them with no custom code), one message per tick and channel, its log
  time and publish time the tick's ``t`` in ns since the run's start, its sequence the tick;
  each field's unit is in the schema (``unit``, and in its ``description``), a value a tick
  did not have (NaN) is ``null``. The run's metadata is an MCAP metadata record ``hil``.

npTDMS and mcap are the optional ``export`` extra (``pip install 'hil[export]'``): they are
imported by the writer of their format, which says which extra to install when they are
missing (:class:`hil.errors.BackendNotAvailable`, exit code 2).
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import yaml

from hil.data.bench_figures import with_actuator_names
from hil.data.parquet_ticks import CONFIG_KEY, STATUS_KEY, column_meanings, read_parquet_ticks
from hil.data.rundir import TICKS_PARQUET, read_metrics
from hil.errors import BackendNotAvailable
from hil.tick import actuators_in

TICKS_TDMS = "ticks.tdms"
TICKS_MCAP = "ticks.mcap"
EXTRA = "export"
"""The optional extra that brings npTDMS and mcap."""

TIME_COLUMN = "t"
VEHICLE = "vehicle"
LATENCY_SUFFIX = "_latency_us"


@dataclass(frozen=True)
class Group:
    """Columns exported together: a TDMS group, an MCAP channel. ``kind``: ``vehicle``,
    ``actuator`` or ``device``; ``device``: the device that drives an actuator (None when the
    table does not say)."""

    name: str
    kind: str
    columns: tuple[str, ...]
    device: str | None = None

    @property
    def topic(self) -> str:
        """The MCAP topic: ``/vehicle``, ``/actuators/NAME``, ``/devices/NAME``."""
        return f"/{self.name}" if self.kind == VEHICLE else f"/{self.kind}s/{self.name}"


@dataclass(frozen=True)
class RunTable:
    """A run's tick table as the exports read it: the columns by name (float64, in the file's
    order, today's actuator names), each column's unit and meaning, the file's metadata
    (``hil.config``, ``hil.status``), the run's ``metrics.json`` and the run directory's name."""

    columns: dict[str, np.ndarray]
    units: dict[str, str]
    docs: dict[str, str]
    meta: dict[str, str]
    metrics: dict[str, Any]
    name: str

    @property
    def ticks(self) -> int:
        """Rows in the table."""
        return len(self.columns[TIME_COLUMN]) if TIME_COLUMN in self.columns else 0


def read_run_table(run_dir: str | Path) -> RunTable:
    """The ``ticks.parquet`` of ``run_dir`` with its units and metadata; the columns of a
    bench run from before the actuators were named under today's names. A ValueError when
    the table has no ``t`` column (an OSError or ArrowInvalid from the reader as it is)."""
    run_dir = Path(run_dir)
    path = run_dir / TICKS_PARQUET
    columns, units, meta = read_parquet_ticks(path)
    docs = column_meanings(path)[1]
    renamed = with_actuator_names(columns)
    rename = dict(zip(columns, renamed, strict=True))   # the same order: old -> new name
    if TIME_COLUMN not in renamed:
        raise ValueError(f"{path} has no '{TIME_COLUMN}' column (the tick times)")
    return RunTable(dict(renamed), {rename[k]: v for k, v in units.items()},
                    {rename[k]: v for k, v in docs.items()}, meta, read_metrics(run_dir),
                    run_dir.resolve().name)


def devices_of_actuators(config_yaml: str) -> dict[str, str]:
    """Actuator -> the device that drives it, as a run's resolved config declares them (a list
    under ``actuators:``, each ``device`` defaulting to its ``name``); {} for the paper's set
    or a config that cannot be read (each actuator is then driven by the device of its
    name)."""
    try:
        data = yaml.safe_load(config_yaml) if config_yaml else None
    except yaml.YAMLError:
        return {}
    decls = data.get("actuators") if isinstance(data, dict) else None
    if not isinstance(decls, list):
        return {}
    return {str(d["name"]): str(d.get("device") or d["name"]) for d in decls
            if isinstance(d, dict) and d.get("name")}


def groups(names: list[str], config_yaml: str = "") -> list[Group]:
    """The table's columns ``names`` split into the vehicle's, each actuator's and each
    remaining device's (the module's docstring); every column in exactly one group, ``t`` in
    each as well (first)."""
    driven_by = devices_of_actuators(config_yaml)
    taken = {TIME_COLUMN}
    out: list[Group] = []
    for pair in actuators_in(names):
        device = driven_by.get(pair.actuator, pair.actuator)
        latency = f"{device}{LATENCY_SUFFIX}"
        own = [pair.setpoint, pair.feedback] + ([latency] if latency in names else [])
        taken.update(own)
        out.append(Group(pair.actuator, "actuator", (TIME_COLUMN, *own), device))
    for name in names:
        if name.endswith(LATENCY_SUFFIX) and name not in taken:
            taken.add(name)
            device = name.removesuffix(LATENCY_SUFFIX)
            out.append(Group(device, "device", (TIME_COLUMN, name), device))
    vehicle = [name for name in names if name not in taken or name == TIME_COLUMN]
    return [Group(VEHICLE, VEHICLE, tuple(vehicle)), *out]


def run_properties(table: RunTable) -> dict[str, str | int | float | bool]:
    """The run's metadata as flat properties: ``name`` (the run directory's), ``hil.status``,
    ``hil.config`` (the resolved config's YAML), ``ticks``, and each entry of ``metrics.json``
    as ``metrics.KEY`` (a number, a string or a flag as it is, a list or mapping as JSON; a
    null left out)."""
    props: dict[str, str | int | float | bool] = {
        "name": table.name, "ticks": table.ticks,
        STATUS_KEY: table.meta.get(STATUS_KEY, ""), CONFIG_KEY: table.meta.get(CONFIG_KEY, "")}
    for key, value in table.metrics.items():
        if value is None:
            continue
        props[f"metrics.{key}"] = (value if isinstance(value, str | int | float | bool)
                                   else json.dumps(value))
    return props


PACKAGES = {"tdms": "nptdms", "mcap": "mcap"}
"""The package (as imported) that writes each format, from the ``export`` extra."""


def missing_extra(fmt: str) -> BackendNotAvailable:
    """The one sentence for format ``fmt`` when its package is not installed."""
    return BackendNotAvailable(f"hil export --{fmt} needs the {PACKAGES[fmt]} package, which "
                               f"is not installed: pip install 'hil[{EXTRA}]'")


def require(fmt: str) -> None:
    """Raise :func:`missing_extra` unless the package that writes format ``fmt`` is
    installed (nothing is imported)."""
    if importlib.util.find_spec(PACKAGES[fmt]) is None:
        raise missing_extra(fmt)


@contextmanager
def _replacing(out: Path) -> Iterator[Path]:
    """A temporary path beside ``out`` that replaces ``out`` when the block ends without an
    error (a failed export leaves no half-written file, and an older export in place)."""
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_tdms(table: RunTable, out: str | Path) -> Path:
    """Write ``table`` as a TDMS file at ``out`` (the module's docstring); returns its path."""
    try:
        from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter
    except ModuleNotFoundError:
        raise missing_extra("tdms") from None
    out = Path(out)
    objects: list[Any] = [RootObject(properties=run_properties(table))]
    for group in groups(list(table.columns), table.meta.get(CONFIG_KEY, "")):
        props: dict[str, str] = {"kind": group.kind}
        if group.device is not None:
            props["device"] = group.device
        objects.append(GroupObject(group.name, properties=props))
        objects += [ChannelObject(group.name, name, np.ascontiguousarray(table.columns[name]),
                                  properties={"unit_string": table.units.get(name, ""),
                                              "description": table.docs.get(name, "")})
                    for name in group.columns]
    with _replacing(out) as tmp, TdmsWriter(str(tmp)) as writer:
        writer.write_segment(objects)
    return out


def json_schema(group: Group, table: RunTable) -> dict[str, Any]:
    """The JSON schema of ``group``'s messages: an object of numbers (or null), each with its
    ``unit`` and a ``description`` that ends with the unit in brackets."""
    fields = {}
    for name in group.columns:
        unit, doc = table.units.get(name, ""), table.docs.get(name, "")
        fields[name] = {"type": ["number", "null"], "unit": unit,
                        "description": f"{doc} [{unit}]".strip() if unit else doc}
    return {"title": f"hil.{group.kind}", "description": f"{group.kind} {group.name}",
            "type": "object", "properties": fields}


def _text(value: str) -> pa.Scalar:
    return pa.scalar(value, pa.large_string())


MESSAGE_BLOCK = 16384
"""Ticks whose messages are made at once (bounds the memory: ~0.7 kB per tick of 39 columns)."""


def messages(table: RunTable, names: tuple[str, ...]) -> Iterator[bytes]:
    """One JSON message of the columns ``names`` per tick, in order: ``{"t":0.01,...}``, each
    value the shortest text that reads back as the same float64 (Arrow's cast to string,
    vectorised: ``repr`` per value costs ~5 s for 200,000 ticks of 39 columns), a value that
    is not finite (NaN: a tick did not have it) ``null``."""
    keys = [_text(("{" if i == 0 else ",") + json.dumps(name) + ":")
            for i, name in enumerate(names)]
    for first in range(0, table.ticks, MESSAGE_BLOCK):
        parts: list[Any] = []
        for key, name in zip(keys, names, strict=True):
            values = pa.array(table.columns[name][first:first + MESSAGE_BLOCK], pa.float64())
            parts += [key, pc.if_else(pc.is_finite(values),
                                      pc.cast(values, pa.large_string()), _text("null"))]
        joined = pc.binary_join_element_wise(*parts, _text("}"), _text(""))
        offsets = np.frombuffer(joined.buffers()[1], np.int64)[
            joined.offset:joined.offset + len(joined) + 1].tolist()
        data = memoryview(joined.buffers()[2] or b"")
        for start, end in zip(offsets[:-1], offsets[1:], strict=True):
            yield bytes(data[start:end])


def log_times_ns(t: np.ndarray) -> list[int]:
    """Each tick's log time [ns since the run's start] from its time ``t`` [s]; a ValueError
    for a time that is not finite or below zero (a message's log time is unsigned)."""
    if t.size and not (np.isfinite(t).all() and t.min() >= 0.0):
        raise ValueError("the tick times 't' must be finite and not negative")
    return [int(round(v * 1e9)) for v in t.tolist()]


def write_mcap(table: RunTable, out: str | Path) -> Path:
    """Write ``table`` as an MCAP file at ``out`` (the module's docstring); returns its path."""
    try:
        from mcap.writer import Writer
    except ModuleNotFoundError:
        raise missing_extra("mcap") from None
    out = Path(out)
    times = log_times_ns(table.columns[TIME_COLUMN])
    ticks = (table.columns["tick"].tolist() if "tick" in table.columns
             else list(range(len(times))))
    channels = []
    with _replacing(out) as tmp, open(tmp, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="hil")
        for group in groups(list(table.columns), table.meta.get(CONFIG_KEY, "")):
            schema_id = writer.register_schema(
                name=f"hil.{group.kind}", encoding="jsonschema",
                data=json.dumps(json_schema(group, table)).encode())
            units = {name: table.units.get(name, "") for name in group.columns}
            meta = {"kind": group.kind, "units": json.dumps(units)}
            if group.device is not None:
                meta["device"] = group.device
            channel = writer.register_channel(topic=group.topic, message_encoding="json",
                                              schema_id=schema_id, metadata=meta)
            channels.append((channel, messages(table, group.columns)))
        for i, log_time in enumerate(times):
            sequence = int(ticks[i]) if math.isfinite(ticks[i]) else i
            for channel, each in channels:
                writer.add_message(channel_id=channel, log_time=log_time, data=next(each),
                                   publish_time=log_time, sequence=sequence)
        writer.add_metadata("hil", {k: str(v) for k, v in run_properties(table).items()})
        writer.finish()
    return out


FORMATS: Mapping[str, tuple[str, Callable[[RunTable, str | Path], Path]]] = {
    "tdms": (TICKS_TDMS, write_tdms), "mcap": (TICKS_MCAP, write_mcap)}
"""Each format's file name (beside ``ticks.parquet``) and writer."""
