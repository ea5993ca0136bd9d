"""The S7 tag map and its codec: which signal lives where in which DB, and how it is encoded.

It is the bench PLC program's memory (:mod:`drivers.models.plc_program` scans it), so it sits
with the device models: the S7 transport reads and writes these DBs over PUT/GET, the Modbus
one reaches the same bytes through MB_SERVER's holding registers.

A tag is (DB number, byte offset, S7 type, bit for BOOL, scale). Tags are grouped by direction
into two *blocks*: ``command`` (PC -> PLC, written with one ``db_write`` per tick) and ``status``
(PLC -> PC, read with one ``db_read``). All tags of a block live in one DB; the block spans from
its lowest to its highest byte. The driver and the emulator share this code, so they cannot
disagree about the layout. S7 data are big-endian; BOOL bit 0 is the least significant bit of
its byte (``DBX offset.bit``).

Scaling: the SI value is ``raw * scale``. Integer types round to the nearest count and saturate
at the type's range; REAL saturates at the float32 range; NaN encodes as 0.

YAML form (``devices.NAME.tags``; the default is :func:`default_tag_map`)::

    command:
      pc_heartbeat: {db: 10, offset: 0, type: INT}
      control_word: {db: 10, offset: 2, type: WORD}
      speed_rad_s:  {db: 10, offset: 4, type: REAL}
    status:
      plc_heartbeat: {db: 11, offset: 0, type: INT}
      ...
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from drivers.errors import ConfigError
from drivers.schema import field_doc, options_of

MAX_BLOCK_BYTES = 200
"""Largest block that fits one S7 PDU of 240 bytes (the S7-1200's) with its headers."""

FLOAT32_MAX = 3.4028234663852886e38


class S7Type(Enum):
    """The S7 elementary types a tag can have: (size in bytes, struct format, raw range)."""

    REAL = (4, ">f", -FLOAT32_MAX, FLOAT32_MAX)
    INT = (2, ">h", -32768, 32767)
    WORD = (2, ">H", 0, 65535)
    DINT = (4, ">i", -(2**31), 2**31 - 1)
    BOOL = (1, "", 0, 1)

    @property
    def size(self) -> int:
        return int(self.value[0])

    @property
    def low(self) -> float:
        return float(self.value[2])

    @property
    def high(self) -> float:
        return float(self.value[3])


@dataclass(frozen=True)
class Tag:
    """One signal in a DB: ``DB{db}.DB{X|W|D}{offset}[.bit]``; SI value = raw * scale."""

    name: str
    db: int
    offset: int
    type: S7Type
    bit: int = 0
    scale: float = 1.0

    @property
    def end(self) -> int:
        """First byte after the tag."""
        return self.offset + self.type.size

    @property
    def address(self) -> str:
        """The TIA Portal absolute address, for messages (``DB11.DBW2``, ``DB10.DBX6.1``)."""
        letter = {1: "X", 2: "W", 4: "D"}[self.type.size]
        bit = f".{self.bit}" if self.type is S7Type.BOOL else ""
        return f"DB{self.db}.DB{letter}{self.offset}{bit}"


class Block:
    """The tags of one direction, contiguous in one DB, with a precompiled codec."""

    __slots__ = ("direction", "db", "start", "size", "tags", "_numeric", "_bools", "_names")

    def __init__(self, direction: str, tags: tuple[Tag, ...]) -> None:
        if not tags:
            raise ValueError(f"the {direction} block has no tags")
        self.direction = direction
        self.tags = tags
        self.db = tags[0].db
        self.start = min(t.offset for t in tags)
        self.size = max(t.end for t in tags) - self.start
        # (name, struct, offset in block, scale, raw low, raw high, integer?)
        self._numeric = [(t.name, struct.Struct(t.type.value[1]), t.offset - self.start, t.scale,
                          t.type.low, t.type.high, t.type is not S7Type.REAL)
                         for t in tags if t.type is not S7Type.BOOL]
        self._bools = [(t.name, t.offset - self.start, 1 << t.bit)
                       for t in tags if t.type is S7Type.BOOL]
        self._names = frozenset(t.name for t in tags)

    def __contains__(self, name: object) -> bool:
        return name in self._names

    def tag(self, name: str) -> Tag:
        """The tag called ``name`` (KeyError if the block has none)."""
        for t in self.tags:
            if t.name == name:
                return t
        raise KeyError(name)

    def encode_into(self, values: Mapping[str, float], buf: bytearray) -> None:
        """Write ``values`` (SI; missing names are 0) into ``buf``, a block-sized buffer."""
        get = values.get
        for name, st, rel, scale, low, high, is_int in self._numeric:
            raw = get(name, 0.0) / scale
            if raw >= high:
                raw = high
            elif raw <= low:
                raw = low
            elif raw != raw:   # NaN
                raw = 0.0
            st.pack_into(buf, rel, int(round(raw)) if is_int else raw)
        for name, rel, mask in self._bools:
            if get(name, 0.0):
                buf[rel] |= mask
            else:
                buf[rel] &= ~mask & 0xFF

    def encode(self, values: Mapping[str, float]) -> bytearray:
        """A new block-sized buffer holding ``values``."""
        buf = bytearray(self.size)
        self.encode_into(values, buf)
        return buf

    def decode(self, data: bytes | bytearray | memoryview) -> dict[str, float]:
        """The SI values of every tag in ``data`` (the block's bytes)."""
        out = {name: st.unpack_from(data, rel)[0] * scale
               for name, st, rel, scale, _, _, _ in self._numeric}
        for name, rel, mask in self._bools:
            out[name] = 1.0 if data[rel] & mask else 0.0
        return out


#: tags each block must have, by name
REQUIRED = {
    "command": ("pc_heartbeat", "control_word", "speed_rad_s"),
    "status": ("plc_heartbeat", "status_word", "speed_rad_s"),
}

_DEFAULT: dict[str, dict[str, dict[str, Any]]] = {
    "command": {
        "pc_heartbeat": {"db": 10, "offset": 0, "type": "INT"},
        "control_word": {"db": 10, "offset": 2, "type": "WORD"},
        "speed_rad_s": {"db": 10, "offset": 4, "type": "REAL"},
    },
    "status": {
        "plc_heartbeat": {"db": 11, "offset": 0, "type": "INT"},
        "status_word": {"db": 11, "offset": 2, "type": "WORD"},
        "speed_rad_s": {"db": 11, "offset": 4, "type": "REAL"},
        "torque_nm": {"db": 11, "offset": 8, "type": "REAL"},
        "fault_code": {"db": 11, "offset": 12, "type": "WORD"},
        "plc_status": {"db": 11, "offset": 14, "type": "WORD"},
        "setpoint_rad_s": {"db": 11, "offset": 16, "type": "REAL"},
    },
}


@dataclass(frozen=True)
class TagSpec:
    """One tag of ``devices.NAME.tags.<command|status>``: where it lives and how it is encoded."""

    db: int = field(metadata={"doc": "data block number", "min": 1, "max": 65535})
    offset: int = field(metadata={"doc": "byte offset in the DB (even for INT, WORD, DINT)",
                                  "min": 0, "max": 65535})
    type: str = field(metadata={"doc": "S7 type: " + ", ".join(t.name for t in S7Type)})
    bit: int | None = field_doc(None, "bit number of a BOOL tag (only BOOL tags have one)",
                                min=0, max=7)
    scale: float = field_doc(1.0, "SI value = raw * scale (non-zero)")


def _default_block(direction: str) -> dict[str, TagSpec]:
    return {name: TagSpec(**spec) for name, spec in _DEFAULT[direction].items()}


@dataclass(frozen=True)
class TagsOptions:
    """The ``tags:`` option: the tags of the command block (PC -> PLC) and of the status block
    (PLC -> PC), by name; the default is the bench's layout (``docs/s7_v90.md``)."""

    command: dict[str, TagSpec] = field(
        default_factory=lambda: _default_block("command"),
        metadata={"doc": "tags the PC writes each tick (one DB; needs "
                         + ", ".join(REQUIRED["command"]) + ")"})
    status: dict[str, TagSpec] = field(
        default_factory=lambda: _default_block("status"),
        metadata={"doc": "tags the PC reads each tick (one DB; needs "
                         + ", ".join(REQUIRED["status"]) + ")"})


@dataclass(frozen=True)
class TagMap:
    """The two blocks of a device: what the PC writes and what it reads each tick."""

    command: Block
    status: Block

    @classmethod
    def from_options(cls, raw: Any, key: str) -> TagMap:
        """Parse and check the tag map at ``key``: a :class:`TagsOptions`, its YAML mapping, or
        None (the default bench map)."""
        options: TagsOptions = options_of(TagsOptions, raw, key)
        blocks = {}
        for direction in ("command", "status"):
            where = f"{key}.{direction}"
            section: dict[str, TagSpec] = getattr(options, direction)
            tags = tuple(_tag(name, spec, f"{where}.{name}") for name, spec in section.items())
            if not tags:
                raise ConfigError(where, "a mapping of tags (name: {db, offset, type})")
            _check_block(direction, tags, where)
            blocks[direction] = Block(direction, tags)
        return cls(blocks["command"], blocks["status"])

    def needed_sizes(self) -> dict[int, int]:
        """DB number -> the bytes it must have for the map (its highest tag's end)."""
        sizes: dict[int, int] = {}
        for block in (self.command, self.status):
            sizes[block.db] = max(sizes.get(block.db, 0), block.start + block.size)
        return sizes


def default_tags(command_db: int = 10, status_db: int = 11) -> dict[str, dict[str, Any]]:
    """The bench's map in its YAML form (``devices.NAME.tags``) with the command block in DB
    ``command_db`` and the status block in DB ``status_db``: the second drive behind one PLC
    is ``default_tags(12, 13)`` (``docs/s7_v90.md``)."""
    return {direction: {name: {**spec, "db": command_db if direction == "command"
                               else status_db} for name, spec in block.items()}
            for direction, block in _DEFAULT.items()}


def default_tag_map() -> TagMap:
    """The bench's map (``docs/s7_v90.md``): command block DB10.DBB0-7, status DB11.DBB0-19."""
    return TagMap.from_options(None, "tags")


def _tag(name: str, spec: TagSpec, key: str) -> Tag:
    """The :class:`Tag` of a checked :class:`TagSpec` (the checks across its fields)."""
    try:
        s7type = S7Type[str(spec.type).upper()]
    except KeyError:
        raise ConfigError(f"{key}.type", f"one of {', '.join(t.name for t in S7Type)}",
                          spec.type) from None
    if s7type is S7Type.BOOL and spec.bit is None:
        raise ConfigError(f"{key}.bit", "a bit number 0..7 for a BOOL tag")
    if s7type is not S7Type.BOOL and spec.bit is not None:
        raise ConfigError(f"{key}.bit", "absent (only BOOL tags have a bit)", spec.bit)
    if spec.scale == 0.0:
        raise ConfigError(f"{key}.scale", "a non-zero number", spec.scale)
    if s7type is not S7Type.REAL and s7type is not S7Type.BOOL and spec.offset % 2:
        raise ConfigError(f"{key}.offset", "an even byte offset (S7 words start on even bytes)",
                          spec.offset)
    return Tag(str(name), spec.db, spec.offset, s7type, spec.bit or 0, spec.scale)


def _check_block(direction: str, tags: tuple[Tag, ...], key: str) -> None:
    names = {t.name for t in tags}
    for required in REQUIRED[direction]:
        if required not in names:
            raise ConfigError(f"{key}.{required}", f"present (the {direction} block needs it)")
    db = tags[0].db
    for t in tags:
        if t.db != db:
            raise ConfigError(f"{key}.{t.name}.db",
                              f"{db} like the other {direction} tags (one DB per block, so a "
                              "tick is one contiguous transfer)", t.db)
    ordered = sorted(tags, key=lambda t: (t.offset, t.bit))
    for a, b in zip(ordered, ordered[1:], strict=False):
        both_bits = a.type is S7Type.BOOL and b.type is S7Type.BOOL and a.offset == b.offset
        if (both_bits and a.bit == b.bit) or (not both_bits and b.offset < a.end):
            raise ConfigError(f"{key}.{b.name}.offset", f"clear of {a.name} at {a.address}",
                              b.offset)
    span = max(t.end for t in tags) - min(t.offset for t in tags)
    if span > MAX_BLOCK_BYTES:
        raise ConfigError(key, f"a block of at most {MAX_BLOCK_BYTES} bytes (one S7 PDU)",
                          f"{span} bytes")

