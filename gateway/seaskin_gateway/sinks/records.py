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


def _num(x: float) -> str:
    return repr(x) if math.isfinite(x) else "null"


def _list(xs: list[float]) -> str:
    return "[" + ",".join([repr(x) if math.isfinite(x) else "null" for x in xs]) + "]"


def _wrench(w: list[float]) -> str:
    return (f'{{"fx":{_num(w[0])},"fy":{_num(w[1])},"fz":{_num(w[2])},'
            f'"tz":{_num(w[3])}}}')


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
