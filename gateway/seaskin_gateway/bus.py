"""Opening the configured python-can bus, with a one-line error (not a command)."""

from __future__ import annotations

from typing import Any

from .core.errors import ConfigError
from .core.gateway_config import GatewayConfig


def open_bus(cfg: GatewayConfig) -> Any:
    import can

    b = cfg.bus
    kwargs: dict[str, Any] = {"interface": b.interface, "channel": b.channel,
                              "receive_own_messages": b.receive_own_messages}
    if b.bitrate is not None:
        kwargs["bitrate"] = b.bitrate
    try:
        return can.Bus(**kwargs)
    except Exception as exc:  # python-can raises many kinds (CanError, OSError, ImportError…)
        raise ConfigError(cfg.source, "bus", f"cannot open {b.interface} bus "
                          f"{b.channel!r}: {exc.__class__.__name__}: {exc}") from None
