"""``seaskin-host foxglove``'s main loop: start, say where, wait for a stop, stop."""

from __future__ import annotations

import logging
import signal
import sys
import threading
from typing import Any

from seaskin_gateway.zenoh_conf import ZenohSettings

from ..topside.monitor import arm_shutdown_deadline
from .live import app_url, start_live

log = logging.getLogger(__name__)


def say(text: str) -> None:
    sys.stdout.write(f"foxglove: {text}\n")
    sys.stdout.flush()


def serve_foxglove(settings: ZenohSettings, host: str, port: int, scene_hz: float,
                   duration: float, check_samples: bool = True) -> int:
    live = start_live(settings, host, port, scene_hz, check_samples=check_samples)
    stop = threading.Event()

    def on_signal(_sig: int, _frame: Any) -> None:
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    log.info("zenoh: %s", settings.describe())
    if host not in ("127.0.0.1", "::1", "localhost"):
        say(f"listening beyond loopback ({host}): whoever reaches the port can watch")
    if not check_samples:
        say("--check slow: wrench, taxels and grip payloads go out unchecked")
    say(f"{live.url} (in Foxglove: Open connection → Foxglove WebSocket)")
    say(f"open {app_url(live.url)}")
    stop.wait(duration if duration > 0 else None)
    arm_shutdown_deadline()
    live.stop()
    b = live.bridge
    say(f"stopped: {b.forwarded} messages forwarded on {len(b.topics())} channels, "
        f"{b.counts['refused']} refused"
        + (f" (last: {b.last_refusal})" if b.counts["refused"] else ""))
    return 0
