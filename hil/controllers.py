"""Which class a ``controller.name`` means, whether it keeps the contract, and building it.

``controller.name`` is either a name registered in the entry-point group ``hil.controllers``
(hil's own three are registered that way in pyproject.toml; a package adds its own in its
``[project.entry-points."hil.controllers"]``) or an import path ``"package.module:Class"``.
The class must keep the contract of :mod:`controller.contract`; its options section is
``controller.<Class.name>``, built into ``Class.Options`` by the config's schema validator.

Every mistake here is one sentence: a :class:`~hil.errors.ConfigError` on ``controller.name``
for a name that does not resolve or a class that breaks the contract (exit 2), a
:class:`~hil.errors.ControllerError` for a controller that fails while it runs (exit 4).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata as metadata
import inspect
import math
import numbers
import os
import re
import sys
from collections.abc import Mapping, Sequence
from typing import Any, cast

from controller.base import APPLIED_UNITS, DEMANDED_UNITS, GUIDANCE_UNITS, ControlOutput
from controller.contract import Controller, ControllerSetup, Diagnostic
from controller.spec import ControllerSpec
from drivers import registry
from hil.config import schema
from hil.errors import ConfigError, ControllerError
from hil.tick import reserved_columns
from plant.params import InputLimits, VehicleParams
from plant.paths import Path

GROUP = "hil.controllers"
"""Entry-point group: a controller's registered name -> its class (``module:Class``)."""

KEY = "controller.name"

RESERVED_COLUMNS = reserved_columns()
"""Tick columns the simulation and the bench record themselves (the measured state's too):
no diagnostic may take one (:func:`hil.tick.reserved_columns`)."""

_IDENTIFIER = re.compile(r"[a-z_][a-z0-9_]*")


def registered() -> Mapping[str, metadata.EntryPoint]:
    """The registered controllers by name, from every installed distribution (the first on
    ``sys.path`` wins a name given twice), read as the device backends are
    (:func:`drivers.registry.registered`, cached: :func:`refresh` after installing one)."""
    return registry.registered(GROUP)


def refresh() -> None:
    """Forget the entry points read so far (and importlib's path caches)."""
    registry.refresh()


def _known() -> str:
    names = ", ".join(map(repr, sorted(registered()))) or "none registered (is hil installed?)"
    return f"a registered controller ({names}) or an import path 'package.module:Class'"


def _import_path() -> str:
    """Where an import path is looked for, in words: whether the working directory is on
    ``sys.path`` (the ``hil`` command puts it there, as ``python -m`` does)."""
    cwd = os.getcwd()
    on_it = cwd in sys.path or "" in sys.path
    return (f"looked in the working directory {cwd} and sys.path" if on_it else
            f"looked in sys.path, which does not hold the working directory {cwd}")


def controller_class(name: str) -> type[Controller]:
    """The class ``name`` means (registered name or ``module:Class``), checked against the
    contract; ConfigError on ``controller.name`` otherwise."""
    if ":" in name:
        module_name, _, attr = name.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as err:
            raise ConfigError(KEY, f"{_known()}; module {module_name!r} cannot be imported "
                              f"({err}; {_import_path()})", name) from None
        cls = getattr(module, attr, None)
        if cls is None:
            raise ConfigError(KEY, f"{_known()}; module {module_name!r} has no {attr!r}",
                              name) from None
    else:
        entry = registered().get(name)
        if entry is None:
            raise ConfigError(KEY, _known(), name)
        try:
            cls = entry.load()
        except (ImportError, AttributeError) as err:
            raise ConfigError(KEY, f"a loadable controller; its entry point {entry.value!r} "
                              f"fails ({err})", name) from None
    problem = contract_problem(cls)
    if problem is None and ":" not in name and cls.name != name:
        problem = f"it is registered as {name!r} but its name is {cls.name!r}"
    if problem:
        raise ConfigError(KEY, f"a class that keeps the controller contract "
                          f"(docs/controllers.md); {problem}", name)
    return cast("type[Controller]", cls)


METHOD_CALLS: tuple[tuple[str, tuple[tuple[object, ...], ...], str], ...] = (
    ("step", ((0.0, ()),), "(t, state)"),
    ("reset", ((0.0, ()), (0.0, (), 0.0)), "(t0, state, w0=0.0)"),
)
"""How the simulation and the bench call a controller's methods (after ``self``): each
method's argument lists, and the form the sentence names."""


