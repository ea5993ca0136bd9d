"""The faster-than-real-time simulation of a :class:`hil.config.scenario.Scenario` (no file I/O).

``simulate`` builds plant, path, disturbance and controller, then runs
``n = round(duration_s * rate_hz)`` ticks: at each tick t_k = k dt the controller reads the exact
state, the disturbance is evaluated at (t_k, u, v, r), the tick is recorded, and the plant is
advanced by one RK4 step of dt with the applied inputs and disturbance held.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from operator import attrgetter
from typing import Protocol

import numpy as np

from controller import build_controller
from controller.base import ControlOutput
from controller.metrics import MetricValue, compute_metrics
from hil.config.scenario import Scenario
from plant.disturbances import Disturbance3, build_disturbance
from plant.model import Coefficients, rk4_step
from plant.params import State
from plant.paths import build_path

_OUT_A = ("w", "w_dot", "x_F", "y_F", "psi_F", "kappa", "x_e", "y_e", "psi_e", "e_psi", "psi_d",
          "beta", "u_d", "r_d", "r_d_dot", "tau_u_cmd", "tau_r_cmd", "tau_u", "tau_r")
_OUT_B = ("d_u_hat", "d_v_hat", "d_r_hat", "beta_c", "beta_c_dot", "r_c", "r_c_dot", "chi_u",
          "chi_r")

TICK_COLUMNS: tuple[str, ...] = (
    ("tick", "t", "x", "y", "psi", "u", "v", "r") + _OUT_A + ("d_u", "d_v", "d_r") + _OUT_B)
"""Ordered column names of one tick row (see :data:`COLUMN_UNITS`)."""

COLUMN_UNITS: dict[str, str] = {
    "tick": "1", "t": "s", "x": "m", "y": "m", "psi": "rad", "u": "m/s", "v": "m/s",
    "r": "rad/s", "w": "m", "w_dot": "m/s", "x_F": "m", "y_F": "m", "psi_F": "rad",
    "kappa": "1/m", "x_e": "m", "y_e": "m", "psi_e": "rad", "e_psi": "rad", "psi_d": "rad",
    "beta": "rad", "u_d": "m/s", "r_d": "rad/s", "r_d_dot": "rad/s^2", "tau_u_cmd": "N",
    "tau_r_cmd": "N m", "tau_u": "N", "tau_r": "N m", "d_u": "m/s^2", "d_v": "m/s^2",
    "d_r": "rad/s^2", "d_u_hat": "m/s^2", "d_v_hat": "m/s^2", "d_r_hat": "rad/s^2",
    "beta_c": "rad", "beta_c_dot": "rad/s", "r_c": "rad/s", "r_c_dot": "rad/s^2",
    "chi_u": "m/s", "chi_r": "rad/s",
}
"""SI unit of each column of :data:`TICK_COLUMNS` (psi_e = psi - psi_d, e_psi = psi - psi_F)."""

_get_a = attrgetter(*_OUT_A)
_get_b = attrgetter(*_OUT_B)


def tick_row(tick: int, t: float, state: State, out: ControlOutput,
             d: Disturbance3) -> tuple[float, ...]:
    """One tick as floats in :data:`TICK_COLUMNS` order."""
    return (float(tick), t, *state, *_get_a(out), *d, *_get_b(out))


class Recorder(Protocol):
    """Receives every tick of a run (e.g. a CSV writer calling :func:`tick_row`)."""

    def record(self, tick: int, t: float, state: State, out: ControlOutput,
               d: Disturbance3) -> None:
        """Store tick ``tick`` at time ``t`` [s]; ``out`` is reused, copy what you keep."""
        ...


@dataclass
class SimResult:
    """The recorded series of a run (``data[k]`` is tick k in :data:`TICK_COLUMNS` order) and
    its metrics. ``status`` is ``"ok"`` or ``"diverged"`` (then ``data`` stops at the last
    finite tick)."""

    scenario: Scenario
    data: np.ndarray
    metrics: dict[str, MetricValue]
    status: str = "ok"
    elapsed_s: float = 0.0
    columns: tuple[str, ...] = field(default=TICK_COLUMNS)

    def __getitem__(self, name: str) -> np.ndarray:
        """The series of column ``name`` (a view)."""
        return self.data[:, self.columns.index(name)]

    @property
    def ticks(self) -> int:
        """Number of recorded ticks."""
        return int(self.data.shape[0])


def simulate(scenario: Scenario, recorder: Recorder | None = None,
             progress: Callable[[float], None] | None = None) -> SimResult:
    """Run ``scenario`` faster than real time; call ``recorder.record`` every tick and
    ``progress(fraction)`` at most ~100 times."""
    spec = scenario.controller
    dt = 1.0 / spec.rate_hz
    n = int(round(scenario.duration_s * spec.rate_hz))
    coeffs = Coefficients(scenario.plant.vehicle)
    path = build_path(scenario.path)
    disturbance = build_disturbance(scenario.plant.disturbance)
    controller = build_controller(spec, scenario.plant.vehicle, path, scenario.limits, dt)
    initial = scenario.plant.initial
    state: State = initial.state()
    controller.reset(0.0, state, initial.w0)

    data = np.empty((n, len(TICK_COLUMNS)))
    pack_into = struct.Struct(f"{len(TICK_COLUMNS)}d").pack_into  # ~3x faster than data[k] = row
    row_bytes = 8 * len(TICK_COLUMNS)
    raw = data.data.cast("B")  # the array's own bytes, C order
    every = max(1, n // 100)
    ticks = n
    started = time.perf_counter()
    for k in range(n):
        t = k * dt
        try:
            out = controller.step(t, state)
            d = disturbance(t, state[3], state[4], state[5])
        except (ArithmeticError, ValueError):  # math domain/overflow: the state blew up
            ticks = k
            break
        pack_into(raw, k * row_bytes, k, t, *state, *_get_a(out), *d, *_get_b(out))
        if recorder is not None:
            recorder.record(k, t, state, out, d)
        try:
            state = rk4_step(coeffs, state, out.tau_u, out.tau_r, d, dt)
        except (ArithmeticError, ValueError):
            ticks = k + 1
            break
        if k % every == 0:
            if not all(map(math.isfinite, state)):
                ticks = k + 1
                break
            if progress is not None:
                progress(k / n)
    elapsed = time.perf_counter() - started
    status = "ok" if ticks == n else "diverged"
    data = data[:ticks]
    if progress is not None:
        progress(1.0)
    result = SimResult(scenario, data, {}, status, elapsed)
    window = (scenario.metrics.window_start_s, scenario.metrics.window_end_s)
    result.metrics = {"controller": spec.name, "status": status, "ticks": result.ticks,
                      "duration_s": result.ticks * dt, "rate_hz": spec.rate_hz,
                      **compute_metrics(result, scenario.limits, window, dt)}
    return result
