"""The ROS 2 payloads: hand-packed CDR byte-equal to rosbags' serialize_cdr for many
random samples; type hashes computed by rosbags equal the published values; rmw_zenoh's
key, attachment and token formats."""

from __future__ import annotations

import math

import numpy as np
import pytest
from seaskin_gateway.ros2 import cdr
from seaskin_gateway.ros2 import rmw_zenoh as rz


@pytest.mark.parametrize(("msgtype", "published"), [
    (cdr.WRENCH, "RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77"),
    (cdr.FLUID_PRESSURE,
     "RIHS01_22dfb2b145a0bd5a31a1ac3882a1b32148b51d9b2f3bab250290d66f3595bc32"),
    ("std_msgs/msg/String",
     "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"),
])
def test_type_hash_is_the_published_one(msgtype: str, published: str) -> None:
    assert cdr.type_hash(msgtype) == published


def test_wrench_packing_equals_rosbags_for_random_samples() -> None:
    rng = np.random.default_rng(7)
    for frame in ("f0_skin", "a", "abcd", "abcdefg", "finger_with_a_long_frame_name_12"):
        packer = cdr.WrenchPacker(frame)
        t = np.concatenate([rng.uniform(0, 2e9, 400), [0.0, 1.9999999999, 1797891369.0718868,
                                                       math.nextafter(5.0, 0.0)]])
        w = rng.normal(0, 10, (t.size, 4))
        w[::37] = np.nan  # no model: NaN
        sec, nsec = cdr.stamps(t)
        for i in range(t.size):
            assert (sec[i], nsec[i]) == cdr.stamp(float(t[i]))
            assert 0 <= nsec[i] < 1_000_000_000
            got = packer.pack(sec[i], nsec[i], *w[i].tolist())
            want = cdr.serialize(cdr.wrench_msg(frame, float(t[i]), *w[i].tolist()))
            assert got == want, (frame, i)
            back = cdr.deserialize(got, cdr.WRENCH)
            assert back.header.frame_id == frame and back.header.stamp.sec == sec[i]


def test_pressure_and_taxel_packing_equal_rosbags() -> None:
    rng = np.random.default_rng(3)
    p = cdr.PressurePacker("depth", 12.5)
    for t, pa in zip(rng.uniform(0, 2e9, 300), rng.uniform(1e5, 1e7, 300), strict=True):
        assert p.pack(float(t), float(pa)) == cdr.serialize(
            cdr.pressure_msg("depth", float(t), float(pa), 12.5))
    for n in (1, 7, 35):
        x = cdr.TaxelsPacker(n)
        v = rng.normal(0, 0.05, (50, n))
        v[0, 0] = 1e40  # beyond float32: inf, as rosbags writes it
        for row, got in zip(v, x.pack_rows(v), strict=True):
            with np.errstate(over="ignore"):
                want = cdr.serialize(cdr.taxels_msg(row))
            assert got == want


def test_rmw_zenoh_formats() -> None:
    h = cdr.type_hash(cdr.WRENCH)
    assert rz.data_key(0, "/seaskin/rov1/gripper/f0/wrench", cdr.WRENCH, h) == (
        f"0/seaskin/rov1/gripper/f0/wrench/geometry_msgs::msg::dds_::WrenchStamped_/{h}")
    assert rz.plain_key("/seaskin/rov1/depth") == "seaskin/rov1/depth"
    gid = bytes(range(16))
    att = rz.attachment(5, 7, gid)
    from zenoh import ZBytes
    from zenoh.ext import Int64, z_deserialize, z_serialize

    assert len(att) == 33
    assert att == z_serialize((Int64(5), Int64(7), gid)).to_bytes()
    assert z_deserialize(tuple[Int64, Int64, bytes], ZBytes(att)) == (5, 7, gid)
    assert rz.node_token(0, "abc", 0, "/", "seaskin_gateway") == \
        "@ros2_lv/0/abc/0/0/NN/%/%/seaskin_gateway"
    tok = rz.publisher_token(3, "abc", 0, 4, "/ns/a", "n", "/x/y", cdr.WRENCH, h, rz.Qos())
    assert tok == (f"@ros2_lv/3/abc/0/4/MP/%/%ns%a/n/%x%y/geometry_msgs::msg::dds_::"
                   f"WrenchStamped_/{h}/::,10:,:,:,,")
    assert rz.Qos(depth=42).keyexpr() == "::,:,:,:,,"
    assert rz.Qos(reliable=False, depth=5).keyexpr() == "2::,5:,:,:,,"
    assert len(rz.gid_of(tok)) == 16 and rz.gid_of(tok) != rz.gid_of(tok + "x")
