"""Identification signals: a setpoint as a function of time, inside +-``amplitude`` around
``offset``, starting and ending at ``offset`` (a lead-in of :data:`LEAD_S` lets a drive enable
before anything moves). Every signal is reproducible from its seed.

- ``steps``: a staircase of holds of ``hold_s``, each level a step from the last of a size drawn
  log-uniformly between ``small`` (default a hundredth of the amplitude) and the whole range,
  so that large steps reach the top speed and small ones show the dead band;
- ``prbs``: a pseudo-random binary sequence between +-amplitude, switching at multiples of
  ``hold_s / 4``;
- ``chirp``: a sine sweeping 0.1 -> ``f_max_hz`` (log);
- ``multisine``: a Schroeder-phased sum of sines from 0.1 to ``f_max_hz`` Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KINDS = ("steps", "prbs", "chirp", "multisine")
LEAD_S = 0.5
"""Time held at the offset at the start and at the end [s]."""


@dataclass(frozen=True)
class Signal:
    """A signal's shape; :meth:`at` gives its value [the setpoint's unit] at times [s]."""

    kind: str
    amplitude: float
    duration_s: float
    offset: float = 0.0
    hold_s: float = 0.6
    f_max_hz: float = 2.0
    small: float = 0.0
    seed: int = 1

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"signal kind {self.kind!r} is not one of {', '.join(KINDS)}")

    def at(self, t: np.ndarray | float) -> np.ndarray:
        """The setpoint at ``t`` [s from the start]: ``offset`` outside the active part."""
        t = np.asarray(t, dtype=float)
        active = self.duration_s - 2.0 * LEAD_S
        tau = t - LEAD_S
        inside = (tau >= 0.0) & (tau < active)
        return self.offset + np.where(inside, self._shape(np.clip(tau, 0.0, active), active),
                                      0.0)

    def _shape(self, tau: np.ndarray, active: float) -> np.ndarray:
        a = self.amplitude
        rng = np.random.default_rng(self.seed)
        if self.kind == "steps":
            n = max(1, math.ceil(active / self.hold_s))
            low = math.log(self.small if self.small > 0.0 else 0.01 * a)
            levels, level = [], 0.0
            for _ in range(n):
                size = math.exp(rng.uniform(low, math.log(2.0 * a)))
                sign = rng.choice((-1.0, 1.0))
                if abs(level + sign * size) > a:
                    sign = -sign
                level = float(np.clip(level + sign * size, -a, a))
                levels.append(level)
            return np.asarray(levels)[np.minimum((tau / self.hold_s).astype(int), n - 1)]
        if self.kind == "prbs":
            base = self.hold_s / 4.0
            n = max(1, math.ceil(active / base))
            bits = rng.integers(0, 2, n) * 2.0 - 1.0
            return a * bits[np.minimum((tau / base).astype(int), n - 1)]
        f0 = 0.1
        if self.kind == "chirp":
            k = math.log(self.f_max_hz / f0) / active
            return a * np.sin(2.0 * math.pi * f0 * (np.exp(k * tau) - 1.0) / k)
        freqs = np.linspace(f0, self.f_max_hz, 8)
        phases = -math.pi * np.arange(1, 9) * np.arange(0, 8) / 8
        total = np.sin(2.0 * math.pi * np.outer(tau, freqs) + phases).sum(axis=-1)
        return np.clip(a * total / 8.0 * 1.6, -a, a)


def delayed_changes(t_sp: np.ndarray, sp: np.ndarray, dead_s: float
                    ) -> tuple[list[float], list[float]]:
    """The times [s] at which a device that answers ``dead_s`` [s] late sees its setpoint
    change, and the setpoint it changes to, for setpoints ``sp`` sent at ``t_sp`` [s] (the
    first one counts as a change): the events a device model is simulated between."""
    changes = np.flatnonzero(np.diff(sp, prepend=np.nan) != 0.0)
    return (t_sp[changes] + dead_s).tolist(), sp[changes].tolist()
