"""The ``actuators:`` section: a vehicle's actuators as declared roles, each driven by a device.

Two spellings, one result (a tuple of :class:`ActuatorDecl`, built into a
:class:`plant.actuator_set.ActuatorSet` by :func:`actuator_set`):

- a **list**, one entry per actuator (:class:`ActuatorEntry`)::

      actuators:
        - {name: port, kind: propeller, device: port_drive, y_m: -0.3, params: {diameter_m: 0.2}}
        - {name: starboard, kind: propeller, y_m: 0.3}        # device: its name
        - {name: bow, kind: tunnel_thruster, x_m: 1.2, limits: {min: -300.0, max: 300.0}}

  ``kind`` is a registered actuator kind (``propeller``/``thruster``, ``rudder``/``fin``,
  ``tunnel_thruster``, or a package's through the ``hil.actuators`` entry points); ``params``
  its physics (the kind's ``Params`` dataclass); ``limits`` its setpoint range in the kind's
  unit, by default its device's own limit (``limits.max_speed_rad_s`` of a drive,
  ``limits.angle_rad`` of a servo, :data:`DEVICE_LIMITS`), never wider than it;
- the **paper's mapping** ``{propeller: {...}, rudder: {...}}``
  (:class:`plant.actuators.ActuatorSpec`): a propeller ahead on the centreline driven by
  device ``propeller`` and a rudder driven by device ``rudder``, the rudder's travel taken
  from ``devices.rudder.limits.angle_rad``, the propeller's speed range from
  ``devices.propeller.limits.max_speed_rad_s`` (the V90's rated speed without one).
  Without an ``actuators:`` section a config gets this set.

With devices, every actuator's device must be one of them and every device must drive one
actuator (the paper's mapping also accepts either device alone: the other actuator then stays
at its safe setpoint). Mistakes are :class:`~hil.errors.ConfigError` naming
``actuators.NAME.KEY`` and what was expected.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from drivers.models.v90 import RATED_SPEED_RAD_S
from hil.config import schema
from hil.errors import ConfigError
from plant.actuator import Actuator
from plant.actuator_registry import ActuatorKindNotLoadable, UnknownActuatorKind, build, kind_class
from plant.actuator_set import ActuatorSet
from plant.actuators import ActuatorSpec

if TYPE_CHECKING:
    from hil.config.loader import DeviceSpec

DEVICE_LIMITS = {"speed_rad_s": "limits.max_speed_rad_s", "angle_rad": "limits.angle_rad"}
"""The option of a device that bounds an actuator's setpoint, by the actuator's signal
(|speed| [rad/s] of a drive, |angle| [rad] of a servo): the driver enforces it and the
allocation saturates to it."""

PAPER_PROPELLER, PAPER_RUDDER = "propeller", "rudder"
"""The names (actuator and device) of the paper's set, as its mapping spelling declares it."""


def device_limit(spec: DeviceSpec, signal: str) -> float | None:
    """The setpoint bound [the signal's unit] that device ``spec``'s options give an actuator
    of ``signal`` (:data:`DEVICE_LIMITS`); None when its backend has no such option."""
    path = DEVICE_LIMITS.get(signal)
    if path is None or spec.options is None:
        return None
    value: object = spec.options
    for part in path.split("."):   # a declared Options object, or a backend's plain mapping
        value = value.get(part) if isinstance(value, Mapping) else getattr(value, part, None)
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) \
        else None


@dataclass(frozen=True)
class SetpointLimits:
    """An actuator's setpoint range [its kind's unit: rad/s, rad, ...]."""

    min: float = field(metadata={"doc": "lowest setpoint (at most the safe setpoint 0)"})
    max: float = field(metadata={"doc": "highest setpoint (at least the safe setpoint 0)"})


