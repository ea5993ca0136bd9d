"""The points of a campaign: every grid cell (controllers x grid axes) times every draw.

A point is the overrides it applies to the config (dotted key -> value) and its seed. Draw j
samples the same values and has the same seed in every grid cell, so the controllers and the
grid's values are compared on the same model errors and the same noise (common random
numbers). Everything derives from the campaign's seed: the same campaign gives the same points.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil.campaign.spec import CampaignSpec

CONTROLLER_KEY = "controller.name"


@dataclass(frozen=True)
class Point:
    """One run of a campaign: its position (``index``, grid ``cell``, ``draw``), the overrides
    it applies (``values``: dotted key -> value, in axis order) and its ``seed``."""

    index: int
    cell: int
    draw: int | None
    values: dict[str, Any] = field(default_factory=dict)
    seed: int = 0

    @property
    def key(self) -> str:
        """A short digest of the point's values and seed: what makes two points the same run."""
        text = json.dumps({"values": self.values, "seed": self.seed}, sort_keys=True,
                          default=str)
        return hashlib.sha1(text.encode()).hexdigest()[:8]

    @property
    def name(self) -> str:
        """The point's directory name, ``NNNN-<key>``."""
        return f"{self.index:04d}-{self.key}"

    def to_data(self) -> dict[str, Any]:
        """JSON-ready description (written to the point's ``point.json``)."""
        return {"index": self.index, "name": self.name, "cell": self.cell, "draw": self.draw,
                "seed": self.seed, "values": self.values}


def axes(spec: CampaignSpec) -> dict[str, list[Any]]:
    """The grid axes in order, the controllers first (as ``controller.name``)."""
    out: dict[str, list[Any]] = {}
    if spec.controllers:
        out[CONTROLLER_KEY] = list(spec.controllers)
    out.update({key: list(values) for key, values in spec.grid.items()})
    return out


def draw_seed(seed: int, draw: int) -> tuple[np.random.SeedSequence, int]:
    """The seed sequence draw ``draw`` samples its values from, and the draw's point seed."""
    values_seq, point_seq = np.random.SeedSequence([seed, draw]).spawn(2)
    return values_seq, int(point_seq.generate_state(1)[0])


def build_points(spec: CampaignSpec) -> list[Point]:
    """Every point of ``spec``, in a fixed order (grid cells in row-major order, draws inside)."""
    grid = axes(spec)
    distributions = spec.distributions()
    draws: list[tuple[int | None, dict[str, Any], int]] = []
    for j in range(spec.monte_carlo) if spec.monte_carlo else [None]:
        values_seq, point_seed = draw_seed(spec.seed, 0 if j is None else j)
        rng = np.random.default_rng(values_seq)
        draws.append((j, {key: d.sample(rng) for key, d in distributions.items()}, point_seed))
    points: list[Point] = []
    cells = itertools.product(*grid.values()) if grid else iter([()])
    for cell, combo in enumerate(cells):
        fixed = dict(zip(grid, combo, strict=True))
        for j, drawn, seed in draws:
            points.append(Point(len(points), cell, j, {**fixed, **drawn}, seed))
    return points
