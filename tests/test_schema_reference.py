"""``hil schema`` (issue 19, item 2): the installed plug-ins' options after hil's own (the
example plug-in examples/los_pid is installed in the test venv), left out with
``--no-plugins`` (what docs/config.md holds); every ``actuators.*`` key with its unit and
meaning."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from conftest import RegisterEntryPoint

from hil.cli import main
from hil.config.reference import reference_markdown

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]


def test_schema_shows_an_installed_plugins_options(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"^## `controller\.los_pid` \(LosPid, from `hil-los-pid` ", text, re.M)
    row = next(line for line in text.splitlines()
               if line.startswith("| `controller.los_pid.kp_psi` |"))
    assert row == ("| `controller.los_pid.kp_psi` | a number in 1/s^2 of at least 0 | `4` | "
                   "heading proportional gain |")
    # the plug-in law's declared diagnostics, with the unit and meaning ticks.parquet carries
    from los_pid import LosPid

    section = text[text.index("## `controller.los_pid`"):]
    for d in LosPid.diagnostics:
        assert f"| `{d.name}` | {d.unit} | {d.doc} |" in section, d
    assert "| `i_psi` | rad s | integral of psi_e |" in section
    assert text.startswith(reference_markdown())   # hil's own first, unchanged


def test_no_plugins_is_hil_alone_as_docs_config_md_has_it(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema", "--no-plugins"]) == 0
    text = capsys.readouterr().out
    assert "los_pid" not in text
    assert text == (ROOT / "docs" / "config.md").read_text(encoding="utf-8")


def test_every_actuator_key_has_its_unit_and_meaning() -> None:
    rows = [line.split(" | ") for line in reference_markdown().splitlines()
            if line.startswith("| `actuators.")]
    leaves = [r for r in rows if "a mapping" not in r[1]]
    assert len(leaves) >= 14   # the propeller's 7, the rudder's 7 (its travel is derived)
    for key, what, _, meaning in leaves:
        assert re.fullmatch(r"a number in \S+.*", what), (key, what)
        assert meaning.strip(" |"), key
    units = {r[0]: r[1] for r in leaves}
    assert units["| `actuators.propeller.diameter_m`"] == "a number in m"
    assert units["| `actuators.rudder.lift_slope_per_rad`"] == "a number in 1/rad"
    assert units["| `actuators.propeller.k_t`"] == "a number in 1"


def test_a_plugin_that_cannot_be_loaded_is_named_with_why(entry_points: RegisterEntryPoint,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    entry_points("hil.devices", "ghost", "hil_ghost_backend:GhostDrive")   # not installed
    entry_points("hil.controllers", "broken", "no_such_module:Law")
    assert main(["schema"]) == 0
    text = capsys.readouterr().out
    assert "## `devices.NAME` on the `ghost` backend (from `hil-test-fakes` 0.0)" in text
    assert "## `controller.broken` (from `hil-test-fakes` 0.0)" in text
    assert text.count("Not loadable: ") == 2
    assert main(["schema", "--no-plugins"]) == 0
    assert "ghost" not in capsys.readouterr().out
