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
  tracking resumes ``release_s`` after the release.
* **Contact** is decided by :class:`seaskin_gateway.core.contact.ContactDetector` on the
  load signal (V − V₀ out of contact, creep recovery removed).
* **Tare on command** (:meth:`Baseline.tare`) sets the level to the mean of the last
  ``tare_s`` of free samples; it is refused while in contact, with the reason.

Every quantity is a function of the sample sequence only: blocks are counted per finger
from the auto-tare on (the grid carries across calls), V₀, the creep sum and the contact
state are evaluated per sample, and a block's update uses its own rows. How the stream
is cut into calls does not change any output bit.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .contact import ContactDetector, load_ratio, thresholds
from .gateway_config import BaselineConfig

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
_LAG_ZERO_V = 1e-7  # creep lags below this (a tenth of an ADC count) are zero


@dataclass(frozen=True)
class BaselineOut:
    taxel_v: FloatArray  # [N, n] Ṽ = V − V₀ (in contact: V − drift baseline)
    baseline_v: FloatArray  # [N, n] the V₀ used
    contact: BoolArray  # [N]
    unsettled: BoolArray  # [N] no settled baseline yet, or in a pressure transient
    ratio: FloatArray  # [N] load ratio (0 while settling)


@dataclass(frozen=True)
class TareResult:
    applied: bool
    reason: str
    baseline_v: tuple[float, ...] = ()


def _empty(n: int, n_tax: int) -> BaselineOut:
    e = np.zeros((n, n_tax))
    return BaselineOut(e, e, np.zeros(n, bool), np.ones(n, bool), np.zeros(n))


