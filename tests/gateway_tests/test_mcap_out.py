"""The MCAP files as an independent reader sees them: the python ``mcap`` reader with CRC
checks, and every JSON message validated with ``jsonschema`` against the JSON Schema its
own channel carries (which must be the payload's real schema, not ``{"type": "object"}``).

* the live dive log: health and status written before any sample are on the bus clock
  (the wall clock), never at log_time 0 (a Foxglove timeline from 1970);
* the replay: no channel for a configured finger that never sent, health and status
  topics as in the dive log, the CDR wrench stream with its ROS 2 definition;
* the bulk writer adapter (the one place using mcap's private writer state): pinned to
  the installed version, and a bulk-written file reads back exactly as one written
  through the public ``add_message`` (messages, times, index and statistics).
"""

from __future__ import annotations

import io
import json
import time
from pathlib import Path
from typing import Any

import can
import jsonschema
import numpy as np
from mcap.reader import make_reader
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core import schema
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.sinks import mcap_bulk
from seaskin_gateway.sinks.divelog import DiveLog
from seaskin_gateway.sinks.mcap_out import CDR_DTYPE

from gateway_tests.gwkit import clean_stream, tiny_model, write_log
from gateway_tests.test_replay import run_replay, write_config


def read_all(path: Path) -> list[tuple[Any, Any, Any]]:
    """(schema, channel, message) of every message; every JSON message validated."""
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for sch, ch, msg in reader.iter_messages(log_time_order=False):
            if ch.message_encoding == "json":
                assert sch is not None and sch.encoding == "jsonschema", ch.topic
                js = json.loads(sch.data)
                assert js != {"type": "object"} and js.get("properties"), ch.topic
                jsonschema.validate(json.loads(msg.data), js)
            out.append((sch, ch, msg))
        summary = reader.get_summary()
        assert summary is not None
        used = {c.id for _, c, _ in out}
        empty = [c.topic for c in summary.channels.values() if c.id not in used]
        assert not empty, f"channels without a message: {empty}"
    return out


def _batch(n: int, t0: float) -> WrenchBatch:
    return WrenchBatch(np.arange(n) % 3, np.arange(n), t0 + np.arange(n) / 500,
                       np.zeros((n, 8)), np.zeros((n, 7)), np.zeros((n, 7)), np.ones((n, 4)),
                       np.ones((n, 4)) / 2, np.full(n, 2e5), np.zeros(n, np.int64),
                       np.zeros(n, bool), np.zeros((n, 7), bool))


def test_dive_log_never_writes_at_time_zero(tmp_path: Path) -> None:
    cfg = load_gateway_config()
    health = schema.health_payload(vehicle=cfg.vehicle, uptime_s=0.1, counters={"frames": 0},
                                   rates_hz={}, latency_ms={}, model={"name": "m"})
    status = [schema.status_payload(vehicle=cfg.vehicle, finger=f.name, node=f.node,
                                    contact=False, baseline="none", flags=["stale"], skin=None,
                                    rate_hz=0.0) for f in cfg.fingers]
    before = time.time()
    log = DiveLog(cfg, tmp_path)
    log.on_health(health)  # the gateway publishes health from the start, before any frame
    log.on_status(status)
    log.on_log(schema.log_payload(t=time.time(), level=30, message="no frames yet",
                                  name="seaskin_gateway.service"))
    t0 = time.time()
    log.on_frames([can.Message(arbitration_id=0x100, data=bytes(8), timestamp=t0)])
    log.on_wrenches(_batch(9, t0))
    log.on_health(health)
    log.close()
    msgs = read_all(log.mcap_path)
    topics = {c.topic for _, c, _ in msgs}
    assert {"/" + schema.key_health(cfg.vehicle), "/" + schema.key_log(cfg.vehicle),
            "/" + schema.key_status(cfg.vehicle, cfg.fingers[0].name)} <= topics
    times = [m.log_time / 1e9 for _, _, m in msgs]
    assert min(times) >= before - 1.0, f"a message at {min(times)} s: the 1970 timeline"
    assert max(times) - min(times) < 60.0


