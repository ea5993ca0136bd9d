"""The navigation sensors: what the controller measures of the vehicle state.

Per channel (x, y, psi, u, v, r) a zero-mean Gaussian noise of the configured standard
deviation [m, m, rad, m/s, m/s, rad/s], a measurement delay, and an update rate that may be
lower than the control rate: at each sensor update (every ``round(rate_hz_control / rate_hz)``
control ticks, from tick 0) the sensor samples the true state of ``delay_s`` earlier (the
initial state before that) plus fresh noise, and holds that sample until its next update.
Seeded: the same spec and the same true states give the same measurements. Pure computation.

A simulation samples at every control tick; the bench's plant process at every plant step
(``bench.plant_rate_hz``), so there ``delay_s`` and ``rate_hz`` are rounded to plant steps.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from plant.params import State
from plant.params import documented as _f

CHANNELS = ("x", "y", "psi", "u", "v", "r")
"""The measured channels, in :data:`plant.params.State` order."""

MEASURED = tuple(f"{name}_meas" for name in CHANNELS)
"""Names of the measured state's fields beside the true ones (same units)."""

_BLOCK = 256
"""Noise rows drawn at once: one numpy call per block, plain floats per tick. A refill costs
~70 us here (4096 rows took 1.2 ms, half of the bench plant's 2 ms step); the stream of draws
is the same whatever the block."""


@dataclass(frozen=True)
class SensorSpec:
    """Noise, delay and update rate of the navigation sensors (all zero: exact and instant)."""

    noise_x_m: float = _f(0.0, "standard deviation of the noise on x", "m", min=0.0)
    noise_y_m: float = _f(0.0, "standard deviation of the noise on y", "m", min=0.0)
    noise_psi_rad: float = _f(0.0, "standard deviation of the noise on psi", "rad", min=0.0)
    noise_u_m_s: float = _f(0.0, "standard deviation of the noise on u", "m/s", min=0.0)
    noise_v_m_s: float = _f(0.0, "standard deviation of the noise on v", "m/s", min=0.0)
    noise_r_rad_s: float = _f(0.0, "standard deviation of the noise on r", "rad/s", min=0.0)
    delay_s: float = _f(0.0, "measurement delay (rounded to whole control ticks; on the bench "
                        "to plant steps)", "s", min=0.0, max=10.0)
    rate_hz: float = _f(0.0, "sensor update rate (0: every control tick; rounded to a whole "
                        "number of control ticks; on the bench of plant steps)", "Hz", min=0.0)
    seed: int = field(default=0, metadata={
        "doc": "seed of the noise (a campaign sets it per point)", "unit": "", "min": 0})

    @property
    def sigmas(self) -> tuple[float, ...]:
        """The noise standard deviations in :data:`CHANNELS` order."""
        return (self.noise_x_m, self.noise_y_m, self.noise_psi_rad, self.noise_u_m_s,
                self.noise_v_m_s, self.noise_r_rad_s)

    @property
    def exact(self) -> bool:
        """Whether the sensors measure the true state at every tick (nothing to model)."""
        return not any(self.sigmas) and self.delay_s == 0.0 and self.rate_hz == 0.0


class Sensors:
    """The sensors of :class:`SensorSpec` sampled by a loop ticking every ``dt`` [s]."""

    def __init__(self, spec: SensorSpec, dt: float, initial: State) -> None:
        self.spec = spec
        self.delay_ticks = int(round(spec.delay_s / dt))
        self.period_ticks = max(1, int(round(1.0 / (spec.rate_hz * dt)))) if spec.rate_hz else 1
        self._sigmas = np.array(spec.sigmas)
        self._noisy = bool(np.any(self._sigmas))
        self._rng = np.random.default_rng(spec.seed)
        self._noise: list[list[float]] = []
        self._next = 0
        self._history: deque[State] = deque([initial] * (self.delay_ticks + 1),
                                            maxlen=self.delay_ticks + 1)
        self._held: State = initial

    def _noise_row(self) -> list[float]:
        if self._next >= len(self._noise):
            self._noise = (self._rng.standard_normal((_BLOCK, 6)) * self._sigmas).tolist()
            self._next = 0
        row = self._noise[self._next]
        self._next += 1
        return row

    def measure(self, tick: int, state: State) -> State:
        """The measurement the controller reads at control tick ``tick`` (from 0, one call per
        tick, in order) when the true state is ``state``."""
        history = self._history
        history.append(state)
        if tick % self.period_ticks == 0:
            sample = history[0]
            if self._noisy:
                n = self._noise_row()
                sample = (sample[0] + n[0], sample[1] + n[1], sample[2] + n[2],
                          sample[3] + n[3], sample[4] + n[4], sample[5] + n[5])
            self._held = sample
        return self._held
