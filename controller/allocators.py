"""Control allocation from a declared actuator set: the controller's generalised forces (thrust
``tau_u`` [N], yaw moment ``tau_r`` [N m]) to one setpoint per actuator, and back.

The vehicle is underactuated: the law demands surge and yaw only. A sway force that an
actuator gives (a tunnel thruster's, an angled thruster's) is a side effect the plant feels
(:meth:`plant.actuator_set.ActuatorSet.forces`), not a demand.

Two allocators, one contract (:class:`Allocator`: ``setpoints(tau_u, tau_r, u)`` -> one setpoint
per actuator in declaration order, each within its limits and finite whatever the demand;
``applied(setpoints, u)`` -> the generalised forces those setpoints give, the forward map that
the law's saturation compensator sees):

- :class:`PerAxisAllocator`, for a set of one actuator along the surge axis and one pure yaw
  moment (the paper's propeller and rudder): each demand goes through its actuator's exact
  inverse, saturated at its limits, each axis on its own. This is the bench's allocation as it
  always was (:class:`controller.allocation.Allocation`), the same setpoints bit for bit.
- :class:`PrioritisedAllocator`, for any other set, over-actuated included: a constrained
  allocation in each actuator's linear effort (:mod:`plant.actuator`), solved exactly by
  :func:`controller.constrained.allocate`:

  1. yaw first: the yaw moment is met, or saturated at the nearest moment the actuators can
     give together;
  2. then surge: among the efforts that give that moment, the thrust is met, or saturated at the
     nearest one left;
  3. then least effort: among those, ``sum w_i (e_i / E_i)^2`` is smallest, with ``E_i`` the
     largest |effort| of actuator ``i`` and ``w_i`` its ``weight`` (1 by default): each
     actuator's share is in proportion to its authority at the present speed, so a rudder's
     fades as ``u^4`` towards rest and a tunnel thruster takes the yaw there.

  ``priority=("surge", "yaw")`` swaps steps 1 and 2. Yaw comes first by default because a path
  follower recovers from a thrust shortfall (it slows down) but not from a heading it cannot
  hold; with both demands reachable the order does not matter.

Why this method. The surveys (Johansen & Fossen, "Control allocation - A survey", Automatica
49(5), 2013, 1087-1103; Bodson, "Evaluation of optimization methods for control allocation",
J. Guidance, Control, and Dynamics 25(4), 2002, 703-711; Fossen, *Handbook of Marine Craft
Hydrodynamics and Motion Control*, 2011, ch. 12) set the weighted pseudo-inverse (cheap, but
blind to the limits), the redistributed pseudo-inverse (clip and re-solve: cheap, but Bodson
shows it can fail to reach demands that are attainable), direct allocation (exact on the
attainable set, but no effort objective in the interior) and quadratic programming (exact,
weighted, the standard in marine practice; Harkegard, "Efficient active set algorithms for
solving constrained least squares problems in aircraft control allocation", IEEE CDC 2002, shows
active-set solvers fit a real-time budget). Here the QP is tiny (two equalities, 2-4 bounded
efforts), so it is solved exactly in plain floats with the strict priorities made explicit
instead of approximated by large weights: the weighted pseudo-inverse when it is inside the
bounds (most ticks), else the lexicographic vertices and an active-set QP
(:mod:`controller.constrained`). Its cost is a few microseconds per tick
(benchmarks/bench_allocation.py); scipy's ``lsq_linear`` costs more per call than the whole
tick budget.

Non-finite input: a NaN or infinite demand counts as 0 in its axis (in the per-axis allocator:
that actuator's safe setpoint 0, as always); a non-finite surge speed gives every actuator its
safe setpoint (its forces at that speed are unknown); an actuator whose gain at ``u`` is not
finite (``u`` so large that ``u|u|`` overflowed), or whose whole range gives under
:data:`NEGLIGIBLE`, counts as giving nothing. Pure computation on
floats, no I/O.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence

from controller.constrained import allocate
from plant.actuator import Actuator, Forces
from plant.actuator_set import ActuatorSet

NEGLIGIBLE = 1e-9
"""An actuator whose whole force range at the present speed is below this [N, N m] counts as
giving nothing (a rudder at u = 1e-60 m/s: its column would underflow the arithmetic)."""

NEGLIGIBLE_SHARE = 1e-7
"""An actuator whose whole force range at the present speed is below this share of the largest
one's counts as giving nothing too: a rudder at u = 1e-4 m/s (4e-6 N m at full deflection
beside a propeller's 1,100 N) would otherwise be driven to its stop for a force below the
arithmetic's own rounding of the others'."""

AXES = ("surge", "yaw")
"""The generalised forces the controller demands, in the order of ``setpoints``' arguments."""


