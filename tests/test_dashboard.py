"""The live dashboard renders a snapshot's contents, and stays out of the way when off."""

from __future__ import annotations

import io
import math
import re
from typing import Any

import pytest
from rich.console import Console
from rich.text import Text

from hil.bench.dashboard import (
    Dashboard,
    ProgressLines,
    live_enabled,
    render_dashboard,
)

pytestmark = pytest.mark.unit

RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
"""rad/s -> rpm, written here (not the code's constant)."""

SNAPSHOT: dict[str, Any] = {
    "t": 12.0, "duration_s": 30.0, "tick": 1200, "rate_hz": 100.0, "status": "running",
    "x": 8.123, "y": -3.456, "psi": 1.2, "u": 0.93, "v": 0.012, "r": 0.05,
    "u_d": 1.0, "r_d": 0.04, "x_e": 0.0123, "y_e": -0.4567, "psi_e": 0.02,
    "tau_u": 121.5, "tau_r": -30.25, "tau_u_cmd": 133.0, "tau_r_cmd": -512.0,
    "propeller_speed_sp_rad_s": 104.7, "propeller_speed_rad_s": 99.9,
    "rudder_angle_sp_rad": 0.2, "rudder_angle_rad": 0.15,
    "overruns": 7, "lateness_p50_us": 13.0, "lateness_p99_us": 187.0, "lateness_max_us": 3012.0,
    "devices": {
        "propeller": {"ok": True, "state": "ok", "latency_p50_us": 301.0,
                      "latency_p99_us": 655.0, "requests": 1200, "errors": 0},
        "rudder": {"ok": False, "state": "timeout", "latency_p50_us": 88.0,
                   "latency_p99_us": 251.0, "requests": 1199, "errors": 4, "timeouts": 3,
                   "retries": 5, "reconnects": 1},
    },
}


def rendered(snapshot: dict[str, Any]) -> str:
    console = Console(record=True, width=150, file=io.StringIO())
    console.print(render_dashboard(snapshot))
    return console.export_text()


def test_every_quantity_of_the_snapshot_appears_in_its_display_unit() -> None:
    """Each value is matched on its own row, right after its label (distinct values, so that
    a row showing another quantity's value fails)."""
    s = {**SNAPSHOT, "x_e": 0.0345, "v": 0.012}
    text = rendered(s)
    deg, rpm = math.degrees, RAD_S_TO_RPM
    rows: list[tuple[str, list[str]]] = [
        ("position x, y [m]", [f"{s['x']:.2f}, {s['y']:.2f}"]),
        ("heading [deg]", [f"{deg(s['psi']):.1f}"]),
        ("surge u / u_d [m/s]", [f"{s['u']:.3f} / {s['u_d']:.2f}"]),
        ("sway v [m/s]", [f"{s['v']:.3f}"]),
        ("yaw rate r / r_d [deg/s]", [f"{deg(s['r']):.2f} / {deg(s['r_d']):.2f}"]),
        ("along-track x_e [m]", [f"{s['x_e']:.3f}"]),
        ("cross-track y_e [m]", [f"{s['y_e']:.3f}"]),
        ("heading psi_e [deg]", [f"{deg(s['psi_e']):.2f}"]),
        ("surge u - u_d [m/s]", [f"{s['u'] - s['u_d']:.3f}"]),
        ("overruns", ["7"]), ("lateness p50/p99 [us]", ["13/187"]),
        ("lateness max [us]", ["3012"]),
        ("propeller [rpm]", [f"{s['propeller_speed_sp_rad_s'] * rpm:.0f}",
                             f"{s['propeller_speed_rad_s'] * rpm:.0f}"]),
        ("rudder [deg]", [f"{deg(s['rudder_angle_sp_rad']):.2f}",
                          f"{deg(s['rudder_angle_rad']):.2f}"]),
        ("surge tau_u", [f"{s['tau_u']:.1f} N", f"{s['tau_u_cmd']:.1f} N"]),
        ("yaw tau_r", [f"{s['tau_r']:.1f} N m", f"{s['tau_r_cmd']:.1f} N m"]),
        ("propeller", ["ok", "301/655", "1200", "0"]),
        ("rudder", ["timeout", "88/251", "1199", "4", "5", "3", "1"]),
        ("elapsed", ["0:12", "remaining", "0:18"]),
    ]
    missing = [(label, cells) for label, cells in rows
               if not re.search(r"\s+".join(map(re.escape, [label, *cells])) + r"(\s|$)", text)]
    assert not missing, f"not on its row: {missing}\n{text}"
    for label in ("[m]", "[deg]", "[rpm]", "[us]"):
        assert label in text  # units are shown, not eaten as rich markup


