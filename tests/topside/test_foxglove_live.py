"""``seaskin-host foxglove`` as Foxglove sees it: a real server process fed by a real
Zenoh session through a real router (127.0.0.1, no multicast scouting), read by a
WebSocket client written here from the Foxglove WebSocket protocol
(``foxglove.websocket.v1``, which foxglove-sdk's server names ``foxglove.sdk.v1``) with
aiohttp's client (``websockets`` is not installed):

* serverInfo, then advertisements whose topics are exactly the channels of
  ``core.channels`` for the vehicle and fingers published (the Zenoh keys with a leading
  ``/``, arrows and frames), each with a JSON Schema;
* subscribe, then binary messageData frames (opcode 0x01, the subscription id, a
  uint64 timestamp, the payload) on every channel, each payload valid against its
  channel's advertised schema (``jsonschema``), stamped with its sample's bus time;
* the arrows point along the published force, as long as ARROW_M_PER_N says;
* payloads that break their schema, or name another finger than their key, never go out;
* the same channels (topic, encoding, schema) as the dive log's MCAP of the same config.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import struct
import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import aiohttp
import can
import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core import channels, schema
from seaskin_gateway.core.grip import GripColumns
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.sinks.divelog import DiveLog
from seaskin_gateway.zenoh_conf import client_settings
from support import script

from topside.procs import Proc

VEHICLE = "rov1"
FINGERS = ("f0", "f1", "f2")
FORCE = {"f0": (3.0, 0.0, 4.0), "f1": (0.0, -6.0, 0.0), "f2": (0.0, 0.0, -10.0)}
BAD_SEQ = 777_777  # the seq of every payload that must be refused
# The Foxglove app offers both names; foxglove-sdk's server accepts only the new one
# (the messages are those of foxglove.websocket.v1, renamed: foxglove discussion #1131).
PROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")


# -- the Foxglove WebSocket protocol, client side -----------------------------------------
class FoxgloveClient:
    """foxglove.websocket.v1: JSON text ops, binary data frames (opcode, little-endian)."""

    def __init__(self, ws: aiohttp.ClientWebSocketResponse) -> None:
        self.ws = ws
        self.server_info: dict[str, Any] | None = None
        self.channels: dict[int, dict[str, Any]] = {}  # channel id → advertisement
        self.subs: dict[int, int] = {}  # subscription id → channel id
        self.messages: dict[int, list[tuple[int, bytes]]] = defaultdict(list)
        self.frames_bad: list[str] = []

    async def read_one(self, timeout: float) -> None:
        msg = await self.ws.receive(timeout=timeout)
        if msg.type == aiohttp.WSMsgType.TEXT:
            op = json.loads(msg.data)
            if op["op"] == "serverInfo":
                self.server_info = op
            elif op["op"] == "advertise":
                for ch in op["channels"]:
                    self.channels[ch["id"]] = ch
            elif op["op"] == "unadvertise":
                for cid in op["channelIds"]:
                    self.channels.pop(cid, None)
        elif msg.type == aiohttp.WSMsgType.BINARY:
            data = bytes(msg.data)
            if data[0] != 0x01 or len(data) < 13:
                self.frames_bad.append(data[:16].hex())
                return
            sub_id, ts = struct.unpack_from("<IQ", data, 1)
            self.messages[sub_id].append((ts, data[13:]))
        elif msg.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED,
                          aiohttp.WSMsgType.ERROR):
            raise ConnectionError(f"server closed the WebSocket: {msg}")

    async def until(self, done: Any, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"{what} within {timeout} s")
            try:
                await self.read_one(left)
            except TimeoutError:
                continue

    async def subscribe(self, channel_ids: list[int]) -> None:
        subs = []
        for cid in channel_ids:
            sid = 100 + len(self.subs)
            self.subs[sid] = cid
            subs.append({"id": sid, "channelId": cid})
        await self.ws.send_str(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def by_topic(self) -> dict[str, dict[str, Any]]:
        return {ch["topic"]: ch for ch in self.channels.values()}


# -- a stand-in gateway publishing every stream over Zenoh --------------------------------
class Publisher:
    def __init__(self, endpoint: str) -> None:
        self.session = client_settings([endpoint]).open()
        self.pubs: dict[str, Any] = {}
        self.seq = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def put(self, key: str, payload: Any) -> None:
        pub = self.pubs.get(key)
        if pub is None:
            pub = self.pubs[key] = self.session.declare_publisher(key)
        pub.put(payload if isinstance(payload, bytes) else schema.dumps(payload))

    def once(self) -> None:
        self.seq += 1
        t = time.time()
        for node, f in enumerate(FINGERS):
            fx, fy, fz = FORCE[f]
            w = schema.wrench_payload(vehicle=VEHICLE, finger=f, node=node, seq=self.seq, t=t,
                                      t_pub=t, raw=(fx, fy, fz, 0.1), filtered=(fx, fy, fz, 0.1),
                                      flags=["contact"], contact=True)
            self.put(schema.key_wrench(VEHICLE, f), w)
            self.put(schema.key_taxels(VEHICLE, f), schema.taxels_payload(
                vehicle=VEHICLE, finger=f, node=node, seq=self.seq, t=t,
                names=["n0", "n1"], taxel_v=[0.01, -0.02], saturated=[False, False]))
            self.put(schema.key_grip(VEHICLE, f), schema.grip_payload(
                vehicle=VEHICLE, finger=f, node=node, seq=self.seq, t=t, state="holding",
                margin=0.6, confidence=0.9, slip="none", mu=0.5))
            if self.seq % 10 == 0:
                self.put(schema.key_status(VEHICLE, f), schema.status_payload(
                    vehicle=VEHICLE, finger=f, node=node, contact=True, baseline="settled",
                    flags=["contact"], skin=None, rate_hz=500.0))
        # refused: another finger's name on f0's key, a NaN, a margin beyond 1
        bad = dict(w, finger="f1", seq=BAD_SEQ)
        self.put(schema.key_wrench(VEHICLE, "f0"), bad)
        self.put(schema.key_wrench(VEHICLE, "f1"), schema.dumps(dict(w, finger="f1",
                                                                     seq=BAD_SEQ))
                 .replace(b'"fx":0.0', b'"fx":NaN'))
        self.put(schema.key_grip(VEHICLE, "f2"), schema.grip_payload(
            vehicle=VEHICLE, finger="f2", node=2, seq=BAD_SEQ, t=t, state="holding",
            margin=1.5, confidence=0.9, slip="none", mu=0.5))
        if self.seq % 10 == 0:
            self.put(schema.key_depth(VEHICLE), schema.depth_payload(
                vehicle=VEHICLE, t=t, pressure_pa=2e5, depth_m=10.0, temperature_c=12.0,
                sensor_fault=False))
            self.put(schema.key_health(VEHICLE), schema.health_payload(
                vehicle=VEHICLE, uptime_s=self.seq / 100, counters={"frames": self.seq},
                rates_hz={"f0": 500.0}, latency_ms={"p50": 1.0}, model={"name": "m"}))
            self.put(schema.key_log(VEHICLE), schema.log_payload(
                t=t, level=30, message=f"alarm: f0 overload #{self.seq}",
                name="seaskin_gateway.service"))

    def _run(self) -> None:
        while not self._stop.wait(0.01):  # 100 Hz: a paced publisher, not a wait
            self.once()

    def start(self) -> Publisher:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.session.close()


@pytest.fixture(scope="module")
def server(router: str) -> Iterator[tuple[str, Proc]]:
    with Proc([script("seaskin-host"), "foxglove", "--connect", router, "--port", "0"]) as p:
        m = p.wait_for(r"foxglove: (ws://127\.0\.0\.1:\d+)", 30)
        p.wait_for(r"foxglove: open https://app\.foxglove\.dev/\?ds=foxglove-websocket"
                   r"&ds\.url=ws%3A%2F%2F127\.0\.0\.1%3A\d+", 5)
        yield m.group(1), p


async def _session(url: str, publisher: Publisher) -> FoxgloveClient:
    expected = channels.expected_topics(VEHICLE, FINGERS)
    async with aiohttp.ClientSession() as http, http.ws_connect(
            url, protocols=PROTOCOLS) as ws:
        assert ws.protocol == "foxglove.sdk.v1"  # the SDK's name for the same protocol
        c = FoxgloveClient(ws)
        await c.until(lambda: c.server_info is not None, 10, "serverInfo")
        await c.until(lambda: expected <= set(c.by_topic()), 20,
                      f"advertisements of {sorted(expected)}")
        await c.subscribe(sorted(c.channels))

        def enough() -> bool:
            return all(len(c.messages[s]) >= 3 for s in c.subs)

        def short() -> str:
            return ", ".join(f"{c.channels[ch]['topic']} {len(c.messages[s])}"
                             for s, ch in sorted(c.subs.items()) if len(c.messages[s]) < 3)

        try:
            await c.until(enough, 20, "3 messages on every channel")
        except TimeoutError as e:
            raise TimeoutError(f"{e}; fewer on: {short()}") from None
        return c


@pytest.mark.serial  # every channel within a deadline: alone, after the parallel pass
def test_foxglove_client_receives_schema_valid_messages(router: str, server: Any) -> None:
    url, proc = server
    publisher = Publisher(router).start()
    try:
        c = asyncio.run(_session(url, publisher))
    except TimeoutError as e:
        raise AssertionError(f"{e}; the server said:\n" + "\n".join(proc.drain()[-40:])) \
            from None
    finally:
        publisher.close()
    assert c.server_info is not None and c.server_info["name"] == "seaskin"
    assert not c.frames_bad
    topics = set(c.by_topic())
    assert topics == channels.expected_topics(VEHICLE, FINGERS), topics
    for sid, cid in c.subs.items():
        ch = c.channels[cid]
        assert ch["encoding"] == "json" and ch["schemaEncoding"] == "jsonschema", ch
        js = json.loads(ch["schema"])
        assert js.get("properties"), ch["topic"]
        jsonschema.Draft202012Validator.check_schema(js)
        validator = jsonschema.Draft202012Validator(js)
        for ts, data in c.messages[sid]:
            payload = json.loads(data)
            validator.validate(payload)
            assert payload.get("seq") != BAD_SEQ, (ch["topic"], payload)
            if "t" in payload:  # stamped with the sample's bus time
                assert ts == int(payload["t"] * 1e9), ch["topic"]
            if ch["topic"].endswith("/wrench"):
                assert "/" + schema.key_wrench(VEHICLE, payload["finger"]) == ch["topic"]
    by_topic = c.by_topic()
    # the arrows: one per finger, in the finger's frame, along the force, length ∝ force
    scene = by_topic[channels.scene_channel(VEHICLE).topic]
    assert scene["schemaName"] == "foxglove.SceneUpdate"
    sid = next(s for s, cid in c.subs.items() if cid == scene["id"])
    seen = {}
    for _, data in c.messages[sid]:
        for e in json.loads(data)["entities"]:
            seen[e["id"]] = e
    assert set(seen) == set(FINGERS)
    for f, e in seen.items():
        assert e["frame_id"] == f"{f}_skin"
        arrow = e["arrows"][0]
        force = np.array(FORCE[f])
        assert math.isclose(arrow["shaft_length"], np.linalg.norm(force)
                            * channels.ARROW_M_PER_N, rel_tol=1e-9)
        q = arrow["pose"]["orientation"]
        x = _rotate_x((q["x"], q["y"], q["z"], q["w"]))
        assert np.allclose(x, force / np.linalg.norm(force), atol=1e-9), (f, x)
    log_ch = by_topic["/" + schema.key_log(VEHICLE)]
    assert log_ch["schemaName"] == "foxglove.Log"
    sid = next(s for s, cid in c.subs.items() if cid == log_ch["id"])
    entry = json.loads(c.messages[sid][0][1])
    assert entry["level"] == 3 and entry["message"].startswith("alarm: f0 overload")
    tf = by_topic[channels.tf_channel(VEHICLE).topic]
    sid = next(s for s, cid in c.subs.items() if cid == tf["id"])
    frames = json.loads(c.messages[sid][-1][1])["transforms"]
    assert [t["child_frame_id"] for t in frames] == [f"{f}_skin" for f in FINGERS]
    # the same channels as the dive log's MCAP for the same vehicle and fingers
    mcap = _dive_log_channels(Path(proc.cmd[0]).parent, c)
    for topic, (enc, name, sch) in mcap.items():
        live = by_topic[topic]
        assert (enc, name, sch) == (live["encoding"], live["schemaName"], live["schema"]), topic
    assert set(mcap) == topics  # the very same channel set


def _rotate_x(q: tuple[float, float, float, float]) -> np.ndarray:
    """The image of +x under the unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])