class Allocator(ABC):
    """Generalised forces -> one setpoint per actuator, and back (module docstring)."""

    actuators: ActuatorSet

    @abstractmethod
    def setpoints(self, tau_u: float, tau_r: float, u: float) -> tuple[float, ...]:
        """One setpoint per actuator (declaration order, each in its unit and within its
        limits) for thrust ``tau_u`` [N] and yaw moment ``tau_r`` [N m] at surge speed ``u``
        [m/s]."""

    def applied(self, setpoints: Sequence[float], u: float) -> Forces:
        """(X [N], Y [N], N [N m]) that ``setpoints`` (as reported) give at surge speed ``u``
        [m/s]: the forward map, summed over the actuators."""
        return self.actuators.forces(setpoints, u)

    @property
    def safe_setpoints(self) -> tuple[float, ...]:
        """Every actuator's safe setpoint (stopped, centred)."""
        return self.actuators.safe_setpoints


def _is_surge_axis(a: Actuator) -> bool:
    return a.axis == (1.0, 0.0, 0.0) and a.gain(0.0) == 1.0 and a.gain(1.0) == 1.0


def _is_yaw_axis(a: Actuator) -> bool:
    return a.axis == (0.0, 0.0, 1.0)


def is_per_axis(actuators: Sequence[Actuator]) -> bool:
    """True for a set of exactly one actuator whose force is a pure surge force of unit gain
    (a thruster on the centreline, ahead) and one that gives a pure yaw moment: the paper's."""
    return len(actuators) == 2 and (
        (_is_surge_axis(actuators[0]) and _is_yaw_axis(actuators[1]))
        or (_is_surge_axis(actuators[1]) and _is_yaw_axis(actuators[0])))


class PerAxisAllocator(Allocator):
    """The exact per-axis inverse of a decoupled set (:func:`is_per_axis`): the surge
    actuator's ``setpoint_for(tau_u, u)`` and the yaw actuator's ``setpoint_for(tau_r, u)``."""

    __slots__ = ("actuators", "surge", "yaw", "_surge_first")

    def __init__(self, actuators: Iterable[Actuator]) -> None:
        self.actuators = actuators if isinstance(actuators, ActuatorSet) else ActuatorSet(
            actuators)
        if not is_per_axis(self.actuators):
            raise ValueError("a per-axis allocation needs one actuator along the surge axis and "
                             "one giving a pure yaw moment; use PrioritisedAllocator for "
                             f"{self.actuators!r}")
        self._surge_first = _is_surge_axis(self.actuators[0])
        first, second = self.actuators[0], self.actuators[1]
        self.surge, self.yaw = (first, second) if self._surge_first else (second, first)

    def setpoints(self, tau_u: float, tau_r: float, u: float) -> tuple[float, ...]:
        """(surge setpoint, yaw setpoint) in declaration order (class docstring)."""
        s = self.surge.setpoint_for(tau_u, u)
        y = self.yaw.setpoint_for(tau_r, u)
        return (s, y) if self._surge_first else (y, s)


