"""Many CAN frames at once as numpy columns, and the DBC's TAXEL fields decoded over them.

The offline reader, the replay command and the live loop all decode through here: one
numpy pass per frame id instead of a Python call per frame. Field positions come from
the ICD (the DBC), never from constants in this file.

    batch = FrameBatch.from_messages(msgs)          # python-can Messages
    cols = decode_taxels(load_icd(), batch)         # TaxelColumns, arrival order kept
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .icd import Field, Icd

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]

ID_SPACE = 1 << 11  # CAN 2.0A
_SMALL = 48  # frames: below this, decode with plain integers

# A frame as the live loop takes it when no sink needs python-can Messages:
# (timestamp, arbitration id, flags, data). The flag bits are python-can-remote's binary
# protocol's, so its frames need no conversion.
RawFrame = tuple[float, int, int, bytes]
RAW_EXTENDED, RAW_REMOTE, RAW_ERROR, RAW_FD, RAW_BRS, RAW_ESI = 0x1, 0x2, 0x4, 0x8, 0x10, 0x20
_RAW_NOT_ICD = RAW_EXTENDED | RAW_REMOTE | RAW_ERROR  # never a data frame of the ICD


def raw_of(msg: Any) -> RawFrame:
    """A python-can ``Message`` as a :data:`RawFrame`."""
    flags = ((RAW_EXTENDED if msg.is_extended_id else 0) | (RAW_REMOTE if msg.is_remote_frame
             else 0) | (RAW_ERROR if msg.is_error_frame else 0) | (RAW_FD if msg.is_fd else 0)
             | (RAW_BRS if msg.bitrate_switch else 0)
             | (RAW_ESI if msg.error_state_indicator else 0))
    return (msg.timestamp, msg.arbitration_id, flags, bytes(msg.data))


@dataclass(frozen=True)
class FrameBatch:
    """Frames in arrival order: id, payload as a little-endian u64, DLC, timestamp.

    ``valid`` is False for frames that cannot be data frames of the ICD at all
    (error frames, remote frames, 29-bit ids). ``raw`` holds the first 8 payload bytes,
    ``dlc`` the real payload length (a CAN FD frame longer than 8 bytes has a known id's
    wrong length, or is an unknown id, as for the per-frame path).
    """

    ids: IntArray
    raw: npt.NDArray[np.uint64]
    dlc: IntArray
    t: FloatArray
    valid: BoolArray

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    @staticmethod
    def from_messages(msgs: Iterable[Any]) -> FrameBatch:
        """From python-can ``Message`` objects (anything with their attributes)."""
        return FrameBatch.from_raw([raw_of(m) for m in msgs])

    @staticmethod
    def from_raw(frames: Sequence[RawFrame]) -> FrameBatch:
        """From :data:`RawFrame` tuples."""
        valid = [not (f[2] & _RAW_NOT_ICD) for f in frames]
        return FrameBatch.from_columns(
            [f[1] if ok else 0 for f, ok in zip(frames, valid, strict=True)],
            [f[3][:8].ljust(8, b"\0") for f in frames], [len(f[3]) for f in frames],
            [f[0] for f in frames], valid)

    @staticmethod
    def from_columns(ids: Sequence[int], datas: Sequence[bytes], dlcs: Sequence[int],
                     ts: Sequence[float], valid: Sequence[bool] | None = None) -> FrameBatch:
        """From parallel lists; each data item already padded to 8 bytes."""
        n = len(ids)
        raw = (np.frombuffer(b"".join(datas), dtype="<u8").astype(np.uint64) if n
               else np.zeros(0, dtype=np.uint64))
        return FrameBatch(np.asarray(ids, dtype=np.int64), raw,
                          np.asarray(dlcs, dtype=np.int64), np.asarray(ts, dtype=np.float64),
                          np.asarray(valid if valid is not None else [True] * n, dtype=bool))


@dataclass(frozen=True)
class TaxelColumns:
    """The TAXEL frames of a batch, decoded, in arrival order (``index`` into the batch)."""

    index: IntArray
    node: IntArray
    part: IntArray
    seq: IntArray
    a: IntArray  # counts of channel 2·part
    b: IntArray  # counts of channel 2·part+1
    sat_a: BoolArray
    sat_b: BoolArray
    t: FloatArray

    def __len__(self) -> int:
        return int(self.index.shape[0])


@dataclass(frozen=True)
class FrameKinds:
    """Each frame's kind in a batch: boolean masks over it."""

    taxel: BoolArray
    status: BoolArray
    ident: BoolArray
    depth: BoolArray
    cmd: BoolArray
    unknown: BoolArray  # valid frame, id not in the ICD
    bad: BoolArray  # invalid frame, or known id with the wrong DLC