def _dive_log_channels(_bin: Path, c: FoxgloveClient) -> dict[str, tuple[str, str, str]]:
    """The channels of a dive log's MCAP (the default config: rov1, f0..f2) fed every
    stream once."""
    import tempfile

    cfg = load_gateway_config()
    assert cfg.vehicle == VEHICLE and tuple(f.name for f in cfg.fingers) == FINGERS
    with tempfile.TemporaryDirectory() as tmp:
        log = DiveLog(cfg, Path(tmp))
        t0 = time.time()
        n = 30
        log.on_grip((), [0.5] * len(cfg.fingers))
        log.on_frames([can.Message(arbitration_id=0x100, data=bytes(8), timestamp=t0)])
        log.on_wrenches(WrenchBatch(
            np.arange(n) % 3, np.arange(n), t0 + np.arange(n) / 500, np.zeros((n, 8)),
            np.zeros((n, 7)), np.zeros((n, 7)), np.ones((n, 4)), np.ones((n, 4)) / 2,
            np.full(n, 2e5), np.zeros(n, np.int64), np.zeros(n, bool), np.zeros((n, 7), bool),
            grip=GripColumns(np.ones(n, np.int8), np.full(n, 0.5), np.full(n, 0.9),
                             np.zeros(n, np.int8))))
        log.on_status([schema.status_payload(vehicle=VEHICLE, finger=f.name, node=f.node,
                                             contact=False, baseline="none", flags=[],
                                             skin=None, rate_hz=0.0) for f in cfg.fingers])
        log.on_health(schema.health_payload(vehicle=VEHICLE, uptime_s=1.0, counters={},
                                            rates_hz={}, latency_ms={}, model={}))
        log.on_log(schema.log_payload(t=t0, level=40, message="x", name="n"))
        from seaskin_gateway.core.types import DepthReading

        log.on_depth([DepthReading(t0, 2e5, 12.0, False)])
        log.close()
        out = {}
        with open(log.mcap_path, "rb") as f:
            summary = make_reader(f, validate_crcs=True).get_summary()
            assert summary is not None
            for ch in summary.channels.values():
                sch = summary.schemas[ch.schema_id]
                out[ch.topic] = (ch.message_encoding, sch.name, sch.data.decode())
    return out


