"""Per-finger baseline V₀ (eq. 4.11: Ṽ = V − V₀) that stays true through a dive.

What moves an unloaded taxel's voltage during a dive (§3.4): the skin's temperature
following the water (minutes), its equilibration after pressure changes (10 s to 40 min,
§3.4.2), and, after every grasp, the elastomer's creep recovery (a few % of the load,
seconds). The baseline models all three, so that neither a grasp nor the time it takes
can leave a residual that reads as load:

* **Auto-tare.** The first samples with t < t_first + ``tare_s`` form the tare window. If
  every taxel's standard deviation over it is ≤ ``still_v`` the skin is taken as
  unloaded: the level is the window's mean and σ (per taxel) its standard deviation,
  which sets the contact thresholds. Otherwise the older half of the window is dropped
  and collection goes on. Until then samples carry ``baseline_unsettled`` and V₀ is the
  window's first sample.
* **Drift: a level and a slope.** V₀(t) = level + slope · (t − t_level) per taxel, a
  local linear trend updated (Brown's double exponential smoothing, time constant
  ``drift_tau_s``; ``transient_tau_s`` within ``settle_s`` of a pressure step, see
  :mod:`.depth`) from every block of ``chunk`` samples that is wholly free (not in
  contact, not within ``release_s`` after it). A ramp is tracked without lag, and while
  a finger is held V₀ goes on along the slope instead of standing still: the thermal
  and pressure drift that continues during a grasp is not read as load.
* **Creep recovery.** Two first-order lags (fractions ``creep_fast``/``creep_slow``,
  time constants ``creep_fast_tau_s``/``creep_slow_tau_s``: a Prony series of the
  elastomer) follow the load, updated per block; out of contact their decaying sum is
  added to V₀ (clipped per taxel to between 0 and V − V₀: it can explain a load away,
  never add one, so a skin that creeps less than modelled reads no negative load), so
  the seconds of recovery after a release are neither force nor contact, and drift
  tracking resumes ``release_s`` after the release. In contact, what the earlier loads'
  recovery still adds (the lags as of the last block free of contact, decaying) is
  removed as well: a regrasp soon after a release reads the new load, not the new load
  plus the last one's tail (on a testbed's 0.6 s between loads that tail is 1–2 % of
  the last load).
* **Contact** is decided by :class:`seaskin_gateway.core.contact.ContactDetector` on the
  load signal (V − V₀ out of contact, creep recovery removed).
* **Tare on command** (:meth:`Baseline.tare`) sets the level to the mean of the last
  ``tare_s`` of free samples; it is refused while in contact, with the reason.
* **A drifting taxel** (:class:`DriftCheck`): the level at the last tare (auto or on
  command) is kept (``tare_v``, with ``tare_after``: the finger's rows after that time
  are measured from it), so a caller can test each row's drift baseline (``drift_v``:
  level and slope, without the creep recovery, which is load) − V₀ at tare against the
  skin's common patterns (:func:`baseline_inconsistency`).

Every quantity is a function of the sample sequence only: blocks are counted per finger
from the auto-tare on (the grid carries across calls), V₀, the creep sum and the contact
state are evaluated per sample, and a block's update uses its own rows. How the stream
is cut into calls does not change any output bit.

All fingers of a pipeline are one :class:`Baselines` (state stacked [finger, taxel]): a
call takes every finger's rows in their input order and computes them together, cut
only where some finger's auto-tare decides or its block completes. :class:`Baseline` is
one finger of it (alone, for the host tools and tests: ``Baseline(n).update(t, v)``).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .contact import ContactDetector, load_ratio, thresholds
from .errors import ModelError
from .gateway_config import BaselineConfig

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]
_LAG_ZERO_V = 1e-7  # creep lags below this (a tenth of an ADC count) are zero


@dataclass(frozen=True)
class BaselineOut:
    taxel_v: FloatArray  # [N, n] Ṽ = V − V₀ (in contact: V − drift baseline)
    baseline_v: FloatArray  # [N, n] the V₀ used
    contact: BoolArray  # [N]
    unsettled: BoolArray  # [N] no settled baseline yet, or in a pressure transient
    ratio: FloatArray  # [N] load ratio (0 while settling)
    drift_v: FloatArray  # [N, n] the drift baseline alone (level + slope, no creep)


@dataclass(frozen=True)
class TareResult:
    applied: bool
    reason: str
    baseline_v: tuple[float, ...] = ()


class Baselines:
    """The baselines of ``fingers`` fingers with ``n_taxels`` taxels each."""

    def __init__(self, n_taxels: int, cfg: BaselineConfig | None = None,
                 fingers: int = 1) -> None:
        self.cfg = c = cfg if cfg is not None else BaselineConfig()
        self.n, self.fingers = n_taxels, fingers
        self.settled = [False] * fingers
        self.level = np.zeros((fingers, n_taxels))
        self.slope = np.zeros((fingers, n_taxels))
        self.t_level = np.zeros(fingers)
        self.sigma = np.zeros((fingers, n_taxels))
        self.theta = thresholds(self.sigma, c.contact_on_v, c.contact_sigma)
        self.detector = ContactDetector(c.contact_off_ratio, c.contact_release_ratio,
                                        c.creep_slow_tau_s, c.release_s, fingers)
        self._fracs = np.array([c.creep_fast, c.creep_slow])
        self._taus = np.array([c.creep_fast_tau_s, c.creep_slow_tau_s])
        self._lag = np.zeros((fingers, 2, n_taxels))  # creep lag states (V) at _t_lag
        self._lag_zero = [True] * fingers
        self._t_lag = [0.0] * fingers
        # the lags as of the last block without contact (what earlier loads' recovery
        # adds during a contact), at _t_mem
        self._mem = np.zeros((fingers, 2, n_taxels))
        self._mem_zero = [True] * fingers
        self._t_mem = [0.0] * fingers
        self.ratio = [0.0] * fingers
        self.last_t: list[float | None] = [None] * fingers
        self.tares = [0] * fingers
        # the level at the last tare, and the time after which rows are measured from it
        self.tare_v = np.zeros((fingers, n_taxels))
        self.tare_after = [math.inf] * fingers
        self._buf: list[list[FloatArray]] = [[] for _ in range(fingers)]  # auto-tare window
        self._buf_t: list[list[FloatArray]] = [[] for _ in range(fingers)]
        # rows of each finger's current block: t, V − drift, V − creep, held, transient,
        # contact (the first _pend_n[k] of finger k)
        m = c.chunk
        self._pt = np.zeros((fingers, m))
        self._pd = np.zeros((fingers, m, n_taxels))
        self._pw = np.zeros((fingers, m, n_taxels))
        self._pheld = np.zeros((fingers, m), bool)
        self._ptr = np.zeros((fingers, m), bool)
        self._pcontact = np.zeros((fingers, m), bool)
        self._pend_n = [0] * fingers
        self._recent: list[deque[tuple[FloatArray, FloatArray]]] = [
            deque() for _ in range(fingers)]  # free (t, V − creep) per finger

    def finger(self, k: int) -> Baseline:
        return Baseline(self.n, self.cfg, stack=self, k=k)

    # -- work -------------------------------------------------------------------------
    def update(self, t: FloatArray, v: FloatArray, fi: IntArray | None = None,
               transient: BoolArray | None = None) -> BaselineOut:
        """Taxel volts ``v`` [N, n] at times ``t`` [N] of fingers ``fi`` [N] (None: all
        finger 0), each finger's rows in time order. ``transient``: within a pressure
        transient."""
        n = t.shape[0]
        fi = np.zeros(n, np.intp) if fi is None else fi
        tr = transient if transient is not None else np.zeros(n, bool)
        v = np.ascontiguousarray(v, dtype=np.float64)  # row order: sums run the same way
        fl, tl = fi.tolist(), t.tolist()
        parts: list[tuple[slice | IntArray, BaselineOut]] = []
        single = n > 0 and fl.count(fl[0]) == n
        i = 0
        while i < n:
            j, pos, event = self._plan(fl, tl, i, single)
            if j > i:
                self._pass(t, v, fi, tr, fl, tl, i, j, pos, parts)
            if event is not None:
                kind, k = event
                if kind == "block":
                    self._block(k)
                else:
                    self._decide(k)
            i = j
        if len(parts) == 1 and isinstance(parts[0][0], slice) and parts[0][0] == slice(0, n):
            return parts[0][1]
        out = BaselineOut(np.empty((n, self.n)), np.empty((n, self.n)), np.empty(n, bool),
                          np.empty(n, bool), np.empty(n), np.empty((n, self.n)))
        for rows, o in parts:
            for name in _FIELDS:
                getattr(out, name)[rows] = getattr(o, name)
        return out

    def _plan(self, fl: list[int], tl: list[float], i: int, single: bool,
              ) -> tuple[int, list[int], tuple[str, int] | None]:
        """The pass from row ``i``: its end, the block position of each of its settled
        fingers' rows, and the event that ends it (a block completes: its last row is
        in the pass; an auto-tare decides: its row starts the next pass). ``single``:
        every row is one finger's."""
        settled, cnt, chunk = self.settled, list(self._pend_n), self.cfg.chunk
        k = fl[i]
        if settled[k] and single:  # one settled finger: up to its block's end
            j = min(len(fl), i + chunk - cnt[k])
            return j, list(range(cnt[k], cnt[k] + j - i)), (
                ("block", k) if cnt[k] + j - i == chunk else None)
        thr: dict[int, float] = {}
        pos: list[int] = []
        for r in range(i, len(fl)):
            k = fl[r]
            if settled[k]:
                pos.append(cnt[k])
                cnt[k] += 1
                if cnt[k] == chunk:
                    return r + 1, pos, ("block", k)
                continue
            th = thr.get(k)
            if th is None:
                bt = self._buf_t[k]
                th = thr[k] = (float(bt[0][0]) if bt else tl[r]) + self.cfg.tare_s
            if tl[r] >= th:
                return r, pos, ("settle", k)
        return len(fl), pos, None

    def _pass(self, t: FloatArray, v: FloatArray, fi: IntArray, tr: BoolArray,
              fl: list[int], tl: list[float], i: int, j: int, pos: list[int],
              parts: list[tuple[slice | IntArray, BaselineOut]]) -> None:
        """Rows i..j: no finger's state changes within them."""
        settled = self.settled
        ks = set(fl[i:j])
        waiting = [k for k in ks if not settled[k]]
        if not waiting:
            rows: slice | IntArray = slice(i, j)
            parts.append((rows, self._settled(t[i:j], v[i:j], fi[i:j], tr[i:j],
                                              fl[i:j], tl[i:j], pos)))
            return
        for k in waiting:
            rk = np.flatnonzero(fi[i:j] == k) + i
            parts.append((rk, self._settling(k, t[rk], v[rk])))
        if len(waiting) < len(ks):
            sub = [r for r in range(i, j) if settled[fl[r]]]
            rs = np.asarray(sub, dtype=np.intp)
            parts.append((rs, self._settled(t[rs], v[rs], fi[rs], tr[rs],
                                            [fl[r] for r in sub], [tl[r] for r in sub], pos)))

    def _settling(self, k: int, t: FloatArray, v: FloatArray) -> BaselineOut:
        """Rows of finger ``k`` into its auto-tare window (V₀: the window's first)."""
        self._buf[k].append(v)
        self._buf_t[k].append(t)
        m = t.shape[0]
        prov = self._buf[k][0][0]
        self.last_t[k] = float(t[-1])
        v0 = np.broadcast_to(prov, (m, self.n)).copy()
        return BaselineOut(v - prov, v0, np.zeros(m, bool), np.ones(m, bool), np.zeros(m), v0)

    def _decide(self, k: int) -> None:
        """Finger ``k``'s auto-tare window is complete: settle, or keep its newer half."""
        window = np.concatenate(self._buf[k])
        wt = np.concatenate(self._buf_t[k])
        sd = window.std(axis=0)
        if float(sd.max()) <= self.cfg.still_v:
            self.settled[k] = True
            self.level[k] = window.mean(axis=0)
            self.t_level[k] = float(wt.mean())
            self._t_lag[k] = float(wt[-1])
            self.sigma[k] = sd
            self.theta[k] = thresholds(sd, self.cfg.contact_on_v, self.cfg.contact_sigma)
            self._buf[k], self._buf_t[k] = [], []
            self.tare_v[k] = self.level[k]
            self.tare_after[k] = float(wt[-1])
        else:  # not still: keep the newer half and go on collecting
            half = wt.shape[0] // 2
            self._buf[k], self._buf_t[k] = [window[half:]], [wt[half:]]

    def _creep(self, fl: list[int], tl: list[float], fi: IntArray) -> FloatArray | None:
        """The creep lags' decaying sum at the rows' times ([N] → [N, n]); None when
        every row's finger has zero lags (no load for many time constants)."""
        zero = self._lag_zero
        if all(zero[k] for k in set(fl)):
            return None
        # math.exp per sample and term by term: numpy's SIMD exp and a matmul would make
        # a row's bits depend on where it falls in the array
        t0, exp = self._t_lag, math.exp
        (a1, a2), (tau1, tau2) = self._fracs.tolist(), self._taus.tolist()
        g = np.array([(0.0, 0.0) if zero[k] else
                      (a1 * exp((t0[k] - x) / tau1), a2 * exp((t0[k] - x) / tau2))
                      for k, x in zip(fl, tl, strict=True)])
        lag = self._lag[fi]
        return np.asarray(g[:, 0:1] * lag[:, 0] + g[:, 1:2] * lag[:, 1])

    def _memory(self, fl: list[int], tl: list[float], fi: IntArray,
                contact: BoolArray) -> FloatArray | None:
        """In contact rows, the earlier loads' recovery still decaying ([N, n], 0 out of
        contact); None when no contact row has any."""
        zero = self._mem_zero
        if not any(c and not zero[k] for k, c in zip(fl, contact.tolist(), strict=True)):
            return None
        t0, exp = self._t_mem, math.exp  # per sample, as in _creep
        (a1, a2), (tau1, tau2) = self._fracs.tolist(), self._taus.tolist()
        g = np.array([(a1 * exp((t0[k] - x) / tau1), a2 * exp((t0[k] - x) / tau2))
                      if c and not zero[k] else (0.0, 0.0)
                      for k, x, c in zip(fl, tl, contact.tolist(), strict=True)])
        mem = self._mem[fi]
        return np.asarray(g[:, 0:1] * mem[:, 0] + g[:, 1:2] * mem[:, 1])

    def _settled(self, t: FloatArray, v: FloatArray, fi: IntArray, tr: BoolArray,
                 fl: list[int], tl: list[float], pos: list[int]) -> BaselineOut:
        """Rows of settled fingers: V₀ and the creep lags as of each finger's last block."""
        one = fl[0] if fl.count(fl[0]) == len(fl) else None
        if one is not None:
            drift = (t - self.t_level[one])[:, None] * self.slope[one]
            drift += self.level[one]
            theta = self.theta[one]
        else:
            drift = (t - self.t_level[fi])[:, None] * self.slope[fi]
            drift += self.level[fi]
            theta = self.theta[fi]
        d = v - drift
        creep = self._creep(fl, tl, fi)
        # the recovery explains load away, never adds any: clipped into [0, d] per taxel
        e = d if creep is None else d - np.minimum(np.maximum(creep, np.minimum(d, 0.0)),
                                                   np.maximum(d, 0.0))
        ratio = load_ratio(e, theta)
        rl = ratio.tolist()
        contact, held, any_on = self.detector.run(tl, rl, fl)
        if any_on:
            mem = self._memory(fl, tl, fi, contact)
            dc = d if mem is None else d - np.minimum(np.maximum(mem, np.minimum(d, 0.0)),
                                                      np.maximum(d, 0.0))
            taxel_v = np.where(contact[:, None], dc, e)
        else:
            taxel_v = e
        w = drift + e  # V − creep recovery: the unloaded skin, were it unloaded
        pend, last_t, last_r = self._pend_n, self.last_t, self.ratio
        if one is not None:  # consecutive places in its block
            p: slice | IntArray = slice(pos[0], pos[0] + len(fl))
            k_: int | IntArray = one
            pend[one] += len(fl)
            last_t[one], last_r[one] = tl[-1], rl[-1]
        else:
            p, k_ = np.asarray(pos, dtype=np.intp), fi
            for k, x, r in zip(fl, tl, rl, strict=True):
                pend[k] += 1
                last_t[k], last_r[k] = x, r
        self._pt[k_, p] = t
        self._pd[k_, p] = d
        self._pw[k_, p] = w
        self._pheld[k_, p] = held
        self._ptr[k_, p] = tr
        self._pcontact[k_, p] = contact
        return BaselineOut(taxel_v, v - taxel_v, contact, tr, ratio, drift)

    def _block(self, k: int) -> None:
        """Finger ``k``'s block is complete: its creep lags follow its load, and V₀ its
        free rows."""
        t, d, w = self._pt[k], self._pd[k], self._pw[k]
        free, tr, contact = ~self._pheld[k], self._ptr[k], self._pcontact[k]
        self._pend_n[k] = 0
        self._remember(k, t[free], w[free])
        # creep: d = c·u + Σ aⱼ·lagⱼ(u), solved for this block's u at its last time; a
        # block without contact carries no load (u = 0), and lags decay to exactly zero
        t_end = float(t[-1])
        g = np.exp((self._t_lag[k] - t_end) / self._taus)
        if contact.any():
            c = 1.0 - float(self._fracs.sum())
            u = (d.mean(axis=0) - (self._fracs * g) @ self._lag[k]) / (
                c + float((self._fracs * (1.0 - g)).sum()))
            self._lag[k] = self._lag[k] * g[:, None] + (1.0 - g)[:, None] * u[None, :]
            self._lag_zero[k] = False
        elif not self._lag_zero[k]:
            self._lag[k] = self._lag[k] * g[:, None]
            self._lag_zero[k] = float(np.abs(self._lag[k]).max()) < _LAG_ZERO_V
            if self._lag_zero[k]:
                self._lag[k] = 0.0
        self._t_lag[k] = t_end
        if not contact.any():  # what a contact starting after this block inherits
            self._mem[k] = self._lag[k]
            self._mem_zero[k] = self._lag_zero[k]
            self._t_mem[k] = t_end
        if not free.all():
            return  # held: V₀ goes on along its slope
        tm = float(t.mean())
        dt = tm - float(self.t_level[k])
        if dt <= 0.0:
            return
        tau = self.cfg.transient_tau_s if bool(tr.any()) else self.cfg.drift_tau_s
        # the level's gain grows with the time since its last update (after a hold it
        # takes what is there); the slope's is one block's, so what a hold left behind
        # is not read as a rate
        step = min(dt, float(t[-1] - t[0]) * len(t) / max(1, len(t) - 1))
        th, th_step = math.exp(-dt / tau), math.exp(-step / tau)
        pred = self.level[k] + self.slope[k] * dt
        innov = w.mean(axis=0) - pred
        self.level[k] = pred + (1.0 - th * th) * innov
        self.slope[k] = self.slope[k] + ((1.0 - th_step) ** 2 / step) * innov
        self.t_level[k] = tm

    def _remember(self, k: int, t: FloatArray, w: FloatArray) -> None:
        """A block's free rows, for tare (blocks older than ``tare_s`` are dropped)."""
        recent = self._recent[k]
        recent.append((t, w))
        lt = self.last_t[k]
        newest = lt if lt is not None else -math.inf
        while recent and (not recent[0][0].shape[0] or float(
                recent[0][0][-1]) < newest - self.cfg.tare_s):
            recent.popleft()

    # -- commands ---------------------------------------------------------------------
    def tare(self, k: int = 0) -> TareResult:
        """Re-zero finger ``k`` now from its last ``tare_s`` of free samples; refused in
        contact."""
        if self.detector.on[k]:
            return TareResult(False, f"in contact (load ratio {self.ratio[k]:.1f} ≥ 1 on the "
                                     "contact detector): unload the finger and tare again")
        if not self.settled[k]:
            return TareResult(False, "no baseline yet: the auto-tare is still collecting "
                                     f"{self.cfg.tare_s:g} s of unloaded samples")
        lt = self.last_t[k]
        newest = lt if lt is not None else -math.inf
        m = self._pend_n[k]
        free = ~self._pheld[k, :m]
        parts = [*self._recent[k], (self._pt[k, :m][free], self._pw[k, :m][free])]
        t = np.concatenate([p[0] for p in parts])
        keep = t >= newest - self.cfg.tare_s
        if not keep.any():
            return TareResult(False, "no unloaded samples in the last "
                                     f"{self.cfg.tare_s:g} s (the finger was released "
                                     f"less than {self.cfg.release_s:g} s ago)")
        rows = np.concatenate([p[1] for p in parts])[keep]
        self.level[k] = rows.mean(axis=0)
        self.t_level[k] = float(t[keep].mean())
        self.tares[k] += 1
        self.tare_v[k] = self.level[k]
        self.tare_after[k] = newest
        v0 = self.v0(k)
        assert v0 is not None
        return TareResult(True, f"tared from {rows.shape[0]} unloaded samples",
                          tuple(float(x) for x in v0))

    def v0(self, k: int = 0) -> FloatArray | None:
        """Finger ``k``'s drift baseline at its last sample's time (None before the
        auto-tare)."""
        if not self.settled[k]:
            return None
        lt = self.last_t[k]
        t = lt if lt is not None else float(self.t_level[k])
        return np.asarray(self.level[k] + self.slope[k] * (t - float(self.t_level[k])))

    def state(self, k: int = 0) -> str:
        if self.settled[k]:
            return "settled"
        return "settling" if self._buf[k] else "none"


