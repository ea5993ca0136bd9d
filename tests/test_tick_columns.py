"""What a run records, pinned: the columns of a simulation's ``ticks.parquet`` (names, order,
dtype, unit, doc), the shared-memory records of the bench, the columns the bench keeps in
memory and the names a diagnostic may not take, as they were before the tick's layout was
written once (issue 20). A refactor of :mod:`hil.tick` keeps every line here passing; a new
column is added here on purpose. The bench's own run is pinned in test_bench_columns.py."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from controller.base import ControlOutput
from controller.contract import Diagnostic
from controller.proposed import ProposedController
from hil.bench.layout import feedback_layout, row_layout
from hil.config.loader import load_config
from hil.sim.loop import simulate
from hil.sim.run import run_to_dir
from hil.tick import STATE
from plant.disturbances import Disturbance3
from plant.params import State

pytestmark = pytest.mark.transport

ROOT = Path(__file__).resolve().parents[1]
SIL = ROOT / "bench_configs" / "sil_paper.yaml"
BENCH = ROOT / "bench_configs" / "v90_sm150.yaml"

HEAD = (
    ("tick", "1", "control tick number, from 0, contiguous"),
    ("t", "s", "time of the tick"),
    ("x", "m", "vehicle position x (earth frame)"),
    ("y", "m", "vehicle position y (earth frame)"),
    ("psi", "rad", "heading"),
    ("u", "m/s", "surge velocity (body frame)"),
    ("v", "m/s", "sway velocity (body frame)"),
    ("r", "rad/s", "yaw rate"),
    ("w", "m", "path parameter of the virtual target"),
    ("w_dot", "m/s", "its rate (Eq. 8)"),
    ("x_F", "m", "virtual target on the path, x"),
    ("y_F", "m", "virtual target on the path, y"),
    ("psi_F", "rad", "path tangent angle at the target (Eq. 3)"),
    ("kappa", "1/m", "path curvature at the target"),
    ("x_e", "m", "along-track error (path frame)"),
    ("y_e", "m", "cross-track error (path frame)"),
    ("psi_e", "rad", "heading error psi - psi_d"),
    ("e_psi", "rad", "heading error psi - psi_F"),
    ("psi_d", "rad", "LOS desired heading (Eq. 5)"),
    ("beta", "rad", "sideslip angle atan2(v, u)"),
    ("u_d", "m/s", "desired surge velocity"),
    ("r_d", "rad/s", "virtual yaw rate (Eq. 8)"),
    ("r_d_dot", "rad/s^2", "its derivative"),
    ("tau_u_cmd", "N", "surge force demanded (before saturation)"),
    ("tau_r_cmd", "N m", "yaw moment demanded (before saturation)"),
    ("tau_u", "N", "surge force applied"),
    ("tau_r", "N m", "yaw moment applied"),
    ("d_u", "m/s^2", "true lumped surge disturbance"),
    ("d_v", "m/s^2", "true lumped sway disturbance"),
    ("d_r", "rad/s^2", "true lumped yaw disturbance"),
)
"""(name, unit, doc) of the columns every tick table starts with, in order."""

MEASURED = (
    ("x_meas", "m", "x as the sensors measured it"),
    ("y_meas", "m", "y as the sensors measured it"),
    ("psi_meas", "rad", "psi as the sensors measured it"),
    ("u_meas", "m/s", "u as the sensors measured it"),
    ("v_meas", "m/s", "v as the sensors measured it"),
    ("r_meas", "rad/s", "r as the sensors measured it"),
)
"""The measured state's columns, after :data:`HEAD` when the sensors are modelled."""

