"""Build a dataclass tree from plain YAML data, checking every value against the field's type
and metadata; dump it back; describe every key.

The one mechanism of the configuration: the scenario, the bench's settings and every backend's
and emulator's options are plain stdlib dataclasses built by :func:`build` (it lives in
``drivers`` so that backends can declare their options without importing ``hil``;
``hil.config.schema`` re-exports it).

Field metadata understood (all optional): ``doc`` (what the field is), ``unit`` (SI unit),
``min`` / ``max`` (inclusive bounds), ``above`` (an exclusive lower bound), ``choices``
(allowed values), ``min_items`` / ``max_items`` (length of a list), ``derived`` (on a
nested-dataclass field: its keys that the config does not take because they are derived from
another key, ``{key: "where.from"}``).
A dataclass may list keys that moved in a class attribute ``MOVED = {"old": "new.place"}``:
giving one is refused with a sentence naming the new place. Types understood: bool,
int, float (an int or a numeric string such as ``1e-3`` is accepted; never NaN or infinite),
str, ``Literal``, ``X | None``, ``tuple[...]``, ``list[X]``, ``dict[str, X]``, nested
dataclasses, a tagged union of dataclasses (``A | B``, each with a ``Literal`` field of one
name, such as ``model``, whose value picks the member) and ``Any``. Every mistake is a
:class:`~drivers.errors.ConfigError` naming the dotted key path; a ``ConfigError`` a
``__post_init__`` raises names its key relative to the dataclass (the builder prefixes the
path).
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Mapping
from functools import cache
from typing import Any, Literal, Union

from drivers.errors import ConfigError

_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def fields_of(cls: type) -> dict[str, dataclasses.Field[Any]]:
    """The init fields of dataclass ``cls`` by name, in declaration order."""
    return {f.name: f for f in dataclasses.fields(cls) if f.init}


def type_of(cls: type, name: str) -> Any:
    """The resolved type annotation of field ``name`` of dataclass ``cls``."""
    return _hints(cls)[name]


def build(cls: type, data: Any, path: str = "", derived: Mapping[str, str] | None = None,
          given: Mapping[str, Any] | None = None) -> Any:
    """An instance of dataclass ``cls`` from the mapping ``data`` (None: all defaults).

    ``derived`` names keys the config may not give because they come from elsewhere (key ->
    where from); ``given`` supplies their values (and any other value the caller fixes)."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(path, f"a mapping with keys {_keys(cls, derived)}", data)
    known = fields_of(cls)
    moved: Mapping[str, str] = getattr(cls, "MOVED", {})
    derived = derived or {}
    for key in data:
        if key in derived:
            raise ConfigError(_join(path, str(key)), f"left out: it is derived from "
                              f"'{derived[key]}', set that instead", data[key])
        if key in moved and key not in known:
            raise ConfigError(_join(path, str(key)), f"given as '{moved[key]}' (the key moved "
                              "there)", data[key])
        if key not in known:
            raise ConfigError(_join(path, str(key)), f"one of the keys {_keys(cls, derived)}",
                              key)
    values: dict[str, Any] = {}
    for name, field in known.items():
        key = _join(path, name)
        if given is not None and name in given:
            value = given[name]  # checked against this field too, naming where it comes from
            values[name] = value if dataclasses.is_dataclass(value) else check(
                type_of(cls, name), value, derived.get(name, key), field.metadata)
        elif name in data:
            values[name] = check(type_of(cls, name), data[name], key, field.metadata)
        elif (field.default is dataclasses.MISSING
              and field.default_factory is dataclasses.MISSING):
            raise ConfigError(key, f"given ({describe(type_of(cls, name), field.metadata)})")
    try:
        return cls(**values)
    except ConfigError as err:  # a __post_init__ check naming its key
        raise ConfigError(_join(path, err.key), err.expected, err.got) from None
    except (TypeError, ValueError) as err:  # a __post_init__ cross-field check
        raise ConfigError(path, f"consistent ({err})") from None


