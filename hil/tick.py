"""The tick as named data: the name, unit and place of every float a control tick carries.

As python-control's labelled systems do, the names are the truth and the index maps are built
once (:attr:`Layout.index`, :meth:`Layout.indices`). Each field is described once
(:class:`Field`: name, unit, whether the bench keeps its column in memory), each group of
fields once, in its order, and each record once, as the concatenation of its groups:

- :data:`SIM_ROW`: the fields every row of a simulation's ``ticks.parquet`` starts with:
  :data:`CLOCK`, :data:`VEHICLE`, :data:`GUIDANCE`, :data:`INPUTS`, :data:`DISTURBANCE`; the
  run's controller's declared diagnostics follow (:class:`SimRow`, :mod:`controller.contract`);
- :func:`bench_row`: one row of a bench's ``ticks.parquet``: the simulation's (with the
  measured state when the sensors are modelled), then :func:`bench_fields` (each declared
  actuator's setpoint and feedback, lateness) and each device's exchange latency;
- :data:`STATE`: what the bench's plant process publishes (``t``, :data:`VEHICLE`,
  :data:`DISTURBANCE`, :data:`APPLIED`, :data:`MEASURED`);
- :func:`feedback_layout`: what the controller process gives back to the plant (what each
  actuator's device reported), and :func:`setpoint_layout`, what the allocation gives them.

The packers (:class:`SimRow`, :class:`BenchRow`, :func:`pack_state`) are generated from a
record's layout and the names of what they are given (a field's value, a record of a known
layout, an object with the fields as attributes), as :mod:`dataclasses` generates
``__init__``: the record's order is only in its layout, and each packer is still one call of
:meth:`struct.Struct.pack_into` with the values in place (no tuple or array built per tick
beyond the call's arguments). The standard outputs of a controller are named in
:mod:`controller.base` (``controller`` imports nothing from ``hil``).

Units are SI (:data:`UNITS`; ``docs/run-directory.md`` and ``docs/bench.md`` say what each
field means).
"""

from __future__ import annotations

import keyword
import struct
from array import array
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from operator import attrgetter, itemgetter
from typing import TYPE_CHECKING, Any, NamedTuple

from controller.base import APPLIED_UNITS, DEMANDED_UNITS, GUIDANCE_UNITS, OUTPUT_FIELDS
from controller.contract import Diagnostic
from controller.metrics import ESTIMATE_OF

if TYPE_CHECKING:
    from _typeshed import WriteableBuffer as Buffer

    from controller.base import ControlOutput


STORED_TYPES = ("float64", "float32", "int64", "bool")
"""What a field's column may be stored as in ``ticks.parquet`` (the records in memory are
float64 whatever the column: :mod:`hil.data.parquet_ticks` casts as it writes)."""


@dataclass(frozen=True, slots=True)
class Field:
    """One float64 field of a tick's records: its ``name``, its SI ``unit`` (None where a
    layout has none), whether the bench ``kept`` its column in memory for the end-of-run
    metrics (:attr:`Layout.kept`; every column goes to ``ticks.parquet``), and the type its
    column is ``stored`` as (:data:`STORED_TYPES`; float64 unless the field is a count, a flag,
    or a reading no more precise than float32, each said in ``reason``: a stored float32 needs
    one, as the values the metrics read must come back from the file as they were)."""

    name: str
    unit: str | None = None
    kept: bool = False
    stored: str = "float64"
    reason: str = ""

    def __post_init__(self) -> None:
        if self.stored not in STORED_TYPES:
            raise ValueError(f"field {self.name!r}: stored as one of {STORED_TYPES}, "
                             f"got {self.stored!r}")
        if self.stored == "float32" and not self.reason:
            raise ValueError(f"field {self.name!r}: a float32 column needs its reason (why "
                             "its source is no more precise)")


