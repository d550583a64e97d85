"""The vehicle's depth and attitude from BlueOS mavlink-server's Zenoh keys (the edge).

:class:`VehicleDepth` subscribes (on the gateway's own Zenoh session) to
``mavlink/<system_id>/<component_id>/<message>`` and ``…/ATTITUDE`` (``[depth]``), turns
each sample into a :class:`DepthReading` with ``source="vehicle"``
(:mod:`.mavjson`), and hands them to the service's loop, which pushes them into the
pipeline like DEPTH frames and publishes them on ``seaskin/<vehicle>/depth``.

``[depth] source``: ``vehicle`` — the vehicle's readings only (DEPTH frames from the bus
are left out); ``auto`` — the bus's DEPTH frames while they come, the vehicle's readings
once the bus has sent none for ``flags.depth_timeout_s`` (and again until the bus
resumes). Readings are stamped on the gateway's bus clock at receipt (mavlink-server's
JSON carries the autopilot's ``time_boot_ms``, not a wall time).
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

from ..core.gateway_config import GatewayConfig
from ..core.types import DepthReading
from . import mavjson

log = logging.getLogger(__name__)
_QUEUE = 256  # readings waiting for the loop at most (the loop takes them every ≤ 20 ms)


class VehicleDepth:
    def __init__(self, cfg: GatewayConfig, session: Any) -> None:
        d = cfg.depth
        self.mode = d.source
        self.timeout_s = cfg.flags.depth_timeout_s
        self.depth_key = mavjson.key(d.system_id, d.component_id, d.message)
        self.attitude_key = mavjson.key(d.system_id, d.component_id, "ATTITUDE")
        self._lock = threading.Lock()
        self._queue: deque[tuple[float, mavjson.MavJson]] = deque(maxlen=_QUEUE)
        self._attitude: tuple[float, float, float] | None = None
        self._attitude_t = -math.inf
        self._last_bus_t = -math.inf  # bus time of the newest DEPTH frame from the skin bus
        self._last_t = -math.inf  # newest reading handed to the pipeline
        self.received = 0
        self.used = 0
        self.bad = 0
        self._subs = [session.declare_subscriber(self.depth_key, self._on_sample)]
        if d.attitude:
            self._subs.append(session.declare_subscriber(self.attitude_key, self._on_sample))
        log.info("vehicle depth: %s from %s (source %s)", d.message, self.depth_key, self.mode)

    def describe(self) -> str:
        return f"depth {self.mode}: vehicle {self.depth_key}"

    def _on_sample(self, sample: Any) -> None:  # Zenoh's thread
        try:
            m = mavjson.parse(bytes(sample.payload.to_bytes()))
        except mavjson.MavJsonError as exc:
            with self._lock:
                self.bad += 1
            log.debug("vehicle: %s: %s", sample.key_expr, exc)
            return
        with self._lock:
            self.received += 1
            self._queue.append((time.time(), m))

    def merge(self, bus: Sequence[DepthReading], bus_offset: float) -> list[DepthReading]:
        """The readings for the pipeline this turn: ``bus`` (the DEPTH frames the assembler
        decoded) and the vehicle's, as ``[depth] source`` says. ``bus_offset``: the bus
        clock − the wall clock (the service's)."""
        with self._lock:
            queued = list(self._queue)
            self._queue.clear()
        if bus:
            self._last_bus_t = max(self._last_bus_t, max(r.timestamp for r in bus))
        out: list[DepthReading] = [] if self.mode == "vehicle" else list(bus)
        for wall, m in queued:
            t = wall + bus_offset
            try:
                att = mavjson.attitude(m)
                if att is not None:
                    self._attitude, self._attitude_t = att, t
                    continue
                recent = self._attitude if t - self._attitude_t <= self.timeout_s else None
                r = mavjson.depth_reading(m, t, recent)
            except mavjson.MavJsonError as exc:
                self.bad += 1
                log.debug("vehicle: %s: %s", m.name, exc)
                continue
            if r is None or t <= self._last_t:
                continue
            if self.mode == "auto" and t - self._last_bus_t <= self.timeout_s:
                continue  # the bus's own DEPTH frames are recent: they are the depth
            out.append(r)
            self._last_t = t
            self.used += 1
        out.sort(key=lambda r: r.timestamp)
        return out

    def counters(self) -> dict[str, int]:
        return {"vehicle_depth_received": self.received, "vehicle_depth_used": self.used,
                "vehicle_depth_bad": self.bad}

    def close(self) -> None:
        for s in self._subs:
            with contextlib.suppress(Exception):  # the session may be closed already
                s.undeclare()
