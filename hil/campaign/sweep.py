"""``hil sweep``: a campaign from a config's ``campaign:`` section and the command's flags.

The campaign directory holds ``campaign.json`` (the campaign and its points), one run directory
per point under ``points/``, ``summary.parquet`` and ``summary.csv`` and the figures. Running a
campaign again into the same directory resumes it: a point whose directory says it finished is
read, not run. Ctrl-C keeps the finished points, writes their summary and propagates. A config
with ``devices:`` is a bench campaign (:mod:`hil.campaign.bench_points`): its points run one
after the other in real time, and a device fault stops it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.campaign.bench_points import run_bench_points
from hil.campaign.execute import run_points
from hil.campaign.point_run import (
    COMPLETED,
    point_config_data,
    point_dir,
    read_row,
    remove_parts,
)
from hil.campaign.points import Point, axes, build_points
from hil.campaign.spec import CampaignSpec, parse_distribution, parse_values
from hil.campaign.summary import read_summary, write_summary
from hil.config.loader import Config, resolve, to_data
from hil.data.record import read_json, write_json
from hil.errors import ConfigError

CAMPAIGN_FILE = "campaign.json"
SECTION = "campaign"


@dataclass
class CampaignResult:
    """What a campaign left: its rows (one per finished point), how many points it ran now and
    how many it found finished, and whether it was cut short."""

    out_dir: Path
    spec: CampaignSpec
    points: list[Point]
    rows: list[dict[str, Any]] = field(default_factory=list)
    ran: int = 0
    resumed: int = 0
    interrupted: bool = False

    @property
    def params(self) -> list[str]:
        """The swept keys: grid axes, then drawn keys."""
        return [*axes(self.spec), *self.spec.vary]

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [row for row in self.rows if row["status"] != COMPLETED]


def _pair(flag: str, arg: str) -> tuple[str, str]:
    key, sep, value = arg.partition("=")
    if not sep or not key.strip() or not value.strip():
        raise ConfigError(flag, "KEY=VALUES with a dotted KEY (such as "
                          "controller.lookahead_m=1.5,3,6)", arg)
    return key.strip(), value.strip()


def campaign_of(config: Config, grid: Sequence[str] = (), vary: Sequence[str] = (),
                monte_carlo: int | None = None, controllers: Sequence[str] | None = None,
                seed: int | None = None, workers: int | None = None,
                scheduler: str | None = None, dashboard: bool | None = None) -> CampaignSpec:
    """The config's ``campaign:`` section with the command's flags applied: ``--grid KEY=a,b``
    and ``--vary KEY=DIST`` add (or replace) an axis or a drawn key, the others replace."""
    section = config.sections.get(SECTION)
    spec = section if isinstance(section, CampaignSpec) else CampaignSpec()
    new_grid = dict(spec.grid)
    for arg in grid:
        key, text = _pair("--grid", arg)
        new_grid[key] = parse_values(text)
    new_vary = dict(spec.vary)
    for arg in vary:
        key, text = _pair("--vary", arg)
        parse_distribution(text, f"--vary {key}")
        new_vary[key] = text
    changes: dict[str, Any] = {"grid": new_grid, "vary": new_vary}
    for name, value in (("monte_carlo", monte_carlo), ("seed", seed), ("workers", workers),
                        ("scheduler", scheduler), ("dashboard", dashboard)):
        if value is not None:
            changes[name] = value
    if controllers is not None:
        changes["controllers"] = list(controllers)
    try:
        return dataclasses.replace(spec, **changes)
    except ConfigError as err:
        raise err.with_file(config.file) from None


def base_data(config: Config) -> dict[str, Any]:
    """The resolved config as data, without its ``campaign:`` section: what every point
    starts from."""
    data = to_data(config)
    data.pop(SECTION, None)
    return data


def check_campaign(config: Config, spec: CampaignSpec) -> None:
    """Refuse, before any point runs, a bench campaign on a dask cluster, or a campaign whose
    axes name a key the config does not have or give a value it refuses (a drawn value out of
    bounds is that point's error; for a draw the first argument of its distribution is
    checked)."""
    if config.has_devices and spec.scheduler:
        raise ConfigError("campaign.scheduler", "empty for a config with devices (the bench "
                          "runs one point at a time, here)", spec.scheduler, config.file)
    base = base_data(config)
    probes: list[tuple[str, Any]] = [(k, v) for k, vs in axes(spec).items() for v in vs]
    for key, dist in spec.distributions().items():
        probes.append((key, dist.args[0]))
    for key, value in probes:
        try:
            resolve(point_config_data(base, Point(0, 0, None, {key: value})), config.file)
        except ConfigError as err:
            where = "campaign.vary" if key in spec.vary else "campaign.grid"
            raise ConfigError(f"{where}.{key}", f"a value the config accepts ('{err.key}' "
                              f"must be {err.expected})", value, config.file) from None


def run_campaign(config: Config, spec: CampaignSpec, out_dir: str | Path,
                 progress: Callable[[int, int], None] | None = None,
                 on_dashboard: Callable[[str], None] | None = None) -> CampaignResult:
    """Run (or resume) the campaign ``spec`` on ``config`` into ``out_dir``: points already
    finished there are read, the others run; ``progress(done, total)`` as points finish;
    ``on_dashboard(address)`` when ``spec.dashboard`` and the cluster has one. The
    summary is written even when Ctrl-C cuts the campaign short (then KeyboardInterrupt
    propagates)."""
    check_campaign(config, spec)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = base_data(config)
    points = build_points(spec)
    result = CampaignResult(out, spec, points)
    write_json(out / CAMPAIGN_FILE, {"config": config.file,
                                     "campaign": dataclasses.asdict(spec),
                                     "points": [p.to_data() for p in points]})
    remove_parts(out)
    todo = []
    for point in points:
        row = read_row(point_dir(out, point))
        if row is None:
            todo.append(point)
        else:
            result.rows.append(row)
    result.resumed = len(result.rows)
    if progress is not None:
        progress(len(result.rows), len(points))

    def done(row: dict[str, Any]) -> None:
        result.rows.append(row)
        result.ran += 1
        if progress is not None:
            progress(len(result.rows), len(points))

    try:
        if config.has_devices:
            run_bench_points(base, config.file, todo, out, done, config.flags)
        else:
            run_points(base, config.file, todo, out, done, spec.workers, spec.scheduler,
                       spec.dashboard, on_dashboard)
    except KeyboardInterrupt:
        result.interrupted = True
        raise
    finally:  # the point directories are the truth (a result may be still on its way)
        result.rows = [row for row in map(read_row, (point_dir(out, p) for p in points))
                       if row is not None]
        write_summary(out, result.rows, result.params,
                      {"config": config.file, "campaign": dataclasses.asdict(spec),
                       "points": len(points), "interrupted": result.interrupted})
    return result


def redraw(out_dir: str | Path) -> list[Path]:
    """Redraw the figures of the campaign directory ``out_dir`` from its ``campaign.json`` and
    ``summary.parquet`` (``hil report``)."""
    from hil.campaign.figures import draw_campaign_figures

    out = Path(out_dir)
    described = read_json(out / CAMPAIGN_FILE)
    spec = CampaignSpec(**{k: v for k, v in described["campaign"].items()
                           if k in ("controllers", "grid", "monte_carlo", "vary", "seed")})
    return draw_campaign_figures(read_summary(out), axes(spec), list(spec.vary), out,
                                 Path(described["config"]).stem)
