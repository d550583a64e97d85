"""``seaskin-host monitor``'s main loop: a Zenoh session, the hub and the web server."""

from __future__ import annotations

import asyncio
import logging
import signal
import sys

from seaskin_gateway.core.types import SkinGeometry
from seaskin_gateway.zenoh_conf import ZenohSettings

from .access import AccessPolicy, is_loopback
from .hub import Hub, Limits
from .link import ZenohLink
from .server import Dashboard, DisplayOptions, ServerLimits, serve

log = logging.getLogger(__name__)


def run_monitor(settings: ZenohSettings, skin: SkinGeometry, host: str, port: int,
                options: DisplayOptions, duration: float = 0.0, *,
                policy: AccessPolicy, token_made: bool = False, limits: Limits | None = None,
                server_limits: ServerLimits | None = None) -> int:
    hub = Hub(limits=limits or Limits(), series_hz=options.rate_hz)
    link = ZenohLink(settings, hub).start()
    try:
        dashboard = Dashboard(hub, link.command, skin, options, link_state=lambda: link.state,
                              policy=policy, limits=server_limits or ServerLimits())
        asyncio.run(_serve(dashboard, host, port, duration, settings.describe(), token_made))
    finally:
        link.close()
    return 0


def say(text: str) -> None:
    """One line on stdout in one write: never split by a log line from another thread
    (stderr often goes to the same pipe)."""
    sys.stdout.write(f"dashboard: {text}\n")
    sys.stdout.flush()


async def _serve(dashboard: Dashboard, host: str, port: int, duration: float,
                 zenoh: str, token_made: bool) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    if duration > 0:
        loop.call_later(duration, stop.set)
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