def _thread_names(pid: int) -> list[str]:
    names = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(OSError):  # a thread that ended
            names.append((task / "comm").read_text().strip())
    return names


def test_the_server_runs_one_zenoh_receive_thread_and_one_sdk_worker(server: Any) -> None:
    """The runtimes the server sets up before they start (``live.one_rx_thread``) reach
    Zenoh and foxglove-sdk: one ``rx-N`` thread (Zenoh's default is two) and one
    ``tokio-rt-worker`` (tokio's default is one per core) in the running process."""
    import re

    _, proc = server
    deadline = time.monotonic() + 20
    while not any(re.fullmatch(r"rx-\d+", n) for n in _thread_names(proc.popen.pid)):
        assert time.monotonic() < deadline, f"no Zenoh rx thread: {_thread_names(proc.popen.pid)}"
        time.sleep(0.1)  # polling /proc: no event says a thread started
    names = _thread_names(proc.popen.pid)
    assert sum(bool(re.fullmatch(r"rx-\d+", n)) for n in names) == 1, names
    assert sum(n.startswith("tokio-rt") for n in names) == 1, names


def test_only_the_old_subprotocol_name_is_refused(server: Any) -> None:
    """foxglove-sdk's server names the protocol foxglove.sdk.v1: a client offering only
    foxglove.websocket.v1 (older Foxglove Studio, Lichtblick before 2025-12) gets 400."""
    url, _ = server

    async def connect() -> int:
        async with aiohttp.ClientSession() as http:
            try:
                async with http.ws_connect(url, protocols=("foxglove.websocket.v1",)):
                    return 101
            except aiohttp.WSServerHandshakeError as exc:
                return exc.status

    assert asyncio.run(connect()) == 400


