"""WrenchBatch rows as JSON payloads: each row built by :mod:`~seaskin_gateway.core.schema`'s
builder and encoded by ``schema.dumps`` (orjson; NaN and ±inf become null).

* :class:`PayloadFormatter`: the Zenoh (and dive-log MCAP) ``wrench`` and ``taxels``
  payloads (``schema.wrench_payload`` / ``schema.taxels_payload``);
* :func:`wrench_rows`: the replay's ``.jsonl`` lines (``schema.wrench_row``).

Numbers are written exactly (shortest round-trip): a reader gets the gateway's doubles.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..core import schema
from ..core.flags import names
from ..core.pipeline import WrenchBatch

_FLAG_NAMES: dict[int, list[str]] = {}


def flag_names(mask: int) -> list[str]:
    """The sorted flag names of a bit mask (cached: a handful of masks occur)."""
    out = _FLAG_NAMES.get(mask)
    if out is None:
        out = _FLAG_NAMES[mask] = sorted(names(mask))
    return out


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
        dumps, wrench, taxels = schema.dumps, schema.wrench_payload, schema.taxels_payload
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
        out: list[tuple[int, bytes, bytes | None]] = []
        for i, n in enumerate(node):
            name, fid = fingers[n]
            wp = dumps(wrench(vehicle=vehicle, finger=name, node=n, seq=seq[i], t=t[i],
                              t_pub=t_pub, raw=w[i], filtered=wf[i], flags=flag_names(fl[i]),
                              contact=contact[i], frame_id=fid))
            tp = None
            if tnames is not None:
                tp = dumps(taxels(vehicle=vehicle, finger=name, node=n, seq=seq[i], t=t[i],
                                  names=tnames[n], taxel_v=xs[i], saturated=sat[i]))
            out.append((n, wp, tp))
        return out


def zenoh_payloads(batch: WrenchBatch, vehicle: str, fingers: Mapping[int, tuple[str, str]],
                   taxel_names: Mapping[int, list[str]] | None, t_pub: float,
                   ) -> list[tuple[int, bytes, bytes | None]]:
    """One-off :meth:`PayloadFormatter.rows` (a sink keeps its formatter instead)."""
    return PayloadFormatter(vehicle, fingers, taxel_names).rows(batch, t_pub)


def wrench_rows(batch: WrenchBatch, finger_names: Mapping[int, str]) -> list[bytes]:
    """One ``schema.wrench_row`` JSON object per row."""
    dumps, row = schema.dumps, schema.wrench_row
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
    return [dumps(row(t=t[i], node=n, finger=finger_names.get(n), seq=seq[i], raw_v=raw[i],
                      taxel_v=tax[i], baseline_v=base[i], wrench=w[i], wrench_filtered=wf[i],
                      depth_pa=depth[i], flags=flag_names(flags[i]), contact=contact[i]))
            for i, n in enumerate(node)]
