"""Writing frame blocks to python-can logs, chosen by suffix (.blf, .log, .asc, …).

BLF goes through :class:`FastBLFWriter`, python-can's own ``BLFWriter`` given whole
blocks: the CAN_MESSAGE objects of a block are laid out in one numpy record array
(the same bytes ``BLFWriter.on_message_received`` packs one by one: object header,
V1 header with nanosecond time, channel/flags/DLC/id/data) and handed to the
writer's container buffer, which compresses and writes as usual. Other formats go
through ``can.Logger`` one ``can.Message`` at a time. Measured here: see
docs/simulator.md (``seaskin-sim bench-log``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from seaskin_gateway.core.errors import SeaskinError

from .mcu.frames import FrameBlock

SUFFIXES = (".blf", ".log", ".asc", ".csv", ".trc")

# One BLF CAN_MESSAGE object: OBJ_HEADER_BASE "<4sHHLL", OBJ_HEADER_V1 "<LHHQ",
# CAN_MSG "<HBBL8s" (python-can's can.io.blf structs), 48 bytes, no padding.
_BLF_CAN_OBJ = np.dtype([
    ("sig", "S4"), ("header_size", "<u2"), ("header_version", "<u2"), ("obj_size", "<u4"),
    ("obj_type", "<u4"), ("flags", "<u4"), ("client", "<u2"), ("version", "<u2"),
    ("timestamp", "<u8"), ("channel", "<u2"), ("msg_flags", "u1"), ("dlc", "u1"),
    ("arb_id", "<u4"), ("data", "u1", (8,)),
])


class LogSink:
    """A log file open for frame blocks: ``write(block)`` then ``close()``."""

    def __init__(self, path: str | Path, compression_level: int = 1) -> None:
        import can

        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in SUFFIXES:
            raise SeaskinError(f"{self.path}: unknown log format {suffix!r}; use one of "
                               f"{', '.join(SUFFIXES)}")
        self.frames = 0
        self._fast: Any = None
        self._logger: Any = None
        if suffix == ".blf":
            from can.io.blf import BLFWriter

            self._fast = BLFWriter(self.path, compression_level=compression_level,
                                   max_container_size=1 << 20)
        else:
            self._logger = can.Logger(str(self.path))

    def write(self, block: FrameBlock) -> None:
        if not len(block):
            return
        if self._fast is not None:
            self._write_blf(block)
        else:
            import can

            on = self._logger.on_message_received
            for ts, fid, payload in block.iter_frames():
                on(can.Message(timestamp=ts, arbitration_id=fid, data=payload,
                               is_extended_id=False, channel=0))
        self.frames += len(block)

    def _write_blf(self, block: FrameBlock) -> None:
        from can.io.blf import CAN_MESSAGE, TIME_ONE_NANS

        w = self._fast
        if w.start_timestamp is None:
            w.start_timestamp = int(float(block.ts[0]) * 1000) / 1000
        n = len(block)
        rec = np.zeros(n, _BLF_CAN_OBJ)
        rec["sig"] = b"LOBJ"
        rec["header_size"] = 32
        rec["header_version"] = 1
        rec["obj_size"] = _BLF_CAN_OBJ.itemsize
        rec["obj_type"] = CAN_MESSAGE
        rec["flags"] = TIME_ONE_NANS
        rel = np.rint((block.ts - w.start_timestamp) * 1e9)
        rec["timestamp"] = np.maximum(rel, 0).astype(np.uint64)
        rec["channel"] = 1
        rec["dlc"] = block.dlc
        rec["arb_id"] = block.ids.astype(np.uint32)
        # payload bytes beyond the DLC are zero, as python-can pads them
        cols = np.arange(8)[None, :] < block.dlc[:, None]
        rec["data"] = np.where(cols, block.data, 0)
        w._buffer.append(rec.tobytes())
        w._buffer_size += rec.nbytes
        w.object_count += n
        w.stop_timestamp = float(block.ts[-1])
        while w._buffer_size >= w.max_container_size:
            w._flush()

    def close(self) -> None:
        if self._fast is not None:
            self._fast.stop()
        if self._logger is not None:
            self._logger.stop()
