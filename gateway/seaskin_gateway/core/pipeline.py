"""The pure core: samples → volts → baseline → tactile image → estimator → filter → flags.

No I/O. The live service and the offline replay drive the same object::

    pipe = Pipeline(cfg, estimator.run, ood=OodCheck.from_stats(...))
    pipe.push_depth(readings); pipe.push_status(statuses)   # before the samples they cover
    out = pipe.process(sample_arrays)                       # WrenchBatch, input order kept
    pipe.tare("f0")                                         # {finger: TareResult}

``estimate`` is any callable from images ``[N, 1, H, W]`` float32 to ``[N, 4]``; all
fingers' images of one :meth:`Pipeline.process` call go through it in one batch.
Samples from nodes that no finger is configured for are counted and left out.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .assemble import SampleArrays
from .baseline import Baseline, BaselineOut, TareResult
from .depth import DepthTracker
from .features import FeatureMap
from .filter import WrenchFilter, make_filter
from .flags import BIT, OodCheck
from .gateway_config import FingerConfig, GatewayConfig
from .icd import Icd, load_icd
from .types import MAX_NODES, DepthReading, Flag, SkinStatus

FloatArray = npt.NDArray[np.float64]
Estimate = Callable[[npt.NDArray[np.float32]], npt.NDArray[np.float64]]


@dataclass(frozen=True)
class WrenchBatch:
    """One row per processed sample, in input order. Wrenches are [fx, fy, fz, tz]."""

    node: npt.NDArray[np.int64]
    seq: npt.NDArray[np.int64]
    t: FloatArray
    raw_v: FloatArray  # [N, 8] channel volts
    taxel_v: FloatArray  # [N, n] baseline-subtracted, skin's taxel order
    baseline_v: FloatArray  # [N, n]
    wrench: FloatArray  # [N, 4] raw estimate
    wrench_filtered: FloatArray  # [N, 4]
    depth_pa: FloatArray  # [N], NaN when unknown
    flags: npt.NDArray[np.int64]  # [N] bit masks (see core.flags)
    contact: npt.NDArray[np.bool_]
    saturated: npt.NDArray[np.bool_]  # [N, n] per taxel

    def __len__(self) -> int:
        return int(self.node.shape[0])


class FingerState:
    def __init__(self, cfg: FingerConfig, gw: GatewayConfig, icd: Icd,
                 ood: OodCheck | None) -> None:
        self.cfg = cfg
        self.fmap = FeatureMap(cfg.skin, icd.volts_per_count)
        self.channels = np.asarray(cfg.skin.channels, dtype=np.intp)
        self.baseline = Baseline(self.fmap.n_taxels, gw.baseline)
        self.filter: WrenchFilter = make_filter(gw.filter)
        self.ood = ood
        self.last_t: float | None = None
        self.samples = 0
        self.last_flags = 0
        self.last_wrench: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
        self.status: SkinStatus | None = None
        self._status_t: list[float] = []
        self._status_bad: list[bool] = []

    def push_status(self, s: SkinStatus) -> None:
        self.status = s
        self._status_t.append(s.timestamp)
        self._status_bad.append(bool(s.errors))
        if len(self._status_t) > 1024:
            del self._status_t[:512], self._status_bad[:512]

    def sensor_fault_at(self, t: FloatArray) -> npt.NDArray[np.bool_]:
        if not self._status_t:
            return np.zeros(t.shape[0], bool)
        i = np.searchsorted(np.asarray(self._status_t), t, side="right") - 1
        return np.asarray((i >= 0) & np.asarray(self._status_bad)[np.maximum(i, 0)])


class Pipeline:
    def __init__(self, cfg: GatewayConfig, estimate: Estimate, *, ood: OodCheck | None = None,
                 icd: Icd | None = None) -> None:
        self.cfg = cfg
        self.estimate = estimate
        self.icd = icd if icd is not None else load_icd()
        self.depth = DepthTracker(timeout_s=cfg.flags.depth_timeout_s,
                                  step_pa=cfg.baseline.pressure_step_pa,
                                  settle_s=cfg.baseline.settle_s)
        self.fingers = [FingerState(f, cfg, self.icd, ood if cfg.flags.ood else None)
                        for f in cfg.fingers]
        self._by_node = {f.cfg.node: f for f in self.fingers}
        self._configured = np.zeros(MAX_NODES + 1, bool)  # node → has a finger
        self._configured[list(self._by_node)] = True
        self._limits = np.asarray(cfg.limits.as_tuple())
        self.unconfigured = 0

    # -- inputs besides samples --------------------------------------------------------
    def push_depth(self, readings: Iterable[DepthReading]) -> None:
        for r in readings:
            self.depth.push(r)

    def push_status(self, statuses: Iterable[SkinStatus]) -> None:
        for s in statuses:
            f = self._by_node.get(s.node)
            if f is not None:
                f.push_status(s)

    def finger(self, name: str) -> FingerState | None:
        for f in self.fingers:
            if f.cfg.name == name:
                return f
        return None

    # -- the work ---------------------------------------------------------------------
    def process(self, samples: SampleArrays) -> WrenchBatch:
        nodes = samples.node
        keep = self._configured[np.clip(nodes, 0, MAX_NODES)]
        keep &= nodes < MAX_NODES
        if not keep.all():
            self.unconfigured += int((~keep).sum())
            samples = samples.select(keep)
        n = len(samples)
        parts: list[tuple[FingerState, npt.NDArray[np.intp], FloatArray, BaselineOut,
                          FloatArray, npt.NDArray[np.bool_], npt.NDArray[np.bool_]]] = []
        images = []
        for f in self.fingers:
            sel = np.flatnonzero(samples.node == f.cfg.node)
            if sel.size == 0:
                continue
            t = samples.t[sel]
            raw_v = f.fmap.volts(samples.counts[sel])
            d = self.depth.at(t)
            b = f.baseline.update(t, f.fmap.taxel_volts(raw_v), d.pressure_pa, d.transient)
            images.append(f.fmap.image(b.taxel_v))
            parts.append((f, sel, raw_v, b, d.pressure_pa, d.fault, d.transient))
        wrench_all = (self.estimate(np.concatenate(images)) if images
                      else np.zeros((0, 4)))
        n_tax = self.fingers[0].fmap.n_taxels if self.fingers else 0
        out = _empty(n, n_tax)
        row = 0
        for f, sel, raw_v, b, depth_pa, depth_fault, _ in parts:
            m = sel.size
            w = wrench_all[row:row + m]
            row += m
            t = samples.t[sel]
            sat = samples.saturated[sel][:, f.channels]
            mask = self._flags(f, t, w, b, sat, depth_pa, depth_fault)
            out.node[sel] = f.cfg.node
            out.seq[sel] = samples.seq[sel]
            out.t[sel] = t
            out.raw_v[sel] = raw_v
            out.taxel_v[sel] = b.taxel_v
            out.baseline_v[sel] = b.baseline_v
            out.wrench[sel] = w
            out.wrench_filtered[sel] = f.filter.apply(w)
            out.depth_pa[sel] = depth_pa
            out.flags[sel] = mask
            out.contact[sel] = b.contact
            out.saturated[sel] = sat
            f.last_t = float(t[-1])
            f.samples += m
            f.last_flags = int(mask[-1])
            f.last_wrench = tuple(float(x) for x in w[-1])
        return out

    def _flags(self, f: FingerState, t: FloatArray, w: FloatArray, b: BaselineOut,
               sat: npt.NDArray[np.bool_], depth_pa: FloatArray,
               depth_fault: npt.NDArray[np.bool_]) -> npt.NDArray[np.int64]:
        cfg = self.cfg.flags
        prev = f.last_t if f.last_t is not None else float(t[0])
        gaps = np.diff(t, prepend=prev) > cfg.stale_s
        bad = f.sensor_fault_at(t) | depth_fault
        mask = (np.where(sat.any(axis=1), BIT[Flag.SATURATED], 0)
                | np.where((np.abs(w) > self._limits).any(axis=1), BIT[Flag.OVERLOAD], 0)
                | np.where(gaps, BIT[Flag.STALE], 0)
                | np.where(b.unsettled, BIT[Flag.BASELINE_UNSETTLED], 0)
                | np.where(np.isnan(depth_pa), BIT[Flag.DEPTH_UNKNOWN], 0)
                | np.where(bad, BIT[Flag.SENSOR_FAULT], 0)
                | np.where(b.contact, BIT[Flag.CONTACT], 0))
        if f.ood is not None:
            mask = mask | np.where(f.ood.distance(b.taxel_v) > f.ood.threshold,
                                   BIT[Flag.OUT_OF_DISTRIBUTION], 0)
        return np.asarray(mask, dtype=np.int64)

    # -- commands and state ------------------------------------------------------------
    def tare(self, finger: str | None = None) -> dict[str, TareResult]:
        """Tare one finger (by name) or all; each may be refused (see Baseline.tare)."""
        targets = [f for f in self.fingers if finger is None or f.cfg.name == finger]
        return {f.cfg.name: f.baseline.tare() for f in targets}

    def current_flags(self, f: FingerState, now_t: float) -> int:
        """The finger's flags now: its last sample's, plus stale if none came lately."""
        mask = f.last_flags & ~BIT[Flag.STALE]
        if f.last_t is None or now_t - f.last_t > self.cfg.flags.stale_s:
            mask |= BIT[Flag.STALE]
        if f.baseline.state != "settled":
            mask |= BIT[Flag.BASELINE_UNSETTLED]
        if self.depth.last is None or self.depth.last.sensor_fault or (
                now_t - self.depth.last.timestamp > self.cfg.flags.depth_timeout_s):
            mask |= BIT[Flag.DEPTH_UNKNOWN]
        if f.status is not None and f.status.errors:
            mask |= BIT[Flag.SENSOR_FAULT]
        return mask


def _empty(n: int, n_tax: int) -> WrenchBatch:
    return WrenchBatch(np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n),
                       np.zeros((n, 8)), np.zeros((n, n_tax)), np.zeros((n, n_tax)),
                       np.zeros((n, 4)), np.zeros((n, 4)), np.full(n, math.nan),
                       np.zeros(n, np.int64), np.zeros(n, bool), np.zeros((n, n_tax), bool))
