"""Load, override, validate and write back a configuration: one typed tree, built once.

A config file is one YAML mapping. Its top-level keys are the fields of
:class:`~hil.config.scenario.Scenario` (plant, controller, path, ...), plus:

- ``bench:`` the real-time settings (:class:`hil.config.bench.BenchSettings`);
- ``actuators:`` the vehicle's actuators, each driven by a device (a list, or the paper's
  propeller and rudder as a mapping: :mod:`hil.config.actuators`);
- ``devices:`` a mapping NAME -> {url: str, emulator: {...}, ...driver options}: the options
  are built into the backend's declared ``Options`` dataclass, the ``emulator:`` mapping into
  the emulator's (:func:`drivers.registry.device_options`), each with its defaults;
- ``faults:`` a list, checked by the fault injector (:func:`hil.config.checks.validate`);
- any section registered in :data:`SECTIONS`, built into its dataclass.

The layers, in order of precedence: the YAML file, then ``--set KEY=VALUE`` overrides, then the
command-line flags (``--duration``, ``--controller``), applied to the data before it is built
once, through the same builder (:mod:`drivers.schema`): every check sees what the run runs.
Dependent values are derived, never given twice: the bench's control rate is
``controller.rate_hz`` (100 Hz by default when the config has devices, 1 kHz without), an
actuator's setpoint range is its device's limit, an emulator's
link settings are its driver's. Every mistake is a
:class:`~hil.errors.ConfigError` whose message names the file, the dotted key path and what was
expected.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from drivers.profile import anchor_profiles
from drivers.registry import device_options, emulator_class, emulator_model
from hil.config import schema
from hil.config.actuators import Actuators, resolve_actuators
from hil.config.actuators import to_data as actuators_data
from hil.config.bench import BenchSettings
from hil.config.overrides import apply_overrides, parse_override
from hil.config.record import RecordSpec
from hil.config.scenario import Scenario
from hil.controllers import pop_sections, resolve_sections
from hil.errors import ConfigError
from hil.vehicles import anchor, expand

SECTIONS: dict[str, type | tuple[str, str] | None] = {
    "campaign": ("hil.campaign.spec", "CampaignSpec"),
    "record": RecordSpec,
}
"""Top-level sections beyond those of the module docstring, by name: a dataclass to build the
section into, a lazily imported ("module", "Class"), or None to keep the mapping as it is.
Another module registers its section with :func:`register_section`."""

OPAQUE_SECTIONS = ("bench", "actuators", "devices", "faults")
"""Sections this module handles itself (see the module docstring)."""

FLAGS = {"duration_s": "--duration", "controller.name": "--controller"}
"""The command-line flags of ``hil run`` (and ``check``, ``compare``, ``sweep``) that stand for
a config key, by key: applied after ``--set``, they win."""

BENCH_CONTROL_RATE_HZ = 100.0
"""``controller.rate_hz`` of a config with devices that does not give one [Hz] (without
devices, the simulation's default, 1 kHz)."""



def register_section(name: str, cls: type | tuple[str, str]) -> None:
    """Validate the top-level section ``name`` by building it into dataclass ``cls`` (or the
    ("module", "Class") it names, imported when a config is loaded)."""
    if name in OPAQUE_SECTIONS or name in schema.fields_of(Scenario):
        raise ValueError(f"section {name!r} is already taken")
    SECTIONS[name] = cls


@dataclass(frozen=True)
class DeviceSpec:
    """One entry of ``devices:``: its name, URL, the backend's options (its declared
    ``Options`` dataclass; None: the defaults) and, for ``emu://MODEL``, the emulator's."""

    name: str
    url: str
    options: object = None
    emulator: object = None


@dataclass(frozen=True)
class Config:
    """A resolved configuration: the scenario, the bench's settings and actuators, the devices,
    the faults as written and any registered section."""

    file: str
    scenario: Scenario
    bench: BenchSettings = field(default_factory=BenchSettings)
    actuators: Actuators = field(default_factory=lambda: resolve_actuators(None, {}))
    devices: dict[str, DeviceSpec] = field(default_factory=dict)
    faults: list[Any] = field(default_factory=list)
    """The ``faults:`` list as written (checked by :func:`hil.config.checks.validate`)."""
    sections: dict[str, Any] = field(default_factory=dict)

    named: bool = False
    """Whether the file gave the scenario's ``name`` (else runs are named after the file)."""
    flags: dict[str, Any] = field(default_factory=dict)
    """The keys the command-line flags set (``duration_s`` for ``--duration``,
    ``controller.name`` for ``--controller``: :data:`FLAGS`), with their values: already in
    the tree like every other value; kept so that a check can name the flag, and so that a run
    ``--duration`` cuts short inside its metrics window is not the config's mistake."""
    window_given: bool = False
    """Whether the config gives ``metrics.window_start_s`` (a default window beyond a short
    run is not a mistake: the run's metrics say which window they used)."""

    @property
    def name(self) -> str:
        """A short name for run directories: the scenario's name if the file gives one, else
        the config file's stem."""
        if self.named:
            return self.scenario.name
        return Path(self.file).stem or self.scenario.name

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
    except yaml.reader.ReaderError as err:   # a character YAML does not allow
        line = text.count("\n", 0, err.position) + 1
        column = err.position - (text.rfind("\n", 0, err.position) + 1) + 1
        raise ConfigError("", f"valid YAML (unacceptable character #x{err.character:04x} at "
                          f"line {line}, column {column})", None, file) from None
    except yaml.YAMLError as err:
        raise ConfigError("", f"valid YAML ({' '.join(str(err).split())})", None, file) from None
    if data is None:
        raise ConfigError("", "a mapping of sections (the file holds none: it is empty or only "
                          "comments)", None, file)
    if not isinstance(data, dict):
        raise ConfigError("", "a mapping of sections", type(data).__name__, file)
    return data


def load_config(path: str | Path, overrides: Iterable[str] = (),
                flags: Iterable[str] = ()) -> Config:
    """Read ``path``, apply the ``--set KEY=VALUE`` ``overrides``, then the command-line
    ``flags`` (as ``KEY=VALUE`` too: they win), and build the result once (:func:`resolve`):
    the config every check and the run see. The keys the flags set are in
    :attr:`Config.flags`."""
    file = str(path)
    data = read_yaml(path)
    if "plant" in data:  # a vehicle file written in the config: relative to the config's folder
        data["plant"] = anchor(data["plant"], Path(file).parent)
    if "devices" in data:  # an emulator profile written in the config: the same
        data["devices"] = anchor_profiles(data["devices"], Path(file).parent)
    flags = list(flags)
    try:
        apply_overrides(data, overrides)
        apply_overrides(data, flags)
        config = resolve(data, file)
    except ConfigError as err:
        raise err.with_file(file) from None
    given = {}
    for arg in flags:
        segments, value = parse_override(arg)
        given[".".join(segments)] = value
    return dataclasses.replace(config, flags=given) if given else config


def flag_name(key: str) -> str:
    """The command-line flag that sets the dotted ``key`` (``--duration`` for ``duration_s``),
    or ``--set key`` for one no flag stands for."""
    return FLAGS.get(key, f"--set {key}")


def resolve(data: Mapping[str, Any], file: str = "<config>") -> Config:
    """Validate the plain mapping ``data`` (a parsed config file) into a :class:`Config`."""
    found = schema.nonfinite_key(data)
    if found is not None:
        raise ConfigError(found[0], "a finite number", found[1])
    scenario_keys = schema.fields_of(Scenario)
    known = [*scenario_keys, *OPAQUE_SECTIONS, *SECTIONS]
    for key in data:
        if key not in known:
            raise ConfigError(str(key), f"one of the sections {', '.join(known)}", key)
    scenario_data, controller_sections = pop_sections(
        {k: v for k, v in data.items() if k in scenario_keys})
    if "plant" in scenario_data:  # plant.vehicle: a set by name or file (hil/vehicles); a
        # relative file is from the working directory (load_config anchored the file's own)
        scenario_data["plant"] = expand(scenario_data["plant"])
    scenario: Scenario = schema.build(Scenario, scenario_data)
    scenario = dataclasses.replace(scenario, controller=resolve_sections(
        scenario.controller, controller_sections))
    devices = _devices(data.get("devices"))
    controller = scenario_data.get("controller")
    if devices and not (isinstance(controller, Mapping) and "rate_hz" in controller):
        scenario = dataclasses.replace(scenario, controller=dataclasses.replace(
            scenario.controller, rate_hz=BENCH_CONTROL_RATE_HZ))
    bench: BenchSettings = schema.build(  # a simulation's rate is not the bench's concern
        BenchSettings, data.get("bench"), "bench",
        derived={"control_rate_hz": "controller.rate_hz"},
        given={"control_rate_hz": scenario.controller.rate_hz if devices
               else BENCH_CONTROL_RATE_HZ})
    actuators = resolve_actuators(data.get("actuators"), devices)
    sections = {name: _build_section(name, spec, data[name])
                for name, spec in SECTIONS.items() if name in data}
    metrics = data.get("metrics")
    return Config(file=file, scenario=scenario, bench=bench, actuators=actuators,
                  devices=devices, faults=_faults(data.get("faults")), sections=sections,
                  named="name" in data,
                  window_given=isinstance(metrics, Mapping) and "window_start_s" in metrics)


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
        checked = device_options(str(name), url.strip(), entry)
        devices[str(name)] = DeviceSpec(str(name), url.strip(), checked.options,
                                        checked.emulator)
    return devices


def _faults(value: Any) -> list[Any]:
    if value is None:
        return []
    if not isinstance(value, list):
        raise ConfigError("faults", "a list", value)
    return list(value)


def to_data(config: Config) -> dict[str, Any]:
    """The resolved config as plain YAML-ready data: every value a run uses, defaults and the
    drivers' and emulators' options included, derived keys left out (:func:`resolve` accepts
    it back as it is)."""
    data: dict[str, Any] = schema.dump(config.scenario)
    data["controller"].update(data["controller"].pop("sections"))  # controller.<name>: {...}
    if config.devices:
        data["bench"] = schema.dump(config.bench, {"control_rate_hz": "controller.rate_hz"})
        data["actuators"] = actuators_data(config.actuators)
        devices: dict[str, Any] = {}
        for name, spec in config.devices.items():
            entry: dict[str, Any] = {"url": spec.url, **schema.dump(spec.options)}
            if spec.emulator is not None:
                derived = getattr(emulator_class(str(emulator_model(spec.url)),
                                                 f"devices.{name}.url"), "DERIVED", {})
                entry["emulator"] = schema.dump(spec.emulator, derived)
            devices[name] = entry
        data["devices"] = devices
    for name, value in config.sections.items():
        data[name] = schema.dump(value)
    if config.faults:
        data["faults"] = schema.dump(config.faults)
    return data


def to_yaml(config: Config) -> str:
    """The resolved config as YAML text, loadable again with :func:`load_config`."""
    header = f"# resolved from {config.file}: every value the run used, defaults included\n"
    return header + yaml.safe_dump(to_data(config), sort_keys=False, default_flow_style=None)
