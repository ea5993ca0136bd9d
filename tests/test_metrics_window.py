"""The window Table 1's MSEs are taken over, for runs that ran their course and runs cut short:
never a one-sample MSE."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.metrics import compute_metrics, mse_window
from plant.params import InputLimits

DT = 0.01


def series(duration_s: float) -> dict[str, np.ndarray]:
    """A run of ``duration_s`` [s] at 100 Hz whose cross-track error is the time itself, so
    each window has a known mean square: mean(t^2) over it."""
    t = np.arange(round(duration_s / DT)) * DT
    zero = np.zeros_like(t)
    names = ("x_e", "psi_e", "e_psi", "u", "u_d", "r", "r_d", "tau_u_cmd", "tau_r_cmd", "tau_u",
             "tau_r", "d_u", "d_v", "d_r", "d_u_hat", "d_v_hat", "d_r_hat")
    return {"t": t, "y_e": t.copy(), **{name: zero for name in names}}


def mean_sq_between(t: np.ndarray, start: float, end: float) -> float:
    inside = t[(t >= start - 1e-9) & (t <= end + 1e-9)]
    return float(np.mean(inside ** 2))


def test_a_run_that_covers_the_window_uses_it_as_configured() -> None:
    s = series(40.0)
    m = compute_metrics(s, InputLimits(), (20.0, 30.0), DT)
    assert m["mse_window_s"] == (20.0, 30.0) and m["mse_window_reason"] == "the configured window"
    assert m["mse_window_ticks"] == 1001
    assert m["mse_y"] == pytest.approx(mean_sq_between(s["t"], 20.0, 30.0))


def test_a_run_cut_short_inside_the_window_uses_the_part_that_ran() -> None:
    s = series(25.0)
    m = compute_metrics(s, InputLimits(), (20.0, 120.0), DT)
    assert m["mse_window_s"] == (20.0, pytest.approx(24.99))
    assert "part of the configured window [20, 120] s that ran" in str(m["mse_window_reason"])
    assert m["mse_y"] == pytest.approx(mean_sq_between(s["t"], 20.0, 24.99))


def test_a_run_that_ended_before_the_window_uses_the_whole_run() -> None:
    """The issue's case: interrupted at ~6 s with the window [20, 120] s; it was one sample."""
    s = series(6.23)
    m = compute_metrics(s, InputLimits(), (20.0, 120.0), DT)
    assert m["mse_window_s"] == (0.0, pytest.approx(6.22))
    assert m["mse_window_ticks"] == s["t"].size == 623
    assert "the whole run" in str(m["mse_window_reason"])
    assert m["mse_y"] == pytest.approx(float(np.mean(s["t"] ** 2)))
    assert m["mse_window_configured_s"] == (20.0, 120.0)


def test_the_window_just_touched_by_one_tick_falls_back_to_the_whole_run() -> None:
    t = np.arange(2001) * DT  # ends at exactly 20.00 s: one tick inside [20, 120]
    assert mse_window(t, (20.0, 120.0))[0] == (0.0, pytest.approx(20.0))


def test_a_single_tick_gives_no_mse_rather_than_one_squared_error() -> None:
    m = compute_metrics(series(DT), InputLimits(), (20.0, 120.0), DT)
    assert m["mse_window_ticks"] == 0 and "fewer than 2" in str(m["mse_window_reason"])
    assert math.isnan(float(m["mse_y"]))  # null in metrics.json
