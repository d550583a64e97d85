"""ROS 2 over Zenoh: every wrench as ``geometry_msgs/msg/WrenchStamped`` (and depth as
``sensor_msgs/msg/FluidPressure``, taxels as ``std_msgs/msg/Float32MultiArray``) where a
ROS 2 node on rmw_zenoh — or, in ``ros2dds`` mode, zenoh-plugin-ros2dds — finds them.

``rmw_zenoh`` mode (:mod:`..ros2.rmw_zenoh`): rmw_zenoh's data keys, the CDR payload,
the 33-byte attachment (per publisher sequence number from 1, the publication time in ns,
the publisher's gid) on every put, and liveliness tokens for the node and each publisher
so that ``ros2 node list`` / ``ros2 topic list`` show them. ``ros2dds`` mode: the ROS name
as key, the CDR alone. ``header.stamp`` is the sample's bus time, ``frame_id`` the
finger's ``frame_id``.

The session: the Zenoh sink's when there is one (a ROS 2 context is one Zenoh session;
one session for both also costs the gateway one set of Zenoh threads, not two), else
its own from ``[zenoh]``. Congestion control follows ``[zenoh] congestion``, as rmw_zenoh
itself drops for KEEP_LAST publishers.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..core.gateway_config import GatewayConfig
from ..core.pipeline import WrenchBatch
from ..core.types import DepthReading
from ..ros2 import cdr, topics
from ..ros2 import rmw_zenoh as rz
from ..zenoh_conf import ZenohSettings
from .base import Sink

log = logging.getLogger(__name__)
QOS = rz.Qos(reliable=True, depth=10)  # what the publishers announce (rclcpp's default)


@dataclass
class _Pub:
    topic: str
    key: str
    publisher: Any
    gid: bytes
    token: Any = None
    seq: int = 0  # the last sequence number sent


class Ros2Sink(Sink):
    name = "ros2"

    def __init__(self, cfg: GatewayConfig, session: Any = None) -> None:
        import zenoh

        r = cfg.ros2
        self.cfg = cfg
        self.rmw = r.mode == "rmw_zenoh"
        self.own_session = session is None
        if session is None:
            z = cfg.zenoh
            session = ZenohSettings(z.config_file, z.mode, z.connect,
                                    z.listen).resolve(z.probe_timeout_s).open()
        self.session = session
        self.zid = str(session.info.zid())
        self._cc = (zenoh.CongestionControl.BLOCK if cfg.zenoh.congestion == "block"
                    else zenoh.CongestionControl.DROP)
        self._tokens: list[Any] = []
        self._eid = 0
        if self.rmw:
            self.node_token = rz.node_token(r.domain_id, self.zid, 0, r.namespace, r.node)
            self._tokens.append(session.liveliness().declare_token(self.node_token))
        self.pubs: list[_Pub] = []
        v, root = cfg.vehicle, r.topic_root
        self._wrench: dict[int, tuple[_Pub, cdr.WrenchPacker]] = {}
        self._filtered: dict[int, tuple[_Pub, cdr.WrenchPacker]] = {}
        self._taxels: dict[int, tuple[_Pub, cdr.TaxelsPacker]] = {}
        for f in cfg.fingers:
            frame = f.frame_id or f"{f.name}_skin"
            if r.publish_wrench:
                self._wrench[f.node] = (self._declare(topics.wrench(v, f.name, root), cdr.WRENCH),
                                        cdr.WrenchPacker(frame))
            if r.publish_wrench_filtered:
                self._filtered[f.node] = (self._declare(topics.wrench_filtered(v, f.name, root),
                                                        cdr.WRENCH), cdr.WrenchPacker(frame))
            if r.publish_taxels:
                self._taxels[f.node] = (self._declare(topics.taxels(v, f.name, root),
                                                      cdr.FLOAT32_ARRAY),
                                        cdr.TaxelsPacker(len(f.skin.taxels)))
        self._depth = ((self._declare(topics.depth(v, root), cdr.FLUID_PRESSURE),
                        cdr.PressurePacker(r.depth_frame_id, r.depth_variance))
                       if r.publish_depth else None)
        self.published = 0

    def _declare(self, topic: str, msgtype: str) -> _Pub:
        r = self.cfg.ros2
        if not self.rmw:
            key = rz.plain_key(topic)
            pub = _Pub(topic, key, self.session.declare_publisher(
                key, congestion_control=self._cc, express=False), b"")
            self.pubs.append(pub)
            return pub
        h = cdr.type_hash(msgtype)
        key = rz.data_key(r.domain_id, topic, msgtype, h)
        self._eid += 1
        token = rz.publisher_token(r.domain_id, self.zid, 0, self._eid, r.namespace, r.node,
                                   topic, msgtype, h, QOS)
        pub = _Pub(topic, key, self.session.declare_publisher(
            key, congestion_control=self._cc, express=False), rz.gid_of(token))
        pub.token = self.session.liveliness().declare_token(token)
        self._tokens.append(pub.token)
        self.pubs.append(pub)
        return pub

    def _put(self, pub: _Pub, payload: bytes, now_ns: int) -> None:
        pub.seq += 1
        if self.rmw:
            pub.publisher.put(payload, attachment=rz.ATTACHMENT.pack(
                pub.seq, now_ns, rz.GID_SIZE, pub.gid))
        else:
            pub.publisher.put(payload)

    # -- publishing ---------------------------------------------------------------------
    def on_wrenches(self, batch: WrenchBatch) -> None:
        n = len(batch)
        if n == 0:
            return
        now_ns = time.time_ns()
        nodes = batch.node.tolist()
        sec, nsec = cdr.stamps(batch.t)
        put = self._put
        for table, column in ((self._wrench, batch.wrench),
                              (self._filtered, batch.wrench_filtered)):
            if not table:
                continue
            w = column.tolist()
            for i, node in enumerate(nodes):
                entry = table.get(node)
                if entry is not None:
                    pub, packer = entry
                    fx, fy, fz, tz = w[i]
                    put(pub, packer.pack(sec[i], nsec[i], fx, fy, fz, tz), now_ns)
                    self.published += 1
        if self._taxels:
            for node, (pub, tpacker) in self._taxels.items():
                rows = (batch.node == node).nonzero()[0]
                if rows.size:
                    for payload in tpacker.pack_rows(batch.taxel_v[rows]):
                        put(pub, payload, now_ns)
                    self.published += int(rows.size)

    def on_depth(self, readings: Sequence[DepthReading]) -> None:
        if self._depth is None or not readings:
            return
        pub, packer = self._depth
        now_ns = time.time_ns()
        for rd in readings:
            self._put(pub, packer.pack(rd.timestamp, float(rd.pressure_pa)), now_ns)
            self.published += 1

    def counters(self) -> dict[str, int]:
        return {"ros2_published": self.published}

    def describe(self) -> str:
        """One line: where a ROS 2 user finds the topics."""
        r = self.cfg.ros2
        where = (f"rmw_zenoh, domain {r.domain_id}, node {r.namespace.rstrip('/')}/{r.node}"
                 if self.rmw else "zenoh-plugin-ros2dds keys")
        return f"ROS 2 ({where}): " + ", ".join(p.topic for p in self.pubs)

    def close(self) -> None:
        for tok in self._tokens:
            try:
                tok.undeclare()
            except Exception:  # the session may be closed already (shared)
                log.debug("liveliness token already gone", exc_info=True)
        for p in self.pubs:
            try:
                p.publisher.undeclare()
            except Exception:
                log.debug("publisher already gone", exc_info=True)
        if self.own_session:
            self.session.close()
