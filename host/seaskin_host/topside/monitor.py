"""``seaskin-host monitor``'s main loop: a Zenoh session, the hub and the web server."""

from __future__ import annotations

import asyncio
import logging
import signal

from seaskin_gateway.core.types import SkinGeometry
from seaskin_gateway.zenoh_conf import ZenohSettings

from .hub import Hub
from .link import ZenohLink
from .server import Dashboard, DisplayOptions, serve

log = logging.getLogger(__name__)


def run_monitor(settings: ZenohSettings, skin: SkinGeometry, host: str, port: int,
                options: DisplayOptions, duration: float = 0.0) -> int:
    hub = Hub(series_hz=options.rate_hz)
    link = ZenohLink(settings, hub).start()
    try:
        dashboard = Dashboard(hub, link.command, skin, options, link_state=lambda: link.state)
        asyncio.run(_serve(dashboard, host, port, duration, settings.describe()))
    finally:
        link.close()
    return 0


async def _serve(dashboard: Dashboard, host: str, port: int, duration: float,
                 zenoh: str) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    if duration > 0:
        loop.call_later(duration, stop.set)

    def ready(url: str) -> None:
        log.info("zenoh: %s", zenoh)
        print(f"dashboard: {url}", flush=True)

    await serve(dashboard, host, port, stop, ready)
