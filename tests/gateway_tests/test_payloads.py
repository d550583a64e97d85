"""The batch encoders produce the schema's payloads: the same keys and values, every
number exactly (orjson writes shortest round-trip doubles), NaN and ±inf as null, and each
payload valid under its JSON Schema (the independent `jsonschema` validator)."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
from seaskin_gateway.core import schema
from seaskin_gateway.core.flags import BIT, names
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.core.types import Flag
from seaskin_gateway.sinks.records import ONE_CALL_FROM, dump_rows, wrench_rows, zenoh_payloads


def same(got: object, want: object, key: str = "") -> None:
    """Equal structure and values, floats bit for bit (NaN where null is wanted: None)."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys(), key
        for k in want:
            same(got[k], want[k], k)
    elif isinstance(want, (list, tuple, np.ndarray)):
        assert isinstance(got, list) and len(got) == len(want), key
        for g, w in zip(got, want, strict=True):
            same(g, w, key)
    elif isinstance(want, (float, np.floating)) and not np.isfinite(want):
        assert got is None, (key, got)
    elif isinstance(want, (float, np.floating)):
        assert isinstance(got, float) and got == float(want), (key, got, want)
    else:
        assert got == want, key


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
        same(json.loads(wrench), want)
        jsonschema.validate(json.loads(wrench), schema.PAYLOAD_SCHEMAS["wrench"])
        assert schema.loads(wrench)["v"] == schema.SCHEMA_VERSION
        assert taxels is not None
        same(json.loads(taxels), schema.taxels_payload(
            vehicle="rov9", finger=name, node=node, seq=int(b.seq[i]), t=float(b.t[i]),
            names=tnames[node], taxel_v=b.taxel_v[i], saturated=b.saturated[i]))
        jsonschema.validate(json.loads(taxels), schema.PAYLOAD_SCHEMAS["taxels"])
    assert all(t is None for _, _, t in zenoh_payloads(b, "rov9", fingers, None, 1.0))


def test_non_finite_numbers_become_null() -> None:
    b = batch()
    b.wrench[1, 2] = np.nan
    b.taxel_v[3, 0] = np.inf
    rows = zenoh_payloads(b, "rov9", {0: ("f0", ""), 1: ("f1", "")},
                          {0: list("ABCDEFG"), 1: list("ABCDEFG")}, 1.0)
    w1 = json.loads(rows[1][1])  # strict JSON: json.loads would reject NaN only if asked,
    assert w1["raw"]["fz"] is None  # so check the text as well
    assert b"NaN" not in rows[1][1] and b"Infinity" not in rows[3][2]
    assert json.loads(rows[3][2])["taxel_v"][0] is None
    same(json.loads(rows[0][1])["raw"], schema.wrench_payload(
        vehicle="rov9", finger="f0", node=0, seq=250, t=float(b.t[0]), t_pub=1.0,
        raw=b.wrench[0], filtered=b.wrench_filtered[0], flags=[], contact=False)["raw"])


def test_jsonl_rows_equal_schema_and_never_hold_nan() -> None:
    b = batch()
    b.raw_v[2, 5] = np.nan
    rows = wrench_rows(b, {0: "f0", 1: "f1"})
    assert len(rows) == len(b)
    for i, line in enumerate(rows):
        assert b"NaN" not in line and b"Infinity" not in line
        got = json.loads(line)
        jsonschema.validate(got, schema.OTHER_SCHEMAS["wrench_row"])
        same(got, schema.wrench_row(
            t=float(b.t[i]), node=int(b.node[i]), finger=("f0", "f1")[int(b.node[i])],
            seq=int(b.seq[i]), raw_v=b.raw_v[i], taxel_v=b.taxel_v[i],
            baseline_v=b.baseline_v[i], wrench=b.wrench[i], wrench_filtered=b.wrench_filtered[i],
            depth_pa=float(b.depth_pa[i]), flags=sorted(names(int(b.flags[i]))),
            contact=bool(b.contact[i])))
    assert json.loads(rows[0])["depth_pa"] is None and json.loads(rows[2])["raw_v"][5] is None


def test_rows_cut_right_whatever_the_names_hold() -> None:
    """A batch is encoded in one call and cut between rows: names holding the cut's own
    text (quotes, braces, commas) must not move a cut."""
    b = batch()
    odd = '},{"v":1,"t":'
    rows = zenoh_payloads(b, odd, {0: (odd, odd), 1: ("f1", "")}, {0: [odd] * 7,
                                                                   1: list("ABCDEFG")}, 2.0)
    assert len(rows) == len(b)
    for i, (node, wrench, taxels) in enumerate(rows):
        got = json.loads(wrench)
        assert (got["vehicle"], got["seq"], got["node"]) == (odd, int(b.seq[i]), node)
        assert json.loads(taxels)["seq"] == int(b.seq[i])
    lines = wrench_rows(b, {0: odd, 1: "f1"})
    assert [json.loads(x)["finger"] for x in lines] == [odd if n == 0 else "f1"
                                                        for n in b.node.tolist()]
    assert zenoh_payloads(b.select(np.arange(0)), "r", {0: ("f0", "")}, None, 1.0) == []


def test_one_call_and_a_call_per_row_give_the_same_bytes() -> None:
    rows = [schema.wrench_payload(vehicle='r"},{"v":', finger="f0", node=0, seq=i, t=i / 3,
                                  t_pub=1.0, raw=(i, np.nan, 1e300, -0.0),
                                  filtered=(1, 2, 3, 4), flags=["contact"], contact=True)
            for i in range(3 * ONE_CALL_FROM)]
    assert dump_rows(rows, "v") == [schema.dumps(r) for r in rows]
    assert dump_rows(rows[:3], "v") == [schema.dumps(r) for r in rows[:3]]


def test_huge_finite_numbers_stay_numbers() -> None:
    b = batch()
    b.wrench[:, 0] = 1.5e308
    rows = zenoh_payloads(b, "rov9", {0: ("f0", ""), 1: ("f1", "")}, None, 1.0)
    assert all(json.loads(w)["raw"]["fx"] == 1.5e308 for _, w, _ in rows)