def test_missing_nan_and_garbage_values_show_as_dashes() -> None:
    text = rendered({"x": float("nan"), "y": None, "u": "fast", "duration_s": 10.0,
                     "devices": {}})
    assert "nan" not in text.lower() and "fast" not in text
    assert "position x, y [m]" in text and "-, -" in text
    assert "no devices" in text
    assert "remaining 0:10" in text


def test_the_heading_is_shown_within_a_half_turn() -> None:
    text = rendered({"psi": 2 * math.pi + 0.5})  # the plant's heading is not wrapped
    assert f"{math.degrees(0.5):.1f}" in text and f"{math.degrees(2 * math.pi + 0.5):.1f}" \
        not in text
    assert f"{-math.degrees(0.5):.1f}" in rendered({"psi": -0.5})


def test_the_progress_follows_the_run_time() -> None:
    early = rendered({"t": 3.0, "duration_s": 600.0})
    late = rendered({"t": 599.0, "duration_s": 600.0})
    assert "elapsed 0:03" in early and "remaining 9:57" in early
    assert "elapsed 9:59" in late and "remaining 0:01" in late


def test_live_only_on_a_terminal_and_not_with_no_live() -> None:
    pipe = Console(file=io.StringIO())
    tty = Console(file=io.StringIO(), force_terminal=True)
    assert not live_enabled(False, pipe)
    assert live_enabled(False, tty)
    assert not live_enabled(True, tty)
    assert isinstance(Dashboard.for_cli("run", no_live=False, console=pipe), ProgressLines)
    assert isinstance(Dashboard.for_cli("run", no_live=True, console=tty), ProgressLines)
    live = Dashboard.for_cli("run", no_live=False, console=tty)
    assert live.enabled and not isinstance(live, ProgressLines)


def test_a_disabled_dashboard_writes_nothing() -> None:
    out = io.StringIO()
    with Dashboard("run", enabled=False, console=Console(file=out, force_terminal=True)) as dash:
        assert dash.update(SNAPSHOT, force=True) is False
    assert out.getvalue() == ""


def test_live_updates_are_throttled_and_the_last_snapshot_stays_on_screen() -> None:
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=150)
    with Dashboard("run", console=console, min_interval_s=3600.0) as dash:
        assert dash.update({**SNAPSHOT, "tick": 4242})
        assert not dash.update({**SNAPSHOT, "tick": 5353})  # too soon: skipped
        assert not dash.update({**SNAPSHOT, "tick": 6464})
        assert dash.redraws == 1
    screen = Text.from_ansi(out.getvalue()).plain
    assert "4243" in screen  # tick 4242: 4243 ticks done
    assert "5354" not in screen
    # stop() leaves the last snapshot on screen: tick 6464 is the 6465th tick done
    assert "6465" in screen.rsplit("ticks done", 1)[1]


def test_the_window_of_the_lateness_and_latency_figures_is_labelled() -> None:
    text = rendered({**SNAPSHOT, "stats_window": "last 1.0 s"})
    assert "lateness, latency over" in text and "last 1.0 s" in text
    assert "latency p50/p99 over the last 1.0 s; counters over the whole run" in text


def test_the_last_screen_shows_the_whole_run() -> None:
    """The newcomer's run: the last second had 41 us of lateness at most, the run 17,415 us;
    12000 ticks completed, the last one numbered 11999."""
    from hil.bench.runner import final_snapshot

    last = {**SNAPSHOT, "tick": 11999, "lateness_max_us": 41.0, "lateness_p99_us": 30.0,
            "stats_window": "last 1.0 s"}
    metrics = {"status": "completed", "ticks": 12000, "overruns": 9,
               "lateness_p50_us": 12.0, "lateness_p99_us": 250.0, "lateness_max_us": 17415.0,
               "devices": {"propeller": {"latency_p50_us": 310.0, "latency_p99_us": 990.0,
                                         "requests": 12000, "errors": 0, "retries": None}}}
    text = rendered(final_snapshot(last, metrics))
    assert "17415" in text and "12/250" in text and " 41 " not in text
    assert "310/990" in text and "11999" not in text
    assert text.split("ticks done", 1)[1].split()[0] == "12000"
    assert "latency p50/p99 and counters over the whole run" in text and "completed" in text


def _cells(text: str) -> list[str]:
    """The words of a rendered dashboard, the panel's border left out."""
    return [w for w in text.replace("│", " ").split() if not set(w) <= set("╭╮╰╯─━")]