def contract_problem(cls: object) -> str | None:
    """What ``cls`` lacks of the contract of :mod:`controller.contract`, or None."""
    if not isinstance(cls, type):
        return f"{cls!r} is not a class"
    label = cls.__qualname__
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not _IDENTIFIER.fullmatch(name):
        return f"{label}.name must be a lower-case identifier (its options section)"
    options = getattr(cls, "Options", None)
    if not (isinstance(options, type) and dataclasses.is_dataclass(options)):
        return f"{label}.Options must be a dataclass of its options"
    diagnostics = getattr(cls, "diagnostics", None)
    if not isinstance(diagnostics, tuple) or not all(
            isinstance(d, tuple) and len(d) == 3 and all(isinstance(x, str) for x in d)
            for d in diagnostics):
        return f"{label}.diagnostics must be a tuple of Diagnostic(name, unit, doc)"
    names = [d[0] for d in diagnostics]
    clash = sorted(set(names) & RESERVED_COLUMNS) or sorted(
        n for n in set(names) if names.count(n) > 1 or not n.isidentifier())
    if clash:
        return f"{label}.diagnostics may not use the names {', '.join(clash)}"
    for method in ("reset", "step"):
        if not callable(getattr(cls, method, None)):
            return f"{label} has no {method}() method"
    for method, calls, form in METHOD_CALLS:
        try:
            signature = inspect.signature(getattr(cls, method))
        except ValueError:
            continue   # no signature to read (a C method): its call will tell
        for args in calls:
            try:
                signature.bind(None, *args)
            except TypeError:
                return f"{label}.{method}{form} is not how it is called ({signature} given)"
    try:
        inspect.signature(cls).bind(None, None)
    except TypeError:
        return f"{label}(options, setup) is not how its constructor is called"
    except ValueError:
        pass  # no signature to read (a C class): its call will tell
    return None


def section(spec: ControllerSpec, cls: type[Controller]) -> Any:
    """The options of ``cls`` in ``spec`` (its section ``controller.<name>``, or the
    defaults of ``cls.Options``)."""
    options = spec.sections.get(cls.name)
    return options if options is not None else cls.Options()


def diagnostics_of(name: str) -> tuple[Diagnostic, ...]:
    """The declared diagnostics of the controller ``name``."""
    return tuple(Diagnostic(*d) for d in controller_class(name).diagnostics)


def diagnostic_docs(name: str) -> dict[str, str]:
    """The meaning of each declared diagnostic of the controller ``name``, by column (what
    ``ticks.parquet`` records as the column's ``doc``)."""
    return {d.name: d.doc for d in diagnostics_of(name)}


def build_controller(spec: ControllerSpec, params: VehicleParams, path: Path,
                     limits: InputLimits, dt: float) -> Controller:
    """The controller ``spec.name`` run every ``dt`` [s] on ``path``, believing in the model
    ``spec.model_error.apply(params)``, with its options section from ``spec``."""
    cls = controller_class(spec.name)
    setup = ControllerSetup(spec.model_error.apply(params), path, limits, dt, spec.u_d,
                            spec.lookahead_m, spec.saturate_baselines)
    try:
        return cast("Controller", cast("Any", cls)(section(spec, cls), setup))
    except Exception as err:  # noqa: BLE001 - the plug-in's mistake, said in one sentence
        raise ControllerError(f"controller {spec.name}: building it raised "
                              f"{type(err).__name__}: {err}") from err


def step_fault(name: str, tick: int, t: float, err: BaseException) -> str:
    """The sentence for a controller that raised ``err`` in ``step`` (or ``reset``) at
    ``tick`` (time ``t`` [s])."""
    return f"controller {name} raised {type(err).__name__} {_at(tick, t)}: {err}"


def _at(tick: int, t: float) -> str:
    return f"at tick {tick} (t = {t:.3f} s)"


def _group(field: str) -> str:
    """What a recorded output field is, in the words of a fault's sentence."""
    if field in DEMANDED_UNITS or field in APPLIED_UNITS:
        return "input"
    return "guidance output" if field in GUIDANCE_UNITS else "diagnostic"