_FIELDS = tuple(BaselineOut.__dataclass_fields__)


class Baseline:
    """One finger of a :class:`Baselines` (its own, of one finger, unless ``stack``)."""

    def __init__(self, n_taxels: int, cfg: BaselineConfig | None = None, *,
                 stack: Baselines | None = None, k: int = 0) -> None:
        self.stack = stack if stack is not None else Baselines(n_taxels, cfg)
        self.k = k
        self.cfg = self.stack.cfg

    def update(self, t: FloatArray, v: FloatArray, pressure_pa: FloatArray | None = None,
               transient: BoolArray | None = None) -> BaselineOut:
        """This finger's taxel volts ``v`` [N, n] at times ``t`` [N], in time order.
        ``transient``: within a pressure transient (``pressure_pa`` is not needed)."""
        return self.stack.update(t, v, np.full(t.shape[0], self.k, np.intp), transient)

    def tare(self) -> TareResult:
        return self.stack.tare(self.k)

    @property
    def state(self) -> str:
        return self.stack.state(self.k)

    @property
    def v0(self) -> FloatArray | None:
        return self.stack.v0(self.k)

    @property
    def contact(self) -> bool:
        return self.stack.detector.on[self.k]

    @property
    def theta(self) -> FloatArray:
        return self.stack.theta[self.k]

    @property
    def sigma(self) -> FloatArray:
        return self.stack.sigma[self.k]

    @property
    def ratio(self) -> float:
        return self.stack.ratio[self.k]

    @property
    def tares(self) -> int:
        return self.stack.tares[self.k]


