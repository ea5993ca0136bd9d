"""Imported by the bench's fork server only, as the first of its preloaded modules
(:data:`hil.bench.child.CHILD_MODULES`): the server records its signal handlers after its
preloads and gives them to every child it forks, so ignoring Ctrl-C here makes each bench
child start with SIGINT ignored, as a spawned child did (a Ctrl-C during a child's start-up
cannot kill it; the supervisor decides when the bench stops). Imported anywhere else, it
would make that process ignore Ctrl-C."""

from __future__ import annotations

import signal

signal.signal(signal.SIGINT, signal.SIG_IGN)
