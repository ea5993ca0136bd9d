"""Imported by the bench's fork server only, as the first of its preloaded modules
(:data:`hil.bench.child.CHILD_MODULES`), before numpy or scipy:

- the server records its signal handlers after its preloads and gives them to every child it
  forks, so ignoring Ctrl-C here makes each bench child start with SIGINT ignored, as a spawned
  child did (a Ctrl-C during a child's start-up cannot kill it; the supervisor decides when
  the bench stops);
- the BLAS libraries that numpy and scipy load read their thread counts when they load, here:
  one thread (:data:`ONE_THREAD`). A bench child runs pinned to one CPU at SCHED_FIFO, and a
  BLAS worker thread it started would inherit both: at equal priority on the same CPU the
  caller spinning for its worker and the worker never run (a run's controller hung so in
  ``expm`` once scipy was preloaded with two CPUs in view); the matrices are small anyway.

Imported anywhere else, it would make that process ignore Ctrl-C."""

from __future__ import annotations

import os
import signal

ONE_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""The thread-count variables of OpenBLAS (numpy's and scipy's wheels), OpenMP and MKL."""

signal.signal(signal.SIGINT, signal.SIG_IGN)
for variable in ONE_THREAD:
    os.environ[variable] = "1"