def baseline_inconsistency(delta_v: FloatArray, patterns: FloatArray) -> FloatArray:
    """[N, n] the part of each taxel's baseline move since tare (``delta_v``: V₀ − V₀ at
    tare, [N, n]) that the skin's common patterns do not explain.

    ``patterns`` [n, k] (orthonormal columns; or [N, n, k]: each row its own) are the
    directions the baselines of all
    taxels move along together as pressure and temperature change (on the simulated
    skins two: the baselines' moves over a whole clean dive are rank 2 to ~1 mV rms,
    while each moves 150–200 mV). A taxel whose own zero walks moves its baseline along
    its own axis, which the patterns cannot absorb: |result| beyond a few tens of mV on
    one taxel is a drifting taxel, whatever the depth. Pure; the state (V₀ at tare) is
    the caller's."""
    d = np.asarray(delta_v, dtype=np.float64)
    p = np.asarray(patterns, dtype=np.float64)
    p = p if p.ndim == 3 else p[None]
    # a stack of one-row products (each row its own [1, n] @ [n, k], of the same shape
    # whatever the rows beside it): a row's bits, and a flag set from them, do not depend
    # on how the calls are cut
    c = d[:, None, :] @ p
    return np.asarray(d - (c @ p.transpose(0, 2, 1))[:, 0, :])


