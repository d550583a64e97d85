"""The pure core: samples → volts → baseline → tactile image → estimator → filter → flags.

No I/O. The live service and the offline replay drive the same object::

    pipe = Pipeline(cfg, estimator.run, ood=OodCheck.from_stats(...))  # one model for all
    pipe = Pipeline(cfg, {"f0": FingerModel(...), "f1": None})          # a model per finger
    pipe.set_model("f1", FingerModel(est.run, ood, name="...", sha256="..."))
    pipe.push_depth(readings); pipe.push_status(statuses)   # before the samples they cover
    out = pipe.process(sample_arrays)                       # WrenchBatch, input order kept
    pipe.tare("f0")                                         # {finger: TareResult}

``estimate`` is any callable from images ``[N, 1, H, W]`` float32 to ``[N, 4]``; the
images of all fingers that share one model go through it in one batch per
:meth:`Pipeline.process` call. A finger without a model (``None``) gets NaN wrenches
flagged ``no_model``; its taxels, baseline and contact are computed as usual. A finger
whose model carries the skin's baseline patterns (:class:`~.baseline.DriftCheck`, from the
card's ``input_stats.baseline_patterns``) has each row's baseline move since its last
tare tested against them (``taxel_drift``); a finger without costs nothing. The patterns
are one skin's: :meth:`Pipeline.set_drift` sets (or clears) a finger's apart from its model
(one model for every finger, the patterns of the skin its card names only). Every
finger's wired taxels are watched for a reading repeated exactly for ``flags.stuck_s``
(``taxel_stuck``, :class:`~.stuck.StuckTaxels`), on the raw volts as decoded.
Samples from nodes that no finger is configured for are counted and left out.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .assemble import SampleArrays
from .baseline import (
    Baseline,
    BaselineOut,
    Baselines,
    DriftCheck,
    TareResult,
    baseline_inconsistency,
)
from .debounce import WindowedFlag
from .depth import DepthTracker
from .features import FeatureMap
from .filter import WrenchFilter, make_filter
from .flags import BIT, OodCheck
from .gateway_config import FingerConfig, GatewayConfig
from .grip import GRIP_FIELDS, FrictionCone, GripColumns, GripEvent, SlipDetector, make_grip
from .icd import Icd, load_icd
from .novelty import GraspNovelty
from .stuck import StuckTaxels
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
    grip: GripColumns | None = None  # grasp state, margin, slip (None: grip disabled)

    def __len__(self) -> int:
        return int(self.node.shape[0])

    def select(self, rows: npt.NDArray[np.intp]) -> WrenchBatch:
        cols: dict[str, Any] = {name: getattr(self, name)[rows] for name in _WRENCH_FIELDS}
        return WrenchBatch(**cols, grip=None if self.grip is None else self.grip.select(rows))

    def columns(self) -> dict[str, npt.NDArray[Any]]:
        """Every column by name, the grip's as ``grip.<name>`` (comparing batches)."""
        out: dict[str, npt.NDArray[Any]] = {f: getattr(self, f) for f in _WRENCH_FIELDS}
        if self.grip is not None:
            out.update({f"grip.{f}": getattr(self.grip, f) for f in GRIP_FIELDS})
        return out

    @staticmethod
    def concat(parts: Sequence[WrenchBatch]) -> WrenchBatch:
        """The rows of ``parts`` one after another (grip kept when every part has it)."""
        grips = [p.grip for p in parts if p.grip is not None]
        cols: dict[str, Any] = {f: np.concatenate([getattr(p, f) for p in parts])
                                for f in _WRENCH_FIELDS}
        return WrenchBatch(**cols, grip=GripColumns.concat(grips)
                           if grips and len(grips) == len(parts) else None)


_WRENCH_FIELDS = tuple(f for f in WrenchBatch.__dataclass_fields__ if f != "grip")


@dataclass(frozen=True, eq=False)
class FingerModel:
    """What a finger's samples are estimated with: the model, its OOD check and its
    skin's baseline patterns (``drift``).

    Fingers given the same object share one batch per call (compared by identity)."""

    estimate: Estimate
    ood: OodCheck | None = None
    name: str = ""
    sha256: str = ""
    drift: DriftCheck | None = None


Models = Estimate | FingerModel | Mapping[str, "FingerModel | None"]


