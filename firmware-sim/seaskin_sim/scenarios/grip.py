"""Grasps that slip: friction physics, closed loop on the gripper's servo, ground truth.

Repeated grasps on every finger at once (the fingers oppose as in :mod:`.grasp`: they
share the squeeze, see mirrored fx and opposite torque). Each grasp draws an object
(weight, mass, static μs and kinetic μk, patch radius, how far it can slide before it
is off the patch) and a script: the gripper closes (servo PWM), the object is lifted,
held (thruster vibration and flow noise on some grasps; small surges well inside the
friction cone), then, for a share of the grasps, a *challenge*:

* ``pulse``: a surge or heave of the vehicle (m·a on the object) past μs·Fn for
  0.15–0.6 s: a linear slip that usually re-sticks;
* ``pull``: a tangential load rising over 1–3 s (a snag, the current), held, let go:
  incipient slip well before gross slip; re-sticks or drops;
* ``opening``: the pilot opens the gripper slowly (PWM ramp down) below what holds the
  weight, holds it there, and closes again: slides and often drops. The pilot is
  commanding: while it lasts no external servo command acts (an assist must stand down);
* ``torque``: in-hand torque rising past the torsional limit (2/3)·μs·fz·a: a
  rotational slip (the gravity torque of the off-centre pinch falls as cos φ).

Physics: :mod:`seaskin_sim.physics.friction`. The scenario is stateful: ``conditions(t)``
must be called in time order (Simulation.step does); the result does not depend on the
chunk sizes (everything runs on a fixed 2 kHz grid; sample times are rounded onto it).

Closed loop: :meth:`GripScenario.set_servo` (t, PWM µs) is the gripper's servo command
(MAV_CMD_DO_SET_SERVO): PWM maps linearly from open (1100 µs: 0 N) to closed (1900 µs:
``max_squeeze_n`` per finger). The gripper's normal force follows the commanded force
with a 50 ms lag from below and never exceeds it (opening is immediate). The last
command wins, whether it is the script's pilot (close at the grasp's start, the opening
ramp, open at release) or an external one, except that external commands landing while
the pilot commands the gripper (:meth:`GripScenario.pilot_active`) have no effect; a
command for a time already generated takes effect at the next generated grid point.
``set_servo`` is thread-safe (the MAVLink gripper calls it from its thread).

Ground truth (:func:`write_truth`; times are scenario times, the Simulation's sample
clock: the bus time is t0 + t):

``slips.csv`` — one row per gross slip per finger:
  ``grasp, node, kind`` (linear | rotational: the larger share of the limit-surface
  load at onset), ``t_incipient`` (start of the incipient episode that led to it:
  utilisation u = |q|/(μs·Fn) ≥ 0.8, i.e. stick zone c/a ≤ 0.58; = t_onset when the
  load jumped past μs·Fn within one grid step), ``t_onset`` (u ≥ 1: the object moves),
  ``t_end`` (re-stick, or the drop), ``dropped`` (0/1), ``mu_s, mu_k``, ``driver``
  (pulse | pull | opening | torque | none), ``fz_onset`` (N per finger),
  ``slip_mm`` and ``rot_deg`` (peak slide and rotation), ``pilot`` (1: the onset fell
  while the pilot commanded the gripper — the slow opening —, so no assist could act:
  score these apart).

``grasps.csv`` (also ``scenario.loads`` and the simulator's loads.csv) — one row per
grasp: ``grasp, t_start, t_contact, t_hold`` (loaded and settled), ``t_stable_end``
(end of stable holding: the challenge's start or the set-down), ``t_challenge``
(NaN for hold grasps), ``t_setdown, t_release, t_end``, ``kind`` (hold | linear |
rotational: the challenge's intended kind), ``driver``, ``vibration`` (0/1: thruster
vibration on), ``vib_n`` (its amplitude, N per finger), ``mu_s, mu_k, a_mm, weight_n,
pwm`` (the pilot's), ``fz_n`` (per finger at that PWM), and after the grasp has been
simulated ``slips`` (count), ``dropped`` (0/1), ``incipient_s`` (time with u ≥ 0.8
while sticking), ``u_max`` (highest stick utilisation), ``pilot`` (1: the pilot commands
the gripper during the grasp, in [``t_pilot_start``, ``t_pilot_end``): from the opening's
start until the pilot closes again; external servo commands have no effect then). False
alarms per hour of stable
holding: count alarms in [t_hold, t_stable_end] over the sum of those spans (and split
by ``vibration``).
"""

from __future__ import annotations

import csv
import itertools
import math
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import SeaskinError

from ..physics import friction as fr
from .base import Conditions, Scenario, constant

FloatArray = npt.NDArray[np.float64]

PWM_OPEN_US = 1100
PWM_CLOSED_US = 1900
SERVO_TAU_S = 0.05
GRAVITY = 9.81

