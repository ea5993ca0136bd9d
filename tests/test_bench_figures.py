"""Figures 13-15 of a bench run are drawn from its ticks.csv, with setpoint vs actual."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hil.data.bench_figures import (
    FIGURE_FILES,
    draw_bench_figures,
    figure_errors,
    figure_inputs,
    figure_path,
    has_device_columns,
    read_limits,
    with_actuator_names,
)
from hil.data.rundir import read_ticks
from hil.tick import actuators_in

pytestmark = pytest.mark.unit

RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
"""rad/s -> rpm, written here (not the code's constant)."""

SPEED_SETPOINT, SPEED_ACTUAL = "propeller_speed_sp_rad_s", "propeller_speed_rad_s"
ANGLE_SETPOINT, ANGLE_ACTUAL = "rudder_angle_sp_rad", "rudder_angle_rad"
DEVICE_COLUMNS = (SPEED_SETPOINT, SPEED_ACTUAL, ANGLE_SETPOINT, ANGLE_ACTUAL)
"""The paper's actuators' columns (a bench run's setpoint and feedback per actuator)."""

SIM_COLUMNS = ("tick", "t", "x", "y", "psi", "u", "v", "r", "x_e", "y_e", "psi_e", "u_d", "r_d",
               "x_F", "y_F", "tau_u_cmd", "tau_r_cmd", "tau_u", "tau_r")


@pytest.fixture(scope="module", autouse=True)
def fonts_loaded(tmp_path_factory: pytest.TempPathFactory) -> None:
    """matplotlib keeps its font file open once loaded (a process-wide cache, not a leak of
    ours): load it before the leak check of the first test starts counting."""
    figure_path({"x": np.zeros(2), "y": np.zeros(2)}).savefig(
        tmp_path_factory.mktemp("fonts") / "warm.png")


def synthetic_run(n: int = 400, dt: float = 0.01) -> dict[str, np.ndarray]:
    """A plausible bench run: the vehicle closes on a sinusoid, the actuators lag."""
    rng = np.random.default_rng(7)
    t = np.arange(n) * dt
    x_f = t * 1.0
    y_f = 10.0 * np.sin(x_f / 20.0)
    gap = 8.0 * np.exp(-t / 1.5)
    speed_sp = 150.0 * (1 - np.exp(-t / 0.3))
    angle_sp = 0.3 * np.sin(t)
    cols = {
        "tick": np.arange(n, dtype=float), "t": t, "x": x_f + gap, "y": y_f - gap,
        "psi": np.full(n, math.pi / 2), "u": 1.0 - np.exp(-t), "v": 0.01 * np.sin(t),
        "r": 0.05 * np.cos(t), "x_e": gap, "y_e": -gap, "psi_e": 0.1 * np.exp(-t),
        "u_d": np.ones(n), "r_d": 0.05 * np.cos(t), "x_F": x_f, "y_F": y_f,
        "tau_u_cmd": 600 * np.exp(-t), "tau_r_cmd": 900 * np.exp(-t) * np.sin(5 * t),
        "tau_u": np.minimum(600 * np.exp(-t), 500), "tau_r": np.clip(
            900 * np.exp(-t) * np.sin(5 * t), -400, 400),
        SPEED_SETPOINT: speed_sp, SPEED_ACTUAL: np.roll(speed_sp, 5) + rng.normal(0, 0.5, n),
        ANGLE_SETPOINT: angle_sp, ANGLE_ACTUAL: np.roll(angle_sp, 8),
    }
    return cols


def write_ticks(path: Path, cols: dict[str, np.ndarray], cut_last_row: bool = False) -> None:
    names = list(cols)
    rows = np.column_stack([cols[name] for name in names])
    lines = [",".join(names)] + [",".join(f"{v:.12g}" for v in row) for row in rows]
    text = "\n".join(lines) + "\n"
    if cut_last_row:
        text = text[: -len(lines[-1]) // 2]  # a kill -9 in the middle of the last row
    path.write_text(text)


def test_read_ticks_gives_columns_by_name_and_skips_a_row_cut_short(tmp_path: Path) -> None:
    cols = synthetic_run(50)
    write_ticks(tmp_path / "ticks.csv", cols, cut_last_row=True)
    ticks = read_ticks(tmp_path / "ticks.csv")
    assert list(ticks) == list(cols)
    assert len(ticks["tick"]) == 49
    np.testing.assert_allclose(ticks[SPEED_SETPOINT], cols[SPEED_SETPOINT][:49], rtol=1e-10)


def test_a_bench_run_gets_three_png_figures(tmp_path: Path) -> None:
    write_ticks(tmp_path / "ticks.csv", synthetic_run())
    paths = draw_bench_figures(tmp_path)
    assert [p.name for p in paths] == list(FIGURE_FILES)
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert path.stat().st_size > 20_000  # a drawn figure, not an empty canvas


def test_a_run_that_ended_before_its_first_tick_gets_none(tmp_path: Path) -> None:
    (tmp_path / "ticks.csv").write_text(",".join([*SIM_COLUMNS, *DEVICE_COLUMNS]) + "\n")
    assert len(read_ticks(tmp_path / "ticks.csv")["t"]) == 0
    assert draw_bench_figures(tmp_path) == []


def test_a_run_without_device_columns_gets_none(tmp_path: Path) -> None:
    cols = {k: v for k, v in synthetic_run(20).items() if k in SIM_COLUMNS}
    write_ticks(tmp_path / "ticks.csv", cols)
    assert not has_device_columns(cols)
    assert draw_bench_figures(tmp_path) == []
    assert not list(tmp_path.glob("*.png"))


def test_figure_15_shows_setpoint_and_actual_of_both_actuators_in_display_units() -> None:
    cols = synthetic_run()
    fig = figure_inputs(cols)
    speed_ax, angle_ax, thrust_ax, moment_ax = fig.axes
    curves = {line.get_label(): line.get_ydata() for line in speed_ax.get_lines()}
    np.testing.assert_allclose(curves["setpoint"], cols[SPEED_SETPOINT] * RAD_S_TO_RPM)
    np.testing.assert_allclose(curves["actual (device)"], cols[SPEED_ACTUAL] * RAD_S_TO_RPM)
    curves = {line.get_label(): line.get_ydata() for line in angle_ax.get_lines()}
    np.testing.assert_allclose(curves["setpoint"], np.degrees(cols[ANGLE_SETPOINT]))
    np.testing.assert_allclose(curves["actual (device)"], np.degrees(cols[ANGLE_ACTUAL]))
    curves = {line.get_label(): line.get_ydata() for line in moment_ax.get_lines()}
    np.testing.assert_allclose(curves["demanded"], cols["tau_r_cmd"])
    np.testing.assert_allclose(curves["from the reported actuators"], cols["tau_r"])
    assert speed_ax.get_ylabel() == "propeller speed [rpm]"
    assert angle_ax.get_ylabel() == "rudder angle [deg]"
    assert "N" in thrust_ax.get_ylabel()


def test_figure_15_has_a_panel_per_declared_actuator_and_the_sway_force_when_there_is_one(
        ) -> None:
    cols = synthetic_run(60)
    bow = 40.0 * np.sin(cols["t"])
    cols |= {"bow_speed_sp_rad_s": bow, "bow_speed_rad_s": 0.9 * bow, "tau_v": 0.1 * bow}
    fig = figure_inputs(cols)
    shown = [ax for ax in fig.axes if ax.get_visible()]
    labels = [ax.get_ylabel() for ax in shown]
    assert labels == ["propeller speed [rpm]", "rudder angle [deg]", "bow speed [rpm]",
                      "thrust tau_u [N]", "yaw moment tau_r [N m]", "sway force tau_v [N]"]
    curves = {line.get_label(): line.get_ydata() for line in shown[2].get_lines()}
    np.testing.assert_allclose(curves["actual (device)"], 0.9 * bow * RAD_S_TO_RPM)
    curves = {line.get_label(): line.get_ydata() for line in shown[5].get_lines()}
    np.testing.assert_allclose(curves["from the reported actuators"], cols["tau_v"])


def test_figure_13_draws_desired_and_actual_path_and_14_the_errors_and_velocities() -> None:
    cols = synthetic_run()
    path_ax = figure_path(cols).axes[0]
    curves = {line.get_label(): line.get_xydata() for line in path_ax.get_lines()}
    np.testing.assert_allclose(curves["desired path"], np.column_stack([cols["x_F"], cols["y_F"]]))
    np.testing.assert_allclose(curves["actual path"], np.column_stack([cols["x"], cols["y"]]))
    axes = figure_errors(cols).axes
    plotted = {line.get_label(): line.get_ydata() for ax in axes for line in ax.get_lines()}
    for name in ("x_e", "y_e", "u", "u_d", "v"):
        np.testing.assert_allclose(plotted[name], cols[name])
    np.testing.assert_allclose(plotted["psi_e"], np.degrees(cols["psi_e"]))
    np.testing.assert_allclose(plotted["r_d"], np.degrees(cols["r_d"]))


@pytest.mark.parametrize("missing", DEVICE_COLUMNS)
def test_an_actuator_needs_both_its_columns_and_a_bench_run_one_actuator(missing: str) -> None:
    names = [*SIM_COLUMNS, *DEVICE_COLUMNS]
    names.remove(missing)
    actuator = missing.split("_", 1)[0]
    assert [a.actuator for a in actuators_in(names)] == [
        n for n in ("propeller", "rudder") if n != actuator]
    assert has_device_columns(names) and has_device_columns([*SIM_COLUMNS, *DEVICE_COLUMNS])
    other = next(c for c in DEVICE_COLUMNS if not c.startswith(actuator))
    names.remove(other)  # one column of each actuator gone: no actuator left
    assert not has_device_columns(names)


CONFIG_YAML = """
limits: {tau_u_min: 0.0, tau_u_max: 450.0, tau_r_min: -300.0, tau_r_max: 350.0}
devices:
  propeller: {url: emu://v90, limits: {max_speed_rad_s: 250.0}}
  rudder: {url: emu://sm150, limits: {angle_rad: 0.5, rate_rad_s: 4.0}}
"""


def test_figure_15_draws_the_limits_of_the_runs_config(tmp_path: Path) -> None:
    (tmp_path / "config.yaml").write_text(CONFIG_YAML)
    limits = read_limits(tmp_path / "config.yaml")
    assert limits == {"tau_u_min": 0.0, "tau_u_max": 450.0, "tau_r_min": -300.0,
                      "tau_r_max": 350.0, "propeller.min": -250.0, "propeller.max": 250.0,
                      "rudder.min": -0.5, "rudder.max": 0.5}
    speed_ax, angle_ax, thrust_ax, moment_ax = figure_inputs(synthetic_run(50), limits).axes

    def limit_levels(ax: object) -> list[float]:
        return sorted(float(line.get_ydata()[0]) for line in ax.get_lines()  # type: ignore[attr-defined]
                      if line.get_linestyle() == ":")

    assert limit_levels(speed_ax) == pytest.approx([-250.0 * RAD_S_TO_RPM, 250.0 * RAD_S_TO_RPM])
    assert limit_levels(angle_ax) == pytest.approx([-math.degrees(0.5), math.degrees(0.5)])
    assert limit_levels(thrust_ax) == pytest.approx([0.0, 450.0])
    assert limit_levels(moment_ax) == pytest.approx([-300.0, 350.0])


def test_a_declared_list_gives_each_actuator_its_limits(tmp_path: Path) -> None:
    (tmp_path / "config.yaml").write_text(
        "actuators:\n"
        "  - {name: port, kind: propeller, limits: {min: -100.0, max: 200.0}}\n"
        "  - {name: bow, kind: tunnel_thruster}\n")
    assert read_limits(tmp_path / "config.yaml") == {"port.min": -100.0, "port.max": 200.0}


def test_no_or_a_broken_config_gives_no_limits(tmp_path: Path) -> None:
    assert read_limits(tmp_path / "config.yaml") == {}
    (tmp_path / "config.yaml").write_text("limits: [1, 2\n")
    assert read_limits(tmp_path / "config.yaml") == {}
    axes = figure_inputs(synthetic_run(30), {}).axes  # still drawn, without limit lines
    assert all(line.get_linestyle() != ":" for ax in axes for line in ax.get_lines())


def test_a_run_directory_from_before_the_actuators_were_named_gets_its_figures(
        tmp_path: Path) -> None:
    old = {"speed_sp_rad_s": SPEED_SETPOINT, "speed_rad_s": SPEED_ACTUAL,
           "angle_sp_rad": ANGLE_SETPOINT, "angle_rad": ANGLE_ACTUAL}
    new_to_old = {n: o for o, n in old.items()}
    legacy = {new_to_old.get(k, k): v for k, v in synthetic_run(80).items()}
    assert "speed_sp_rad_s" in legacy and SPEED_SETPOINT not in legacy
    write_ticks(tmp_path / "ticks.csv", legacy)
    assert [p.name for p in draw_bench_figures(tmp_path)] == list(FIGURE_FILES)
    ticks = with_actuator_names(read_ticks(tmp_path / "ticks.csv"))
    assert [a.actuator for a in actuators_in(ticks)] == ["propeller", "rudder"]
    assert with_actuator_names(synthetic_run(5)).keys() == synthetic_run(5).keys()
    np.testing.assert_allclose(ticks[SPEED_SETPOINT], legacy["speed_sp_rad_s"], rtol=1e-9)
    np.testing.assert_allclose(ticks[ANGLE_ACTUAL], legacy["angle_rad"], rtol=1e-9)
