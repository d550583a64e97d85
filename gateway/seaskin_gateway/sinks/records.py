"""WrenchBatch rows as JSON text, fast: one formatting pass per row, no json.dumps.

The replay's ``.jsonl`` lines and the dive log's MCAP wrench messages share this format:
``t`` (bus time of the sample's first frame), ``node``, ``finger``, ``seq``, ``raw_v``
(8 channel volts), ``taxel_v`` (baseline-subtracted, skin's taxel order), ``baseline_v``,
``wrench`` and ``wrench_filtered`` ({fx, fy, fz, tz} in N and N·m), ``depth_pa`` (or
null), ``flags`` (list of names), ``contact``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping

from ..core.flags import names
from ..core.pipeline import WrenchBatch
from ..core.schema import SCHEMA_VERSION


def _num(x: float) -> str:
    return repr(x) if math.isfinite(x) else "null"


def _list(xs: list[float]) -> str:
    return "[" + ",".join([repr(x) if math.isfinite(x) else "null" for x in xs]) + "]"


def _wrench(w: list[float]) -> str:
    return (f'{{"fx":{_num(w[0])},"fy":{_num(w[1])},"fz":{_num(w[2])},'
            f'"tz":{_num(w[3])}}}')


def _flags_json(masks: list[int]) -> dict[int, str]:
    return {m: json.dumps(sorted(names(m))) for m in set(masks)}


def zenoh_payloads(batch: WrenchBatch, vehicle: str, fingers: Mapping[int, tuple[str, str]],
                   taxel_names: Mapping[int, list[str]] | None, t_pub: float,
                   ) -> list[tuple[int, bytes, bytes | None]]:
    """(node, wrench payload, taxels payload or None) per row, exactly the JSON of
    ``schema.wrench_payload`` / ``schema.taxels_payload`` (``fingers``: node → (name,
    frame_id)), formatted without building dicts."""
    node = batch.node.tolist()
    seq = batch.seq.tolist()
    t = batch.t.tolist()
    w = batch.wrench.tolist()
    wf = batch.wrench_filtered.tolist()
    fl = batch.flags.tolist()
    contact = batch.contact.tolist()
    fj = _flags_json(fl)
    v = json.dumps(vehicle)
    head = {n: f'{{"v":{SCHEMA_VERSION},"vehicle":{v},"finger":{json.dumps(name)},"node":{n},'
            for n, (name, _) in fingers.items()}
    frame = {n: json.dumps(fid or f"{name}_skin") for n, (name, fid) in fingers.items()}
    tp = repr(t_pub)
    tax = sat = None
    tnames: dict[int, str] = {}
    if taxel_names is not None:
        tax = batch.taxel_v.tolist()
        sat = batch.saturated.tolist()
        tnames = {n: json.dumps(list(x)) for n, x in taxel_names.items()}
    out = []
    for i in range(len(node)):
        n = node[i]
        wrench = (f'{head[n]}"seq":{seq[i]},"t":{t[i]!r},"t_pub":{tp},"frame_id":{frame[n]},'
                  f'"raw":{_wrench(w[i])},"filtered":{_wrench(wf[i])},"flags":{fj[fl[i]]},'
                  f'"contact":{"true" if contact[i] else "false"}}}').encode()
        taxels = None
        if tax is not None and sat is not None:
            s_ = ",".join(["true" if x else "false" for x in sat[i]])
            taxels = (f'{head[n]}"seq":{seq[i]},"t":{t[i]!r},"names":{tnames[n]},'
                      f'"taxel_v":{_list(tax[i])},"saturated":[{s_}]}}').encode()
        out.append((n, wrench, taxels))
    return out


def wrench_rows(batch: WrenchBatch, finger_names: Mapping[int, str]) -> list[str]:
    """One JSON object (text) per row."""
    node = batch.node.tolist()
    seq = batch.seq.tolist()
    t = batch.t.tolist()
    raw = batch.raw_v.tolist()
    tax = batch.taxel_v.tolist()
    base = batch.baseline_v.tolist()
    w = batch.wrench.tolist()
    wf = batch.wrench_filtered.tolist()
    depth = batch.depth_pa.tolist()
    flags = batch.flags.tolist()
    contact = batch.contact.tolist()
    fj = {k: json.dumps(v) for k, v in finger_names.items()}
    flag_json: dict[int, str] = {}
    for m in set(flags):
        flag_json[m] = json.dumps(names(m))
    out = []
    for i in range(len(node)):
        out.append(
            f'{{"t":{t[i]!r},"node":{node[i]},"finger":{fj.get(node[i], "null")},'
            f'"seq":{seq[i]},"raw_v":{_list(raw[i])},"taxel_v":{_list(tax[i])},'
            f'"baseline_v":{_list(base[i])},"wrench":{_wrench(w[i])},'
            f'"wrench_filtered":{_wrench(wf[i])},"depth_pa":{_num(depth[i])},'
            f'"flags":{flag_json[flags[i]]},"contact":{"true" if contact[i] else "false"}}}')
    return out