@dataclass(frozen=True)
class ActuatorEntry:
    """One entry of the ``actuators:`` list, as written."""

    name: str = field(metadata={"doc": "the actuator's name: its columns in ticks.parquet "
                                       "(NAME_speed_rad_s, ...), figures and dashboard"})
    kind: str = field(metadata={"doc": "a registered actuator kind (hil.actuators entry "
                                       "points: propeller, thruster, rudder, fin, "
                                       "tunnel_thruster, or a package's)"})
    device: str | None = field(default=None, metadata={
        "doc": "the name under devices: of the device that drives it (default: its name)"})
    x_m: float | None = field(default=None, metadata={
        "doc": "place on the hull, forward of the centre of gravity (default: the kind's)",
        "unit": "m"})
    y_m: float = field(default=0.0, metadata={"doc": "place on the hull, to starboard",
                                              "unit": "m"})
    direction_rad: float | None = field(default=None, metadata={
        "doc": "direction of a thruster's force from the bow, positive to starboard (only "
               "for kinds that take one)", "unit": "rad"})
    params: dict[str, Any] = field(default_factory=dict, metadata={
        "doc": "the kind's physics parameters (its Params dataclass; defaults for the rest)"})
    limits: SetpointLimits | None = field(default=None, metadata={
        "doc": "setpoint range (default: the device's limit); never wider than the device's"})
    weight: float = field(default=1.0, metadata={
        "doc": "weight of its effort in the constrained allocation (larger: used less)",
        "min": 1e-9})


@dataclass(frozen=True)
class ActuatorDecl:
    """One resolved actuator: what :func:`plant.actuator_registry.build` takes, and the
    device that drives it."""

    name: str
    kind: str
    device: str
    params: Any
    """The kind's ``Params`` instance."""
    place: Mapping[str, float]
    """``x_m``, ``y_m``, ``direction_rad`` as given (the kind's defaults for the rest)."""
    setpoint_min: float | None
    setpoint_max: float | None
    weight: float = 1.0

    def build(self) -> Actuator:
        """The actuator (:mod:`plant.actuator`)."""
        limits = {k: v for k, v in (("setpoint_min", self.setpoint_min),
                                    ("setpoint_max", self.setpoint_max)) if v is not None}
        return build(self.kind, self.name, self.params, **self.place, **limits,
                     weight=self.weight)


@dataclass(frozen=True)
class Actuators:
    """The resolved ``actuators:`` section: the declarations in order, and how it was
    written (the paper's mapping, for :func:`to_data`)."""

    decls: tuple[ActuatorDecl, ...]
    paper: ActuatorSpec | None = None
    """The paper's mapping as given (None for a list)."""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.decls)

    def device_of(self, name: str) -> str:
        """The device that drives actuator ``name``."""
        return next(d.device for d in self.decls if d.name == name)

    def build(self) -> ActuatorSet:
        """The :class:`ActuatorSet` the plant and the allocation use."""
        return ActuatorSet(d.build() for d in self.decls)


def resolve_actuators(value: Any, devices: Mapping[str, DeviceSpec]) -> Actuators:
    """The ``actuators:`` section (None: the paper's set) checked against ``devices``."""
    if value is None or isinstance(value, Mapping):
        return _paper(value, devices)
    if not isinstance(value, list) or not value:
        raise ConfigError("actuators", "a non-empty list of actuators ({name, kind, device, "
                          "...}) or the paper's mapping {propeller: ..., rudder: ...}", value)
    decls = [_entry(i, item, devices) for i, item in enumerate(value)]
    names = [d.name for d in decls]
    for name in names:
        if names.count(name) > 1:
            raise ConfigError(f"actuators.{name}.name", "a name no other actuator has", name)
    if devices:
        _claim(decls, devices)
    actuators = Actuators(tuple(decls))
    _built(actuators)
    return actuators


def _paper(value: Mapping[str, Any] | None, devices: Mapping[str, DeviceSpec]) -> Actuators:
    spec: ActuatorSpec = schema.build(ActuatorSpec, value, "actuators")
    rudder_device = devices.get(PAPER_RUDDER)
    travel = None if rudder_device is None else device_limit(rudder_device, "angle_rad")
    if travel is not None:
        try:
            spec = dataclasses.replace(spec, rudder=dataclasses.replace(
                spec.rudder, max_angle_rad=travel))
        except ValueError as err:
            raise ConfigError(f"devices.{PAPER_RUDDER}.limits.angle_rad",
                              f"a travel the rudder's physics accepts ({err})", travel) from None
    propeller_device = devices.get(PAPER_PROPELLER)
    speed = None if propeller_device is None else device_limit(propeller_device, "speed_rad_s")
    speed = RATED_SPEED_RAD_S if speed is None else speed
    for name in devices:
        if name not in (PAPER_PROPELLER, PAPER_RUDDER):
            raise ConfigError(f"devices.{name}", "one of the paper's actuators' devices, "
                              f"{PAPER_PROPELLER} or {PAPER_RUDDER} (or declare the vehicle's "
                              "actuators as a list under actuators:)", name)
    return Actuators((
        ActuatorDecl(PAPER_PROPELLER, "propeller", PAPER_PROPELLER, spec.propeller, {},
                     -speed, speed),
        ActuatorDecl(PAPER_RUDDER, "rudder", PAPER_RUDDER, spec.rudder, {}, None, None),
    ), paper=spec)