def test_user_mistakes_are_one_line_errors(router: str) -> None:
    import socket
    import subprocess

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        cases = {f"cannot serve on 127.0.0.1:{port}": ["--port", str(port)],
                 "Zenoh config file not found": ["--zenoh", "/nonexistent/z.json5"],
                 "--scene-rate": ["--scene-rate", "0"]}
        for text, argv in cases.items():
            r = subprocess.run([script("seaskin-host"), "foxglove", "--connect", router,
                                "--duration", "1", *argv], capture_output=True, text=True,
                               timeout=60)
            assert r.returncode == 2, (argv, r.stdout, r.stderr)
            lines = [x for x in r.stderr.splitlines() if x.startswith("seaskin-host")]
            assert len(lines) == 1 and text in lines[0], r.stderr
            assert "Traceback" not in r.stderr


def test_check_slow_forwards_samples_unparsed_and_still_checks_the_rest() -> None:
    """``--check slow`` (behind Zenoh access control): a wrench, taxels or grip payload
    goes out as it came, even a broken one; health is still checked. In-process: the
    bridge fed directly, a real Foxglove server, the client above."""
    import foxglove
    from seaskin_host.foxglove.live import FoxgloveBridge

    ctx = foxglove.Context()
    srv = foxglove.start_server(name="seaskin", host="127.0.0.1", port=0, context=ctx)
    bridge = FoxgloveBridge(ctx, check_samples=False)
    wkey, hkey = schema.key_wrench(VEHICLE, "f0"), schema.key_health(VEHICLE)
    broken = b'{"v":1,"finger":"f9","t":NaN}'
    bad_health = schema.dumps({"v": 1, "vehicle": VEHICLE, "uptime_s": "x", "counters": {}})
    good_health = schema.dumps(schema.health_payload(
        vehicle=VEHICLE, uptime_s=1.0, counters={}, rates_hz={}, latency_ms={}, model={}))
    bridge.ingest(wkey, broken)  # advertises both channels
    bridge.ingest(hkey, good_health)

    async def run() -> FoxgloveClient:
        async with aiohttp.ClientSession() as http, http.ws_connect(
                f"ws://127.0.0.1:{srv.port}", protocols=PROTOCOLS) as ws:
            c = FoxgloveClient(ws)
            await c.until(lambda: {"/" + wkey, "/" + hkey} <= set(c.by_topic()), 10,
                          "advertisements")
            await c.subscribe(sorted(c.channels))
            want = {c.by_topic()["/" + wkey]["id"]: 1, c.by_topic()["/" + hkey]["id"]: 1}

            def done() -> bool:
                got = {cid: len(c.messages[s]) for s, cid in c.subs.items()}
                return all(got.get(cid, 0) >= n for cid, n in want.items())

            # subscriptions take effect asynchronously: feed until the server has them
            deadline = time.monotonic() + 10
            while not done() and time.monotonic() < deadline:
                bridge.ingest(wkey, broken)
                bridge.ingest(hkey, bad_health)
                bridge.ingest(hkey, good_health)
                with contextlib.suppress(TimeoutError):
                    await c.read_one(0.05)
            await c.until(done, 5, "a wrench and a health message")
            return c

    try:
        c = asyncio.run(run())
    finally:
        srv.stop()
    by_id = {cid: c.messages[s] for s, cid in c.subs.items()}
    wrenches = by_id[c.by_topic()["/" + wkey]["id"]]
    healths = by_id[c.by_topic()["/" + hkey]["id"]]
    assert all(data == broken for _, data in wrenches)  # unparsed, unchanged
    assert all(json.loads(data)["uptime_s"] == 1.0 for _, data in healths)  # checked
    assert bridge.counts["refused"] >= 1 and bridge.refused_by_topic["health"] >= 1


