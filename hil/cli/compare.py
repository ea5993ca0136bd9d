"""``hil compare CONFIG``: controllers side by side on one scenario, Table 1 beside the
paper's."""

from __future__ import annotations

import argparse
from typing import Any

from rich.console import Console

from controller.spec import SHIPPED
from hil.cli.common import add_config, cli_overrides, load, names, out_dir, progress
from hil.config.checks import validate
from hil.data.rundir import RunStatus


def cmd_compare(args: argparse.Namespace) -> int:
    """``hil compare``: controllers side by side on one scenario, Table 1 beside the paper's."""
    from hil.controllers import controller_names
    from hil.sim.compare import inputs_table, run_comparison, table1

    config = load(args, cli_overrides(args))
    validate(config)
    controller_names(args.controllers)   # a mistake stops here, before a directory is made
    console, err_console = Console(), Console(stderr=True)
    target = out_dir(args, f"{config.name}-compare")
    with progress(err_console) as make:
        comparison = run_comparison(config, target, make, figures=not args.no_figures,
                                    controllers=args.controllers)
    console.print(table1(comparison))
    console.print(inputs_table(comparison))
    for line in claim_lines(comparison["claims"], comparison["controllers"]):
        console.print(line, markup=False)
    console.print(f"wrote {target}", markup=False, soft_wrap=True)
    failed = [name for name, run in comparison["controllers"].items()
              if run["status"] != RunStatus.COMPLETED]
    return 1 if failed else 0


def _ordering(key: str, proposed: float, others: dict[str, float], meaning: str) -> str:
    """Why ``proposed`` is not the smallest in column ``key``, by the metric's definition."""
    values = ", ".join(f"{name} {value:.3g}" for name, value in others.items())
    line = f"{key} no larger for {values} than for proposed ({proposed:.3g}): {key} is {meaning}"
    if "own" in meaning:
        line += ", so it ranks how closely each law tracks its own reference, not the path"
    return line


def claim_lines(claims: dict[str, Any], runs: dict[str, Any] | None = None) -> list[str]:
    """The paper's claims, checked on our runs, one line each; a column where ``proposed`` is
    not the smallest is explained by what that metric measures (``runs``: the comparison's
    ``controllers``, whose metrics give the values)."""
    from hil.sim.compare import METRIC_MEANING, others_word

    runs = runs or {}
    names = [n for n in runs if n != "proposed"] or [
        n for n in claims.get("demanded_exceeds_limits", {}) if n != "proposed"]
    lines = []
    smallest = claims.get("proposed_smallest")
    if smallest:
        held = [key for key, ok in smallest.items() if ok]
        line = (f"proposed has the smallest error of {len(names) + 1} laws in "
                + (", ".join(held) if held else "no column"))
        lines.append(line)
        for key, ok in smallest.items():
            if ok:
                continue
            beside = claims.get("not_larger_than_proposed", {}).get(key, names)
            metric = {n: runs[n]["metrics"].get(key) for n in beside if n in runs}
            mine = runs.get("proposed", {}).get("metrics", {}).get(key)
            if mine is None or not metric or any(v is None for v in metric.values()):
                lines.append(f"  {key}: not the smallest ({METRIC_MEANING.get(key, key)})")
            else:
                lines.append("  " + _ordering(key, mine, metric, METRIC_MEANING.get(key, key)))
    if "proposed_within_limits" in claims:
        ok = claims["proposed_within_limits"]
        lines.append(f"proposed's applied inputs within the limits: {'yes' if ok else 'NO'}")
    exceeds = {n: ok for n, ok in claims.get("demanded_exceeds_limits", {}).items()
               if n != "proposed"}
    if exceeds:
        lines.append(f"{others_word(list(exceeds))}' demanded inputs exceed the limits: "
                     + ", ".join(f"{name} {'yes' if ok else 'no'}"
                                 for name, ok in exceeds.items()))
    return lines


def add_parser(sub: Any) -> None:
    """Add ``compare`` to the sub-parsers ``sub``."""
    compare = sub.add_parser("compare", help="controllers side by side on one scenario (Table 1)")
    add_config(compare)
    compare.add_argument("--out", metavar="DIR",
                         help="comparison directory (default runs/<time>-<name>-compare)")
    compare.add_argument("--duration", metavar="S", type=float, help="simulated duration [s]")
    compare.add_argument("--controllers", metavar="NAME,...", type=names, default=SHIPPED,
                         help="controllers to compare, comma-separated (registered names or "
                              f"package.module:Class; default {','.join(SHIPPED)})")
    compare.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    compare.set_defaults(handler=cmd_compare)