class PrioritisedAllocator(Allocator):
    """The constrained allocation of the module docstring over any set of actuators with
    finite effort ranges."""

    __slots__ = ("actuators", "priority", "_lo", "_hi", "_q", "_floor", "_scale", "_gains",
                 "_axes", "_inverse", "_yaw_first", "_n")

    def __init__(self, actuators: Iterable[Actuator],
                 priority: tuple[str, str] = ("yaw", "surge")) -> None:
        self.actuators = actuators if isinstance(actuators, ActuatorSet) else ActuatorSet(
            actuators)
        if sorted(priority) != sorted(AXES):
            raise ValueError(f"priority must order {AXES}, got {priority!r}")
        self.priority = tuple(priority)
        self._yaw_first = priority[0] == "yaw"
        lo, hi, q, floor, scales = [], [], [], [], []
        for a in self.actuators:
            e_lo, e_hi = a.effort_range
            if not (math.isfinite(e_lo) and math.isfinite(e_hi) and e_lo <= 0.0 <= e_hi
                    and e_lo < e_hi):
                raise ValueError(f"actuator {a.name}: a constrained allocation needs a finite "
                                 f"effort range holding 0, got [{e_lo!r}, {e_hi!r}] (give its "
                                 "setpoint limits)")
            scale = max(-e_lo, e_hi)
            lo.append(e_lo)
            hi.append(e_hi)
            q.append(a.weight / (scale * scale))
            floor.append(NEGLIGIBLE / scale)
            scales.append(scale)
        self._lo, self._hi, self._q, self._floor = lo, hi, q, floor
        self._scale = scales
        self._gains = tuple(a.gain for a in self.actuators)
        self._axes = tuple((a.axis[0], a.axis[2]) for a in self.actuators)
        self._inverse = tuple(a.setpoint_for_effort for a in self.actuators)
        self._n = len(self.actuators)

    def efforts(self, tau_u: float, tau_r: float, u: float) -> list[float] | None:
        """The allocated efforts (each actuator's ``effort_unit``), None for a non-finite
        ``u``."""
        if not math.isfinite(u):
            return None
        xs, ns, reach = [], [], []
        for gain, (ax, an), floor, scale in zip(self._gains, self._axes, self._floor,
                                                self._scale, strict=True):
            g = gain(u)
            if not floor < abs(g) < math.inf:  # no authority, or u|u| overflowed (or NaN)
                g = 0.0
            xs.append(ax * g)
            ns.append(an * g)
            reach.append(abs(g) * scale)
        least = NEGLIGIBLE_SHARE * max(reach)
        for i, r in enumerate(reach):
            if r < least:   # next to nothing beside the others (NEGLIGIBLE_SHARE)
                xs[i] = ns[i] = 0.0
        tx = tau_u if math.isfinite(tau_u) else 0.0
        tn = tau_r if math.isfinite(tau_r) else 0.0
        if self._yaw_first:
            return allocate(ns, xs, tn, tx, self._lo, self._hi, self._q)
        return allocate(xs, ns, tx, tn, self._lo, self._hi, self._q)

    def setpoints(self, tau_u: float, tau_r: float, u: float) -> tuple[float, ...]:
        """One setpoint per actuator (class and module docstrings)."""
        e = self.efforts(tau_u, tau_r, u)
        if e is None:
            return self.actuators.safe_setpoints
        return tuple([inv(x) for inv, x in zip(self._inverse, e, strict=True)])


def allocator_for(actuators: Iterable[Actuator],
                  priority: tuple[str, str] = ("yaw", "surge")) -> Allocator:
    """The allocation of a declared set: :class:`PerAxisAllocator` for the paper's kind of set
    (:func:`is_per_axis`), else :class:`PrioritisedAllocator` with ``priority``."""
    group = actuators if isinstance(actuators, ActuatorSet) else ActuatorSet(actuators)
    if is_per_axis(group):
        return PerAxisAllocator(group)
    return PrioritisedAllocator(group, priority)