def test_replay_mcap_channels_schemas_and_topics(tmp_path: Path) -> None:
    s = clean_stream([0, 1], 800)  # 1.6 s of bus time: health and status twice
    log = write_log(s.frames, tmp_path / "dive.blf")
    cfg = write_config(tmp_path, tiny_model(tmp_path / "m"), nodes=(0, 1, 2))  # f2 silent
    out = tmp_path / "out.mcap"
    counters = run_replay(log, out, cfg)
    msgs = read_all(out)
    by_topic: dict[str, list[Any]] = {}
    for sch, ch, msg in msgs:
        by_topic.setdefault(ch.topic, []).append((sch, ch, msg))
    assert "/seaskin/testrov/gripper/f2/wrench" not in by_topic
    for finger in ("f0", "f1"):
        wrench = by_topic[f"/seaskin/testrov/gripper/{finger}/wrench"]
        assert len(wrench) == 800
        sch, ch, msg = wrench[0]
        assert sch.encoding == "ros2msg" and ch.message_encoding == "cdr"
        assert np.frombuffer(msg.data, CDR_DTYPE)[0]["node"] == int(finger[1])
    for finger in ("f0", "f1", "f2"):  # every configured finger has a status
        assert len(by_topic[f"/seaskin/testrov/gripper/{finger}/status"]) >= 2
    health = [json.loads(m.data) for _, _, m in by_topic["/seaskin/testrov/gateway/health"]]
    assert len(health) >= 2 and health[-1]["counters"]["samples"] == counters["samples"]
    first = min(m.log_time for _, _, m in msgs) / 1e9
    assert abs(first - s.t[(0, 0)]) < 0.1  # the log's own clock, from its first sample


def _write(path: Path, bulk: bool) -> None:
    from mcap.writer import CompressionType, Writer

    rng = np.random.default_rng(3)
    n, size = 500, 24
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096, compression=CompressionType.ZSTD)
        w.start(profile="", library="test")
        sid = w.register_schema("x", "ros2msg", b"uint8[24] data\n")
        chans = [w.register_channel(f"c{i}", "cdr", sid) for i in range(3)]
        channels = np.array([chans[i % 3] for i in range(n)])
        times = (1.7e18 + np.arange(n) * 2e6).astype(np.int64)
        seqs = np.arange(1, n + 1)
        data = rng.integers(0, 256, n * size, np.uint8).tobytes()
        writer = mcap_bulk.bulk_writer(w, size) if bulk else None
        for lo in range(0, n, 100):  # five batches, crossing chunk boundaries
            sl = slice(lo, lo + 100)
            if writer is not None and writer.add(channels[sl], seqs[sl], times[sl],
                                                 data[lo * size:(lo + 100) * size]):
                continue
            assert not bulk, "the bulk writer refused a batch"
            for i in range(lo, lo + 100):
                w.add_message(int(channels[i]), int(times[i]), data[i * size:(i + 1) * size],
                              int(times[i]), int(seqs[i]))
        w.finish()


def test_bulk_writer_is_pinned_and_equals_the_public_api(tmp_path: Path) -> None:
    from importlib.metadata import version

    assert mcap_bulk.supported(), (
        f"mcap {version('mcap')} is outside the bulk writer's pinned range "
        f"{mcap_bulk.SUPPORTED}: check its private writer state, then move the pin")
    a, b = tmp_path / "bulk.mcap", tmp_path / "public.mcap"
    _write(a, bulk=True)
    _write(b, bulk=False)

    def records(path: Path) -> tuple[Any, ...]:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            msgs = [(c.topic, m.sequence, m.log_time, m.publish_time, m.data)
                    for _, c, m in reader.iter_messages()]
            st = reader.get_summary().statistics  # type: ignore[union-attr]
            return (msgs, st.message_count, st.message_start_time, st.message_end_time,
                    dict(st.channel_message_counts))

    # equal but for where chunks end (a bulk batch closes a chunk after the batch)
    assert records(a) == records(b)
    assert _indexed(a) == _indexed(b) == sorted(records(b)[0], key=lambda r: r[2])


def _indexed(path: Path) -> list[tuple[Any, ...]]:
    """Every message as the chunks' message indexes point to it: each entry's offset
    must hold a Message record of the index's channel at the entry's log time."""
    import struct

    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import StreamReader, get_chunk_data_stream

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        topics = {i: c.topic for i, c in summary.channels.items()}
    out: list[tuple[Any, ...]] = []
    data = b""
    with open(path, "rb") as f:
        for rec in StreamReader(f, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                stream, n = get_chunk_data_stream(rec, validate_crc=True)
                data = stream.read(n)
            elif isinstance(rec, MessageIndex):
                assert [t for t, _ in rec.records] == sorted(t for t, _ in rec.records)
                for log_time, offset in rec.records:
                    op, length, ch, seq, lt, pt = struct.unpack_from("<BQHIQQ", data, offset)
                    assert (op, ch, lt) == (0x05, rec.channel_id, log_time)
                    body = data[offset + 31:offset + 9 + length]
                    out.append((topics[ch], seq, lt, pt, body))
    return sorted(out, key=lambda r: r[2])


def test_bulk_writer_steps_aside_for_an_unknown_writer() -> None:
    assert mcap_bulk.bulk_writer(io.BytesIO(), 8) is None
