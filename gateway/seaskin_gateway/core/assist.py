"""The assist to the gripper (``[grip] assist``): what to do about a grasp that slips.

Pure: no clock, no I/O. The caller hands in every input with its time ``now`` (one clock
for all: the live wiring uses the monotonic clock, the closed-loop evaluation the
simulator's) and carries out the :class:`Action` s it gets back (``gateway/assist.py``
sends them over MAVLink; ``host/grip/assist_eval.py`` sets the simulated servo).

* ``off``: nothing, ever.
* ``advise``: a text per finger when it slips or its margin runs low (``"f1 slipping:
  tighten"``, ``"f0 incipient slip: tighten"``, ``"f2 grip margin 0.12: tighten"``), at
  most one per finger every ``advice_interval_s``.
* ``servo``: a PWM target for the gripper's servo, one bounded step (≤ ``pwm_step_us``)
  from the current PWM toward ``pwm_closed_us``, at most ``rate_hz`` commands a second,
  only while a grasp slips (incipient or gross) or its margin is below ``low_margin``,
  never once any finger's |fz| is at or above ``force_ceiling_n`` less
  ``ceiling_margin`` (room for the estimate's error and the servo's lag; above the
  ceiling itself: one step back toward open, never past the PWM the assist took the
  grasp over at). A step is cut so that neither the force rise this grasp's steps
  showed (the most per µs; forgotten when the grasp ends or the assist stands down: the
  next object and squeeze are their own) nor the line through the pilot's squeeze
  (force ∝ travel from ``pwm_open_us``) carries |fz| past that.
  With the gripper **calibrated** (``servo_force_n``: its force per finger at
  ``pwm_closed_us``, force ∝ travel from ``pwm_open_us`` and never above it) the stop
  is on the force the assist commands instead, at most ``force_ceiling_n`` / (1 +
  ``servo_force_tolerance``), whatever the estimate reads: the skin's fz reads both
  high (one finger's fz moving with a pull's shear) and low (a grasp's estimate 1–3 N
  under the truth at high load) on the tuning seeds, so neither way can it carry the
  squeeze past the ceiling. The estimate keeps one say: when every grasping finger
  reads above ``force_ceiling_n`` itself (one finger's may read high with the shear;
  the one that reads least read at most 0.25 N above the true force on the tuning
  seeds while the assist held the calibrated stop), the calibration is wrong and the
  rest of the grasp goes by the estimate (backing off above the ceiling, stopping at
  ``ceiling_margin`` below it).

The servo assist **stands down at once** — no further command — when the pilot commands
the gripper (:meth:`GripAssist.pilot`: the wiring calls it for a DO_SET_SERVO on the
channel or a DO_GRIPPER from anyone else, or :meth:`GripAssist.servo_output` for a
servo output the assist did not command), on a sensor fault (``sensor_fault``,
``no_model``, ``taxel_stuck`` or ``taxel_drift`` flags), on stale data (the ``stale``
flag, or no samples for ``stale_s``) and on a lost link (no autopilot HEARTBEAT within
``link_timeout_s``; before the first one it waits). It re-arms when the cause has
cleared (a drifting taxel's flag holds until the finger is tared again), the pilot's
commands have settled (none for ``settle_s``) and, if the assist had been squeezing that
grasp or the cause was not the pilot, once the grasp has ended (every finger free). The servo
position is known from SERVO_OUTPUT_RAW or the assist's own last command; while it is
unknown the assist does not command (it would not know which way "one step" goes).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .flags import BIT
from .gateway_config import GripConfig
from .grip import GraspState, GripColumns, GripEvent, SlipKind
from .types import Flag

ASSIST_STATES = ("off", "armed", "active", "stood_down")
# the wrench cannot be trusted: a sensor fault, no model, a taxel that stopped reading
# or whose zero walks (its force reads biased by it: the margin too); the reason told
_FAULTS = ((Flag.SENSOR_FAULT, "sensor fault"), (Flag.NO_MODEL, "no wrench (no model)"),
           (Flag.TAXEL_STUCK, "a taxel stuck"), (Flag.TAXEL_DRIFT, "a taxel drifting"))
_FAULT_BITS = sum(BIT[f] for f, _ in _FAULTS)
_STALE_BIT = BIT[Flag.STALE]
_GRASPING = (GraspState.CONTACT, GraspState.HOLDING, GraspState.SLIPPING)
OUR_PWM_TOLERANCE_US = 2  # a servo output this close to a commanded value is ours
_OURS_KEPT_S = 5.0  # commanded values recognised in SERVO_OUTPUT_RAW for this long


@dataclass(frozen=True)
class ServoCommand:
    """Set the gripper's servo (MAV_CMD_DO_SET_SERVO: param1 channel, param2 PWM)."""

    t: float
    channel: int
    pwm_us: int
    reason: str  # e.g. "f1 slipping" or "f0 above the ceiling: back off"