def _fields(units: Mapping[str, str], kept: Iterable[str] = ()) -> tuple[Field, ...]:
    """The fields ``name -> unit`` of ``units``, in its order, those named in ``kept``
    kept."""
    kept = frozenset(kept)
    if not kept <= units.keys():
        raise ValueError(f"kept fields {sorted(kept - units.keys())} are not among "
                         f"{list(units)}")
    return tuple(Field(name, unit, name in kept) for name, unit in units.items())


def _names(fields: Iterable[Field]) -> tuple[str, ...]:
    return tuple(f.name for f in fields)


class Layout:
    """The float64 fields of a record, in order (:attr:`fields`), with their names, units and
    the index map ``index[name] -> place`` built once."""

    __slots__ = ("fields", "names", "index", "units", "kept", "stored")

    def __init__(self, fields: Iterable[Field | str],
                 units: Mapping[str, str] | None = None) -> None:
        given = tuple(f if isinstance(f, Field) else Field(f) for f in fields)
        if units is not None:
            missing = [f.name for f in given if f.name not in units]
            if missing:
                raise ValueError(f"no unit for the fields {missing}")
            given = tuple(Field(f.name, units[f.name], f.kept, f.stored, f.reason)
                          for f in given)
        self.fields: tuple[Field, ...] = given
        self.names: tuple[str, ...] = _names(given)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"duplicate field names in {list(self.names)}")
        if not self.names:
            raise ValueError("a layout needs at least one field")
        self.index: dict[str, int] = {name: i for i, name in enumerate(self.names)}
        self.units: dict[str, str] = {}
        """Each field's unit; empty when some field has none."""
        if all(f.unit is not None for f in given):
            self.units = {f.name: f.unit for f in given if f.unit is not None}
        self.kept: tuple[str, ...] = tuple(f.name for f in given if f.kept)
        """The fields the bench keeps in memory for the end-of-run metrics, in order."""
        self.stored: dict[str, tuple[str, str]] = {
            f.name: (f.stored, f.reason) for f in given if f.stored != "float64"}
        """The fields whose column is not stored as float64: what each is stored as, and why
        (:attr:`Field.stored`, :attr:`Field.reason`)."""

    def indices(self, names: Iterable[str]) -> tuple[int, ...]:
        """The places of ``names`` (a KeyError names an unknown field)."""
        return tuple(self.index[name] for name in names)

    def getter(self, names: Sequence[str]) -> itemgetter[Any]:
        """``getter(record)`` -> the fields ``names`` of a record of this layout, as a tuple
        (an :func:`operator.itemgetter` on the precomputed places)."""
        if len(names) < 2:
            raise ValueError("a getter takes two fields or more (index one field directly)")
        return itemgetter(*self.indices(names))

    def __add__(self, other: Layout) -> Layout:
        """This layout's fields, then ``other``'s (units kept where both have them)."""
        return Layout(self.fields + other.fields)

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Layout) and other.names == self.names

    def __hash__(self) -> int:
        return hash(self.names)

    def __repr__(self) -> str:
        return f"Layout({list(self.names)!r})"


# -- the fields, each described once, in its group's order --------------------------------

TIME = Field("t", "s", kept=True)
"""The tick's time since the start [s]."""
CLOCK_FIELDS = (Field("tick", "1", kept=True, stored="int64",
                     reason="a count: stored as an integer (delta-encoded, nearly free)"), TIME)
"""Control tick number (from 0, contiguous) and its time [s]."""
VEHICLE_FIELDS = (Field("x", "m", kept=True), Field("y", "m", kept=True),
                  Field("psi", "rad", kept=True), Field("u", "m/s", kept=True),
                  Field("v", "m/s"), Field("r", "rad/s", kept=True))
"""The vehicle state, in :data:`plant.params.State` order (the pose is kept for the true
state's errors when the sensors are modelled: :func:`hil.data.rebuild.true_errors`)."""
GUIDANCE_FIELDS = _fields(GUIDANCE_UNITS, kept=("x_F", "y_F", "psi_F", "x_e", "y_e", "psi_e",
                                                "e_psi", "psi_d", "u_d", "r_d"))
