"""The ``campaign:`` section of a config, and the distributions a Monte Carlo draw samples.

```yaml
campaign:
  controllers: [proposed, backstepping, sliding_mode]   # an axis (empty: the config's own)
  grid: {controller.lookahead_m: [1.5, 3.0, 6.0]}        # every combination of every axis
  monte_carlo: 50                                        # draws per grid cell (0: none)
  vary: {controller.model_error.m: "uniform(0.8, 1.2)"}  # what each draw samples
  seed: 1                                                # the campaign's seed
  workers: 0                                             # 0: one per core; 1: in this process
  scheduler: ""                                          # tcp://HOST:8786: an existing cluster
```

The keys of ``grid`` and ``vary`` are dotted config keys, as for ``--set``; a point's values
are applied to the config as overrides and validated like any config.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import yaml

from hil.controllers import controller_class
from hil.errors import ConfigError

DISTRIBUTIONS = "uniform(a,b), normal(mu,sigma) or choice(a,b,...)"

_CALL = re.compile(r"^\s*(uniform|normal|choice)\s*\((.*)\)\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class Distribution:
    """What one Monte Carlo draw samples for a key: ``uniform`` on [a, b], ``normal`` with mean
    and standard deviation, or ``choice`` among values (equally likely)."""

    kind: str
    args: tuple[Any, ...]

    def sample(self, rng: np.random.Generator) -> Any:
        """One value drawn with ``rng`` (a plain float, or one of the choices)."""
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "normal":
            return float(rng.normal(self.args[0], self.args[1]))
        return self.args[int(rng.integers(len(self.args)))]

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(str(a) for a in self.args)})"


def parse_distribution(text: str, key: str) -> Distribution:
    """``uniform(0.5, 3)`` and the like as a :class:`Distribution`; ConfigError on ``key``."""
    match = _CALL.match(str(text))
    if match is None:
        raise ConfigError(key, DISTRIBUTIONS, text)
    kind = match.group(1).lower()
    args = tuple(parse_values(match.group(2)))
    if kind == "choice":
        if not args:
            raise ConfigError(key, "choice(a,b,...) with at least one value", text)
        return Distribution(kind, args)
    if len(args) != 2 or not all(_is_number(a) for a in args):
        raise ConfigError(key, f"{kind}(a,b) with two numbers", text)
    a, b = (float(x) for x in args)
    if kind == "uniform" and not a <= b:
        raise ConfigError(key, "uniform(a,b) with a <= b", text)
    if kind == "normal" and not b >= 0.0:
        raise ConfigError(key, "normal(mu,sigma) with sigma >= 0", text)
    return Distribution(kind, (a, b))


def parse_values(text: str) -> list[Any]:
    """``"10, 20, fast"`` as ``[10, 20, "fast"]``: comma-separated values, each read as YAML."""
    if not text.strip():
        return []
    try:
        values = yaml.safe_load(f"[{text}]")
    except yaml.YAMLError:
        values = None
    if not isinstance(values, list):
        return [v.strip() for v in text.split(",")]
    return values


def _is_number(value: Any) -> bool:
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(float(value)))


@dataclass(frozen=True)
class CampaignSpec:
    """The points of a campaign and where they run (the ``campaign:`` section)."""

    controllers: list[str] = field(default_factory=list, metadata={
        "doc": "controllers to run every point with (an axis); empty: the config's controller",
        "unit": ""})
    grid: dict[str, list[Any]] = field(default_factory=dict, metadata={
        "doc": "grid axes: dotted config key -> the values it takes (every combination runs)",
        "unit": ""})
    monte_carlo: int = field(default=0, metadata={
        "doc": "Monte Carlo draws per grid cell (0: no draws)", "unit": "", "min": 0,
        "max": 1_000_000})
    vary: dict[str, str] = field(default_factory=dict, metadata={
        "doc": f"what each draw samples: dotted config key -> {DISTRIBUTIONS}", "unit": ""})
    seed: int = field(default=0, metadata={
        "doc": "the campaign's seed (draws and each point's seed derive from it)", "unit": "",
        "min": 0})
    workers: int = field(default=0, metadata={
        "doc": "dask workers of the embedded cluster (0: one per core; 1: in this process)",
        "unit": "", "min": 0, "max": 4096})
    scheduler: str = field(default="", metadata={
        "doc": "address of an existing dask scheduler (tcp://HOST:8786); empty: embedded",
        "unit": ""})
    dashboard: bool = field(default=False, metadata={
        "doc": "serve dask's dashboard of the embedded cluster on 127.0.0.1 (a free port; "
               "hil sweep prints its address)", "unit": ""})

    def __post_init__(self) -> None:
        for i, name in enumerate(self.controllers):
            try:  # a registered name or an import path that keeps the contract
                controller_class(name)
            except ConfigError as err:
                raise ConfigError(f"campaign.controllers.{i}", err.expected, name) from None
        if len(set(self.controllers)) != len(self.controllers):
            raise ConfigError("campaign.controllers", "a list without repeats",
                              self.controllers)
        for key, values in self.grid.items():
            if not values:
                raise ConfigError(f"campaign.grid.{key}", "a non-empty list of values", values)
            if key == "controller.name" and self.controllers:
                raise ConfigError("campaign.grid.controller.name",
                                  "absent when campaign.controllers is given", values)
        for key, text in self.vary.items():
            parse_distribution(text, f"campaign.vary.{key}")
            if key in self.grid:
                raise ConfigError(f"campaign.vary.{key}", "a key that is not also a grid axis",
                                  text)
        if self.vary and self.monte_carlo == 0:
            raise ConfigError("campaign.monte_carlo", "at least 1 when campaign.vary is given",
                              0)
        if self.scheduler and not re.match(r"^(tcp|tls|inproc|ucx)://\S+$", self.scheduler):
            raise ConfigError("campaign.scheduler", "a scheduler address such as "
                              "tcp://HOST:8786", self.scheduler)

    def distributions(self) -> dict[str, Distribution]:
        """``vary`` parsed, in the order given."""
        return {key: parse_distribution(text, f"campaign.vary.{key}")
                for key, text in self.vary.items()}
