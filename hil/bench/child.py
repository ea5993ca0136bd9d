"""What every bench child process (plant, controller) does first."""

from __future__ import annotations

import signal
from types import FrameType

from hil.realtime.clock import die_with_parent


def enter_child(supervisor_pid: int) -> list[int] | None:
    """Ignore Ctrl-C (the supervisor decides when the bench stops), record SIGTERM in the
    returned list (the loop polls it and ends in order), and have the kernel send SIGTERM when
    the supervisor dies. Returns None if the supervisor is already gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    terminated: list[int] = []

    def on_term(signum: int, frame: FrameType | None) -> None:
        terminated.append(signum)

    signal.signal(signal.SIGTERM, on_term)
    if not die_with_parent(signal.SIGTERM, supervisor_pid):
        return None
    return terminated
