"""MCAP output (Foxglove opens it): wrench, depth, health and status streams as JSON.

Topics (``<v>`` the vehicle, ``<f>`` a finger; the same names as the Zenoh keys)::

    seaskin/<v>/gripper/<f>/wrench   every sample (the replay's jsonl record)
    seaskin/<v>/depth                every DEPTH reading
    seaskin/<v>/gateway/health       1 Hz (live)
    seaskin/<v>/gripper/<f>/status   1 Hz (live)

Message times are the bus timestamps (ns). :meth:`McapOut.flush` closes the current
chunk and flushes the file; the live service calls it at least once a second.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from ..core import schema
from ..core.depth import depth_m
from ..core.errors import DataError
from ..core.gateway_config import GatewayConfig
from ..core.pipeline import WrenchBatch
from ..core.types import DepthReading
from .base import Sink
from .records import wrench_rows

_OBJ = {"type": "object"}
_W = {"type": "object", "properties": {k: {"type": "number"} for k in ("fx", "fy", "fz", "tz")}}
WRENCH_SCHEMA = {
    "title": "seaskin.Wrench", "type": "object",
    "properties": {"t": {"type": "number"}, "node": {"type": "integer"},
                   "finger": {"type": "string"}, "seq": {"type": "integer"},
                   "raw_v": {"type": "array", "items": {"type": "number"}},
                   "taxel_v": {"type": "array", "items": {"type": "number"}},
                   "baseline_v": {"type": "array", "items": {"type": "number"}},
                   "wrench": _W, "wrench_filtered": _W,
                   "depth_pa": {"type": ["number", "null"]},
                   "flags": {"type": "array", "items": {"type": "string"}},
                   "contact": {"type": "boolean"}}}


class McapOut(Sink):
    name = "mcap"

    def __init__(self, path: str | Path, cfg: GatewayConfig, *, chunk_size: int = 1 << 20,
                 ) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.cfg = cfg
        try:
            self._file: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise DataError(f"{self.path}: cannot write: {exc.strerror or exc}") from None
        self._w = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._w.start(profile="", library="seaskin-gateway")
        enc = "jsonschema"
        self._s_wrench = self._w.register_schema("seaskin.Wrench", enc,
                                                 json.dumps(WRENCH_SCHEMA).encode())
        self._s_obj = self._w.register_schema("seaskin.Object", enc, json.dumps(_OBJ).encode())
        self._names = {f.node: f.name for f in cfg.fingers}
        self._ch_wrench = {f.node: self._w.register_channel(
            schema.key_wrench(cfg.vehicle, f.name), "json", self._s_wrench)
            for f in cfg.fingers}
        self._ch: dict[str, int] = {}
        self._seq = 0
        self.messages = 0
        self.last_t = 0.0

    def _channel(self, topic: str) -> int:
        ch = self._ch.get(topic)
        if ch is None:
            ch = self._ch[topic] = self._w.register_channel(topic, "json", self._s_obj)
        return ch

    def _add(self, channel: int, t: float, data: bytes) -> None:
        ns = int(t * 1e9)
        self._seq += 1
        self._w.add_message(channel, ns, data, ns, self._seq)
        self.messages += 1

    def on_wrenches(self, batch: WrenchBatch) -> None:
        rows = wrench_rows(batch, self._names)
        add = self._w.add_message
        for node, t, row in zip(batch.node.tolist(), batch.t.tolist(), rows, strict=True):
            ns = int(t * 1e9)
            self._seq += 1
            add(self._ch_wrench[node], ns, row.encode(), ns, self._seq)
        self.messages += len(rows)
        if rows:
            self.last_t = float(batch.t[-1])

    def on_depth(self, readings: Sequence[DepthReading]) -> None:
        topic = schema.key_depth(self.cfg.vehicle)
        for r in readings:
            self._add(self._channel(topic), r.timestamp, schema.dumps(schema.depth_payload(
                vehicle=self.cfg.vehicle, t=r.timestamp, pressure_pa=r.pressure_pa,
                depth_m=depth_m(r.pressure_pa), temperature_c=r.temperature_c,
                sensor_fault=r.sensor_fault)))

    def on_health(self, health: Mapping[str, Any]) -> None:
        self._add(self._channel(schema.key_health(self.cfg.vehicle)),
                  float(health.get("t", self.last_t)), schema.dumps(health))

    def on_status(self, statuses: Sequence[Mapping[str, Any]]) -> None:
        for s in statuses:
            self._add(self._channel(schema.key_status(self.cfg.vehicle, str(s["finger"]))),
                      float(s.get("t", self.last_t)), schema.dumps(s))

    def flush(self) -> None:
        self._w.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._w.finish()
            self._file.close()