"""The controller's guidance and path-frame errors (:data:`controller.base.GUIDANCE_UNITS`),
those the metrics read kept."""
DEMANDED_FIELDS = _fields(DEMANDED_UNITS, kept=DEMANDED_UNITS)
"""The thrust [N] and yaw moment [N m] the control law demanded (before saturation)."""
APPLIED_FIELDS = _fields(APPLIED_UNITS, kept=APPLIED_UNITS)
"""The inputs that act on the plant (on the bench: what the reported actuators produce)."""
DISTURBANCE_FIELDS = (Field("d_u", "m/s^2", kept=True), Field("d_v", "m/s^2", kept=True),
                      Field("d_r", "rad/s^2", kept=True))
"""The true lumped disturbances, in :data:`plant.disturbances.Disturbance3` order."""
MEASURED_FIELDS = tuple(Field(f"{f.name}_meas", f.unit, kept=f.name == "x")
                        for f in VEHICLE_FIELDS)
"""The vehicle state as the sensors measured it (``x_meas`` ... ``r_meas``, units of
:data:`VEHICLE`; :data:`plant.sensors.MEASURED`); ``x_meas`` is kept: the end-of-run metrics
tell by it that the true state's errors must be recomputed
(:data:`hil.data.rebuild.MEASURED_X`)."""

LATENESS = "lateness_us"
"""How late the tick woke after its deadline [us]."""
EXCHANGE = "exchange_us"
"""How long the tick's device exchanges took together, from the first request sent to the
last reply taken [us] (NaN on a tick that exchanged with no device): against each device's
latency it shows whether they overlapped."""
SWAY = "tau_v"
"""The sway force the plant applied [N] (actuators with a sideways component: a tunnel
thruster, an angled thruster)."""


class ActuatorColumns(NamedTuple):
    """One actuator's columns in a bench's rows: the ``setpoint`` sent to its device and the
    ``feedback`` the device reported, both in ``unit`` (:func:`hil.bench.layout.actuator_columns`
    names them)."""

    setpoint: str
    feedback: str
    unit: str

    @property
    def actuator(self) -> str:
        """The actuator's name (the columns' prefix, before the quantity)."""
        return self._head.rsplit("_", 1)[0]

    @property
    def label(self) -> str:
        """``NAME quantity`` (``rudder angle``), for figures and tables."""
        return self._head.replace("_", " ")

    @property
    def _head(self) -> str:
        head, mark, _ = self.setpoint.partition(SETPOINT_MARK)
        return head if mark else self.setpoint.removesuffix(SETPOINT_END)


SETPOINT_MARK = "_sp_"
"""What an actuator's setpoint column has between its name and quantity and its unit."""
SETPOINT_END = "_sp"
"""How the setpoint column of a signal with no unit suffix (``command``) ends."""


def actuators_in(names: Iterable[str]) -> list[ActuatorColumns]:
    """The actuators' column pairs found among ``names`` (a tick table's columns), in their
    order: each ``HEAD_sp_UNIT`` whose ``HEAD_UNIT`` is there too (:class:`ActuatorColumns`,
    its unit read from the suffix: ``rad_s`` -> ``rad/s``)."""
    given = list(names)
    present = set(given)
    found = []
    for column in given:
        head, mark, suffix = column.partition(SETPOINT_MARK)
        if mark and head and suffix and f"{head}_{suffix}" in present:
            found.append(ActuatorColumns(column, f"{head}_{suffix}", suffix.replace("_", "/", 1)
                                         if suffix.count("_") == 1 else suffix))
        elif column.endswith(SETPOINT_END) and column[:-len(SETPOINT_END)] in present:
            found.append(ActuatorColumns(column, column[:-len(SETPOINT_END)], ""))
    return found


