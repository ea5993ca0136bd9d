"""Which backend serves a device URL, found through Python entry points, imported lazily.

The URL is the switch (pyserial's ``serial_for_url``): ``s7://HOST[:PORT]?rack=0&slot=1`` is a
PLC over S7; a serial path or pyserial URL (``/dev/ttyUSB0?baud=115200&id=1``, ``loop://``,
``socket://``, ``rfc2217://``, ``spy://``) is a servo on a Feetech bus; any other
``SCHEME://...`` is the backend registered under SCHEME; ``emu://MODEL`` starts the emulator of
MODEL in its own process and returns the *production* driver pointed at it;
``emu://MODEL?plc=NAME`` (an emulator that declares ``SHARED_BY = "plc"``, the soft-PLC's) shares
one emulator process among every device that names the same NAME (two V90s behind one
S7-1200: :func:`shared_group`, :func:`drivers.emulation.share`, :func:`check_shared`).

Backends and emulators are entry points (python-can's ``can.interface``), read with
:mod:`importlib.metadata` by :mod:`drivers.plugins` (whose lookups this module re-exports),
so a third party adds one from its own package::

    [project.entry-points."hil.devices"]     # URL scheme -> a Device class with from_url
    s7 = "drivers.s7.driver:S7Drive"
    [project.entry-points."hil.emulators"]   # MODEL -> a drivers.contracts.Emulator class
    v90 = "drivers.s7.emulator:V90Emulator"

hil's own are registered the same way (pyproject.toml). Only the entry point a URL needs is
imported, so ``hil`` imports without optional backends and a missing package is a
:class:`BackendNotAvailable` that says what to install.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import reduce
from typing import Any
from urllib.parse import parse_qsl

from drivers.base import Device
from drivers.emulation import EmulatorProcess, share
from drivers.errors import ConfigError
from drivers.plugins import DEVICES_GROUP as DEVICES_GROUP
from drivers.plugins import EMULATORS_GROUP as EMULATORS_GROUP
from drivers.plugins import backend_class as backend_class
from drivers.plugins import emulator_class as emulator_class
from drivers.plugins import refresh as refresh
from drivers.plugins import registered as registered
from drivers.profile import with_profile
from drivers.schema import build

SERIAL_BACKEND = "feetech"
"""The backend of a bare serial path and of the pyserial URL schemes."""

#: pyserial URL schemes, served by the serial-bus backend
SERIAL_SCHEMES = ("loop", "socket", "rfc2217", "spy", "alt", "hwgrep")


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


_GROUP_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def shared_group(url: str, name: str) -> str | None:
    """The shared emulator an ``emu://MODEL?KEY=GROUP`` URL names (KEY: the emulator class's
    ``SHARED_BY``, ``plc`` for ``emu://v90``), else None; no I/O. ConfigError naming
    ``devices.NAME.url`` for any other option (a typo would silently give each device its own
    emulator) or for an emulator that cannot be shared."""
    model = emulator_model(url)
    if model is None or "?" not in url:
        return None
    key = f"devices.{name}.url"
    shared_by = getattr(emulator_class(model, key), "SHARED_BY", None)
    form = (f"emu://{model}?{shared_by}=NAME (NAME: letters, digits, _ . -; devices naming the "
            f"same {shared_by} share one emulator; and/or profile=FILE)" if shared_by else
            f"emu://{model} without options but profile=FILE (its emulator is not shared "
            f"between devices)")
    query = url.split("?", 1)[1]
    options = [(k, v) for k, v in parse_qsl(query, keep_blank_values=True)
               if k != PROFILE_OPTION]
    if not options:
        return None
    if (shared_by is None or len(options) != 1 or options[0][0] != shared_by
            or not _GROUP_NAME.match(options[0][1])):
        raise ConfigError(key, form, url)
    return options[0][1]


PROFILE_OPTION = "profile"
"""The ``emu://MODEL?profile=FILE`` option: the emulator takes that profile, as with
``devices.NAME.emulator.profile`` (which wins when both are given)."""


def url_profile(url: str) -> str | None:
    """The profile an ``emu://`` URL names (``?profile=FILE``), else None; no I/O."""
    if emulator_model(url) is None or "?" not in url:
        return None
    return dict(parse_qsl(url.split("?", 1)[1])).get(PROFILE_OPTION)


def check_shared(devices: Mapping[str, tuple[str, object]]) -> None:
    """Check, without I/O, the devices that share an emulator (device name -> (url, its
    emulator options, as :func:`device_options` gives them)): each joins the ones before it
    in order through its emulator class's ``check_share``, as :func:`open_device` will; a
    ConfigError names the device and the one it conflicts with (PLC options that differ,
    tag maps that overlap). For ``hil check``; ``hil run`` meets the same errors while the
    devices are built."""
    groups: dict[tuple[str, str], dict[str, object]] = {}
    for name, (url, emulator) in devices.items():
        group = shared_group(url, name)
        model = emulator_model(url)
        if group is None or model is None:
            continue
        members = groups.setdefault((model, group), {})
        if members:
            cls: Any = emulator_class(model, f"devices.{name}.url")
            cls.check_share(name, emulator, members)
        members[name] = emulator


