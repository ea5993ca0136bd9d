"""Project-wide fixtures: every test fails if it leaks a thread, a child process or a file
descriptor (socket, pty) — python-can's habit."""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from multiprocessing import resource_tracker
from pathlib import Path

import pytest

from drivers import registry
from hil.bench.child import start_fork_server

LEAK_GRACE_S = 2.0
"""How long a test's resources may take to wind down after it returns [s]."""


def _open_fds() -> set[int]:
    try:
        return {int(fd) for fd in os.listdir("/proc/self/fd")}
    except OSError:
        return set()


def _fd_target(fd: int) -> str:
    try:
        return os.readlink(f"/proc/self/fd/{fd}")
    except OSError:
        return "?"


def _children_of(pid: int) -> set[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return {int(p) for p in f.read().split()}
    except OSError:
        return set()


def _children() -> set[int]:
    """This process's descendants: the bench's children are the fork server's."""
    found: set[int] = set()
    todo = [os.getpid()]
    while todo:
        kids = _children_of(todo.pop()) - found
        found |= kids
        todo.extend(kids)
    return found


def _leaks(threads0: set[threading.Thread], fds0: set[int], kids0: set[int]
           ) -> list[str]:
    found = []
    threads = [t for t in threading.enumerate() if t not in threads0 and t.is_alive()]
    if threads:
        found.append(f"threads {[t.name for t in threads]}")
    # sockets, ptys and files count; pipes and anon inodes churn with pytest's own capture
    fds = [fd for fd in _open_fds() - fds0
           if _fd_target(fd).startswith(("socket:", "/"))]
    if fds:
        found.append(f"file descriptors {[_fd_target(fd) for fd in fds]}")
    kids = _children() - kids0
    if kids:
        found.append(f"child processes {sorted(kids)}")
    return found


@pytest.fixture(scope="session")
def matplotlib_fonts_loaded() -> None:
    """Matplotlib keeps its font file open for the life of the process (a cache, not a leak):
    a test module that draws requests this, so the file is open before the leak check counts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.set_title("warm-up")
    fig.canvas.draw()
    plt.close(fig)


@pytest.fixture(autouse=True)
def no_leaks(request: pytest.FixtureRequest) -> Iterator[None]:
    """Fail the test if it leaves a thread, socket, pty or child process behind."""
    if request.node.get_closest_marker("allow_leaks"):
        yield
        return
    threads0 = set(threading.enumerate())
    fds0 = _open_fds()
    kids0 = _children()
    yield
    deadline = time.monotonic() + LEAK_GRACE_S
    leaks = _leaks(threads0, fds0, kids0)
    while leaks and time.monotonic() < deadline:
        time.sleep(0.02)  # polling for resources to wind down, not synchronisation
        leaks = _leaks(threads0, fds0, kids0)
    if leaks:
        pytest.fail(f"test leaked {'; '.join(leaks)}", pytrace=False)


RegisterEntryPoint = Callable[[str, str, str], None]
"""``register(group, name, "module:attr")``: see :func:`entry_points`."""


@pytest.fixture
def entry_points(tmp_path: Path) -> Iterator[RegisterEntryPoint]:
    """Register entry points for one test the way an installed package does: a
    ``*.dist-info`` (METADATA + entry_points.txt) in a directory put on ``sys.path`` (spawned
    bench and emulator processes inherit it), with the registry's cache cleared before and
    after. Never a table mutated in place."""
    site = tmp_path / "site"
    dist_info = site / "hil_test_fakes-0.0.dist-info"
    dist_info.mkdir(parents=True)
    (dist_info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: hil-test-fakes\nVersion: 0.0\n", encoding="utf-8")
    groups: dict[str, dict[str, str]] = {}

    def register(group: str, name: str, target: str) -> None:
        groups.setdefault(group, {})[name] = target
        text = "".join(f"[{g}]\n" + "".join(f"{n} = {t}\n" for n, t in entries.items()) + "\n"
                       for g, entries in groups.items())
        (dist_info / "entry_points.txt").write_text(text, encoding="utf-8")
        registry.refresh()

    sys.path.insert(0, str(site))
    registry.refresh()
    try:
        yield register
    finally:
        sys.path.remove(str(site))
        registry.refresh()


def _process_caches() -> tuple[str, ...]:
    """Paths a library keeps open for the life of the process once loaded (not a leak)."""
    if "matplotlib" in sys.modules:
        import matplotlib

        return (str(matplotlib.get_data_path()),)
    return ()


@pytest.fixture(scope="module", autouse=True)
def no_module_leaks(request: pytest.FixtureRequest) -> Iterator[None]:
    """The same check around a whole module, after its module-scoped fixtures are torn down
    (what they start is invisible to the per-test check, which runs inside them)."""
    threads0 = set(threading.enumerate())
    fds0 = _open_fds()
    kids0 = _children()
    yield
    deadline = time.monotonic() + LEAK_GRACE_S

    def leaks() -> list[str]:
        caches = _process_caches()
        keep = {fd for fd in _open_fds() - fds0 if caches and _fd_target(fd).startswith(caches)}
        return _leaks(threads0, fds0 | keep, kids0)

    found = leaks()
    while found and time.monotonic() < deadline:
        time.sleep(0.02)  # polling for resources to wind down, not synchronisation
        found = leaks()
    if found:
        pytest.fail(f"module {request.module.__name__} leaked {'; '.join(found)} "
                    "(from a module-scoped fixture)", pytrace=False)


TIERS = ("unit", "transport", "bench")
"""A test file's tier (``pytestmark``, exactly one): ``unit`` runs in the test's process with
no child process, socket or pty; ``transport`` goes over a real transport (TCP loopback, a
pty, a pipe to a child process, the CLI in its own process); ``bench`` runs the real-time
bench (its plant and controller processes ticking). pyproject.toml describes them."""

REALTIME = "realtime"
"""The marker of a test whose assertions depend on timing (a latency, a detection time, a
rate kept): it runs alone, never beside another test (``tools/test.py``). Every bench test
is one."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Every test has exactly one tier; the bench tier is real-time."""
    for item in items:
        tiers = [tier for tier in TIERS if item.get_closest_marker(tier)]
        if len(tiers) != 1:
            raise pytest.UsageError(
                f"{item.path.name}: a test file declares exactly one tier with pytestmark "
                f"(one of {', '.join(TIERS)}; tests/conftest.py says which), {item.name} has "
                f"{tiers or 'none'}")
        if tiers[0] == "bench" and not item.get_closest_marker(REALTIME):
            item.add_marker(REALTIME)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "allow_leaks: skip the leak check (say why)")
    # multiprocessing's resource tracker is a process-wide helper started on first use of
    # shared memory or spawn; start it before any test so it is not counted as a leak
    resource_tracker.ensure_running()
    # and the fork server that the bench's children are forked from (it lives as long as
    # this process, as in any program that starts runs: not a leak of the first bench test).
    # A process forked from one that had started it (mutmut runs each mutant's tests in a
    # fork of its own process, which ran them once first) finds the server its parent's, not
    # its child: there it cannot be checked, and no bench test runs (tools/mutation.py)
    with contextlib.suppress(ChildProcessError):
        start_fork_server()
