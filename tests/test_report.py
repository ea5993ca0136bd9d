"""Figures from run-directory files: envelope reduction keeps spikes, partial tables draw
what they have, limits are found wherever the config keeps them; the docs list every column."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from controller.spec import SHIPPED
from hil.controllers import diagnostics_of
from hil.data.record import TickWriter, write_json
from hil.data.report import (
    FIGURES,
    RunData,
    _lines,
    diagnostics_figure,
    envelope,
    find_limits,
    redraw,
)
from hil.data.rundir import read_ticks
from hil.sim.loop import COLUMN_UNITS

UNITS = {**COLUMN_UNITS, **{d.name: d.unit for name in SHIPPED for d in diagnostics_of(name)}}
"""Every column a shipped controller's run records, with its unit."""

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("matplotlib_fonts_loaded")]

ROOT = Path(__file__).resolve().parents[1]


def test_envelope_keeps_every_bucket_extreme_in_time_order() -> None:
    t = np.arange(100_000) * 1e-3
    y = np.sin(t)
    y[12_345] = 50.0  # a one-sample spike
    y[77_777] = -50.0
    te, ye = envelope(t, y, max_points=1000)
    assert len(te) <= 1000 + 99  # buckets plus the remainder
    assert ye.max() == 50.0 and ye.min() == -50.0
    assert te[np.argmax(ye)] == t[12_345]
    assert np.all(np.diff(te) >= 0)
    short_t, short_y = envelope(t[:500], y[:500], max_points=1000)
    assert short_t is not None and len(short_t) == 500  # short series untouched


def test_read_ticks_drops_a_line_cut_in_half(tmp_path: Path) -> None:
    path = tmp_path / "ticks.csv"
    path.write_text("tick,t\n0,0\n1,0.001\n2,0.0", encoding="ascii")
    columns = read_ticks(path)
    assert list(columns["tick"]) == [0, 1] and list(columns["t"]) == [0, 0.001]
    path.write_text("tick,t\n", encoding="ascii")
    assert len(read_ticks(path)["t"]) == 0


def test_limits_are_found_anywhere_in_the_config() -> None:
    config = {"limits": {"tau_u_min": 0, "tau_u_max": 500.0},
              "devices": {"x": {"tau_r_max": 300}}, "other": [1, 2]}
    assert find_limits(config) == {"tau_u_min": 0.0, "tau_u_max": 500.0, "tau_r_max": 300.0}


def _fake_run(run_dir: Path, columns: dict[str, np.ndarray], config: str = "") -> None:
    run_dir.mkdir()
    with TickWriter(run_dir / "ticks.csv", list(columns)) as writer:
        for row in zip(*columns.values(), strict=True):
            writer.write(row)
    write_json(run_dir / "metrics.json", {"controller": "proposed", "mse_window_s": [1, 2]})
    (run_dir / "config.yaml").write_text(config, encoding="utf-8")


def test_a_partial_table_draws_only_the_figures_it_can(tmp_path: Path) -> None:
    t = np.arange(2000) * 1e-3
    _fake_run(tmp_path / "run", {"t": t, "x": t, "y": 2 * t, "tau_u": 100 + 0 * t,
                                 "tau_u_cmd": 900 + 0 * t, "d_u": np.sin(t),
                                 "d_u_hat": 0 * t},
              "limits: {tau_u_min: 0, tau_u_max: 500}\n")
    written = {p.name for p in redraw(tmp_path / "run")}
    # no fig6: an estimate that is zero throughout is a controller without that ESO
    assert written == {"fig2_path.png", "fig5_inputs.png"}
    for name in written:
        assert (tmp_path / "run" / name).read_bytes()[:4] == b"\x89PNG"
    (tmp_path / "run" / "ticks.csv").write_text("t,d_u,d_u_hat\n0,0.1,0.09\n0.001,0.1,0.1\n",
                                                encoding="ascii")
    assert {p.name for p in redraw(tmp_path / "run")} == {"fig6_estimates.png"}


def test_every_figure_column_is_a_recorded_column() -> None:
    drawn = {name for figure in FIGURES.values() for panel in figure.panels
             for curve in panel.curves for name in (curve.column, curve.reference) if name}
    assert drawn <= set(UNITS), drawn - set(UNITS)


@pytest.mark.parametrize("column", sorted(UNITS))
def test_the_run_directory_doc_gives_each_column_its_unit(column: str) -> None:
    doc = (ROOT / "docs" / "run-directory.md").read_text(encoding="utf-8")
    rows = [line for line in doc.splitlines()
            if line.startswith("|") and re.search(rf"`{re.escape(column)}`", line)]
    assert rows, f"{column} is not documented"
    unit = rows[0].split("|")[2].strip()
    assert unit == UNITS[column]


def test_a_diagnostic_is_drawn_under_its_own_unit_and_doc() -> None:
    """Figure 7 draws a beta_c recorded in rad; one recorded in another unit goes to Figure 8
    under that unit, beside a plug-in's own diagnostic titled with its doc."""
    t = np.arange(100) * 1e-3
    columns = {"t": t, "beta": 0 * t, "beta_c": t, "i_psi": 2 * t, "y_e": t}

    def run(label: str, units: dict[str, str]) -> RunData:
        return RunData(label, columns, {}, {}, {"t": "s", "beta": "rad", "y_e": "m", **units},
                       {"i_psi": "integral of psi_e", "beta_c": "filtered sideslip"})

    radians = run("a", {"beta_c": "rad", "i_psi": "rad s"})
    assert radians.diagnostics() == ["beta_c", "i_psi"]
    figure = diagnostics_figure([radians])
    assert figure is not None
    assert [(p.ylabel, p.title) for p in figure.panels] == [("i_psi [rad s]",
                                                             "integral of psi_e")]
    filters = FIGURES["fig7_filters.png"].panels[0]
    assert filters.unit == "rad"
    assert [c for c, _, _ in _lines(radians, filters.curves[0], False, filters.unit)] == [
        "beta_c", "beta"]
    degrees = run("b", {"beta_c": "deg", "i_psi": "rad s"})
    assert [c for c, _, _ in _lines(degrees, filters.curves[0], False, filters.unit)] == []
    figure = diagnostics_figure([degrees])
    assert figure is not None
    assert [(p.ylabel, p.title) for p in figure.panels] == [
        ("beta_c [deg]", "filtered sideslip"), ("i_psi [rad s]", "integral of psi_e")]
    assert diagnostics_figure([RunData("c", {"t": t, "y_e": t}, {}, {})]) is None
