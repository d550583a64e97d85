"""A hostile CAN stream and its ground truth, for the fuzzers and fault suites.

:func:`build_stream` turns a :class:`Plan` (the knobs hypothesis draws) into python-can
``Message`` objects as a gateway would receive them — several skin nodes interleaved,
frames dropped, truncated, padded past 8 bytes, duplicated, swapped, garbage ids, error,
remote and 29-bit frames, DEPTH / SKIN_STATUS / SKIN_CMD traffic, saturated and stuck
channels, bus silences and node reboots (seq restarts, uptime resets) — together with a
:class:`Truth` that says exactly what an assembler must make of it.

Segments are the unit of time: inside one, every node streams at ``rate_hz``; between
two, either the whole bus falls silent for longer than the assembler's gap, or one node
reboots (silent for its boot time, then seq restarts at a random value and its
SKIN_STATUS uptime resets). Perturbations never cross a segment boundary.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

import can
from seaskin_gateway.core.icd import Icd
from seaskin_gateway.core.types import CHANNELS_PER_NODE, FRAMES_PER_SAMPLE, Command

FULL_SCALE = (1 << 23) - 1
GAP_S = 0.1  # the assembler's default silence timeout


@dataclass(frozen=True)
class Plan:
    seed: int
    nodes: tuple[int, ...]
    segments: int
    samples: int  # per node per segment
    drop_p: float = 0.0
    truncate_p: float = 0.0
    oversize_p: float = 0.0
    dup_p: float = 0.0
    swap_p: float = 0.0
    garbage: int = 0  # unknown-id, error, remote and 29-bit frames per segment
    reboot_p: float = 0.0  # chance a boundary is a node reboot rather than a silence
    saturated_channel: int | None = None
    stuck_channel: int | None = None
    rate_hz: float = 500.0


Key = tuple[int, int, float]  # (node, seq, timestamp of the sample's earliest frame)


@dataclass
class Truth:
    """What a correct assembler reports for the stream (after a final flush)."""

    frames: int = 0
    complete: dict[Key, tuple[tuple[int, ...], tuple[bool, ...]]] = field(default_factory=dict)
    partial: int = 0  # samples with 1..3 of their parts delivered
    unknown_ids: int = 0
    bad_frames: int = 0
    duplicates: int = 0
    depth: int = 0
    status: int = 0
    commands: int = 0
    reboots: int = 0
    silences: int = 0
    tried_taxel: int = 0  # TAXEL frames the nodes sent (before perturbation)


@dataclass
class _Item:
    msg: can.Message
    t: float
    sample: int | None = None  # index into the segment's sample table
    part: int = -1
    good: bool = True  # a well-formed frame the assembler may use


def _counts(rng: random.Random, plan: Plan, stuck: dict[int, int]) -> tuple[list[int],
                                                                             list[bool]]:
    counts = [rng.randint(-FULL_SCALE, FULL_SCALE) for _ in range(CHANNELS_PER_NODE)]
    sat = [False] * CHANNELS_PER_NODE
    if plan.saturated_channel is not None and rng.random() < 0.3:
        c = plan.saturated_channel
        counts[c] = FULL_SCALE if rng.random() < 0.5 else -FULL_SCALE
        sat[c] = True
    for c, v in stuck.items():
        counts[c] = v
    return counts, sat


def build_stream(icd: Icd, plan: Plan) -> tuple[list[can.Message], Truth]:
    rng = random.Random(plan.seed)
    truth = Truth()
    period = 1.0 / plan.rate_hz
    seq = {n: rng.randrange(256) for n in plan.nodes}
    uptime_ms = {n: rng.randrange(1, 10_000_000) for n in plan.nodes}
    late_start = {n: 0 for n in plan.nodes}  # samples a rebooting node stays silent
    stuck = ({} if plan.stuck_channel is None
             else {plan.stuck_channel: rng.randint(-FULL_SCALE, FULL_SCALE)})
    known = set(icd.messages)
    unknown_pool = [i for i in range(0x800) if i not in known]
    out: list[can.Message] = []
    t0 = 1000.0 + rng.random()
    depth_seq = rng.randrange(256)
    for _ in range(plan.segments):
        items: list[_Item] = []
        table: list[tuple[int, int, list[int], list[bool]]] = []
        seg_end = t0
        for n in plan.nodes:
            first = t0 + late_start[n] * period
            fid, data = icd.encode_status(n, uptime_ms[n] & 0xFFFFFFFF, int(plan.rate_hz), 3)
            items.append(_Item(can.Message(arbitration_id=fid, data=data, is_extended_id=False),
                               first - period / 2))
            truth.status += 1
            for i in range(plan.samples):
                t = first + i * period + n * period / (4 * len(plan.nodes) + 1)
                counts, sat = _counts(rng, plan, stuck)
                table.append((n, seq[n], counts, sat))
                for k, (fid, data) in enumerate(icd.encode_sample(n, seq[n], counts, sat)):
                    msg = can.Message(arbitration_id=fid, data=data, is_extended_id=False)
                    items.append(_Item(msg, t + k * period / 40, len(table) - 1, k))
                    truth.tried_taxel += 1
                seq[n] = (seq[n] + 1) % 256
                seg_end = max(seg_end, t + period)
            uptime_ms[n] += int(plan.samples * period * 1000)
        t = t0
        while t < seg_end:  # DEPTH at 20 Hz on the segment's clock
            fid, data = icd.encode_depth(depth_seq, 101_325 + rng.randrange(1_000_000),
                                         rng.uniform(2.0, 25.0), rng.random() < 0.05)
            items.append(_Item(can.Message(arbitration_id=fid, data=data, is_extended_id=False),
                               t))
            truth.depth += 1
            depth_seq = (depth_seq + 1) % 256
            t += 0.05
        items.sort(key=lambda it: it.t)
        items = _perturb(rng, icd, plan, items, truth, unknown_pool)
        # Arrival timestamps: monotone, as a receiver stamps them.
        last = t0
        for it in items:
            last = max(last, it.t)
            it.msg.timestamp = last
            out.append(it.msg)
        _settle(items, table, truth)
        truth.frames += len(items)
        # The boundary to the next segment: a bus silence, or one node reboots.
        late_start = {n: 0 for n in plan.nodes}
        t0 = seg_end + period
        if rng.random() < plan.reboot_p:
            n = rng.choice(plan.nodes)
            boot_s = GAP_S * 1.5 + rng.random() * 0.5
            late_start[n] = int(boot_s / period) + 1
            seq[n] = rng.randrange(256)
            uptime_ms[n] = int(boot_s * 1000)
            truth.reboots += 1
        else:
            t0 += GAP_S * 1.5 + rng.random() * 1.5
            truth.silences += 1
    return out, truth


def _perturb(rng: random.Random, icd: Icd, plan: Plan, items: list[_Item], truth: Truth,
             unknown_pool: list[int]) -> list[_Item]:
    res: list[_Item] = []
    for it in items:
        if it.sample is not None:
            r = rng.random()
            if r < plan.drop_p:
                continue
            r -= plan.drop_p
            if r < plan.truncate_p:
                data = bytes(it.msg.data)[: rng.randrange(8)]
                res.append(_Item(_copy(it.msg, data), it.t, good=False))
                truth.bad_frames += 1
                continue
            r -= plan.truncate_p
            if r < plan.oversize_p:
                data = bytes(it.msg.data) + bytes(rng.randrange(1, 57))
                res.append(_Item(_copy(it.msg, data), it.t, good=False))
                truth.bad_frames += 1
                continue
        res.append(it)
        if it.sample is not None and rng.random() < plan.dup_p:
            res.append(_Item(_copy(it.msg, bytes(it.msg.data)), it.t, it.sample, it.part))
            truth.duplicates += 1
    i = 0
    while i + 1 < len(res):  # swap neighbours: reordering within one sample's span
        if rng.random() < plan.swap_p:
            res[i], res[i + 1] = res[i + 1], res[i]
            i += 2
        else:
            i += 1
    for _ in range(plan.garbage):
        pos = rng.randrange(len(res) + 1)
        t = res[min(pos, len(res) - 1)].t if res else 0.0
        res.insert(pos, _Item(_garbage(rng, icd, unknown_pool, truth), t, good=False))
    if rng.random() < 0.5:
        node = rng.choice(plan.nodes)
        fid, data = icd.encode_cmd(node, rng.choice(list(Command)), rng.randrange(65536))
        pos = rng.randrange(len(res) + 1)
        t = res[min(pos, len(res) - 1)].t if res else 0.0
        res.insert(pos, _Item(can.Message(arbitration_id=fid, data=data, is_extended_id=False),
                              t, good=False))
        truth.commands += 1
    return res


def _garbage(rng: random.Random, icd: Icd, unknown_pool: list[int], truth: Truth
             ) -> can.Message:
    kind = rng.randrange(4)
    taxel_id = rng.choice(list(icd.taxel))
    if kind == 0:
        truth.unknown_ids += 1
        return can.Message(arbitration_id=rng.choice(unknown_pool),
                           data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))),
                           is_extended_id=False)
    truth.bad_frames += 1
    if kind == 1:
        return can.Message(is_error_frame=True, arbitration_id=0x20000080, data=bytes(8),
                           is_extended_id=True)
    if kind == 2:
        return can.Message(arbitration_id=taxel_id, is_remote_frame=True, dlc=8,
                           is_extended_id=False)
    return can.Message(arbitration_id=taxel_id, data=bytes(rng.randrange(256) for _ in range(8)),
                       is_extended_id=True)


def _copy(msg: can.Message, data: bytes) -> can.Message:
    return can.Message(arbitration_id=msg.arbitration_id, data=data,
                       is_extended_id=msg.is_extended_id, check=False)


def _settle(items: list[_Item], table: list[tuple[int, int, list[int], list[bool]]],
            truth: Truth) -> None:
    """Which samples arrive complete, and the timestamp the assembler will give them."""
    first: dict[tuple[int, int], float] = {}
    for it in items:
        if it.good and it.sample is not None and (it.sample, it.part) not in first:
            first[(it.sample, it.part)] = it.msg.timestamp
    for s, (node, seq, counts, sat) in enumerate(table):
        ts = [first[(s, k)] for k in range(FRAMES_PER_SAMPLE) if (s, k) in first]
        if len(ts) == FRAMES_PER_SAMPLE:
            truth.complete[(node, seq, min(ts))] = (tuple(counts), tuple(sat))
        elif ts:
            truth.partial += 1
