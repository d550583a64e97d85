"""Four TAXEL frames of one (node, seq) → one sample.

Live (one frame at a time)::

    from seaskin_gateway.core.assemble import Assembler
    asm = Assembler()                       # default ICD, window 4 samples
    asm.push(msg.arbitration_id, msg.data, msg.timestamp)   # any frame kind
    for s in asm.take_samples():            # completed seaskin_gateway.core.types.Sample
        ...
    asm.counters()                          # AssemblyCounters

Many frames at once: :meth:`Assembler.push_batch` (a :class:`FrameBatch`), then
:meth:`Assembler.take_arrays` (:class:`SampleArrays`, columns). Whole CAN log files are
read at the edge (:mod:`seaskin_gateway.logs`), which feeds this same assembler.
Samples are listed in completion order (the order a live gateway emits them).

Rules:

* A sample completes when its four parts (k = 0..3) have arrived; its ``t`` is the
  earliest of their bus timestamps.
* Frames may arrive out of order within ``window`` samples (default 4) of the newest
  seq seen on that node. A sample still incomplete when a frame ``window`` or more
  samples newer arrives is **dropped** (counted in ``dropped``), and its frames are never
  mixed into a later sample; so is every pending sample at a silence longer than
  ``gap_s`` (default 0.1 s) and at :meth:`Assembler.flush`.
* A frame for a part already received, or for a sample already completed, is a
  **duplicate** (counted, ignored). A frame older than the window is **late** (counted,
  ignored).
* seq is 8 bits and wraps 255 → 0: distances are taken modulo 256 (a frame up to 127
  samples ahead is newer, otherwise older).
* SKIN_ID frames are reassembled per node into the skin's serial
  (:class:`~.skinid.SerialCollector`); :meth:`Assembler.take_serials` hands out each node's
  serial when it is first complete and whenever it changes.
* Frames with an id the ICD does not know count as ``unknown_ids``; frames whose DLC is
  wrong for their id (and error/remote/29-bit frames) as ``bad_frames``.
* A node's SKIN_STATUS gives its boot time (bus time − ``uptime_ms``, plus 5 ms): its
  pending samples started before that are from before a reboot, and are **dropped**;
  so a node rebooting faster than ``gap_s`` never gets old and new parts mixed.
* Before any SKIN_STATUS says so, the frames do: a node sends a sample's parts in order
  (0, 1, 2, 3), so a rebooted node whose new seq hits a pending one of its old life
  first repeats a part that sample has, with other data (a bus duplicate is a
  retransmission: the same data). Such a part starts that seq anew; the old parts are
  **dropped**. (The frames' timestamps cannot say it through a relay: over python-can
  ``remote`` on a loaded machine the four frames of one sample were stamped up to 80 ms
  apart, 3 % of them more than 5 ms.)
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import FrameError
from .framebatch import (
    RAW_ERROR,
    RAW_EXTENDED,
    RAW_REMOTE,
    BatchDecoder,
    FrameBatch,
    RawFrame,
    TaxelColumns,
)
from .icd import Icd, load_icd
from .skinid import SerialCollector
from .types import (
    CHANNELS_PER_NODE,
    DepthReading,
    Sample,
    SkinIdChunk,
    SkinSerial,
    SkinStatus,
)

_RAW_UNUSABLE = RAW_ERROR | RAW_REMOTE

SEQ_MOD = 256
_PARTS = np.arange(4)
_HALF = SEQ_MOD // 2
_COMPLETE = 0b1111
_BOOT_SLACK_S = 0.005  # uptime's 1 ms steps and the status frame's queueing: a node
#                         streams nothing in its first 5 ms after boot


@dataclass(frozen=True)
class AssemblyCounters:
    frames: int = 0  # every frame seen
    samples: int = 0  # complete samples emitted
    dropped: int = 0  # incomplete samples given up
    duplicates: int = 0  # duplicate TAXEL frames ignored
    late: int = 0  # TAXEL frames older than the window, ignored
    unknown_ids: int = 0  # ids the ICD does not define
    bad_frames: int = 0  # wrong DLC, error/remote/extended frames
    depth: int = 0  # DEPTH frames
    status: int = 0  # SKIN_STATUS frames
    commands: int = 0  # SKIN_CMD frames seen on the bus
    ident: int = 0  # SKIN_ID frames
    serial_errors: int = 0  # SKIN_ID chunk sets that failed their CRC (discarded)

    def as_dict(self) -> dict[str, int]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class SampleArrays:
    """Completed samples as columns (see the module docstring)."""

    node: npt.NDArray[np.int64]
    seq: npt.NDArray[np.int64]
    t: npt.NDArray[np.float64]
    counts: npt.NDArray[np.int64]
    saturated: npt.NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.node.shape[0])

    def select(self, mask: Any) -> SampleArrays:
        return SampleArrays(self.node[mask], self.seq[mask], self.t[mask], self.counts[mask],
                            self.saturated[mask])

    def for_node(self, node: int) -> SampleArrays:
        return self.select(self.node == node)

    @staticmethod
    def empty() -> SampleArrays:
        return SampleArrays(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0),
                            np.zeros((0, CHANNELS_PER_NODE), np.int64),
                            np.zeros((0, CHANNELS_PER_NODE), bool))

    @staticmethod
    def from_samples(samples: Iterable[Sample]) -> SampleArrays:
        rows = list(samples)
        if not rows:
            return SampleArrays.empty()
        return SampleArrays(np.array([s.node for s in rows], np.int64),
                            np.array([s.seq for s in rows], np.int64),
                            np.array([s.timestamp for s in rows], np.float64),
                            np.array([s.counts for s in rows], np.int64),
                            np.array([s.saturated for s in rows], bool))

    def samples(self) -> Iterator[Sample]:
        for i in range(len(self)):
            yield Sample(int(self.node[i]), int(self.seq[i]), float(self.t[i]),
                         tuple(int(c) for c in self.counts[i]),
                         tuple(bool(s) for s in self.saturated[i]))


@dataclass(frozen=True)
class DepthArrays:
    t: npt.NDArray[np.float64]
    seq: npt.NDArray[np.int64]
    pressure_pa: npt.NDArray[np.float64]
    temperature_c: npt.NDArray[np.float64]
    sensor_fault: npt.NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @staticmethod
    def from_readings(readings: Iterable[DepthReading]) -> DepthArrays:
        r = list(readings)
        return DepthArrays(np.array([d.timestamp for d in r], np.float64),
                           np.array([d.seq for d in r], np.int64),
                           np.array([d.pressure_pa for d in r], np.float64),
                           np.array([d.temperature_c for d in r], np.float64),
                           np.array([d.sensor_fault for d in r], bool))


class _Node:
    __slots__ = ("done", "head", "last_t", "pending")

    def __init__(self) -> None:
        self.pending: dict[int, list[Any]] = {}  # seq -> [mask, t0, counts, sat]
        self.done: set[int] = set()
        self.head: int | None = None
        self.last_t: float | None = None


@dataclass
class _Count:
    frames: int = 0
    samples: int = 0
    dropped: int = 0
    duplicates: int = 0
    late: int = 0
    unknown_ids: int = 0
    bad_frames: int = 0
    depth: int = 0
    status: int = 0
    commands: int = 0
    ident: int = 0


class Assembler:
    """Streaming assembly of TAXEL frames into samples (rules in the module docstring).

    Besides TAXEL frames, :meth:`push` decodes DEPTH, SKIN_STATUS and SKIN_ID frames,
    which :meth:`take_depth` / :meth:`take_status` / :meth:`take_serials` hand out.
    """

    def __init__(self, icd: Icd | None = None, *, window: int = 4, gap_s: float = 0.1) -> None:
        if not 1 <= window < _HALF:
            raise ValueError(f"window must be in 1..{_HALF - 1}, not {window}")
        self.icd = icd if icd is not None else load_icd()
        self.window = window
        self.gap_s = gap_s
        self._nodes: dict[int, _Node] = {}
        self._c = _Count()
        # completed samples: rows from the per-frame path, blocks from the fast path; each
        # has a key (arrival index of its completing frame) so output keeps arrival order
        self._rows: list[tuple[int, int, int, float, list[int], list[bool]]] = []
        self._blocks: list[tuple[npt.NDArray[np.int64], SampleArrays]] = []
        self._key = 0
        self._depth: list[DepthReading] = []
        self._status: list[SkinStatus] = []
        self._ids = SerialCollector(self.icd.serial_chunk_chars)
        self._serials: list[SkinSerial] = []

    # -- counters ---------------------------------------------------------------------
    def counters(self) -> AssemblyCounters:
        c = self._c
        return AssemblyCounters(c.frames, c.samples, c.dropped, c.duplicates, c.late,
                                c.unknown_ids, c.bad_frames, c.depth, c.status, c.commands,
                                c.ident, self._ids.errors)

    def pending(self) -> int:
        """Samples started but not yet complete."""
        return sum(len(n.pending) for n in self._nodes.values())

    # -- input ------------------------------------------------------------------------
    def push(self, frame_id: int, data: bytes | bytearray, timestamp: float = 0.0, *,
             is_extended: bool = False) -> None:
        """Any frame off the bus: counted, classified, decoded."""
        self.push_frames(((timestamp, frame_id, RAW_EXTENDED if is_extended else 0,
                           bytes(data)),))

    def push_frames(self, frames: Iterable[RawFrame]) -> None:
        """:data:`RawFrame` tuples (error and remote frames counted as bad): the one
        frame-by-frame path. A well-formed TAXEL frame is decoded right here with the
        ICD's bit positions (the live loop's hot path: no call a frame but the
        assembly's); any other frame goes to :meth:`_other`."""
        c = self._c
        bits = self.icd.taxel_bits
        taxel = self._taxel
        key = self._key
        try:
            for t, fid, flags, data in frames:
                c.frames += 1
                if flags & _RAW_UNUSABLE:  # error or remote frame
                    c.bad_frames += 1
                    continue
                key += 1
                tb = None if flags & RAW_EXTENDED else bits.get(fid)
                if tb is not None and len(data) == tb[2]:  # a well-formed TAXEL frame
                    raw = int.from_bytes(data, "little")
                    node, part, _, s_sh, s_m, a_sh, a_m, a_sg, b_sh, b_m, b_sg, sa_sh, sb_sh = tb
                    a = (raw >> a_sh) & a_m
                    b = (raw >> b_sh) & b_m
                    taxel(node, part, (raw >> s_sh) & s_m, a - ((a & a_sg) << 1),
                          b - ((b & b_sg) << 1), (raw >> sa_sh) & 1 == 1,
                          (raw >> sb_sh) & 1 == 1, t, key)
                else:
                    self._other(fid, data, t, flags & RAW_EXTENDED != 0, key)
        finally:
            self._key = key

    def _other(self, frame_id: int, data: bytes, timestamp: float, is_extended: bool,
               key: int) -> None:
        """A frame other than a well-formed TAXEL frame (``key``: its arrival index)."""
        icd = self.icd
        kind = None if is_extended else icd.kind(frame_id)
        if kind is None:
            if is_extended:
                self._c.bad_frames += 1
            else:
                self._c.unknown_ids += 1
            return
        try:
            if kind == "taxel":
                f = icd.decode_taxel(frame_id, data, timestamp)
                self._taxel(f.node, f.part, f.seq, f.counts[0], f.counts[1],
                            f.saturated[0], f.saturated[1], timestamp, key)
            elif kind == "depth":
                self._depth.append(icd.decode_depth(frame_id, data, timestamp))
                self._c.depth += 1
            elif kind == "status":
                self._on_status(icd.decode_status(frame_id, data, timestamp))
            elif kind == "ident":
                self._on_ident(icd.decode_ident(frame_id, data, timestamp))
            else:
                icd.messages[frame_id].unpack(data)  # DLC check
                self._c.commands += 1
        except FrameError:
            self._c.bad_frames += 1

    def _on_status(self, st: SkinStatus) -> None:
        self._status.append(st)
        self._c.status += 1
        self._since_boot(st.node, st.timestamp - st.uptime_ms / 1000.0 + _BOOT_SLACK_S)

    def _on_ident(self, chunk: SkinIdChunk) -> None:
        self._c.ident += 1
        serial = self._ids.push(chunk)
        if serial is not None:
            self._serials.append(serial)

    def _since_boot(self, node: int, boot_t: float) -> None:
        """A SKIN_STATUS says when its node booted (bus time − uptime). Samples the node
        started before that are from a previous life: after a reboot faster than
        ``gap_s`` they are dropped (counted) here, so that the new life's seqs, which
        restart anywhere, are never mixed with old parts. A running node's boot lies
        far back: nothing changes."""
        st = self._nodes.get(node)
        if st is None:
            return
        if st.last_t is not None and st.last_t < boot_t:  # not heard since the boot
            self.reset_node(node)
            return
        old = [seq for seq, p in st.pending.items() if p[1] < boot_t]
        if not old:
            return
        for seq in old:
            del st.pending[seq]
        self._c.dropped += len(old)
        st.done = set()  # the new life's seqs say nothing about the old ones
        st.head = (max(st.pending, key=lambda q: st.pending[q][1]) if st.pending else None)

    def push_message(self, msg: Any) -> None:
        """A python-can ``Message``."""
        if msg.is_error_frame or msg.is_remote_frame:
            self._c.frames += 1
            self._c.bad_frames += 1
            return
        self.push(msg.arbitration_id, msg.data, msg.timestamp, is_extended=msg.is_extended_id)

    def push_batch(self, batch: FrameBatch, decoder: BatchDecoder) -> None:
        """Many frames at once (numpy decode), same result as pushing them one by one."""
        kinds = decoder.kinds(batch)
        c = self._c
        c.frames += len(batch)
        c.unknown_ids += int(kinds.unknown.sum())
        c.bad_frames += int(kinds.bad.sum())
        c.commands += int(kinds.cmd.sum())
        icd = self.icd
        cols = decoder.taxels(batch, kinds.taxel)
        # DEPTH and SKIN_ID frames touch no node's assembly (their lists are the turn's,
        # in arrival order among themselves); a SKIN_STATUS can reset its node, so the
        # TAXEL frames before it are assembled first
        for fi in np.flatnonzero(kinds.depth | kinds.ident).tolist():
            fid, data, ts = self._frame(batch, fi)
            if fid == icd.depth_id:
                self._depth.append(icd.decode_depth(fid, data, ts))
                c.depth += 1
            else:
                try:
                    self._on_ident(icd.decode_ident(fid, data, ts))
                except FrameError:
                    c.bad_frames += 1
        status = np.flatnonzero(kinds.status)
        start = 0
        for j, fi in zip(np.searchsorted(cols.index, status).tolist(), status.tolist(),
                         strict=True):
            if j > start:
                self._taxel_range(cols, start, j)
                start = j
            self._on_status(icd.decode_status(*self._frame(batch, fi)))
        self._taxel_range(cols, start, len(cols))
        self._key += len(batch)

    @staticmethod
    def _frame(batch: FrameBatch, i: int) -> tuple[int, bytes, float]:
        """Frame ``i`` of ``batch``: its id, data and time."""
        return (int(batch.ids[i]), int(batch.raw[i]).to_bytes(8, "little")[: int(batch.dlc[i])],
                float(batch.t[i]))

    def push_taxels(self, cols: TaxelColumns) -> None:
        """Decoded TAXEL frames (arrival order); they are not counted in ``frames``."""
        self._taxel_range(cols, 0, len(cols))
        self._key += int(cols.index[-1]) + 1 if len(cols) else 0

    def _taxel_range(self, cols: TaxelColumns, lo: int, hi: int) -> None:
        """Frames ``lo:hi`` of ``cols``, node by node (nodes are independent): runs of
        clean samples in numpy, everything else frame by frame."""
        if hi <= lo:
            return
        nodes = cols.node[lo:hi]
        for nd in np.unique(nodes).tolist():
            idx = lo + np.flatnonzero(nodes == nd)
            self._node_frames(nd, cols, idx)

    def _node_frames(self, nd: int, cols: TaxelColumns, idx: npt.NDArray[np.intp]) -> None:
        part = cols.part[idx]
        seq = cols.seq[idx]
        t = cols.t[idx]
        keys = self._key + cols.index[idx]
        m = idx.shape[0]
        slow: tuple[list[Any], ...] | None = None
        pos = 0
        while pos < m:
            st = self._nodes.get(nd)
            if (st is None or not st.pending) and part[pos] == 0 and m - pos >= 4:
                r = self._clean_rows(st, part[pos:], seq[pos:], t[pos:])
                if r:
                    self._fast(nd, cols, idx[pos:pos + 4 * r], keys[pos:pos + 4 * r], r)
                    pos += 4 * r
                    continue
            if slow is None:
                slow = (part.tolist(), seq.tolist(), cols.a[idx].tolist(), cols.b[idx].tolist(),
                        cols.sat_a[idx].tolist(), cols.sat_b[idx].tolist(), t.tolist(),
                        keys.tolist())
            P, S, A, B, SA, SB, T, K = slow
            self._taxel(nd, P[pos], S[pos], A[pos], B[pos], SA[pos], SB[pos], T[pos], K[pos])
            pos += 1

    def _clean_rows(self, st: _Node | None, part: npt.NDArray[np.int64],
                    seq: npt.NDArray[np.int64], t: npt.NDArray[np.float64]) -> int:
        """How many leading groups of 4 frames are whole, in order, consecutive samples."""
        g = min(part.shape[0] // 4, 4096)
        P = part[:4 * g].reshape(g, 4)
        S = seq[:4 * g].reshape(g, 4)
        ok = (P == _PARTS).all(axis=1) & (S[:, :1] == S).all(axis=1)
        s0 = S[:, 0]
        ok[1:] &= (np.diff(s0) % SEQ_MOD) == 1
        head = None if st is None else st.head
        if head is not None and (int(s0[0]) - head) % SEQ_MOD != 1:
            return 0
        tt = t[:4 * g]
        last = st.last_t if st is not None and st.last_t is not None else float(tt[0])
        run_max = np.maximum.accumulate(np.concatenate([[last], tt]))[:-1]
        ok &= ~((tt - run_max) > self.gap_s).reshape(g, 4).any(axis=1)
        bad = np.flatnonzero(~ok)
        return int(bad[0]) if bad.size else g

    def _fast(self, nd: int, cols: TaxelColumns, idx: npt.NDArray[np.intp],
              keys: npt.NDArray[np.int64], r: int) -> None:
        st = self._nodes.get(nd)
        if st is None:
            st = self._nodes[nd] = _Node()
        counts = np.empty((r, CHANNELS_PER_NODE), np.int64)
        counts[:, 0::2] = cols.a[idx].reshape(r, 4)
        counts[:, 1::2] = cols.b[idx].reshape(r, 4)
        sat = np.empty((r, CHANNELS_PER_NODE), bool)
        sat[:, 0::2] = cols.sat_a[idx].reshape(r, 4)
        sat[:, 1::2] = cols.sat_b[idx].reshape(r, 4)
        T = cols.t[idx].reshape(r, 4)
        seqs = cols.seq[idx].reshape(r, 4)[:, 0]
        self._blocks.append((keys.reshape(r, 4)[:, 3].copy(), SampleArrays(
            np.full(r, nd, np.int64), seqs.copy(), T.min(axis=1), counts, sat)))
        head = int(seqs[-1])
        st.head = head
        t_max = float(T.max())
        if st.last_t is None or t_max > st.last_t:
            st.last_t = t_max
        w = self.window
        recent = set(seqs[max(0, r - w):].tolist()) | st.done
        st.done = {x for x in recent if (head - x) % SEQ_MOD < w}
        self._c.samples += r

    def _taxel(self, node: int, part: int, seq: int, a: int, b: int, sa: bool, sb: bool,
               t: float, key: int) -> None:
        st = self._nodes.get(node)
        if st is None:
            st = self._nodes[node] = _Node()
        c = self._c
        if st.last_t is not None and t - st.last_t > self.gap_s:
            c.dropped += len(st.pending)
            st.pending.clear()
            st.done.clear()
            st.head = None
        if st.last_t is None or t > st.last_t:
            st.last_t = t
        head = st.head
        if head is None:
            st.head = head = seq
        d = (seq - head) % SEQ_MOD
        if d < _HALF:
            if d:
                st.head = head = seq
                w = self.window
                if st.pending:
                    old = [s for s in st.pending if (head - s) % SEQ_MOD >= w]
                    for s in old:
                        del st.pending[s]
                    c.dropped += len(old)
                if st.done:
                    st.done = {s for s in st.done if (head - s) % SEQ_MOD < w}
        elif SEQ_MOD - d >= self.window:
            c.late += 1
            return
        p = st.pending.get(seq)
        if p is None:
            if seq in st.done:
                c.duplicates += 1
                return
            p = st.pending[seq] = [0, t, [0] * CHANNELS_PER_NODE, [False] * CHANNELS_PER_NODE]
        bit = 1 << part
        k = 2 * part
        counts = p[2]
        sat = p[3]
        if p[0] & bit:
            if counts[k] == a and counts[k + 1] == b and sat[k] == sa and sat[k + 1] == sb:
                c.duplicates += 1
                return
            c.dropped += 1  # the same part with other data: another sample with this seq
            p = st.pending[seq] = [0, t, [0] * CHANNELS_PER_NODE, [False] * CHANNELS_PER_NODE]
            counts = p[2]
            sat = p[3]
        p[0] |= bit
        if t < p[1]:
            p[1] = t
        counts[k] = a
        counts[k + 1] = b
        sat[k] = sa
        sat[k + 1] = sb
        if p[0] == _COMPLETE:
            del st.pending[seq]
            st.done.add(seq)
            c.samples += 1
            self._rows.append((key, node, seq, p[1], counts, sat))

    def flush(self) -> None:
        """End of input: every pending sample is dropped."""
        for st in self._nodes.values():
            self._c.dropped += len(st.pending)
            st.pending.clear()

    def reset_node(self, node: int) -> None:
        """Forget a node's state (its pending samples count as dropped)."""
        st = self._nodes.pop(node, None)
        if st is not None:
            self._c.dropped += len(st.pending)

    # -- output -----------------------------------------------------------------------
    def take_samples(self) -> list[Sample]:
        return list(self.take_arrays().samples())

    def take_arrays(self, *, by_node: bool = False) -> SampleArrays:
        """Completed samples since the last take, in completion (arrival) order; with
        ``by_node``, grouped by node (completion order within each), which spares the
        pipeline a permutation (the live loop: its sinks publish per finger)."""
        blocks = self._blocks
        rows = self._rows
        if not blocks:  # frame-by-frame rows only (push_batch makes them node by node)
            if not rows:
                return SampleArrays.empty()
            if len(rows) > 1:
                rows.sort(key=lambda r: r[0])  # completion order (nearly sorted: cheap)
                if by_node:
                    rows.sort(key=lambda r: r[1])  # stable: completion order within a node
            self._rows = []
            return _rows_to_arrays(rows)
        if rows:
            blocks.append((np.fromiter((r[0] for r in rows), np.int64, len(rows)),
                           _rows_to_arrays(rows)))
            self._rows = []
        self._blocks = []
        if len(blocks) == 1:
            keys, out = blocks[0]
        else:
            keys = np.concatenate([k for k, _ in blocks])
            out = concat_samples([b for _, b in blocks])
        if keys.shape[0] > 1 and not (np.diff(keys) > 0).all():
            out = out.select(np.argsort(keys, kind="stable"))
        if by_node and len(out) > 1:
            out = out.select(np.argsort(out.node, kind="stable"))
        return out

    def take_depth(self) -> list[DepthReading]:
        out, self._depth = self._depth, []
        return out

    def take_status(self) -> list[SkinStatus]:
        out, self._status = self._status, []
        return out

    def take_serials(self) -> list[SkinSerial]:
        """Skin serials completed since the last call: a node's first, or a changed one."""
        out, self._serials = self._serials, []
        return out

    @property
    def serials(self) -> dict[int, str]:
        """Each node's last complete skin serial."""
        return dict(self._ids.serials)


def _rows_to_arrays(rows: list[tuple[int, int, int, float, list[int], list[bool]]],
                    ) -> SampleArrays:
    n = len(rows)
    return SampleArrays(np.fromiter((r[1] for r in rows), np.int64, n),
                        np.fromiter((r[2] for r in rows), np.int64, n),
                        np.fromiter((r[3] for r in rows), np.float64, n),
                        np.array([r[4] for r in rows], np.int64).reshape(n, CHANNELS_PER_NODE),
                        np.array([r[5] for r in rows], bool).reshape(n, CHANNELS_PER_NODE))


def concat_samples(parts: list[SampleArrays]) -> SampleArrays:
    parts = [p for p in parts if len(p)]
    if not parts:
        return SampleArrays.empty()
    if len(parts) == 1:
        return parts[0]
    return SampleArrays(np.concatenate([p.node for p in parts]),
                        np.concatenate([p.seq for p in parts]),
                        np.concatenate([p.t for p in parts]),
                        np.concatenate([p.counts for p in parts]),
                        np.concatenate([p.saturated for p in parts]))