def driver_class(url: str, name: str, emulator: object = None) -> type[Device]:
    """The driver class that will serve device ``name`` at ``url``, without I/O: for
    ``emu://MODEL``, the backend its emulator declares (``backend``), else the scheme of the
    URL the emulator (built from its ``emulator`` options) plans to give."""
    key = f"devices.{name}.url"
    model = emulator_model(url)
    if model is None:
        return backend_class(scheme_of(url), key)
    cls = emulator_class(model, key)
    scheme = getattr(cls, "backend", None)
    if scheme is None:
        scheme = scheme_of(cls.from_options(name, emulator).planned_url())
    return backend_class(str(scheme), key)


@dataclass(frozen=True)
class DeviceOptions:
    """A device's section, checked without I/O: the backend's options (its ``Options``
    dataclass), the emulator's (for ``emu://MODEL``, else None) and the URL its driver opens
    (an emulator's planned one, with a placeholder port or pty)."""

    backend: str
    options: object
    emulator: object | None
    driver_url: str


def device_options(name: str, url: str, section: Mapping[str, Any]) -> DeviceOptions:
    """Check ``devices.NAME`` (``section``: its mapping, ``url`` and ``emulator`` included)
    through the backend's and the emulator's declared options, and the URL through the
    driver's ``from_url``, all without I/O. An emulator's ``DERIVED`` options are taken from
    the driver's (naming the driver's key when the section gives them itself); the
    ``emulator:`` mapping of a real address is ignored."""
    key = f"devices.{name}"
    driver_section = {k: v for k, v in section.items() if k not in ("url", "emulator")}
    shared_group(url, name)
    model = emulator_model(url)
    if model is None:
        scheme = scheme_of(url)
        backend = backend_class(scheme, f"{key}.url")
        options = _options(backend, driver_section, key)
        backend.from_url(url, name, options)
        return DeviceOptions(scheme, options, None, url)
    emulator_cls = emulator_class(model, f"{key}.url")
    raw = section.get("emulator")
    options_cls = getattr(emulator_cls, "Options", None)
    backend = driver_class(url, name, raw if options_cls is None else None)
    options = _options(backend, driver_section, key)
    from_url = url_profile(url)
    if from_url is not None and not (isinstance(raw, Mapping) and raw.get("profile")):
        raw = {**(raw if isinstance(raw, Mapping) else {}), "profile": from_url}
    if options_cls is not None:   # a profile's values under the section's own
        raw = with_profile(raw, backend.model, f"{key}.emulator",
                           {f.name for f in dataclasses.fields(options_cls)})
    derived: Mapping[str, str] = getattr(emulator_cls, "DERIVED", {})
    emulator: object = dict(raw or {}) if options_cls is None else build(
        options_cls, raw, f"{key}.emulator",
        derived={k: f"{key}.{v}" for k, v in derived.items()},
        given={k: reduce(getattr, v.split("."), options) for k, v in derived.items()})
    planned = emulator_cls.from_options(name, emulator).planned_url()
    backend.from_url(planned, name, options)
    return DeviceOptions(scheme_of(planned), options, emulator, planned)


def _options(backend: type[Device], section: Mapping[str, Any], key: str) -> object:
    """The backend's declared ``Options`` (or the variant its ``options_class`` picks) built
    from ``section``; a backend that declares none (a test's fake) gets the mapping as it is."""
    cls = backend.options_class(section, key)
    return dict(section) if cls is None else build(cls, section, key)


def open_device(url: str, name: str, options: object = None, emulator: object = None
                ) -> Device:
    """Build the driver for ``url`` (not yet opened) with the device's options: the
    backend's ``Options`` (and the emulator's, for ``emu://``) as :func:`device_options`
    gives them, or the plain ``devices.NAME`` mapping, which it builds the same way.

    For ``emu://MODEL`` the emulator is started in a child process first; the returned driver
    owns it, so closing the driver stops the emulator. For ``emu://MODEL?plc=NAME`` the
    driver owns its share of the emulator process every device naming NAME uses (the first
    starts it, the others join it; closing the last driver stops it): safe to call from
    several threads at once.
    """
    if options is None or isinstance(options, Mapping):
        checked = device_options(name, url, dict(options or {}))
        options, emulator = checked.options, checked.emulator
    model = emulator_model(url)
    if model is not None:
        group = shared_group(url, name)
        process = (EmulatorProcess(model, name, emulator) if group is None
                   else share(model, group, name, emulator))
        real_url = process.start()
        try:
            emulated = open_device(real_url, name, options)
        except BaseException:
            process.close()
            raise
        emulated.own(process)
        return emulated
    backend: Any = backend_class(scheme_of(url), f"devices.{name}.url")
    device: Device = backend.from_url(url, name, options)
    return device