class FingerState:
    def __init__(self, cfg: FingerConfig, icd: Icd, baseline: Baseline) -> None:
        self.cfg = cfg
        self.fmap = FeatureMap(cfg.skin, icd.volts_per_count)
        self.channels = np.asarray(cfg.skin.channels, dtype=np.intp)
        self.baseline = baseline  # this finger's of the pipeline's Baselines
        self.last_t: float | None = None
        self.samples = 0
        self.last_flags = 0
        self.last_wrench: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
        self.status: SkinStatus | None = None
        self.model: FingerModel | None = None
        self.drift: DriftCheck | None = None  # its skin's patterns: the model's, or set_drift
        self._status_t: list[float] = []
        self._status_bad: list[bool] = []
        self._n_bad = 0  # error entries in _status_bad

    @property
    def has_fault_history(self) -> bool:
        """Any SKIN_STATUS with error bits among those kept (else no sample is faulted)."""
        return self._n_bad > 0

    def push_status(self, s: SkinStatus) -> None:
        self.status = s
        self._status_t.append(s.timestamp)
        self._status_bad.append(bool(s.errors))
        self._n_bad += bool(s.errors)
        if len(self._status_t) > 1024:
            del self._status_t[:512], self._status_bad[:512]
            self._n_bad = sum(self._status_bad)

    def sensor_fault_at(self, t: FloatArray) -> npt.NDArray[np.bool_]:
        if not self._status_t:
            return np.zeros(t.shape[0], bool)
        i = np.searchsorted(np.asarray(self._status_t), t, side="right") - 1
        return np.asarray((i >= 0) & np.asarray(self._status_bad)[np.maximum(i, 0)])


