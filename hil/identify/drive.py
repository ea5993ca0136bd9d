"""The drive's identification model, as the emulated V90 turns (:mod:`drivers.models.v90`): a
speed setpoint reaches the ramp-function generator after a dead time, the generator follows it
at most at the ramp's acceleration, and the speed follows the generator as a first-order lag.

Parameters (in this order): dead time [s], time constant of the speed loop [s], ramp
acceleration [rad/s^2]."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hil.identify.signals import delayed_changes

STEP_S = 0.001
"""Integration step of the simulation [s] (the emulated drive's sub-step)."""


def simulate(theta: Sequence[float], t_sp: np.ndarray, sp: np.ndarray, t_out: np.ndarray,
             y0: float) -> np.ndarray:
    """The speed [rad/s] at the times ``t_out`` [s] for speed setpoints ``sp`` [rad/s] sent
    at ``t_sp`` [s] (both increasing), from a steady ``y0`` [rad/s]."""
    dead, tau, accel = (float(v) for v in theta)
    ev_t, ev_g = delayed_changes(t_sp, sp, dead)
    out = np.empty(len(t_out))
    n = ramp = target = y0
    t = float(t_out[0]) if len(t_out) else 0.0
    t = min(t, ev_t[0]) if ev_t else t
    k, n_ev = 0, len(ev_t)
    for i, to in enumerate(t_out.tolist()):
        while True:
            te = ev_t[k] if k < n_ev else math.inf
            stop = te if te <= to else to
            span = stop - t
            if span > 0.0 and (ramp != target or abs(n - ramp) > 1e-9):
                steps = max(1, math.ceil(span / STEP_S))
                h = span / steps
                da = accel * h
                decay = math.exp(-h / tau) if tau > 0.0 else 0.0
                for _ in range(steps):
                    if ramp < target:
                        ramp = min(target, ramp + da)
                    elif ramp > target:
                        ramp = max(target, ramp - da)
                    n = ramp + (n - ramp) * decay
            t = stop
            if te <= to:
                target = ev_g[k]
                k += 1
                continue
            break
        out[i] = n
    return out
