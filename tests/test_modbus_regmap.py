"""The Modbus register map's codec and its YAML form, without a wire: the manuals' 4xxxx
numbering, each type's registers (word order, saturation, rounding, NaN), a norm turned into a
scale, and the sentence each mistake in a map gets. Over the wire: tests/test_modbus.py."""

from __future__ import annotations

import math
from typing import Any

import pytest

from drivers.errors import ConfigError
from drivers.modbus.maps import SHIPPED, load_map, shipped
from drivers.modbus.regmap import Block, Field, RegType, parse_map, register_to_offset

pytestmark = pytest.mark.unit

KEY = "devices.propeller.map"


@pytest.mark.parametrize(("number", "offset"), [
    (40001, 0), (40100, 99), (49999, 9998), (400001, 0), (400100, 99), (465536, 65535)])
def test_the_manuals_4xxxx_numbers_are_wire_offsets_from_0(number: int, offset: int) -> None:
    assert register_to_offset(number, "k") == offset
    assert Field("f", offset, RegType.UINT16).register == 40001 + offset


@pytest.mark.parametrize("number", [0, 100, 40000, 50000, 400000, 465537])
def test_a_number_outside_the_4xxxx_forms_names_both_readings(number: int) -> None:
    with pytest.raises(ConfigError) as caught:
        register_to_offset(number, "k.register")
    assert str(caught.value) == (
        "'k.register' must be a holding register number in the manuals' 4xxxx form (40001.."
        f"49999 or 400001..465536); for the 0-based wire address write 'offset: {number}' "
        f"instead (register {40001 + number} if that is what the manual says), got {number}")


def _one(rtype: RegType, scale: float = 1.0, order: str = "big") -> Block:
    return Block("b", (Field("v", 0, rtype, scale, None, "rw", order),))


@pytest.mark.parametrize(("rtype", "scale", "order", "value", "words"), [
    (RegType.UINT16, 1.0, "big", 0xBEEF, [0xBEEF]),
    (RegType.INT16, 0.01, "big", 1.23, [123]),
    (RegType.INT16, 0.01, "big", -1.0, [0xFF9C]),               # two's complement
    (RegType.UINT32, 1.0, "big", 0x12345678, [0x1234, 0x5678]),   # high word first
    (RegType.UINT32, 1.0, "little", 0x12345678, [0x5678, 0x1234]),
    (RegType.INT32, 1.0, "big", -2, [0xFFFF, 0xFFFE]),
    (RegType.INT32, 1.0, "little", -70000, [0xEE90, 0xFFFE]),
    (RegType.FLOAT32, 1.0, "big", 1.5, [0x3FC0, 0x0000]),
    (RegType.FLOAT32, 2.0, "little", -3.0, [0x0000, 0xBFC0]),     # raw = value / scale
])
def test_a_value_is_its_type_s_registers_and_back(rtype: RegType, scale: float, order: str,
                                                  value: float, words: list[int]) -> None:
    block = _one(rtype, scale, order)
    assert block.encode({"v": value}) == words
    assert block.decode(words)["v"] == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize(("rtype", "value", "words"), [
    (RegType.INT16, 1e9, [0x7FFF]), (RegType.INT16, -1e9, [0x8000]),
    (RegType.UINT16, -5.0, [0]), (RegType.UINT16, 70000.0, [0xFFFF]),
    (RegType.INT32, 1e12, [0x7FFF, 0xFFFF]), (RegType.INT32, -1e12, [0x8000, 0x0000]),
    (RegType.UINT32, 1e12, [0xFFFF, 0xFFFF]), (RegType.UINT32, -1.0, [0, 0]),
    (RegType.FLOAT32, 1e39, [0x7F7F, 0xFFFF]), (RegType.FLOAT32, -1e39, [0xFF7F, 0xFFFF]),
    (RegType.INT16, math.nan, [0]), (RegType.FLOAT32, math.nan, [0, 0]),
    (RegType.INT16, 2.4, [2]), (RegType.INT16, 2.6, [3]), (RegType.INT16, -2.6, [0xFFFD]),
])
def test_a_value_beyond_its_type_saturates_nan_is_0_and_integers_round(
        rtype: RegType, value: float, words: list[int]) -> None:
    assert _one(rtype).encode({"v": value}) == words


def test_a_block_spans_its_fields_and_encodes_a_missing_one_as_0() -> None:
    block = Block("status", (Field("a", 11, RegType.INT32), Field("b", 10, RegType.UINT16),
                             Field("c", 14, RegType.INT16)))
    assert (block.start, block.count) == (10, 5)
    assert block.encode({"a": -2, "c": 7}) == [0, 0xFFFF, 0xFFFE, 0, 7]
    assert block.decode([9, 0, 5, 0, 0xFFFF]) == {"a": 5.0, "b": 9.0, "c": -1.0}
    assert "a" in block and "d" not in block and block.field("c").offset == 14
    with pytest.raises(KeyError):
        block.field("d")
    assert (Block("empty", ()).start, Block("empty", ()).count) == (0, 0)
    mixed = Block("b", (Field("w", 0, RegType.UINT16),
                        Field("n", 1, RegType.UINT32, 1.0, None, "rw", "little")))
    assert mixed.encode({"w": 1, "n": 0x12345678}) == [1, 0x5678, 0x1234]
    assert mixed.decode([1, 0x5678, 0x1234]) == {"w": 1.0, "n": float(0x12345678)}