class Pipeline:
    def __init__(self, cfg: GatewayConfig, models: Models, *, ood: OodCheck | None = None,
                 icd: Icd | None = None) -> None:
        """``models``: one estimate callable (with ``ood``) or one :class:`FingerModel` for
        every finger, or a mapping finger name → model (``None``, or a finger left out:
        no model)."""
        self.cfg = cfg
        self.icd = icd if icd is not None else load_icd()
        self.depth = DepthTracker(timeout_s=cfg.flags.depth_timeout_s,
                                  step_pa=cfg.baseline.pressure_step_pa,
                                  settle_s=cfg.baseline.settle_s)
        n_taxels = {len(f.skin.taxels) for f in cfg.fingers}
        if len(n_taxels) > 1:
            raise ValueError("every finger's skin must have the same number of taxels, "
                             f"not {sorted(n_taxels)}")
        self.baselines = Baselines(n_taxels.pop() if n_taxels else 0, cfg.baseline,
                                   len(cfg.fingers))
        self.filter: WrenchFilter = make_filter(cfg.filter, len(cfg.fingers))
        self.fingers = [FingerState(f, self.icd, self.baselines.finger(k))
                        for k, f in enumerate(cfg.fingers)]
        self._by_node = {f.cfg.node: f for f in self.fingers}
        # the OOD decision held over a window, per finger (core/debounce.py)
        self.ood_hold = WindowedFlag(len(self.fingers), cfg.flags.ood_window_s)
        # each wired taxel's run of identical raw readings, per finger (core/stuck.py)
        self.stuck = StuckTaxels(len(self.fingers), self.baselines.n, cfg.flags.stuck_s)
        self._limits = np.asarray(cfg.limits.as_tuple())
        self._finger_of = np.full(MAX_NODES + 1, -1, np.int64)  # node → finger index
        for k, f in enumerate(self.fingers):
            if 0 <= f.cfg.node < MAX_NODES:
                self._finger_of[f.cfg.node] = k
        self._vpc = self.icd.volts_per_count
        # Decided once: when every finger has the same wiring (channels) and the same
        # image cells (always so with one model card), those stages run over whole calls.
        maps = [f.fmap for f in self.fingers]
        same_channels = len({tuple(m.geometry.channels) for m in maps}) == 1
        same_cells = len({(m.geometry.image_shape, tuple(t.cell for t in m.geometry.taxels))
                          for m in maps}) == 1
        self._channels = self.fingers[0].channels if maps and same_channels else None
        self._fmap = maps[0] if maps and same_cells else None
        if isinstance(models, Mapping):
            unknown = set(models) - {f.cfg.name for f in self.fingers}
            if unknown:
                raise ValueError(f"models for unknown fingers: {', '.join(sorted(unknown))}")
            for f in self.fingers:
                self.set_model(f.cfg.name, models.get(f.cfg.name))
        else:
            shared = models if isinstance(models, FingerModel) else FingerModel(models, ood)
            for f in self.fingers:
                f.model = shared
                f.drift = shared.drift
        g = cfg.grip
        shear = [i for i, tx in enumerate(cfg.fingers[0].skin.taxels) if tx.kind == "shear"] \
            if cfg.fingers else []
        self.grip: FrictionCone | SlipDetector | None = make_grip(
            g, len(self.fingers), shear=shear, n_taxels=self.baselines.n,
            rate_hz=cfg.filter.rate_hz) if g.enabled else None
        self.grip_events: list[GripEvent] = []  # the last process() call's, in time order
        fl = cfg.flags
        self.ood_grasp = (GraspNovelty(len(self.fingers), fl.ood_contact_band_mm)
                          if fl.ood_per_grasp else None)  # per-grasp contact score's state
        self.unconfigured = 0
        self._model_list: list[tuple[FingerModel, int | None]] | None = None
        self._model_of = np.zeros(0, np.int64)
        # the fingers' baseline patterns stacked [finger, n, k] (zero columns pad a
        # smaller k) and limits (inf: no patterns); None: no finger has any
        self._drift_p: FloatArray | None = None
        self._drift_limit = np.zeros(0)
        self.last_baseline: BaselineOut | None = None  # the last call's rows' (host tools)

    # -- inputs besides samples --------------------------------------------------------
    def push_depth(self, readings: Iterable[DepthReading]) -> None:
        for r in readings:
            self.depth.push(r)

    def push_status(self, statuses: Iterable[SkinStatus]) -> None:
        for s in statuses:
            f = self._by_node.get(s.node)
            if f is not None:
                f.push_status(s)

    def set_model(self, finger: str, model: FingerModel | None) -> None:
        """Give one finger its model (``None``: no model, its wrenches flagged ``no_model``)."""
        f = self.finger(finger)
        if f is None:
            raise ValueError(f"no finger {finger!r}")
        f.model = model
        f.drift = None if model is None else model.drift
        self._model_list = None
        self.ood_hold.reset(self.fingers.index(f))  # another model: its own decisions

    def set_drift(self, finger: str, check: DriftCheck | None) -> None:
        """The baseline patterns one finger's rows are tested against (``None``: none, no
        ``taxel_drift``), its model kept; :meth:`set_model` sets the model's."""
        f = self.finger(finger)
        if f is None:
            raise ValueError(f"no finger {finger!r}")
        f.drift = check
        self._model_list = None  # re-stacked with the models

    def finger(self, name: str) -> FingerState | None:
        for f in self.fingers:
            if f.cfg.name == name:
                return f
        return None

    # -- the work ---------------------------------------------------------------------
    def process(self, samples: SampleArrays) -> WrenchBatch:
        """Every configured sample of ``samples``, in input order.

        Every stage runs once over the whole call, in input order: the stateless ones
        (volts, taxel order, image, estimate, flags) row by row, the stateful ones
        (baseline, contact, filter, stale) on all fingers at once, each row with its own
        finger's state. Every stage's output for a sample depends on its finger's
        samples before it only, never on how they were cut into calls.
        """
        fi = self._finger_of[np.minimum(np.maximum(samples.node, 0), MAX_NODES)]
        if (fi < 0).any():
            keep = fi >= 0
            self.unconfigured += int((~keep).sum())
            samples = samples.select(keep)
            fi = fi[keep]
        n = len(samples)
        if n == 0:
            self.grip_events = []
            return _empty(0, self.baselines.n)
        fl = fi.tolist()
        t = samples.t
        tl = t.tolist()
        fingers = self.fingers
        raw_v: FloatArray = np.multiply(samples.counts, self._vpc, dtype=np.float64)
        d = self.depth.at(t)
        if self._channels is not None:
            tax_in = raw_v.take(self._channels, axis=1)  # C order: the baseline's sums
            sat = samples.saturated[:, self._channels]
        else:
            tax_in = np.empty((n, self.baselines.n))
            sat = np.empty((n, self.baselines.n), bool)
            for k, rows in _rows_of(fi, fl):
                tax_in[rows] = fingers[k].fmap.taxel_volts(raw_v[rows])
                sat[rows] = samples.saturated[rows][:, fingers[k].channels]
        stuck = self.stuck.apply(t, fi, tax_in, sat, fl, tl)
        b = self.last_baseline = self.baselines.update(t, tax_in, fi, d.transient)
        if self._fmap is not None:
            images = self._fmap.image(b.taxel_v)
        else:
            images = np.empty((n, *fingers[0].fmap.image_shape), np.float32)
            for k, rows in _rows_of(fi, fl):
                images[rows] = fingers[k].fmap.image(b.taxel_v[rows])
        w, ood_rows, no_model = self._estimate(images, b.taxel_v, fi, b.contact)
        if ood_rows is not None:  # held over its window, and only while in contact
            ood_rows = self.ood_hold.apply(t, fi, ood_rows) & b.contact
        wf = self.filter.apply(w, fl if len(fingers) > 1 else None)
        # stale: against the finger's previous sample (none before the first)
        stale_s = self.cfg.flags.stale_s
        prev: list[float | None] = [f.last_t for f in fingers]
        last: dict[int, int] = {}
        gaps = []
        for i, (k, x) in enumerate(zip(fl, tl, strict=True)):
            p = prev[k]
            gaps.append(p is not None and x - p > stale_s)
            prev[k] = x
            last[k] = i
        bad = d.fault
        for k, f in enumerate(fingers):
            if f.has_fault_history and k in last:
                rows = fi == k
                fault = np.zeros(n, bool)
                fault[rows] = f.sensor_fault_at(t[rows])
                bad = bad | fault
        mask = self._flags(np.array(gaps, bool), w, b, sat, d.pressure_pa, bad, ood_rows,
                           no_model, stuck)
        if self._drift_p is not None:
            self._drift(t, b.drift_v, fi, mask)
        grip = None
        self.grip_events = []
        if self.grip is not None:
            grip, self.grip_events = self.grip.update(t, fi, wf, b.contact, b.taxel_v)
        counts = np.bincount(fi, minlength=len(fingers)).tolist() if len(last) > 1 else None
        for k, i in last.items():
            f = fingers[k]
            f.last_t = tl[i]
            f.samples += n if counts is None else counts[k]
            f.last_flags = int(mask[i])
            f.last_wrench = tuple(w[i].tolist())
        return WrenchBatch(samples.node, samples.seq, t, raw_v, b.taxel_v, b.baseline_v, w, wf,
                           d.pressure_pa, mask, b.contact, sat, grip)

    def _ood(self, check: OodCheck, taxel_v: FloatArray, w: FloatArray,
             fi: npt.NDArray[np.int64], contact: npt.NDArray[np.bool_],
             ) -> npt.NDArray[np.bool_]:
        """Out of distribution per row (Ṽ's score, or the estimate ``w`` beyond the card's
        bounds), judged only in contact. At rest Ṽ is the
        baseline's noise about zero: no pattern of the skin's to judge, and the calibration
        (loads held on a testbed) has no unloaded rows, so on some cards zero itself
        scores at the threshold (a finger at rest flagged all the time)."""
        if self.ood_grasp is not None:
            hit = self.ood_grasp.flag(check, taxel_v, contact, fi)
            far = check.beyond_range(w)
            return hit if far is None else hit | far
        if contact.all():
            return check.outside(taxel_v, w)
        out = np.zeros(len(contact), bool)
        if contact.any():
            out[contact] = check.outside(taxel_v[contact], w[contact])
        return out

    def _estimate(self, images: npt.NDArray[np.float32], taxel_v: FloatArray,
                  fi: npt.NDArray[np.int64], contact: npt.NDArray[np.bool_],
                  ) -> tuple[FloatArray, npt.NDArray[np.bool_] | None, npt.NDArray[np.bool_]]:
        """Wrenches [N, 4], OOD per row (None: no check ran) and no-model per row, one
        estimator call per distinct model over all its fingers' rows (``fi``: each row's
        finger)."""
        n = images.shape[0]
        models = self._models()
        if len(models) == 1 and models[0][1] is None:  # one model for every finger
            m = models[0][0]
            w = np.asarray(m.estimate(images), dtype=np.float64)
            check = m.ood if self.cfg.flags.ood else None
            ood = None if check is None else self._ood(check, taxel_v, w, fi, contact)
            return w, ood, np.zeros(n, bool)
        group = self._model_of[fi]  # row → index into models, -1: no model
        no_model = group < 0
        w = np.full((n, 4), math.nan)
        ood_rows: npt.NDArray[np.bool_] | None = None
        for j, (m, _) in enumerate(models):
            rows = np.flatnonzero(group == j)
            if rows.shape[0] == 0:
                continue
            w[rows] = np.asarray(m.estimate(images[rows]), dtype=np.float64)
            check = m.ood if self.cfg.flags.ood else None
            if check is not None:
                if ood_rows is None:
                    ood_rows = np.zeros(n, bool)
                ood_rows[rows] = self._ood(check, taxel_v[rows], w[rows], fi[rows],
                                            contact[rows])
        return w, ood_rows, no_model

    def _drift(self, t: FloatArray, drift_v: FloatArray, fi: npt.NDArray[np.int64],
               mask: npt.NDArray[np.int64]) -> None:
        """``taxel_drift`` on the rows of fingers with patterns after their last tare
        (``drift_v``: each row's drift baseline), all fingers in one pass."""
        assert self._drift_p is not None
        bs = self.baselines
        limit = self._drift_limit[fi]
        rows = np.flatnonzero((limit < math.inf) & (t > np.asarray(bs.tare_after)[fi]))
        if rows.shape[0]:
            f = fi[rows]
            r = baseline_inconsistency(drift_v[rows] - bs.tare_v[f], self._drift_p[f])
            hit = (np.abs(r) > limit[rows, None]).any(axis=1)
            mask[rows[hit]] |= _B_DRIFT

    def _stack_drift(self) -> None:
        checks = [f.drift for f in self.fingers]
        if all(c is None for c in checks):
            self._drift_p = None
            return
        k = max(c.patterns.shape[1] for c in checks if c is not None)
        self._drift_p = np.zeros((len(checks), self.baselines.n, k))
        self._drift_limit = np.full(len(checks), math.inf)
        for j, c in enumerate(checks):
            if c is not None:
                self._drift_p[j, :, :c.patterns.shape[1]] = c.patterns
                self._drift_limit[j] = c.limit_v

    def _models(self) -> list[tuple[FingerModel, int | None]]:
        """The distinct models (by identity), each with None when every finger has it;
        sets ``_model_of`` (finger → index, -1: no model). Cached until ``set_model``."""
        if self._model_list is None:
            distinct: dict[int, int] = {}
            found: list[FingerModel] = []
            of = np.full(len(self.fingers), -1, np.int64)
            for k, f in enumerate(self.fingers):
                if f.model is not None:
                    of[k] = distinct.setdefault(id(f.model), len(found))
                    if of[k] == len(found):
                        found.append(f.model)
            every = len(found) == 1 and bool((of == 0).all())
            self._model_of = of
            self._model_list = [(m, None if every else j) for j, m in enumerate(found)]
            self._stack_drift()
        return self._model_list

    def _flags(self, gaps: npt.NDArray[np.bool_], w: FloatArray, b: BaselineOut,
               sat: npt.NDArray[np.bool_], depth_pa: FloatArray,
               bad: npt.NDArray[np.bool_], ood: npt.NDArray[np.bool_] | None,
               no_model: npt.NDArray[np.bool_], stuck: npt.NDArray[np.bool_],
               ) -> npt.NDArray[np.int64]:
        conds = [sat.any(axis=1), (np.abs(w) > self._limits).any(axis=1), gaps, b.unsettled,
                 np.isnan(depth_pa), bad, b.contact, no_model, stuck]
        if ood is None:
            return np.asarray(_CONDITION_BITS @ np.array(conds))
        conds.append(ood)
        return np.asarray(_CONDITION_BITS_OOD @ np.array(conds))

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
                       np.zeros(n, np.int64), np.zeros(n, bool), np.zeros((n, n_tax), bool),
                       GripColumns.empty(n))