def dump(value: Any, derived: Mapping[str, str] | None = None) -> Any:
    """``value`` (a dataclass tree) as plain YAML-ready data, every default written out and
    the ``derived`` keys (and those of nested fields' ``derived`` metadata) left out: what
    :func:`build` accepts back."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Any] = {}
        for field in dataclasses.fields(value):
            if not field.init or field.name in (derived or {}):
                continue
            out[field.name] = dump(getattr(value, field.name), field.metadata.get("derived"))
        return out
    if isinstance(value, Mapping):
        return {str(k): dump(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [dump(v) for v in value]
    return value


def reference(cls: type, path: str = "", derived: Mapping[str, str] | None = None
              ) -> list[tuple[str, str, Any, str]]:
    """Every key of dataclass ``cls`` below ``path``: (dotted key, what it must be, default,
    doc), nested dataclasses expanded, ``derived`` keys left out."""
    rows: list[tuple[str, str, Any, str]] = []
    for name, field in fields_of(cls).items():
        if name in (derived or {}):
            continue
        key = _join(path, name)
        tp = type_of(cls, name)
        doc = str(field.metadata.get("doc", ""))
        nested = _dataclass_of(tp)
        if nested is not None:
            rows.append((key, "a mapping", None, doc))
            rows += reference(nested, key, field.metadata.get("derived"))
            continue
        value_tp = typing.get_args(tp)[1] if (
            typing.get_origin(tp) is dict and len(typing.get_args(tp)) == 2) else None
        item = _dataclass_of(value_tp)
        if item is not None:
            rows.append((key, "a mapping", None, f"{doc}; each entry NAME:"))
            rows += reference(item, f"{key}.NAME")
            continue
        tagged = tagged_union(value_tp)
        if tagged is not None:
            tag, members = tagged
            rows.append((key, "a mapping", None, f"{doc}; each entry NAME, by its {tag}:"))
            for value, member in members:
                rows.append((f"{key}.NAME", f"a mapping with {tag}: {value!r}", None,
                             first_line(member)))
                rows += reference(member, f"{key}.NAME")
            continue
        if field.default is not dataclasses.MISSING:
            default = dump(field.default)
        elif field.default_factory is not dataclasses.MISSING:
            default = dump(field.default_factory())
        else:
            default = "(required)"
        rows.append((key, describe(tp, field.metadata), default, doc))
    return rows


def first_line(cls: type) -> str:
    """The first line of the docstring of ``cls`` (empty without one)."""
    doc = (cls.__doc__ or "").strip().splitlines()
    return doc[0] if doc else ""


def _dataclass_of(tp: Any) -> type | None:
    """The dataclass ``tp`` is (or is optionally), else None."""
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return tp
    if typing.get_origin(tp) in (Union, types.UnionType):
        options = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(options) == 1:
            return _dataclass_of(options[0])
    return None


def check(tp: Any, value: Any, key: str, meta: Mapping[str, Any] | None = None) -> Any:
    """``value`` converted to type ``tp`` and checked against ``meta``; ConfigError on ``key``
    otherwise."""
    meta = meta or {}
    converted = _convert(tp, value, key, meta)
    _check_meta(converted, key, meta, tp, value)
    return converted


def describe(tp: Any, meta: Mapping[str, Any] | None = None) -> str:
    """What a value of type ``tp`` with metadata ``meta`` must be, in words."""
    meta = meta or {}
    if "choices" in meta:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    text = _type_words(tp)
    unit = meta.get("unit")
    if unit:
        text += f" in {unit}"
    bounds = _bounds_words(meta)
    text = f"{text} {bounds}" if bounds else text
    if "min_items" in meta or "max_items" in meta:
        text += f" ({_count_words(meta)})"
    return text


def _convert(tp: Any, value: Any, key: str, meta: Mapping[str, Any]) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any or tp is object:
        return value
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        tagged = tagged_union(tp)
        if tagged is not None and isinstance(value, Mapping):
            return _convert_tagged(tagged, value, key)
        errors = []
        for option in options:
            try:
                return _convert(option, value, key, meta)
            except ConfigError as err:
                errors.append(err)
        nested = [e for e in errors if e.key != key]  # a mistake inside a nested mapping
        if len(options) == 1 and nested:
            raise nested[0]
        raise ConfigError(key, describe(tp, meta), value)
    if origin is Literal:
        if value in args:
            return value
        raise ConfigError(key, "one of " + ", ".join(repr(a) for a in args), value)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return build(tp, value, key, meta.get("derived"))
    if origin in (tuple, list) or tp in (tuple, list):
        return _convert_sequence(tp, value, key)
    if origin is dict or tp is dict:
        return _convert_mapping(tp, value, key)
    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
    elif tp is float:
        number: float | None = None
        if isinstance(value, int | float) and not isinstance(value, bool):
            try:
                number = float(value)
            except OverflowError:  # an integer beyond the float range
                number = math.inf
        elif isinstance(value, str) and _NUMBER.match(value.strip()):
            number = float(value)  # YAML 1.1 reads 1e-3 (no dot) as a string
        if number is not None:
            if not math.isfinite(number):
                raise ConfigError(key, _finite(describe(tp, meta)), value)
            return number
    elif tp is str:
        if isinstance(value, str):
            return value
    elif isinstance(tp, type):
        if isinstance(value, tp):
            return value
    else:
        return value
    raise ConfigError(key, describe(tp, meta), value)


def tagged_union(tp: Any) -> tuple[str, list[tuple[Any, type]]] | None:
    """For a union of dataclasses told apart by one field whose type is a ``Literal`` in each
    (the tag, such as ``model``): its name and the (tag value, dataclass) pairs; else None."""
    if typing.get_origin(tp) not in (Union, types.UnionType):
        return None
    options = [a for a in typing.get_args(tp) if a is not type(None)]
    if len(options) < 2 or not all(dataclasses.is_dataclass(o) and isinstance(o, type)
                                   for o in options):
        return None
    for name in fields_of(options[0]):
        if not all(name in fields_of(o) for o in options):
            continue
        tags = [(value, o) for o in options if typing.get_origin(type_of(o, name)) is Literal
                for value in typing.get_args(type_of(o, name))]
        if all(typing.get_origin(type_of(o, name)) is Literal for o in options):
            return name, tags
    return None


def _convert_tagged(tagged: tuple[str, list[tuple[Any, type]]], value: Mapping[str, Any],
                    key: str) -> Any:
    """``value`` built into the member of a tagged union its tag names."""
    name, tags = tagged
    tag = value.get(name)
    for candidate, cls in tags:
        if type(candidate) is type(tag) and candidate == tag:
            return build(cls, value, key)
    raise ConfigError(_join(key, name), "one of " + ", ".join(repr(t) for t, _ in tags), tag)


def _convert_sequence(tp: Any, value: Any, key: str) -> Any:
    origin = typing.get_origin(tp) or tp
    args = typing.get_args(tp)
    if not isinstance(value, list | tuple):
        raise ConfigError(key, describe(tp), value)
    if origin is tuple and args and args[-1] is not Ellipsis:
        if len(value) != len(args):
            raise ConfigError(key, describe(tp), value)
        return tuple(_convert(a, v, f"{key}.{i}", {}) for i, (a, v) in enumerate(
            zip(args, value, strict=True)))
    item = args[0] if args else Any
    items = [_convert(item, v, f"{key}.{i}", {}) for i, v in enumerate(value)]
    return tuple(items) if origin is tuple else items


def _convert_mapping(tp: Any, value: Any, key: str) -> dict[str, Any]:
    args = typing.get_args(tp)
    item = args[1] if len(args) == 2 else Any
    if not isinstance(value, Mapping):
        raise ConfigError(key, describe(tp), value)
    return {str(k): _convert(item, v, f"{key}.{k}", {}) for k, v in value.items()}


def _check_meta(value: Any, key: str, meta: Mapping[str, Any], tp: Any, given: Any) -> None:
    """Check the converted ``value`` against ``meta``; errors quote the ``given`` value."""
    if value is None:
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(key, "one of " + ", ".join(repr(c) for c in choices), given)
    if isinstance(value, tuple | list) and not (
            meta.get("min_items", 0) <= len(value) <= meta.get("max_items", math.inf)):
        raise ConfigError(key, describe(tp, meta), given)
    low, high, above = meta.get("min"), meta.get("max"), meta.get("above")
    items = value if isinstance(value, tuple | list) else (value,)
    for item in items:
        if not isinstance(item, int | float) or isinstance(item, bool):
            continue
        if (math.isnan(item) or (low is not None and item < low)
                or (above is not None and item <= above)
                or (high is not None and item > high)):
            raise ConfigError(key, describe(tp, meta), given)


def _finite(words: str) -> str:
    """``a number in m`` -> ``a finite number in m``."""
    return ("a finite" + words[1:] if words.startswith("a number")
            else f"a finite number ({words})")


def nonfinite_key(data: Any, path: str = "") -> tuple[str, Any] | None:
    """The dotted key and value of the first NaN or infinite number anywhere in the plain
    data ``data`` (numeric strings such as ``1e999`` included), else None."""
    if isinstance(data, Mapping):
        for k, v in data.items():
            found = nonfinite_key(v, _join(path, str(k)))
            if found is not None:
                return found
        return None
    if isinstance(data, list | tuple):
        for i, v in enumerate(data):
            found = nonfinite_key(v, _join(path, str(i)))
            if found is not None:
                return found
        return None
    if isinstance(data, float) and not math.isfinite(data):
        return path, data
    if isinstance(data, str) and _NUMBER.match(data.strip()):
        try:
            if not math.isfinite(float(data)):
                return path, data
        except ValueError:
            return None
    return None


def _type_words(tp: Any) -> str:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (Union, types.UnionType):
        words = [_type_words(a) for a in args if a is not type(None)]
        text = " or ".join(words)
        return text + " or null" if type(None) in args else text
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return f"a mapping with keys {_keys(tp)}"
    if origin is tuple and args and args[-1] is not Ellipsis:
        return f"a list of {len(args)} {_plural(args[0])}"
    if origin in (tuple, list):
        return f"a list of {_plural(args[0]) if args else 'values'}"
    if origin is dict or tp is dict:
        return "a mapping"
    names: dict[Any, str] = {bool: "true or false", int: "an integer", float: "a number",
                             str: "a string"}
    return names.get(tp, f"a {getattr(tp, '__name__', tp)}")


def _plural(tp: Any) -> str:
    args = typing.get_args(tp)
    if typing.get_origin(tp) is tuple and args and args[-1] is not Ellipsis:
        return f"lists of {len(args)} {_plural(args[0])}"
    return {float: "numbers", int: "integers", str: "strings", bool: "booleans"}.get(
        tp, "values")


def _bounds_words(meta: Mapping[str, Any]) -> str:
    low, high, above = meta.get("min"), meta.get("max"), meta.get("above")
    if above is not None:
        upper = f" and at most {high:g}" if high is not None else ""
        return f"greater than {above:g}{upper}"
    if low is not None and high is not None:
        return f"from {low:g} to {high:g}"
    if low is not None:
        return f"of at least {low:g}"
    if high is not None:
        return f"of at most {high:g}"
    return ""


def _count_words(meta: Mapping[str, Any]) -> str:
    low, high = meta.get("min_items"), meta.get("max_items")
    if low is not None and high is not None:
        return f"{low} to {high} items"
    return f"at least {low} items" if low is not None else f"at most {high} items"


def _keys(cls: type, derived: Mapping[str, str] | None = None) -> str:
    return ", ".join(name for name in fields_of(cls) if name not in (derived or {}))


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def options_of(cls: type, options: Any, key: str, ignore: tuple[str, ...] = ()) -> Any:
    """``options`` as an instance of the options dataclass ``cls``: returned as is when it is
    one, else built from the mapping (None: all defaults) at ``key``, its ``ignore`` keys left
    out (a device mapping's ``url`` and ``emulator``, which are not the backend's)."""
    if isinstance(options, cls):
        return options
    if isinstance(options, Mapping):
        options = {k: v for k, v in options.items() if k not in ignore}
    return build(cls, options, key)


def field_doc(default: Any, doc: str, unit: str = "", **limits: Any) -> Any:
    """A dataclass field with a default and the metadata :func:`build` checks."""
    if isinstance(default, list | dict):
        return dataclasses.field(default_factory=lambda: type(default)(default),
                                 metadata={"doc": doc, "unit": unit, **limits})
    return dataclasses.field(default=default, metadata={"doc": doc, "unit": unit, **limits})
