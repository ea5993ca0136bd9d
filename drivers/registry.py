"""Which backend serves a device URL, imported lazily.

The URL is the switch (pyserial's ``serial_for_url``): ``s7://HOST[:PORT]?rack=0&slot=1`` is a
PLC over S7; a serial path or pyserial URL (``/dev/ttyUSB0?baud=115200&id=1``, ``loop://``,
``socket://``, ``rfc2217://``, ``spy://``) is a servo on a Feetech bus (or, with
``protocol: modbus`` in the device's options, a Modbus RTU device); ``emu://MODEL`` starts the
emulator of MODEL in its own process and returns the *production* driver pointed at it.

Backends are named as ("module", "Class") and imported only when used, so ``hil`` imports
without optional backends and a missing package is a :class:`BackendNotAvailable` that says
what to install.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

from drivers.base import Device
from drivers.errors import BackendNotAvailable, ConfigError

#: scheme -> (module, class). Each class has ``from_url(url, name, options) -> Device``.
BACKENDS: dict[str, tuple[str, str]] = {
    "s7": ("drivers.s7.driver", "S7Drive"),
    "feetech": ("drivers.feetech.driver", "SmsServo"),
}

#: emulator model -> (module, class). Each class has ``from_options(name, options)``, ``start()
#: -> url`` (the address its production driver opens) and ``close()``.
EMULATORS: dict[str, tuple[str, str]] = {
    "v90": ("drivers.s7.emulator", "V90Emulator"),
    "sm150": ("drivers.feetech.emulator", "SmsServoEmulator"),
}

#: pyserial URL schemes, served by the serial-bus backend
SERIAL_SCHEMES = ("loop", "socket", "rfc2217", "spy", "alt", "hwgrep")

#: which pip package provides each backend module's foreign import
_INSTALL_HINT = {"snap7": "python-snap7", "serial": "pyserial", "pymodbus": "pymodbus"}


def scheme_of(url: str) -> str:
    """The backend key for ``url``: ``s7``, ``emu``, or ``feetech`` for serial ports."""
    if "://" in url:
        scheme = url.split("://", 1)[0].lower()
        if scheme in SERIAL_SCHEMES:
            return "feetech"
        return scheme
    return "feetech"


def load(table: Mapping[str, tuple[str, str]], key: str, what: str) -> Any:
    """Import and return the class registered under ``key`` in ``table``."""
    try:
        module_name, class_name = table[key]
    except KeyError:
        raise ConfigError(what, f"one of {', '.join(sorted(table))}", key) from None
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        missing = (err.name or "").split(".")[0]
        hint = _INSTALL_HINT.get(missing, missing)
        raise BackendNotAvailable(
            f"the {key} backend needs the '{hint}' package: pip install {hint}") from err
    return getattr(module, class_name)


def open_device(url: str, name: str, options: Mapping[str, Any] | None = None) -> Device:
    """Build the driver for ``url`` (not yet opened) with the device's config ``options``.

    For ``emu://MODEL`` the emulator is started in a child process first; the returned driver
    owns it, so closing the driver stops the emulator.
    """
    options = dict(options or {})
    key = scheme_of(url)
    if key == "emu":
        from drivers.emulation import EmulatorProcess

        model = url.split("://", 1)[1].split("?", 1)[0].strip("/").lower()
        load(EMULATORS, model, f"devices.{name}.url")  # validate before spawning
        process = EmulatorProcess(model, name, options.get("emulator", {}))
        real_url = process.start()
        try:
            emulated = open_device(real_url, name, options)
        except BaseException:
            process.close()
            raise
        emulated.own(process)
        return emulated
    backend = load(BACKENDS, key, f"devices.{name}.url")
    device: Device = backend.from_url(url, name, options)
    return device
