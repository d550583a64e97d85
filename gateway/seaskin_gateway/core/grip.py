"""Grasp state, grip margin and slip, per sample: the pure core's last stage.

Every processed sample gets :class:`GripColumns` (one row per row of the call, in input
order) and the call's :class:`GripEvent` list (slip onsets, re-sticks, releases, drops).
The labels of the codes are ``core.schema``'s ``GRASP_STATES`` and ``SLIP_STATES`` (in
code order). The grasp state runs free → contact → holding → slipping → released | dropped:

* ``free``: the skin is unloaded (no contact);
* ``contact``: loaded, but too lightly (|fz| < ``grip.min_fz``) to call it a grasp;
* ``holding``: a grasp with tangential load inside the friction limit;
* ``slipping``: the object moves on the skin (gross slip);
* ``released``: the contact ended while holding (the gripper opened);
* ``dropped``: the contact ended during or right after gross slip (the object fell).

``released`` and ``dropped`` last one sample each; the next is ``free`` (or a new
contact). ``margin`` is 0..1 (1: far from slip, 0: at the friction limit) while in
``contact``/``holding``/``slipping``, NaN otherwise; ``confidence`` 0..1 says how much
of the margin rests on measurement rather than on the prior μ.

:class:`FrictionCone` is today's rule (a fixed μ, ``core.alarms``) written as a margin:
1 − |f_t| / (μ·|fz|). It is the baseline a slip detector is judged against.
:class:`SlipDetector` is the skin's slip detector (``[grip] detector = "slip"``, the
default; docs/grip.md); :func:`make_grip` builds the one the config names.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from .gateway_config import GripConfig

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class GraspState(IntEnum):
    FREE = 0
    CONTACT = 1
    HOLDING = 2
    SLIPPING = 3
    RELEASED = 4
    DROPPED = 5

    @property
    def label(self) -> str:
        return self.name.lower()


class SlipKind(IntEnum):
    NONE = 0
    INCIPIENT = 1  # partial slip at the patch edge: the grasp still holds
    GROSS = 2  # the object moves


EVENT_KINDS = ("incipient", "slip", "restick", "released", "dropped")
SLIP_MODES = ("linear", "rotational", "")


@dataclass(frozen=True)
class GripColumns:
    """One row per sample: ``state`` (GraspState codes), ``margin`` and ``confidence``
    (0..1, NaN when no grasp), ``slip`` (SlipKind codes)."""

    state: npt.NDArray[np.int8]
    margin: FloatArray
    confidence: FloatArray
    slip: npt.NDArray[np.int8]

    def __len__(self) -> int:
        return int(self.state.shape[0])

    def select(self, rows: npt.NDArray[np.intp]) -> GripColumns:
        return GripColumns(self.state[rows], self.margin[rows], self.confidence[rows],
                           self.slip[rows])

    @staticmethod
    def concat(parts: Sequence[GripColumns]) -> GripColumns:
        cols = {f: np.concatenate([getattr(p, f) for p in parts]) for f in GRIP_FIELDS}
        return GripColumns(**cols)

    @staticmethod
    def empty(n: int) -> GripColumns:
        return GripColumns(np.zeros(n, np.int8), np.full(n, np.nan), np.full(n, np.nan),
                           np.zeros(n, np.int8))


GRIP_FIELDS: tuple[str, ...] = tuple(GripColumns.__dataclass_fields__)


@dataclass(frozen=True)
class GripEvent:
    """A change an operator (or the assist) acts on. ``finger``: the finger's index in
    the config; ``t``: the sample's bus time; ``kind``: one of :data:`EVENT_KINDS`;
    ``mode``: 'linear' or 'rotational' for slips ('' otherwise); ``margin`` at the event."""

    finger: int
    t: float
    kind: str
    mode: str = ""
    margin: float = float("nan")


class FrictionCone:
    """The fixed-μ rule as a margin and a state (see the module docstring).

    ``update`` takes one call's rows: bus times ``t``, finger index per row ``fi``, the
    filtered wrenches [N, 4] and the contact flags; state carries across calls, so the
    result does not depend on how the stream is cut."""

    def __init__(self, n_fingers: int, *, mu: float, min_fz: float) -> None:
        self.mu = float(mu)
        self.min_fz = float(min_fz)
        self._prev_contact = np.zeros(n_fingers, bool)
        self._prev_slip = np.zeros(n_fingers, bool)

    def update(self, t: FloatArray, fi: IntArray, wrench: FloatArray,
               contact: npt.NDArray[np.bool_], taxel_v: FloatArray | None = None,
               ) -> tuple[GripColumns, list[GripEvent]]:
        """``taxel_v`` is accepted (and unused) so the rule and the detector are called
        alike."""
        fz = np.abs(wrench[:, 2])
        shear = np.hypot(wrench[:, 0], wrench[:, 1])
        grasp = contact & (fz >= self.min_fz)
        with np.errstate(divide="ignore", invalid="ignore"):
            margin = np.clip(1.0 - shear / (self.mu * fz), 0.0, 1.0)
        margin = np.where(contact, np.where(grasp, margin, 1.0), np.nan)
        slipping = grasp & (margin <= 0.0)
        state = np.where(contact, GraspState.CONTACT, GraspState.FREE).astype(np.int8)
        state[grasp] = GraspState.HOLDING
        state[slipping] = GraspState.SLIPPING
        events: list[GripEvent] = []
        for k in np.unique(fi).tolist():
            rows = np.flatnonzero(fi == k)
            c = contact[rows]
            s = slipping[rows]
            pc = np.concatenate(([self._prev_contact[k]], c[:-1]))
            ps = np.concatenate(([self._prev_slip[k]], s[:-1]))
            ended = rows[pc & ~c]
            state[ended] = np.where(ps[pc & ~c], GraspState.DROPPED, GraspState.RELEASED)
            for i in rows[s & ~ps].tolist():
                events.append(GripEvent(k, float(t[i]), "slip", "linear", float(margin[i])))
            for i, dropped in zip(ended.tolist(), ps[pc & ~c].tolist(), strict=True):
                events.append(GripEvent(k, float(t[i]), "dropped" if dropped else "released"))
            self._prev_contact[k] = bool(c[-1])
            self._prev_slip[k] = bool(s[-1])
        conf = np.where(np.isnan(margin), np.nan, 0.0)  # the margin rests on the prior μ
        events.sort(key=lambda e: e.t)
        return GripColumns(state, margin, conf, np.where(slipping, SlipKind.GROSS,
                                                         SlipKind.NONE).astype(np.int8)), events


LEARN_TAU_S = 0.05  # the quiet level while a grasp begins (its first min_hold_s)
PEAK_TAU_S = 0.1  # the recent peak friction ratio (μ at a slip's onset) decays so
GATHER_CACHE = 64  # row layouts whose band-energy gather is kept
TORSION_SHAPE = 2.0 / 3.0  # a uniform circular patch of radius a: τ_max = ⅔·μ·fz·a
_FREE, _CONTACT, _HOLDING, _SLIPPING, _RELEASED, _DROPPED = (int(s) for s in GraspState)
_NONE, _INCIPIENT, _GROSS = (int(s) for s in SlipKind)


class SlipDetector:
    """Per finger: a slip detector and the grasp state machine (see docs/grip.md).

    What it uses, per sample of a finger in contact (all from the skin):

    * **friction margin** 1 − |f_t| / (μ̂·|fz|), μ̂ the finger's friction estimate: it
      starts at ``mu``; at each gross slip it moves toward the peak |f_t|/|fz| just
      before the onset (decaying, 0.1 s: the static limit; weight 1/(slips + 2), at
      least ``mu_gain``), clipped to ``mu_min``..``mu_max``; a load held beyond it
      without slipping raises it (μ is at least that) and flags incipient slip;
    * **rotational margin** 1 − |τz| / (⅔·μ̂·|fz|·a), a = ``patch_radius_mm``;
    * **band energy**: Σ over taxels of the slope's reversal max(0, −ΔV[n]·ΔV[n−1]) of
      the baseline-subtracted volts (ramps and servo PWM steps give none), smoothed with
      ``hf_tau_s``, against the finger's quiet level (a slow mean of its logarithm while
      holding without slip, ``quiet_tau_s``, each step at most ``hf_on`` × the level;
      learnt in the first ``min_hold_s`` of a grasp; at least what white noise of
      ``hf_floor_v`` rms on every taxel gives): the micro-vibration of gross slip;
    * **shear pattern change**: the shear taxels' volts ÷ |all taxels' volts|, its
      distance from the settled pattern (learnt in the first ``pattern_settle_s`` of holding,
      then following with ``pattern_ref_tau_s``), smoothed with ``pattern_tau_s``:
      partial slip at the patch edge redistributes the shear;
    * **kinetic drop**: |f_t|/|fz| (or the torsional ratio) fallen by ``drop_frac`` and
      ``drop_min`` within ``drop_s``, the squeeze not firmer: static friction let go
      (with incipient slip flagged; by ``drop_alone_frac`` without, if the fall also
      exceeds ``drop_noise_k`` × its rms while holding: thruster vibration moves the
      ratios too, learnt like the quiet level).

    * **limit surface**: the friction and rotational ratios share one limit,
      |(|f_t|/fz, |τz|/(⅔·a·fz))| ≤ μ (a sphere in the generalised load, as for a disc
      patch), so the friction margin is 1 − that norm / μ̂;
    * **kink**: a kinetic drop counts only if the ratio fell in the ``drop_s`` before by
      at most ``kink_frac`` of its fall now (a load already falling is no slip);
    * **fingers together** (``fuse_fingers``): they hold one object, so another finger's
      gross slip (within ``fuse_s`` of its onset) is slip on a finger with incipient slip
      flagged or its own fall of the ratio by ``drop_frac`` and ``fuse_min``.

    The margin is the least of the limit-surface and pattern margins
    (1 − change / ``pattern_scale``), 0..1. **Incipient** slip: margin ≤
    ``incipient_margin`` while holding. **Gross** slip (onset event ``slip``), after
    ``min_hold_s`` of holding: band energy ≥ ``hf_on`` × quiet with the margin ≤
    ``slip_margin``, or the kinetic drop with incipient slip flagged, or a kinetic drop
    of ``drop_alone_frac`` alone; it ends
    (``restick``) after ``restick_s`` below ``hf_off`` × quiet, or after ``max_slip_s``
    still held (vibration, not slip: the quiet level is set to it).
    Contact lost while slipping or within ``drop_window_s`` after it is ``dropped``,
    otherwise ``released``. ``confidence`` = slips / (slips + ``confidence_slips``).

    The state per finger is a handful of floats; the decision runs over each finger's
    rows in order (plain floats), the features over the whole call (numpy), so any
    cutting of the stream gives the same bits.
    """

    def __init__(self, n_fingers: int, cfg: GripConfig, *, shear: Sequence[int],
                 n_taxels: int, rate_hz: float = 500.0) -> None:
        self.cfg = cfg
        self.n_fingers = n_fingers
        self.shear = np.asarray(list(shear), dtype=np.intp)
        self._shear = [int(i) for i in shear]
        self.n_taxels = int(n_taxels)
        dt = 1.0 / float(rate_hz)
        self._a_hf = 1.0 - math.exp(-dt / cfg.hf_tau_s)
        self._a_q = 1.0 - math.exp(-dt / cfg.quiet_tau_s)
        self._a_pat = 1.0 - math.exp(-dt / cfg.pattern_tau_s)
        self._a_learn = 1.0 - math.exp(-dt / LEARN_TAU_S)
        self._a_ref = 1.0 - math.exp(-dt / cfg.pattern_ref_tau_s)
        # white noise of hf_floor_v rms on every taxel: E max(0, −Δv[n]·Δv[n−1]) is
        # σ²·(1 + 2/π)/2 ≈ 0.82 σ² a taxel (Δv of white noise: variance 2σ², ρ = −½)
        self._floor = math.log(0.82 * self.n_taxels * cfg.hf_floor_v ** 2)
        self._log_on = math.log(cfg.hf_on)
        self._log_off = math.log(cfg.hf_off)
        self._torsion = TORSION_SHAPE * cfg.patch_radius_mm * 1e-3
        f = n_fingers
        # the taxel rows before each finger's next (for the second difference)
        self._prev = np.zeros((2 * f, self.n_taxels))
        self._gather: dict[tuple[int, ...], npt.NDArray[np.intp]] = {}
        self._n_prev = [0] * f  # rows seen, up to 2
        self._primed = False  # every finger has two rows before
        self.mu = [float(cfg.mu)] * f  # the friction estimate per finger
        self.slips = [0] * f  # gross slips seen (the μ estimate's evidence)
        self._state = [_FREE] * f
        self._ef = [0.0] * f  # smoothed band energy (V²)
        self._quiet = [self._floor] * f  # log quiet level
        self._pat = [0.0] * f  # smoothed pattern change
        self._ref: list[list[float] | None] = [None] * f  # the settled shear pattern
        self._t_hold = [math.nan] * f  # when holding began (NaN: not holding)
        self._t_calm = [math.nan] * f  # slipping: when the band energy fell below hf_off
        self._t_slip = [-math.inf] * f  # when the last gross slip ended (or now, if on)
        self._t_slip_on = [-math.inf] * f  # when the last gross slip began
        self._hist: list[deque[tuple[float, float, float, float]]] = [deque() for _ in range(f)]
        self._drop_n = max(1, round(cfg.drop_s * rate_hz))
        self._incipient = [False] * f
        self._peak = [0.0] * f  # recent peak |f_t|/|fz| (decays with PEAK_TAU_S)
        self._decay = math.exp(-dt / PEAK_TAU_S)
        self._vn = [0.0] * f  # mean square of the ratios' fall within drop_s, holding
        c = cfg  # the decision's constants, unpacked once a call (cfg is frozen)
        self._consts = (
            c.min_fz, c.pattern_settle_s, c.min_hold_s, c.incipient_margin, c.slip_margin,
            c.restick_s, c.drop_window_s, c.pattern_scale, c.pattern_min_v,
            c.confidence_slips, c.mu_min, c.mu_max, c.mu_gain, self._a_hf, self._a_q,
            self._a_pat, self._floor, self._a_learn, c.max_slip_s, self._log_on,
            self._log_off, self._torsion, self._decay, self._a_ref, self._a_learn,
            self._drop_n, c.drop_frac, c.drop_min, c.drop_alone_frac, c.drop_noise_k ** 2,
            c.drop_alone_min, c.fuse_fingers, c.fuse_s, c.fuse_min, self.n_fingers,
            c.kink_frac, c.fuse_incipient, c.drop_max_frac)

    # -- features over a call ---------------------------------------------------------
    def _band_energy(self, v: FloatArray, fl: list[int], out: FloatArray) -> None:
        """Into ``out[0]``: the band energy of each row of ``v``, Σ over taxels of the
        slope's reversal, max(0, −Δv[n]·Δv[n−1]), with its finger's two rows before (0
        for a finger's first two rows ever); into ``out[1]``: Σ v² of each row (the
        shear pattern's norm, squared). Vibration reverses the slope every half period;
        a load ramp, or the steps of a servo's PWM, does not."""
        n = len(fl)
        key = tuple(fl)
        idx = self._gather.get(key)
        if idx is None:
            idx = self._gather_of(fl)
        # rows of x: each finger's two rows before this call (2k: older, 2k + 1), then v;
        # one gather: each row's row before, the one before that, the rows carried on
        x = np.concatenate((self._prev, v))
        g = x[idx]
        p1 = g[:n]
        # the slope turning: −Δv[n]·Δv[n−1] where it is > 0 (steps and ramps give none),
        # and v², summed over each row's taxels in one reduction (one order, every call)
        both = np.empty((2, *v.shape))
        np.multiply(np.subtract(v, p1), np.subtract(g[n:2 * n], p1), out=both[0])
        np.maximum(both[0], 0.0, out=both[0])
        np.multiply(v, v, out=both[1])
        np.add.reduce(both, axis=2, out=out)
        if not self._primed:
            seen = self._n_prev
            early = []
            for j, k in enumerate(fl):
                if seen[k] < 2:
                    early.append(j)
                    seen[k] += 1
            out[0, early] = 0.0
            self._primed = min(seen) >= 2
        self._prev = g[2 * n:]

    def _gather_of(self, fl: list[int]) -> npt.NDArray[np.intp]:
        """The gather of :meth:`_band_energy` for a call whose rows are of fingers ``fl``
        (cached: a live loop's turns repeat a few layouts)."""
        f = self.n_fingers
        last2 = list(range(0, 2 * f, 2))
        last = list(range(1, 2 * f, 2))
        i1 = []
        i2 = []
        for j, k in enumerate(fl):
            i1.append(last[k])
            i2.append(last2[k])
            last2[k] = last[k]
            last[k] = 2 * f + j
        keep = [i for pair in zip(last2, last, strict=True) for i in pair]
        idx = np.asarray(i1 + i2 + keep, dtype=np.intp)
        if len(self._gather) >= GATHER_CACHE:
            self._gather.clear()
        self._gather[tuple(fl)] = idx
        return idx

    # -- the work ---------------------------------------------------------------------
    def update(self, t: FloatArray, fi: IntArray, wrench: FloatArray,
               contact: npt.NDArray[np.bool_], taxel_v: FloatArray | None = None,
               ) -> tuple[GripColumns, list[GripEvent]]:
        """One call's rows (bus times ``t``, finger index ``fi``, filtered wrenches
        [N, 4], contact, baseline-subtracted taxel volts [N, n]) → columns and events."""
        n = t.shape[0]
        events: list[GripEvent] = []
        if n == 0:
            return GripColumns.empty(0), events
        if taxel_v is None:
            taxel_v = np.zeros((n, self.n_taxels))
        v = np.ascontiguousarray(taxel_v, dtype=np.float64)
        w = np.asarray(wrench, dtype=np.float64)
        fl = fi.tolist()
        # the per-row inputs of the decision as one array, one conversion to floats:
        # band energy, Σ v² of the taxels (its root, the shear pattern's norm, and the
        # pattern itself are made in the loop, only for the rows that use them), |f_t|;
        # |fz| and |τz| in the loop from the wrench's rows
        cols = np.empty((3, n))
        self._band_energy(v, fl, cols[:2])
        np.hypot(w[:, 0], w[:, 1], out=cols[2])
        e, ss, ft = cols.tolist()
        out = self._run(t.tolist(), fl, contact.tolist(), w.tolist(), ft, e, ss, v, events)
        state, margin, conf, slip = out
        codes = np.array(state + slip, np.int8)  # flat lists: one conversion each
        reals = np.array(margin + conf, np.float64)
        return GripColumns(codes[:n], reals[:n], reals[n:], codes[n:]), events

    def _run(self, t: list[float], fl: list[int], contact: list[bool],
             wr: list[list[float]], ft: list[float], e: list[float], ss: list[float],
             v: FloatArray, events: list[GripEvent],
             ) -> tuple[list[int], list[float], list[float], list[int]]:
        (min_fz, settle, min_hold, inc_m, slip_m, restick, drop_w, pat_scale, pat_min,
         conf_k, mu_min, mu_max, mu_gain, a_hf, a_q, a_pat, floor, a_learn, max_slip,
         log_on, log_off, tors, decay, a_ref, a_ref_learn, drop_n, drop_frac, drop_min,
         drop_alone, noise_k2, drop_amin, fuse, fuse_s, fuse_min, nf, kink, fuse_inc,
         drop_max) = self._consts
        S, EF, Q, PAT = self._state, self._ef, self._quiet, self._pat
        MU, SLIPS, REF = self.mu, self.slips, self._ref
        THOLD, TCALM, TSLIP, INC = self._t_hold, self._t_calm, self._t_slip, self._incipient
        PK, TSTART, HIST, VN = self._peak, self._t_slip_on, self._hist, self._vn
        m = len(t)
        st_l = [0] * m
        mg_l = [math.nan] * m
        cf_l = [math.nan] * m
        sl_l = [0] * m
        log, sqrt, nan, dist = math.log, math.sqrt, math.nan, math.dist
        shear = self._shear
        rows: list[list[float]] | None = None  # v as floats, once a row needs its pattern
        for j in range(m):
            k = fl[j]
            ti = t[j]
            st = S[k]
            ef = EF[k] + a_hf * (e[j] - EF[k])
            EF[k] = ef
            q = Q[k]
            x_ef = log(ef) if ef > 0.0 else -math.inf
            lr = x_ef - (q if q > floor else floor)
            if not contact[j]:
                if st in (_CONTACT, _HOLDING, _SLIPPING):
                    dropped = st == _SLIPPING or ti - TSLIP[k] < drop_w
                    st = _DROPPED if dropped else _RELEASED
                    events.append(GripEvent(k, ti, "dropped" if dropped else "released"))
                else:
                    st = _FREE
                S[k], INC[k], PAT[k], THOLD[k], REF[k] = st, False, 0.0, nan, None
                st_l[j] = st
                continue
            wj = wr[j]
            f_z = abs(wj[2])
            grasp = f_z >= min_fz
            mu = MU[k]
            if grasp:
                r_lin = ft[j] / f_z
                r_rot = abs(wj[3]) / (f_z * tors)
                # the limit surface: linear and torsional load share one friction limit,
                # |(f_t, τz/(⅔a))| ≤ μ·fz (a sphere in the generalised load)
                r_c = sqrt(r_lin * r_lin + r_rot * r_rot)
                pk = PK[k] * decay
                PK[k] = pk = r_c if r_c > pk else pk
                hist = HIST[k]  # the ratios drop_n and 2·drop_n samples ago
                hist.append((r_lin, r_rot, f_z, r_c))
                if len(hist) > 2 * drop_n:
                    pre = hist.popleft()
                    old_lin, old_rot, old_fz, old_c = hist[drop_n - 1]
                    # a kink, not a slope: static friction lets go from a load that
                    # rose or held; a load that was already falling (a surge receding)
                    # falls on smoothly. What the ratio fell in the drop_s before, at
                    # most kink_frac of its fall now (and nothing falls while unknown)
                    kink_l = kink * (old_lin - r_lin) - (pre[0] - old_lin)
                    kink_r = kink * (old_rot - r_rot) - (pre[1] - old_rot)
                    kink_c = kink * (old_c - r_c) - (pre[3] - old_c)
                else:
                    old_lin, old_rot, old_fz, old_c = r_lin, r_rot, f_z, r_c
                    kink_l = kink_r = kink_c = -1.0
                fall = old_lin - r_lin
                fall_r = old_rot - r_rot
                # how much the ratios move within drop_s (the noise gate's measure)
                fl2 = fall * fall + fall_r * fall_r
                fall = fall if kink_l >= 0.0 else 0.0
                fall_r = fall_r if kink_r >= 0.0 else 0.0
                fall_c = old_c - r_c if kink_c >= 0.0 else 0.0
                # not a firmer squeeze (that lowers the ratios too)
                firm = f_z <= 1.02 * old_fz
                # (it counts only with incipient slip flagged: not looked at without)
                kinetic = INC[k] and firm and (
                    (fall >= drop_min and fall >= drop_frac * old_lin)
                    or (fall_r >= drop_min and fall_r >= drop_frac * old_rot)
                    or (fall_c >= drop_min and fall_c >= drop_frac * old_c))
                # a large drop needs no incipient flag first (the onset cue alone), if
                # it stands out of how much the ratios move while holding (vibration)
                vn = VN[k]
                # static → kinetic: μk is a good share of μs (a fall by more than
                # drop_max_frac is the load itself moving: a tone of the flow)
                onset = firm and fl2 >= noise_k2 * vn and (
                    (fall >= drop_amin and drop_max * old_lin >= fall >= drop_alone * old_lin)
                    or (fall_r >= drop_amin
                        and drop_max * old_rot >= fall_r >= drop_alone * old_rot))
                m_lin = 1.0 - r_lin / mu
                m_rot = 1.0 - r_rot / mu
                m_c = 1.0 - r_c / mu
                # the other fingers hold the same object: one of them slipping makes a
                # fall here (by drop_frac, out of the ratios' noise) this finger's slip
                fused = firm and fl2 >= noise_k2 * vn and (
                    fall >= drop_frac * old_lin or fall_r >= drop_frac * old_rot
                    or fall_c >= drop_frac * old_c) and (
                    fall >= fuse_min or fall_r >= fuse_min or fall_c >= fuse_min)
            else:
                r_lin = r_rot = r_c = 0.0
                m_lin = m_rot = m_c = 1.0
                kinetic = onset = fused = False
                fl2 = -1.0
                if HIST[k]:
                    HIST[k].clear()
            pat = PAT[k]
            ref = REF[k]
            s_n = sqrt(ss[j])  # |all taxels' volts|
            patj: list[float] | None = None
            if s_n >= pat_min:  # the shear pattern: the shear taxels ÷ the norm
                if rows is None:
                    rows = v.tolist()
                vj = rows[j]
                d_n = s_n if s_n > 1e-300 else 1e-300  # a zero row: 0, as by anything
                patj = [vj[i] / d_n for i in shear]
                if ref is not None:  # against its own settled pattern
                    pat += a_pat * (dist(patj, ref) - pat)
                    PAT[k] = pat
            m_pat = 1.0 - pat / pat_scale
            mg = m_pat if m_pat < m_c else m_c
            mg = 0.0 if mg < 0.0 else (1.0 if mg > 1.0 else mg)
            inc = INC[k]
            if st == _SLIPPING:
                TSLIP[k] = ti
                if ti - TSTART[k] >= max_slip:  # still held: not slip but vibration
                    Q[k] = x_ef if ef > 0.0 else q
                    st, THOLD[k], PAT[k], inc = (_HOLDING if grasp else _CONTACT), ti, 0.0, False
                    REF[k] = None
                    events.append(GripEvent(k, ti, "restick", "", mg))
                elif lr < log_off and m_c > 0.0:
                    if TCALM[k] != TCALM[k]:  # NaN: calm starts now
                        TCALM[k] = ti
                    if ti - TCALM[k] >= restick:
                        st = _HOLDING if grasp else _CONTACT
                        THOLD[k] = ti if grasp else nan
                        PAT[k], inc, REF[k] = 0.0, False, None
                        events.append(GripEvent(k, ti, "restick", "", mg))
                else:
                    TCALM[k] = nan
            elif grasp:
                if st != _HOLDING:
                    st, THOLD[k], PAT[k], inc, REF[k] = _HOLDING, ti, 0.0, False, None
                held = ti - THOLD[k]
                if patj is not None:  # the reference: the settled pattern
                    ref = REF[k]
                    if ref is None:
                        REF[k] = patj
                    else:
                        a = a_ref_learn if held < settle else a_ref
                        REF[k] = [ri + a * (pi - ri) for pi, ri in zip(patj, ref,
                                                                        strict=True)]
                other = False
                if fuse and (fused or (inc and fuse_inc)) and held >= min_hold:
                    for o in range(nf):
                        if o != k and S[o] == _SLIPPING and ti - TSTART[o] <= fuse_s:
                            other = True
                            break
                if held >= min_hold and ((lr >= log_on and mg <= slip_m)
                                         or (inc and kinetic and fl2 >= noise_k2 * VN[k])
                                         or onset or other):
                    rot = m_rot < m_lin
                    st, TCALM[k], TSLIP[k], inc = _SLIPPING, nan, ti, False
                    TSTART[k] = ti
                    events.append(GripEvent(k, ti, "slip", "rotational" if rot else "linear",
                                            mg))
                    seen = PK[k]  # the static limit: the peak just before
                    n_s = SLIPS[k]
                    gain = 1.0 / (n_s + 2.0)
                    gain = mu_gain if gain < mu_gain else gain
                    mu = mu + gain * (seen - mu)
                    MU[k] = mu_max if mu > mu_max else (mu_min if mu < mu_min else mu)
                    SLIPS[k] = n_s + 1
                elif held >= min_hold and m_c <= 0.0 and mu < mu_max:
                    # beyond the estimated limit, yet no slip: μ is at least this much
                    mu = r_c
                    MU[k] = mu_max if mu > mu_max else mu
                    if not inc:
                        inc = True
                        events.append(GripEvent(k, ti, "incipient", "rotational"
                                                if r_rot > r_lin else "linear", 0.0))
                elif not inc and mg <= inc_m and held >= min_hold:
                    inc = True
                    events.append(GripEvent(k, ti, "incipient",
                                            "rotational" if r_rot > r_lin
                                            else "linear", mg))
                elif inc and mg > inc_m + 0.1:
                    inc = False
            elif st != _CONTACT:
                st, THOLD[k], PAT[k], inc, REF[k] = _CONTACT, nan, 0.0, False, None
            if st == _HOLDING and not inc:
                first = ti - THOLD[k] < min_hold  # the grasp's first: learn its vibration
                if ef > 0.0:
                    if first:
                        Q[k] = q + a_learn * (x_ef - q)
                    else:  # holding, nothing slipping (a burst moves it little)
                        Q[k] = q + a_q * ((x_ef if x_ef < q + log_on else q + log_on) - q)
                if fl2 >= 0.0:  # how much the ratios move within drop_s while holding
                    vn = VN[k]
                    VN[k] = vn + (a_learn if first else a_q) * (
                        (fl2 if fl2 < noise_k2 * vn or first else noise_k2 * vn) - vn)
            S[k], INC[k] = st, inc
            st_l[j] = st
            mg_l[j] = 0.0 if st == _SLIPPING else mg
            n_s = SLIPS[k]
            cf_l[j] = n_s / (n_s + conf_k)
            sl_l[j] = _GROSS if st == _SLIPPING else (_INCIPIENT if inc else _NONE)
        return st_l, mg_l, cf_l, sl_l


def make_grip(cfg: GripConfig, n_fingers: int, *, shear: Sequence[int], n_taxels: int,
              rate_hz: float = 500.0) -> FrictionCone | SlipDetector:
    """The grip stage ``cfg.detector`` names: the slip detector or the fixed-μ rule."""
    if cfg.detector == "cone":
        return FrictionCone(n_fingers, mu=cfg.mu, min_fz=cfg.min_fz)
    return SlipDetector(n_fingers, cfg, shear=shear, n_taxels=n_taxels, rate_hz=rate_hz)
