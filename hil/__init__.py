"""hil: a hardware-in-the-loop bench for AUV path following.

The Python API (:mod:`hil.api`): ``hil.load``, ``hil.simulate``, ``hil.compare``,
``hil.open_run`` and the ``hil.Run`` they return. They are imported on first use (PEP 562),
so that ``import hil.errors`` in a bench process stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hil.api import Run, Ticks, compare, load, open_run, simulate

__all__ = ["Run", "Ticks", "compare", "load", "open_run", "simulate"]
_API = frozenset(__all__)


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(importlib.import_module("hil.api"), name)
    raise AttributeError(f"module 'hil' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