@dataclass(frozen=True, eq=False)
class DriftCheck:
    """A model card's ``input_stats["baseline_patterns"]``: ``patterns`` [n, k]
    (orthonormal columns, the skin's common baseline moves) and ``limit_v``: a row whose
    baseline move since tare is more than ``limit_v`` off them on any taxel
    (:func:`baseline_inconsistency`) is flagged ``taxel_drift`` (the Pipeline tests all
    its fingers' rows in one pass)."""

    patterns: FloatArray
    limit_v: float

    @staticmethod
    def from_stats(stats: Mapping[str, Any], n_taxels: int, where: str) -> DriftCheck | None:
        """None when the card has no baseline patterns; ModelError when they are
        malformed (not [n_taxels, k] with 1 ≤ k < n_taxels orthonormal columns, or a
        limit that is not a positive number)."""
        bp = stats.get("baseline_patterns")
        if bp is None:
            return None
        key = f"{where}: input_stats.baseline_patterns"
        if not isinstance(bp, Mapping):
            raise ModelError(f"{key} must be an object {{patterns, limit_v, fitted_from}}")
        try:
            p = np.asarray(bp["patterns"], dtype=np.float64)
            limit = float(bp["limit_v"])
        except KeyError as exc:
            raise ModelError(f"{key}: missing {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise ModelError(f"{key}: not numbers: {exc!s}") from None
        if p.ndim != 2 or p.shape[0] != n_taxels or not 1 <= p.shape[1] < n_taxels:
            raise ModelError(f"{key}: patterns must be {n_taxels} rows (taxels) of 1 to "
                             f"{n_taxels - 1} numbers, not shape {list(p.shape)}")
        if not (np.isfinite(p).all() and np.allclose(p.T @ p, np.eye(p.shape[1]),
                                                     atol=1e-6)):
            raise ModelError(f"{key}: the patterns' columns must be orthonormal")
        if not (math.isfinite(limit) and limit > 0.0):
            raise ModelError(f"{key}: limit_v must be a positive number of volts, "
                             f"not {bp['limit_v']!r}")
        return DriftCheck(p, limit)
