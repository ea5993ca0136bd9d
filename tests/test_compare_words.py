"""What ``hil compare`` says about the laws it compares (issue 19, item 3): "the baselines"
only for the shipped ones, each law's clipping read from its own applied and demanded inputs,
and an ordering explained by what the metric measures."""

from __future__ import annotations

import io
from typing import Any

import numpy as np
import pytest
from rich.console import Console

from hil.cli.compare import claim_lines
from hil.sim.compare import check_claims, clipped, clipped_seconds, inputs_table
from plant.params import InputLimits

pytestmark = pytest.mark.unit

LIMITS = InputLimits()


def metrics(mse: float, u_cmd: float, u: float, r_cmd: float, r: float) -> dict[str, Any]:
    return {"mse_p": mse, "mse_a": mse, "mse_u": mse, "mse_r": mse,
            "tau_u_cmd_max": u_cmd, "tau_u_max": u, "tau_u_cmd_min": 0.0, "tau_u_min": 0.0,
            "tau_r_cmd_max_abs": r_cmd, "tau_r_max_abs": r,
            "saturated_u_s": 0.0, "saturated_r_s": 0.0}


def comparison(runs: dict[str, dict[str, Any]], saturate: bool = False) -> dict[str, Any]:
    return {"limits": {"tau_u_min": LIMITS.tau_u_min, "tau_u_max": LIMITS.tau_u_max,
                       "tau_r_min": LIMITS.tau_r_min, "tau_r_max": LIMITS.tau_r_max},
            "saturate_baselines": saturate,
            "controllers": {n: {"metrics": m} for n, m in runs.items()},
            "claims": check_claims(runs, LIMITS)}


def text(renderable: Any) -> str:
    out = io.StringIO()
    Console(file=out, width=200).print(renderable)
    return " ".join(out.getvalue().replace("│", " ").split())


def test_a_law_that_clips_is_read_as_clipped_from_its_own_inputs() -> None:
    assert clipped(metrics(1.0, 900.0, 500.0, 300.0, 300.0)) is True
    assert clipped(metrics(1.0, 900.0, 900.0, 700.0, 700.0)) is False
    assert clipped({}) is None
    runs = {"proposed": metrics(1.0, 900.0, 500.0, 300.0, 300.0),
            "backstepping": metrics(2.0, 900.0, 900.0, 700.0, 700.0),
            "los_pid": metrics(3.0, 900.0, 500.0, 700.0, 400.0)}
    table = text(inputs_table(comparison(runs)))
    assert "backstepping 900 900 700 700 0 no" in table
    assert "los_pid 900 500 700 400 0 yes" in table
    # the caption speaks of the shipped baselines by name, never of "their demands" for all
    assert "the shipped baselines (backstepping) run unsaturated" in table
    assert "their demands" not in table


def test_the_others_unless_they_are_the_shipped_baselines() -> None:
    shipped = {"proposed": metrics(1.0, 400.0, 400.0, 300.0, 300.0),
               "backstepping": metrics(2.0, 900.0, 900.0, 700.0, 700.0),
               "sliding_mode": metrics(2.0, 900.0, 900.0, 700.0, 700.0)}
    lines = claim_lines(check_claims(shipped, LIMITS), comparison(shipped)["controllers"])
    assert ("the baselines' demanded inputs exceed the limits: backstepping yes, "
            "sliding_mode yes") in lines
    mixed = {**shipped, "los_pid": metrics(3.0, 600.0, 500.0, 300.0, 300.0)}
    lines = claim_lines(check_claims(mixed, LIMITS), comparison(mixed)["controllers"])
    assert ("the others' demanded inputs exceed the limits: backstepping yes, "
            "sliding_mode yes, los_pid yes") in lines
    assert not any("baselines'" in line for line in lines)


def test_an_ordering_is_explained_by_the_metrics_definition() -> None:
    runs = {"proposed": metrics(1.0, 400.0, 400.0, 300.0, 300.0),
            "los_pid": metrics(3.0, 400.0, 400.0, 300.0, 300.0)}
    runs["los_pid"]["mse_r"] = 0.5   # smaller than proposed's: its own r_d is another one
    lines = claim_lines(check_claims(runs, LIMITS), comparison(runs)["controllers"])
    assert lines[0] == "proposed has the smallest error of 2 laws in mse_p, mse_a, mse_u"
    assert lines[1].startswith("  mse_r no larger for los_pid 0.5 than for proposed (1): ")
    assert "r against each law's own desired yaw rate r_d" in lines[1]
    assert "NO" not in " ".join(lines[:2])


def test_clipping_is_read_tick_by_tick_from_each_law_s_own_columns() -> None:
    """A law whose applied input differs from its demand only between its extremes (a rate
    limit, a dead band) has the same extremes applied and demanded; its own columns show it."""
    demanded = np.array([0.0, 100.0, 50.0, 0.0])
    applied = np.array([0.0, 100.0, 20.0, 0.0])
    zero = np.zeros(4)
    seconds = clipped_seconds({"tau_u": applied, "tau_u_cmd": demanded, "tau_r": zero,
                               "tau_r_cmd": zero}, 0.001)
    assert seconds == {"u": 0.001, "r": 0.0}
    limiter = metrics(3.0, 100.0, 100.0, 0.0, 0.0)
    assert clipped(limiter) is False   # its extremes alone would say no
    runs = {"proposed": metrics(1.0, 100.0, 100.0, 0.0, 0.0), "rate_limited": limiter}
    per_run = {"proposed": {"u": 0.0, "r": 0.0}, "rate_limited": seconds}
    claims = check_claims(runs, LIMITS, per_run)
    assert claims["clipped"] == {"proposed": False, "rate_limited": True}
    shown = comparison(runs)
    for name, run in shown["controllers"].items():
        run["clipped_s"] = per_run[name]
    table = text(inputs_table(shown))
    assert "rate_limited 100 100 0 0 0 yes: u 0.001 s" in table
    assert "proposed 100 100 0 0 0 no" in table