def bench_fields(actuators: Sequence[ActuatorColumns], sway: bool = False,
                 extra: Sequence[Field] = ()) -> tuple[Field, ...]:
    """The bench's fields of a row, after the simulation's: the applied sway force when
    ``sway`` (:data:`SWAY`), each actuator's setpoint and feedback in declaration order, the
    tick's lateness, then ``extra`` (a new bench column is one more field here and its value
    passed to :meth:`BenchRow.write` by its name: ``docs/develop.md``)."""
    fields: list[Field] = [Field(SWAY, "N")] if sway else []
    for a in actuators:
        fields += [Field(a.setpoint, a.unit, kept=True), Field(a.feedback, a.unit, kept=True)]
    return (*fields, Field(LATENESS, "us", kept=True), *extra)


def setpoint_layout(actuators: Sequence[ActuatorColumns]) -> Layout:
    """The actuators' setpoints, one field each in declaration order (the allocation's
    output)."""
    return Layout(Field(a.setpoint, a.unit) for a in actuators)


def feedback_layout(actuators: Sequence[ActuatorColumns]) -> Layout:
    """Controller -> plant (bench): what each actuator's device reported, one field each in
    declaration order (the plant turns them into forces)."""
    return Layout(Field(a.feedback, a.unit) for a in actuators)


CLOCK = _names(CLOCK_FIELDS)
"""Names of :data:`CLOCK_FIELDS`."""
VEHICLE = _names(VEHICLE_FIELDS)
"""Names of :data:`VEHICLE_FIELDS`: x, y [m], psi [rad], u, v [m/s], r [rad/s]."""
GUIDANCE = _names(GUIDANCE_FIELDS)
"""Names of :data:`GUIDANCE_FIELDS`."""
DEMANDED = _names(DEMANDED_FIELDS)
"""Names of :data:`DEMANDED_FIELDS`."""
APPLIED = _names(APPLIED_FIELDS)
"""Names of :data:`APPLIED_FIELDS`."""
INPUTS = DEMANDED + APPLIED
"""The demanded and the applied thrust [N] and yaw moment [N m]."""
DISTURBANCE = _names(DISTURBANCE_FIELDS)
"""Names of :data:`DISTURBANCE_FIELDS`."""
MEASURED = _names(MEASURED_FIELDS)
"""Names of :data:`MEASURED_FIELDS`."""

UNITS: dict[str, str] = {f.name: f.unit for f in (
    *CLOCK_FIELDS, *VEHICLE_FIELDS, *GUIDANCE_FIELDS, *DEMANDED_FIELDS, *APPLIED_FIELDS,
    *DISTURBANCE_FIELDS) if f.unit is not None}
"""SI unit of every named field but the measured ones (psi_e = psi - psi_d, e_psi = psi -
psi_F); a device's latency column is in us, an actuator's columns in its kind's unit; a
controller's diagnostics carry their own (:class:`Diagnostic`)."""


# -- the records ----------------------------------------------------------------------------------

SIM_ROW = Layout(CLOCK_FIELDS + VEHICLE_FIELDS + GUIDANCE_FIELDS + DEMANDED_FIELDS
                 + APPLIED_FIELDS + DISTURBANCE_FIELDS)
"""The fields every tick of a simulation records in its tick table (``ticks.parquet``),
whatever the controller (:class:`SimRow` adds the controller's diagnostics)."""

MEASURED_ROW = SIM_ROW + Layout(MEASURED_FIELDS)
"""The fields of a simulation whose sensors are modelled (:mod:`plant.sensors`): the
:data:`SIM_ROW` (its vehicle state the true one) and then the state as measured,
``x_meas`` ... ``r_meas`` (:data:`MEASURED`); the controller's diagnostics follow."""

VEHICLE_STATE = Layout(VEHICLE_FIELDS)
"""The vehicle state tuple (:data:`plant.params.State`): x, y [m], psi [rad], u, v [m/s],
r [rad/s]."""

DISTURBANCES = Layout(DISTURBANCE_FIELDS)
"""The disturbance tuple (:data:`plant.disturbances.Disturbance3`)."""

MEASUREMENT = Layout(MEASURED_FIELDS)
"""The measured state tuple (:class:`plant.sensors.Sensors`), in :data:`VEHICLE` order."""

STATE = Layout((TIME, *VEHICLE_FIELDS, *DISTURBANCE_FIELDS, *APPLIED_FIELDS, Field(SWAY, "N"),
                *MEASURED_FIELDS))
