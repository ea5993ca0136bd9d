"""The Feetech serial-bus servo protocol (FT-SCS / SMS) as a pure codec: bytes in, bytes out.

Frame: ``FF FF ID LEN CODE P1..Pn CHK`` with ``LEN = n + 2`` and
``CHK = ~(ID + LEN + CODE + sum(P)) & 0xFF``. CODE is the instruction in a request and the
servo's error byte in a status reply. Words are little-endian on SMS/STS servos and big-endian
on SCS servos (``ByteOrder``, applied by :class:`drivers.feetech.memory.Register`); signed
registers use sign-magnitude (bit 15 for position and speed, bit 10 for load, bit 11 for the
position offset).

:class:`StreamDecoder` finds frames in a byte stream and resynchronises after noise: it skips
bytes until a plausible header whose checksum holds.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from typing import Literal

from drivers.errors import ProtocolError

ByteOrder = Literal["little", "big"]

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_ID = 0xFD
"""Highest unicast id a frame may carry (0xFE is broadcast, 0xFF cannot follow a header)."""
MAX_LENGTH = 250
"""Longest LEN byte accepted (the vendor SDK's RXPACKET_MAX_LEN)."""
FRAME_OVERHEAD = 6
"""Bytes of a frame besides its parameters: header (2), id, length, code, checksum."""


class Instruction(IntEnum):
    """Instruction codes of a request frame."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    RESTART = 0x08
    RESET = 0x0A
    CALIBRATE = 0x0B
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83


class ServoError(IntFlag):
    """Bits of the error byte of a status reply."""

    VOLTAGE = 1
    ANGLE_SENSOR = 2
    OVERHEAT = 4
    OVERCURRENT = 8
    OVERLOAD = 32


class ChecksumError(ProtocolError):
    """A frame's checksum byte does not match its content."""

    kind = "checksum"


class FrameError(ProtocolError):
    """Bytes that are not a frame: no header, impossible length or id, truncated."""

    kind = "frame"


class WrongIdError(ProtocolError):
    """A valid reply came from another id than the one asked (duplicate ids on the bus)."""

    kind = "wrong_id"


@dataclass(frozen=True, slots=True)
class Packet:
    """One decoded frame: ``code`` is the instruction (request) or error byte (status)."""

    id: int
    code: int
    params: bytes

    @property
    def error(self) -> ServoError:
        """The error bits, for a status reply."""
        return ServoError(self.code & 0x3F)

    def encode(self) -> bytes:
        """The frame on the wire."""
        return encode_packet(self.id, self.code, self.params)


def checksum(body: bytes | bytearray | memoryview) -> int:
    """The checksum of ``ID LEN CODE P...`` (the frame without header and checksum)."""
    return ~sum(body) & 0xFF


def encode_packet(servo_id: int, code: int, params: bytes | Sequence[int] = b"") -> bytes:
    """Frame ``params`` under ``servo_id`` with instruction or error byte ``code``."""
    if not 0 <= servo_id <= BROADCAST_ID:
        raise ValueError(f"servo id must be 0..{BROADCAST_ID}, got {servo_id}")
    if len(params) + 2 > MAX_LENGTH:
        raise ValueError(f"too many parameters for one frame: {len(params)}")
    body = bytes((servo_id, len(params) + 2, code)) + bytes(params)
    return HEADER + body + bytes((checksum(body),))


def decode_packet(frame: bytes | bytearray) -> Packet:
    """Decode exactly one frame; raises :class:`FrameError` or :class:`ChecksumError`."""
    if len(frame) < FRAME_OVERHEAD or frame[:2] != HEADER:
        raise FrameError(f"not a frame: {bytes(frame[:8]).hex(' ')}")
    servo_id, length = frame[2], frame[3]
    if servo_id > BROADCAST_ID or not 2 <= length <= MAX_LENGTH:
        raise FrameError(f"impossible id {servo_id} or length {length}")
    if len(frame) != length + 4:
        raise FrameError(f"frame of {len(frame)} bytes but LEN says {length + 4}")
    if checksum(frame[2:-1]) != frame[-1]:
        raise ChecksumError(f"checksum {frame[-1]:#04x}, expected {checksum(frame[2:-1]):#04x}")
    return Packet(servo_id, frame[4], bytes(frame[5:-1]))


class StreamDecoder:
    """Frames from a byte stream, resynchronising after noise, truncation or bad checksums.

    ``feed`` never raises and never waits: it returns the complete valid frames found so far
    and keeps an incomplete tail. A bad frame costs one byte (the search restarts one byte
    after its header), so a valid frame hidden behind noise is still found. A false header
    can pass its checksum by chance (1 in 256) and so swallow the frame behind it: when a
    header lies inside or at the end of a frame found, the search goes on from there, so such
    noise adds a spurious frame but never hides a real one. ``skipped`` and
    ``bad_checksums`` count what was discarded.
    """

    __slots__ = ("_buf", "skipped", "bad_checksums", "max_buffer")

    def __init__(self, max_buffer: int = 4096) -> None:
        self._buf = bytearray()
        self.skipped = 0
        self.bad_checksums = 0
        self.max_buffer = max_buffer

    @property
    def pending(self) -> int:
        """Bytes held waiting for the rest of a frame."""
        return len(self._buf)

    def clear(self) -> None:
        """Forget buffered bytes (after a flush of the port)."""
        self._buf.clear()

    def feed(self, data: bytes | bytearray) -> list[Packet]:
        """Add received bytes; return every complete valid frame now available, in order."""
        buf = self._buf
        buf += data
        out: list[Packet] = []
        start = covered = 0  # bytes before ``covered`` belong to a frame already returned
        while True:
            head = buf.find(HEADER, start)
            if head < 0:
                keep = len(buf) - 1 if buf.endswith(b"\xff") else len(buf)
                self.skipped += max(0, keep - max(start, covered))
                start = max(start, keep)
                break
            self.skipped += max(0, head - max(start, covered))
            start = head
            end, verdict = _frame_at(buf, head)
            if verdict == "ok":
                out.append(Packet(buf[head + 2], buf[head + 4], bytes(buf[head + 5:end - 1])))
                inner = buf.find(HEADER, head + 1, end + 1)
                start, covered = (inner, end) if inner >= 0 else (end, end)
                continue
            if verdict != "incomplete":
                self.bad_checksums += verdict == "checksum"
                self.skipped += head >= covered
                start = head + 1
                continue
            # incomplete: a later complete frame means this header was noise
            later = self._complete_frame_after(buf, head + 1)
            if later < 0:
                break
            self.skipped += max(0, later - max(head, covered))
            start = later
        del buf[:start]
        if len(buf) > self.max_buffer:  # a runaway tail of noise
            self.skipped += len(buf) - self.max_buffer
            del buf[: len(buf) - self.max_buffer]
        return out

    def _complete_frame_after(self, buf: bytearray, pos: int) -> int:
        """Index of the first header at or after ``pos`` starting a complete valid frame."""
        while True:
            head = buf.find(HEADER, pos)
            if head < 0:
                return -1
            _, verdict = _frame_at(buf, head)
            if verdict == "ok":
                return head
            pos = head + 1


def _frame_at(buf: bytearray, head: int) -> tuple[int, str]:
    """Judge the frame whose header is at ``head``: (end, verdict), verdict one of ``ok``,
    ``bad`` (impossible id or length), ``checksum`` or ``incomplete``."""
    if len(buf) < head + 4:
        return 0, "incomplete"
    servo_id, length = buf[head + 2], buf[head + 3]
    if servo_id > BROADCAST_ID or not 2 <= length <= MAX_LENGTH:
        return 0, "bad"
    end = head + 4 + length
    if len(buf) < end:
        return end, "incomplete"
    if checksum(buf[head + 2:end - 1]) != buf[end - 1]:
        return end, "checksum"
    return end, "ok"


# -- words ------------------------------------------------------------------------------------

def to_sign_magnitude(value: int, sign_bit: int) -> int:
    """Encode a signed integer as sign-magnitude with the sign in ``sign_bit``."""
    magnitude = -value if value < 0 else value
    if magnitude >= 1 << sign_bit:
        raise ValueError(f"{value} does not fit a sign-magnitude field with sign bit {sign_bit}")
    return magnitude | (1 << sign_bit) if value < 0 else magnitude


def from_sign_magnitude(raw: int, sign_bit: int) -> int:
    """Decode a sign-magnitude field whose sign is ``sign_bit``."""
    magnitude = raw & ((1 << sign_bit) - 1)
    return -magnitude if raw & (1 << sign_bit) else magnitude


# -- requests ---------------------------------------------------------------------------------

def ping(servo_id: int) -> bytes:
    """PING: the servo answers with an empty status (also to broadcast)."""
    return encode_packet(servo_id, Instruction.PING)


def read(servo_id: int, address: int, count: int) -> bytes:
    """READ ``count`` bytes from ``address``."""
    return encode_packet(servo_id, Instruction.READ, (address, count))


def write(servo_id: int, address: int, data: bytes | Sequence[int]) -> bytes:
    """WRITE ``data`` from ``address`` (applied at once)."""
    return encode_packet(servo_id, Instruction.WRITE, bytes((address,)) + bytes(data))


def reg_write(servo_id: int, address: int, data: bytes | Sequence[int]) -> bytes:
    """REG WRITE: hold ``data`` until an ACTION."""
    return encode_packet(servo_id, Instruction.REG_WRITE, bytes((address,)) + bytes(data))


def action(servo_id: int = BROADCAST_ID) -> bytes:
    """ACTION: apply the held REG WRITE (usually broadcast)."""
    return encode_packet(servo_id, Instruction.ACTION)


def reset(servo_id: int) -> bytes:
    """RESET (0x0A)."""
    return encode_packet(servo_id, Instruction.RESET)


def factory_reset(servo_id: int) -> bytes:
    """FACTORY RESET (0x06): EEPROM back to factory values."""
    return encode_packet(servo_id, Instruction.FACTORY_RESET)


def restart(servo_id: int) -> bytes:
    """RESTART (0x08): as after power-up."""
    return encode_packet(servo_id, Instruction.RESTART)


def sync_read(address: int, count: int, ids: Iterable[int]) -> bytes:
    """SYNC READ (broadcast): each listed servo answers ``count`` bytes from ``address``."""
    return encode_packet(BROADCAST_ID, Instruction.SYNC_READ, bytes((address, count, *ids)))


def sync_write(address: int, data_by_id: Mapping[int, bytes]) -> bytes:
    """SYNC WRITE (broadcast, never answered): each servo takes its own bytes at ``address``."""
    sizes = {len(d) for d in data_by_id.values()}
    if len(sizes) != 1:
        raise ValueError("sync write needs the same number of bytes for every id")
    size = sizes.pop()
    params = bytearray((address, size))
    for servo_id, data in data_by_id.items():
        params.append(servo_id)
        params += data
    return encode_packet(BROADCAST_ID, Instruction.SYNC_WRITE, params)


def status(servo_id: int, error: int = 0, params: bytes = b"") -> bytes:
    """A status reply (what the servo sends)."""
    return encode_packet(servo_id, error, params)


def parse_sync_write(params: bytes) -> tuple[int, dict[int, bytes]]:
    """Split SYNC WRITE parameters into (address, {id: data}); FrameError if inconsistent."""
    if len(params) < 2:
        raise FrameError("sync write without address and size")
    address, size = params[0], params[1]
    body = params[2:]
    if size == 0 or len(body) % (size + 1):
        raise FrameError(f"sync write body of {len(body)} bytes is not a multiple of {size + 1}")
    step = size + 1
    return address, {body[i]: bytes(body[i + 1:i + step]) for i in range(0, len(body), step)}
