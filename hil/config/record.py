"""The ``record:`` section of a config: what a run writes beside its tick table
(:mod:`hil.data.record` writes it)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

RECORD_SECTION = "record"
"""The config's top-level section of :class:`RecordSpec`."""


@dataclass(frozen=True)
class RecordSpec:
    """The ``record:`` section of a config: what a run writes beside its ``ticks.parquet``
    (simulation, bench and a campaign's points alike)."""

    csv: bool = field(default=False, metadata={
        "doc": "also write ticks.csv when the run ends, beside ticks.parquet (the table hil "
               "export RUN_DIR writes; a killed run has none until that export)",
        "unit": ""})
    point_full_table: bool = field(default=False, metadata={
        "doc": "a campaign's point (hil sweep) records its whole tick table; false: the table "
               "at point_table_hz only (its metrics are of every tick all the same)",
        "unit": ""})
    point_table_hz: float = field(default=50.0, metadata={
        "doc": "the rate a campaign's point records its tick table at, when not the whole "
               "table: every n-th tick, n = controller.rate_hz / point_table_hz rounded (at "
               "least 1)", "unit": "Hz", "min": 1e-6})

    def every(self, rate_hz: float) -> int:
        """Which ticks a campaign's point at ``rate_hz`` [Hz] records: every n-th."""
        if self.point_full_table:
            return 1
        return max(1, round(rate_hz / self.point_table_hz))


def record_spec(sections: Mapping[str, Any]) -> RecordSpec:
    """The :class:`RecordSpec` of a config's ``sections`` (the defaults without one)."""
    spec = sections.get(RECORD_SECTION)
    return spec if isinstance(spec, RecordSpec) else RecordSpec()