PROPOSED = (
    ("d_u_hat", "m/s^2", "ESO estimate of d_u"),
    ("d_v_hat", "m/s^2", "ESO estimate of d_v"),
    ("d_r_hat", "rad/s^2", "ESO estimate of d_r"),
    ("beta_c", "rad", "command-filter output for beta (Eq. 10)"),
    ("beta_c_dot", "rad/s", "its derivative"),
    ("r_c", "rad/s", "command-filter output for r_d"),
    ("r_c_dot", "rad/s^2", "its derivative"),
    ("chi_u", "m/s", "surge auxiliary saturation compensator state"),
    ("chi_r", "rad/s", "yaw auxiliary saturation compensator state"),
)
"""The proposed controller's declared diagnostics, after the state."""

BENCH_TAIL = (
    ("propeller_speed_sp_rad_s", "rad/s", "propeller speed setpoint sent to the device of "
                                          "propeller"),
    ("propeller_speed_rad_s", "rad/s", "propeller speed the device of propeller reported"),
    ("rudder_angle_sp_rad", "rad", "rudder angle setpoint sent to the device of rudder"),
    ("rudder_angle_rad", "rad", "rudder angle the device of rudder reported"),
    ("lateness_us", "us", "how late the tick woke"),
    ("propeller_latency_us", "us", "exchange latency of a device"),
    ("rudder_latency_us", "us", "exchange latency of a device"),
    ("exchange_us", "us", "how long the tick's device exchanges took together"),
)
"""The bench's columns after the simulation's (v90_sm150.yaml: its two actuators and their
devices; each actuator's columns are its name and signal since issue 20, item 1)."""

STATE_FIELDS = ("t", "x", "y", "psi", "u", "v", "r", "d_u", "d_v", "d_r", "tau_u", "tau_r",
                "tau_v", "x_meas", "y_meas", "psi_meas", "u_meas", "v_meas", "r_meas")
"""The plant's shared-memory record, in order."""

KEPT_EXACT = ("tick", "t", "x", "y", "psi", "u", "r", "x_F", "y_F", "psi_F", "x_e", "y_e",
              "psi_e", "e_psi", "psi_d", "u_d", "r_d", "tau_u_cmd", "tau_r_cmd", "tau_u",
              "tau_r", "d_u", "d_v", "d_r", "d_u_hat", "d_v_hat", "d_r_hat",
              "propeller_speed_sp_rad_s", "propeller_speed_rad_s", "rudder_angle_sp_rad",
              "rudder_angle_rad", "lateness_us", "propeller_latency_us", "rudder_latency_us",
              "exchange_us")
"""The bench's columns kept in memory for the metrics (v90_sm150.yaml), in row order."""

RESERVED = frozenset((
    "tick", "t", "x", "y", "psi", "u", "v", "r", "w", "w_dot", "x_F", "y_F", "psi_F", "kappa",
    "x_e", "y_e", "psi_e", "e_psi", "psi_d", "beta", "u_d", "r_d", "r_d_dot", "tau_u_cmd",
    "tau_r_cmd", "tau_u", "tau_r", "d_u", "d_v", "d_r", "tau_v", "lateness_us", "exchange_us"))
"""The names no controller's diagnostic may take (before issue 20; the measured state's are
refused since; the actuators' columns depend on the declared set, so a clash with one is
refused when the bench's row is laid out, and the sway force's name is reserved)."""


def schema_of(path: Path) -> list[tuple[str, str, str, str]]:
    """(name, Arrow type, unit, doc) of every column of a ``ticks.parquet``, in order."""
    schema: pa.Schema = pq.read_schema(path)
    return [(f.name, str(f.type), f.metadata[b"unit"].decode(), f.metadata[b"doc"].decode())
            for f in schema]


INTEGERS = frozenset({"tick"})
"""The columns stored as integers (the tick count, issue 23); every other one a double."""


def expected(*groups: tuple[tuple[str, str, str], ...]) -> list[tuple[str, str, str, str]]:
    return [(name, "int64" if name in INTEGERS else "double", unit, doc)
            for group in groups for name, unit, doc in group]