def _entry(index: int, item: Any, devices: Mapping[str, DeviceSpec]) -> ActuatorDecl:
    where = f"actuators.{item.get('name')}" if isinstance(item, Mapping) and isinstance(
        item.get("name"), str) else f"actuators[{index}]"
    if not isinstance(item, Mapping):
        raise ConfigError(where, "a mapping {name, kind, device, x_m, y_m, direction_rad, "
                          "params, limits, weight}", item)
    entry: ActuatorEntry = schema.build(ActuatorEntry, item, where)
    if not entry.name.strip() or not entry.name.isidentifier():
        raise ConfigError(f"{where}.name", "a plain name (letters, digits, _), the prefix of "
                          "its columns", entry.name)
    try:
        cls = kind_class(entry.kind)
    except (UnknownActuatorKind, ActuatorKindNotLoadable) as err:
        raise ConfigError(f"{where}.kind", f"a registered actuator kind ({err})",
                          entry.kind) from None
    params = schema.build(cls.Params, entry.params, f"{where}.params")
    place = {k: v for k, v in (("x_m", entry.x_m), ("y_m", entry.y_m),
                               ("direction_rad", entry.direction_rad)) if v is not None}
    device = entry.device or entry.name
    lo, hi = (None, None) if entry.limits is None else (entry.limits.min, entry.limits.max)
    spec = devices.get(device)
    bound = None if spec is None else device_limit(spec, cls.signal)
    if bound is not None:
        if lo is None and hi is None:
            lo, hi = -bound, bound
        elif (lo is not None and lo < -bound) or (hi is not None and hi > bound):
            raise ConfigError(f"{where}.limits", f"within the device {device}'s own limit "
                              f"+-{bound:g} {cls.unit} ({DEVICE_LIMITS[cls.signal]})",
                              {"min": lo, "max": hi})
    if lo is None and hi is None and cls.kind == "propeller":  # Thruster's own is unbounded
        lo, hi = -RATED_SPEED_RAD_S, RATED_SPEED_RAD_S   # the bench's drive: the V90's rated
    return ActuatorDecl(entry.name, cls.kind, device, params, place, lo, hi, entry.weight)


def _claim(decls: Sequence[ActuatorDecl], devices: Mapping[str, DeviceSpec]) -> None:
    """Every actuator's device is configured and drives that actuator alone."""
    claimed: dict[str, str] = {}
    for d in decls:
        if d.device not in devices:
            raise ConfigError(f"actuators.{d.name}.device", "the name of a device under "
                              f"devices: ({', '.join(devices)})", d.device)
        if d.device in claimed:
            raise ConfigError(f"actuators.{d.name}.device", "a device no other actuator "
                              f"uses ({claimed[d.device]} already does)", d.device)
        claimed[d.device] = d.name
    for name in devices:
        if name not in claimed:
            raise ConfigError(f"devices.{name}", "the device of one of the actuators "
                              f"({', '.join(x.name for x in decls)}): name it as an "
                              "actuator's device", name)


def _built(actuators: Actuators) -> None:
    """Build each actuator once, so that a declaration its kind refuses is a ConfigError."""
    for d in actuators.decls:
        try:
            d.build()
        except (TypeError, ValueError) as err:
            raise ConfigError(f"actuators.{d.name}", f"a declaration its kind {d.kind} "
                              f"accepts ({err})") from None


def to_data(actuators: Actuators) -> Any:
    """The section as plain data :func:`resolve_actuators` accepts back: the paper's mapping
    as given (its rudder travel derived), else the list with every value spelled out."""
    if actuators.paper is not None:
        return schema.dump(actuators.paper)
    out = []
    for d in actuators.decls:
        entry: dict[str, Any] = {"name": d.name, "kind": d.kind, "device": d.device,
                                 **d.place, "params": schema.dump(d.params)}
        if d.setpoint_min is not None and d.setpoint_max is not None:
            entry["limits"] = {"min": d.setpoint_min, "max": d.setpoint_max}
        entry["weight"] = d.weight
        out.append(entry)
    return out
