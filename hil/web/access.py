"""Who may see the live scope and who may stop the run: the host it binds, the token, the
websocket origins (no Bokeh here: ``hil run`` checks them before it imports anything).

On the loopback interface (the default) anyone on this computer may watch; the Stop button
is on the page only when its URL carries the run's token (a random one unless ``--token``
gives it), and a stop request without it is refused. On any other interface the token is
required to see the page at all, and the command refuses to start without ``--token``.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
from dataclasses import dataclass

from hil.errors import ConfigError, HilError

LOOPBACK = "127.0.0.1"
"""The default interface of every server of hil."""

DEFAULT_PORT = 5006
"""The scope's default port (Bokeh's)."""

WEB_EXTRA = "pip install 'hil[web]'"
"""How to install the scope's dependencies (Bokeh)."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` names the loopback interface only (``127.0.0.0/8``, ``::1``,
    ``localhost``)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class Access:
    """The scope's address and token; ``token_required``: the page shows nothing without it."""

    host: str
    port: int
    token: str
    token_required: bool

    def url(self, port: int | None = None) -> str:
        """The page's address with the token (what ``hil run --web`` prints)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port if port is None else port}/?token={self.token}"

    def holds_token(self, given: str | None) -> bool:
        """Whether ``given`` is the token (compared in constant time)."""
        return given is not None and hmac.compare_digest(given.encode(), self.token.encode())

    def origins(self, port: int) -> list[str]:
        """The websocket origins the server accepts (Bokeh's ``allow_websocket_origin``)."""
        if is_loopback(self.host):
            return [f"127.0.0.1:{port}", f"localhost:{port}"]
        host = f"[{self.host}]" if ":" in self.host else self.host
        return [f"{host}:{port}"]


def access(host: str | None, port: int | None, token: str | None) -> Access:
    """The scope's access from the flags ``--host``, ``--port``, ``--token``; a host other than
    loopback without a token is a :class:`ConfigError` (exit 2), one sentence."""
    host = host or LOOPBACK
    if port is not None and not 0 <= port <= 65535:
        raise ConfigError("--port", "a TCP port from 0 to 65535", port)
    if token is not None and len(token) < 8:
        raise ConfigError("--token", "at least 8 characters", "a shorter token")
    if not is_loopback(host) and token is None:
        raise ConfigError("--host", f"the loopback interface ({LOOPBACK}) unless --token TOKEN "
                          "is given too (the page's URL then carries it)", host)
    return Access(host, DEFAULT_PORT if port is None else port,
                  token or secrets.token_urlsafe(16), token_required=not is_loopback(host))


class WebNotInstalled(HilError, ImportError):
    """The scope's dependencies (the ``web`` extra: Bokeh) are not installed."""

    exit_code = 2

    def __init__(self, what: str, missing: str) -> None:
        super().__init__(f"{what} needs the web extra ({missing} is not installed): "
                         f"{WEB_EXTRA}")
