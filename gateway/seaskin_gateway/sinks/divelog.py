"""The black box: every raw CAN frame through python-can's size-rotating logger (BLF by
default) and the wrench/depth/health/status streams as MCAP (JSON: the Zenoh payloads),
both flushed at least every ``flush_s`` (≤ 1 s), so a crash loses at most that much.

Files in ``[divelog] folder``: ``can-<UTC time>.blf`` (rotated at ``max_bytes`` by
python-can into ``can-<time>_<timestamp>_#NNN.blf``) and ``gateway-<UTC time>.mcap``;
a restart within the same second adds ``-1``, ``-2``… (existing files are never touched).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..core.errors import ConfigError
from ..core.gateway_config import GatewayConfig
from ..core.grip import GripEvent
from ..core.pipeline import WrenchBatch
from ..core.types import DepthReading
from .base import Sink
from .mcap_out import McapOut

log = logging.getLogger(__name__)


class DiveLog(Sink):
    name = "divelog"
    wants_frames = True  # the BLF log keeps every frame

    def __init__(self, cfg: GatewayConfig, folder: Path | None = None) -> None:
        import can

        d = cfg.divelog
        self.folder = Path(folder or d.folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(cfg.source, "divelog.folder",
                              f"cannot create {self.folder}: {exc.strerror}") from None
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        for n in range(1000):  # never overwrite an earlier log (restart within a second)
            tail = f"-{n}" if n else ""
            self.can_path = self.folder / f"can-{stamp}{tail}.{d.can_format}"
            self.mcap_path = self.folder / f"gateway-{stamp}{tail}.mcap"
            if not self.can_path.exists() and not self.mcap_path.exists():
                break
        self._can = can.SizedRotatingLogger(str(self.can_path), max_bytes=d.max_bytes)
        self._mcap = McapOut(self.mcap_path, cfg, wrench_encoding="json")
        self._flush_s = d.flush_s
        self._next_flush = time.monotonic() + self._flush_s
        self.frames = 0

    def on_frames(self, msgs: Sequence[Any]) -> None:
        write = self._can.on_message_received
        for m in msgs:
            write(m)
        self.frames += len(msgs)

    def on_wrenches(self, batch: WrenchBatch) -> None:
        self._mcap.on_wrenches(batch)

    def on_grip(self, events: Sequence[GripEvent], mu: Sequence[float]) -> None:
        self._mcap.on_grip(events, mu)

    def on_depth(self, readings: Sequence[DepthReading]) -> None:
        self._mcap.on_depth(readings)

    def on_health(self, health: Mapping[str, Any]) -> None:
        self._mcap.on_health(health)

    def on_status(self, statuses: Sequence[Mapping[str, Any]]) -> None:
        self._mcap.on_status(statuses)

    def on_log(self, record: Mapping[str, Any]) -> None:
        self._mcap.on_log(record)

    def poll(self, now: float) -> None:
        if now >= self._next_flush:
            self.flush()
            self._next_flush = now + self._flush_s

    def flush(self) -> None:
        w = self._can.writer
        container = getattr(w, "_flush", None)  # BLF: write the pending container
        if container is not None:
            container()
        f = getattr(w, "file", None)
        if f is not None and not f.closed:
            f.flush()
        self._mcap.flush()

    def close(self) -> None:
        self._can.stop()
        self._mcap.close()