"""Plant -> controller (bench): time since the start [s], the true vehicle state, the
disturbance, the thrust [N], yaw moment [N m] and sway force [N] the plant applied (the sum of
the actuators' forces), and the vehicle state as
the sensors measured it (:mod:`plant.sensors`; the true state when they are exact): the
controller steers on the measured state and records the true one beside it."""

def device_latency_column(name: str) -> str:
    """Row field of device ``name``'s exchange latency [us] (NaN on ticks it was not
    exchanged)."""
    return f"{name}_latency_us"


def sim_layout(diagnostics: Sequence[Diagnostic] = (), measured: bool = False) -> Layout:
    """One tick of a simulation whose controller declares ``diagnostics``: :data:`SIM_ROW`
    (:data:`MEASURED_ROW` when the sensors are ``measured``), then each diagnostic with its
    unit (an observer's estimate the metrics read kept: :data:`controller.metrics.ESTIMATE_OF`)."""
    head = MEASURED_ROW if measured else SIM_ROW
    if not diagnostics:
        return head
    estimates = frozenset(ESTIMATE_OF.values())
    return head + Layout(Field(d[0], d[1], kept=d[0] in estimates) for d in diagnostics)


def bench_row(device_names: Sequence[str], bench: Sequence[Field],
              diagnostics: Sequence[Diagnostic] = (), measured: bool = False) -> Layout:
    """One tick of a bench run: the simulation's fields (with the measured state when the
    sensors are ``measured``, and the controller's ``diagnostics``), the ``bench`` fields
    (:func:`bench_fields`: the actuators' setpoints and feedback, lateness) and each device's
    exchange latency and the tick's exchange time (:data:`EXCHANGE`), kept."""
    latencies = tuple(Field(device_latency_column(name), "us", kept=True)
                      for name in device_names)
    return sim_layout(diagnostics, measured) + Layout((*bench, *latencies,
                                                       Field(EXCHANGE, "us", kept=True)))


def reserved_columns(bench: Sequence[Field] = ()) -> frozenset[str]:
    """The columns the simulation and the bench record themselves whatever the actuators
    (with the measured state, :data:`SWAY`, :data:`LATENESS`) and the ``bench`` fields given:
    no controller's diagnostic may take one (a bench whose actuator's column a diagnostic
    takes is refused when its row is laid out)."""
    return frozenset(MEASURED_ROW.names + (SWAY, LATENESS, EXCHANGE) + _names(bench))


# -- the packers, generated from a layout ---------------------------------------------------


@dataclass(frozen=True)
class ValueArg:
    """A packer's argument that is the value of one field, named after it."""

    name: str

    def has(self, name: str) -> bool:
        return name == self.name

    def arg(self) -> str:
        return self.name

    def expression(self, names: Sequence[str], namespace: dict[str, Any], tuple_: bool) -> str:
        return f"float({self.name})" if tuple_ else self.name


@dataclass(frozen=True)
class RecordArg:
    """A packer's argument ``name``: a record of ``layout`` (a sequence, read by place)."""

    name: str
    layout: Layout

    def has(self, name: str) -> bool:
        return name in self.layout.index

    def arg(self) -> str:
        return self.name

    def expression(self, names: Sequence[str], namespace: dict[str, Any], tuple_: bool) -> str:
        places = self.layout.indices(names)
        if tuple(names) == self.layout.names:
            return f"*{self.name}"
        if len(places) == 1:
            return f"{self.name}[{places[0]}]"
        if places == tuple(range(places[0], places[-1] + 1)):  # a slice: one C copy
            return f"*{self.name}[{places[0]}:{places[-1] + 1}]"
        getter = f"_get{len(namespace)}"
        namespace[getter] = itemgetter(*places)
        return f"*{getter}({self.name})"


