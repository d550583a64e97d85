"""Samples → TAXEL frames, and the MCU's SKIN_STATUS, SKIN_ID and DEPTH frames, per the DBC.

Layouts come from :func:`seaskin_gateway.core.icd.load_icd` (the DBC is the single
source of truth): the vectorised encoder reads each signal's start bit, length and
signedness from the ICD's fields, so moving a signal in the DBC moves it here too.
The one-sample encoders (``Icd.encode_sample`` etc.) produce the same bytes (tested).

Bus timing: a node's four frames of one sample leave at the sample instant and then
one classic 8-byte frame time apart (:data:`FRAME_TIME_S`, 1 Mbit/s); several nodes
sample together and queue after each other.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.icd import Icd
from seaskin_gateway.core.types import CHANNELS_PER_NODE, FRAMES_PER_SAMPLE, SkinError

from .frames import MAX_DLC, FrameBlock

#: One classic CAN frame with 8 data bytes at 1 Mbit/s: ~111 bits + stuffing ≈ 125 µs.
FRAME_TIME_S = 125e-6
#: The firmware version SKIN_STATUS reports (major << 4 | minor).
FIRMWARE_VERSION = 0x10


def _pack(icd: Icd, frame_id: int, values: dict[str, npt.NDArray[np.int64]],
          n: int) -> npt.NDArray[np.uint8]:
    """Vectorised DBC packing of one message for n frames → (n, 8) payload bytes."""
    layout = icd.messages[frame_id]
    raw = np.zeros(n, dtype=np.uint64)
    for name, v in values.items():
        f = layout.fields[name]
        raw |= (v.astype(np.int64) & f.mask).astype(np.uint64) << np.uint64(f.start)
    out = np.zeros((n, MAX_DLC), np.uint8)
    out[:, : layout.length] = raw.astype("<u8").view(np.uint8).reshape(n, 8)[:, : layout.length]
    return out


def taxel_frames(icd: Icd, node: int, seq: npt.ArrayLike, counts: npt.ArrayLike,
                 saturated: npt.ArrayLike, t: npt.ArrayLike, slot: int = 0) -> FrameBlock:
    """The four TAXEL_node_k frames of each of T samples, interleaved in time order.

    ``seq`` (T,) is wrapped to the field's width; ``counts`` (T, 8) int24;
    ``saturated`` (T, 8) bool; ``t`` (T,) sample instants; ``slot`` this node's place
    in the bus queue (0 for the first node), which offsets its frames in time.
    """
    seq_a = np.asarray(seq, dtype=np.int64)
    c = np.asarray(counts, dtype=np.int64)
    s = np.asarray(saturated, dtype=np.int64)
    tt = np.asarray(t, dtype=np.float64)
    n = seq_a.shape[0]
    if c.shape != (n, CHANNELS_PER_NODE):
        raise ValueError(f"counts must be ({n}, {CHANNELS_PER_NODE}), not {c.shape}")
    ids = np.empty((n, FRAMES_PER_SAMPLE), np.int64)
    data = np.empty((n, FRAMES_PER_SAMPLE, MAX_DLC), np.uint8)
    ts = np.empty((n, FRAMES_PER_SAMPLE), np.float64)
    for k in range(FRAMES_PER_SAMPLE):
        fid = icd.taxel_id[(node, k)]
        seq_f = icd.messages[fid].fields["seq"]
        values = {"seq": seq_a & seq_f.mask, f"ch{2 * k}": c[:, 2 * k],
                  f"ch{2 * k + 1}": c[:, 2 * k + 1], f"sat_ch{2 * k}": s[:, 2 * k],
                  f"sat_ch{2 * k + 1}": s[:, 2 * k + 1]}
        data[:, k] = _pack(icd, fid, values, n)
        ids[:, k] = fid
        ts[:, k] = tt + (slot * FRAMES_PER_SAMPLE + k) * FRAME_TIME_S
    return FrameBlock(ts.reshape(-1), ids.reshape(-1), data.reshape(-1, MAX_DLC),
                      np.full(n * FRAMES_PER_SAMPLE, icd.messages[ids[0, 0]].length
                              if n else MAX_DLC, np.uint8))


def status_frames(icd: Icd, node: int, t: Sequence[float], uptime_ms: Sequence[int],
                  rate_hz: Sequence[int], errors: Sequence[SkinError]) -> FrameBlock:
    """SKIN_STATUS_node frames at times ``t``."""
    rows = []
    for ti, up, rate, err in zip(t, uptime_ms, rate_hz, errors, strict=True):
        fid, payload = icd.encode_status(node, int(up), int(rate), FIRMWARE_VERSION, err)
        rows.append((float(ti), fid, payload))
    return FrameBlock.of(rows)


def ident_frames(icd: Icd, node: int, t: Sequence[float], serial: str) -> FrameBlock:
    """The SKIN_ID_node frames of ``serial`` at each time of ``t``: one burst of every
    chunk, back to back one frame time apart."""
    chunks = icd.encode_serial(node, serial)
    return FrameBlock.of([(float(ti) + k * FRAME_TIME_S, fid, payload)
                          for ti in t for k, (fid, payload) in enumerate(chunks)])


def depth_frames(icd: Icd, t: Sequence[float], seq: Sequence[int],
                 pressure_pa: Sequence[float], temperature_c: Sequence[float],
                 fault: Sequence[bool]) -> FrameBlock:
    """DEPTH frames at times ``t`` (seq wraps at the field's width)."""
    rows = []
    for ti, sq, p, tc, f in zip(t, seq, pressure_pa, temperature_c, fault, strict=True):
        fid, payload = icd.encode_depth(int(sq) & 0xFF, round(p), float(tc), bool(f))
        rows.append((float(ti), fid, payload))
    return FrameBlock.of(rows)