class _ByName:
    """A recorder that keeps every value a tick hands it under its field's name (not through
    any packer), to compare a simulation's packed rows against."""

    def __init__(self) -> None:
        self.rows: list[dict[str, float]] = []

    def record(self, tick: int, t: float, state: State, out: ControlOutput,
               d: Disturbance3, measured: State | None = None) -> None:
        names = ("x", "y", "psi", "u", "v", "r")
        row = {"tick": float(tick), "t": t, **dict(zip(names, state, strict=True)),
               **out.as_dict(), **dict(zip(("d_u", "d_v", "d_r"), d, strict=True))}
        if measured is not None:
            row.update(zip((f"{n}_meas" for n in names), measured, strict=True))
        self.rows.append(row)


@pytest.mark.parametrize(("sets", "groups"), [
    (["duration_s=0.5"], (HEAD, PROPOSED)),
    (["duration_s=0.5", "plant.sensors.noise_u_m_s=0.05"], (HEAD, MEASURED, PROPOSED))])
def test_a_simulation_s_tick_table_has_today_s_columns_and_the_loop_s_values(
        tmp_path: Path, sets: list[str], groups: Any) -> None:
    config = load_config(SIL, sets)
    result = run_to_dir(config, tmp_path / "run")
    assert schema_of(tmp_path / "run" / "ticks.parquet") == expected(*groups)
    table = pq.read_table(tmp_path / "run" / "ticks.parquet")
    assert result.data.dtype == np.float64 and result.data.shape == (500, table.num_columns)
    assert np.array_equal(np.column_stack([c.to_numpy() for c in table.columns]), result.data)
    # every value of the loop's own rows is the one the tick handed out under that name
    by_name = _ByName()
    again = simulate(config.scenario, by_name)
    assert again.data.tobytes() == result.data.tobytes()
    assert [dict(zip(again.columns, row, strict=True)) for row in again.data.tolist()] == [
        {name: row[name] for name in again.columns} for row in by_name.rows]


def test_the_bench_s_shared_records_and_kept_columns_are_today_s() -> None:
    assert STATE.names == STATE_FIELDS
    assert STATE.units == {name: unit for name, unit, _ in HEAD + MEASURED if name in STATE_FIELDS
                           } | {"tau_v": "N"}
    feedback = feedback_layout(load_config(BENCH, []))
    assert feedback.names == ("propeller_speed_rad_s", "rudder_angle_rad")
    assert feedback.units == {"propeller_speed_rad_s": "rad/s", "rudder_angle_rad": "rad"}
    for sets, groups in (([], (HEAD, PROPOSED, BENCH_TAIL)),
                         (["plant.sensors.noise_u_m_s=0.05"], (HEAD, MEASURED, PROPOSED,
                                                               BENCH_TAIL))):
        layout = row_layout(load_config(BENCH, sets))
        assert [(n, layout.units[n]) for n in layout.names] == [
            (name, unit) for group in groups for name, unit, _ in group]
    assert row_layout(load_config(BENCH, [])).kept == KEPT_EXACT
    noisy = row_layout(load_config(BENCH, ["plant.sensors.noise_u_m_s=0.05"]))
    assert noisy.kept == KEPT_EXACT[:24] + ("x_meas",) + KEPT_EXACT[24:]
    assert KEPT_EXACT[23:25] == ("d_r", "d_u_hat")  # the measured state sits between them


class _Measuring(ProposedController):
    """A controller that would record its own ``x_meas``."""

    name = "measuring"
    diagnostics = (*ProposedController.diagnostics, Diagnostic("x_meas", "m", "its own x"))


def test_a_diagnostic_may_not_take_a_column_the_tick_records_itself() -> None:
    from hil.controllers import RESERVED_COLUMNS as reserved
    from hil.controllers import contract_problem

    measured = {name for name, _, _ in MEASURED}
    assert reserved == RESERVED | measured
    assert contract_problem(_Measuring) == (
        "_Measuring.diagnostics may not use the names x_meas")