@dataclass(frozen=True)
class AttrsArg:
    """A packer's argument ``name``: an object with the fields ``fields`` as attributes (a
    controller's output)."""

    name: str
    fields: frozenset[str]

    def has(self, name: str) -> bool:
        return name in self.fields

    def arg(self) -> str:
        return self.name

    def expression(self, names: Sequence[str], namespace: dict[str, Any], tuple_: bool) -> str:
        if len(names) == 1 and _identifier(names[0]):
            return f"{self.name}.{names[0]}"
        getter = f"_get{len(namespace)}"
        namespace[getter] = attrgetter(*names)
        return f"{getter}({self.name})" if len(names) == 1 else f"*{getter}({self.name})"


@dataclass(frozen=True)
class RunsArg:
    """A packer's argument ``name``: a tuple of ``runs``, each the values of consecutive fields
    of the record as a tuple (what :func:`runs_getter` gives), each splatted whole."""

    name: str
    runs: tuple[tuple[str, ...], ...]

    def has(self, name: str) -> bool:
        return any(name in run for run in self.runs)

    def arg(self) -> str:
        return self.name

    def expression(self, names: Sequence[str], namespace: dict[str, Any], tuple_: bool) -> str:
        if tuple(names) not in self.runs:
            raise ValueError(f"the fields {list(names)} are not one of {self.name}'s runs")
        return f"*{self.name}[{self.runs.index(tuple(names))}]"


def field_runs(layout: Layout, names: Iterable[str]) -> tuple[tuple[str, ...], ...]:
    """The fields ``names`` of ``layout`` as runs of consecutive fields, in its order."""
    wanted = frozenset(names)
    runs: list[list[str]] = []
    previous = False
    for name in layout.names:
        if name in wanted:
            if previous:
                runs[-1].append(name)
            else:
                runs.append([name])
        previous = name in wanted
    return tuple(map(tuple, runs))


def runs_getter(runs: Sequence[Sequence[str]]) -> Callable[[Any], tuple[tuple[Any, ...], ...]]:
    """``get(obj)``: the attributes of each run of ``runs``, as a tuple of tuples (one
    :func:`operator.attrgetter` call per run; an AttributeError names a missing one)."""
    scope: dict[str, Any] = {f"_get{i}": attrgetter(*run) for i, run in enumerate(runs)}
    parts = "".join(f"_get{i}(obj), " if len(run) > 1 else f"(_get{i}(obj),), "
                    for i, run in enumerate(runs))
    exec(compile(f"def get(obj):\n    return ({parts})\n", "<hil.tick runs>", "exec"), scope)
    get: Callable[[Any], tuple[tuple[Any, ...], ...]] = scope["get"]
    return get


PackerArg = ValueArg | RecordArg | AttrsArg | RunsArg
"""What a generated packer's argument is (:func:`generate_packer`)."""


def _identifier(name: str) -> bool:
    return name.isidentifier() and not keyword.iskeyword(name) and not name.startswith("_")


def _values(layout: Layout, sources: Sequence[PackerArg], namespace: dict[str, Any],
            tuple_: bool) -> str:
    """The argument list that gives ``layout``'s fields in its order, each from the first of
    ``sources`` that has it; consecutive fields of one source are read in one go."""
    runs: list[tuple[PackerArg, list[str]]] = []
    for name in layout.names:
        source = next((s for s in sources if s.has(name)), None)
        if source is None:
            raise ValueError(f"no argument of the packer gives the field {name!r}")
        if runs and runs[-1][0] is source:
            runs[-1][1].append(name)
        else:
            runs.append((source, [name]))
    return ", ".join(source.expression(names, namespace, tuple_) for source, names in runs)


