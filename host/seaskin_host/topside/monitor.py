"""``seaskin-host monitor``'s main loop: a Zenoh session, the hub and the web server.

A shutdown (SIGTERM, SIGINT, the end of ``--duration``) is bounded, under a flood and on a
loaded machine too: the hub stops taking samples at once (Zenoh callbacks in flight
return without parsing or locking) and the Zenoh link starts closing in the background
(no more callbacks once undeclared), the web server gives in-flight requests
``shutdown_timeout``, the link's close is waited for at most ``CLOSE_S``, and a
deadline of :data:`SHUTDOWN_S` is armed in :mod:`faulthandler`'s own thread, which runs
without the GIL: past it, every thread's stack goes to stderr and the process exits 1.
"""

from __future__ import annotations

import asyncio
import faulthandler
import logging
import signal
import sys
from collections.abc import Callable

from seaskin_gateway.core.types import SkinGeometry
from seaskin_gateway.zenoh_conf import ZenohSettings

from .access import AccessPolicy, is_loopback
from .hub import Hub, Limits
from .link import ZenohLink
from .server import Dashboard, DisplayOptions, ServerLimits, serve

log = logging.getLogger(__name__)

SHUTDOWN_S = 10.0  # from a stop to the process's exit, at most


def run_monitor(settings: ZenohSettings, skin: SkinGeometry, host: str, port: int,
                options: DisplayOptions, duration: float = 0.0, *,
                policy: AccessPolicy, token_made: bool = False, limits: Limits | None = None,
                server_limits: ServerLimits | None = None) -> int:
    hub = Hub(limits=limits or Limits(), series_hz=options.rate_hz)
    link = ZenohLink(settings, hub).start()
    try:
        dashboard = Dashboard(hub, link.command, skin, options, link_state=lambda: link.state,
                              policy=policy, limits=server_limits or ServerLimits())
        asyncio.run(_serve(dashboard, host, port, duration, settings.describe(), token_made,
                           link.begin_close))
    finally:
        hub.close()
        link.close()
    return 0


def arm_shutdown_deadline(seconds: float = SHUTDOWN_S) -> None:
    """End the process within ``seconds`` whatever a shutdown step waits for: past it,
    faulthandler's watchdog thread (C, no GIL needed) writes every thread's stack to
    stderr and exits 1."""
    faulthandler.dump_traceback_later(seconds, exit=True)


def say(text: str) -> None:
    """One line on stdout in one write: never split by a log line from another thread
    (stderr often goes to the same pipe)."""
    sys.stdout.write(f"dashboard: {text}\n")
    sys.stdout.flush()


async def _serve(dashboard: Dashboard, host: str, port: int, duration: float,
                 zenoh: str, token_made: bool, unsubscribe: Callable[[], None]) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()

    def shut_down() -> None:
        if not stop.is_set():
            arm_shutdown_deadline()
            # first, so that a flood's callbacks stop competing for the GIL at once
            dashboard.hub.close()
            unsubscribe()  # in the background, while the web server shuts down
            stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, shut_down)
    if duration > 0:
        loop.call_later(duration, shut_down)
    policy = dashboard.policy

    def ready(url: str) -> None:
        log.info("zenoh: %s", zenoh)
        if not is_loopback(host):
            say(f"listening beyond loopback ({host}) over plain HTTP: whoever reaches it "
                "can watch; commands need the operator token")
        if token_made:  # shown once, here; never in a URL or a log line
            say(f"operator token (enter it on the page to send commands): {policy.token}")
        say(f"commands enabled: {', '.join(sorted(policy.commands))}")
        say(url)

    await serve(dashboard, host, port, stop, ready)
