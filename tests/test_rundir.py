"""The one reader of run directories, and the run-status vocabulary both kinds of run share."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from hil.data.record import write_json
from hil.data.report import load_run
from hil.data.rundir import RunStatus, read_config, read_metrics, run_status

ROOT = Path(__file__).resolve().parents[1]


def test_an_old_run_directorys_status_reads_in_todays_words(tmp_path: Path) -> None:
    write_json(tmp_path / "metrics.json", {"controller": "proposed", "status": "ok"})
    (tmp_path / "ticks.csv").write_text("tick,t\n0,0\n", encoding="ascii")
    assert read_metrics(tmp_path)["status"] == RunStatus.COMPLETED == "completed"
    assert load_run(tmp_path).metrics["status"] == "completed"
    assert run_status("faulted") == RunStatus.FAULTED
    assert run_status("something new") == "something new"  # shown as it was written
    assert read_metrics(tmp_path / "nowhere") == {}


def test_the_config_is_read_from_the_directory_or_the_file(tmp_path: Path) -> None:
    (tmp_path / "config.yaml").write_text("limits: {tau_u_max: 500}\n", encoding="utf-8")
    assert read_config(tmp_path) == read_config(tmp_path / "config.yaml") == {
        "limits": {"tau_u_max": 500}}
    (tmp_path / "config.yaml").write_text("[: not yaml", encoding="utf-8")
    assert read_config(tmp_path) == {}
    assert read_config(tmp_path / "missing.yaml") == {}


@pytest.mark.parametrize("status", list(RunStatus))
def test_the_run_directory_doc_defines_each_status(status: RunStatus) -> None:
    doc = (ROOT / "docs" / "run-directory.md").read_text(encoding="utf-8")
    section = doc.split("## Run status", 1)[1].split("\n## ", 1)[0]
    assert re.search(rf"^\| `{status.value}` \|", section, re.MULTILINE), status
