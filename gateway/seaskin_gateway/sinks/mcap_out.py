"""MCAP output (Foxglove opens it): wrench, depth, health and status streams as JSON.

Topics (``<v>`` the vehicle, ``<f>`` a finger; the same names as the Zenoh keys)::

    seaskin/<v>/gripper/<f>/wrench   every sample: CDR, ros2msg seaskin_msgs/msg/GripWrench
    seaskin/<v>/depth                every DEPTH reading (JSON, the Zenoh payload)
    seaskin/<v>/gateway/health       1 Hz, live (JSON)
    seaskin/<v>/gripper/<f>/status   1 Hz, live (JSON)

The live dive log (``wrench_encoding="json"``) writes the wrench stream as the Zenoh
wrench payload (JSON, ``core.schema.wrench_payload``); the replay's wrench stream is binary
(CDR with the ROS 2 message definition
:data:`GRIP_WRENCH_MSG` in the file, which Foxglove decodes) because formatting ~30
floats of JSON per sample cost more than everything else in a replay; it is encoded
for a whole batch at once with a numpy structured array. Taxel volts are not repeated
here: the dive log's BLF holds every raw frame, and replaying it reproduces them.
Message times are the bus timestamps (ns). :meth:`McapOut.flush` closes the current
chunk and flushes the file; the live service calls it at least once a second.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..core import schema
from ..core.depth import depth_m
from ..core.errors import DataError
from ..core.gateway_config import GatewayConfig
from ..core.pipeline import WrenchBatch
from ..core.types import DepthReading
from .base import Sink
from .records import PayloadFormatter

_OBJ = {"type": "object"}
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


class _BulkMessages:
    """Many same-size Message records into the mcap Writer's current chunk at once.

    ``mcap.writer.Writer.add_message`` costs ~10 µs a message in Python; here the records
    of a whole batch are one numpy structured array, and the chunk's message index and
    the file's statistics are updated as ``add_message`` would. This reaches into the
    Writer's private state (mcap 1.6, pinned); if that is not there, :meth:`add` returns
    False and the caller falls back to ``add_message``.
    """

    def __init__(self, writer: Any, size: int) -> None:
        self.w = writer
        self.dtype = np.dtype({
            "names": ["op", "len", "ch", "seq", "log", "pub", "data"],
            "formats": ["u1", "<u8", "<u2", "<u4", "<u8", "<u8", ("u1", size)],
            "offsets": [0, 1, 9, 11, 15, 23, 31], "itemsize": 31 + size})
        self.size = size
        self.ok = all(hasattr(writer, a) for a in (
            "_Writer__chunk_builder", "_Writer__statistics", "_Writer__maybe_finalize_chunk"))

    def add(self, channels: np.ndarray, seqs: np.ndarray, times: np.ndarray,
            payload: bytes) -> bool:
        if not self.ok:
            return False
        cb = self.w._Writer__chunk_builder
        stats = self.w._Writer__statistics
        if cb is None:
            return False
        n = channels.shape[0]
        rec = np.zeros(n, self.dtype)
        rec["op"] = 0x05  # MCAP Message
        rec["len"] = self.dtype.itemsize - 9
        rec["ch"] = channels
        rec["seq"] = seqs
        rec["log"] = times
        rec["pub"] = times
        rec["data"] = np.frombuffer(payload, np.uint8).reshape(n, self.size)
        start = cb.record_writer.count
        offsets = (start + np.arange(n) * self.dtype.itemsize).tolist()
        t_list = times.tolist()
        t_min, t_max = min(t_list), max(t_list)
        from mcap.records import MessageIndex

        for ch in np.unique(channels).tolist():
            sel = np.flatnonzero(channels == ch).tolist()
            idx = cb.message_indices.get(ch)
            if idx is None:
                idx = cb.message_indices[ch] = MessageIndex(channel_id=ch, records=[])
            idx.records.extend((t_list[i], offsets[i]) for i in sel)
            stats.channel_message_counts[ch] += len(sel)
        if cb.num_messages == 0:
            cb.message_start_time = t_min
        else:
            cb.message_start_time = min(cb.message_start_time, t_min)
        cb.message_end_time = max(cb.message_end_time, t_max)
        cb.num_messages += n
        if stats.message_count == 0:
            stats.message_start_time = t_min
        else:
            stats.message_start_time = min(stats.message_start_time, t_min)
        stats.message_end_time = max(stats.message_end_time, t_max)
        stats.message_count += n
        cb.record_writer._buffer.write(rec.tobytes())
        self.w._Writer__maybe_finalize_chunk()
        return True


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
        self._s_obj = self._w.register_schema("seaskin.Object", "jsonschema",
                                              json.dumps(_OBJ).encode())
        self._json = wrench_encoding == "json"
        if self._json:  # the Zenoh wrench payload, as the live dive log keeps it
            self._s_wrench = self._s_obj
        else:
            self._s_wrench = self._w.register_schema(GRIP_WRENCH_NAME, "ros2msg",
                                                     GRIP_WRENCH_MSG.encode())
        self._ch_wrench = {f.node: self._w.register_channel(
            schema.key_wrench(cfg.vehicle, f.name), "json" if self._json else "cdr",
            self._s_wrench) for f in cfg.fingers}
        self._fmt = PayloadFormatter(cfg.vehicle, {f.node: (f.name, f.frame_id)
                                                   for f in cfg.fingers}, None)
        self._ch: dict[str, int] = {}
        self._bulk = _BulkMessages(self._w, CDR_DTYPE.itemsize)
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
        n = len(batch)
        if n == 0:
            return
        times = (batch.t * 1e9).astype(np.int64)
        if self._json:
            rows = self._fmt.rows(batch, time.time())
            for (node, payload, _), ns in zip(rows, times.tolist(), strict=True):
                self._seq += 1
                self._w.add_message(self._ch_wrench[node], ns, payload, ns, self._seq)
            self.messages += n
            self.last_t = float(batch.t[-1])
            return
        channels = np.array([self._ch_wrench[int(x)] for x in batch.node.tolist()]
                            if n < 64 else _lookup(self._ch_wrench, batch.node))
        seqs = self._seq + 1 + np.arange(n)
        if not self._bulk.add(channels, seqs, times, encode_cdr(batch)):
            data = encode_cdr(batch)
            size = CDR_DTYPE.itemsize
            add = self._w.add_message
            for i, (ch, ns) in enumerate(zip(channels.tolist(), times.tolist(), strict=True)):
                add(ch, ns, data[i * size:(i + 1) * size], ns, int(seqs[i]))
        self._seq += n
        self.messages += n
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
