"""RTU framing from the spec (drivers/modbus/rtu.py): the length of every function code the
project sends or serves, and of an exception reply, from frames written out by hand from the
Modbus Application Protocol (V1.1b3, section 6) and the serial-line spec; the CRC against
published frames and a second implementation (pymodbus's public ``FramerRTU.compute_CRC``)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymodbus.framer import FramerRTU

from drivers.modbus import rtu

pytestmark = [pytest.mark.unit, pytest.mark.timeout(10)]


def frame(text: str) -> bytes:
    return bytes.fromhex(text)


# (frame without CRC, written by hand from the spec, direction) -> its length with the CRC
HAND_WRITTEN = [
    # FC03 read holding registers 40108-40110 of unit 0x11 (the spec's own example)
    ("11 03 006B 0003", True, 8),
    ("11 03 06 022B 0000 0064", False, 11),            # 3 registers = 6 bytes
    ("01 03 02 0278", False, 7),                        # one register (a ZSW1)
    # FC06 write single register 40002 = 3 (request and echo)
    ("11 06 0001 0003", True, 8),
    ("11 06 0001 0003", False, 8),
    # FC16 write 2 registers from 40002: 0x000A, 0x0102 (byte count 4)
    ("11 10 0001 0002 04 000A 0102", True, 13),
    ("11 10 0001 0002", False, 8),
    # FC16 of the V90 PTI's control word + setpoint (40100, 2 registers)
    ("01 10 0063 0002 04 047F 2000", True, 13),
    # FC01 / FC02 / FC04 / FC05 / FC15 / FC23, which a plain client may send a device
    ("11 01 0013 0025", True, 8),
    ("11 01 05 CD6BB20E1B", False, 10),
    ("11 02 00C4 0016", True, 8),
    ("11 04 0008 0001", True, 8),
    ("11 04 02 000A", False, 7),
    ("11 05 00AC FF00", True, 8),
    ("11 0F 0013 000A 02 CD01", True, 11),
    ("11 0F 0013 000A", False, 8),
    ("11 17 0003 0006 000E 0003 06 00FF 00FF 00FF", True, 19),
    ("11 17 0C 00FE 0ACD 0001 0003 000D 00FF", False, 17),
    # FC07 / FC22
    ("11 07", True, 4),
    ("11 07 6D", False, 5),
    ("11 16 0004 00F2 0025", True, 10),
    # exception replies: function | 0x80, one exception code
    ("11 83 02", False, 5),
    ("01 90 01", False, 5),
    ("01 86 04", False, 5),
]


@pytest.mark.parametrize(("body", "request_", "length"), HAND_WRITTEN)
def test_frame_length_of_hand_written_frames(body: str, request_: bool, length: int) -> None:
    data = rtu.with_crc(frame(body))
    assert len(data) == length            # the hand-written frame is what the spec says
    assert rtu.frame_length(data, request_) == length
    # a stream that goes on past the frame does not change its length
    assert rtu.frame_length(data + frame("01 03"), request_) == length


@pytest.mark.parametrize(("body", "request_", "length"), HAND_WRITTEN)
def test_too_few_bytes_to_tell(body: str, request_: bool, length: int) -> None:
    data = rtu.with_crc(frame(body))
    for cut in range(len(data)):
        got = rtu.frame_length(data[:cut], request_)
        assert got is None or got == length   # never a wrong length, only "not yet"
    assert rtu.frame_length(data[:1], request_) is None


def test_the_byte_count_is_read_where_the_spec_puts_it() -> None:
    # FC16 request: the count is byte 6; five bytes in, nothing can be said
    assert rtu.frame_length(frame("01 10 0000 0002"), True) is None
    assert rtu.frame_length(frame("01 10 0000 0002 04"), True) == 13
    assert rtu.frame_length(frame("01 10 0000 0002 F6"), True) == 255
    # FC03 reply: the count is byte 2
    assert rtu.frame_length(frame("01 03"), False) is None
    assert rtu.frame_length(frame("01 03 FA"), False) == 255


def test_unframeable_starts_are_refused_with_a_reason() -> None:
    with pytest.raises(rtu.UnframeableError) as caught:
        rtu.frame_length(frame("01 63 0000"), True)
    assert str(caught.value) == ("function code 99 is not one of the public Modbus functions "
                                 "this line can frame")
    with pytest.raises(rtu.UnframeableError) as caught:
        rtu.frame_length(frame("01 83 02"), True)
    assert str(caught.value) == ("function code 0x83 in a request: the exception bit is set "
                                 "only in replies")
    with pytest.raises(rtu.UnframeableError, match="longer than the spec's 256"):
        rtu.frame_length(frame("01 10 0000 0002 F8"), True)
    with pytest.raises(rtu.UnframeableError, match="longer than the spec's 256"):
        rtu.frame_length(frame("01 03 FC"), False)


def test_crc_of_published_frames() -> None:
    # frames as printed in vendor manuals and the spec's appendix, CRC low byte first
    assert rtu.with_crc(frame("01 03 0000 000A")) == frame("01 03 0000 000A C5CD")
    assert rtu.with_crc(frame("01 03 0000 0001")) == frame("01 03 0000 0001 840A")
    assert rtu.with_crc(frame("01 06 0001 0003")) == frame("01 06 0001 0003 980B")
    assert rtu.crc_ok(frame("01 03 0000 000A C5CD"))
    assert not rtu.crc_ok(frame("01 03 0000 000A CDC5"))
    assert not rtu.crc_ok(frame("01 03 0000 000B C5CD"))
    assert not rtu.crc_ok(frame("C5CD"))     # shorter than any frame


@given(st.binary(min_size=0, max_size=300))
def test_crc_matches_a_second_implementation(data: bytes) -> None:
    # pymodbus returns the CRC with the byte sent first as its high byte
    assert rtu.crc16(data) == int.from_bytes(
        FramerRTU.compute_CRC(data).to_bytes(2, "big"), "little")


def test_the_spec_s_bounds_are_frames_two_bytes_tell_and_256_is_the_longest() -> None:
    assert rtu.frame_length(frame("01 06"), True) == 8   # two bytes name a fixed-length FC06
    assert rtu.frame_length(frame("01 10 0000 0002 F7"), True) == 256   # 247 data bytes
    assert rtu.frame_length(frame("01 03 FB"), False) == 256
    shortest = rtu.with_crc(frame("01 81"))   # address, function, CRC: the spec's minimum
    assert len(shortest) == rtu.MIN_FRAME and rtu.crc_ok(shortest)
    assert not rtu.crc_ok(shortest[:3])
