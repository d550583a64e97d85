"""A dead (stuck) taxel: a channel that repeats its exact reading.

The skin's ADC reads int24 counts of 1.2 V / 2²³ (≈ 0.14 µV) while a bridge's noise is
0.1–0.8 mV: a live channel almost never repeats its count on the next sample (a chance
of about 2·10⁻⁴ at the least noise), let alone many samples in a row. A frozen ADC
channel or a dead bridge repeats it every sample. :class:`StuckTaxels` says, per row,
whether some taxel of the row's finger has read the exact same value (raw volts, as
decoded; not baseline-subtracted) for at least ``stuck_s`` seconds, over at least
:data:`MIN_SAMPLES` samples: the run's first sample to this one, in the finger's own
times. The first change clears it.

* A saturated sample (its SAT bit) never extends a run: a channel pinned at full scale
  is the ``saturated`` flag's, not this one's.
* Only the taxels wired to the finger are given (its skin's channels; spare channels
  may read anything).
* The assembler holds no value for a missing frame (an incomplete sample is dropped,
  core/assemble.py), so a drop is a gap between two live readings, which differ; a
  duplicate frame is ignored there; a reordered sample is another live reading. A lone
  repeat (a sample retransmitted after a silence: one repeat ``gap_s`` later) is one
  repeat, short of :data:`MIN_SAMPLES`.

State per finger (each taxel's last value, its run's start time and length) is carried
across calls and the runs are in the samples' own times, so the output is the same
however the stream is cut into calls.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

MIN_SAMPLES = 3  # a run this many samples long at least (a lone repeat never sets it)
_EDGE_S = 1e-6  # a run within this of stuck_s long counts as stuck_s (rounded times)


class StuckTaxels:
    """Per finger, each taxel's run of identical readings (see the module docstring)."""

    def __init__(self, fingers: int, n_taxels: int, stuck_s: float) -> None:
        if not stuck_s > 0.0:
            raise ValueError(f"stuck_s must be > 0, not {stuck_s}")
        self.stuck_s = float(stuck_s)
        self._s = self.stuck_s - _EDGE_S
        self.last_v = np.full((fingers, n_taxels), np.nan)  # NaN: no sample yet
        self.since = np.zeros((fingers, n_taxels))  # the current run's first sample time
        self.length = np.zeros((fingers, n_taxels), np.int64)  # its samples

    def apply(self, t: FloatArray, finger: IntArray, v: FloatArray, sat: BoolArray,
              ) -> BoolArray:
        """Stuck per row: ``t`` [N], ``finger`` [N], raw taxel volts ``v`` [N, n] and
        their SAT bits ``sat`` [N, n]; each finger's rows in its order of arrival."""
        n = t.shape[0]
        if n == 0:
            return np.zeros(0, bool)
        if n > 1 and (finger[1:] < finger[:-1]).any():  # rows grouped by finger
            order = np.argsort(finger, kind="stable")
            out = np.empty(n, bool)
            out[order] = self._grouped(t[order], finger[order], v[order], sat[order])
            return out
        return self._grouped(t, finger, v, sat)

    def _grouped(self, t: FloatArray, f: IntArray, v: FloatArray, sat: BoolArray,
                 ) -> BoolArray:
        n = t.shape[0]
        first = np.empty(n, bool)  # a finger's first row in this call
        first[0] = True
        np.not_equal(f[1:], f[:-1], out=first[1:])
        last = np.empty(n, bool)
        last[-1] = True
        last[:-1] = first[1:]
        prev = np.empty_like(v)
        prev[1:] = v[:-1]
        fr = np.flatnonzero(first)
        kf = f[fr]
        prev[fr] = self.last_v[kf]
        same = (v == prev) & ~sat  # NaN (no sample yet) is never the same
        kl = f[last]
        if not same.any():  # every taxel changed (the usual case): each run is one sample
            self.last_v[kl] = v[last]
            self.since[kl] = t[last, None]
            self.length[kl] = 1
            return np.zeros(n, bool)
        m = v.shape[1]
        rows = np.arange(n)
        # each row's run: its first row in this call (``idx``), that row's start time and
        # the samples before it (carried from the finger's state at its first row)
        start_t = np.repeat(t[:, None], m, axis=1)
        base = np.zeros((n, m), np.int64)
        carry = same[fr]
        start_t[fr] = np.where(carry, self.since[kf], start_t[fr])
        base[fr] = np.where(carry, self.length[kf], 0)
        marker = ~same
        marker[fr] = True
        idx = np.where(marker, rows[:, None], 0)
        np.maximum.accumulate(idx, axis=0, out=idx)
        since = np.take_along_axis(start_t, idx, axis=0)
        length = rows[:, None] - idx + 1 + np.take_along_axis(base, idx, axis=0)
        hit = ((t[:, None] - since >= self._s) & (length >= MIN_SAMPLES)).any(axis=1)
        self.last_v[kl] = v[last]
        self.since[kl] = since[last]
        self.length[kl] = length[last]
        return np.asarray(hit)
