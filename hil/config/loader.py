"""Load, override, validate and write back a bench configuration.

A config file is one YAML mapping. Its top-level keys are the fields of
:class:`~hil.config.scenario.Scenario` (plant, controller, path, ...), plus sections that are not
part of the scenario:

- ``devices:`` a mapping NAME -> {url: str, ...driver options}; the options are passed as they
  are to the driver (``drivers.registry``), which validates them (:func:`check_devices`);
- ``faults:`` a list, kept as it is for the fault injector;
- any section registered in :data:`SECTIONS` (``bench:`` for the real-time settings): built
  into its dataclass and validated like the scenario; an unregistered known section is kept
  as a plain mapping.

Every mistake is a :class:`~hil.errors.ConfigError` whose message names the file, the dotted
key path and what was expected.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hil.config import schema
from hil.config.overrides import apply_overrides
from hil.config.scenario import Scenario
from hil.errors import ConfigError

SECTIONS: dict[str, type | tuple[str, str] | None] = {
    "bench": ("hil.bench.settings", "BenchSettings"),
    "actuators": ("plant.actuators", "ActuatorSpec"),
    "campaign": ("hil.campaign.spec", "CampaignSpec"),
}
"""Top-level sections beyond the scenario, by name: a dataclass to build the section into,
a lazily imported ("module", "Class"), or None to keep the mapping as it is. Another module
registers its section with :func:`register_section`."""

OPAQUE_SECTIONS = ("devices", "faults")
"""Sections this module handles itself (see the module docstring)."""


def register_section(name: str, cls: type | tuple[str, str]) -> None:
    """Validate the top-level section ``name`` by building it into dataclass ``cls`` (or the
    ("module", "Class") it names, imported when a config is loaded)."""
    if name in OPAQUE_SECTIONS or name in schema.fields_of(Scenario):
        raise ValueError(f"section {name!r} is already taken")
    SECTIONS[name] = cls


@dataclass(frozen=True)
class DeviceSpec:
    """One entry of ``devices:``: its name, URL and the driver options (everything else)."""

    name: str
    url: str
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class Config:
    """A resolved configuration: the scenario, the devices and the other sections."""

    file: str
    scenario: Scenario
    devices: dict[str, DeviceSpec] = field(default_factory=dict)
    faults: list[Any] = field(default_factory=list)
    sections: dict[str, Any] = field(default_factory=dict)

    named: bool = False
    """Whether the file gave the scenario's ``name`` (else runs are named after the file)."""

    @property
    def name(self) -> str:
        """A short name for run directories: the scenario's name if the file gives one, else
        the config file's stem."""
        if self.named:
            return self.scenario.name
        return Path(self.file).stem or self.scenario.name

    @property
    def bench(self) -> Any:
        """The ``bench:`` section (its registered dataclass, a mapping, or None)."""
        return self.sections.get("bench")

    @property
    def has_devices(self) -> bool:
        return bool(self.devices)


class _StrictLoader(yaml.SafeLoader):
    """safe_load that refuses a key given twice in one mapping (the second silently wins
    otherwise)."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    loader.flatten_mapping(node)
    mapping: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in mapping:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark)
        mapping[key] = loader.construct_object(value_node, deep=True)
    return mapping


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """The YAML mapping in ``path``; ConfigError for a missing file or malformed YAML."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        reason = getattr(err, "strerror", None) or str(err)
        raise ConfigError("", "a readable YAML file", reason, file) from None
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = err.problem or err.context or "a syntax error"
        raise ConfigError("", f"valid YAML ({problem}{where})", None, file) from None
    except yaml.YAMLError as err:
        raise ConfigError("", f"valid YAML ({err})", None, file) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError("", "a mapping of sections", type(data).__name__, file)
    return data


def load_config(path: str | Path, overrides: Iterable[str] = ()) -> Config:
    """Read ``path``, apply the ``--set KEY=VALUE`` ``overrides`` and validate the result."""
    file = str(path)
    data = read_yaml(path)
    try:
        apply_overrides(data, overrides)
        return resolve(data, file)
    except ConfigError as err:
        raise err.with_file(file) from None