SLIP_COLUMNS = ("grasp", "node", "kind", "t_incipient", "t_onset", "t_end", "dropped",
                "mu_s", "mu_k", "driver", "fz_onset", "slip_mm", "rot_deg", "pilot")
GRASP_COLUMNS = ("grasp", "t_start", "t_contact", "t_hold", "t_stable_end", "t_challenge",
                 "t_setdown", "t_release", "t_end", "kind", "driver", "vibration", "vib_n",
                 "mu_s", "mu_k", "a_mm", "weight_n", "pwm", "fz_n", "slips", "dropped",
                 "incipient_s", "u_max", "pilot", "t_pilot_start", "t_pilot_end",
                 "fz_hold_n")


def _smooth(u: FloatArray) -> FloatArray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _reach(b: FloatArray, d: FloatArray, target: float) -> float:
    """P ≥ 0 with |b + P·d| = target (d unit), 0 if already beyond."""
    bd = float(b @ d)
    disc = bd * bd - float(b @ b) + target * target
    return max(0.0, -bd + math.sqrt(max(disc, 0.0)))


@dataclass
class GraspPlan:
    """Everything drawn for one grasp (times in scenario seconds)."""

    index: int
    t_start: float
    t_contact: float
    t_lift: float
    t_hold: float
    t_challenge: float  # NaN: a hold grasp
    t_setdown: float
    t_release: float
    t_end: float
    kind: str  # hold | linear | rotational
    driver: str  # none | pulse | pull | opening | torque
    obj: fr.ObjectFriction
    pwm: int
    weight_q: FloatArray  # (3,) the weight's load (fy) at full lift, object total
    tau_g_q: float
    pivot: tuple[float, float]
    contact_mm: FloatArray  # (nodes, 2) the contact centre of each finger this grasp
    vibration: bool
    vib_n: float
    vib_f: FloatArray  # (2,) thruster tones, Hz
    vib_dir: FloatArray  # (2, 3) their directions × amplitude (N, object total)
    vib_ph: FloatArray  # (2,)
    flow_f: FloatArray  # (K,)
    flow_amp: FloatArray  # (K, 3)
    flow_ph: FloatArray  # (K,)
    bumps: list[tuple[float, float, FloatArray]]  # (t0, duration, peak q) sin² pulses
    ramps: list[tuple[float, float, float, float, FloatArray]]  # t0, rise, hold, fall, peak
    commands: list[tuple[float, int]]  # the pilot's PWM commands
    row: dict[str, Any] = field(default_factory=dict)
    #: [t0, t1) when the pilot commands the gripper (the opening): no external command
    #: acts then
    pilot: tuple[float, float] | None = None


