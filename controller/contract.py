"""The controller contract: what a path-following law is given, what it returns each tick.

A controller is a class (docs/controllers.md) with

- ``name: ClassVar[str]``: a short identifier, the key of its options section
  ``controller.<name>`` and its label in comparisons;
- ``Options: ClassVar[type]``: a frozen dataclass of its tunable options, declared with field
  metadata (doc, unit, min/max/choices) like every config section, built from the YAML by the
  same validator;
- ``diagnostics: ClassVar[tuple[Diagnostic, ...]]``: extra per-tick floats it wants recorded,
  each an attribute of its output object, recorded as a column after the standard ones;
- ``__init__(self, options, setup)``: ``options`` an instance of ``Options``, ``setup`` a
  :class:`ControllerSetup` (believed vehicle parameters, path, input limits, tick dt, the
  scenario's guidance settings);
- ``reset(t0, state, w0)`` and ``step(t, state) -> output``: the output is a
  :class:`controller.base.ControlOutput` (or a subclass carrying the diagnostics), owned by the
  controller and overwritten in place each tick.

Nothing else of a controller is read by the simulation, the bench or the recorder.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from operator import attrgetter
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple, Protocol

if TYPE_CHECKING:  # types only: hil.tick imports this module in every bench process
    from controller.base import ControlOutput
    from plant.params import InputLimits, State, VehicleParams
    from plant.paths import Path


class Diagnostic(NamedTuple):
    """One extra recorded float: the output attribute ``name``, its SI ``unit`` and a
    one-line ``doc``."""

    name: str
    unit: str
    doc: str


@dataclass(frozen=True)
class ControllerSetup:
    """What every controller is built with, besides its own options.

    ``params``: the vehicle parameters the controller believes (the plant's, scaled by
    ``controller.model_error``); ``path``: the desired path; ``limits``: the saturation limits
    of the generalised inputs; ``dt`` [s]: the tick; ``u_d`` [m/s]: desired surge speed;
    ``lookahead_m`` [m]: LOS look-ahead distance; ``clip_inputs``: the scenario asks that the
    applied inputs stay inside ``limits`` even for a law that would not saturate them
    (``controller.saturate_baselines``).
    """

    params: VehicleParams
    path: Path
    limits: InputLimits
    dt: float
    u_d: float = 1.0
    lookahead_m: float = 3.0
    clip_inputs: bool = False


class Controller(Protocol):
    """A discrete-time path-following controller run every ``setup.dt`` seconds."""

    name: ClassVar[str]
    Options: ClassVar[type]
    diagnostics: ClassVar[tuple[Diagnostic, ...]]

    def reset(self, t0: float, state: State, w0: float = 0.0) -> None:
        """Initialise internal states at time ``t0`` [s] with the virtual target at path
        parameter ``w0`` [m]; ``step`` calls it with ``w0 = 0`` if it was never called."""
        ...

    def step(self, t: float, state: State) -> ControlOutput:
        """This tick's inputs from the measured ``state`` at time ``t`` [s]; returns the
        controller's output object, updated in place."""
        ...


ControllerFactory = Callable[[Any, ControllerSetup], Controller]
"""A controller class, seen as what builds one from (options, setup)."""


def diagnostic_getter(names: tuple[str, ...]) -> Callable[[object], tuple[float, ...]]:
    """A function returning the attributes ``names`` of an output as a tuple (attrgetter: one
    C call per tick)."""
    if not names:
        return lambda _out: ()
    if len(names) == 1:
        get_one = attrgetter(names[0])
        return lambda out: (get_one(out),)
    getter: Callable[[object], tuple[float, ...]] = attrgetter(*names)
    return getter
