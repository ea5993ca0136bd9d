"""Path-following controllers: the paper's (``proposed``) and its two baselines, and the
contract every controller keeps (:mod:`controller.contract`).

Pure computation. Which class a config's ``controller.name`` means (entry points, import
paths) and building it is :mod:`hil.controllers`.
"""

from __future__ import annotations

from controller.base import ControlOutput
from controller.contract import Controller, ControllerSetup, Diagnostic
from controller.spec import ControllerSpec

__all__ = ["ControlOutput", "Controller", "ControllerSetup", "ControllerSpec", "Diagnostic"]
