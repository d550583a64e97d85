"""Reading BLF logs fast: numpy over runs of classic CAN objects, python-can for the rest.

A BLF file is a header and zlib-compressed LOG_CONTAINER objects; inside, objects follow
each other and may span containers. Classic CAN frames are CAN_MESSAGE objects of one
fixed size (48 bytes with a v1 object header), so a run of them is a ``[k, 48]`` byte
matrix: signature, sizes, types, timestamp, id, DLC and data are checked and extracted
in a few numpy operations. Any other object (error frames, CAN FD, markers, v2 headers)
is handed to python-can's public ``can.BLFReader``, wrapped in a BLF of its own (this
file's header and one uncompressed container), so the frames are those ``can.BLFReader``
yields (timestamps equal to within float rounding: python-can sums via ``Decimal``).

Frames pass a :class:`~seaskin_gateway.logs.LogCounts` (one channel, classic CAN). A
file cut short (shorter than its header says, or ending inside an object, as a dive log
whose writer was killed does) is read up to the cut and ``counts.truncated`` says
why.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .core.errors import DataError
from .core.framebatch import FrameBatch

if TYPE_CHECKING:
    from .logs import LogCounts

_BASE = struct.Struct("<4sHHLL")  # signature, header size, header version, size, type
_CONTAINER = struct.Struct("<H6xL4x")  # compression method, uncompressed size
_LOG_CONTAINER = 10
_CAN_MESSAGE = 1
_OBJ = 48  # base header 16 + v1 header 16 + CAN_MSG 16
_SIG = np.frombuffer(b"LOBJ", np.uint8)
_REMOTE = 0x80
_EXT = 0x80000000


class _Columns:
    def __init__(self) -> None:
        self.ids: list[np.ndarray] = []
        self.raw: list[np.ndarray] = []
        self.dlc: list[np.ndarray] = []
        self.t: list[np.ndarray] = []
        self.valid: list[np.ndarray] = []
        self.n = 0

    def add(self, ids: np.ndarray, raw: np.ndarray, dlc: np.ndarray, t: np.ndarray,
            valid: np.ndarray) -> None:
        self.ids.append(ids)
        self.raw.append(raw)
        self.dlc.append(dlc)
        self.t.append(t)
        self.valid.append(valid)
        self.n += ids.shape[0]

    def add_message(self, m: Any, counts: LogCounts) -> None:
        if not counts.keep_message(m):
            return
        data = bytes(m.data)
        ok = not (m.is_error_frame or m.is_remote_frame or m.is_extended_id)
        raw = np.frombuffer(data[:8].ljust(8, b"\0"), "<u8").astype(np.uint64)
        self.add(np.array([m.arbitration_id if ok else 0]), raw, np.array([len(data)]),
                 np.array([m.timestamp]), np.array([ok]))

    def take(self) -> FrameBatch:
        b = FrameBatch(np.concatenate(self.ids).astype(np.int64),
                       np.concatenate(self.raw).astype(np.uint64),
                       np.concatenate(self.dlc).astype(np.int64),
                       np.concatenate(self.t).astype(np.float64),
                       np.concatenate(self.valid).astype(bool))
        self.__init__()  # type: ignore[misc]
        return b


def _run_length(rows: np.ndarray) -> int:
    """How many leading rows are v1 CAN_MESSAGE objects of 48 bytes."""
    ok = ((rows[:, 0:4] == _SIG).all(axis=1)
          & (rows[:, 6:8].view("<u2")[:, 0] == 1)
          & (rows[:, 8:12].view("<u4")[:, 0] == _OBJ)
          & (rows[:, 12:16].view("<u4")[:, 0] == _CAN_MESSAGE))
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else int(rows.shape[0])


def _decode_run(rows: np.ndarray, start: float, out: _Columns, counts: LogCounts) -> None:
    keep = counts.keep_channels(rows[:, 32:34].view("<u2")[:, 0].astype(np.int64) - 1)
    if not keep.all():
        rows = rows[keep]
    flags = rows[:, 16:20].view("<u4")[:, 0]
    ts = rows[:, 24:32].view("<u8")[:, 0].astype(np.float64)
    t = start + ts * np.where(flags == 1, 1e-5, 1e-9)
    msg_flags = rows[:, 34]
    dlc = rows[:, 35].astype(np.int64)
    can_id = rows[:, 36:40].view("<u4")[:, 0].astype(np.int64)
    data = rows[:, 40:48].copy()
    # bytes beyond the DLC are not part of the frame (python-can cuts data to dlc)
    data[np.arange(8)[None, :] >= np.minimum(dlc, 8)[:, None]] = 0
    raw = data.view("<u8")[:, 0]
    valid = ((can_id & _EXT) == 0) & ((msg_flags & _REMOTE) == 0)
    out.add(np.where(valid, can_id & 0x1FFFFFFF, 0), raw, np.minimum(dlc, 8), t, valid)


def iter_blf_batches(path: str | Path, batch_frames: int, counts: LogCounts,
                     ) -> Iterator[FrameBatch]:
    import can

    p = Path(path)
    try:
        reader = can.BLFReader(str(p))
    except FileNotFoundError:
        raise DataError(f"{p}: log file not found") from None
    except Exception as exc:
        raise DataError(f"{p}: not a BLF log: {exc}") from None
    f = reader.file
    start = float(reader.start_timestamp)
    header_size = f.tell()
    f.seek(0)
    others = _PythonCan(f.read(header_size))
    out = _Columns()
    tail = b""
    try:
        while True:
            head = f.read(_BASE.size)
            if not head:
                break
            if len(head) < _BASE.size:
                counts.truncated = f"truncated BLF: it ends inside an object header at {f.tell()}"
                break
            sig, _, _, size, kind = _BASE.unpack(head)
            if sig != b"LOBJ":
                raise DataError(f"{p}: corrupt (no object signature at {f.tell() - 16})")
            body = f.read(size - _BASE.size)
            if len(body) < size - _BASE.size:  # the objects in what is there are read
                counts.truncated = (f"truncated BLF: it ends inside an object of {size} bytes "
                                    f"at {f.tell() - len(body) - _BASE.size}")
            f.read(size % 4)
            if kind != _LOG_CONTAINER or len(body) < _CONTAINER.size:
                continue
            method, _ = _CONTAINER.unpack_from(body)
            payload = body[_CONTAINER.size:]
            if method == 2:
                payload = zlib.decompressobj().decompress(payload)
            elif method != 0:
                continue
            data = tail + payload if tail else payload
            tail = data[_parse(others, data, start, out, counts):]
            if out.n >= batch_frames:
                yield out.take()
        size = f.tell()
        if counts.truncated:
            pass
        elif reader.file_size > size:
            counts.truncated = (f"truncated BLF: {size} bytes of the {reader.file_size} its "
                                "header names")
        elif len(tail) >= _BASE.size:
            counts.truncated = f"truncated BLF: its last object ({len(tail)} bytes) is cut"
        elif reader.object_count == 0 and out.n + counts.frames:
            counts.truncated = ("BLF not closed by its writer (its header counts no objects): "
                                "frames not yet written when it stopped are missing")
    except (zlib.error, struct.error, OSError) as exc:
        raise DataError(f"{p}: log is corrupt or truncated: {exc}") from None
    finally:
        reader.stop()
    if out.n:
        yield out.take()


def _parse(others: _PythonCan, data: bytes, start: float, out: _Columns,
           counts: LogCounts) -> int:
    """Parse whole objects of ``data`` into ``out``; returns the bytes consumed."""
    arr = np.frombuffer(data, np.uint8)
    pos = 0
    n = len(data)
    lo = -1  # start of a run of objects for python-can
    while pos + 16 <= n:
        whole = (n - pos) // _OBJ
        if whole:
            rows = arr[pos:pos + whole * _OBJ].reshape(whole, _OBJ)
            k = _run_length(rows)
            if k:
                if lo >= 0:
                    others.parse(data[lo:pos], out, counts)
                    lo = -1
                _decode_run(rows[:k], start, out, counts)
                pos += k * _OBJ
                continue
        # an object of another kind: python-can decides what it is
        at = data.find(b"LOBJ", pos, pos + 8)
        if at < 0:
            raise DataError("BLF: no object signature where one must be")
        _, _, _, size, _ = _BASE.unpack_from(data, at)
        if at + size > n:
            break  # continues in the next container
        if lo < 0:
            lo = at
        pos = at + size
    if lo >= 0:
        others.parse(data[lo:pos], out, counts)
    return pos


class _PythonCan:
    """Objects the numpy path does not decode, read by python-can's public ``BLFReader``
    from a BLF of their own: this file's header and one uncompressed container."""

    def __init__(self, header: bytes) -> None:
        self.header = header

    def parse(self, objects: bytes, out: _Columns, counts: LogCounts) -> None:
        import can

        body = _CONTAINER.pack(0, len(objects)) + objects
        size = _BASE.size + len(body)
        blob = (self.header + _BASE.pack(b"LOBJ", _BASE.size, 1, size, _LOG_CONTAINER) + body
                + bytes(size % 4))
        reader = can.BLFReader(io.BytesIO(blob))
        try:
            for m in reader:
                out.add_message(m, counts)
        finally:
            reader.stop()
