"""systemd readiness and watchdog notifications (``sd_notify``), no dependency needed.

Under a ``Type=notify`` unit systemd sets ``$NOTIFY_SOCKET``; with ``WatchdogSec=`` it
also sets ``$WATCHDOG_USEC`` (and ``$WATCHDOG_PID``). The gateway's loop must prove it
is alive at least that often or systemd kills and restarts it.

Wire it as one more sink (all its work is in :meth:`Watchdog.poll`, which the loop calls
every turn)::

    from seaskin_gateway.watchdog import Watchdog
    wd = Watchdog.from_environment()        # None-safe: does nothing outside systemd
    sinks.append(wd)                        # READY=1 on the first poll, then WATCHDOG=1

It pings at half the watchdog interval, only from the loop: a loop stuck for longer
than ``WatchdogSec`` stops the pings, which is the point. ``STATUS=`` carries a short
summary from the latest health payload (``systemctl status seaskin-gateway`` shows it).
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Mapping
from typing import Any

from .sinks.base import Sink

log = logging.getLogger(__name__)


def notify_address(env: Mapping[str, str]) -> str | None:
    """The datagram socket systemd listens on (``@`` = Linux abstract namespace)."""
    path = env.get("NOTIFY_SOCKET", "")
    if not path:
        return None
    if path.startswith("@"):
        return "\0" + path[1:]
    return path if path.startswith("/") else None


def watchdog_interval_s(env: Mapping[str, str], pid: int | None = None) -> float | None:
    """``WATCHDOG_USEC`` in seconds, if it is meant for this process."""
    usec = env.get("WATCHDOG_USEC", "")
    owner = env.get("WATCHDOG_PID", "")
    if not usec.isdigit() or int(usec) == 0:
        return None
    if owner and owner.isdigit() and int(owner) != (pid if pid is not None else os.getpid()):
        return None
    return int(usec) / 1e6


class Watchdog(Sink):
    name = "watchdog"

    def __init__(self, address: str | None, interval_s: float | None) -> None:
        self.address = address
        self.interval_s = interval_s
        self.ping_every_s = interval_s / 2 if interval_s else None
        self._sock: socket.socket | None = None
        self._ready = False
        self._next_ping = 0.0
        self._status = ""
        self.sent = 0
        self.errors = 0
        if address is not None:
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            # Never block the loop: a datagram queue that nobody drains (10 deep by
            # default) must cost a lost notification, not a stalled gateway.
            self._sock.setblocking(False)

    @classmethod
    def from_environment(cls, env: Mapping[str, str] | None = None) -> Watchdog:
        e = os.environ if env is None else env
        return cls(notify_address(e), watchdog_interval_s(e))

    @property
    def enabled(self) -> bool:
        return self._sock is not None

    def notify(self, **fields: str | int) -> bool:
        """Send ``KEY=value`` lines; False (and counted) if systemd cannot be reached or
        its queue is full (non-blocking: the loop never waits for systemd)."""
        if self._sock is None or self.address is None:
            return False
        text = "\n".join(f"{k.upper()}={v}" for k, v in fields.items())
        try:
            self._sock.sendto(text.encode(), self.address)
        except OSError as exc:
            self.errors += 1
            if self.errors == 1:
                log.warning("sd_notify to %r failed: %s", self.address, exc)
            return False
        self.sent += 1
        return True

    def poll(self, now: float) -> None:
        if self._sock is None:
            return
        if not self._ready:
            self._ready = self.notify(ready=1, status=self._status or "running",
                                      mainpid=os.getpid())
            self._next_ping = now
        if self.ping_every_s is not None and now >= self._next_ping:
            self.notify(watchdog=1)
            self._next_ping = now + self.ping_every_s

    def on_health(self, health: Mapping[str, Any]) -> None:
        c = health.get("counters", {})
        r = health.get("rates_hz", {})
        alarms = health.get("alarms", [])
        self._status = (f"{r.get('samples', 0.0):.0f} samples/s, {c.get('dropped', 0)} dropped, "
                        f"{c.get('bad_frames', 0)} bad frames"
                        + (f", alarms: {', '.join(alarms)}" if alarms else ""))
        if self._ready:
            self.notify(status=self._status)

    def close(self) -> None:
        if self._sock is not None:
            self.notify(stopping=1, status="stopping")
            self._sock.close()
            self._sock = None
