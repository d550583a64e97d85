"""CDR payloads of the standard messages seaskin publishes, through rosbags' typestore
(a maintained pure-Python implementation of ROS 2's type system and CDR), and their
RIHS01 type hashes, computed by rosbags from the message definitions.

rosbags' ``serialize_cdr`` costs ~8 µs a message here; at 3 fingers × 500 Hz that alone
would be ~1.2 % of a core (plus the objects it needs built). So each packer serialises
its message once through rosbags, takes the layout from those bytes (the stamp is the
message's first field, the numbers its last ones; everything between, frame_id with its
length and padding, does not change per sample) and then packs one ``struct`` call a
sample. ``tests/gateway_tests/test_ros2_cdr.py`` checks the bytes against rosbags'
``serialize_cdr`` for thousands of random samples, so the hand packing is checked by
the maintained implementation, not trusted; the constructor checks the layout too.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np

WRENCH = "geometry_msgs/msg/WrenchStamped"
FLUID_PRESSURE = "sensor_msgs/msg/FluidPressure"
FLOAT32_ARRAY = "std_msgs/msg/Float32MultiArray"
ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little-endian, no options


@lru_cache(maxsize=1)
def typestore() -> Any:
    """rosbags' ROS 2 Jazzy type store (these three messages are the same in Humble)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def type_hash(msgtype: str) -> str:
    """``RIHS01_<sha256 hex>`` of a message type, as ROS 2 (Iron and later) computes it."""
    return str(typestore().hash_rihs01(msgtype))


def stamp(t: float) -> tuple[int, int]:
    """``builtin_interfaces/Time`` (sec, nanosec) of a time in seconds, nanosec rounded
    (``t - floor(t)`` is exact in binary floating point, so no precision is lost)."""
    sec = math.floor(t)
    nsec = round((t - sec) * 1e9)
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return int(sec), int(nsec)


def stamps(t: Any) -> tuple[list[int], list[int]]:
    """:func:`stamp` of every time in an array (numpy: the same rounding, half to even)."""
    t = np.asarray(t, np.float64)
    sec = np.floor(t)
    nsec = np.rint((t - sec) * 1e9)
    carry = nsec >= 1e9
    sec[carry] += 1
    nsec[carry] -= 1e9
    return sec.astype(np.int64).tolist(), nsec.astype(np.int64).tolist()


def serialize(msg: Any) -> bytes:
    """rosbags' CDR of a message (with the encapsulation header)."""
    return bytes(typestore().serialize_cdr(msg, msg.__msgtype__))


def deserialize(data: bytes, msgtype: str) -> Any:
    return typestore().deserialize_cdr(data, msgtype)


def _header(frame_id: str, sec: int = 0, nsec: int = 0) -> Any:
    t = typestore().types
    return t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=sec,
                                                                          nanosec=nsec),
                                    frame_id=frame_id)


def wrench_msg(frame_id: str, t: float, fx: float, fy: float, fz: float, tz: float) -> Any:
    """A WrenchStamped (rosbags' class): force (fx, fy, fz), torque (0, 0, tz)."""
    types = typestore().types
    v3, w = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Wrench"]
    return types[WRENCH](header=_header(frame_id, *stamp(t)),
                         wrench=w(force=v3(x=fx, y=fy, z=fz), torque=v3(x=0.0, y=0.0, z=tz)))


def pressure_msg(frame_id: str, t: float, pressure_pa: float, variance: float) -> Any:
    return typestore().types[FLUID_PRESSURE](header=_header(frame_id, *stamp(t)),
                                             fluid_pressure=pressure_pa, variance=variance)


def taxels_msg(values: Sequence[float]) -> Any:
    types = typestore().types
    n = len(values)
    dim = types["std_msgs/msg/MultiArrayDimension"](label="taxels", size=n, stride=n)
    layout = types["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0)
    return types[FLOAT32_ARRAY](layout=layout, data=np.asarray(values, np.float32))


class _Packer:
    """A message whose bytes are a constant head, the stamp, a constant middle and
    ``n`` numbers of format ``code`` at the end; head/middle taken from rosbags' bytes."""

    def __init__(self, template: bytes, probe: bytes, n: int, code: str, stamped: bool) -> None:
        tail = n * struct.calcsize(code)
        at = 12 if stamped else 4  # encapsulation (4) + int32 sec + uint32 nanosec
        middle = template[at:len(template) - tail]
        if (len(probe) != len(template) or probe[:4] != ENCAPSULATION
                or probe[at:len(probe) - tail] != middle):
            raise RuntimeError("rosbags' CDR layout is not the one this packer expects")
        self.struct = struct.Struct(f"<4s{'iI' if stamped else ''}{len(middle)}s{n}{code}")
        self.middle = middle


class WrenchPacker(_Packer):
    """WrenchStamped CDR for one frame_id, one ``struct.pack`` a sample."""

    def __init__(self, frame_id: str) -> None:
        super().__init__(serialize(wrench_msg(frame_id, 0.0, 0.0, 0.0, 0.0, 0.0)),
                         serialize(wrench_msg(frame_id, 12.5, 1.0, 2.0, 3.0, 4.0)), 6, "d",
                         True)
        self.frame_id = frame_id

    def pack(self, sec: int, nsec: int, fx: float, fy: float, fz: float, tz: float) -> bytes:
        """One sample; (sec, nsec) from :func:`stamp` or :func:`stamps`."""
        return self.struct.pack(ENCAPSULATION, sec, nsec, self.middle, fx, fy, fz, 0.0, 0.0, tz)


class PressurePacker(_Packer):
    """FluidPressure CDR (Pa, a constant variance) for one frame_id."""

    def __init__(self, frame_id: str, variance: float) -> None:
        super().__init__(serialize(pressure_msg(frame_id, 0.0, 0.0, 0.0)),
                         serialize(pressure_msg(frame_id, 3.25, 1e5, 1.0)), 2, "d", True)
        self.variance = variance

    def pack(self, t: float, pressure_pa: float) -> bytes:
        sec, nsec = stamp(t)  # DEPTH comes at 20 Hz: per reading is fine
        return self.struct.pack(ENCAPSULATION, sec, nsec, self.middle, pressure_pa,
                                self.variance)


class TaxelsPacker(_Packer):
    """Float32MultiArray CDR of ``n`` taxel volts (one dimension labelled "taxels")."""

    def __init__(self, n: int) -> None:
        super().__init__(serialize(taxels_msg([0.0] * n)),
                         serialize(taxels_msg([float(k) for k in range(n)])), n, "f", False)

        self.prefix = ENCAPSULATION + self.middle
        self.n = n

    def pack_rows(self, volts: Any) -> list[bytes]:
        """Each row of an (rows, n) array of volts (float32 as numpy rounds them: a value
        beyond float32's range is inf, as rosbags would write it)."""
        prefix = self.prefix
        with np.errstate(over="ignore"):
            rows = np.asarray(volts, "<f4").reshape(-1, self.n)
        return [prefix + r.tobytes() for r in rows]