def _plan(rng: np.random.Generator, index: int, t0: float, nodes: int, opts: dict[str, Any],
          ) -> GraspPlan:
    f_max = opts["max_squeeze_n"]
    vib_level = opts["vibration"]
    mu_s = float(rng.uniform(0.4, 0.9))
    mu_k = mu_s * float(rng.uniform(0.65, 0.9))
    a_mm = float(rng.uniform(3.0, 6.0))
    f0 = float(rng.uniform(*opts["squeeze_n"]))
    pwm = round(PWM_OPEN_US + (PWM_CLOSED_US - PWM_OPEN_US) * min(f0 / f_max, 1.0))
    f0 = float(fr.pwm_to_force(pwm, f_max))
    cap = mu_s * nodes * f0  # μs·Fn at the pilot's squeeze
    challenge = bool(rng.uniform() < opts["slip_fraction"])
    if challenge:
        if rng.uniform() < opts["rotational_fraction"]:
            kind, driver = "rotational", "torque"
        else:
            kind = "linear"
            f_open = opts["opening_fraction"]
            rest = (1.0 - f_open) / 0.75
            driver = str(rng.choice(["pulse", "pull", "opening"],
                                    p=[0.35 * rest, 1.0 - 0.35 * rest - f_open, f_open]))
    else:
        kind, driver = "hold", "none"
    u0 = float(rng.uniform(0.15, 0.45))
    theta = float(rng.uniform(0.3, 0.8) if kind == "rotational" else rng.uniform(0.0, 0.35))
    weight = u0 * cap * math.cos(theta)
    tau_g = u0 * cap * math.sin(theta) * (1.0 if rng.uniform() < 0.5 else -1.0)
    mass = max(0.1, weight / GRAVITY * float(rng.uniform(1.5, 3.0)))
    damping = float(rng.uniform(80.0, 160.0))
    obj = fr.ObjectFriction(
        mu_s=mu_s, mu_k=mu_k, a_mm=a_mm, mass_kg=mass, damping=damping,
        damping_rot=20.0 * damping, s_drop_mm=float(rng.uniform(6.0, 14.0)),
        phi_drop_rad=math.radians(float(rng.uniform(25.0, 60.0))),
        ss_hz=float(rng.uniform(50.0, 160.0)), ss_gain=float(rng.uniform(0.15, 0.35)))
    ang = float(rng.uniform(0.0, 2.0 * math.pi))
    pivot = (math.cos(ang), math.sin(ang))
    jit = opts["jitter_mm"]
    contact = np.clip(rng.normal(0.0, jit, (nodes, 2)), -2.5 * jit, 2.5 * jit)
    vibration = bool(vib_level > 0 and rng.uniform() < opts["vibration_fraction"])
    vib_n = vib_level * float(rng.uniform(0.05, 0.2)) if vibration else 0.0
    vib_f = rng.uniform(40.0, 200.0, 2)
    dirs = rng.normal(0.0, 1.0, (2, 3))
    dirs[:, 2] *= 0.3
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    vib_dir = dirs * vib_n * nodes * np.array([[1.0], [0.6]])
    vib_ph = rng.uniform(0.0, 2.0 * math.pi, 2)
    k_flow = 6
    flow_f = rng.uniform(0.5, 25.0, k_flow)
    flow_level = vib_level * (0.06 if vibration else 0.02) * nodes
    flow_amp = rng.normal(0.0, flow_level / math.sqrt(k_flow), (k_flow, 3))
    flow_amp[:, 2] *= 0.3
    flow_ph = rng.uniform(0.0, 2.0 * math.pi, k_flow)

    t_contact = t0 + 0.4
    t_lift = t_contact + 0.4
    t_hold = t_lift + 0.5
    b = np.array([0.0, weight, tau_g])
    bumps: list[tuple[float, float, FloatArray]] = []
    ramps: list[tuple[float, float, float, float, FloatArray]] = []
    commands: list[tuple[float, int]] = [(t0, pwm)]
    if challenge:
        pre = float(rng.uniform(1.0, 3.0))
        t_ch = t_hold + pre
    else:
        pre = float(rng.uniform(*opts["hold_s"]))
        t_ch = math.nan
    # bait: surges well inside the cone while holding
    for _ in range(int(rng.integers(0, 3))):
        d = rng.normal(0.0, 1.0, 3)
        d[2] = 0.0
        d /= np.linalg.norm(d)
        room = max(0.0, 0.6 - u0) * cap * float(rng.uniform(0.3, 1.0))
        dur = float(rng.uniform(0.3, 1.0))
        start = t_hold + float(rng.uniform(0.0, max(pre - dur, 0.01)))
        bumps.append((start, dur, d * room))
    span = 0.0
    pilot: tuple[float, float] | None = None
    if driver == "pulse":
        heave = rng.uniform() < 0.4
        d = np.array([0.0, 1.0, 0.0]) if heave else np.array([1.0, 0.0, 0.0])
        d *= 1.0 if rng.uniform() < 0.5 else -1.0
        u_pk = float(rng.uniform(1.05, 1.6))
        dur = float(rng.uniform(0.15, 0.6))
        bumps.append((t_ch, dur, d * _reach(b, d, u_pk * cap)))
        span = dur
    elif driver == "pull":
        a = float(rng.uniform(0.0, 2.0 * math.pi))
        d = np.array([math.cos(a), math.sin(a), 0.0])
        u_pk = float(rng.uniform(1.05, 1.4))
        rise, hold = float(rng.uniform(1.0, 3.0)), float(rng.uniform(0.1, 1.5))
        ramps.append((t_ch, rise, hold, 0.2, d * _reach(b, d, u_pk * cap)))
        span = rise + hold + 0.2
    elif driver == "torque":
        d = np.array([0.0, 0.0, 1.0 if tau_g >= 0 else -1.0])
        u_pk = float(rng.uniform(1.05, 1.5))
        rise, hold = float(rng.uniform(0.8, 2.5)), float(rng.uniform(0.1, 1.0))
        ramps.append((t_ch, rise, hold, 0.3, d * _reach(b, d, u_pk * cap)))
        span = rise + hold + 0.3
    elif driver == "opening":
        u_low = float(rng.uniform(1.05, 1.5))
        f_low = float(np.linalg.norm(b)) / (mu_s * nodes * u_low)
        pwm_low = math.floor(PWM_OPEN_US + (PWM_CLOSED_US - PWM_OPEN_US) * f_low / f_max)
        t_open, hold = float(rng.uniform(1.5, 3.0)), float(rng.uniform(0.5, 1.5))
        steps = max(1, int(t_open / 0.05))
        commands.append((t_ch, pwm))  # the pilot takes the gripper
        for k in range(1, steps + 1):
            commands.append((t_ch + k * t_open / steps,
                             round(pwm + (pwm_low - pwm) * k / steps)))
        commands.append((t_ch + t_open + hold, pwm))  # the pilot closes again
        span = t_open + hold
        pilot = (t_ch, t_ch + t_open + hold)
    t_setdown = (t_ch + span + 1.5) if challenge else (t_hold + pre)
    t_release = t_setdown + 0.4
    t_end = t_release + 0.2
    commands.append((t_release, PWM_OPEN_US))
    plan = GraspPlan(index, t0, t_contact, t_lift, t_hold, t_ch, t_setdown, t_release, t_end,
                     kind, driver, obj, pwm, np.array([0.0, weight, 0.0]), tau_g, pivot,
                     contact, vibration, vib_n, vib_f, vib_dir, vib_ph, flow_f, flow_amp,
                     flow_ph, bumps, ramps, commands, pilot=pilot)
    plan.row = {
        "grasp": index, "t_start": t0, "t_contact": t_contact, "t_hold": t_hold,
        "t_stable_end": t_ch if challenge else t_setdown, "t_challenge": t_ch,
        "t_setdown": t_setdown, "t_release": t_release, "t_end": t_end, "kind": kind,
        "driver": driver, "vibration": int(vibration), "vib_n": round(vib_n, 4),
        "mu_s": round(mu_s, 4), "mu_k": round(mu_k, 4), "a_mm": round(a_mm, 3),
        "weight_n": round(weight, 4), "pwm": pwm, "fz_n": round(f0, 4), "slips": 0,
        "dropped": 0, "incipient_s": 0.0, "u_max": 0.0, "pilot": int(pilot is not None),
        "t_pilot_start": pilot[0] if pilot else math.nan,
        "t_pilot_end": pilot[1] if pilot else math.nan, "fz_hold_n": 0.0}
    return plan