def test_feed_batches_keep_every_sample_in_order(router: str) -> None:
    """The feed takes Zenoh's FIFO in batches (what is there, then a pause for the rest
    of a burst): a real session publishing sequenced samples on three keys through the
    router (blocking congestion control: none dropped on the way) — every sample reaches
    the batches, each key's in the order published, and batches of more than one form.
    The feed declares the keys it receives as key expressions of its session, up to its
    cap (here 2 of the 4 keys: the rest still arrive, by string)."""
    import zenoh
    from seaskin_host.foxglove.live import BATCH_MAX, ZenohFeed

    keys = [schema.key_wrench(VEHICLE, f) for f in FINGERS]
    probe = schema.key_health(VEHICLE)
    n = 2000
    got: dict[str, list[int]] = defaultdict(list)
    sizes: list[int] = []
    seen_probe, complete = threading.Event(), threading.Event()

    def ingest(batch: list[tuple[str, bytes]]) -> None:
        sizes.append(len(batch))
        for key, data in batch:
            if key == probe:
                seen_probe.set()
            else:
                got[key].append(json.loads(data)["seq"])
        if sum(len(v) for v in got.values()) >= n * len(keys):
            complete.set()

    feed = ZenohFeed(client_settings([router]), ingest, declare_max=2).start()
    session = client_settings([router]).open()
    try:
        assert feed.wait_connected(20)
        pubs = [session.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK)
                for k in keys]
        deadline = time.monotonic() + 20
        while not seen_probe.wait(0.05):  # until the router forwards to the feed
            assert time.monotonic() < deadline, "the feed never saw the probe"
            session.put(probe, b"{}")
        for seq in range(n):
            for p in pubs:
                p.put(b'{"seq":%d}' % seq)
            if seq % 15 == 14:  # the gateway's bursts: a turn's samples, then a pause
                time.sleep(0.002)
        assert complete.wait(30), {k: len(v) for k, v in got.items()}
    finally:
        session.close()
        feed.close()
    for key in keys:
        assert got[key] == list(range(n)), key
    assert max(sizes) > 1 and max(sizes) <= BATCH_MAX, sizes[:50]
    assert len(feed.declared) == 2 and set(feed.declared) <= {probe, *keys}, feed.declared
    for key, ke in feed.declared.items():
        assert isinstance(ke, zenoh.KeyExpr) and str(ke) == key, (key, ke)
