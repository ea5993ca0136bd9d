"""The tiers of the suite (tests/conftest.py): a collection where a test has no tier, or two,
is refused with a sentence naming the file; a bench test is real-time."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.transport, pytest.mark.timeout(60)]

CONFTEST = Path(__file__).resolve().parent / "conftest.py"


def _collect(tmp_path: Path, body: str, *args: str) -> subprocess.CompletedProcess[str]:
    """Collect (or run) a one-file suite with this suite's conftest.py, in a child pytest."""
    (tmp_path / "conftest.py").write_text(CONFTEST.read_text())
    (tmp_path / "test_sample.py").write_text(body)
    (tmp_path / "pytest.ini").write_text(
        "[pytest]\nmarkers =\n    unit: u\n    transport: t\n    bench: b\n    realtime: r\n")
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:randomly", "-p", "no:cacheprovider",
         *args, str(tmp_path)], cwd=tmp_path, capture_output=True, text=True, timeout=50)


def test_a_file_without_a_tier_is_refused_naming_it(tmp_path: Path) -> None:
    result = _collect(tmp_path, "def test_x():\n    pass\n", "--collect-only")
    assert result.returncode == pytest.ExitCode.USAGE_ERROR, result.stdout + result.stderr
    assert "test_sample.py: a test file declares exactly one tier" in result.stderr
    assert "test_x has none" in result.stderr


def test_a_test_with_two_tiers_is_refused(tmp_path: Path) -> None:
    body = ("import pytest\npytestmark = pytest.mark.unit\n\n"
            "@pytest.mark.transport\ndef test_y():\n    pass\n")
    result = _collect(tmp_path, body, "--collect-only")
    assert result.returncode == pytest.ExitCode.USAGE_ERROR, result.stdout + result.stderr
    assert "test_y has ['unit', 'transport']" in result.stderr


def test_a_bench_test_is_selected_as_real_time_and_a_unit_test_is_not(tmp_path: Path) -> None:
    body = ("import pytest\n\n@pytest.mark.bench\ndef test_b():\n    pass\n\n"
            "@pytest.mark.unit\ndef test_u():\n    pass\n")
    realtime = _collect(tmp_path, body, "--collect-only", "-m", "realtime")
    assert realtime.returncode == 0, realtime.stdout + realtime.stderr
    assert "test_b" in realtime.stdout and "test_u" not in realtime.stdout
    rest = _collect(tmp_path, body, "--collect-only", "-m", "not realtime")
    assert "test_u" in rest.stdout and "test_b" not in rest.stdout


TEST_PY = Path(__file__).resolve().parents[1] / "tools" / "test.py"


def _suite(tmp_path: Path, body: str) -> subprocess.CompletedProcess[str]:
    """Run ``tools/test.py`` (one worker) over a one-file suite in ``tmp_path``."""
    (tmp_path / "test_sample.py").write_text(body)
    (tmp_path / "pytest.ini").write_text("[pytest]\nmarkers =\n    realtime: r\n")
    return subprocess.run([sys.executable, str(TEST_PY), "--workers", "1", "--",
                           "-p", "no:randomly"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=50)


BROKEN = ("import pytest\n\n@pytest.mark.realtime\ndef test_broken():\n"
          "    assert False, 'the code'\n")
"""A suite of one real-time test that always fails."""


def _fails_the_first_time(why: str) -> str:
    """The body of a function (four spaces in) that fails with ``why`` the first time its
    file's suite runs it and passes after (a flag file beside the test file)."""
    return ("    flag = pathlib.Path(__file__).with_name('ran')\n"
            "    first = not flag.exists()\n    flag.write_text('x')\n"
            f"    assert not first, {why!r}\n")


def test_a_real_time_test_that_fails_once_is_run_again_alone_and_its_pass_counts(
        tmp_path: Path) -> None:
    body = ("import pathlib\nimport pytest\n\n"
            "@pytest.mark.realtime\ndef test_once():\n"
            + _fails_the_first_time("the host paused") + "\n"
            "@pytest.mark.realtime\ndef test_steady():\n    pass\n\n"
            "def test_plain():\n    pass\n")
    result = _suite(tmp_path, body)
    assert result.returncode == 0, result.stdout + result.stderr
    assert ("== 1 real-time test(s) failed; run once more, one after another: "
            "test_sample.py::test_once") in result.stdout
    assert "== the failed real-time tests once more: exit 0" in result.stdout


def test_a_real_time_test_that_fails_twice_fails_the_suite(tmp_path: Path) -> None:
    result = _suite(tmp_path, BROKEN)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "== the failed real-time tests once more: exit 1" in result.stdout


def test_failures_in_more_files_than_the_host_explains_are_not_run_again(
        tmp_path: Path) -> None:
    for k in range(4):
        (tmp_path / f"test_more_{k}.py").write_text(BROKEN)
    result = _suite(tmp_path, BROKEN)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "== 5 real-time tests failed in 5 files, more than 3: not run again" in result.stdout
    assert "once more" not in result.stdout


def test_a_module_whose_shared_run_failed_all_its_tests_is_run_once_more(
        tmp_path: Path) -> None:
    body = ("import pathlib\nimport pytest\n\n"
            "@pytest.fixture(scope='module')\ndef shared():\n"
            + _fails_the_first_time("the host paused the shared run") + "\n"
            "@pytest.mark.realtime\n@pytest.mark.parametrize('k', range(7))\n"
            "def test_each(shared, k):\n    pass\n")
    result = _suite(tmp_path, body)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "== 7 real-time test(s) failed; run once more, one after another" in result.stdout
    assert "== the failed real-time tests once more: exit 0" in result.stdout
