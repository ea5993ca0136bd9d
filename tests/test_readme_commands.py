"""The README's two quick-start commands (issue 19, item 7): each makes its own environment,
so the test one is as fresh as it reads, and the test one is what ``.ci/run`` runs on a fresh
machine (the same venv, the same install, the same test command)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]


def quick_start() -> list[str]:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```sh\n(.*?)\n```", section, re.S)


def venv_of(command: str) -> str:
    made = re.match(r"python3 -m venv (\S+) && \. (\S+)/bin/activate && ", command)
    assert made and made.group(1) == made.group(2), command
    return made.group(1)


def test_the_two_commands_make_two_environments() -> None:
    main_job, tests = quick_start()
    assert "hil run bench_configs/v90_sm150.yaml" in main_job
    assert tests.endswith("python tools/test.py")
    assert venv_of(main_job) != venv_of(tests)
    ignored = (ROOT / ".gitignore").read_text(encoding="utf-8").split()
    assert f"{venv_of(main_job)}/" in ignored and f"{venv_of(tests)}/" in ignored


def test_ci_runs_the_readmes_test_command_in_its_environment() -> None:
    """.ci/run runs the README's test command word for word, once, in its own shell (the venv
    it activates stays active), then lints in that environment."""
    _, tests = quick_start()
    lines = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert lines.count(tests) == 1 and sum(tests in line for line in lines) == 1
    after = lines[lines.index(tests) + 1:]   # any failing step of the chain fails CI:
    assert after[:3] == ['rc=$?; [ "$rc" -eq 0 ] || exit "$rc"', "ruff check .", "mypy"]
    assert not any("tools/test.py" in line for line in after)
