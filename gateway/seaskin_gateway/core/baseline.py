"""Per-finger baseline V₀ (eq. 4.11: Ṽ = V − V₀) that holds up at depth.

* **Auto-tare.** The first samples with t < t_first + ``tare_s`` (default 0.5 s) form the
  tare window. If every taxel's standard deviation over it is ≤ ``still_v`` the skin is
  taken as unloaded: V₀ is the window's mean and σ (per taxel) its standard deviation,
  which sets the contact thresholds. Otherwise the older half of the window is dropped
  and collection goes on. Until then samples carry ``baseline_unsettled`` and V₀ is the
  provisional mean of what has been collected.
* **Contact** is decided by :mod:`seaskin_gateway.core.contact` against V₀.
* **Drift tracking.** Samples that are not frozen (not in contact, not within
  ``release_s`` after it) pull V₀ towards them with time constant ``drift_tau_s``
  (an exponential moving average whose weight is the elapsed sample time). Frozen
  samples never move V₀.
* **Depth.** Within ``settle_s`` of a pressure step (see :mod:`.depth`) the skin is in
  its pressure transient: V₀ tracks unloaded samples with the short ``transient_tau_s``
  instead, so the transient is followed rather than read as force, and samples carry
  ``baseline_unsettled``. Settled baselines are stored per pressure bin
  (``depth_bin_pa``); on entering a bin seen before (ascent, a second descent) V₀ starts
  from that bin's value.
* **Tare on command** (:meth:`Baseline.tare`) takes V₀ as the mean of the last ``tare_s``
  of unloaded samples; it is refused while in contact, with the reason.

Work is done in chunks of ``chunk`` samples (default 32, 64 ms at 500 Hz): within a
chunk V₀ is constant, then updated once from the chunk's free samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .contact import (
    frozen_mask,
    frozen_rows,
    hysteresis,
    hysteresis_rows,
    load_ratio,
    thresholds,
)
from .gateway_config import BaselineConfig

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_MAX_DT = 0.1  # a longer sample interval (a gap) adds no drift weight beyond this
_SMALL = 16  # samples: below this, per-sample bookkeeping is done with plain floats


def _free_dt(t: list[float], frozen: list[bool], prev_t: float) -> float:
    """Drift weight time: the sample intervals (each at most _MAX_DT) of free samples."""
    total = 0.0
    for i, fz in enumerate(frozen):
        if not fz:
            total += min(_MAX_DT, max(0.0, t[i] - (t[i - 1] if i else prev_t)))
    return total


@dataclass(frozen=True)
class BaselineOut:
    taxel_v: FloatArray  # [N, n] Ṽ = V − V₀
    baseline_v: FloatArray  # [N, n] the V₀ used
    contact: BoolArray  # [N]
    unsettled: BoolArray  # [N] no settled baseline yet, or in a pressure transient
    ratio: FloatArray  # [N] load ratio (0 while settling)


@dataclass(frozen=True)
class TareResult:
    applied: bool
    reason: str
    baseline_v: tuple[float, ...] = ()


class Baseline:
    def __init__(self, n_taxels: int, cfg: BaselineConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else BaselineConfig()
        self.n = n_taxels
        self.v0: FloatArray | None = None
        self.sigma = np.zeros(n_taxels)
        self.theta = thresholds(self.sigma, self.cfg.contact_on_v, self.cfg.contact_sigma)
        self._theta_list: list[float] = self.theta.tolist()
        self.contact = False
        self.ratio = 0.0
        self.last_contact_t = -math.inf
        self.last_t: float | None = None
        self.tares = 0
        self._buf: list[FloatArray] = []
        self._buf_t: list[FloatArray] = []
        self._recent: list[tuple[Any, Any]] = []  # free samples (t, V): arrays or lists
        self._bins: dict[int, FloatArray] = {}
        self._bin: int | None = None

    # -- state ------------------------------------------------------------------------
    @property
    def state(self) -> str:
        if self.v0 is not None:
            return "settled"
        return "settling" if self._buf else "none"

    # -- work -------------------------------------------------------------------------
    def update(self, t: FloatArray, v: FloatArray, pressure_pa: FloatArray | None = None,
               transient: BoolArray | None = None) -> BaselineOut:
        """One finger's taxel volts ``v`` [N, n] at times ``t`` [N], in time order."""
        n = t.shape[0]
        p = pressure_pa if pressure_pa is not None else np.full(n, np.nan)
        tr = transient if transient is not None else np.zeros(n, bool)
        outs = []
        step = self.cfg.chunk
        for lo in range(0, n, step):
            hi = min(n, lo + step)
            outs.extend(self._chunk(t[lo:hi], v[lo:hi], p[lo:hi], tr[lo:hi]))
        if not outs:
            e = np.zeros((0, self.n))
            return BaselineOut(e, e, np.zeros(0, bool), np.zeros(0, bool), np.zeros(0))
        if len(outs) == 1:
            return outs[0]
        return BaselineOut(*(np.concatenate([getattr(o, f) for o in outs])
                             for f in BaselineOut.__dataclass_fields__))

    def _chunk(self, t: FloatArray, v: FloatArray, p: FloatArray, tr: BoolArray,
               ) -> list[BaselineOut]:
        if t.shape[0] == 0:
            return []
        if self.v0 is None:
            return self._settling(t, v, p, tr)
        return [self._settled(t, v, p, tr)]

    def _settling(self, t: FloatArray, v: FloatArray, p: FloatArray, tr: BoolArray,
                  ) -> list[BaselineOut]:
        t_first = float(self._buf_t[0][0]) if self._buf_t else float(t[0])
        k = int(np.searchsorted(t, t_first + self.cfg.tare_s, side="left"))
        head_v = v[:k]
        prov = (np.concatenate(self._buf).mean(axis=0) if self._buf
                else v[0].astype(np.float64))
        out = [BaselineOut(head_v - prov, np.broadcast_to(prov, head_v.shape).copy(),
                           np.zeros(k, bool), np.ones(k, bool), np.zeros(k))]
        if k:
            self._buf.append(head_v)
            self._buf_t.append(t[:k])
        self.last_t = float(t[k - 1]) if k else self.last_t
        if k == t.shape[0]:
            return out
        window = np.concatenate(self._buf)
        sd = window.std(axis=0)
        if float(sd.max()) <= self.cfg.still_v:
            self._settle(window.mean(axis=0), sd)
            if np.isfinite(p[k]):
                self._bin = self._bin_of(float(p[k]))
        else:  # not still: keep the newer half and go on collecting
            wt = np.concatenate(self._buf_t)
            half = wt.shape[0] // 2
            self._buf, self._buf_t = [window[half:]], [wt[half:]]
        return out + self._chunk(t[k:], v[k:], p[k:], tr[k:])

    def _settle(self, v0: FloatArray, sigma: FloatArray) -> None:
        self.v0 = np.asarray(v0, dtype=np.float64)
        self.sigma = np.asarray(sigma, dtype=np.float64)
        self.theta = thresholds(self.sigma, self.cfg.contact_on_v, self.cfg.contact_sigma)
        self._theta_list = self.theta.tolist()
        self._buf, self._buf_t = [], []

    def _bin_of(self, pressure_pa: float) -> int:
        return int(pressure_pa // self.cfg.depth_bin_pa)

    def _settled(self, t: FloatArray, v: FloatArray, p: FloatArray, tr: BoolArray,
                 ) -> BaselineOut:
        cfg = self.cfg
        assert self.v0 is not None
        self._enter_bin(float(p[0]))
        v0 = self.v0
        dev = v - v0
        ratio = load_ratio(dev, self.theta)
        contact = hysteresis(ratio, cfg.contact_off_ratio, self.contact)
        frozen, self.last_contact_t = frozen_mask(t, contact, self.last_contact_t,
                                                  cfg.release_s)
        prev_t = self.last_t if self.last_t is not None else float(t[0])
        n = t.shape[0]
        if n <= _SMALL:  # plain floats: a live turn holds a sample or two
            fz = frozen.tolist()
            dt_free = _free_dt(t.tolist(), fz, prev_t)
            n_free = n - sum(fz)
            all_free = n_free == n
        else:
            free = ~frozen
            dts = np.clip(np.diff(t, prepend=prev_t), 0.0, _MAX_DT)
            dt_free = float(dts[free].sum())
            n_free = int(free.sum())
            all_free = n_free == n
        if n_free:
            vf, tf, trf = (v, t, tr) if all_free else (v[~frozen], t[~frozen], tr[~frozen])
            in_transient = bool(trf.any())
            tau = cfg.transient_tau_s if in_transient else cfg.drift_tau_s
            w = 1.0 - math.exp(-dt_free / tau)
            self.v0 = v0 + w * (np.add.reduce(vf, axis=0) / n_free - v0)
            self._remember(tf, vf)
            if not in_transient and self._bin is not None:
                self._bins[self._bin] = self.v0  # v0 is replaced, never changed in place
        self.contact = bool(contact[-1])
        self.ratio = float(ratio[-1])
        self.last_t = float(t[-1])
        return BaselineOut(dev, np.repeat(v0[None, :], n, axis=0), contact, tr.copy(), ratio)

    def settled_rows(self, t: list[float], v: list[list[float]], p: list[float],
                     tr: list[bool]) -> tuple[list[list[float]], list[float], list[bool]]:
        """:meth:`update` for a few samples once settled, in plain floats (the live loop's
        turns): the same arithmetic as the array path, one V₀ for the call. Returns
        (Ṽ rows, the V₀ used, contact per sample); samples in a transient are the ones
        flagged ``baseline_unsettled``, as on the array path."""
        cfg = self.cfg
        assert self.v0 is not None
        self._enter_bin(p[0])
        v0 = self.v0.tolist()
        theta = self._theta_list
        dev = [[x - b for x, b in zip(row, v0, strict=True)] for row in v]
        ratio = [max([abs(x) / th for x, th in zip(r, theta, strict=True)]) for r in dev]
        contact = hysteresis_rows(ratio, cfg.contact_off_ratio, self.contact)
        frozen, self.last_contact_t = frozen_rows(t, contact, self.last_contact_t,
                                                  cfg.release_s)
        prev_t = self.last_t if self.last_t is not None else t[0]
        free = [i for i, fz in enumerate(frozen) if not fz]
        if free:
            vf = [v[i] for i in free]
            in_transient = any(tr[i] for i in free)
            tau = cfg.transient_tau_s if in_transient else cfg.drift_tau_s
            w = 1.0 - math.exp(-_free_dt(t, frozen, prev_t) / tau)
            k = len(free)
            self.v0 = np.array([b + w * (sum(col) / k - b)
                                for b, col in zip(v0, zip(*vf, strict=True), strict=True)])
            self._remember([t[i] for i in free], vf)
            if not in_transient and self._bin is not None:
                self._bins[self._bin] = self.v0
        self.contact = contact[-1]
        self.ratio = ratio[-1]
        self.last_t = t[-1]
        return dev, v0, contact

    def _enter_bin(self, p0: float) -> None:
        """Entering a pressure bin seen before (unloaded) restores its baseline."""
        if math.isfinite(p0):
            b = self._bin_of(p0)
            if b != self._bin:
                stored = self._bins.get(b)
                if stored is not None and not self.contact:
                    self.v0 = stored.copy()
                self._bin = b

    def _remember(self, t: FloatArray | list[float], v: FloatArray | list[list[float]],
                  ) -> None:
        self._recent.append((t, v))
        newest = float(t[-1])
        while self._recent and float(self._recent[0][0][-1]) < newest - self.cfg.tare_s:
            self._recent.pop(0)

    # -- commands ---------------------------------------------------------------------
    def tare(self) -> TareResult:
        """Re-zero now from the last ``tare_s`` of unloaded samples; refused in contact."""
        if self.contact:
            return TareResult(False, f"in contact (load ratio {self.ratio:.1f} ≥ 1 on the "
                                     "contact detector): unload the finger and tare again")
        if self.v0 is None:
            return TareResult(False, "no baseline yet: the auto-tare is still collecting "
                                     f"{self.cfg.tare_s:g} s of unloaded samples")
        if not self._recent:
            return TareResult(False, "no unloaded samples in the last "
                                     f"{self.cfg.tare_s:g} s (the finger was released "
                                     f"less than {self.cfg.release_s:g} s ago)")
        rows = np.concatenate([r[1] for r in self._recent])
        self.v0 = rows.mean(axis=0)
        self.tares += 1
        if self._bin is not None:
            self._bins[self._bin] = self.v0.copy()
        return TareResult(True, f"tared from {rows.shape[0]} unloaded samples",
                          tuple(float(x) for x in self.v0))