def _extract(f: Field, raw: npt.NDArray[np.uint64]) -> IntArray:
    v = ((raw >> np.uint64(f.start)) & np.uint64(f.mask)).astype(np.int64)
    if f.signed:
        v = np.where(v >> (f.length - 1) != 0, v - (1 << f.length), v)
    return v


class BatchDecoder:
    """Lookup tables built once from the ICD: frame id → kind, node, part, DLC."""

    def __init__(self, icd: Icd) -> None:
        self.icd = icd
        # 0 unknown, 1 taxel, 2 status, 3 depth, 4 cmd, 5 ident (SKIN_ID)
        self.kind = np.zeros(ID_SPACE, dtype=np.int8)
        self.dlc = np.full(ID_SPACE, -1, dtype=np.int64)
        for fid, layout in icd.messages.items():
            self.dlc[fid] = layout.length
        for fid in icd.taxel:
            self.kind[fid] = 1
        for fid in icd.status:
            self.kind[fid] = 2
        if icd.depth_id is not None:
            self.kind[icd.depth_id] = 3
        for fid in icd.cmd:
            self.kind[fid] = 4
        for fid in icd.ident:
            self.kind[fid] = 5
        # Per taxel id: (node, part, seq, a, b, sat_a, sat_b) fields from the DBC.
        self._fields: dict[int, tuple[int, int, Field, Field, Field, Field, Field]] = {}
        for fid, (node, part) in icd.taxel.items():
            f = icd.messages[fid].fields
            self._fields[fid] = (node, part, f["seq"], f[f"ch{2 * part}"],
                                 f[f"ch{2 * part + 1}"], f[f"sat_ch{2 * part}"],
                                 f[f"sat_ch{2 * part + 1}"])

    def kinds(self, batch: FrameBatch) -> FrameKinds:
        in_space = (batch.ids >= 0) & (batch.ids < ID_SPACE)  # a corrupt log may hold more
        ids = np.where(batch.valid & in_space, batch.ids, 0)
        k = self.kind[ids]
        known = batch.valid & in_space & (self.dlc[ids] >= 0)
        bad_dlc = known & (self.dlc[ids] != batch.dlc)
        bad = ~batch.valid | bad_dlc
        ok = ~bad
        return FrameKinds(taxel=ok & (k == 1), status=ok & (k == 2), ident=ok & (k == 5),
                          depth=ok & (k == 3), cmd=ok & (k == 4), unknown=batch.valid & ~known,
                          bad=bad)

    def taxels(self, batch: FrameBatch, mask: BoolArray | None = None) -> TaxelColumns:
        """Decode the TAXEL frames (``mask``: which frames; default all well-formed ones)."""
        if mask is None:
            mask = self.kinds(batch).taxel
        index = np.flatnonzero(mask)
        n = index.shape[0]
        node = np.empty(n, np.int64)
        part = np.empty(n, np.int64)
        seq = np.empty(n, np.int64)
        a = np.empty(n, np.int64)
        b = np.empty(n, np.int64)
        sa = np.empty(n, bool)
        sb = np.empty(n, bool)
        ids = batch.ids[index]
        raw = batch.raw[index]
        if n <= _SMALL:
            return self._taxels_small(index, ids, raw, batch.t[index])
        for fid in np.unique(ids).tolist():
            sel = ids == fid
            r = raw[sel]
            nd, pt, f_seq, f_a, f_b, f_sa, f_sb = self._fields[fid]
            node[sel] = nd
            part[sel] = pt
            seq[sel] = _extract(f_seq, r)
            a[sel] = _extract(f_a, r)
            b[sel] = _extract(f_b, r)
            sa[sel] = _extract(f_sa, r) != 0
            sb[sel] = _extract(f_sb, r) != 0
        return TaxelColumns(index, node, part, seq, a, b, sa, sb, batch.t[index])


    def _taxels_small(self, index: IntArray, ids: IntArray, raw: npt.NDArray[np.uint64],
                      t: FloatArray) -> TaxelColumns:
        """A few frames (the live loop's usual turn): plain integer field extraction is
        cheaper than numpy's per-call overhead; same result."""
        rows = []
        for fid, r in zip(ids.tolist(), raw.tolist(), strict=True):
            nd, pt, f_seq, f_a, f_b, f_sa, f_sb = self._fields[fid]
            rows.append((nd, pt, f_seq.extract(r), f_a.extract(r), f_b.extract(r),
                         f_sa.extract(r) != 0, f_sb.extract(r) != 0))
        cols = list(zip(*rows, strict=True)) if rows else [()] * 7
        return TaxelColumns(index, np.array(cols[0], np.int64), np.array(cols[1], np.int64),
                            np.array(cols[2], np.int64), np.array(cols[3], np.int64),
                            np.array(cols[4], np.int64), np.array(cols[5], bool),
                            np.array(cols[6], bool), t)


def decode_taxels(icd: Icd, batch: FrameBatch) -> TaxelColumns:
    return BatchDecoder(icd).taxels(batch)
