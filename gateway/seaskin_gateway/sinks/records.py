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
from typing import Any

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


_FLAGS_JSON: dict[int, str] = {}


def _flags_json(masks: list[int]) -> dict[int, str]:
    for m in set(masks):
        if m not in _FLAGS_JSON:
            _FLAGS_JSON[m] = json.dumps(sorted(names(m)))
    return _FLAGS_JSON


SIG_DIGITS = 9


class PayloadFormatter:
    """Zenoh (and MCAP) wrench/taxels payloads, with per-finger templates decided once:
    the JSON of ``schema.wrench_payload`` / ``schema.taxels_payload`` (``fingers``:
    node → (name, frame_id)), each row formatted in one ``%`` pass.

    Numbers are written at :data:`SIG_DIGITS` significant digits (volts, N, N·m: far
    finer than the ADC's 1.4·10⁻⁷ V step or the CNN's error) and times to the
    microsecond; shortest-round-trip ``repr`` costs three times as much per number. A
    row holding NaN or ±inf gets ``null`` there (strict JSON), through a slower path.
    """

    def __init__(self, vehicle: str, fingers: Mapping[int, tuple[str, str]],
                 taxel_names: Mapping[int, list[str]] | None) -> None:
        g = f"%.{SIG_DIGITS}g"
        wr = "{" + ",".join(f'"{k}":{g}' for k in ("fx", "fy", "fz", "tz")) + "}"
        v = _esc(json.dumps(vehicle))
        self.with_taxels = taxel_names is not None
        self._fast: dict[int, tuple[str, str]] = {}
        for n, (name, fid) in fingers.items():
            head = (f'{{"v":{SCHEMA_VERSION},"vehicle":{v},"finger":{_esc(json.dumps(name))},'
                    f'"node":{n},"seq":%d,"t":%.6f,')
            frame = _esc(json.dumps(fid or f"{name}_skin"))
            wrench = (f'{head}"t_pub":%.6f,"frame_id":{frame},"raw":{wr},"filtered":{wr},'
                      '"flags":%s,"contact":%s}')
            taxels = ""
            if taxel_names is not None:
                names_ = taxel_names[n]
                taxels = (f'{head}"names":{_esc(json.dumps(list(names_)))},"taxel_v":['
                          + ",".join([g] * len(names_)) + '],"saturated":[%s]}')
            self._fast[n] = (wrench, taxels)
        self._slow = {n: (w.replace(g, "%s"), x.replace(g, "%s"))
                      for n, (w, x) in self._fast.items()}
        self._sat_json: dict[tuple[bool, ...], str] = {}  # at most 2⁸ per taxel count

    def rows(self, batch: WrenchBatch, t_pub: float) -> list[tuple[int, bytes, bytes | None]]:
        """(node, wrench payload, taxels payload or None) per row."""
        node = batch.node.tolist()
        seq = batch.seq.tolist()
        t = batch.t.tolist()
        w = batch.wrench.tolist()
        wf = batch.wrench_filtered.tolist()
        fl = batch.flags.tolist()
        contact = batch.contact.tolist()
        fj = _flags_json(fl)
        tax = self.with_taxels
        xs: list[list[float]] = batch.taxel_v.tolist() if tax else []
        sat: list[list[bool]] = batch.saturated.tolist() if tax else []
        # one sum for the lot: NaN and ±inf propagate (an overflow only takes the slow path)
        total = sum(map(sum, w)) + sum(map(sum, wf)) + (sum(map(sum, xs)) if tax else 0.0)
        finite = math.isfinite(total)
        templates = self._fast if finite else self._slow
        sat_json = self._sat_json
        out: list[tuple[int, bytes, bytes | None]] = []
        for i in range(len(node)):
            n = node[i]
            w_t, x_t = templates[n]
            wi: list[Any] = w[i] if finite else [_num(x) for x in w[i]]
            wfi: list[Any] = wf[i] if finite else [_num(x) for x in wf[i]]
            wrench = (w_t % (seq[i], t[i], t_pub, *wi, *wfi, fj[fl[i]],
                             "true" if contact[i] else "false")).encode()
            taxels = None
            if tax:
                key = tuple(sat[i])
                s_ = sat_json.get(key)
                if s_ is None:
                    s_ = sat_json[key] = ",".join(["true" if x else "false" for x in key])
                vals: list[Any] = xs[i] if finite else [_num(x) for x in xs[i]]
                taxels = (x_t % (seq[i], t[i], *vals, s_)).encode()
            out.append((n, wrench, taxels))
        return out


def zenoh_payloads(batch: WrenchBatch, vehicle: str, fingers: Mapping[int, tuple[str, str]],
                   taxel_names: Mapping[int, list[str]] | None, t_pub: float,
                   ) -> list[tuple[int, bytes, bytes | None]]:
    """One-off :meth:`PayloadFormatter.rows` (a sink keeps its formatter instead)."""
    return PayloadFormatter(vehicle, fingers, taxel_names).rows(batch, t_pub)


def _esc(text: str) -> str:
    """Literal text inside a ``%`` template."""
    return text.replace("%", "%%")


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