@dataclass(frozen=True)
class Advice:
    """A text to the pilot (STATUSTEXT); ``finger`` '' for the assist's own notices."""

    t: float
    finger: str
    text: str
    severity: int = 5  # MAV_SEVERITY_NOTICE (stand-downs: 4, WARNING)


Action = ServoCommand | Advice


@dataclass
class _Finger:
    state: int = int(GraspState.FREE)
    slip: int = int(SlipKind.NONE)
    margin: float = math.nan
    last_advice: float = -math.inf


@dataclass
class AssistStatus:
    mode: str
    state: str
    reason: str = ""
    pwm_us: int | None = None  # the servo's PWM as the assist knows it (None: unknown)
    commands: int = 0
    advice: int = 0
    stand_downs: int = 0
    max_fz_n: float = 0.0  # the most |fz| seen while the assist was squeezing
    extra: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        return {"mode": self.mode, "state": self.state, "reason": self.reason,
                "pwm_us": self.pwm_us, "commands": self.commands, "advice": self.advice,
                "stand_downs": self.stand_downs, "max_fz_n": round(self.max_fz_n, 4)}


class GripAssist:
    """See the module docstring. ``fingers``: names in config order (a GripEvent's and a
    row's finger index). ``stale_s``: no sample this long is stale data."""

    def __init__(self, cfg: GripConfig, fingers: Sequence[str], *, stale_s: float = 0.1
                 ) -> None:
        self.cfg = cfg
        self.mode = cfg.assist
        self.names = list(fingers)
        self.stale_s = float(stale_s)
        self._f = [_Finger() for _ in self.names]
        self._dir = 1 if cfg.pwm_closed_us > cfg.pwm_open_us else -1
        self._pwm: int | None = None  # current servo PWM (known from the link or our own)
        self._ours: list[tuple[float, int]] = []  # (t, pwm) the assist commanded lately
        self._takeover_pwm: int | None = None  # PWM when the assist took this grasp over
        self._last_cmd = -math.inf
        self._last_sample: float | None = None
        self._last_heartbeat: float | None = None
        self._last_pilot = -math.inf
        self._needs_release = False
        self._cause = ""  # "pilot", "fault", "stale", "link"
        self._bad_now = False  # the last call's rows carried a fault or stale flag
        self._fz = 0.0  # the last call's highest |fz| (N)
        self._gain = 0.0  # N per µs toward closed, the most seen this grasp (the headroom)
        self._fz_at_cmd: float | None = None  # |fz| when the last squeeze was commanded
        self._step_at_cmd = 0  # and its step (µs)
        self._k_open = 0.0  # N per µs of travel from open, from the pilot's squeeze (this grasp)
        span = abs(cfg.pwm_closed_us - cfg.pwm_open_us)
        #: the gripper's calibration, N per µs of travel from open (0: none)
        self._k_cal = cfg.servo_force_n / span if span else 0.0
        self._cal_ok = True  # the skin has not contradicted the calibration (this grasp)
        self._free_since: float | None = None  # every finger free since then
        self.status = AssistStatus(self.mode, "off" if self.mode == "off" else "stood_down",
                                   "" if self.mode == "off" else
                                   "waiting for the autopilot's heartbeat")
        if self.mode != "off":
            self._cause = "link"

    # -- what the link says ---------------------------------------------------------------
    def heartbeat(self, now: float) -> None:
        """A HEARTBEAT from the autopilot."""
        self._last_heartbeat = now

    def pilot(self, now: float, what: str) -> list[Action]:
        """The pilot commanded the gripper (``what`` says how, for the status)."""
        self._last_pilot = now
        if self.mode != "servo":
            return []
        if self.status.state == "active":  # the pilot overrides a squeeze: hold off
            self._needs_release = True     # until this grasp has ended
        return self._stand_down(now, "pilot", f"pilot commanded the gripper ({what})",
                                release=self._needs_release)

    def servo_output(self, now: float, pwm_us: int) -> list[Action]:
        """The autopilot's output on the servo channel (SERVO_OUTPUT_RAW). A value the
        assist did not command (nor held before its latest commands: one still in
        flight) is the pilot's."""
        pwm = int(pwm_us)
        self._ours = [(t, p) for t, p in self._ours if now - t <= _OURS_KEPT_S]
        if any(abs(p - pwm) <= OUR_PWM_TOLERANCE_US for _, p in self._ours):
            return []
        known = self._pwm
        self._pwm = self.status.pwm_us = pwm
        self._ours = []
        if known is None or abs(known - pwm) <= OUR_PWM_TOLERANCE_US:
            return []
        return self.pilot(now, f"servo output {pwm} µs, not the assist's")

    # -- the samples ------------------------------------------------------------------------
    def step(self, now: float, fi: npt.NDArray[np.int64], wrench: npt.NDArray[np.float64],
             flags: npt.NDArray[np.int64], grip: GripColumns | None,
             events: Sequence[GripEvent] = ()) -> list[Action]:
        """One call's rows (finger index ``fi``, filtered wrenches [N, 4], flag masks, the
        grip columns) and its grip events, at ``now``."""
        if self.mode == "off" or grip is None or len(fi) == 0:
            return self.tick(now) if self.mode != "off" else []
        self._last_sample = now
        fz = np.abs(wrench[:, 2])
        out: list[Action] = []
        seen: dict[int, str] = {}  # finger → what slipped in this call
        for e in events:
            if e.kind in ("slip", "incipient"):
                seen[e.finger] = "slipping" if e.kind == "slip" else seen.get(
                    e.finger, "incipient slip")
        fz_max = 0.0
        fz_of: dict[int, float] = {}  # each finger's highest |fz| in this call
        # a turn has a few rows: plain lists, not a dozen numpy calls a finger
        states, slips, fzs = grip.state.tolist(), grip.slip.tolist(), fz.tolist()
        last: dict[int, int] = {}
        slipping: set[int] = set()
        incipient: set[int] = set()
        for i, k in enumerate(fi.tolist()):
            last[k] = i
            sl = slips[i]
            if sl == SlipKind.GROSS or states[i] == GraspState.SLIPPING:
                slipping.add(k)
            elif sl == SlipKind.INCIPIENT:
                incipient.add(k)
            v = fzs[i]
            if math.isfinite(v):
                fz_max = max(fz_max, v)
                fz_of[k] = max(fz_of.get(k, 0.0), v)
        margins = grip.margin.tolist()
        for k in sorted(last):
            i = last[k]
            f = self._f[k]
            f.state = int(states[i])
            f.slip = int(slips[i])
            f.margin = float(margins[i])
            if k in slipping:
                seen[k] = "slipping"
            elif k in incipient:
                seen.setdefault(k, "incipient slip")
        grasping = self._grasping()
        if grasping:
            self._free_since = None
        elif self._free_since is None:
            self._free_since = now
        bad = int(np.bitwise_or.reduce(flags)) if len(flags) else 0
        self._bad_now = bool(bad & (_FAULT_BITS | _STALE_BIT))
        self._fz = fz_max
        if self.mode == "advise":
            return self._advise(now, seen)
        if bad & _FAULT_BITS:
            why = next(text for f, text in _FAULTS if bad & BIT[f])
            out += self._stand_down(now, "fault", why, release=self._grasping())
        elif bad & _STALE_BIT:
            out += self._stand_down(now, "stale", "stale data", release=self._grasping())
        out += self.tick(now)
        if self.status.state in ("armed", "active"):
            # the finger that reads least (of those grasping): one finger's estimate may
            # move with the shear, all of them reading high is the squeeze itself
            held = [v for k, v in fz_of.items() if self._f[k].state in _GRASPING]
            out += self._servo(now, seen, fz_max, min(held) if held else 0.0)
        return out

    def tick(self, now: float) -> list[Action]:
        """Time passing without samples: stale data, lost link, re-arming."""
        if self.mode != "servo":
            return []
        out: list[Action] = []
        hb = self._last_heartbeat
        if hb is None or now - hb > self.cfg.link_timeout_s:
            why = ("waiting for the autopilot's heartbeat" if hb is None else
                   f"lost link: no autopilot heartbeat for {now - hb:.1f} s")
            out += self._stand_down(now, "link", why, release=hb is not None
                                    and self._grasping(), notify=hb is not None)
        if self._last_sample is not None and now - self._last_sample > self.stale_s:
            out += self._stand_down(now, "stale", "stale data: no samples",
                                    release=self._grasping())
        if self.status.state == "stood_down":
            self._rearm(now)
        if self.status.state == "active" and not self._grasping():
            self.status.state = "armed"
            self.status.reason = "grasp ended"
            self._takeover_pwm = None
            self._fz_at_cmd = None
            self._k_open = 0.0
            self._gain = 0.0  # the next grasp's object and squeeze are its own
            self._cal_ok = True
        return out

    # -- inside ---------------------------------------------------------------------------
    def _grasping(self) -> bool:
        return any(f.state in _GRASPING for f in self._f)

    def _advise(self, now: float, seen: dict[int, str]) -> list[Action]:
        self.status.state = "armed"
        out: list[Action] = []
        low = self.cfg.low_margin
        for k, f in enumerate(self._f):
            what = seen.get(k)
            if what is None and f.state in _GRASPING and f.margin < low:
                what = f"grip margin {f.margin:.2f}"
            if what is None or now - f.last_advice < self.cfg.advice_interval_s:
                continue
            f.last_advice = now
            self.status.advice += 1
            out.append(Advice(now, self.names[k], f"{self.names[k]} {what}: tighten"))
        return out

    def _servo(self, now: float, seen: dict[int, str], fz_max: float, fz_least: float,
               ) -> list[Action]:
        cfg = self.cfg
        st = self.status
        if st.state == "active":
            st.max_fz_n = max(st.max_fz_n, fz_max)
        if self._pwm is None:
            st.reason = "servo position unknown (no SERVO_OUTPUT_RAW yet)"
            return []
        if now - self._last_cmd < 1.0 / cfg.rate_hz - 1e-9:
            return []
        low = [k for k, f in enumerate(self._f)
               if f.state in _GRASPING and f.margin < cfg.low_margin]
        ceiling = cfg.force_ceiling_n
        if self._k_cal > 0 and self._cal_ok and fz_least > ceiling:
            # every finger reads above the ceiling while the force commanded is below it
            # by the tolerance: the calibration is wrong (this grasp)
            self._cal_ok = False
        calibrated = self._k_cal > 0 and self._cal_ok
        if (not calibrated and fz_max > ceiling and st.state == "active"
                and self._takeover_pwm is not None):
            back = self._pwm - self._dir * cfg.pwm_step_us  # undo the assist's own squeeze
            if self._dir * (back - self._takeover_pwm) < 0:
                back = self._takeover_pwm
            self._fz_at_cmd = None
            if back != self._pwm:
                return [self._command(now, back, f"|fz| {fz_max:.2f} N above the ceiling "
                                                 f"{ceiling:g} N: back off")]
            return []
        limit = ceiling * (1.0 - cfg.ceiling_margin)  # room for the estimate's error and lag
        if not calibrated and fz_max >= limit:
            st.reason = f"at the ceiling ({fz_max:.2f} of {ceiling:g} N)"
            return []
        if not calibrated and self._fz_at_cmd is not None and st.state == "active":
            rise = (fz_max - self._fz_at_cmd) / max(1, self._step_at_cmd)
            self._gain = max(self._gain, rise)  # what the last step did to the grip force
        why = next((f"{self.names[k]} {w}" for k, w in seen.items()), None)
        if why is None and low:
            why = f"{self.names[low[0]]} grip margin {self._f[low[0]].margin:.2f}"
        if why is None:
            return []
        step = cfg.pwm_step_us
        travel = self._dir * (self._pwm - cfg.pwm_open_us)
        if calibrated:  # the force commanded, at most ceiling / (1 + tolerance)
            room = ceiling / (1.0 + cfg.servo_force_tolerance) / self._k_cal - travel
            step = min(step, math.floor(room + 1e-9))
            if step < 1:
                st.reason = (f"at the ceiling (commanded {self._k_cal * travel:.2f} of "
                             f"{ceiling:g} N)")
                return []
        else:
            if self._gain > 0:  # no step that would carry |fz| past the ceiling
                step = min(step, int((limit - fz_max) / self._gain + 1e-9))
            if st.state != "active" and fz_max >= cfg.min_fz:  # the squeeze the pilot set:
                self._k_open = fz_max / travel if travel > 0 else 0.0  # force ∝ travel
            if self._k_open > 0:  # the same line, carried on: never aim past the ceiling
                room = limit / self._k_open - travel
                step = min(step, int(room + 1e-9))
            if step < 1:
                st.reason = f"at the ceiling ({fz_max:.2f} of {ceiling:g} N)"
                return []
        target = self._pwm + self._dir * step
        limit = cfg.pwm_closed_us
        if self._dir * (target - limit) > 0:
            target = limit
        if target == self._pwm:
            st.reason = "servo fully closed"
            return []
        if st.state != "active":
            st.state = "active"
            self._takeover_pwm = self._pwm
            self._ours.append((now, self._pwm))  # still reported until the servo moves
        self._fz_at_cmd = fz_max
        self._step_at_cmd = step
        return [self._command(now, target, why)]

    def _command(self, now: float, pwm: int, why: str) -> ServoCommand:
        self._pwm = pwm
        self._ours.append((now, pwm))
        self._last_cmd = now
        self.status.commands += 1
        self.status.pwm_us = pwm
        self.status.reason = why
        return ServoCommand(now, self.cfg.servo_channel, pwm, why)

    def _stand_down(self, now: float, cause: str, why: str, *, release: bool,
                    notify: bool = True) -> list[Action]:
        st = self.status
        was = st.state
        self._needs_release = self._needs_release or release
        if was == "stood_down" and self._cause == cause and st.reason == why:
            return []
        self._cause = cause
        st.state = "stood_down"
        st.reason = why
        self._takeover_pwm = None
        self._fz_at_cmd = None
        self._k_open = 0.0
        self._gain = 0.0
        self._cal_ok = True
        if was == "stood_down":
            return []
        st.stand_downs += 1
        word = {"pilot": "pilot", "fault": "sensor fault", "stale": "stale data",
                "link": "lost link"}[cause]  # one STATUSTEXT chunk; health has ``why``
        return [Advice(now, "", f"assist stood down ({word})", 4)] if notify else []

    def _rearm(self, now: float) -> None:
        cfg = self.cfg
        hb = self._last_heartbeat
        if hb is None or now - hb > cfg.link_timeout_s:
            return
        if self._last_sample is not None and now - self._last_sample > self.stale_s:
            return
        if self._bad_now:
            return
        if now - self._last_pilot < cfg.settle_s:
            return
        if self._needs_release:  # the grasp must have ended: every finger free a while
            if self._free_since is None or now - self._free_since < cfg.settle_s:
                return
            self._needs_release = False
        self.status.state = "armed"
        self.status.reason = f"re-armed ({self._cause} cleared)" if self._cause else "armed"
        self._cause = ""

    @property
    def pwm_us(self) -> int | None:
        return self._pwm


def servo_status(a: GripAssist | None) -> dict[str, object]:
    """Health's ``assist`` object (``{"mode": "off", …}`` without an assist)."""
    if a is None:
        return AssistStatus("off", "off").as_dict()
    return a.status.as_dict()
