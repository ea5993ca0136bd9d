"""The whole test suite, in the time a 2-core CI machine allows: the README's test command.

Two passes of pytest over the same tests as ``python -m pytest`` (which runs them all in one
process, one after another, and takes about twice as long):

1. the tests without a real-time assertion (``-m "not realtime"``: the unit tier and most of
   the transport tier) on parallel workers (pytest-xdist, ``--workers``, default 3: these
   tests mostly wait on child processes and ptys, so 3 workers fill 2 cores);
2. the real-time ones (the bench tier and the transport tests that assert on timing) alone,
   one after another, so that no other test takes their CPU; then, when the failures lie in
   at most :data:`RERUN_FILES_AT_MOST` test files, the failed tests once more: the pass's
   result is the rerun's, and both lists are printed. A 2-vCPU VM whose host steals
   10-20 % of the CPU in some seconds fails one to four different real-time tests a suite run
   (a 20-40 ms pause there is a late reply or a burst of overruns; a pause during a module's
   shared run fails all its tests at once), each of which passes alone; a test that fails
   twice, or failures in more files than that, are the code's.

Markers and tiers: ``tests/conftest.py`` and ``pyproject.toml``. Arguments after ``--`` go to
both passes (``python tools/test.py -- -x -k modbus``). The exit code is the first failing
pass's (5, no test collected, counts as success for a pass that a ``-k`` emptied), else 0.

    python tools/test.py [--workers N] [-- PYTEST-ARGS...]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

NO_TESTS_COLLECTED = 5
"""pytest's exit code when a pass selects no test."""

TESTS_FAILED = 1
"""pytest's exit code when a test failed (and nothing worse happened)."""

RERUN_FILES_AT_MOST = 3
"""The most test files with failed real-time tests whose failures are run once more; failures
in more files are not the host's moment."""


def passes(workers: int, extra: list[str]) -> list[tuple[str, list[str]]]:
    """The two pytest command lines, each with the name of its pass."""
    pytest = [sys.executable, "-m", "pytest"]
    return [
        (f"tests without real-time assertions, {workers} workers",
         [*pytest, "-m", "not realtime", "-n", str(workers), *extra]),
        ("real-time tests, one at a time",
         [*pytest, "-m", "realtime", "-p", "no:xdist", *extra]),
    ]


def failed_tests(junit_xml: Path) -> list[str]:
    """The node ids of the tests that failed or errored in a pytest JUnit XML report
    (``-o junit_family=xunit1``, whose test cases carry their file)."""
    try:
        root = ET.parse(junit_xml).getroot()
    except (OSError, ET.ParseError):
        return []
    return [f"{case.get('file')}::{case.get('name')}" for case in root.iter("testcase")
            if case.find("failure") is not None or case.find("error") is not None]


def run(name: str, command: list[str]) -> int:
    """Run one pass, printing its command line, exit code and wall time."""
    print(f"== {name}: {' '.join(command[1:])}", flush=True)
    started = time.monotonic()
    result = subprocess.run(command, check=False).returncode
    print(f"== {name}: exit {result} after {time.monotonic() - started:.0f} s", flush=True)
    return result


def real_time_pass(name: str, command: list[str]) -> int:
    """The real-time pass, and its failed tests once more (module docstring)."""
    with tempfile.TemporaryDirectory(prefix="hil-test-") as tmp:
        report = Path(tmp) / "real-time.xml"
        result = run(name, [*command, f"--junit-xml={report}", "-o", "junit_family=xunit1"])
        failed = failed_tests(report) if result == TESTS_FAILED else []
    if not failed:
        return result
    files = sorted({test.split("::")[0] for test in failed})
    if len(files) > RERUN_FILES_AT_MOST:
        print(f"== {len(failed)} real-time tests failed in {len(files)} files, more than "
              f"{RERUN_FILES_AT_MOST}: not run again", flush=True)
        return result
    print(f"== {len(failed)} real-time test(s) failed; run once more, one after another: "
          + ", ".join(failed), flush=True)
    return run("the failed real-time tests once more",
               [sys.executable, "-m", "pytest", "-p", "no:xdist", "-p", "no:randomly", *failed])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=3,
                        help="pytest-xdist workers for the first pass (default 3)")
    parser.add_argument("pytest_args", nargs="*", help="after --: passed to both passes")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be at least 1")
    (first_name, first), (second_name, second) = passes(args.workers, args.pytest_args)
    code = 0
    for result in (run(first_name, first), real_time_pass(second_name, second)):
        if result not in (0, NO_TESTS_COLLECTED) and code == 0:
            code = result
    return code


if __name__ == "__main__":
    sys.exit(main())
