"""The tick as named data: the name, unit and place of every float a control tick carries.

As python-control's labelled systems do, the names are the truth and the index maps are built
once (:attr:`Layout.index`, :meth:`Layout.indices`); the tick's own arithmetic then runs on
floats at those precomputed places, and the packers below write a whole record in one call
(no tuple or array built per tick beyond the call's arguments). Every record is a
concatenation of the named groups defined here, in the order given:

- :data:`SIM_ROW`: the fields every row of a simulation's ``ticks.parquet`` starts with:
  :data:`CLOCK`, :data:`VEHICLE`, :data:`GUIDANCE`, :data:`INPUTS`, :data:`DISTURBANCE`; the
  run's controller's declared diagnostics follow (:class:`SimRow`, :mod:`controller.contract`);
- :func:`bench_row`: one row of a bench's ``ticks.parquet``: the simulation's (with the
  measured state when the sensors are modelled), then :data:`BENCH_FIELDS` and each device's
  exchange latency;
- :data:`STATE`: what the bench's plant process publishes (``t``, :data:`VEHICLE`,
  :data:`DISTURBANCE`, :data:`APPLIED`, :data:`MEASURED`);
- :data:`FEEDBACK`: what the controller process gives back to the plant (the reported
  propeller speed and rudder angle).

Units are SI (:data:`UNITS`; ``docs/run-directory.md`` and ``docs/bench.md`` say what each
field means).
"""

from __future__ import annotations

import struct
from array import array
from collections.abc import Iterable, Iterator, Mapping, Sequence
from operator import attrgetter, itemgetter
from typing import TYPE_CHECKING, Any

from controller.contract import Diagnostic, diagnostic_getter

if TYPE_CHECKING:
    from _typeshed import WriteableBuffer as Buffer

    from controller.base import ControlOutput


class Layout:
    """Names of the float64 fields of a record, in order, with their units and the index map
    ``index[name] -> place`` built once."""

    __slots__ = ("names", "index", "units")

    def __init__(self, names: Iterable[str], units: Mapping[str, str] | None = None) -> None:
        self.names: tuple[str, ...] = tuple(names)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"duplicate field names in {list(self.names)}")
        if not self.names:
            raise ValueError("a layout needs at least one field")
        self.index: dict[str, int] = {name: i for i, name in enumerate(self.names)}
        self.units: dict[str, str] = {}
        if units is not None:
            missing = [name for name in self.names if name not in units]
            if missing:
                raise ValueError(f"no unit for the fields {missing}")
            self.units = {name: units[name] for name in self.names}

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
        units = {**self.units, **other.units}
        names = self.names + other.names
        return Layout(names, units if all(n in units for n in names) else None)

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


# -- the named groups --------------------------------------------------------------------------

CLOCK = ("tick", "t")
"""Control tick number (from 0, contiguous) and its time [s]."""
VEHICLE = ("x", "y", "psi", "u", "v", "r")
"""The vehicle state, in :data:`plant.params.State` order."""
GUIDANCE = ("w", "w_dot", "x_F", "y_F", "psi_F", "kappa", "x_e", "y_e", "psi_e", "e_psi",
            "psi_d", "beta", "u_d", "r_d", "r_d_dot")
"""The controller's guidance and path-frame errors (:class:`controller.base.ControlOutput`)."""
DEMANDED = ("tau_u_cmd", "tau_r_cmd")
"""The thrust [N] and yaw moment [N m] the control law demanded (before saturation)."""
APPLIED = ("tau_u", "tau_r")
"""The inputs that act on the plant (on the bench: what the reported actuators produce)."""
INPUTS = DEMANDED + APPLIED
"""The demanded and the applied thrust [N] and yaw moment [N m]."""
DISTURBANCE = ("d_u", "d_v", "d_r")
"""The true lumped disturbances, in :data:`plant.disturbances.Disturbance3` order."""

SPEED_SETPOINT = "speed_sp_rad_s"
"""Propeller shaft speed setpoint sent to the drive [rad/s]."""
SPEED_ACTUAL = "speed_rad_s"
"""Shaft speed the drive reported [rad/s]."""
ANGLE_SETPOINT = "angle_sp_rad"
"""Rudder angle setpoint sent to the servo [rad]."""
ANGLE_ACTUAL = "angle_rad"
"""Rudder angle the servo reported [rad]."""
LATENESS = "lateness_us"
"""How late the tick woke after its deadline [us]."""
BENCH_FIELDS = (SPEED_SETPOINT, SPEED_ACTUAL, ANGLE_SETPOINT, ANGLE_ACTUAL, LATENESS)
"""The bench's fields of a row, after the simulation's."""

MEASURED = tuple(f"{name}_meas" for name in VEHICLE)
"""The vehicle state as the sensors measured it (``x_meas`` ... ``r_meas``, units of
:data:`VEHICLE`; :data:`plant.sensors.MEASURED`)."""