def test_a_norm_becomes_the_scale_of_a_reference_and_a_field_encodes_alone() -> None:
    field = Field("speed_rad_s", 1, RegType.INT16, norm=0x4000)
    scaled = field.with_reference(314.16)
    assert (scaled.scale, scaled.norm, scaled.offset, scaled.type) == (
        314.16 / 0x4000, None, 1, RegType.INT16)
    assert scaled.encode(314.16) == [0x4000] and scaled.encode(-157.08) == [0xE000]
    assert scaled.decode([7, 0x2000], at=1) == pytest.approx(157.08)
    plain = Field("word", 0, RegType.UINT16)
    assert plain.with_reference(314.16) is plain
    little = Field("n", 0, RegType.INT32, 1.0, 0x40000000, "r", "little")
    assert little.with_reference(1.0).word_order == "little"
    assert little.with_reference(1.0).access == "r"


def _drive(**sections: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "kind": "drive",
        "command": {"control_word": {"offset": 0}, "speed_rad_s": {"offset": 1}},
        "status": {"status_word": {"offset": 2}, "speed_rad_s": {"offset": 3}}}
    data.update(sections)
    return data


def test_a_map_parses_into_its_tick_blocks_and_extra_fields() -> None:
    regmap = parse_map(_drive(
        command={"control_word": {"register": 40001},
                 "speed_rad_s": {"register": 40002, "type": "int16", "norm": 0x4000}},
        status={"status_word": {"offset": 2}, "speed_rad_s": {"offset": 5, "type": "float32",
                                                              "word_order": "little"}},
        extra={"nist_b": {"register": 40114, "type": "int32", "scale": 0.5}}), KEY, "mine")
    assert (regmap.name, regmap.kind) == ("mine", "drive")
    assert (regmap.command.name, regmap.status.name) == ("command", "status")
    assert regmap.field("control_word") == Field("control_word", 0, RegType.UINT16, 1.0, None,
                                                 "rw", "big")   # the defaults
    assert (regmap.command.start, regmap.command.count) == (0, 2)
    assert (regmap.status.start, regmap.status.count) == (2, 5)   # the gap is read, ignored
    speed = regmap.field("speed_rad_s")   # command first
    assert (speed.offset, speed.type, speed.norm, speed.access) == (1, RegType.INT16, 0x4000,
                                                                   "rw")
    status_speed = regmap.status.field("speed_rad_s")
    assert (status_speed.word_order, status_speed.access) == ("little", "r")
    assert regmap.extra["nist_b"] == Field("nist_b", 113, RegType.INT32, 0.5, None, "r", "big")
    referenced = regmap.with_reference(100.0)
    assert referenced.command.field("speed_rad_s").scale == 100.0 / 0x4000
    assert (referenced.name, referenced.kind, referenced.command.name,
            referenced.status.name) == ("mine", "drive", "command", "status")
    assert [f.name for f in regmap.fields()] == ["control_word", "speed_rad_s", "status_word",
                                                 "speed_rad_s", "nist_b"]
    with pytest.raises(KeyError):
        regmap.field("nope")


W = f"'{KEY}.command.control_word"