class Baseline:
    def __init__(self, n_taxels: int, cfg: BaselineConfig | None = None) -> None:
        self.cfg = c = cfg if cfg is not None else BaselineConfig()
        self.n = n_taxels
        self.level: FloatArray | None = None
        self.slope = np.zeros(n_taxels)
        self.t_level = 0.0
        self.sigma = np.zeros(n_taxels)
        self.theta = thresholds(self.sigma, c.contact_on_v, c.contact_sigma)
        self.detector = ContactDetector(c.contact_off_ratio, c.contact_release_ratio,
                                        c.creep_slow_tau_s, c.release_s)
        self._fracs = np.array([c.creep_fast, c.creep_slow])
        self._taus = np.array([c.creep_fast_tau_s, c.creep_slow_tau_s])
        self._lag = np.zeros((2, n_taxels))  # creep lag states (V) at _t_lag
        self._lag_zero = True
        self._t_lag = 0.0
        self.ratio = 0.0
        self.last_t: float | None = None
        self.tares = 0
        self._buf: list[FloatArray] = []  # auto-tare window
        self._buf_t: list[FloatArray] = []
        # rows of the current block: t, V − drift, V − creep, held, transient, contact
        self._pend: list[tuple[FloatArray, FloatArray, FloatArray, BoolArray, BoolArray,
                               BoolArray]] = []
        self._pend_n = 0  # rows of the current block so far
        self._recent: deque[tuple[FloatArray, FloatArray]] = deque()  # free (t, V − creep)

    # -- state ------------------------------------------------------------------------
    @property
    def state(self) -> str:
        if self.level is not None:
            return "settled"
        return "settling" if self._buf else "none"

    @property
    def v0(self) -> FloatArray | None:
        """The drift baseline at the last sample's time (None before the auto-tare)."""
        if self.level is None:
            return None
        t = self.last_t if self.last_t is not None else self.t_level
        return self.level + self.slope * (t - self.t_level)

    @property
    def contact(self) -> bool:
        return self.detector.on

    # -- work -------------------------------------------------------------------------
    def update(self, t: FloatArray, v: FloatArray, pressure_pa: FloatArray | None = None,
               transient: BoolArray | None = None) -> BaselineOut:
        """One finger's taxel volts ``v`` [N, n] at times ``t`` [N], in time order.
        ``transient``: within a pressure transient (``pressure_pa`` is not needed)."""
        n = t.shape[0]
        tr = transient if transient is not None else np.zeros(n, bool)
        v = np.ascontiguousarray(v, dtype=np.float64)  # row order: sums run the same way
        if self.level is not None and n <= self.cfg.chunk - self._pend_n and n:
            return self._settled(t, v, tr)  # within one block (a live turn, mostly)
        outs: list[BaselineOut] = []
        i = 0
        while i < n:
            if self.level is None:
                k = self._settling(t[i:], v[i:], outs)
            else:
                k = min(n - i, self.cfg.chunk - self._pend_n)
                outs.append(self._settled(t[i:i + k], v[i:i + k], tr[i:i + k]))
            i += k
        if not outs:
            return _empty(0, self.n)
        if len(outs) == 1:
            return outs[0]
        return BaselineOut(*(np.concatenate([getattr(o, f) for o in outs])
                             for f in BaselineOut.__dataclass_fields__))

    def _settling(self, t: FloatArray, v: FloatArray, outs: list[BaselineOut]) -> int:
        """Collect the auto-tare window; returns the rows taken (settling at the first
        row past the window, which is left to the settled path)."""
        t_first = float(self._buf_t[0][0]) if self._buf_t else float(t[0])
        k = int(np.searchsorted(t, t_first + self.cfg.tare_s, side="left"))
        if k:
            self._buf.append(v[:k])
            self._buf_t.append(t[:k])
            prov = self._buf[0][0]
            outs.append(BaselineOut(v[:k] - prov, np.broadcast_to(prov, (k, self.n)).copy(),
                                    np.zeros(k, bool), np.ones(k, bool), np.zeros(k)))
            self.last_t = float(t[k - 1])
        if k == t.shape[0]:
            return k
        window = np.concatenate(self._buf)
        wt = np.concatenate(self._buf_t)
        sd = window.std(axis=0)
        if float(sd.max()) <= self.cfg.still_v:
            self.level = window.mean(axis=0)
            self.t_level = float(wt.mean())
            self._t_lag = float(wt[-1])
            self.sigma = sd
            self.theta = thresholds(sd, self.cfg.contact_on_v, self.cfg.contact_sigma)
            self._buf, self._buf_t = [], []
        else:  # not still: keep the newer half and go on collecting
            half = wt.shape[0] // 2
            self._buf, self._buf_t = [window[half:]], [wt[half:]]
        return k

    def _creep(self, t: FloatArray) -> FloatArray | None:
        """The creep lags' decaying sum at times ``t`` ([N] → [N, n]); None when the
        lags are zero (no load for many time constants)."""
        if self._lag_zero:
            return None
        # math.exp per sample and term by term: numpy's SIMD exp and a matmul would make
        # a row's bits depend on where it falls in the array
        t0, exp = self._t_lag, math.exp
        (a1, a2), (tau1, tau2) = self._fracs.tolist(), self._taus.tolist()
        g = np.array([(a1 * exp((t0 - x) / tau1), a2 * exp((t0 - x) / tau2))
                      for x in t.tolist()])
        return np.asarray(g[:, 0:1] * self._lag[0] + g[:, 1:2] * self._lag[1])

    def _settled(self, t: FloatArray, v: FloatArray, tr: BoolArray) -> BaselineOut:
        """Rows within one block: V₀ and the creep lags as of the last block."""
        assert self.level is not None
        drift = (t - self.t_level)[:, None] * self.slope
        drift += self.level
        d = v - drift
        creep = self._creep(t)
        # the recovery explains load away, never adds any: clipped into [0, d] per taxel
        e = d if creep is None else d - np.minimum(np.maximum(creep, np.minimum(d, 0.0)),
                                                   np.maximum(d, 0.0))
        ratio = load_ratio(e, self.theta)
        tl, rl = t.tolist(), ratio.tolist()
        contact, held, any_on = self.detector.run(tl, rl)
        taxel_v = np.where(contact[:, None], d, e) if any_on else e
        w = drift + e  # V − creep recovery: the unloaded skin, were it unloaded
        self._pend.append((t, d, w, held, tr, contact))
        self._pend_n += len(tl)
        self.ratio = rl[-1]
        self.last_t = tl[-1]
        if self._pend_n == self.cfg.chunk:
            self._block()
        return BaselineOut(taxel_v, v - taxel_v, contact, tr, ratio)

    def _block(self) -> None:
        """A block is complete: the creep lags follow its load, and V₀ its free rows."""
        assert self.level is not None
        cols = [np.concatenate([p[j] for p in self._pend]) for j in range(6)]
        t, d, w, held, tr, contact = cols
        free = ~held
        self._pend, self._pend_n = [], 0
        self._remember(t[free], w[free])
        # creep: d = c·u + Σ aⱼ·lagⱼ(u), solved for this block's u at its last time; a
        # block without contact carries no load (u = 0), and lags decay to exactly zero
        t_end = float(t[-1])
        g = np.exp((self._t_lag - t_end) / self._taus)
        if contact.any():
            c = 1.0 - float(self._fracs.sum())
            u = (d.mean(axis=0) - (self._fracs * g) @ self._lag) / (
                c + float((self._fracs * (1.0 - g)).sum()))
            self._lag = self._lag * g[:, None] + (1.0 - g)[:, None] * u[None, :]
            self._lag_zero = False
        elif not self._lag_zero:
            self._lag = self._lag * g[:, None]
            self._lag_zero = float(np.abs(self._lag).max()) < _LAG_ZERO_V
            if self._lag_zero:
                self._lag = np.zeros_like(self._lag)
        self._t_lag = t_end
        if not free.all():
            return  # held: V₀ goes on along its slope
        tm = float(t.mean())
        dt = tm - self.t_level
        if dt <= 0.0:
            return
        tau = self.cfg.transient_tau_s if bool(tr.any()) else self.cfg.drift_tau_s
        # the level's gain grows with the time since its last update (after a hold it
        # takes what is there); the slope's is one block's, so what a hold left behind
        # is not read as a rate
        step = min(dt, float(t[-1] - t[0]) * len(t) / max(1, len(t) - 1))
        th, th_step = math.exp(-dt / tau), math.exp(-step / tau)
        pred = self.level + self.slope * dt
        innov = w.mean(axis=0) - pred
        self.level = pred + (1.0 - th * th) * innov
        self.slope = self.slope + ((1.0 - th_step) ** 2 / step) * innov
        self.t_level = tm

    def _remember(self, t: FloatArray, w: FloatArray) -> None:
        """A block's free rows, for tare (blocks older than ``tare_s`` are dropped)."""
        self._recent.append((t, w))
        newest = self.last_t if self.last_t is not None else -math.inf
        while self._recent and (not self._recent[0][0].shape[0] or float(
                self._recent[0][0][-1]) < newest - self.cfg.tare_s):
            self._recent.popleft()

    # -- commands ---------------------------------------------------------------------
    def tare(self) -> TareResult:
        """Re-zero now from the last ``tare_s`` of free samples; refused in contact."""
        if self.contact:
            return TareResult(False, f"in contact (load ratio {self.ratio:.1f} ≥ 1 on the "
                                     "contact detector): unload the finger and tare again")
        if self.level is None:
            return TareResult(False, "no baseline yet: the auto-tare is still collecting "
                                     f"{self.cfg.tare_s:g} s of unloaded samples")
        newest = self.last_t if self.last_t is not None else -math.inf
        parts = [*self._recent, *((p[0][~p[3]], p[2][~p[3]]) for p in self._pend)]
        t = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0)
        keep = t >= newest - self.cfg.tare_s
        if not keep.any():
            return TareResult(False, "no unloaded samples in the last "
                                     f"{self.cfg.tare_s:g} s (the finger was released "
                                     f"less than {self.cfg.release_s:g} s ago)")
        rows = np.concatenate([p[1] for p in parts])[keep]
        self.level = rows.mean(axis=0)
        self.t_level = float(t[keep].mean())
        self.tares += 1
        v0 = self.v0
        assert v0 is not None
        return TareResult(True, f"tared from {rows.shape[0]} unloaded samples",
                          tuple(float(x) for x in v0))
