"""An alarm that holds: a per-sample decision turned into a flag an operator can read.

The out-of-distribution score is decided sample by sample, and where a grasp sits near
the card's limit the decision flips with the sample's noise: on a simulated grip run
the flag turned on 40–180 times a finger in 100 s, most runs 1–2 samples long, a flicker
at the sample rate rather than a warning. Alarm practice (on- and off-delays, ISA-18.2)
asks for a flag that says one thing for a while. :class:`WindowedFlag` decides from the
finger's raw decisions over the last ``window_s`` seconds (the window ``(t − window_s,
t]``, its own samples counted), a majority vote with a band about one half:

* **on** once more than 55 % of the window's samples are raw hits and those samples
  span at least half the window: a lone hit, or a few scattered ones, never sets it, nor
  a first hit after a silence or at the start; a sustained condition sets it within a
  little over half a window;
* **off** once at most 45 % of them are: a condition that ends clears it a little less
  than half a window later;
* between the two it keeps its state, so a decision flipping with each sample's noise
  about one half does not flip the flag with it.

The flag so covers about the samples the raw decision flags (a grip run's flagged
samples −8 … +9 % a finger), as runs instead of flicker.

Samples exactly ``window_s`` old (to a microsecond) are out of the window, so a steady
rate counts the same number in every window despite rounding. The state per finger (the
window's tail and the flag) is carried across calls and the window is in the samples'
own times, so the output does not depend on how the stream is cut into calls.
``window_s`` 0 passes the raw decisions through.
"""

from __future__ import annotations

from bisect import bisect_left

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

ON_SHARE = 0.55  # more than this share of the window's samples raw hits: on
OFF_SHARE = 0.45  # at most this share: off
SPAN = 0.5  # on only once the window's samples span this share of its time
_EDGE_S = 1e-6  # samples this close to window_s old are out of the window


class WindowedFlag:
    """Per-finger hold of a raw per-sample flag over a time window (see module doc).

    Each finger's window tail is kept as plain lists (its times and raw hits) with the
    count of hits in it: while a finger is off and neither its tail nor its new rows
    hold a hit, its rows are off and only its tail moves on, row by row (the live loop's
    common case, a few rows a turn: no numpy call a finger); otherwise the finger's rows
    are decided over its tail in numpy."""

    def __init__(self, fingers: int, window_s: float) -> None:
        if window_s < 0.0:
            raise ValueError(f"window_s must be >= 0, not {window_s}")
        self.window_s = float(window_s)
        self._w = self.window_s - _EDGE_S
        self._tail_t: list[list[float]] = [[] for _ in range(fingers)]
        self._tail_hit: list[list[bool]] = [[] for _ in range(fingers)]
        self._hits = [0] * fingers  # raw hits in each finger's tail
        self.on = [False] * fingers

    def reset(self, finger: int) -> None:
        self._tail_t[finger] = []
        self._tail_hit[finger] = []
        self._hits[finger] = 0
        self.on[finger] = False

    def apply(self, t: FloatArray, finger: npt.NDArray[np.int64], raw: BoolArray,
              ) -> BoolArray:
        """The held flag per row; rows of each finger in time order."""
        if self.window_s == 0.0 or len(raw) == 0:
            return raw
        fl = np.asarray(finger).tolist()
        tl = np.asarray(t, np.float64).tolist()
        rl = np.asarray(raw, bool).tolist()
        rows: dict[int, list[int]] = {}
        for i, k in enumerate(fl):
            rows.setdefault(k, []).append(i)
        out = [False] * len(fl)
        for k, ix in rows.items():
            tk = [tl[i] for i in ix]
            hk = [rl[i] for i in ix]
            if self.on[k] or self._hits[k] or True in hk:
                for i, x in zip(ix, self._finger(k, tk, hk).tolist(), strict=True):
                    out[i] = x
            else:  # off, and no hit in any window to set it: the tail moves on
                tail_t, tail_hit = self._tail_t[k], self._tail_hit[k]
                tail_t += tk
                tail_hit += hk
                keep = bisect_left(tail_t, tail_t[-1] - self._w)
                if keep:
                    del tail_t[:keep], tail_hit[:keep]
        return np.array(out, bool)

    def _finger(self, k: int, tl: list[float], rl: list[bool]) -> BoolArray:
        m = len(self._tail_t[k])
        tt = np.array(self._tail_t[k] + tl, np.float64)
        hh = np.array(self._tail_hit[k] + rl, bool)
        t = tt[m:]
        w = self._w
        keep = int(np.searchsorted(tt, tt[-1] - w))
        self._tail_t[k], self._tail_hit[k] = tt[keep:].tolist(), hh[keep:].tolist()
        self._hits[k] = int(np.count_nonzero(hh[keep:]))
        if not self.on[k] and not hh.any():
            return np.zeros(len(t), bool)  # off, and no hit in any window to set it
        cum = np.concatenate([[0], np.cumsum(hh)])
        lo = np.searchsorted(tt, t - w)  # each new row's window: tt[lo:idx]
        idx = np.arange(m + 1, m + len(t) + 1)
        hits = cum[idx] - cum[lo]
        n = idx - lo
        full = t - tt[lo] >= SPAN * self.window_s
        ev = np.where(full & (hits > ON_SHARE * n), 1, np.where(hits <= OFF_SHARE * n, -1, 0))
        last = np.maximum.accumulate(np.where(ev != 0, np.arange(len(ev)), -1))
        flag = np.where(last >= 0, ev[np.maximum(last, 0)] > 0, self.on[k])
        self.on[k] = bool(flag[-1])
        return np.asarray(flag)
