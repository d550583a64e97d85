"""The one place that reaches into the ``mcap`` library's private writer state.

Why: ``mcap.writer.Writer.add_message`` (the public API) costs 11–30 µs a message in
Python on this project's VM; the replay writes one GripWrench message per sample at
30–60k samples/s, so the public path alone would take a third to half of the replay's
time. Here
a batch of same-size Message records is one numpy structured array written into the
writer's current chunk, with the chunk's message index and the file's statistics updated
as ``add_message`` would: 4.2 µs a message against 18.5 µs through ``add_message`` in
the same run (batches of 4,096 GripWrench records). The chunk's message index it fills
is a ``MessageIndex`` whose ``write`` packs its entries in one numpy block (the library
writes each entry's two numbers in calls of their own: 185,000 calls for a 90,000-sample
replay); the record is the same.

Pinned to :data:`SUPPORTED` (the writer's private names and record layout are those of
these versions). Outside that range, or when the private state is not there,
:func:`bulk_writer` returns None and the caller uses ``add_message``.
``tests/gateway_tests/test_mcap_bulk.py`` fails when the library changes: it checks the
version range against the installed one and that a file written in bulk reads back
(CRCs validated) exactly as the same messages written through ``add_message``.
"""

from __future__ import annotations

from importlib.metadata import version
from typing import Any

import numpy as np
from mcap.opcode import Opcode
from mcap.records import MessageIndex

SUPPORTED = ((1, 6), (1, 7))  # mcap >= 1.6, < 1.7
_PRIVATE = ("_Writer__chunk_builder", "_Writer__statistics", "_Writer__maybe_finalize_chunk")


def mcap_version() -> tuple[int, int]:
    major, minor = version("mcap").split(".")[:2]
    return int(major), int(minor)


def supported() -> bool:
    lo, hi = SUPPORTED
    return lo <= mcap_version() < hi


class BulkMessages:
    """Many same-size Message records (``size`` bytes of data each) into ``writer``."""

    def __init__(self, writer: Any, size: int) -> None:
        self.w = writer
        self.dtype = np.dtype({
            "names": ["op", "len", "ch", "seq", "log", "pub", "data"],
            "formats": ["u1", "<u8", "<u2", "<u4", "<u8", "<u8", ("u1", size)],
            "offsets": [0, 1, 9, 11, 15, 23, 31], "itemsize": 31 + size})
        self.size = size

    def add(self, channels: np.ndarray, seqs: np.ndarray, times: np.ndarray,
            payload: bytes) -> bool:
        """Write the records; False (nothing written) when there is no open chunk."""
        cb = self.w._Writer__chunk_builder
        stats = self.w._Writer__statistics
        if cb is None:
            return False
        n = channels.shape[0]
        rec = np.zeros(n, self.dtype)
        rec["op"] = 0x05  # MCAP Message
        rec["len"] = self.dtype.itemsize - 9
        rec["ch"] = channels
        rec["seq"] = seqs
        rec["log"] = times
        rec["pub"] = times
        rec["data"] = np.frombuffer(payload, np.uint8).reshape(n, self.size)
        start = cb.record_writer.count
        offsets = start + np.arange(n, dtype=np.int64) * self.dtype.itemsize
        t_min, t_max = int(times.min()), int(times.max())
        for ch in np.unique(channels).tolist():
            sel = channels == ch
            k = _packed_index(cb, ch).extend(times[sel], offsets[sel])
            stats.channel_message_counts[ch] += k
        _span(cb, "num_messages", t_min, t_max, n)
        _span(stats, "message_count", t_min, t_max, n)
        cb.record_writer._buffer.write(rec.tobytes())
        self.w._Writer__maybe_finalize_chunk()
        return True


class _PackedIndex(MessageIndex):
    """A chunk's ``MessageIndex`` whose ``write`` packs its entries in one numpy block
    (the library's writes each entry's two numbers in calls of their own: 2 of every 3
    of the replay's calls into mcap); the record written is the same."""

    def extend(self, times: np.ndarray, offsets: np.ndarray) -> int:
        self.records.extend(zip(times.tolist(), offsets.tolist(), strict=True))
        return int(times.shape[0])

    def write(self, stream: Any) -> None:
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 16)
        stream.write(np.asarray(self.records, "<u8").reshape(-1).tobytes())
        stream.finish_record()


def _packed_index(cb: Any, channel: int) -> _PackedIndex:
    """The chunk's message index of ``channel`` as a packed one (holding the entries
    ``add_message`` gave it, if any)."""
    idx = cb.message_indices.get(channel)
    if not isinstance(idx, _PackedIndex):
        idx = cb.message_indices[channel] = _PackedIndex(
            channel_id=channel, records=[] if idx is None else idx.records)
    return idx


def _span(record: Any, count: str, t_min: int, t_max: int, n: int) -> None:
    """Widen a chunk's or the file's message time span and count as add_message does."""
    if getattr(record, count) == 0:
        record.message_start_time = t_min
    else:
        record.message_start_time = min(record.message_start_time, t_min)
    record.message_end_time = max(record.message_end_time, t_max)
    setattr(record, count, getattr(record, count) + n)


def bulk_writer(writer: Any, size: int) -> BulkMessages | None:
    """A :class:`BulkMessages` for ``writer``, or None where this mcap is not supported."""
    if not supported() or not all(hasattr(writer, a) for a in _PRIVATE):
        return None
    return BulkMessages(writer, size)
