"""WrenchBatch rows as JSON payloads: each row built by :mod:`~seaskin_gateway.core.schema`'s
builder and encoded by ``schema.dumps`` (orjson; NaN and ±inf become null).

* :class:`PayloadFormatter`: the Zenoh (and dive-log MCAP) ``wrench`` and ``taxels``
  payloads (``schema.wrench_payload`` / ``schema.taxels_payload``);
* :class:`GripFormatter`: the ``grip`` payloads (``schema.grip_payload``), every sample,
  the grip event on the sample where it happened;
* :func:`wrench_rows`: the replay's ``.jsonl`` lines (``schema.wrench_row``, with the
  sample's grip state when the grip stage runs).

Numbers are written exactly (shortest round-trip): a reader gets the gateway's doubles.
A large batch's rows are encoded in one ``dumps`` call and cut apart (:func:`dump_rows`):
one call per row cost up to 2.5× more per row in batches of 256 rows and more, while for
a live turn of a few rows the cutting costs more than it saves (measured here; the bytes
are the same either way).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..core import schema
from ..core.flags import names
from ..core.grip import GripEvent
from ..core.pipeline import WrenchBatch

_STATES = schema.GRASP_STATES
_SLIPS = schema.SLIP_STATES

_FLAG_NAMES: dict[int, list[str]] = {}


def flag_names(mask: int) -> list[str]:
    """The sorted flag names of a bit mask (cached: a handful of masks occur)."""
    out = _FLAG_NAMES.get(mask)
    if out is None:
        out = _FLAG_NAMES[mask] = sorted(names(mask))
    return out


ONE_CALL_FROM = 32  # rows: from this many on, one dumps call for the lot


def dump_rows(rows: list[dict[str, Any]], first_key: str) -> list[bytes]:
    """Each row (an object whose first key is ``first_key``; no nested object starts with
    it) as its JSON text, from one ``schema.dumps`` of the list: inside a JSON string a
    quote is always escaped, so ``},{"<first_key>":`` stands only between two rows."""
    if len(rows) < ONE_CALL_FROM:
        return [schema.dumps(r) for r in rows]
    head = b'{"' + first_key.encode() + b'":'
    text = schema.dumps(rows)
    parts = text[len(head) + 1:-2].split(b"}," + head)  # inside '[{"k":' … '}]'
    return [head + p + b"}" for p in parts]


class PayloadFormatter:
    """Zenoh wrench (and taxels) payloads of a batch; ``fingers``: node → (name, frame_id),
    ``taxel_names``: node → the skin's taxel names (None: no taxels payloads)."""

    def __init__(self, vehicle: str, fingers: Mapping[int, tuple[str, str]],
                 taxel_names: Mapping[int, list[str]] | None) -> None:
        self.vehicle = vehicle
        self.fingers = {n: (name, fid or f"{name}_skin") for n, (name, fid) in fingers.items()}
        self.taxel_names = dict(taxel_names) if taxel_names is not None else None

    def rows(self, batch: WrenchBatch, t_pub: float) -> list[tuple[int, bytes, bytes | None]]:
        """(node, wrench payload, taxels payload or None) per row."""
        wrench, taxels = schema.wrench_payload, schema.taxels_payload
        vehicle, fingers, tnames = self.vehicle, self.fingers, self.taxel_names
        node = batch.node.tolist()
        seq = batch.seq.tolist()
        t = batch.t.tolist()
        w = batch.wrench.tolist()
        wf = batch.wrench_filtered.tolist()
        fl = batch.flags.tolist()
        contact = batch.contact.tolist()
        xs: list[list[float]] = batch.taxel_v.tolist() if tnames is not None else []
        sat: list[list[bool]] = batch.saturated.tolist() if tnames is not None else []
        wrenches = []
        tax = []
        for i, n in enumerate(node):
            name, fid = fingers[n]
            wrenches.append(wrench(vehicle=vehicle, finger=name, node=n, seq=seq[i], t=t[i],
                                   t_pub=t_pub, raw=w[i], filtered=wf[i],
                                   flags=flag_names(fl[i]), contact=contact[i], frame_id=fid))
            if tnames is not None:
                tax.append(taxels(vehicle=vehicle, finger=name, node=n, seq=seq[i], t=t[i],
                                  names=tnames[n], taxel_v=xs[i], saturated=sat[i]))
        wp = dump_rows(wrenches, "v")
        tp: list[bytes | None] = list(dump_rows(tax, "v")) if tnames is not None else \
            [None] * len(node)
        return list(zip(node, wp, tp, strict=True))


def grip_mu(stage: Any, n_fingers: int) -> list[float]:
    """Each finger's friction estimate μ from the grip stage (``Pipeline.grip``), indexed
    as the config's fingers: the stage's ``mu``, one float for every finger (the fixed-μ
    rule) or one per finger (a sequence or array; a method is called); NaN without one."""
    mu = getattr(stage, "mu", math.nan) if stage is not None else math.nan
    if callable(mu):
        mu = mu()
    a = np.asarray(mu, dtype=np.float64).reshape(-1)
    if a.size == 1:
        return [float(a[0])] * n_fingers
    if a.size != n_fingers:
        raise ValueError(f"the grip stage gives {a.size} μ values for {n_fingers} fingers")
    return [float(x) for x in a.tolist()]


class GripThinner:
    """The rows of a batch worth a ``…/grip`` put: per finger at most ``rate_hz`` a second
    on a time grid, plus every row that carries an event (``GripEvent.t`` on the
    finger's row) or whose grasp or slip state differs from the finger's previous row's.
    State carries across calls (a cut stream thins the same); 0 Hz keeps every row."""

    def __init__(self, rate_hz: float, order: Sequence[int]) -> None:
        self.period = 1.0 / rate_hz if rate_hz > 0 else 0.0
        self.order = list(order)
        self._due: dict[int, float] = {}
        self._last: dict[int, tuple[int, int]] = {}

    def select(self, batch: WrenchBatch, events: Sequence[GripEvent] = ()) -> WrenchBatch:
        rows = self.rows(batch, events)
        return batch if rows is None else batch.select(np.asarray(rows, np.intp))

    def rows(self, batch: WrenchBatch, events: Sequence[GripEvent] = ()) -> list[int] | None:
        """The indices of the rows :meth:`select` keeps; ``None``: every row (no copy of
        the batch: :meth:`GripFormatter.rows` takes the indices)."""
        g = batch.grip
        if g is None or self.period == 0.0 or len(batch) == 0:
            return None
        order = self.order
        marked = {(order[e.finger], e.t) for e in events if 0 <= e.finger < len(order)}
        keep: list[int] = []
        due, last, period = self._due, self._last, self.period
        for i, (n, t, st, sl) in enumerate(zip(batch.node.tolist(), batch.t.tolist(),
                                               g.state.tolist(), g.slip.tolist(),
                                               strict=True)):
            now = (st, sl)
            d = due.get(n)
            if d is None or t >= d:
                keep.append(i)
                d = (d if d is not None else t) + period
                due[n] = d if d > t else t + period
            elif last.get(n) != now or (marked and (n, t) in marked):
                keep.append(i)
            last[n] = now
        return None if len(keep) == len(batch) else keep


class GripFormatter:
    """Zenoh (and dive-log MCAP) ``grip`` payloads of a batch, one per row.

    ``fingers``: node → name; ``order``: the nodes in config order (a grip event's
    ``finger`` and the μ list are indexed by it). The call's events (``on_grip``) go on the
    row of their finger whose bus time is the event's."""

    def __init__(self, vehicle: str, fingers: Mapping[int, str], order: Sequence[int]) -> None:
        self.vehicle = vehicle
        self.fingers = dict(fingers)
        self.order = list(order)

    def rows(self, batch: WrenchBatch, events: Sequence[GripEvent] = (),
             mu: Sequence[float] = (), keep: list[int] | None = None,
             ) -> list[tuple[int, bytes]]:
        """(node, grip payload) per row (per row of ``keep``, indices in order, when
        given: :meth:`GripThinner.rows`); nothing when the batch has no grip columns."""
        g = batch.grip
        if g is None or len(batch) == 0 or (keep is not None and not keep):
            return []
        grip, vehicle, fingers = schema.grip_payload, self.vehicle, self.fingers
        cols = [c.tolist() for c in (batch.node, batch.seq, batch.t, g.state, g.margin,
                                     g.confidence, g.slip)]
        if keep is not None:  # a few rows of a turn: picked from lists, cheaper than arrays
            cols = [[c[i] for i in keep] for c in cols]
        node, seq, t, state, margin, conf, slip = cols
        mu_of = {n: float(mu[k]) for k, n in enumerate(self.order) if k < len(mu)}
        mus = [mu_of.get(n, math.nan) for n in node]
        at: dict[tuple[int, float], dict[str, str]] = {}
        for e in events:
            if 0 <= e.finger < len(self.order):
                at.setdefault((self.order[e.finger], e.t), {"kind": e.kind, "mode": e.mode})
        out = [grip(vehicle=vehicle, finger=fingers[n], node=n, seq=seq[i], t=t[i],
                    state=_STATES[state[i]], margin=margin[i], confidence=conf[i],
                    slip=_SLIPS[slip[i]], mu=mus[i],
                    event=at.pop((n, t[i]), None) if at else None)
               for i, n in enumerate(node)]
        return list(zip(node, dump_rows(out, "v"), strict=True))


def zenoh_payloads(batch: WrenchBatch, vehicle: str, fingers: Mapping[int, tuple[str, str]],
                   taxel_names: Mapping[int, list[str]] | None, t_pub: float,
                   ) -> list[tuple[int, bytes, bytes | None]]:
    """One-off :meth:`PayloadFormatter.rows` (a sink keeps its formatter instead)."""
    return PayloadFormatter(vehicle, fingers, taxel_names).rows(batch, t_pub)


def wrench_rows(batch: WrenchBatch, finger_names: Mapping[int, str]) -> list[bytes]:
    """One ``schema.wrench_row`` JSON object per row."""
    row = schema.wrench_row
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
    rows = [row(t=t[i], node=n, finger=finger_names.get(n), seq=seq[i],
                raw_v=raw[i], taxel_v=tax[i], baseline_v=base[i], wrench=w[i],
                wrench_filtered=wf[i], depth_pa=depth[i],
                flags=flag_names(flags[i]), contact=contact[i])
            for i, n in enumerate(node)]
    g = batch.grip
    if g is not None:
        for r, st, m, c, sl in zip(rows, g.state.tolist(), g.margin.tolist(),
                                   g.confidence.tolist(), g.slip.tolist(), strict=True):
            r["grip"] = {"state": _STATES[st], "margin": m, "confidence": c,
                         "slip": _SLIPS[sl]}
    return dump_rows(rows, "t")