def generate_packer(name: str, layout: Layout, params: Sequence[str],
                    sources: Sequence[PackerArg], into: str | None = None,
                    returns: str | None = None,
                    namespace: Mapping[str, Any] | None = None) -> Callable[..., Any]:
    """A function ``name(*params)`` that writes a record of ``layout`` with one
    :meth:`struct.Struct.pack_into` call at ``into`` (``"buffer, offset"``; its value
    ``returns`` then, if given), or returns it as a tuple of floats (``into`` None), taking
    each field from the first of ``sources`` that has it (the code is generated once, as
    :mod:`dataclasses` does, so the fields are in place with no per-tick lookup)."""
    args = [p.partition("=")[0] for p in params]
    if len(set(args)) != len(args) or not all(map(_identifier, args)):
        raise ValueError(f"a packer's parameters must be distinct plain names, got {args}")
    unknown = [s.arg() for s in sources if s.arg() not in args]
    if unknown:
        raise ValueError(f"the packer {name} has no parameter {unknown}")
    scope: dict[str, Any] = dict(namespace or {})
    values = _values(layout, sources, scope, tuple_=into is None)
    if into is None:
        body = f"return ({values},)"
    else:
        scope["_pack_into"] = struct.Struct(f"{len(layout)}d").pack_into
        body = f"_pack_into({into}, {values})" + (f"\n    return {returns}" if returns else "")
    source = f"def {name}({', '.join(params)}):\n    {body}\n"
    exec(compile(source, f"<hil.tick {name}>", "exec"), scope)
    function: Callable[..., Any] = scope[name]
    return function


class SimRow:
    """The rows of a simulation whose controller declares ``diagnostics`` (and whose sensors
    are modelled, when ``measured``): their :attr:`layout` and its packers, generated from it.

    Each takes the tick number ``tick``, its time ``t`` [s], the vehicle ``state``
    (:data:`VEHICLE_STATE`), the controller's output (``out``, or the tuple :attr:`take` gave
    of it), the disturbance ``d`` (:data:`DISTURBANCES`) and the ``measured`` state
    (:data:`MEASUREMENT`, when the sensors are modelled)."""

    def __init__(self, diagnostics: Sequence[Diagnostic] = (), measured: bool = False) -> None:
        self.layout = sim_layout(diagnostics, measured)
        outputs = frozenset((*OUTPUT_FIELDS, *(d[0] for d in diagnostics)))
        self.outputs: tuple[str, ...] = tuple(n for n in self.layout.names if n in outputs)
        """The fields the row takes from the controller's output, in the row's order."""
        runs = field_runs(self.layout, outputs)
        self.take: Callable[[ControlOutput], tuple[tuple[float, ...], ...]] = runs_getter(runs)
        """``take(out)``: :attr:`outputs` of an output, one tuple per run of consecutive
        fields of the row (an AttributeError names a field the output lacks)."""
        head = (ValueArg("tick"), ValueArg("t"), RecordArg("state", VEHICLE_STATE))
        tail = (RecordArg("d", DISTURBANCES), RecordArg("measured", MEASUREMENT))
        by_attribute = (*head, AttrsArg("out", outputs), *tail)
        self.row: Callable[..., tuple[float, ...]] = generate_packer(
            "row", self.layout, ("tick", "t", "state", "out", "d", "measured=()"), by_attribute)
        """``row(tick, t, state, out, d, measured=())``: one tick as a tuple in
        :attr:`layout` order (allocates; for recorders)."""
        self.pack: Callable[..., None] = generate_packer(
            "pack", self.layout, ("buffer", "offset", "tick", "t", "state", "out", "d",
                                  "measured=()"), by_attribute, into="buffer, offset")
        """``pack(buffer, offset, tick, t, state, out, d, measured=())``: :attr:`row`'s values
        as float64 into ``buffer`` (anything writable with the buffer protocol: a numpy
        array's bytes, an ``array('d')``) from byte ``offset``."""
        self.pack_taken: Callable[..., None] = generate_packer(
            "pack_taken", self.layout, ("buffer", "offset", "tick", "t", "state", "taken", "d",
                                        "measured=()"),
            (*head, RunsArg("taken", runs), *tail), into="buffer, offset")
        """``pack_taken(buffer, offset, tick, t, state, taken, d, measured=())``: :attr:`pack`
        with the output's fields as :attr:`take` gave them (the simulation's loop takes them
        where it judges the output)."""


