"""The layering rule of docs/develop.md, read from the source: ``drivers`` never imports ``hil``;
``plant`` and ``controller`` are pure computation (no I/O, nothing from the bench or the
drivers); no import cycle between any two first-party files; hil's own subpackages stack in
the order of :data:`HIL_LAYERS`; and an import written inside a function is one of
:data:`FUNCTION_IMPORTS`, each with its reason."""

from __future__ import annotations

import ast
import functools
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TypeGuard

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]

IO_MODULES = {
    "os", "io", "socket", "select", "selectors", "subprocess", "multiprocessing", "threading",
    "asyncio", "serial", "snap7", "pymodbus", "shutil", "tempfile", "pathlib", "signal",
    "mmap", "ctypes", "logging", "urllib", "http", "sys", "time", "yaml", "csv", "json",
    "pickle", "sqlite3", "matplotlib", "rich",
}
"""Top-level modules that do I/O (or read the clock, or touch the process) by their nature."""


def imported_modules(path: Path) -> set[str]:
    """Every absolute module name a file imports, anywhere in it (functions included)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module)
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "import_module"
              and node.args and isinstance(node.args[0], ast.Constant)):
            names.add(str(node.args[0].value))
    return names


def sources(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def violations(package: str, forbidden: set[str]) -> list[str]:
    found = []
    for path in sources(package):
        for name in imported_modules(path):
            if name.split(".")[0] in forbidden:
                found.append(f"{path.relative_to(ROOT)} imports {name}")
    return found


def test_the_reader_sees_imports_inside_functions_and_by_import_module(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text("import math\n"
                     "def f():\n    from hil.cli import main\n"
                     "    import importlib\n    importlib.import_module('hil.bench.runner')\n")
    assert imported_modules(probe) == {"math", "hil.cli", "importlib", "hil.bench.runner"}


@pytest.mark.parametrize("package", ["plant", "controller", "drivers", "hil"])
def test_every_package_has_sources(package: str) -> None:
    assert len(sources(package)) >= 5


def test_drivers_import_nothing_from_hil_nor_the_controller() -> None:
    # the emulators may use plant's actuator physics (the load a propeller feels)
    assert violations("drivers", {"hil", "controller"}) == []


@pytest.mark.parametrize("package", ["plant", "controller"])
def test_plant_and_controller_are_pure_computation(package: str) -> None:
    assert violations(package, IO_MODULES | {"hil", "drivers"}) == []


TRANSPORTS = ("drivers.s7", "drivers.feetech", "drivers.modbus")
"""The folders of drivers that carry a protocol; the device models sit beside them."""


def test_the_device_models_are_pure_and_know_no_transport() -> None:
    """drivers/models (the PROFIdrive words, the V90, the bench's PLC program, the servo's
    shaft) is used by every transport that carries it, and imports none of them."""
    found = [f"{path.relative_to(ROOT)} imports {name}"
             for path in sorted((ROOT / "drivers" / "models").rglob("*.py"))
             for name in imported_modules(path)
             if name.split(".")[0] in IO_MODULES | {"hil", "controller"}
             or name.startswith(TRANSPORTS)]
    assert len(sorted((ROOT / "drivers" / "models").rglob("*.py"))) >= 5
    assert found == []


def test_plant_knows_nothing_of_the_controller() -> None:
    assert violations("plant", {"controller"}) == []


# -- the file-level import graph of the whole project ----------------------------------------

PACKAGE_ROOTS = {"hil": ROOT, "plant": ROOT, "controller": ROOT, "drivers": ROOT,
                 "los_pid": ROOT / "examples" / "los_pid"}
"""Every first-party top-level package and the directory it sits in (the example plug-in too)."""

HIL_LAYERS = (
    ("errors", "tick", "shown_units"),
    ("config", "controllers", "vehicles"),
    ("data",),
    ("realtime",),
    ("sim", "bench"),
    ("campaign", "identify"),
    ("web",),
    ("cli", "api", "__init__", "__main__"),
)
"""hil's own stack, from the bottom: the exception tree, the tick's named fields and how their
units are shown to a person; a config
and what its names mean (controllers, vehicles); run directories; clocks and shared memory; the
simulation and the real-time bench; campaigns over runs and the identification of a device
from its runs; the command line and the Python API
(``hil/__init__.py`` is the API's door, ``hil/__main__.py`` the command's for ``python -m
hil``). A module may import its own layer and those below, never one above. Each entry is a
subpackage or a module of ``hil`` (``hil.<entry>``)."""


@dataclass(frozen=True)
class Found:
    """One module a file imports (``target``: a first-party one as the module it resolves to,
    a relative import made absolute) and where (``line``; ``function`` when the import is
    written inside one)."""

    target: str
    first_party: bool
    line: int
    function: str | None


def project_modules() -> dict[str, Path]:
    """Every first-party module by dotted name (a package by its own name)."""
    modules = {}
    for package, base in PACKAGE_ROOTS.items():
        for path in sorted((base / package).rglob("*.py")):
            parts = path.relative_to(base).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            modules[name] = path
    return modules


@functools.cache
def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), filename=str(path))


def _is_type_checking(node: ast.AST) -> TypeGuard[ast.If]:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


Written = tuple[str, list[str], int, str | None]
"""An import as written: module, the names taken from it, line, enclosing function."""


def _written_imports(tree: ast.AST, package: str) -> Iterator[Written]:
    """``(module, names, line, function)`` of every import statement and
    ``importlib.import_module("constant")`` call, leaving out the body of ``if TYPE_CHECKING:``;
    relative imports are made absolute against ``package``."""

    def walk(node: ast.AST, function: str | None) -> Iterator[Written]:
        for child in ast.iter_child_nodes(node):
            if _is_type_checking(child):
                for branch in child.orelse:
                    yield from walk_one(branch, function)
                continue
            yield from walk_one(child, function)

    def walk_one(child: ast.AST, function: str | None) -> Iterator[Written]:
        if isinstance(child, ast.Import):
            for alias in child.names:
                yield alias.name, [], child.lineno, function
        elif isinstance(child, ast.ImportFrom):
            module = child.module or ""
            if child.level:
                parts = package.split(".")
                parts = parts[:len(parts) - (child.level - 1)]
                module = ".".join([*parts, module] if module else parts)
            yield module, [alias.name for alias in child.names], child.lineno, function
        elif (isinstance(child, ast.Call) and getattr(child.func, "attr", "") == "import_module"
              and child.args and isinstance(child.args[0], ast.Constant)):
            yield str(child.args[0].value), [], child.lineno, function
        if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            name = getattr(child, "name", "<lambda>")
            function = f"{function}.{name}" if function else name
        yield from walk(child, function)

    yield from walk(tree, None)


def imports_of(name: str, path: Path, modules: Mapping[str, Path]) -> list[Found]:
    """Every module the file ``path`` of module ``name`` imports: a first-party one as the
    module it resolves to (``first_party``), any other as written."""

    def resolve(candidate: str) -> str | None:
        while candidate and candidate not in modules:
            candidate = candidate.rpartition(".")[0]
        return candidate or None

    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for module, names, line, function in _written_imports(_tree(path), package):
        targets = {resolve(c) for c in [f"{module}.{n}" for n in names] or [module]}
        targets.discard(None)
        for target in sorted(t for t in targets if t is not None) or [module]:
            found.append(Found(target, target in modules, line, function))
    return found


def all_imports(modules: dict[str, Path]) -> dict[str, list[Found]]:
    """For each first-party module, the first-party modules it imports (itself left out)."""
    return {name: [f for f in imports_of(name, path, modules)
                   if f.first_party and f.target != name]
            for name, path in modules.items()}


def find_cycle(graph: Mapping[str, Iterable[str]]) -> list[str] | None:
    """One cycle of ``graph`` as ``[a, b, ..., a]``, or None when it has none."""
    state: dict[str, int] = {}   # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt):], nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def import_graph() -> dict[str, set[str]]:
    found = all_imports(project_modules())
    return {name: {f.target for f in imports} for name, imports in found.items()}


def test_the_graph_reader_resolves_relative_imports_and_skips_type_checking(tmp_path: Path
                                                                           ) -> None:
    tree = ast.parse("from typing import TYPE_CHECKING\nfrom . import b\nfrom ..c import d\n"
                     "if TYPE_CHECKING:\n    import e\nelse:\n    import f\n"
                     "def g():\n    import h\n")
    assert [(m, n, f) for m, n, _, f in _written_imports(tree, "p.q")] == [
        ("typing", ["TYPE_CHECKING"], None), ("p.q", ["b"], None), ("p.c", ["d"], None),
        ("f", [], None), ("h", [], "g")]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_the_graph_covers_every_package() -> None:
    graph = import_graph()
    for package in PACKAGE_ROOTS:
        assert any(name.split(".")[0] == package for name in graph), package
    assert "hil.cli.common" in graph["hil.cli.run"]
    assert "hil.config.loader" in graph["hil.config.checks"]


def test_no_import_cycle_between_files() -> None:
    """No first-party file imports, at module level or inside a function, a file that imports
    it back, directly or through others (a cycle means a piece belongs in a third file, lower
    down); imports under ``if TYPE_CHECKING:`` do not count."""
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def hil_layer(module: str) -> int:
    """The place in :data:`HIL_LAYERS` of a module of hil (0 at the bottom)."""
    part = module.split(".")[1] if "." in module else "__init__"
    for level, names in enumerate(HIL_LAYERS):
        if part in names:
            return level
    raise AssertionError(f"{module} is in no layer of HIL_LAYERS: place hil.{part} there")


def test_every_part_of_hil_has_a_layer() -> None:
    parts = {name.split(".")[1] if "." in name else "__init__"
             for name in project_modules() if name.split(".")[0] == "hil"}
    declared = {name for names in HIL_LAYERS for name in names}
    assert parts == declared


def test_hil_lower_layers_never_import_higher_ones() -> None:
    upward = []
    for name, found in all_imports(project_modules()).items():
        if name.split(".")[0] != "hil":
            continue
        for f in found:
            if f.target.split(".")[0] == "hil" and hil_layer(f.target) > hil_layer(name):
                upward.append(f"{name} (line {f.line}) imports {f.target}")
    assert upward == []


# -- imports written inside functions --------------------------------------------------------

_COMMAND = ("a command's handler imports what the command runs when it runs, so that `hil --help` "
            "and the other commands do not load the simulation, the bench, matplotlib, pyarrow "
            "or dask")
_PARALLEL = ("this file is being reworked by a parallel change; nothing (no cycle, no cost) keeps "
             "these imports in their functions: move them to module level once it has landed")

FUNCTION_IMPORTS: dict[str, tuple[str, frozenset[str]]] = {
    "hil/__init__.py": ("PEP 562: `import hil` (and `import hil.errors` in a bench process) "
                        "stays light, the API is imported on its first use",
                        frozenset({"hil.api"})),
    "hil/cli/run.py": (_COMMAND, frozenset({"hil.bench.runner", "hil.controllers",
                                            "hil.data.report", "hil.sim.run"})),
    "hil/cli/scope.py": (_COMMAND + "; Bokeh (the web extra) only when a page is served",
                         frozenset({"hil.web.feed", "hil.web.server"})),
    "hil/cli/compare.py": (_COMMAND, frozenset({"hil.controllers", "hil.sim.compare"})),
    "hil/cli/check.py": (_COMMAND, frozenset({"hil.bench.actuation", "controller.allocators"})),
    "hil/cli/report.py": (_COMMAND, frozenset({"hil.bench.rebuild", "hil.data.report",
                                               "hil.sim.compare", "hil.campaign.sweep",
                                               "hil.web.views"})),
    "hil/cli/view.py": (_COMMAND + "; Bokeh (the web extra) only when a page is served",
                        frozenset({"hil.web.server", "hil.web.views"})),
    "hil/cli/export.py": (_COMMAND, frozenset({"hil.data.parquet_ticks",
                                               "hil.data.export_formats"})),
    "hil/data/export_formats.py": ("npTDMS and mcap are the optional `export` extra: each "
                                   "format's writer imports its own, so the other format and "
                                   "the module work without it",
                                   frozenset({"nptdms", "mcap.writer"})),
    "hil/cli/probe.py": (_COMMAND, frozenset({"hil.bench.probe"})),
    "hil/cli/excite.py": (_COMMAND, frozenset({"hil.identify.signals", "hil.identify.stream"})),
    "hil/cli/identify.py": (_COMMAND, frozenset({"hil.identify.fit", "hil.identify.kinds",
                                                 "hil.identify.profile",
                                                 "hil.identify.recording"})),
    "hil/cli/replay.py": (_COMMAND, frozenset({"numpy", "hil.identify.fit",
                                               "hil.identify.recording",
                                               "hil.identify.stream"})),
    "hil/cli/sweep.py": (_COMMAND, frozenset({"hil.campaign.figures", "hil.campaign.points",
                                              "hil.campaign.summary", "hil.campaign.sweep"})),
    "hil/bench/runner.py": ("matplotlib only when a run draws its figures (a plotting failure "
                            "is then a notice, not a failed run)",
                            frozenset({"hil.data.bench_figures", "hil.data.report"})),
    "hil/campaign/sweep.py": ("matplotlib only when hil report redraws a campaign's figures",
                              frozenset({"hil.campaign.figures"})),
    "hil/campaign/execute.py": ("dask.distributed (seconds to import) only when the points run "
                                "on a cluster", frozenset({"distributed"})),
    "hil/data/record.py": ("pyarrow only when a run writes a Parquet table: what imports the "
                           "recorder's names (the CLI, the bench's processes, the CSV writer's "
                           "child) does not load it", frozenset({"hil.data.parquet_ticks",
                                                                 "hil.data.shared_ticks"})),
    "hil/data/rundir.py": ("the CSV writer's child imports the reader's names and starts "
                           "without numpy, yaml or pyarrow (the module's docstring)",
                           frozenset({"numpy", "yaml", "hil.data.parquet_ticks"})),
    "plant/paths.py": ("scipy.interpolate takes ~0.5 s to import, and only a waypoints path "
                       "needs it (every bench process and hil command would pay it)",
                       frozenset({"scipy.interpolate"})),
    "hil/bench/controller_process.py": (_PARALLEL, frozenset({
        "drivers.registry", "hil.controllers", "plant.paths", "hil.bench.fault_injection"})),
    "hil/bench/supervisor.py": (_PARALLEL, frozenset({"hil.bench.safety", "drivers.registry"})),
}
"""The imports written inside a function, by file, each file's with its reason: every other
import is at module level, where a reader of the file sees what it depends on (and where a
cycle shows at once). A first-party module is named as the file it resolves to, any other as
written."""


def function_imports() -> dict[str, list[Found]]:
    """Every import written inside a function (``if TYPE_CHECKING:`` left out), by file."""
    found: dict[str, list[Found]] = {}
    modules = project_modules()
    for name, path in modules.items():
        inside = [f for f in imports_of(name, path, modules) if f.function]
        if inside:
            found[str(path.relative_to(ROOT))] = inside
    return found


def test_imports_inside_functions_are_only_the_listed_ones() -> None:
    unlisted = [f"{path}:{f.line} {f.function}() imports {f.target}"
                for path, imports in function_imports().items() for f in imports
                if f.target not in FUNCTION_IMPORTS.get(path, ("", frozenset()))[1]]
    assert unlisted == [], ("an import inside a function that FUNCTION_IMPORTS does not list "
                            "(move it to module level, or list it with its reason)")


def test_every_listed_function_import_is_still_there_and_has_a_reason() -> None:
    found = {(path, f.target) for path, imports in function_imports().items()
             for f in imports}
    stale = [f"{path}: {module}" for path, (_, allowed) in FUNCTION_IMPORTS.items()
             for module in sorted(allowed) if (path, module) not in found]
    assert stale == []
    assert all(reason.strip() for reason, _ in FUNCTION_IMPORTS.values())
