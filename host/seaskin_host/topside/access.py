"""Who may read the dashboard and who may command a gateway through it; no I/O.

* **Hosts.** Every request must name, in its ``Host`` header, one of the dashboard's
  own names (the address it listens on, ``localhost`` and the loopback addresses, the
  machine's names when it listens on every interface, and ``--allow-host`` names) with
  the port it serves on, or an ``--allow-host NAME:PORT`` (an SSH tunnel's or a reverse
  proxy's own port). A page from ``evil.example`` whose name was made to resolve to
  127.0.0.1 (DNS rebinding) sends ``Host: evil.example:8080``: refused.
* **Origins.** The WebSocket and every ``POST`` must come from a page of one of those
  hosts (``Origin: http://<allowed host>:<port>``); no Origin, ``null`` or any other is
  refused. A browser always sends it there, so only the dashboard's own page passes.
* **Commands.** ``tare`` only, unless others are enabled (``--allow-command``); at most
  :data:`FINGER_RATE` per finger (burst :data:`FINGER_BURST`) and :data:`TOTAL_RATE`
  in all.
* **Operator token.** When the dashboard listens beyond loopback (or with
  ``--require-token``), a command needs the operator's token: sent once to
  ``POST /api/login``, which answers with a session cookie (``HttpOnly``,
  ``SameSite=Strict``), or as ``Authorization: Bearer …``. It is never put in a URL
  and never logged.
"""

from __future__ import annotations

import contextlib
import hmac
import ipaddress
import secrets
import socket
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from urllib.parse import urlsplit

from seaskin_gateway.core.schema import COMMANDS

DEFAULT_COMMANDS = frozenset({"tare"})
FINGER_RATE = 1.0  # commands per second per finger ...
FINGER_BURST = 2  # ... after a burst of this many
TOTAL_RATE = 5.0  # commands per second through this dashboard ...
TOTAL_BURST = 10
LOGIN_RATE = 1.0  # failed logins per second (a token has 144 random bits: this is hygiene)
SESSION_S = 12 * 3600.0
MAX_SESSIONS = 64
COOKIE = "seaskin_session"

_LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def is_wildcard(host: str) -> bool:
    return host in ("", "0.0.0.0", "::")


def local_names(bind_host: str, extra: Iterable[str] = ()) -> frozenset[str]:
    """The names a request may use for a dashboard listening on ``bind_host``."""
    names = {n.lower() for n in (*_LOOPBACK_NAMES, *extra)}
    if is_wildcard(bind_host):
        hostname = socket.gethostname()
        names |= {hostname.lower(), socket.getfqdn().lower()}
        with contextlib.suppress(OSError):
            names |= {str(info[4][0]) for info in socket.getaddrinfo(hostname, None)}
    else:
        names.add(bind_host.lower())
    return frozenset(names)


def split_host(value: str) -> tuple[str, int | None] | None:
    """A Host header's (name, port); None if it is not one."""
    value = value.strip().lower()
    if value.startswith("["):
        end = value.find("]")
        if end < 0:
            return None
        name, rest = value[1:end], value[end + 1:]
    else:
        name, _, port_text = value.partition(":")
        rest = f":{port_text}" if port_text else ""
    if not name:
        return None
    if not rest:
        return name, None
    if not rest.startswith(":") or not rest[1:].isdigit():
        return None
    return name, int(rest[1:])


@dataclass(frozen=True)
class AccessPolicy:
    names: frozenset[str]
    commands: frozenset[str] = DEFAULT_COMMANDS
    token: str | None = None  # None: commands need no token (loopback only)

    @staticmethod
    def for_bind(bind_host: str, *, extra_names: Iterable[str] = (),
                 commands: Iterable[str] = (), token: str | None = None,
                 require_token: bool = False) -> tuple[AccessPolicy, bool]:
        """The policy for a dashboard on ``bind_host``, and whether its token was made
        here (to be shown to the operator once) rather than given."""
        unknown = set(commands) - set(COMMANDS)
        if unknown:
            raise ValueError(f"unknown command(s) {sorted(unknown)}; one of "
                             f"{', '.join(COMMANDS)}")
        made = False
        if token is None and (require_token or not is_loopback(bind_host)):
            token, made = secrets.token_urlsafe(18), True
        return AccessPolicy(local_names(bind_host, extra_names),
                            DEFAULT_COMMANDS | frozenset(commands), token), made

    def _allowed(self, name: str, asked: int, port: int) -> bool:
        """``name`` at the port we serve on, or an ``--allow-host NAME:PORT`` entry (an
        SSH tunnel's or a proxy's own port)."""
        return (name in self.names and asked == port) or f"{name}:{asked}" in self.names \
            or f"[{name}]:{asked}" in self.names

    def host_allowed(self, host: str | None, port: int) -> bool:
        parts = split_host(host or "")
        if parts is None:
            return False
        name, asked = parts
        return self._allowed(name, asked or 80, port)

    def origin_allowed(self, origin: str | None, port: int) -> bool:
        if not origin or origin == "null":
            return False
        try:
            url = urlsplit(origin)
            asked = url.port
        except ValueError:
            return False
        if url.scheme not in ("http", "https") or url.hostname is None or url.path:
            return False
        default = 443 if url.scheme == "https" else 80
        return self._allowed(url.hostname.lower(), asked or default, port)

    def token_ok(self, offered: str | None) -> bool:
        return self.token is None or (
            offered is not None and hmac.compare_digest(offered.encode(), self.token.encode()))


class RateLimiter:
    """Token buckets per key (at most ``max_keys``, the least recently used forgotten)."""

    def __init__(self, rate_per_s: float, burst: int, max_keys: int = 1024,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.rate = rate_per_s
        self.burst = float(burst)
        self.max_keys = max_keys
        self.clock = clock
        self._buckets: OrderedDict[object, tuple[float, float]] = OrderedDict()

    def allow(self, key: object = None) -> bool:
        now = self.clock()
        tokens, at = self._buckets.pop(key, (self.burst, now))
        tokens = min(self.burst, tokens + (now - at) * self.rate)
        ok = tokens >= 1.0
        self._buckets[key] = (tokens - 1.0 if ok else tokens, now)
        while len(self._buckets) > self.max_keys:
            self._buckets.popitem(last=False)
        return ok


class Sessions:
    """Operator sessions made by a good login: random ids, bounded, expiring."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self._ids: OrderedDict[str, float] = OrderedDict()

    def new(self) -> str:
        sid = secrets.token_urlsafe(24)
        self._ids[sid] = self.clock() + SESSION_S
        while len(self._ids) > MAX_SESSIONS:
            self._ids.popitem(last=False)
        return sid

    def valid(self, sid: str | None) -> bool:
        if not sid:
            return False
        until = self._ids.get(sid)
        if until is None or until < self.clock():
            self._ids.pop(sid, None)
            return False
        return True
