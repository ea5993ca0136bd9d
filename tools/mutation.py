"""Mutation testing of the packages that carry the science and the codecs (run outside CI).

For one target at a time, copies the sources and tests into a scratch directory, writes a
``[tool.mutmut]`` section that mutates only that target's files and selects only its fast unit
tests, runs ``mutmut run`` there (mutmut 3 also runs, per mutant, only the selected tests that
reach the mutated function), and prints the kill rate and the surviving mutants. The worktree
is left untouched. One target takes minutes of CPU: run them one after another, not at once.

    python tools/mutation.py controller [--children 1] [--keep DIR]
    python tools/mutation.py --list
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ("controller", "plant", "drivers", "hil")

TARGETS: dict[str, tuple[list[str], list[str]]] = {
    # name: (files to mutate, as mutmut only_mutate globs; the tests that may kill them)
    "controller": (
        ["controller/filters.py", "controller/guidance.py", "controller/proposed.py",
         "controller/backstepping.py", "controller/sliding_mode.py", "controller/follower.py",
         "controller/base.py", "controller/allocation.py", "controller/metrics.py"],
        ["tests/test_control_laws.py", "tests/test_closed_loop_science.py",
         "tests/test_controller_filters.py", "tests/test_allocation.py",
         "tests/test_sim_api.py", "tests/test_controller_metrics.py"]),
    "plant": (
        ["plant/*"],
        ["tests/test_plant_model.py", "tests/test_plant_paths.py", "tests/test_propeller.py",
         "tests/test_rudder.py", "tests/test_control_laws.py",
         "tests/test_closed_loop_science.py", "tests/test_disturbances.py",
         "tests/test_sensors.py", "tests/test_allocation.py"]),
    "codecs": (
        ["drivers/feetech/protocol.py", "drivers/models/plc_tags.py"],
        # (not the vendor-SDK interop tests: their emulator child fails mutmut's stats run)
        ["tests/test_feetech_protocol.py", "tests/test_feetech_vectors.py",
         "tests/test_feetech_decoder.py",
         "tests/test_s7_tags.py", "tests/test_s7_encoding.py"]),
    "modbus_codecs": (
        ["drivers/modbus/regmap.py", "drivers/modbus/maps.py", "drivers/modbus/rtu.py",
         "drivers/modbus/timing.py"],
        ["tests/test_modbus_regmap.py", "tests/test_modbus_rtu.py", "tests/test_modbus_timing.py",
         "tests/test_modbus_options.py"]),
    "safety": (
        ["drivers/base.py", "drivers/limits.py", "drivers/drive_control.py"],
        ["tests/test_device_base.py", "tests/test_wire_limits.py", "tests/test_s7_driver.py"]),
    "config": (
        ["hil/config/schema.py", "hil/config/loader.py"],
        ["tests/test_config.py", "tests/test_config_tree.py", "tests/test_cli_paths.py",
         "tests/test_vehicles.py", "tests/test_identify_profile.py"]),
    "config_checks": (
        ["hil/config/overrides.py", "hil/config/checks.py", "hil/config/faults.py",
         "hil/config/actuators.py"],
        ["tests/test_config.py", "tests/test_config_tree.py", "tests/test_actuator_config.py",
         "tests/test_faults.py", "tests/test_fault_catalogue.py", "tests/test_actuator_roles.py",
         "tests/test_actuator_kinds.py"]),
    "identify": (
        ["hil/identify/fit.py", "hil/identify/kinds.py", "hil/identify/servo.py",
         "hil/identify/drive.py", "hil/identify/signals.py"],
        ["tests/test_identify_fit.py", "tests/test_identify_profile.py",
         "tests/test_identify_models.py", "tests/test_identify_guesses.py"]),
}


def mutmut_section(files: list[str], tests: list[str]) -> str:
    """The [tool.mutmut] table for one target."""
    present = [t for t in tests if (ROOT / t).exists()]
    return ("\n[tool.mutmut]\n"
            f"source_paths = {json.dumps(list(SOURCES))}\n"
            f"only_mutate = {json.dumps(files)}\n"
            "also_copy = [\"bench_configs\", \"docs\"]\n"
            f"pytest_add_cli_args_test_selection = {json.dumps(present)}\n"
            "pytest_add_cli_args = [\"-p\", \"no:randomly\", \"-q\", \"-x\"]\n")


def prepare(work: Path, files: list[str], tests: list[str]) -> None:
    """Copy the project's sources, tests and pyproject (with the mutmut section) to ``work``."""
    for name in (*SOURCES, "tests", "bench_configs", "docs"):  # docs: the generated reference
        shutil.copytree(ROOT / name, work / name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    text = (ROOT / "pyproject.toml").read_text()
    text = re.sub(r"\n\[tool\.mutmut\][^\[]*", "\n", text)
    (work / "pyproject.toml").write_text(text + mutmut_section(files, tests))


def summary(work: Path) -> tuple[dict[str, int], list[str]]:
    """Counts per outcome and the names of the surviving mutants, from ``mutmut results``."""
    out = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"],
                         cwd=work, capture_output=True, text=True, check=False).stdout
    counts: dict[str, int] = {}
    survivors = []
    for line in out.splitlines():
        name, _, status = line.strip().rpartition(": ")
        if not name:
            continue
        counts[status] = counts.get(status, 0) + 1
        if status == "survived":
            survivors.append(name)
    return counts, survivors


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("target", nargs="?", choices=sorted(TARGETS))
    ap.add_argument("--children", type=int, default=1, help="parallel mutant runs (default 1)")
    ap.add_argument("--keep", type=Path, help="work in this directory and keep it")
    ap.add_argument("--list", action="store_true", help="list the targets and exit")
    args = ap.parse_args()
    if args.list or not args.target:
        for name, (files, tests) in TARGETS.items():
            print(f"{name}: {' '.join(files)}  <-  {' '.join(tests)}")
        return 0
    files, tests = TARGETS[args.target]
    work = args.keep or Path(tempfile.mkdtemp(prefix=f"hil-mutation-{args.target}-"))
    try:
        if not (work / "pyproject.toml").exists():
            work.mkdir(parents=True, exist_ok=True)
            prepare(work, files, tests)
        subprocess.run([sys.executable, "-m", "mutmut", "run",
                        "--max-children", str(args.children)], cwd=work, check=False)
        counts, survivors = summary(work)
        killed = counts.get("killed", 0) + counts.get("timeout", 0)
        total = sum(counts.values()) - counts.get("skipped", 0)
        print(f"\n{args.target}: {counts}")
        print(f"{args.target}: kill rate {killed}/{total} = {killed / max(total, 1):.1%}")
        for name in survivors:
            print(f"  survived: {name}")
        if args.keep:
            print(f"inspect a mutant: cd {work} && mutmut show NAME")
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
