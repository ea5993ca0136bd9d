"""Wire time of serial lines: what the frames of one tick cost at a baud rate, and the check
that a control rate fits (``hil check`` and ``hil run`` before anything starts). No I/O.

A device on a serial line describes its tick with :class:`LineUse` (the bytes of each frame
it sends and receives, and the device's turnaround); :func:`check_lines` sums every device on
the same line and refuses a control rate whose period the line cannot carry, saying the baud
rate it would need.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from drivers.errors import ConfigError

STANDARD_BAUDS = (9600, 19200, 38400, 57600, 76800, 115200, 128000, 187500, 230400, 250000,
                  460800, 500000, 921600, 1000000)


@dataclass(frozen=True)
class LineUse:
    """One device's share of a serial line in one tick.

    ``frames``: the byte count of every frame on the wire in one exchange, both directions;
    ``gap_chars``: the silence the protocol needs between frames [characters] (Modbus RTU:
    3.5); ``turnaround_s``: the device's response delay per request [s]."""

    line: str
    device: str
    baud: int
    bits_per_char: int
    frames: tuple[int, ...]
    requests: int
    gap_chars: float = 0.0
    turnaround_s: float = 0.0

    def bytes_per_tick(self) -> int:
        return sum(self.frames)

    def chars_per_tick(self) -> float:
        """Characters on the wire per tick, frames plus the gaps between them."""
        return self.bytes_per_tick() + self.gap_chars * len(self.frames)

    def seconds(self, baud: int | None = None) -> float:
        """Wire time of one tick's exchange at ``baud`` (default: the configured one) [s]."""
        baud = baud or self.baud
        return (self.chars_per_tick() * self.bits_per_char / baud
                + self.requests * self.turnaround_s)


@runtime_checkable
class SerialLineUser(Protocol):
    """A driver that can say what it puts on its serial line per tick (None: not serial)."""

    def line_use(self) -> LineUse | None: ...


def line_seconds(uses: Iterable[LineUse], baud: int | None = None) -> float:
    """Wire time of one tick of all ``uses`` (devices of one line) [s]."""
    return sum(u.seconds(baud) for u in uses)


def needed_baud(uses: list[LineUse], period_s: float) -> int | None:
    """The lowest standard baud rate at which ``uses`` fit ``period_s``, or None."""
    for baud in STANDARD_BAUDS:
        if line_seconds(uses, baud) <= period_s:
            return baud
    return None


def check_lines(uses: Iterable[LineUse], rate_hz: float, key: str = "controller.rate_hz"
                ) -> list[str]:
    """Group ``uses`` by line and refuse a rate whose tick a line cannot carry (ConfigError
    on ``key``, naming the line, its devices, the time and the baud it would need); returns
    one summary line per serial line."""
    period = 1.0 / rate_hz
    lines: dict[str, list[LineUse]] = {}
    for use in uses:
        lines.setdefault(use.line, []).append(use)
    summary = []
    for line, group in lines.items():
        seconds = line_seconds(group)
        names = " and ".join(u.device for u in group)
        verb = "need" if len(group) > 1 else "needs"
        bauds = sorted({u.baud for u in group})
        if len(bauds) > 1:
            raise ConfigError(f"devices.{group[1].device}.url",
                              f"the baud rate of the other devices on {line} ({bauds[0]})",
                              bauds[1])
        if seconds > period:
            need = needed_baud(group, period)
            fix = (f"{need} baud would carry it" if need is not None else
                   f"no baud rate up to {STANDARD_BAUDS[-1]} carries it: lower the rate to "
                   f"{math.floor(1.0 / seconds)} Hz or move a device to another line")
            raise ConfigError(key, f"a rate whose tick of {period * 1e3:.2f} ms the serial line "
                              f"{line} can carry: {names} {verb} {seconds * 1e3:.2f} ms of wire "
                              f"time per tick at {bauds[0]} baud ({fix})", rate_hz)
        summary.append(f"line {line}: {names}, {seconds * 1e3:.2f} ms of wire time per tick "
                       f"at {bauds[0]} baud ({seconds / period:.0%} of the "
                       f"{period * 1e3:.2f} ms tick)")
    return summary
