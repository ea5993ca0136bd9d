"""The servo's identification model, as the emulated SM150 moves (:mod:`drivers.models.servo`),
in radians: a new goal takes effect after a dead time; the motor side's speed is
``min(v_max, sqrt(2 a |e|), k_p |e|)`` towards the goal, reached with acceleration at most
``a``, snapping onto the goal (with a gain: stopping inside the dead band); a shaft at rest
within the dead band of its goal stays put; the reported shaft follows the motor through the
play of the backlash.

Parameters (in this order): dead time [s], max speed [rad/s], acceleration [rad/s^2], position
gain [1/s], dead band [rad], backlash [rad]."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hil.identify.signals import delayed_changes

STEP_S = 0.001
"""Integration step of the simulation [s]."""


def simulate(theta: Sequence[float], t_sp: np.ndarray, sp: np.ndarray, t_out: np.ndarray,
             y0: float) -> np.ndarray:
    """The reported angle [rad] at the times ``t_out`` [s] for goals ``sp`` [rad] sent at
    ``t_sp`` [s] (both increasing), from rest at ``y0`` [rad]."""
    dead, vmax, amax, gain, band, play = (float(v) for v in theta)
    half = 0.5 * play
    ev_t, ev_g = delayed_changes(t_sp, sp, dead)
    out = np.empty(len(t_out))
    motor = shaft = y0
    vel, goal, t = 0.0, y0, float(t_out[0]) if len(t_out) else 0.0
    t = min(t, ev_t[0]) if ev_t else t
    k, n_ev = 0, len(ev_t)
    for i, to in enumerate(t_out.tolist()):
        while True:
            te = ev_t[k] if k < n_ev else math.inf
            stop = te if te <= to else to
            span = stop - t
            if span > 0.0 and not (vel == 0.0 and abs(goal - motor) <= band):
                steps = max(1, math.ceil(span / STEP_S))
                h = span / steps
                dv = amax * h
                for _ in range(steps):
                    err = goal - motor
                    if vel == 0.0 and abs(err) <= band:
                        break
                    if gain > 0.0 and abs(err) <= band:
                        vel = 0.0
                        break
                    e = abs(err)
                    w = min(vmax, math.sqrt(2.0 * amax * e), gain * e) if gain > 0.0 else \
                        min(vmax, math.sqrt(2.0 * amax * e))
                    w = w if err > 0.0 else -w
                    vel += max(-dv, min(dv, w - vel))
                    nxt = motor + vel * h
                    if (goal - nxt) * err <= 0.0:
                        motor, vel = goal, 0.0
                        break
                    motor = nxt
                if motor - shaft > half:
                    shaft = motor - half
                elif shaft - motor > half:
                    shaft = motor + half
            t = stop
            if te <= to:
                goal = ev_g[k]
                k += 1
                continue
            break
        out[i] = shaft
    return out
