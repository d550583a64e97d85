"""The fast JSON formatters produce exactly the schema's payloads."""

from __future__ import annotations

import json

import numpy as np
from seaskin_gateway.core import schema
from seaskin_gateway.core.flags import BIT, names
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.core.types import Flag
from seaskin_gateway.sinks.records import zenoh_payloads


def batch(n: int = 5) -> WrenchBatch:
    rng = np.random.default_rng(2)
    flags = np.array([0, BIT[Flag.CONTACT] | BIT[Flag.OVERLOAD], BIT[Flag.STALE], 0, 255][:n])
    depth = rng.uniform(1e5, 1e6, n)
    depth[0] = np.nan
    return WrenchBatch(np.array([0, 1, 0, 1, 0][:n]), np.arange(n) + 250, 1.7e9 + rng.random(n),
                       rng.normal(size=(n, 8)), rng.normal(size=(n, 7)), rng.normal(size=(n, 7)),
                       rng.normal(size=(n, 4)), rng.normal(size=(n, 4)), depth, flags,
                       rng.random(n) > 0.5, rng.random((n, 7)) > 0.5)


def test_zenoh_payloads_equal_schema() -> None:
    b = batch()
    fingers = {0: ("f0", ""), 1: ("thumb", "thumb_tip")}
    tnames = {0: list("ABCDEFG"), 1: list("ABCDEFG")}
    rows = zenoh_payloads(b, "rov9", fingers, tnames, 123.5)
    assert len(rows) == len(b)
    for i, (node, wrench, taxels) in enumerate(rows):
        name, fid = fingers[node]
        want = schema.wrench_payload(
            vehicle="rov9", finger=name, node=node, seq=int(b.seq[i]), t=float(b.t[i]),
            t_pub=123.5, raw=b.wrench[i], filtered=b.wrench_filtered[i],
            flags=names(int(b.flags[i])), contact=bool(b.contact[i]), frame_id=fid)
        assert json.loads(wrench) == want
        assert schema.loads(wrench)["v"] == schema.SCHEMA_VERSION
        assert taxels is not None
        assert json.loads(taxels) == schema.taxels_payload(
            vehicle="rov9", finger=name, node=node, seq=int(b.seq[i]), t=float(b.t[i]),
            names=tnames[node], taxel_v=b.taxel_v[i], saturated=b.saturated[i])
    assert all(t is None for _, _, t in zenoh_payloads(b, "rov9", fingers, None, 1.0))