def resolve(data: Mapping[str, Any], file: str = "<config>") -> Config:
    """Validate the plain mapping ``data`` (a parsed config file) into a :class:`Config`."""
    scenario_keys = schema.fields_of(Scenario)
    known = [*scenario_keys, *OPAQUE_SECTIONS, *SECTIONS]
    for key in data:
        if key not in known:
            raise ConfigError(str(key), f"one of the sections {', '.join(known)}", key)
    scenario = schema.build(Scenario, {k: v for k, v in data.items() if k in scenario_keys})
    sections = {name: _build_section(name, spec, data[name])
                for name, spec in SECTIONS.items() if name in data}
    return Config(file=file, scenario=scenario, devices=_devices(data.get("devices")),
                  faults=_faults(data.get("faults")), sections=sections, named="name" in data)


def _build_section(name: str, spec: type | tuple[str, str] | None, value: Any) -> Any:
    if isinstance(spec, tuple):
        try:
            spec = getattr(importlib.import_module(spec[0]), spec[1])
        except (ImportError, AttributeError):
            spec = None  # the module that validates it is not there yet: keep it as given
    if spec is None:
        if value is not None and not isinstance(value, Mapping):
            raise ConfigError(name, "a mapping", value)
        return dict(value or {})
    assert isinstance(spec, type)
    return schema.build(spec, value, name)


def _devices(value: Any) -> dict[str, DeviceSpec]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError("devices", "a mapping of device names to {url: ..., options}", value)
    devices = {}
    for name, entry in value.items():
        key = f"devices.{name}"
        if not isinstance(entry, Mapping):
            raise ConfigError(key, "a mapping with at least a 'url'", entry)
        url = entry.get("url")
        if not isinstance(url, str) or not url.strip():
            raise ConfigError(f"{key}.url", "a device URL string (s7://..., /dev/tty..., "
                              "emu://MODEL)", url)
        options = {str(k): v for k, v in entry.items() if k != "url"}
        devices[str(name)] = DeviceSpec(str(name), url.strip(), options)
    return devices


def _faults(value: Any) -> list[Any]:
    if value is None:
        return []
    if not isinstance(value, list):
        raise ConfigError("faults", "a list", value)
    return list(value)


def check_devices(config: Config) -> list[str]:
    """Validate every device without contacting it: build its driver with ``from_url`` (no
    I/O). For ``emu://MODEL`` the emulator is built with ``from_options`` (no I/O) and the
    driver is checked against the emulator's ``planned_url()``. One line per device."""
    from drivers.registry import driver_class, emulator_model
    from drivers.wire import SerialLineUser, check_lines
    from hil.bench.settings import settings_of

    lines, uses = [], []
    try:
        for name, spec in config.devices.items():
            backend, url = driver_class(spec.url, name, spec.options)
            device = backend.from_url(url, name, spec.options)
            model = emulator_model(spec.url)
            where = f"emulator {model}" if model is not None else spec.url
            lines.append(f"{name}: {backend.__name__} at {where}")
            use = device.line_use() if isinstance(device, SerialLineUser) else None
            if use is not None:   # an emulator's pty is a line of its own
                uses.append(use if model is None else
                            dataclasses.replace(use, line=f"{use.line} ({model} of {name})"))
        if uses:
            rate = settings_of(config.sections.get("bench")).control_rate_hz
            lines.extend(check_lines(uses, rate))
    except ConfigError as err:
        raise err.with_file(config.file) from None
    return lines


def to_data(config: Config) -> dict[str, Any]:
    """The resolved config as plain YAML-ready data (every default written out)."""
    data: dict[str, Any] = _plain(dataclasses.asdict(config.scenario))
    for name, value in config.sections.items():
        data[name] = _plain(dataclasses.asdict(value) if dataclasses.is_dataclass(value)
                            and not isinstance(value, type) else value)
    if config.devices:
        data["devices"] = {name: {"url": d.url, **_plain(d.options)}
                           for name, d in config.devices.items()}
    if config.faults:
        data["faults"] = _plain(config.faults)
    return data


def to_yaml(config: Config) -> str:
    """The resolved config as YAML text, loadable again with :func:`load_config`."""
    header = f"# resolved from {config.file}: every value the run used, defaults included\n"
    return header + yaml.safe_dump(to_data(config), sort_keys=False, default_flow_style=None)


def _plain(value: Any) -> Any:
    """``value`` with tuples as lists, so that yaml.safe_dump accepts it."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value
