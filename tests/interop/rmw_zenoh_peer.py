"""An rmw_zenoh-style subscriber, written from rmw_zenoh's docs/design.md and its
sources (liveliness_utils.cpp, attachment_helpers.cpp), kept apart from the gateway's
publisher: it imports nothing of ``seaskin_gateway`` (its keys, tokens and attachment are
rebuilt here), decodes CDR with rosbags' ``deserialize_cdr`` and the attachment with
zenoh-ext's deserializer, and lists the graph from the liveliness tokens as
``ros2 topic list -t`` / ``ros2 node list`` would.

No maintained PyPI package implements an rmw_zenoh subscriber that runs here (no
``rclpy``): ``zenoh-ros-type`` has message classes only (pycdr2, no attachment, no
graph), ``asyncio-for-robotics``'s ROS 2 part needs rclpy.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

# Published RIHS01 hashes (ROS 2 Iron and later; the same in several public type tables
# and zenoh-based ROS 2 implementations): a wrong hash in the gateway's keys is a topic
# no ROS 2 node subscribes to.
PUBLISHED_HASHES = {
    "geometry_msgs/msg/WrenchStamped":
        "RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77",
    "sensor_msgs/msg/FluidPressure":
        "RIHS01_22dfb2b145a0bd5a31a1ac3882a1b32148b51d9b2f3bab250290d66f3595bc32",
}


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def ros_to_dds(msgtype: str) -> str:
    pkg, sub, name = msgtype.split("/")
    return f"{pkg}::{sub}::dds_::{name}_"


def dds_to_ros(dds: str) -> str:
    pkg, sub, _, name = dds.split("::")
    return f"{pkg}/{sub}/{name[:-1]}"


@dataclass
class Received:
    key: str
    payload: bytes
    attachment: bytes | None
    rx_ns: int


@dataclass
class Decoded:
    key: str
    msg: Any
    seq: int
    source_ns: int
    gid: bytes
    rx_ns: int


@dataclass
class Endpoint:
    kind: str  # NN, MP, MS, SS, SC
    domain: int
    zid: str
    nid: str
    eid: str
    enclave: str
    namespace: str
    node: str
    topic: str | None = None
    msgtype: str | None = None
    type_hash: str | None = None
    qos: str | None = None


def parse_token(key: str) -> Endpoint | None:
    """A liveliness token's parts, as rmw_zenoh's graph cache splits them (None: not a
    valid rmw_zenoh token)."""
    parts = key.split("/")
    if len(parts) < 9 or parts[0] != "@ros2_lv" or any(not p for p in parts):
        return None
    def dm(s: str) -> str:
        return s.replace("%", "/")
    ep = Endpoint(parts[5], int(parts[1]), parts[2], parts[3], parts[4], dm(parts[6]),
                  dm(parts[7]), dm(parts[8]))
    if ep.kind not in ("NN", "MP", "MS", "SS", "SC"):
        return None
    if ep.kind != "NN":
        if len(parts) != 13 or len(parts[12].split(":")) < 6:
            return None
        ep.topic, ep.type_hash, ep.qos = dm(parts[9]), dm(parts[11]), parts[12]
        ep.msgtype = dds_to_ros(dm(parts[10]))
    return ep


@dataclass
class RmwZenohPeer:
    """A Zenoh client of the router at ``endpoint`` subscribing like rmw_zenoh does."""

    endpoint: str
    domain: int = 0
    received: list[Received] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        import zenoh

        conf = zenoh.Config()
        for path, value in (("mode", "client"), ("connect/endpoints", [self.endpoint]),
                            ("scouting/multicast/enabled", False)):
            conf.insert_json5(path, json.dumps(value))
        self.session = zenoh.open(conf)
        self.subs: list[Any] = []
        self.store = _typestore()

    def subscribe(self, topic: str, msgtype: str) -> str:
        """rmw_zenoh's data key of ``topic``, any type hash (the test checks it)."""
        key = f"{self.domain}/{topic.strip('/')}/{ros_to_dds(msgtype)}/*"

        def on_sample(sample: Any) -> None:
            att = sample.attachment
            rec = Received(str(sample.key_expr), sample.payload.to_bytes(),
                           None if att is None else att.to_bytes(), time.time_ns())
            with self.lock:
                self.received.append(rec)

        self.subs.append(self.session.declare_subscriber(key, on_sample))
        return key

    def subscribe_plain(self, key: str) -> None:
        """zenoh-plugin-ros2dds's form: the key as is, raw CDR."""
        def on_sample(sample: Any) -> None:
            att = sample.attachment
            rec = Received(str(sample.key_expr), sample.payload.to_bytes(),
                           None if att is None else att.to_bytes(), time.time_ns())
            with self.lock:
                self.received.append(rec)

        self.subs.append(self.session.declare_subscriber(key, on_sample))

    def samples(self) -> list[Received]:
        with self.lock:
            return list(self.received)

    def decode(self, rec: Received, msgtype: str) -> Decoded:
        """The message (rosbags) and the attachment (zenoh-ext: int64, int64, bytes)."""
        from zenoh import ZBytes
        from zenoh.ext import Int64, z_deserialize

        assert rec.attachment is not None, f"{rec.key}: no attachment (rmw_zenoh drops it)"
        assert len(rec.attachment) == 33, len(rec.attachment)
        seq, ts, gid = z_deserialize(tuple[Int64, Int64, bytes],  # type: ignore[misc]
                                     ZBytes(rec.attachment))
        msg = self.store.deserialize_cdr(rec.payload, msgtype)
        return Decoded(rec.key, msg, int(seq), int(ts), bytes(gid), rec.rx_ns)

    def tokens(self, timeout: float = 5.0) -> list[str]:
        """Every liveliness token of the domain (``session.liveliness().get``)."""
        replies = self.session.liveliness().get(f"@ros2_lv/{self.domain}/**", timeout=timeout)
        return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)

    def graph(self) -> tuple[list[str], dict[str, list[str]]]:
        """(node names, {topic: [types]}) like ``ros2 node list`` and ``ros2 topic list -t``."""
        nodes, topics = set(), {}
        for key in self.tokens():
            ep = parse_token(key)
            if ep is None:
                continue
            if ep.kind == "NN":
                nodes.add(ep.namespace.rstrip("/") + "/" + ep.node)
            elif ep.kind in ("MP", "MS") and ep.topic is not None and ep.msgtype:
                topics.setdefault(ep.topic, set()).add(ep.msgtype)
        return sorted(nodes), {t: sorted(v) for t, v in sorted(topics.items())}

    def endpoints(self) -> Iterator[Endpoint]:
        for key in self.tokens():
            ep = parse_token(key)
            if ep is not None:
                yield ep

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()
        self.session.close()