UNITS: dict[str, str] = {
    "tick": "1", "t": "s", "x": "m", "y": "m", "psi": "rad", "u": "m/s", "v": "m/s",
    "r": "rad/s", "w": "m", "w_dot": "m/s", "x_F": "m", "y_F": "m", "psi_F": "rad",
    "kappa": "1/m", "x_e": "m", "y_e": "m", "psi_e": "rad", "e_psi": "rad", "psi_d": "rad",
    "beta": "rad", "u_d": "m/s", "r_d": "rad/s", "r_d_dot": "rad/s^2", "tau_u_cmd": "N",
    "tau_r_cmd": "N m", "tau_u": "N", "tau_r": "N m", "d_u": "m/s^2", "d_v": "m/s^2",
    "d_r": "rad/s^2",
    SPEED_SETPOINT: "rad/s", SPEED_ACTUAL: "rad/s", ANGLE_SETPOINT: "rad", ANGLE_ACTUAL: "rad",
    LATENESS: "us",
}
"""SI unit of every named field (psi_e = psi - psi_d, e_psi = psi - psi_F); a device's latency
column is in us; a controller's diagnostics carry their own (:class:`Diagnostic`)."""


# -- the records ----------------------------------------------------------------------------------

SIM_ROW = Layout(CLOCK + VEHICLE + GUIDANCE + INPUTS + DISTURBANCE, UNITS)
"""The fields every tick of a simulation records in its tick table (``ticks.parquet``),
whatever the controller (:class:`SimRow` adds the controller's diagnostics)."""

MEASURED_ROW = SIM_ROW + Layout(MEASURED, {m: UNITS[v] for m, v in zip(MEASURED, VEHICLE,
                                                                        strict=True)})
"""The fields of a simulation whose sensors are modelled (:mod:`plant.sensors`): the
:data:`SIM_ROW` (its vehicle state the true one) and then the state as measured,
``x_meas`` ... ``r_meas`` (:data:`MEASURED`); the controller's diagnostics follow."""

VEHICLE_STATE = Layout(VEHICLE, UNITS)
"""The vehicle state tuple (:data:`plant.params.State`): x, y [m], psi [rad], u, v [m/s],
r [rad/s]."""

STATE = Layout(("t",) + VEHICLE + DISTURBANCE + APPLIED, UNITS) + Layout(
    MEASURED, MEASURED_ROW.units)
"""Plant -> controller (bench): time since the start [s], the true vehicle state, the
disturbance, the thrust [N] and yaw moment [N m] the plant applied, and the vehicle state as
the sensors measured it (:mod:`plant.sensors`; the true state when they are exact): the
controller steers on the measured state and records the true one beside it."""

FEEDBACK = Layout((SPEED_ACTUAL, ANGLE_ACTUAL), UNITS)
"""Controller -> plant (bench): the propeller speed [rad/s] and rudder angle [rad] the devices
reported."""


def device_latency_column(name: str) -> str:
    """Row field of device ``name``'s exchange latency [us] (NaN on ticks it was not
    exchanged)."""
    return f"{name}_latency_us"


def sim_layout(diagnostics: Sequence[Diagnostic] = (), measured: bool = False) -> Layout:
    """One tick of a simulation whose controller declares ``diagnostics``: :data:`SIM_ROW`
    (:data:`MEASURED_ROW` when the sensors are ``measured``), then each diagnostic with its
    unit."""
    head = MEASURED_ROW if measured else SIM_ROW
    if not diagnostics:
        return head
    return head + Layout((d[0] for d in diagnostics), {d[0]: d[1] for d in diagnostics})


def bench_row(device_names: Sequence[str], diagnostics: Sequence[Diagnostic] = (),
              measured: bool = False) -> Layout:
    """One tick of a bench run: the simulation's fields (with the measured state when the
    sensors are ``measured``, and the controller's ``diagnostics``), the setpoints and
    actuals, the lateness and each device's exchange latency."""
    latencies = tuple(device_latency_column(name) for name in device_names)
    return sim_layout(diagnostics, measured) + Layout(BENCH_FIELDS + latencies,
                                            {**UNITS, **dict.fromkeys(latencies, "us")})


# -- writing records in one call ------------------------------------------------------------

output_head = attrgetter(*GUIDANCE, *INPUTS)
"""``output_head(out)``: the standard fields of a controller's output, in :data:`SIM_ROW`
order."""
_pack_state = struct.Struct(f"{len(STATE)}d").pack_into


