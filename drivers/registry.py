"""Which backend serves a device URL, found through Python entry points, imported lazily.

The URL is the switch (pyserial's ``serial_for_url``): ``s7://HOST[:PORT]?rack=0&slot=1`` is a
PLC over S7; a serial path or pyserial URL (``/dev/ttyUSB0?baud=115200&id=1``, ``loop://``,
``socket://``, ``rfc2217://``, ``spy://``) is a servo on a Feetech bus; any other
``SCHEME://...`` is the backend registered under SCHEME; ``emu://MODEL`` starts the emulator of
MODEL in its own process and returns the *production* driver pointed at it.

Backends and emulators are entry points (python-can's ``can.interface``), read with
:mod:`importlib.metadata`, so a third party adds one from its own package::

    [project.entry-points."hil.devices"]     # URL scheme -> a Device class with from_url
    s7 = "drivers.s7.driver:S7Drive"
    [project.entry-points."hil.emulators"]   # MODEL -> a drivers.contracts.Emulator class
    v90 = "drivers.s7.emulator:V90Emulator"

hil's own are registered the same way (pyproject.toml). Only the entry point a URL needs is
imported, so ``hil`` imports without optional backends and a missing package is a
:class:`BackendNotAvailable` that says what to install.
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata as metadata
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, cast

from drivers.base import Device
from drivers.contracts import Emulator
from drivers.errors import BackendNotAvailable, ConfigError

DEVICES_GROUP = "hil.devices"
"""Entry-point group: URL scheme -> a :class:`Device` class with ``from_url``."""

EMULATORS_GROUP = "hil.emulators"
"""Entry-point group: emulator model (``emu://MODEL``) -> an :class:`Emulator` class."""

SERIAL_BACKEND = "feetech"
"""The backend of a bare serial path and of the pyserial URL schemes."""

#: pyserial URL schemes, served by the serial-bus backend
SERIAL_SCHEMES = ("loop", "socket", "rfc2217", "spy", "alt", "hwgrep")

#: which pip package provides each backend module's foreign import
_INSTALL_HINT = {"snap7": "python-snap7", "serial": "pyserial", "pymodbus": "pymodbus"}


@functools.cache
def registered(group: str) -> Mapping[str, metadata.EntryPoint]:
    """The entry points of ``group`` by name (lower case), from every installed distribution;
    where two distributions register one name, the first on ``sys.path`` wins. Cached (and
    read-only): call :func:`refresh` after installing or registering one at run time."""
    found: dict[str, metadata.EntryPoint] = {}
    for entry in metadata.entry_points(group=group):
        found.setdefault(entry.name.lower(), entry)
    return MappingProxyType(found)


def refresh() -> None:
    """Forget the entry points read so far (and importlib's path caches)."""
    registered.cache_clear()
    importlib.invalidate_caches()


def _load(group: str, name: str, what: str, noun: str) -> Any:
    """Import and return the object registered as ``name`` in ``group``; ``what`` is the config
    key for the error, ``noun`` the kind of thing for messages."""
    entries = registered(group)
    entry = entries.get(name.lower())
    if entry is None:
        if not entries:
            raise ConfigError(what, f"the name of a registered {noun}, but no installed "
                              f"package registers one (entry points {group}: is hil "
                              f"installed? pip install -e .)", name)
        raise ConfigError(what, f"one of {', '.join(sorted(entries))}", name)
    try:
        return entry.load()
    except ModuleNotFoundError as err:
        missing = (err.name or "").split(".")[0]
        hint = _INSTALL_HINT.get(missing, missing)
        if missing == entry.module.split(".")[0] and entry.dist is not None:
            hint = entry.dist.name  # the registering package itself is broken: reinstall it
        raise BackendNotAvailable(
            f"the {name} {noun} needs the '{hint}' package: pip install {hint}") from err
    except (ImportError, AttributeError) as err:
        raise BackendNotAvailable(
            f"the {name} {noun} registered as {entry.value} cannot be loaded: {err}") from err


def backend_class(scheme: str, what: str = "url") -> type[Device]:
    """The Device class registered for URL ``scheme`` (ConfigError on ``what`` listing the
    known schemes)."""
    cls = _load(DEVICES_GROUP, scheme, what, "backend")
    if not (isinstance(cls, type) and issubclass(cls, Device) and _builds_from_url(cls)):
        raise BackendNotAvailable(f"the {scheme} backend is not a drivers.base.Device class "
                                  f"with from_url(url, name, options): {cls!r}")
    return cls


def _builds_from_url(cls: type[Device]) -> bool:
    """True when ``cls`` (or a base below Device) provides its own ``from_url``."""
    return any("from_url" in vars(base) for base in cls.__mro__[:cls.__mro__.index(Device)])


def emulator_class(model: str, what: str = "url") -> type[Emulator]:
    """The emulator class registered for ``model`` (ConfigError on ``what`` listing the
    known models)."""
    cls = _load(EMULATORS_GROUP, model, what, "emulator")
    if not isinstance(cls, type) or not all(
            callable(getattr(cls, attr, None)) for attr in ("from_options", "start", "inject")):
        raise BackendNotAvailable(f"the {model} emulator is not a class with from_options, "
                                  f"start and inject: {cls!r}")
    return cast("type[Emulator]", cls)


def scheme_of(url: str) -> str:
    """The backend key for ``url``: its scheme (``s7``, ``emu``, ...), or ``feetech`` for
    serial ports and pyserial URLs."""
    if "://" in url:
        scheme = url.split("://", 1)[0].lower()
        if scheme in SERIAL_SCHEMES:
            return SERIAL_BACKEND
        return scheme
    return SERIAL_BACKEND


def emulator_model(url: str) -> str | None:
    """``MODEL`` for an ``emu://MODEL`` URL (lower case), else None."""
    if not url.lower().startswith("emu://"):
        return None
    return url.split("://", 1)[1].split("?", 1)[0].strip("/").lower()


def driver_class(url: str, name: str, options: Mapping[str, Any] | None = None
                 ) -> tuple[type[Device], str]:
    """The driver class that will serve device ``name`` and the URL it will open, without I/O:
    for ``emu://MODEL`` the emulator is built (``from_options``) and asked for its
    ``planned_url()``."""
    key = f"devices.{name}.url"
    model = emulator_model(url)
    if model is not None:
        emulator = emulator_class(model, key).from_options(
            name, dict(options or {}).get("emulator", {}))
        url = emulator.planned_url()
    return backend_class(scheme_of(url), key), url


def open_device(url: str, name: str, options: Mapping[str, Any] | None = None) -> Device:
    """Build the driver for ``url`` (not yet opened) with the device's config ``options``.

    For ``emu://MODEL`` the emulator is started in a child process first; the returned driver
    owns it, so closing the driver stops the emulator.
    """
    options = dict(options or {})
    model = emulator_model(url)
    if model is not None:
        from drivers.emulation import EmulatorProcess

        emulator_class(model, f"devices.{name}.url")  # validate before spawning
        process = EmulatorProcess(model, name, options.get("emulator", {}))
        real_url = process.start()
        try:
            emulated = open_device(real_url, name, options)
        except BaseException:
            process.close()
            raise
        emulated.own(process)
        return emulated
    return backend_class(scheme_of(url), f"devices.{name}.url").from_url(url, name, options)
