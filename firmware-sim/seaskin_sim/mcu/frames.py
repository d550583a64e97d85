"""A block of CAN frames as arrays: the simulator's unit of work between stages.

Millions of frames never become Python objects until they must (a bus send, a text
log); faults and the fast BLF writer work on the arrays.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

MAX_DLC = 8


@dataclass(frozen=True)
class FrameBlock:
    """N frames: bus timestamps (s), 11-bit ids, payload bytes (N, 8) and DLCs."""

    ts: npt.NDArray[np.float64]
    ids: npt.NDArray[np.int64]
    data: npt.NDArray[np.uint8]
    dlc: npt.NDArray[np.uint8]

    def __len__(self) -> int:
        return int(self.ts.shape[0])

    @staticmethod
    def empty() -> FrameBlock:
        return FrameBlock(np.zeros(0), np.zeros(0, np.int64), np.zeros((0, MAX_DLC), np.uint8),
                          np.zeros(0, np.uint8))

    @staticmethod
    def of(frames: Sequence[tuple[float, int, bytes]]) -> FrameBlock:
        """From (timestamp, id, payload) tuples (low-rate frames: status, depth)."""
        if not frames:
            return FrameBlock.empty()
        data = np.zeros((len(frames), MAX_DLC), np.uint8)
        dlc = np.zeros(len(frames), np.uint8)
        for i, (_, _, payload) in enumerate(frames):
            data[i, :len(payload)] = np.frombuffer(payload, np.uint8)
            dlc[i] = len(payload)
        return FrameBlock(np.asarray([f[0] for f in frames], np.float64),
                          np.asarray([f[1] for f in frames], np.int64), data, dlc)

    @staticmethod
    def concat(blocks: Sequence[FrameBlock]) -> FrameBlock:
        blocks = [b for b in blocks if len(b)]
        if not blocks:
            return FrameBlock.empty()
        if len(blocks) == 1:
            return blocks[0]
        return FrameBlock(np.concatenate([b.ts for b in blocks]),
                          np.concatenate([b.ids for b in blocks]),
                          np.concatenate([b.data for b in blocks]),
                          np.concatenate([b.dlc for b in blocks]))

    def take(self, index: npt.ArrayLike | slice) -> FrameBlock:
        i = index if isinstance(index, slice) else np.asarray(index)
        return FrameBlock(self.ts[i], self.ids[i], self.data[i], self.dlc[i])

    def sorted(self) -> FrameBlock:
        """By timestamp; frames with equal timestamps keep their order."""
        return self.take(np.argsort(self.ts, kind="stable"))

    def split_at(self, t: float) -> tuple[FrameBlock, FrameBlock]:
        """Frames before ``t`` and from ``t`` on (the block must be sorted)."""
        k = int(np.searchsorted(self.ts, t, side="left"))
        return self.take(slice(0, k)), self.take(slice(k, None))

    def payload(self, i: int) -> bytes:
        return bytes(self.data[i, : int(self.dlc[i])])

    def iter_frames(self) -> Iterator[tuple[float, int, bytes]]:
        ts, ids, dlc = self.ts.tolist(), self.ids.tolist(), self.dlc.tolist()
        rows = self.data.tobytes()
        for i in range(len(ts)):
            yield ts[i], ids[i], rows[i * MAX_DLC: i * MAX_DLC + dlc[i]]