_B_SAT = np.int64(BIT[Flag.SATURATED])
_B_OVERLOAD = np.int64(BIT[Flag.OVERLOAD])
_B_STALE = np.int64(BIT[Flag.STALE])
_B_UNSETTLED = np.int64(BIT[Flag.BASELINE_UNSETTLED])
_B_DEPTH = np.int64(BIT[Flag.DEPTH_UNKNOWN])
_B_FAULT = np.int64(BIT[Flag.SENSOR_FAULT])
_B_CONTACT = np.int64(BIT[Flag.CONTACT])
_B_OOD = np.int64(BIT[Flag.OUT_OF_DISTRIBUTION])
_B_NO_MODEL = np.int64(BIT[Flag.NO_MODEL])
_B_DRIFT = np.int64(BIT[Flag.TAXEL_DRIFT])
_B_STUCK = np.int64(BIT[Flag.TAXEL_STUCK])
_CONDITION_BITS = np.array([_B_SAT, _B_OVERLOAD, _B_STALE, _B_UNSETTLED, _B_DEPTH, _B_FAULT,
                            _B_CONTACT, _B_NO_MODEL, _B_STUCK], np.int64)
_CONDITION_BITS_OOD = np.append(_CONDITION_BITS, _B_OOD)


def _rows_of(fi: npt.NDArray[np.int64], fl: list[int],
             ) -> list[tuple[int, npt.NDArray[np.intp]]]:
    """Each finger present and its rows (for fingers that differ in wiring or cells)."""
    return [(k, np.flatnonzero(fi == k)) for k in sorted(set(fl))]
