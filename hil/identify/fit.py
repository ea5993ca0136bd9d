"""Fit a model kind to a recording with :func:`scipy.optimize.least_squares` (bounded
trust-region reflective, finite-difference Jacobian): on the first part of the record
(``estimation``), validated on the rest, the whole record simulated from its first sample so
that the validation part starts in the state the estimation part left.

The fit figure is MATLAB ``compare``'s NRMSE fit, ``100 (1 - |y - yhat| / |y - mean(y)|)`` [%];
each parameter's standard deviation is from the Jacobian at the optimum,
``cov = s^2 (J^T J)^-1`` with ``s^2`` the residual variance (the pseudo-inverse when a
parameter is not identifiable: its deviation is then large)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from hil.errors import ConfigError
from hil.identify.kinds import ModelKind

MIN_SAMPLES = 100
MIN_DURATION_S = 2.0
MIN_CHANGES = 4
"""A recording shorter, with fewer samples or fewer setpoint changes cannot be identified."""
MAX_FIT_SAMPLES = 5000
"""The fit compares the model with at most this many feedback samples of the estimation part
(evenly taken; every setpoint change is still simulated): a 1 kHz record costs no more
simulation outputs than a 200 Hz one of the same length."""
GRID = 11
"""Points of the grid along each scanned parameter (dead time: 0 to 1.5 times its first guess;
the others: a third to three times theirs, geometrically)."""
STARTS = 3
"""How many of the grid's best points the least-squares fit starts from (the lowest cost
wins): the dead time and the acceleration trade, each start may end in another minimum."""


@dataclass(frozen=True)
class Recording:
    """One device's setpoint and feedback: the setpoint ``sp`` sent at ``t_sp`` [s], the
    feedback ``y`` read at ``t_y`` [s] (both in the signal's unit)."""

    t_sp: np.ndarray
    sp: np.ndarray
    t_y: np.ndarray
    y: np.ndarray

    def part(self, start: int, end: int) -> Recording:
        return Recording(self.t_sp[start:end], self.sp[start:end], self.t_y[start:end],
                         self.y[start:end])


@dataclass(frozen=True)
class Fit:
    """The result: each parameter's value and standard deviation (in the kind's order), the
    modelled feedback over the whole record, the sample where validation starts and the two
    fits [%]."""

    kind: ModelKind
    values: dict[str, float]
    std: dict[str, float]
    y_model: np.ndarray
    split: int
    estimation_fit: float
    validation_fit: float
    evaluations: int
    """Simulations the least-squares fits ran (the grid's not counted)."""


def nrmse_fit(y: np.ndarray, y_model: np.ndarray) -> float:
    """MATLAB ``compare``'s fit [%]: 100 (1 - ||y - yhat|| / ||y - mean(y)||)."""
    spread = float(np.linalg.norm(y - np.mean(y)))
    if spread == 0.0:
        return float("-inf")
    return 100.0 * (1.0 - float(np.linalg.norm(y - y_model)) / spread)


def check_excitation(rec: Recording, device: str, unit: str) -> None:
    """ConfigError naming ``device`` when the recording cannot identify anything, saying what
    excitation is missing: too short, too few setpoint changes, a feedback that never
    moved."""
    n, span = len(rec.y), float(rec.t_y[-1] - rec.t_y[0]) if len(rec.y) else 0.0
    if n < MIN_SAMPLES or span < MIN_DURATION_S:
        raise ConfigError(f"--device {device}", f"a recording of at least {MIN_DURATION_S:g} s "
                          f"and {MIN_SAMPLES} exchanges to identify (this one has {n} over "
                          f"{span:.2f} s: excite it longer, hil excite --duration)")
    changes = int(np.count_nonzero(np.diff(rec.sp)))
    spread = float(np.ptp(rec.y))
    if changes < MIN_CHANGES or spread <= 0.0:
        raise ConfigError(f"--device {device}", f"a recording whose setpoint changes at least "
                          f"{MIN_CHANGES} times and moves the feedback (this one changes "
                          f"{changes} times and the feedback spans {spread:.3g} {unit}: excite "
                          f"it with steps or prbs of a larger amplitude, hil excite --signal "
                          f"steps)")


def identify(kind: ModelKind, rec: Recording, estimation: float = 0.5) -> Fit:
    """Fit ``kind`` on the first ``estimation`` fraction of ``rec`` (by time), validate on the
    rest."""
    t_end = rec.t_y[0] + estimation * (rec.t_y[-1] - rec.t_y[0])
    split = int(np.searchsorted(rec.t_y, t_end))
    est = rec.part(0, split)
    y0 = float(rec.y[0])
    guess = kind.guess(rec.t_y, rec.sp, rec.y)
    params = kind.parameters
    free = [i for i, p in enumerate(params) if p.fitted]
    low = np.array([params[i].low for i in free])
    high = np.array([params[i].high for i in free])
    x0 = np.clip(np.array([guess[i] for i in free]), low, high)
    theta = np.array(guess, dtype=float)

    def full(x: np.ndarray) -> np.ndarray:
        th = theta.copy()
        th[free] = x
        return th

    every = max(1, math.ceil(len(est.y) / MAX_FIT_SAMPLES))
    t_fit, y_fit = est.t_y[::every], est.y[::every]

    def residuals(x: np.ndarray) -> np.ndarray:
        return kind.simulate(full(x), est.t_sp, est.sp, t_fit, y0) - y_fit

    scale = np.maximum(np.abs(x0), 1e-3 * (high - low))
    starts = [x0]
    for name in kind.scan:   # parameters that trade against each other: a grid first
        i = [params[j].name for j in free].index(name)
        grid = (np.linspace(0.0, 1.5 * x0[i], GRID) if name == "dead_time_s" else
                x0[i] * np.geomspace(1.0 / 3.0, 3.0, GRID))
        widened = []
        for start in starts:
            for value in np.clip(grid, low[i], high[i]):
                trial = start.copy()
                trial[i] = value
                widened.append(trial)
        starts = widened
    costs = [float(np.sum(residuals(x) ** 2)) for x in starts]
    result = None
    for index in np.argsort(costs)[:STARTS]:   # the best few of the grid, each refined
        trial = least_squares(residuals, starts[int(index)], bounds=(low, high),
                              x_scale=scale, diff_step=1e-3, max_nfev=200, method="trf")
        if result is None or trial.cost < result.cost:
            result = trial
    assert result is not None
    for j, p in enumerate(params):   # a held parameter with a step: its neighbours tried
        if p.fitted or not p.step:
            continue
        base = theta[j]
        tried = {}
        for value in (base - p.step, base, base + p.step):
            if p.low <= value <= p.high:
                theta[j] = value
                tried[value] = float(np.sum(residuals(result.x) ** 2))
        theta[j] = min(tried, key=tried.__getitem__)
        if theta[j] != base:
            result = least_squares(residuals, result.x, bounds=(low, high), x_scale=scale,
                                   diff_step=1e-3, max_nfev=200, method="trf")
    best = full(result.x)
    y_model = kind.simulate(best, rec.t_sp, rec.sp, rec.t_y, y0)
    jac = result.jac
    dof = max(1, len(y_fit) - len(free))
    s2 = float(result.fun @ result.fun) / dof
    cov = np.linalg.pinv(jac.T @ jac) * s2
    sd = np.zeros(len(params))
    sd[free] = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return Fit(kind, {p.name: float(v) for p, v in zip(params, best, strict=True)},
               {p.name: float(v) for p, v in zip(params, sd, strict=True)}, y_model, split,
               nrmse_fit(rec.y[:split], y_model[:split]),
               nrmse_fit(rec.y[split:], y_model[split:]), int(result.nfev))


def replay_fit(old: Recording, new: Recording) -> float:
    """The fit [%] of a replay's feedback ``new`` to the recorded ``old`` (``new`` taken at
    ``old``'s times from each one's start, linearly interpolated)."""
    y_new = np.interp(old.t_y - old.t_sp[0], new.t_y - new.t_sp[0], new.y)
    return nrmse_fit(old.y, y_new)
