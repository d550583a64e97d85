"""``seaskin-host watch``'s loops: a Zenoh session feeding the hub, rich drawing it."""

from __future__ import annotations

import signal
import sys
import threading
import time

from rich.console import Console
from rich.live import Live
from seaskin_gateway.zenoh_conf import ZenohSettings

from .bridge import WITHOUT_TAXELS, subscribe
from .hub import Hub
from .terminal import render
from .view import build_view

SETTLE_S = 1.2  # after the first wrench: long enough for the 1 Hz health and status


def _header(settings: ZenohSettings, hub: Hub) -> str:
    c = hub.counters()
    return (f"seaskin watch · zenoh {settings.describe()} · received {c.received} · "
            f"bad {c.bad_payloads} · events dropped {c.events_dropped}")


def watch_once(settings: ZenohSettings, wait_s: float, stale_after: float) -> int:
    """Print one snapshot once a wrench has arrived (and the others had time to)."""
    session = settings.open()
    hub = Hub()
    got_wrench = threading.Event()
    sub = subscribe(session, hub,
                    lambda m: got_wrench.set() if m.topic == "wrench" else None,
                    keys=WITHOUT_TAXELS)
    try:
        if not got_wrench.wait(wait_s):
            print(f"seaskin-host watch: no wrench within {wait_s:g} s "
                  f"({settings.describe()})", file=sys.stderr)
            return 1
        time.sleep(SETTLE_S)  # let the other fingers' and the 1 Hz topics' samples arrive
        views = build_view(hub.snapshot(), hub.now(), stale_after=stale_after)
        Console(soft_wrap=False, width=160).print(render(views, _header(settings, hub)))
        return 0
    finally:
        sub.undeclare()
        session.close()


def watch_live(settings: ZenohSettings, rate_hz: float, stale_after: float,
               duration: float) -> int:
    session = settings.open()
    hub = Hub()
    sub = subscribe(session, hub, keys=WITHOUT_TAXELS)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    end = time.monotonic() + duration if duration > 0 else None
    try:
        # a terminal's own width; piped, as wide as --once's table (no column cut short)
        console = Console(soft_wrap=False, width=None if sys.stdout.isatty() else 160)
        with Live(render([]), console=console, refresh_per_second=rate_hz,
                  screen=False) as live:
            while not stop.wait(1.0 / rate_hz):  # the redraw clock
                views = build_view(hub.snapshot(), hub.now(), stale_after=stale_after)
                live.update(render(views, _header(settings, hub)))
                if end is not None and time.monotonic() >= end:
                    break
        return 0
    finally:
        sub.undeclare()
        session.close()