@pytest.mark.parametrize(("data", "message"), [
    (5, f"'{KEY}' must be a mapping, got 5"),
    ({"kind": "pump"}, f"'{KEY}.kind' must be one of drive, servo, got 'pump'"),
    ({"kind": "drive", "sections": {}}, f"'{KEY}.sections' must be one of the known keys (kind, "
     "command, status, extra), got 'sections'"),
    (_drive(command={"control_word": 3}), f"{W}' must be a mapping, got 3"),
    (_drive(command={"control_word": {"offset": 0, "sign": 1}}), f"{W}.sign' must be one of "
     "the known keys (register, offset, type, scale, norm, access, word_order, doc), got 'sign'"),
    (_drive(command={"control_word": {"register": 40001, "offset": 0}}), f"{W}' must be exactly "
     "one of 'register' (the manual's 4xxxx number, 40001 = wire offset 0) and 'offset' (the "
     "0-based wire address), got {'register': 40001, 'offset': 0}"),
    (_drive(command={"control_word": {"type": "uint16"}}), f"{W}' must be exactly one of "
     "'register' (the manual's 4xxxx number, 40001 = wire offset 0) and 'offset' (the 0-based "
     "wire address), got {'type': 'uint16'}"),
    (_drive(command={"control_word": {"register": "40001"}}), f"{W}.register' must be an "
     "integer in the 4xxxx form, got '40001'"),
    (_drive(command={"control_word": {"register": True}}), f"{W}.register' must be an integer "
     "in the 4xxxx form, got True"),
    (_drive(command={"control_word": {"offset": -1}}), f"{W}.offset' must be an integer in "
     "[0, 65535], got -1"),
    (_drive(command={"control_word": {"offset": 0, "type": "int8"}}), f"{W}.type' must be one "
     "of uint16, int16, uint32, int32, float32, got 'int8'"),
    (_drive(command={"control_word": {"offset": 65535, "type": "uint32"}}), f"{W}' must be "
     "registers inside the address space 0..65535, got 65535"),
    (_drive(command={"control_word": {"offset": 0, "scale": 2, "norm": 3}}), f"{W}' must be "
     "either 'scale' or 'norm', not both, got {'offset': 0, 'scale': 2, 'norm': 3}"),
    (_drive(command={"control_word": {"offset": 0, "scale": 0}}), f"{W}.scale' must be a "
     "non-zero number, got 0.0"),
    (_drive(command={"control_word": {"offset": 0, "scale": "x"}}), f"{W}.scale' must be a "
     "number, got 'x'"),
    (_drive(command={"control_word": {"offset": 0, "scale": math.inf}}), f"{W}.scale' must be "
     "a number in [-inf, inf], got inf"),
    (_drive(command={"control_word": {"offset": 0, "norm": 0}}), f"{W}.norm' must be a number "
     "in (0, inf], got 0.0"),
    (_drive(command={"control_word": {"offset": 0, "access": "r"}}), f"{W}.access' must be "
     "'rw', got 'r'"),
    (_drive(status={"status_word": {"offset": 2, "access": "w"}, "speed_rad_s": {"offset": 3}}),
     f"'{KEY}.status.status_word.access' must be 'r' or 'rw', got 'w'"),
    (_drive(command={"control_word": {"offset": 0, "word_order": "middle"}}), f"{W}.word_order' "
     "must be 'big' (high word first) or 'little', got 'middle'"),
    (_drive(command={"control_word": {"offset": 0}}), f"'{KEY}.command.speed_rad_s' must be "
     "present (a drive map needs it)"),
    (_drive(command={"control_word": {"offset": 0}, "speed_rad_s": {"offset": 1,
                                                                  "type": "int32"}}),
     f"'{KEY}.status.status_word' must be clear of speed_rad_s at register 40002 (2 "
     "register(s)), got 40003"),
    (_drive(command={"control_word": {"offset": 0}, "speed_rad_s": {"offset": 2}},
            status={"status_word": {"offset": 3}, "speed_rad_s": {"offset": 4}}),
     f"'{KEY}.command' must be contiguous registers (one FC16 writes the whole block every "
     "tick, so a gap would overwrite a register the map does not name), got '3 registers "
     "spanned, 2 named'"),
    (_drive(extra={"status_word": {"offset": 9}}), f"'{KEY}.extra.status_word' must be a name "
     "not used in command or status, got 'status_word'"),
    (_drive(status={"status_word": {"offset": 2}, "speed_rad_s": {"offset": 125}}),
     f"'{KEY}.status' must be a span of at most 123 registers (one request), got 124"),
])
def test_each_mistake_in_a_map_is_one_sentence_naming_its_key(data: Any, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse_map(data, KEY)
    assert str(caught.value) == message


def test_the_last_registers_of_the_address_space_are_a_field_s() -> None:
    regmap = parse_map(_drive(extra={"top": {"offset": 65534, "type": "uint32"}}), KEY)
    assert regmap.extra["top"].end == 65536


def test_a_status_block_of_123_registers_is_one_request_and_accepted() -> None:
    regmap = parse_map(_drive(status={"status_word": {"offset": 2},
                                      "speed_rad_s": {"offset": 124}}), KEY)
    assert regmap.status.count == 123


def test_a_device_s_map_is_a_shipped_name_or_a_map_of_its_own() -> None:
    by_name = load_map("v90_pti", KEY)
    assert (by_name.name, by_name.fields()) == ("v90_pti", shipped("v90_pti").fields())
    assert by_name.field("speed_rad_s").register == 40101   # the PTI's NSOLL_A
    own = load_map(_drive(), KEY)
    assert (own.name, own.kind, [f.name for f in own.command.fields]) == (
        "custom", "drive", ["control_word", "speed_rad_s"])
    with pytest.raises(ConfigError) as caught:
        load_map("v90", KEY)
    assert str(caught.value) == (f"'{KEY}' must be one of the shipped maps "
                                 f"({', '.join(SHIPPED)}) or a mapping with kind, command, "
                                 "status, got 'v90'")
    with pytest.raises(ConfigError) as caught:
        load_map(_drive(command={"control_word": 3}), KEY)
    assert str(caught.value) == f"{W}' must be a mapping, got 3"