def output_fault(name: str, tick: int, t: float, out: object,
                 fields: Sequence[str]) -> str | None:
    """The sentence for what ``step`` returned at ``tick`` (time ``t`` [s]) when it is not a
    :class:`~controller.base.ControlOutput`, lacks one of ``fields`` (the standard outputs and
    the declared diagnostics, in the row's order) or holds one that is not a finite number
    (each such field named with its value); None when every field is a finite number.

    The simulation and the bench call it only when their per-tick screen of the output (one
    C-level sum of its fields, non-finite when any field is) fails, so a sum that overflowed
    on finite values is told apart here."""
    if not isinstance(out, ControlOutput):
        what = "None" if out is None else f"a {type(out).__qualname__}"
        return f"controller {name} returned {what}, not a ControlOutput, {_at(tick, t)}"
    bad: list[tuple[str, object]] = []
    for field in fields:
        try:
            value = getattr(out, field)
        except Exception as err:  # noqa: BLE001 - a missing field (or a property that raises)
            return step_fault(name, tick, t, err)
        try:
            finite = math.isfinite(value)
        except TypeError:   # not a real number: None, a string, a complex
            finite = False
        if not finite:
            bad.append((field, value))
    if not bad:
        return None
    groups = {_group(field) for field, _ in bad}
    real = all(isinstance(value, numbers.Real) for _, value in bad)
    adjective = "non-finite" if real else "non-numeric"
    what = f"a {adjective} {groups.pop()}" if len(groups) == 1 else f"{adjective} outputs"
    values = ", ".join(f"{field} = {value}" if real else f"{field} = {value!r}"
                       for field, value in bad)
    return f"controller {name} returned {what} {_at(tick, t)}: {values}"


SPEC_KEYS = tuple(f.name for f in dataclasses.fields(ControllerSpec) if f.name != "sections")
"""The keys of ``controller:`` that are not a controller's options section."""


def pop_sections(data: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``data`` (a config's top level) without the options sections under ``controller:``,
    and those sections by name."""
    controller = data.get("controller")
    if not isinstance(controller, Mapping):
        return dict(data), {}
    sections = {str(k): v for k, v in controller.items() if k not in SPEC_KEYS}
    rest = {k: v for k, v in controller.items() if k in SPEC_KEYS}
    return {**data, "controller": rest}, sections


def resolve_sections(spec: ControllerSpec, raw: Mapping[str, Any]) -> ControllerSpec:
    """``spec`` with each given options section built into its controller's ``Options``
    (ConfigError on ``controller.<key>`` naming what was expected), and the selected
    controller's section filled with its defaults."""
    selected = controller_class(spec.name)
    built: dict[str, Any] = {}
    for key, value in raw.items():
        if key == selected.name:
            cls: type[Controller] = selected
        elif key in registered():
            cls = controller_class(key)
        else:
            keys = ", ".join([*SPEC_KEYS, *sorted({selected.name, *registered()})])
            raise ConfigError(f"controller.{key}", f"one of {keys} (a controller setting or "
                              "the options section of a registered controller)", value)
        built[key] = schema.build(cls.Options, value, f"controller.{key}")
    return with_controller(dataclasses.replace(spec, sections=built), spec.name)


def with_controller(spec: ControllerSpec, name: str) -> ControllerSpec:
    """``spec`` running the controller ``name``, its options section filled with the defaults
    of its ``Options`` if ``spec`` has none (ConfigError on ``controller.name``)."""
    cls = controller_class(name)
    if cls.name in spec.sections:
        return dataclasses.replace(spec, name=name)
    return dataclasses.replace(spec, name=name,
                               sections={**spec.sections, cls.name: cls.Options()})


def controller_names(controllers: Sequence[str]) -> dict[str, str]:
    """Each of ``controllers`` (registered names or import paths) by the name its class
    gives, which names its run directory; a ConfigError when one does not resolve or two
    share a name (``a,a:A``). No file is touched: ``hil compare`` calls it before it makes
    its directory."""
    labels = {name: controller_class(name).name for name in controllers}
    if len(set(labels.values())) < len(labels):
        raise ConfigError("--controllers", "controllers of different names (each names its "
                          "run directory)", ",".join(controllers))
    return labels
