"""A dead (stuck) taxel: a channel that repeats its exact reading.

The skin's ADC reads int24 counts of 1.2 V / 2²³ (≈ 0.14 µV) while a bridge's noise is
0.1–0.8 mV: a live channel seldom repeats its count on the next sample (on simulated
grip runs and a dive, 8·10⁻⁵ of the wired taxels' readings, never twice running) and
never for long. A frozen ADC channel repeats it every sample. :class:`StuckTaxels` says, per row,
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

import math
import operator

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

_LIST_ROWS = 64  # calls of up to this many rows are compared as Python lists
MIN_SAMPLES = 3  # a run this many samples long at least (a lone repeat never sets it)
_eq = operator.eq
_EDGE_S = 1e-6  # a run within this of stuck_s long counts as stuck_s (rounded times)


class StuckTaxels:
    """Per finger, each taxel's run of identical readings (see the module docstring).

    Each row is compared with its finger's row before it (in this call, or the last
    call's last), found by one pass over the rows: a live turn's few rows as Python
    lists (no numpy call), a replay's thousands in numpy. In the usual turn no reading
    repeats and that is all; otherwise only the repeated cells (row, taxel) are walked,
    in row order, each extending its taxel's run: their number, not the rows', sets the
    cost (a live skin repeats a count about once in 10⁴ taxel-samples)."""

    def __init__(self, fingers: int, n_taxels: int, stuck_s: float) -> None:
        if not stuck_s > 0.0:
            raise ValueError(f"stuck_s must be > 0, not {stuck_s}")
        self.stuck_s = float(stuck_s)
        self._s = self.stuck_s - _EDGE_S
        self._f = fingers
        self._n = n_taxels
        self.last_v: list[list[float] | None] = [None] * fingers  # None: no sample yet
        self.last_t = [0.0] * fingers  # each finger's last sample time
        # the runs still going at each finger's last sample: (finger, taxel) → (the run's
        # first sample time, its samples); any other taxel's run is that one sample
        self.runs: dict[tuple[int, int], tuple[float, int]] = {}

    def apply(self, t: FloatArray, finger: IntArray, v: FloatArray, sat: BoolArray,
              fl: list[int] | None = None, tl: list[float] | None = None) -> BoolArray:
        """Stuck per row: ``t`` [N], ``finger`` [N], raw taxel volts ``v`` [N, n] and
        their SAT bits ``sat`` [N, n]; each finger's rows in its order of arrival
        (``fl``, ``tl``: ``finger`` and ``t`` as lists, if the caller has them)."""
        n = t.shape[0]
        if n == 0:
            return np.zeros(0, bool)
        fl = finger.tolist() if fl is None else fl
        nf = self._f
        pos: dict[int, int] = {}  # finger → its last row so far
        prev = []  # each row's previous row of its finger: nf + row, or its state row k
        for i, k in enumerate(fl):
            prev.append(pos.get(k, k - nf) + nf)
            pos[k] = i
        last_v = self.last_v
        cells: list[tuple[int, int]] = []  # (row, taxel) equal to the finger's reading before
        if n <= _LIST_ROWS:
            vl = v.tolist()
            for i, p in enumerate(prev):
                a = vl[i]
                b = vl[p - nf] if p >= nf else last_v[p]
                if b is not None and True in map(_eq, a, b):
                    cells.extend((i, j) for j, (x, y) in enumerate(zip(a, b, strict=True))
                                 if x == y)
            for k, i in pos.items():
                last_v[k] = vl[i]
        else:
            nan = [math.nan] * self._n
            before_v = np.array([nan if r is None else r for r in last_v], np.float64)
            same = v == np.concatenate([before_v.reshape(nf, self._n), v])[prev]
            if same.any():
                rows, cols = np.nonzero(same)  # row-major: each taxel's cells in row order
                cells = list(zip(rows.tolist(), cols.tolist(), strict=True))
            for k, i in pos.items():
                last_v[k] = v[i].tolist()
        tl = t.tolist() if tl is None else tl
        last_t = self.last_t
        carried_t = {k: last_t[k] for k in pos}  # the last call's, for runs carried over
        for k, i in pos.items():
            last_t[k] = tl[i]
        runs = self.runs  # those of the fingers here are taken out, and put back if going
        carried = {key: runs.pop(key) for key in [key for key in runs if key[0] in pos]
                   } if runs else {}
        if not cells:  # no reading repeated: every run is one sample
            return np.zeros(n, bool)
        out = np.zeros(n, bool)
        live: dict[tuple[int, int], tuple[float, int, int]] = {}  # run, its last row
        for i, j in cells:
            if sat[i, j]:  # a saturated sample never extends a run
                continue
            k = fl[i]
            p = prev[i] - nf  # the finger's previous row here, < 0: the last call's
            r = live.get((k, j))
            if r is not None and r[2] == p:  # the run went on at the previous row
                since, length = r[0], r[1] + 1
            elif p < 0:  # at the finger's first row: the run carried from the last call
                since, length = carried.get((k, j), (carried_t[k], 1))
                length += 1
            else:  # the previous row started it
                since, length = tl[p], 2
            live[(k, j)] = (since, length, i)
            if length >= MIN_SAMPLES and tl[i] - since >= self._s:
                out[i] = True
        for (k, j), (since, length, i) in live.items():
            if i == pos[k]:  # still going at the finger's last row
                runs[(k, j)] = (since, length)
        return out