def _lift(p: GraspPlan, t: FloatArray) -> FloatArray:
    """0 → 1 as the object is lifted, 1 → 0 as it is set down."""
    return _smooth((t - p.t_lift) / 0.3) * (1.0 - _smooth((t - p.t_setdown) / 0.3))


def _external_load(p: GraspPlan, t: FloatArray) -> FloatArray:
    """The applied load (T, 3) on the object, all fingers together, without τ_g·cos φ."""
    q = np.zeros((t.shape[0], 3))
    lift = _lift(p, t)
    engaged = _smooth((t - p.t_contact) / 0.3) * (1.0 - _smooth((t - p.t_setdown) / 0.3))
    q += lift[:, None] * p.weight_q[None, :]
    for t0, dur, peak in p.bumps:
        u = np.clip((t - t0) / dur, 0.0, 1.0)
        q += (np.sin(np.pi * u) ** 2)[:, None] * peak[None, :]
    for t0, rise, hold, fall, peak in p.ramps:
        up = np.clip((t - t0) / rise, 0.0, 1.0)
        down = np.clip((t - t0 - rise - hold) / fall, 0.0, 1.0)
        q += (up * (1.0 - down))[:, None] * peak[None, :]
    vib = np.zeros((t.shape[0], 3))
    for k in range(2):
        vib += np.sin(2 * np.pi * p.vib_f[k] * t + p.vib_ph[k])[:, None] * p.vib_dir[k][None, :]
    for k in range(p.flow_f.shape[0]):
        vib += np.sin(2 * np.pi * p.flow_f[k] * t + p.flow_ph[k])[:, None] * p.flow_amp[k][None]
    return q + engaged[:, None] * vib


