"""rmw_zenoh's wire rules, as its docs/design.md and sources (``liveliness_utils.cpp``,
``attachment_helpers.cpp``, ``qos.cpp``) give them. Pure: strings and bytes, no I/O.

* Data key: ``<domain_id>/<topic without leading slash>/<DDS type>/<type hash>``, e.g.
  ``0/seaskin/rov1/gripper/f0/wrench/geometry_msgs::msg::dds_::WrenchStamped_/RIHS01_8dc3…``.
* Attachment of every sample (a subscriber drops samples without one): zenoh-ext's
  serialization of (int64 sequence number, int64 source timestamp in ns, 16-byte gid);
  the gid, a sequence, gets a LEB128 length (one byte, 16): 33 bytes, little-endian.
* Liveliness tokens (the ROS graph: ``ros2 node list``, ``ros2 topic list``)::

    @ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<node>
    @ros2_lv/<domain>/<zid>/<nid>/<eid>/MP/<enclave>/<namespace>/<node>/<topic>/<type>/<hash>/<qos>

  every name with ``/`` replaced by ``%`` (an empty namespace ``/`` becomes ``%``);
  ``<qos>`` lists only what differs from rmw_zenoh's defaults (reliable, volatile,
  keep-last 42, infinite deadline/lifespan/lease, automatic liveliness).
* zenoh-plugin-ros2dds ("plain"): key = the ROS name without its leading ``/``, payload
  the CDR alone, no attachment.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

ADMIN_SPACE = "@ros2_lv"
NODE, PUBLISHER = "NN", "MP"
ATTACHMENT = struct.Struct("<qqB16s")  # seq, source timestamp ns, gid length (16), gid
GID_SIZE = 16
RMW_DEFAULT_DEPTH = 42  # rmw_zenoh's default history depth (qos.cpp)


def dds_type(msgtype: str) -> str:
    """``geometry_msgs/msg/WrenchStamped`` → ``geometry_msgs::msg::dds_::WrenchStamped_``."""
    pkg, kind, name = msgtype.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def mangle(name: str) -> str:
    """A name as one key chunk: ``/`` → ``%``."""
    return name.replace("/", "%")


def data_key(domain_id: int, topic: str, msgtype: str, type_hash: str) -> str:
    return f"{domain_id}/{topic.strip('/')}/{dds_type(msgtype)}/{type_hash}"


def plain_key(topic: str) -> str:
    """zenoh-plugin-ros2dds: the ROS name without its leading ``/``."""
    return topic.strip("/")


@dataclass(frozen=True)
class Qos:
    """The QoS a publisher announces (only what the liveliness token carries)."""

    reliable: bool = True
    transient_local: bool = False
    depth: int = 10  # rclcpp's default KEEP_LAST depth

    def keyexpr(self) -> str:
        """rmw_zenoh's ``qos_to_keyexpr``: reliability:durability:history,depth:
        deadline s,ns:lifespan s,ns:liveliness,lease s,ns; defaults left empty."""
        rel = "" if self.reliable else "2"  # RMW_QOS_POLICY_RELIABILITY_BEST_EFFORT
        dur = "1" if self.transient_local else ""  # ..._DURABILITY_TRANSIENT_LOCAL
        depth = "" if self.depth == RMW_DEFAULT_DEPTH else str(self.depth)
        return f"{rel}:{dur}:,{depth}:,:,:,,"


def node_token(domain_id: int, zid: str, nid: int, namespace: str, node: str,
               enclave: str = "/") -> str:
    return "/".join((ADMIN_SPACE, str(domain_id), zid, str(nid), str(nid), NODE,
                     mangle(enclave), mangle(namespace), mangle(node)))


def publisher_token(domain_id: int, zid: str, nid: int, eid: int, namespace: str, node: str,
                    topic: str, msgtype: str, type_hash: str, qos: Qos,
                    enclave: str = "/") -> str:
    return "/".join((ADMIN_SPACE, str(domain_id), zid, str(nid), str(eid), PUBLISHER,
                     mangle(enclave), mangle(namespace), mangle(node), mangle(topic),
                     mangle(dds_type(msgtype)), mangle(type_hash), qos.keyexpr()))


def gid_of(token: str) -> bytes:
    """A publisher's 16-byte gid, derived from its liveliness token as rmw_zenoh does
    (it hashes the token with XXH3-128; BLAKE2b-128 here: the gid only has to be unique
    and constant for the publisher's life)."""
    return hashlib.blake2b(token.encode(), digest_size=GID_SIZE).digest()


def attachment(seq: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """The 33-byte attachment rmw_zenoh's subscriptions require."""
    return ATTACHMENT.pack(seq, source_timestamp_ns, GID_SIZE, gid)
