"""Cost of one live-dashboard frame in the supervisor, against the obvious rich layout.

The supervisor redraws the dashboard a few times a second on the CPU it shares with the
emulators, so a frame must be cheap. Measures one `Dashboard.update` (build + render + write to
a terminal console) of :mod:`hil.bench.dashboard`, and in the same run the same figures laid out as
nested rich Panels in a Table grid (the layout the dashboard started with) as the baseline.
Prints p50/p99 [ms], the ratio, and the share of one CPU at 5 Hz and 10 Hz.

    python benchmarks/bench_dashboard.py [--frames N]
"""

from __future__ import annotations

import argparse
import io
import statistics
import time
from collections.abc import Callable, Mapping
from typing import Any

from rich.console import Console, Group, RenderableType
from rich.live import Live
from rich.panel import Panel
from rich.table import Table

from hil.bench.dashboard import Dashboard

SNAPSHOT: dict[str, Any] = {
    "t": 12.0, "duration_s": 30.0, "tick": 1200, "rate_hz": 100.0, "status": "running",
    "x": 8.1, "y": -3.5, "psi": 1.2, "u": 0.93, "v": 0.012, "r": 0.05, "u_d": 1.0, "r_d": 0.04,
    "x_e": 0.012, "y_e": -0.46, "psi_e": 0.02, "tau_u": 121.5, "tau_r": -30.2,
    "tau_u_cmd": 133.0, "tau_r_cmd": -512.0, "propeller_speed_sp_rad_s": 104.7,
    "propeller_speed_rad_s": 99.9,
    "rudder_angle_sp_rad": 0.2, "rudder_angle_rad": 0.15, "overruns": 7, "lateness_p50_us": 13.0,
    "lateness_p99_us": 187.0, "lateness_max_us": 3012.0,
    "devices": {name: {"ok": True, "state": "ok", "latency_p50_us": 300.0,
                       "latency_p99_us": 650.0, "requests": 1200, "errors": 0, "retries": 0,
                       "timeouts": 0, "reconnects": 0} for name in ("propeller", "rudder")},
}


def nested_panels(s: Mapping[str, Any]) -> RenderableType:
    """The baseline: each group of figures a Panel of a grid, the panels in a grid."""
    def panel(title: str, keys: tuple[str, ...]) -> Panel:
        grid = Table.grid(padding=(0, 1))
        grid.add_column()
        grid.add_column(justify="right")
        for key in keys:
            grid.add_row(key, f"{s[key]:.3f}")
        return Panel(grid, title=title)

    top = Table.grid(expand=True)
    for _ in range(3):
        top.add_column(ratio=1)
    top.add_row(panel("vehicle", ("x", "y", "psi", "u", "v", "r")),
                panel("errors", ("x_e", "y_e", "psi_e")),
                panel("timing", ("tick", "overruns", "lateness_p50_us", "lateness_p99_us")))
    devices = Table()
    for column in ("device", "latency_p50_us", "latency_p99_us", "requests", "errors"):
        devices.add_column(column)
    for name, d in s["devices"].items():
        devices.add_row(name, *(str(d[k]) for k in ("latency_p50_us", "latency_p99_us",
                                                    "requests", "errors")))
    actuators = panel("actuators", ("propeller_speed_sp_rad_s", "propeller_speed_rad_s",
                                    "rudder_angle_sp_rad", "rudder_angle_rad"))
    return Panel(Group(top, actuators, Panel(devices)))


def frame_times(update: Callable[[int], None], frames: int) -> list[float]:
    times = []
    for k in range(frames):
        t0 = time.perf_counter()
        update(k)
        times.append(time.perf_counter() - t0)
    return sorted(times)


def terminal() -> Console:
    return Console(file=io.StringIO(), force_terminal=True, width=140, height=50)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    frames = parser.parse_args().frames

    dash = Dashboard("bench", console=terminal(), min_interval_s=0.0)
    with dash:
        ours = frame_times(lambda k: dash.update({**SNAPSHOT, "tick": k}), frames)
    with Live(console=terminal(), auto_refresh=False) as live:
        base = frame_times(lambda k: live.update(nested_panels({**SNAPSHOT, "tick": k}),
                                                 refresh=True), frames)

    def pct(values: list[float], q: float) -> float:
        return values[min(len(values) - 1, int(q * (len(values) - 1) + 0.5))] * 1e3

    for name, times in (("hil.bench.dashboard", ours), ("nested panels (baseline)", base)):
        print(f"{name:26s} p50 {pct(times, 0.5):7.2f} ms  p99 {pct(times, 0.99):7.2f} ms")
    ratio = statistics.median(ours) / statistics.median(base)
    print(f"ratio (median, ours / baseline): {ratio:.2f}")
    for hz in (5, 10):
        print(f"CPU share of one core at {hz:2d} Hz: {statistics.median(ours) * hz * 100:.1f} % "
              f"(baseline {statistics.median(base) * hz * 100:.1f} %)")


if __name__ == "__main__":
    main()