class GripScenario(Scenario):
    """The ``grip`` scenario (see the module docstring)."""

    def __init__(self, nodes: int, plans: list[GraspPlan], duration: float,
                 opts: dict[str, Any], pressure_kpa: float, temperature_c: float) -> None:
        super().__init__("grip", [constant([0.0] * 4) for _ in range(nodes)],
                         [constant([0.0, 0.0]) for _ in range(nodes)],
                         constant([pressure_kpa]), constant([temperature_c]), duration,
                         [p.row for p in plans], {k: v for k, v in opts.items()})
        self.plans = plans
        self.max_squeeze_n = float(opts["max_squeeze_n"])
        self._starts = np.array([p.t_start for p in plans])
        self._g_next = 0  # the next grid index to generate
        self._buf_i0 = 0  # grid index of the buffers' first point
        n = nodes
        self._buf_w = np.zeros((n, 0, 4))
        self._buf_c = np.zeros((n, 0, 2))
        self._buf_s = np.zeros((n, 0, 3))
        self._buf_tr: dict[str, FloatArray] = {}
        self._fz = 0.0  # per-finger normal force (servo lag state)
        self._contacts: dict[int, fr.ObjectContact] = {}
        self._finished: set[int] = set()
        script = sorted((t, pwm) for p in plans for t, pwm in p.commands)
        self._script_t = np.array([c[0] for c in script])
        self._script_p = np.array([c[1] for c in script], dtype=np.float64)
        #: external commands (t effective, PWM), appended under ``_servo_lock`` (the
        #: MAVLink thread calls set_servo while the simulation reads)
        self.servo_log: list[tuple[float, int]] = []
        self._servo_lock = threading.Lock()
        self._servo_cache: tuple[int, FloatArray, FloatArray] = (-1, np.zeros(0), np.zeros(0))
        win = sorted(p.pilot for p in plans if p.pilot is not None)
        self._pilot_t0 = np.array([w[0] for w in win])
        self._pilot_t1 = np.array([w[1] for w in win])
        self.last_trace: dict[str, FloatArray] = {}

    # -- the servo -------------------------------------------------------------------

    @property
    def horizon(self) -> float:
        """Scenario time of the next grid point to generate (commands act from there)."""
        return self._g_next * fr.DT

    def set_servo(self, t: float, pwm_us: int) -> float:
        """The gripper's servo command at scenario time t; returns when it takes effect.

        Thread-safe. A command that lands while the pilot commands the gripper
        (:meth:`pilot_active`: the slow opening) is logged but has no effect: the pilot
        wins until the opening is over."""
        pwm = int(pwm_us)
        if not 500 <= pwm <= 2500:
            raise SeaskinError(f"servo PWM {pwm} µs outside 500..2500")
        with self._servo_lock:
            t_eff = max(float(t), self.horizon)
            self.servo_log.append((t_eff, pwm))
        return t_eff

    def pilot_active(self, t: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """Whether the pilot commands the gripper at t (an ``opening`` challenge, from its
        start until the pilot closes again): external servo commands are overridden."""
        tt = np.asarray(t, dtype=np.float64)
        k = np.searchsorted(self._pilot_t0, tt, side="right") - 1
        inside = tt < self._pilot_t1[np.clip(k, 0, None)] if len(self._pilot_t1) else False
        return np.asarray((k >= 0) & inside, dtype=np.bool_)

    @property
    def servo_overridden(self) -> int:
        """External commands that landed while the pilot commanded (no effect)."""
        with self._servo_lock:
            ext = list(self.servo_log)
        return int(np.count_nonzero(self.pilot_active([c[0] for c in ext]))) if ext else 0

    def _servo_table(self) -> tuple[FloatArray, FloatArray]:
        with self._servo_lock:
            n_ext = len(self.servo_log)
            if self._servo_cache[0] == n_ext:
                return self._servo_cache[1], self._servo_cache[2]
            ext = self.servo_log[:n_ext]
        et = np.array([c[0] for c in ext], dtype=np.float64)
        ep = np.array([float(c[1]) for c in ext], dtype=np.float64)
        keep = ~self.pilot_active(et) if n_ext else np.zeros(0, dtype=np.bool_)
        times = np.concatenate([self._script_t, et[keep]])
        pwms = np.concatenate([self._script_p, ep[keep]])
        order = np.argsort(times, kind="stable")  # a tie: the external command wins
        table = (times[order], pwms[order])
        with self._servo_lock:
            self._servo_cache = (n_ext, *table)
        return table

    def pwm_at(self, t: npt.ArrayLike) -> FloatArray:
        """The PWM in force at times t (the last command, the script's or external; none
        external while the pilot commands)."""
        tt = np.asarray(t, dtype=np.float64)
        times, pwms = self._servo_table()
        k = np.searchsorted(times, tt, side="right") - 1
        return np.where(k >= 0, pwms[np.clip(k, 0, None)], float(PWM_OPEN_US))

    def squeeze_n(self, t: npt.ArrayLike) -> FloatArray:
        """The force (N per finger) the PWM in force at t commands."""
        return fr.pwm_to_force(self.pwm_at(t), self.max_squeeze_n)

    # -- ground truth ----------------------------------------------------------------

    @property
    def slips(self) -> list[dict[str, Any]]:
        """One row per gross slip per finger, so far (see the module docstring)."""
        rows = []
        for g in sorted(self._contacts):
            p, c = self.plans[g], self._contacts[g]
            for ev in c.events:
                for node in range(self.nodes):
                    rows.append({
                        "grasp": g, "node": node, "kind": ev.kind,
                        "t_incipient": round(ev.t_incipient, 6),
                        "t_onset": round(ev.t_onset, 6), "t_end": round(ev.t_end, 6),
                        "dropped": int(ev.dropped), "mu_s": round(p.obj.mu_s, 4),
                        "mu_k": round(p.obj.mu_k, 4), "driver": p.driver,
                        "fz_onset": round(ev.fn_onset / self.nodes, 4),
                        "slip_mm": round(ev.peak_slip_mm, 3),
                        "rot_deg": round(ev.peak_rot_deg, 3),
                        "pilot": int(bool(self.pilot_active(ev.t_onset)))})
        return rows

    # -- simulation ------------------------------------------------------------------

    def conditions(self, t: npt.ArrayLike) -> Conditions:
        tt = np.asarray(t, dtype=np.float64)
        n = self.nodes
        if not tt.shape[0]:
            self.last_trace = {}
            return Conditions(tt, np.zeros((n, 0, 4)), np.zeros((n, 0, 2)),
                              self.pressure_kpa(tt)[:, 0], self.water_c(tt)[:, 0],
                              np.zeros((n, 0, 3)))
        idx = np.rint(tt * fr.GRID_HZ).astype(np.int64)
        lo, hi = int(idx.min()), int(idx.max())
        if lo < self._buf_i0:
            raise ValueError("grip scenario: conditions() must be called in time order")
        if hi >= self._g_next:
            self._generate(hi + 1)
        self._trim(lo)
        k = idx - self._buf_i0
        self.last_trace = {key: v[..., k] if v.ndim == 1 else v[:, k]
                           for key, v in self._buf_tr.items()}
        return Conditions(tt, self._buf_w[:, k], self._buf_c[:, k],
                          self.pressure_kpa(tt)[:, 0], self.water_c(tt)[:, 0],
                          self._buf_s[:, k])

    def _trim(self, lo: int) -> None:
        cut = lo - self._buf_i0
        if cut > 0:
            self._buf_w = self._buf_w[:, cut:]
            self._buf_c = self._buf_c[:, cut:]
            self._buf_s = self._buf_s[:, cut:]
            self._buf_tr = {k: (v[cut:] if v.ndim == 1 else v[:, cut:])
                            for k, v in self._buf_tr.items()}
            self._buf_i0 = lo

    def _generate(self, end: int) -> None:
        """Grid points [g_next, end) into the buffers, split at grasp starts."""
        ws, cs, ss = [self._buf_w], [self._buf_c], [self._buf_s]
        trs = [self._buf_tr] if self._buf_tr else []
        while self._g_next < end:
            i0 = self._g_next
            t_i0 = i0 * fr.DT
            g = int(np.searchsorted(self._starts, t_i0 + 1e-12, side="right")) - 1
            nxt = (math.ceil(self._starts[g + 1] * fr.GRID_HZ - 1e-9)
                   if g + 1 < len(self.plans) else end)
            i1 = min(end, max(nxt, i0 + 1))
            w, c, st, tr = self._block(g, np.arange(i0, i1))
            ws.append(w)
            cs.append(c)
            ss.append(st)
            trs.append(tr)
            self._g_next = i1
        self._buf_w = np.concatenate(ws, axis=1)
        self._buf_c = np.concatenate(cs, axis=1)
        self._buf_s = np.concatenate(ss, axis=1)
        self._buf_tr = {k: np.concatenate([d[k] for d in trs], axis=-1 if v.ndim == 1 else 1)
                        for k, v in trs[0].items()}

    def _servo_force(self, t: FloatArray, target: FloatArray) -> FloatArray:
        """Per-finger normal force: first-order lag toward target, never above it."""
        out = np.empty_like(target)
        r = math.exp(-fr.DT / SERVO_TAU_S)
        change = np.flatnonzero(np.diff(target)) + 1
        bounds = [0, *change.tolist(), len(target)]
        y = self._fz
        for a, b in itertools.pairwise(bounds):
            x = float(target[a])
            y0 = min(y, x)
            out[a:b] = x + (y0 - x) * r ** np.arange(1, b - a + 1)
            y = float(out[b - 1])
        self._fz = y
        return out

    def _block(self, g: int, idx: npt.NDArray[np.int64],
               ) -> tuple[FloatArray, FloatArray, FloatArray, dict[str, FloatArray]]:
        n = self.nodes
        t = idx.astype(np.float64) * fr.DT
        T = t.shape[0]
        pwm = self.pwm_at(t)
        if g < 0:  # before the first grasp
            self._fz = 0.0
            tr = self._trace(T, pwm, np.zeros(T), np.zeros(T), np.ones(T),
                             np.zeros(T, np.int8), -1, np.zeros((n, T, 2)))
            return np.zeros((n, T, 4)), np.zeros((n, T, 2)), np.zeros((n, T, 3)), tr
        p = self.plans[g]
        contact = self._contacts.get(g)
        if contact is None:
            contact = fr.ObjectContact(p.obj)
            self._contacts[g] = contact
        engaged = (t >= p.t_contact) & (t < p.t_release)
        target = np.where(engaged, fr.pwm_to_force(pwm, self.max_squeeze_n), 0.0)
        fz = self._servo_force(t, target)
        fn = fz * n
        held = engaged & (fz > 0.0)
        # set down while still sliding: the object falls (split at the set-down)
        q_ext = _external_load(p, t)
        tau_g = _lift(p, t) * p.tau_g_q
        self._hold_need(p, q_ext, tau_g, engaged)
        k_sd = int(np.searchsorted(t, p.t_setdown))
        if 0 < k_sd < T:
            o1 = contact.advance(t[:k_sd], q_ext[:k_sd], fn[:k_sd], held[:k_sd], tau_g[:k_sd])
            if contact.slipping:
                contact.drop_now(float(t[k_sd]))
            o2 = contact.advance(t[k_sd:], q_ext[k_sd:], fn[k_sd:], held[k_sd:], tau_g[k_sd:])
            out = fr.BlockOut(*(np.concatenate([a, b]) for a, b in zip(
                (o1.q, o1.u, o1.c_over_a, o1.mode, o1.slide_mm, o1.rot_rad, o1.fn_ripple),
                (o2.q, o2.u, o2.c_over_a, o2.mode, o2.slide_mm, o2.rot_rad, o2.fn_ripple),
                strict=True)))
        else:
            if k_sd == 0 and contact.slipping and t[0] >= p.t_setdown:
                contact.drop_now(float(t[0]))
            out = contact.advance(t, q_ext, fn, held, tau_g)
        gone = out.mode == fr.GONE
        present = held & ~gone
        q = np.where(present[:, None], out.q, 0.0)
        shift = fr.incipient_shift(q, out.c_over_a, p.obj.a_mm, p.pivot)
        # partial slip: the tangential load concentrates on the stick zone (sticking
        # only: in gross slip there is no stick zone, the traction follows μk·p)
        sticking = present & ((out.mode == fr.STICK) | (out.mode == fr.INCIPIENT))
        rho = np.where(sticking, 1.0 - out.c_over_a, 0.0)
        zone = fr.stick_zone_offset(q, out.c_over_a, p.obj.a_mm, p.pivot)
        stick = np.zeros((n, T, 3))
        wrench = np.zeros((n, T, 4))
        cont = np.zeros((n, T, 2))
        base = np.broadcast_to(p.contact_mm[:, None, :], (n, T, 2)).copy()
        tz_scale = fr.TORSION_K * p.obj.a_mm / n
        vib_fz = np.zeros(T)
        if p.vibration:
            vib_fz = 0.3 * p.vib_n * np.sin(2 * np.pi * p.vib_f[0] * t + p.vib_ph[0])
        for node in range(n):
            sign = 1.0 if node % 2 == 0 else -1.0
            wrench[node, :, 0] = sign * q[:, 0] / n
            wrench[node, :, 1] = q[:, 1] / n
            wrench[node, :, 2] = np.where(present, fz + out.fn_ripple / n + vib_fz, 0.0)
            wrench[node, :, 3] = sign * q[:, 2] * tz_scale
            move = np.where(present[:, None], shift + out.slide_mm, 0.0)
            cont[node, :, 0] = base[node, :, 0] + sign * move[:, 0]
            cont[node, :, 1] = base[node, :, 1] + move[:, 1]
            stick[node, :, 0] = rho
            stick[node, :, 1] = base[node, :, 0] + sign * zone[:, 0]
            stick[node, :, 2] = base[node, :, 1] + zone[:, 1]
        np.clip(cont, -8.0, 8.0, out=cont)
        if t[-1] >= p.t_end - 1e-9 or (g + 1 < len(self.plans)
                                       and idx[-1] + 1 >= round(self._starts[g + 1]
                                                                * fr.GRID_HZ)):
            self._finish(g)
        tr = self._trace(T, pwm, fz, out.u, out.c_over_a,
                         np.where(engaged | gone, out.mode, fr.NONE).astype(np.int8), g, base)
        tr["mu_s_fz"] = p.obj.mu_s * fz
        tr["mu_k_fz"] = p.obj.mu_k * fz
        tr["a_mm"] = np.full(T, p.obj.a_mm)
        return wrench, cont, stick, tr

    def _hold_need(self, p: GraspPlan, q_ext: FloatArray, tau_g: FloatArray,
                   engaged: npt.NDArray[np.bool_]) -> None:
        """The grasp's ``fz_hold_n``: the normal force per finger that keeps the object
        stuck through the most the block loads it, the generalised load the contact sees
        (linear and torsional together, the gravity torque at zero rotation: the object
        never turned if it never slipped) over μs·fingers — the friction's own limit,
        u = |q|/(μs·Fn) < 1. The load does not depend on the squeeze, so the need is the
        same whatever the gripper (or an assist) does."""
        if not engaged.any():
            return
        q = q_ext[engaged].copy()
        q[:, 2] += tau_g[engaged]
        need = float(np.sqrt(np.max(np.sum(q * q, axis=1)))) / (p.obj.mu_s * self.nodes)
        if need > p.row["fz_hold_n"]:
            p.row["fz_hold_n"] = round(need, 4)

    def _trace(self, T: int, pwm: FloatArray, fz: FloatArray, u: FloatArray,
               ca: FloatArray, mode: npt.NDArray[np.int8], g: int, base: FloatArray,
               ) -> dict[str, FloatArray]:
        return {"pwm": pwm, "fz_cmd": fr.pwm_to_force(pwm, self.max_squeeze_n), "fz": fz,
                "u": u, "c_over_a": ca, "mode": mode.astype(np.float64),
                "grasp": np.full(T, float(g)), "mu_s_fz": np.zeros(T),
                "mu_k_fz": np.zeros(T), "a_mm": np.zeros(T), "base_contact": base}

    def _finish(self, g: int) -> None:
        if g in self._finished:
            return
        self._finished.add(g)
        c = self._contacts[g]
        row = self.plans[g].row
        row["slips"] = len(c.events)
        row["dropped"] = int(c.gone)
        row["incipient_s"] = round(c.incipient_s, 4)
        row["u_max"] = round(c.u_max_stick, 4)

    def finalize(self) -> None:
        """Fill the outcome of the grasps simulated so far (write_truth calls it)."""
        for g in list(self._contacts):
            c, row = self._contacts[g], self.plans[g].row
            row["slips"] = len(c.events)
            row["dropped"] = int(c.gone)
            row["incipient_s"] = round(c.incipient_s, 4)
            row["u_max"] = round(c.u_max_stick, 4)


def build(nodes: int = 2, seed: int = 0, grasps: int = 20, rest_s: float = 1.0,
          vibration: float = 1.0, vibration_fraction: float = 0.6,
          slip_fraction: float = 0.5, rotational_fraction: float = 0.3,
          opening_fraction: float = 0.25,
          hold_s: tuple[float, float] = (6.0, 20.0), squeeze_n: tuple[float, float] = (4.0, 10.0),
          max_squeeze_n: float = 20.0, jitter_mm: float = 1.0,
          pressure_kpa: float = 101.325, temperature_c: float = 20.0,
          duration: float | None = None, t_first: float = 1.0, **_: Any) -> GripScenario:
    """The grip scenario: ``grasps`` grasps from ``t_first``, ``rest_s`` apart.

    ``vibration`` scales thruster vibration and flow noise (0: none), on
    ``vibration_fraction`` of the grasps; ``slip_fraction`` of the grasps get a
    challenge, ``rotational_fraction`` of those a torque, ``opening_fraction`` of the
    linear ones the pilot's slow opening (the rest: pulse and pull, 35:40); ``hold_s``
    (min, max) is how
    long a hold grasp holds; ``squeeze_n`` (min, max) the pilot's squeeze per finger;
    ``max_squeeze_n`` the force at 1900 µs.
    """
    if nodes < 1:
        raise SeaskinError("grip: need at least one finger")
    if grasps < 1:
        raise SeaskinError(f"grip: --grasps {grasps}: need at least one grasp")
    for name, v in (("slip_fraction", slip_fraction), ("rotational_fraction",
                                                       rotational_fraction),
                    ("vibration_fraction", vibration_fraction),
                    ("opening_fraction", opening_fraction)):
        if not 0.0 <= v <= 1.0:
            raise SeaskinError(f"grip: {name} {v:g} outside 0..1")
    if vibration < 0:
        raise SeaskinError("grip: vibration must be >= 0")
    opts = {"vibration": float(vibration), "vibration_fraction": float(vibration_fraction),
            "slip_fraction": float(slip_fraction),
            "rotational_fraction": float(rotational_fraction),
            "opening_fraction": float(opening_fraction),
            "hold_s": tuple(hold_s), "squeeze_n": tuple(squeeze_n),
            "max_squeeze_n": float(max_squeeze_n), "jitter_mm": float(jitter_mm),
            "grasps": grasps, "rest_s": rest_s, "seed": seed}
    rng = np.random.default_rng([seed, 18])
    plans = []
    t = float(t_first)
    for g in range(grasps):
        p = _plan(rng, g, t, nodes, opts)
        plans.append(p)
        t = p.t_end + rest_s
    end = t if duration is None else min(float(duration), t)
    return GripScenario(nodes, plans, end, opts, pressure_kpa, temperature_c)


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6f}".rstrip("0").rstrip(".") or "0"
    return v


def write_truth(sc: GripScenario, folder: str | Path, t0: float = 0.0) -> tuple[Path, Path]:
    """Write ``slips.csv`` and ``grasps.csv`` (times + ``t0``: pass the bus t0 to put
    them on the log's clock); returns their paths."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    sc.finalize()
    slips, grasps = out / "slips.csv", out / "grasps.csv"
    for path, cols, rows in ((slips, SLIP_COLUMNS, sc.slips),
                             (grasps, GRASP_COLUMNS, sc.loads)):
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(cols), extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({k: _fmt(r[k] + t0 if k.startswith("t_") and t0 else r[k])
                            for k in cols})
    return slips, grasps


def read_slips(path: str | Path) -> list[dict[str, Any]]:
    """slips.csv back as rows (numbers parsed; NaN for an empty time)."""
    rows: list[dict[str, Any]] = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            row: dict[str, Any] = {}
            for k, v in r.items():
                if k in ("grasp", "node", "dropped", "pilot"):
                    row[k] = int(v)
                elif k in ("kind", "driver"):
                    row[k] = v
                else:
                    row[k] = float(v) if v != "" else math.nan
            rows.append(row)
    return rows
