"""A Modbus register map as data: which signal lives in which holding register, how it is
encoded, validated at load and shared by the driver and the emulator so they cannot drift.

Numbering (the classic off-by-one): the manuals count holding registers from 40001, the wire
counts from 0, so the manual's 40100 is offset 99 in the request. A field names its register in
exactly one of two ways, and a bare number is refused::

    speed_rad_s: {register: 40101, type: int16, norm: 0x4000}   # the manual's 4xxxx number
    speed_rad_s: {offset: 100, type: int16, norm: 0x4000}       # the 0-based wire address

``register`` must be in the 4xxxx form (40001..49999, or 400001..465536 in the six-digit
form); ``register: 100`` is an error that says which of the two was meant.

A map has three sections: ``command`` (written with one FC16 every tick: contiguous, no
gaps), ``status`` (read with one FC03 every tick: gaps are read and ignored) and ``extra``
(other named registers, written at open or read by ``probe``). Field keys: ``type`` (uint16,
int16, uint32, int32, float32), ``scale`` (SI value = raw * scale) or ``norm`` (SI value =
raw / norm * the device's reference speed, e.g. 0x4000 = p2000), ``access`` (``r`` or ``rw``),
``word_order`` (``big``: high word first, as S7 and most drives; ``little``).

The YAML form is checked here (``devices.NAME.map`` is the one Modbus key the declared options
take as given, a name or a mapping: this module parses it for the driver and the emulator).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

from drivers.errors import ConfigError

MAX_REGISTERS = 123
"""Registers one FC16 may write (FC03 reads up to 125): one block is one request."""

FIELD_KEYS = ("register", "offset", "type", "scale", "norm", "access", "word_order", "doc")
SECTIONS = ("command", "status", "extra")


class RegType(Enum):
    """Register types: (registers, struct format of the big-endian bytes, integer?)."""

    UINT16 = (1, ">H", True)
    INT16 = (1, ">h", True)
    UINT32 = (2, ">I", True)
    INT32 = (2, ">i", True)
    FLOAT32 = (2, ">f", False)

    @property
    def count(self) -> int:
        return int(self.value[0])

    @property
    def struct(self) -> struct.Struct:
        return _STRUCTS[self.value[1]]

    @property
    def is_int(self) -> bool:
        return bool(self.value[2])


_STRUCTS = {fmt: struct.Struct(fmt) for fmt in (">H", ">h", ">I", ">i", ">f")}


def register_to_offset(number_4x: int, key: str) -> int:
    """The wire offset of a holding register in the manuals' numbering (40100 -> 99)."""
    if 40001 <= number_4x <= 49999:
        return number_4x - 40001
    if 400001 <= number_4x <= 465536:
        return number_4x - 400001
    raise ConfigError(key, "a holding register number in the manuals' 4xxxx form (40001.."
                      f"49999 or 400001..465536); for the 0-based wire address write "
                      f"'offset: {number_4x}' instead (register {40001 + number_4x} if "
                      "that is what the manual says)", number_4x)


@dataclass(frozen=True)
class Field:
    """One signal: ``count`` registers from wire ``offset``; SI value = raw * ``scale``."""

    name: str
    offset: int
    type: RegType
    scale: float = 1.0
    norm: float | None = None
    access: str = "rw"
    word_order: str = "big"

    @property
    def end(self) -> int:
        return self.offset + self.type.count

    @property
    def register(self) -> int:
        """The manuals' number (offset 99 -> 40100), for messages and docs."""
        return 40001 + self.offset

    def with_reference(self, reference: float) -> Field:
        """This field with a ``norm`` turned into a scale for the given reference value."""
        if self.norm is None:
            return self
        return Field(self.name, self.offset, self.type, reference / self.norm, None,
                     self.access, self.word_order)

    def encode(self, value: float) -> list[int]:
        """The registers holding SI ``value`` (saturated to the type, NaN as 0)."""
        return Block(self.name, (self,)).encode({self.name: value})

    def decode(self, words: list[int], at: int = 0) -> float:
        """The SI value of the field's registers at ``words[at:]``."""
        return Block(self.name, (self,)).decode(words[at:at + self.type.count])[self.name]