pack_state: Callable[[Buffer, float, Sequence[float], Sequence[float], float, float, float,
                      Sequence[float]], None] = generate_packer(
    "pack_state", STATE, ("buffer", "t", "state", "d", "tau_u", "tau_r", "tau_v", "measured"),
    (ValueArg("t"), RecordArg("state", VEHICLE_STATE), RecordArg("d", DISTURBANCES),
     ValueArg("tau_u"), ValueArg("tau_r"), ValueArg("tau_v"), RecordArg("measured", MEASUREMENT)),
    into="buffer, 0")
"""``pack_state(buffer, t, state, d, tau_u, tau_r, tau_v, measured)``: one :data:`STATE` record
into ``buffer`` (an ``array('d')`` of its length): time ``t`` [s], the true ``state``, the
disturbance ``d``, the applied inputs [N, N m, N] and the ``measured`` state."""


class BenchRow:
    """The bench's row of one tick (:func:`bench_row`), written in place into :attr:`values`
    from the plant's :data:`STATE` record, the controller's output, the actuators' setpoints
    and feedback and the other ``bench`` fields' values (:meth:`write`, generated from the
    layout).

    The row's ``tau_u``, ``tau_r`` (and ``tau_v``) are what the plant applied (the forces of
    the reported actuators), not the controller's saturated demand; its vehicle state is the
    true one, and when the sensors are modelled (``measured``) the measured one follows the
    disturbance, as in a simulation's row."""

    def __init__(self, device_names: Sequence[str], actuators: Sequence[ActuatorColumns],
                 diagnostics: Sequence[Diagnostic] = (), measured: bool = False,
                 sway: bool = False, extra: Sequence[Field] = ()) -> None:
        bench = bench_fields(actuators, sway, extra)
        self.layout = bench_row(device_names, bench, diagnostics, measured)
        self.values = array("d", bytes(8 * len(self.layout)))
        """The row, overwritten every tick (the ring copies it)."""
        self.latency = {name: self.layout.index[device_latency_column(name)]
                        for name in device_names}
        """Place of each device's latency [us] in :attr:`values` (NaN on a tick it was not
        exchanged: its exchange's step writes it every tick)."""
        self.exchange = self.layout.index[EXCHANGE]
        """Place of the tick's exchange time [us] in :attr:`values` (the exchange step writes
        it every tick)."""
        self.vehicle = STATE.getter(VEHICLE)
        """``vehicle(record)``: the true vehicle state of a :data:`STATE` record, as a
        tuple."""
        self.sensed = STATE.getter(MEASURED)
        """``sensed(record)``: the measured vehicle state of a :data:`STATE` record, as a
        tuple (what the controller steers on)."""
        written = Layout(self.layout.fields[:len(self.layout) - len(device_names) - 1])
        outputs = frozenset((*OUTPUT_FIELDS, *(d[0] for d in diagnostics)))
        taken = frozenset((*STATE.names, *outputs, *(a.setpoint for a in actuators),
                           *(a.feedback for a in actuators)))
        values = tuple(f.name for f in bench if f.name not in taken)
        self.write: Callable[..., array[float]] = generate_packer(
            "write", written, ("tick", "t", "record", "out", "setpoints", "feedback", *values),
            # tick and t are the tick's own, tau_u, tau_r, tau_v from the plant's record
            (ValueArg("tick"), ValueArg("t"), RecordArg("record", STATE), AttrsArg("out", outputs),
             RecordArg("setpoints", setpoint_layout(actuators)),
             RecordArg("feedback", feedback_layout(actuators)), *map(ValueArg, values)),
            into="_values, 0", returns="_values", namespace={"_values": self.values})
        """``write(tick, t, record, out, setpoints, feedback, lateness_us, ...)`` (one argument
        per other ``bench`` field, by its name): fill the row from the plant's ``record``
        (:data:`STATE`), the controller's ``out``, the actuators' ``setpoints`` and
        ``feedback`` (sequences in declaration order, their units) and the bench's values (us,
        ...); the latencies and the exchange time stay as the exchanges set them
        (:attr:`latency`, :attr:`exchange`). Returns
        :attr:`values`."""