class SimRow:
    """The rows of a simulation whose controller declares ``diagnostics`` (and whose sensors
    are modelled, when ``measured``): their :attr:`layout`, the getter of the diagnostics
    (:attr:`tail`) and the packers."""

    def __init__(self, diagnostics: Sequence[Diagnostic] = (), measured: bool = False) -> None:
        self.layout = sim_layout(diagnostics, measured)
        self.tail = diagnostic_getter(tuple(d[0] for d in diagnostics))
        """``tail(out)``: the declared diagnostics of an output, in their order."""
        self.pack_into = struct.Struct(f"{len(self.layout)}d").pack_into
        """``pack_into(buffer, offset, *values)``: one row's floats, in :attr:`layout` order."""

    def row(self, tick: int, t: float, state: Sequence[float], out: ControlOutput,
            d: Sequence[float], measured: Sequence[float] = ()) -> tuple[float, ...]:
        """One tick as a tuple in :attr:`layout` order: tick ``tick`` at ``t`` [s], vehicle
        ``state``, the controller's output ``out``, disturbance ``d``, the ``measured`` state
        (when the sensors are modelled) (allocates; for recorders)."""
        return (float(tick), t, *state, *output_head(out), *d, *measured, *self.tail(out))

    def pack(self, buffer: Buffer, offset: int, tick: int, t: float, state: Sequence[float],
             out: ControlOutput, d: Sequence[float], measured: Sequence[float] = ()) -> None:
        """Write :meth:`row`'s values as float64 into ``buffer`` (anything writable with the
        buffer protocol: a numpy array's bytes, an ``array('d')``) from byte ``offset``."""
        self.pack_into(buffer, offset, tick, t, *state, *output_head(out), *d, *measured,
                       *self.tail(out))


def pack_state(buffer: Buffer, t: float, state: Sequence[float], d: Sequence[float],
               tau_u: float, tau_r: float, measured: Sequence[float]) -> None:
    """Write one :data:`STATE` record into ``buffer`` (an ``array('d')`` of its length):
    time ``t`` [s], the true ``state``, the disturbance ``d``, the applied inputs and the
    ``measured`` state."""
    _pack_state(buffer, 0, t, *state, *d, tau_u, tau_r, *measured)


_output_guidance = attrgetter(*GUIDANCE, *DEMANDED)


class BenchRow:
    """The bench's row of one tick (:func:`bench_row`), written in place into :attr:`values`
    from the plant's :data:`STATE` record, the controller's output and the devices' values.

    The row's ``tau_u``, ``tau_r`` are what the plant applied (the forces of the reported
    actuators), not the controller's saturated demand; its vehicle state is the true one, and
    when the sensors are modelled (``measured``) the measured one follows the disturbance, as
    in a simulation's row."""

    def __init__(self, device_names: Sequence[str],
                 diagnostics: Sequence[Diagnostic] = (), measured: bool = False) -> None:
        self.layout = bench_row(device_names, diagnostics, measured)
        sim = SimRow(diagnostics, measured)
        self.tail = sim.tail
        """``tail(out)``: the controller's declared diagnostics (:class:`SimRow`)."""
        self._pack = struct.Struct(f"{len(sim.layout) + len(BENCH_FIELDS)}d").pack_into
        self.values = array("d", bytes(8 * len(self.layout)))
        """The row, overwritten every tick (the ring copies it)."""
        self.latency = {name: self.layout.index[device_latency_column(name)]
                        for name in device_names}
        """Place of each device's latency [us] in :attr:`values` (NaN on a tick it was not
        exchanged: its exchange's step writes it every tick)."""
        self.vehicle = STATE.getter(VEHICLE)
        """``vehicle(record)``: the true vehicle state of a :data:`STATE` record, as a
        tuple."""
        self.sensed = STATE.getter(MEASURED)
        """``sensed(record)``: the measured vehicle state of a :data:`STATE` record, as a
        tuple (what the controller steers on)."""
        self._applied_and_disturbance = STATE.getter(
            APPLIED + DISTURBANCE + (MEASURED if measured else ()))

    def write(self, tick: int, t: float, record: Sequence[float], out: ControlOutput,
              speed_sp: float, speed: float, angle_sp: float, angle: float,
              lateness_us: float) -> array[float]:
        """Fill the row from the plant's ``record`` (:data:`STATE`), the controller's ``out``,
        the setpoints sent and the values reported (rad/s, rad), and the tick's lateness [us];
        the latencies stay as the exchanges set them (:attr:`latency`). Returns
        :attr:`values`."""
        values = self.values
        # SIM_ROW's groups in its order (APPLIED from the plant; MEASURED_ROW's measured
        # state after the disturbance), the diagnostics, then BENCH_FIELDS, in one call;
        # tests/test_tick.py checks every field's place
        self._pack(values, 0, tick, t, *self.vehicle(record), *_output_guidance(out),
                   *self._applied_and_disturbance(record), *self.tail(out),
                   speed_sp, speed, angle_sp, angle, lateness_us)
        return values