class Block:
    """The fields of one section as one span of registers ``start .. start + count - 1``,
    with a precompiled codec (the tick encodes and decodes a block twice)."""

    __slots__ = ("name", "fields", "start", "count", "_codec")

    def __init__(self, name: str, fields: tuple[Field, ...]) -> None:
        self.name = name
        self.fields = fields
        self.start = min(f.offset for f in fields) if fields else 0
        self.count = (max(f.end for f in fields) - self.start) if fields else 0
        # (name, struct, first register in the block, registers, scale, low, high, integer?,
        #  low word first?)
        self._codec = [(f.name, f.type.struct, f.offset - self.start, f.type.count, f.scale,
                        *_raw_range(f.type), f.type.is_int, f.word_order == "little")
                       for f in fields]

    def __contains__(self, name: object) -> bool:
        return any(f.name == name for f in self.fields)

    def field(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(name)

    def encode(self, values: Mapping[str, float]) -> list[int]:
        """The block's registers holding ``values`` (a missing name encodes 0; saturated to
        each type's range, NaN as 0)."""
        words = [0] * self.count
        get = values.get
        for name, st, rel, n, scale, low, high, is_int, little in self._codec:
            raw = get(name, 0.0) / scale
            if raw != raw:
                raw = 0.0
            raw = low if raw < low else high if raw > high else raw
            data = st.pack(round(raw) if is_int else raw)
            if n == 1:
                words[rel] = (data[0] << 8) | data[1]
            else:
                hi_w, lo_w = (data[0] << 8) | data[1], (data[2] << 8) | data[3]
                words[rel], words[rel + 1] = (lo_w, hi_w) if little else (hi_w, lo_w)
        return words

    def decode(self, words: list[int]) -> dict[str, float]:
        """The SI value of every field in the block's registers."""
        out = {}
        for name, st, rel, n, scale, _, _, _, little in self._codec:
            if n == 1:
                w = words[rel]
                data = bytes((w >> 8, w & 0xFF))
            else:
                a, b = (words[rel + 1], words[rel]) if little else (words[rel], words[rel + 1])
                data = bytes((a >> 8, a & 0xFF, b >> 8, b & 0xFF))
            out[name] = float(st.unpack(data)[0]) * scale
        return out


def _raw_range(t: RegType) -> tuple[float, float]:
    """The raw values a type holds (float32: its finite range)."""
    if not t.is_int:
        return -3.4028234e38, 3.4028234e38
    bits = 16 * t.count
    if t in (RegType.INT16, RegType.INT32):
        return float(-(1 << (bits - 1))), float((1 << (bits - 1)) - 1)
    return 0.0, float((1 << bits) - 1)


@dataclass(frozen=True)
class RegisterMap:
    """A device's map: the tick's ``command`` and ``status`` blocks and the ``extra`` fields."""

    name: str
    kind: str
    command: Block
    status: Block
    extra: Mapping[str, Field]

    def fields(self) -> tuple[Field, ...]:
        return (*self.command.fields, *self.status.fields, *self.extra.values())

    def field(self, name: str) -> Field:
        """A field by name, looked up in command, then status, then extra."""
        for f in self.fields():
            if f.name == name:
                return f
        raise KeyError(name)

    def with_reference(self, reference: float) -> RegisterMap:
        """The map with every ``norm`` field scaled for ``reference`` (e.g. p2000 [rad/s])."""
        def block(b: Block) -> Block:
            return Block(b.name, tuple(f.with_reference(reference) for f in b.fields))
        return RegisterMap(self.name, self.kind, block(self.command), block(self.status),
                           {n: f.with_reference(reference) for n, f in self.extra.items()})


#: fields each kind of device needs in each section
REQUIRED: Mapping[str, Mapping[str, tuple[str, ...]]] = {
    "drive": {"command": ("control_word", "speed_rad_s"),
              "status": ("status_word", "speed_rad_s")},
    "servo": {"command": ("goal_position",),
              "status": ("present_position", "status"),
              "extra": ("torque_switch",)},
}


def parse_map(raw: Any, key: str, name: str = "custom") -> RegisterMap:
    """Parse and check a map in its YAML form at ``key``; ConfigError on the first mistake."""
    raw = _mapping(raw, key)
    _only_keys(raw, ("kind", *SECTIONS), key)
    kind = raw.get("kind")
    if kind not in REQUIRED:
        raise ConfigError(f"{key}.kind", f"one of {', '.join(REQUIRED)}", kind)
    sections: dict[str, tuple[Field, ...]] = {}
    for section in SECTIONS:
        where = f"{key}.{section}"
        spec = _mapping(raw.get(section), where)
        sections[section] = tuple(_parse_field(str(n), s, f"{where}.{n}", section)
                                  for n, s in spec.items())
        for required in REQUIRED[kind].get(section, ()):
            if required not in {f.name for f in sections[section]}:
                raise ConfigError(f"{where}.{required}", f"present (a {kind} map needs it)")
    everything = sorted(((s, f) for s, fs in sections.items() for f in fs),
                        key=lambda placed: placed[1].offset)
    for (_, a), (b_section, b) in zip(everything, everything[1:], strict=False):
        if b.offset < a.end:
            raise ConfigError(f"{key}.{b_section}.{b.name}", f"clear of {a.name} at register "
                              f"{a.register} ({a.type.count} register(s))", b.register)
    tick_names = {f.name for f in (*sections["command"], *sections["status"])}
    for f in sections["extra"]:
        if f.name in tick_names:
            raise ConfigError(f"{key}.extra.{f.name}", "a name not used in command or status",
                              f.name)
    command = Block("command", sections["command"])
    covered = sum(f.type.count for f in command.fields)
    if covered != command.count:
        raise ConfigError(f"{key}.command", "contiguous registers (one FC16 writes the whole "
                          "block every tick, so a gap would overwrite a register the map does "
                          "not name)", f"{command.count} registers spanned, {covered} named")
    status = Block("status", sections["status"])
    for block in (command, status):
        if block.count > MAX_REGISTERS:
            raise ConfigError(f"{key}.{block.name}", f"a span of at most {MAX_REGISTERS} "
                              "registers (one request)", block.count)
    return RegisterMap(name, str(kind), command, status,
                       {f.name: f for f in sections["extra"]})


def _parse_field(name: str, spec: Any, key: str, section: str) -> Field:
    spec = _mapping(spec, key)
    _only_keys(spec, FIELD_KEYS, key)
    if ("register" in spec) == ("offset" in spec):
        raise ConfigError(key, "exactly one of 'register' (the manual's 4xxxx number, 40001 = "
                          "wire offset 0) and 'offset' (the 0-based wire address)", dict(spec))
    if "register" in spec:
        reg = spec["register"]
        if isinstance(reg, bool) or not isinstance(reg, int):
            raise ConfigError(f"{key}.register", "an integer in the 4xxxx form", reg)
        offset = register_to_offset(reg, f"{key}.register")
    else:
        offset = _integer(spec, "offset", key, 0, low=0, high=65535)
    type_name = spec.get("type", "uint16")
    try:
        rtype = RegType[str(type_name).upper()]
    except KeyError:
        raise ConfigError(f"{key}.type", f"one of {', '.join(t.name.lower() for t in RegType)}",
                          type_name) from None
    if offset + rtype.count > 65536:
        raise ConfigError(key, "registers inside the address space 0..65535", offset)
    if "scale" in spec and "norm" in spec:
        raise ConfigError(key, "either 'scale' or 'norm', not both", dict(spec))
    scale = _number(spec, "scale", key, 1.0)
    if scale == 0.0:
        raise ConfigError(f"{key}.scale", "a non-zero number", scale)
    norm = _number(spec, "norm", key, 1.0, low=0, low_open=True) if "norm" in spec else None
    access = spec.get("access", "rw" if section == "command" else "r")
    if access not in ("r", "rw") or (section == "command" and access != "rw"):
        raise ConfigError(f"{key}.access", "'rw'" if section == "command" else "'r' or 'rw'",
                          access)
    order = spec.get("word_order", "big")
    if order not in ("big", "little"):
        raise ConfigError(f"{key}.word_order", "'big' (high word first) or 'little'", order)
    return Field(name, offset, rtype, scale, norm, str(access), str(order))


# -- checks of the map's YAML form (each raises ConfigError on the dotted key it is given) --

def _mapping(value: Any, key: str) -> Mapping[str, Any]:
    """``value`` as a mapping (None is an empty one)."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(key, "a mapping", value)
    return value


def _only_keys(options: Mapping[str, Any], allowed: tuple[str, ...], key: str) -> None:
    """Refuse any key of ``options`` not in ``allowed``, naming ``key.<bad>``."""
    for name in options:
        if name not in allowed:
            raise ConfigError(f"{key}.{name}", f"one of the known keys ({', '.join(allowed)})",
                              name)


def _number(options: Mapping[str, Any], name: str, key: str, default: float, *,
           low: float = -math.inf, high: float = math.inf, low_open: bool = False) -> float:
    """A finite number in ``[low, high]`` (``(low, high]`` with ``low_open``)."""
    value = options.get(name, default)
    where = f"{key}.{name}"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(where, "a number", value)
    value = float(value)
    too_low = value <= low if low_open else value < low
    if not math.isfinite(value) or too_low or value > high:
        bracket = "(" if low_open else "["
        raise ConfigError(where, f"a number in {bracket}{low:g}, {high:g}]", value)
    return value


def _integer(options: Mapping[str, Any], name: str, key: str, default: int, *,
            low: int, high: int) -> int:
    """An integer in ``[low, high]``."""
    value = options.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{key}.{name}", f"an integer in [{low}, {high}]", value)
    return value
