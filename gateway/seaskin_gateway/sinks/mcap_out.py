"""MCAP output (Foxglove opens it): wrench, taxels, depth, health, status and log streams.

Topics (``<v>`` the vehicle, ``<f>`` a finger): the Zenoh keys with a leading ``/``,
each channel's topic, encoding and schema from ``core.channels.channel_for_key``, the
same as the live Foxglove server's (``seaskin-host foxglove``), so a layout made live
opens a recorded dive::

    /seaskin/<v>/gripper/<f>/wrench   every sample: JSON (live dive log) or CDR (replay)
    /seaskin/<v>/gripper/<f>/taxels   every sample (live dive log only; JSON)
    /seaskin/<v>/gripper/<f>/grip     every sample, the live dive log only (JSON, the
                                      Zenoh grip payload, PAYLOAD_SCHEMAS["grip"])
    /seaskin/<v>/depth                every DEPTH reading (JSON, the Zenoh payload)
    /seaskin/<v>/gateway/health       1 Hz (JSON)
    /seaskin/<v>/gripper/<f>/status   1 Hz and on change (JSON)
    /seaskin/<v>/gateway/log          the gateway's warnings and errors (foxglove.Log, JSON)
    /seaskin/<v>/gripper/wrench_arrows  foxglove.SceneUpdate, 30 Hz (live dive log only)
    /seaskin/<v>/gripper/tf           foxglove.FrameTransforms, 1 Hz (live dive log only)

Every JSON channel carries its payload's JSON Schema (``core.schema.PAYLOAD_SCHEMAS``,
Foxglove's for Log, SceneUpdate, FrameTransforms: ``core.channels``); a
channel is registered with its first message, so a finger that never sent has none.
Messages without a bus time of their own (health, status) are stamped with the bus clock
(the wall clock moved by the latest sample's offset), never with 0.

The live dive log (``wrench_encoding="json"``) writes the wrench stream as the Zenoh
wrench payload (JSON, ``core.schema.wrench_payload``); the replay's wrench stream is binary
(CDR with the ROS 2 message definition
:data:`GRIP_WRENCH_MSG` in the file, which Foxglove decodes) because formatting ~30
floats of JSON per sample cost more than everything else in a replay; it is encoded
for a whole batch at once with a numpy structured array. Taxel volts are not repeated
here: the dive log's BLF holds every raw frame, and replaying it reproduces them.
Message times are the bus timestamps (ns). :meth:`McapOut.flush` closes the current
chunk and flushes the file; the live service calls it at least once a second. The CDR
stream is written in bulk through :mod:`.mcap_bulk` (the one adapter to the library's
private writer state, version-pinned) and through ``add_message`` where that is not
supported.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..core import channels, schema
from ..core.depth import depth_m
from ..core.errors import DataError
from ..core.gateway_config import GatewayConfig
from ..core.grip import GripEvent
from ..core.pipeline import WrenchBatch
from ..core.types import DepthReading
from .base import Sink
from .mcap_bulk import bulk_writer
from .records import GripFormatter, PayloadFormatter

GRIP_WRENCH_NAME = "seaskin_msgs/msg/GripWrench"
GRIP_WRENCH_MSG = """\
# One finger's grip wrench (seaskin gateway), skin frame, N and N*m.
float64 t            # bus time of the sample's first CAN frame, s
uint8 node           # skin CAN node
uint8 seq            # sample sequence number (wraps at 256)
uint16 flags         # bit i = seaskin_gateway.core.types.Flag number i
float64 fx
float64 fy
float64 fz
float64 tz
float64 fx_filtered
float64 fy_filtered
float64 fz_filtered
float64 tz_filtered
float64 depth_pa     # NaN when unknown
bool contact
"""
#: CDR little-endian: 4-byte encapsulation header, then fields aligned to their size
#: (relative to the end of the header): t@0 node@8 seq@9 flags@10, doubles from 16.
CDR_DTYPE = np.dtype({
    "names": ["hdr", "t", "node", "seq", "flags", "w", "wf", "depth", "contact"],
    "formats": ["<u4", "<f8", "u1", "u1", "<u2", ("<f8", 4), ("<f8", 4), "<f8", "u1"],
    "offsets": [0, 4, 12, 13, 14, 20, 52, 84, 92], "itemsize": 93})
_CDR_LE = int.from_bytes(b"\x00\x01\x00\x00", "little")


def encode_cdr(batch: WrenchBatch) -> bytes:
    """All rows of ``batch`` as consecutive GripWrench CDR messages (itemsize each)."""
    a = np.zeros(len(batch), CDR_DTYPE)
    a["hdr"] = _CDR_LE
    a["t"] = batch.t
    a["node"] = batch.node
    a["seq"] = batch.seq & 0xFF
    a["flags"] = batch.flags & 0xFFFF
    a["w"] = batch.wrench
    a["wf"] = batch.wrench_filtered
    a["depth"] = batch.depth_pa
    a["contact"] = batch.contact
    return a.tobytes()


def _lookup(table: dict[int, int], keys: np.ndarray) -> np.ndarray:
    lut = np.zeros(max(table) + 1, np.int64)
    for k, v in table.items():
        lut[k] = v
    return lut[keys]


class McapOut(Sink):
    name = "mcap"

    def __init__(self, path: str | Path, cfg: GatewayConfig, *, chunk_size: int = 1 << 20,
                 wrench_encoding: str = "cdr") -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.cfg = cfg
        try:
            self._file: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise DataError(f"{self.path}: cannot write: {exc.strerror or exc}") from None
        self._w = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._w.start(profile="", library="seaskin-gateway")
        self._json = wrench_encoding == "json"
        self._schemas: dict[str, int] = {}
        self._wrench_topic = {f.node: schema.key_wrench(cfg.vehicle, f.name)
                              for f in cfg.fingers}
        self._ch_wrench: dict[int, int] = {}  # node → channel, registered at its first sample
        # the live dive log keeps the taxels too: the same channels as the live
        # Foxglove server (core.channels); the replay leaves them to the BLF
        self._fmt = PayloadFormatter(cfg.vehicle, {f.node: (f.name, f.frame_id)
                                                   for f in cfg.fingers},
                                     {f.node: list(f.skin.taxel_names) for f in cfg.fingers}
                                     if self._json else None)
        self._taxels_topic = {f.node: schema.key_taxels(cfg.vehicle, f.name)
                              for f in cfg.fingers}
        self._scene = _Scene(cfg) if self._json else None
        self._ch: dict[str, int] = {}
        self._grip_topic = {f.node: schema.key_grip(cfg.vehicle, f.name) for f in cfg.fingers}
        self._ch_grip: dict[int, int] = {}  # node → channel (the live log's JSON only)
        self._grip_fmt = GripFormatter(cfg.vehicle, {f.node: f.name for f in cfg.fingers},
                                       [f.node for f in cfg.fingers])
        self._grip_events: Sequence[GripEvent] = ()
        self._mu: Sequence[float] = ()
        self._bulk = None if self._json else bulk_writer(self._w, CDR_DTYPE.itemsize)
        self._seq = 0
        self.messages = 0
        self._offset: float | None = None  # bus clock − wall clock, from the latest sample

    def _schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = self._schemas.get(name)
        if sid is None:
            sid = self._schemas[name] = self._w.register_schema(name, encoding, data)
        return sid

    def _channel(self, key: str) -> int:
        """The channel of a Zenoh key: topic, encoding and schema from
        ``core.channels.channel_for_key`` (the live Foxglove server's), or the CDR
        GripWrench definition for the replay's wrench stream."""
        ch = self._ch.get(key)
        if ch is None:
            spec = channels.channel_for_key(key)
            if spec is None:
                raise ValueError(f"no MCAP channel for key {key!r}")
            if spec.topic.endswith("/wrench") and not self._json:
                sid = self._schema(GRIP_WRENCH_NAME, "ros2msg", GRIP_WRENCH_MSG.encode())
                ch = self._w.register_channel(spec.topic, "cdr", sid)
            else:
                ch = self._register(spec)
            self._ch[key] = ch
        return ch

    def _register(self, spec: channels.ChannelSpec) -> int:
        sid = self._schema(spec.schema_name, spec.schema_encoding, spec.schema_data)
        return self._w.register_channel(spec.topic, spec.message_encoding, sid)

    def _wrench_channel(self, node: int) -> int:
        ch = self._ch_wrench.get(node)
        if ch is None:
            ch = self._ch_wrench[node] = self._channel(self._wrench_topic[node])
        return ch

    def now(self) -> float:
        """Bus time now: the wall clock moved by the latest sample's offset (the wall
        clock itself before any sample: SocketCAN and the `remote` server stamp with it).
        In a replay, that is the latest sample's time."""
        return time.time() + (self._offset or 0.0)

    def _seen(self, t_last: float) -> None:
        self._offset = t_last - time.time()

    def _add(self, channel: int, t: float, data: bytes) -> None:
        ns = int(t * 1e9)
        self._seq += 1
        self._w.add_message(channel, ns, data, ns, self._seq)
        self.messages += 1

    def on_wrenches(self, batch: WrenchBatch) -> None:
        n = len(batch)
        if n == 0:
            return
        for node in np.unique(batch.node).tolist():
            self._wrench_channel(node)
        times = (batch.t * 1e9).astype(np.int64)
        if self._json:
            rows = self._fmt.rows(batch, time.time())
            ns_list = times.tolist()
            add = self._w.add_message
            for (node, payload, taxels), ns in zip(rows, ns_list, strict=True):
                self._seq += 1
                add(self._ch_wrench[node], ns, payload, ns, self._seq)
                if taxels is not None:
                    self._seq += 1
                    add(self._channel(self._taxels_topic[node]), ns, taxels, ns, self._seq)
                    self.messages += 1
            self.messages += n
            self._grip_rows(batch, ns_list)
            self._seen(float(batch.t[-1]))
            if self._scene is not None:
                for spec, t, message in self._scene.update(batch, rows):
                    ch = self._ch.get(spec.topic)
                    if ch is None:
                        ch = self._ch[spec.topic] = self._register(spec)
                    self._add(ch, t, schema.dumps(message))
            return
        channels = np.array([self._ch_wrench[int(x)] for x in batch.node.tolist()]
                            if n < 64 else _lookup(self._ch_wrench, batch.node))
        seqs = self._seq + 1 + np.arange(n)
        data = encode_cdr(batch)
        if self._bulk is None or not self._bulk.add(channels, seqs, times, data):
            size = CDR_DTYPE.itemsize
            add = self._w.add_message
            for i, (ch, ns) in enumerate(zip(channels.tolist(), times.tolist(), strict=True)):
                add(ch, ns, data[i * size:(i + 1) * size], ns, int(seqs[i]))
        self._seq += n
        self.messages += n
        self._seen(float(batch.t[-1]))

    def on_grip(self, events: Sequence[GripEvent], mu: Sequence[float]) -> None:
        self._grip_events = events
        self._mu = mu

    def _grip_rows(self, batch: WrenchBatch, ns_list: list[int]) -> None:
        """The live log's ``…/grip`` stream: the Zenoh grip payloads, one per sample (the
        event on its sample), on a channel per finger with PAYLOAD_SCHEMAS["grip"]."""
        rows = self._grip_fmt.rows(batch, self._grip_events, self._mu)
        self._grip_events = ()
        add = self._w.add_message
        for (node, payload), ns in zip(rows, ns_list, strict=False):  # none: no grip
            ch = self._ch_grip.get(node)
            if ch is None:
                ch = self._ch_grip[node] = self._channel(self._grip_topic[node])
            self._seq += 1
            add(ch, ns, payload, ns, self._seq)
        self.messages += len(rows)

    def on_depth(self, readings: Sequence[DepthReading]) -> None:
        topic = schema.key_depth(self.cfg.vehicle)
        for r in readings:
            self._add(self._channel(topic), r.timestamp, schema.dumps(schema.depth_payload(
                vehicle=self.cfg.vehicle, t=r.timestamp, pressure_pa=r.pressure_pa,
                depth_m=depth_m(r.pressure_pa), temperature_c=r.temperature_c,
                sensor_fault=r.sensor_fault, source=r.source, attitude=r.attitude)))

    def on_health(self, health: Mapping[str, Any]) -> None:
        self._add(self._channel(schema.key_health(self.cfg.vehicle)), self.now(),
                  schema.dumps(health))

    def on_status(self, statuses: Sequence[Mapping[str, Any]]) -> None:
        when = self.now()
        for s in statuses:
            self._add(self._channel(schema.key_status(self.cfg.vehicle, str(s["finger"]))),
                      when, schema.dumps(s))

    def on_log(self, record: Mapping[str, Any]) -> None:
        ts = record["timestamp"]
        t = ts["sec"] + ts["nsec"] / 1e9 + (self._offset or 0.0)
        self._add(self._channel(schema.key_log(self.cfg.vehicle)), t,
                  schema.dumps(channels.log_message(record)))

    def flush(self) -> None:
        self._w.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._w.finish()
            self._file.close()


class _Scene:
    """The dive log's wrench arrows and finger frames (``core.channels``): the latest
    filtered wrench of each finger every 1/SCENE_HZ s of bus time, the frames every
    TF_PERIOD_S, as the live Foxglove server sends them."""

    def __init__(self, cfg: GatewayConfig) -> None:
        self.vehicle = cfg.vehicle
        self.frames = [f.frame_id or f"{f.name}_skin" for f in cfg.fingers]
        self.scene = channels.scene_channel(cfg.vehicle)
        self.tf = channels.tf_channel(cfg.vehicle)
        self.clock = channels.SceneClock()
        self.latest: dict[int, Any] = {}

    def update(self, batch: WrenchBatch, rows: list[tuple[int, bytes, bytes | None]]
               ) -> list[tuple[channels.ChannelSpec, float, dict[str, Any]]]:
        t = float(batch.t[-1])
        out: list[tuple[channels.ChannelSpec, float, dict[str, Any]]] = []
        if self.clock.tf_due(t):
            out.append((self.tf, t, channels.frame_transforms(self.vehicle, self.frames, t)))
        if self.clock.scene_due(t):
            last: dict[int, bytes] = {}
            for node, payload, _ in rows:
                last[node] = payload
            for node, payload in last.items():
                self.latest[node] = schema.loads(payload)
            out.append((self.scene, t, channels.scene_update(
                self.latest[k] for k in sorted(self.latest))))
        return out