@pytest.mark.parametrize("width", [80, 100, 120])
def test_a_narrow_terminal_shows_every_value_of_the_wide_layout(width: int) -> None:
    """At 80 columns and up nothing is cut or left out: every word of the 140-column layout
    is there (as often), none is clipped, and each label keeps its value on its row."""
    wide_values = {**SNAPSHOT, "x": -1234.5678, "y": 9876.54321, "stats_window": "last 1.0 s",
                   "devices": {**SNAPSHOT["devices"],
                               "tunnel_thruster": {"ok": True, "state": "ok",
                                                   "latency_p50_us": 12345.0,
                                                   "latency_p99_us": 99999.0,
                                                   "requests": 123456789, "errors": 0}}}

    def at(w: int) -> str:
        console = Console(record=True, width=w, file=io.StringIO())
        console.print(render_dashboard(wide_values))
        return console.export_text()

    wide, narrow = at(140), at(width)
    assert max(len(line) for line in narrow.splitlines()) <= width
    missing = [w for w in set(_cells(wide)) if _cells(narrow).count(w) < _cells(wide).count(w)]
    assert not missing, f"missing at {width} columns: {missing}\n{narrow}"
    assert "~" not in narrow and "…" not in narrow
    for label, value in (("position x, y [m]", "-1234.57, 9876.54"), ("overruns", "7"),
                         ("lateness max [us]", "3012"), ("cross-track y_e [m]", "-0.457"),
                         ("lateness, latency over", "last 1.0 s")):
        assert re.search(re.escape(label) + r"\s+" + re.escape(value) + r"(\s|$)", narrow), \
            (label, narrow)


def test_without_the_live_view_lines_say_the_start_progress_and_each_warning() -> None:
    out = io.StringIO()
    view = Dashboard.for_cli("hil bench: trial", no_live=True,
                             console=Console(file=out, force_terminal=True))
    assert out.getvalue() == ("hil bench: trial: starting (no live view: --no-live; a progress "
                              "line every 2 s)\n")
    quiet = {**SNAPSHOT, "overruns": 0, "devices": {"rudder": {"requests": 10, "errors": 0}}}
    for t in (0.0, 0.5, 1.0, 1.5, 2.0, 2.5):   # a snapshot every 0.5 s of run time
        view.update({**quiet, "t": t, "y_e": 0.1 + t})
    lines = out.getvalue().splitlines()[1:]
    assert lines == ["started: 30 s at 100 Hz; devices rudder",
                     "running: t 0.0/30 s, y_e 0.100 m, overruns 0, device errors 0 (rudder 0)",
                     "running: t 2.0/30 s, y_e 2.100 m, overruns 0, device errors 0 (rudder 0)"]
    trouble = {**quiet, "t": 2.7, "overruns": 3,
               "devices": {"rudder": {"requests": 11, "errors": 2, "timeouts": 1}}}
    view.update(trouble)
    view.update({**trouble, "t": 2.8})   # nothing new: nothing written
    assert out.getvalue().splitlines()[4:] == [
        "warning: t 2.7 s: 3 new overrun(s), 3 in all",
        "warning: t 2.7 s: rudder: errors +2 (2 in all), timeouts +1 (1 in all)"]
    view.update({**trouble, "t": 2.9, "status": "stopping"})   # a change of status: at once
    view.update({**trouble, "t": 3.0, "status": "completed"}, force=True)   # the last one
    view.stop()
    assert out.getvalue().splitlines()[6:] == [
        "stopping: t 2.9/30 s, y_e -0.457 m, overruns 3, device errors 2 (rudder 2)",
        "completed: t 3.0/30 s, y_e -0.457 m, overruns 3, device errors 2 (rudder 2)"]


@pytest.mark.parametrize("width", [80, 100])
def test_a_bench_of_two_devices_fits_an_80_by_24_terminal_whole(width: int) -> None:
    """Live crops a view taller than the terminal: on 24 rows the blank lines go, no value."""
    snapshot = {**SNAPSHOT, "stats_window": "last 1.0 s"}
    tall = Console(record=True, width=width, height=60, file=io.StringIO())
    short = Console(record=True, width=width, height=24, file=io.StringIO())
    for console in (tall, short):
        console.print(render_dashboard(snapshot))
    roomy, tight = tall.export_text(), short.export_text()
    assert len(tight.splitlines()) <= 24 < len(roomy.splitlines())
    assert sorted(_cells(tight)) == sorted(_cells(roomy))
