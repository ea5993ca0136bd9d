"""The emulator's process (``python -m drivers.emulator_main FD``, started by
:class:`drivers.emulation.EmulatorProcess`): FD is its end of a socket pair, on which it
receives the parent's ``sys.path``, then the model, device name and options to build, and then
serves (:func:`drivers.emulation.serve`)."""

from __future__ import annotations

import sys
from multiprocessing.connection import Connection

from drivers.emulation import serve


def main(argv: list[str]) -> None:
    """Serve the emulator the parent asks for on the connection whose descriptor is
    ``argv[0]``; returns when it is told to stop or the parent goes away."""
    conn = Connection(int(argv[0]))
    try:
        path = conn.recv()
    except (EOFError, OSError):
        return   # the parent went away before it said what to build
    sys.path[:] = path   # before anything of the parent's (the options' classes) is unpickled
    try:
        model, name, options = conn.recv()
    except (EOFError, OSError):
        return
    serve(model, name, options, conn)


if __name__ == "__main__":
    main(sys.argv[1:])
