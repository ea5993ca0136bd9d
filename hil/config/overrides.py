"""``--set KEY=VALUE``: dotted-path overrides applied to a loaded YAML document.

``--set plant.initial.x=4`` sets ``data["plant"]["initial"]["x"] = 4``. VALUE is read as YAML
(``4`` is an int, ``1.5e-3`` a float, ``true`` a bool, ``[1, 2]`` a list, ``sine`` a string).
A path segment that is a number indexes a list (``faults.0.at_s=10``). Whether a key exists
is checked afterwards, by validation against the schema, which knows the keys with defaults.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import yaml

from hil.errors import ConfigError

FORMAT = "KEY=VALUE with a dotted KEY (such as plant.initial.x=4)"


def parse_value(text: str) -> Any:
    """Read one override value as YAML; an empty value is an empty string, not null."""
    if text.strip() == "":
        return ""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text  # not YAML (an unbalanced bracket, a stray colon): keep the text


def parse_override(arg: str) -> tuple[list[str], Any]:
    """Split ``KEY=VALUE`` into the key's path segments and the parsed value."""
    key, sep, value = arg.partition("=")
    segments = key.strip().split(".")
    if not sep or not key.strip() or any(not s.strip() for s in segments):
        raise ConfigError("--set", FORMAT, arg)
    return [s.strip() for s in segments], parse_value(value)


def apply_override(data: dict[str, Any], segments: list[str], value: Any) -> None:
    """Set ``value`` at the path ``segments`` in ``data``, creating missing mappings."""
    node: Any = data
    for depth, segment in enumerate(segments[:-1]):
        node = _child(node, segment, segments[:depth + 1], create=True)
    last = segments[-1]
    if isinstance(node, list):
        node[_index(node, last, segments)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ConfigError(".".join(segments[:-1]), f"a mapping to hold '{last}'", node)


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Apply every ``KEY=VALUE`` of ``overrides`` in order to ``data`` (changed in place and
    returned)."""
    for arg in overrides:
        segments, value = parse_override(arg)
        apply_override(data, segments, value)
    return data


def _child(node: Any, segment: str, path: list[str], create: bool) -> Any:
    """The element ``segment`` of ``node`` (a mapping or a list), created as a mapping when
    missing from a mapping."""
    if isinstance(node, list):
        return node[_index(node, segment, path)]
    if not isinstance(node, dict):
        raise ConfigError(".".join(path[:-1]), f"a mapping to hold '{segment}'", node)
    child = node.get(segment)
    if child is None and create:
        child = node[segment] = {}
    return child


def _index(node: list[Any], segment: str, path: list[str]) -> int:
    """``segment`` as an index into ``node``, or a ConfigError naming the path."""
    try:
        index = int(segment)
    except ValueError:
        index = -1
    if not 0 <= index < len(node):
        raise ConfigError(".".join(path), f"an index from 0 to {len(node) - 1} into the list",
                          segment)
    return index
