"""Friction at a grasp: stick → incipient slip → gross slip → re-stick or drop (pure core).

One grasped object held between the gripper's fingers (they oppose and share the load,
as :mod:`seaskin_sim.scenarios.grasp` has them). The state is the object's, advanced on a
fixed internal grid (:data:`GRID_HZ`) whatever the sample times asked for, so the output
does not depend on how the simulation is chunked.

Generalised load. The fingers together carry q = (fx, fy, τ/(k·a)) (N; τ in N·mm, the
patch radius a in mm, k = 2/3: a uniform-pressure disc's torsional limit is
τmax = (2/3)·μ·fz·a). The limit surface is the unit sphere of q/(μ·Fn), Fn the fingers'
total normal force, so linear and rotational slip share one criterion. The utilisation
u = |q_applied| / (μs·Fn):

* **stick** (u < 1): the contact carries the applied load; Cattaneo–Mindlin partial slip
  spreads in from the patch edge, the stick zone's radius c = a·(1 − u)^(1/3)
  (:func:`stick_radius`). The traction concentrates on the stick zone, which (with the
  object's tilting moment) sits toward the trailing edge: the effective contact centre
  the skin sees moves by −β·a·(1 − c/a) along the load (:func:`incipient_shift`), so the
  shear taxels' pattern changes before anything slides. u ≥ :data:`U_INCIPIENT` is
  "incipient slip" in the ground truth.
* **gross slip** (u ≥ 1): the object moves; the contact carries μk·Fn against the slip
  velocity (the kinetic cap), plus a stick-slip micro-vibration at tens to a hundred
  and some Hz (:func:`stick_slip`). Generalised mass m and viscous damping (the wet
  contact and the water) set the slip speed: m·dV/dt = q_applied − μk·Fn·V̂ − c·V.
* **re-stick** when the slip velocity dies with the applied load back inside μs·Fn;
  **drop** when the object slid past the patch (|s| ≥ s_drop, or the rotation past
  φ_drop) or the normal force is lost.

Everything here is numpy over grid blocks; only gross-slip steps are a Python loop
(a few hundred per slip).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: The friction state's time grid (Hz): sample times are rounded onto it.
GRID_HZ = 2000
DT = 1.0 / GRID_HZ
#: Torsional limit of a disc patch: τmax = TORSION_K·μ·fz·a.
TORSION_K = 2.0 / 3.0
#: Utilisation at which the ground truth calls the contact "incipient" (c/a = 0.58).
U_INCIPIENT = 0.8
#: Hysteresis of the incipient flag: an incipient episode ends below this.
U_INCIPIENT_OFF = 0.75
#: Share of a (the patch radius) the effective contact centre moves at c → 0.
SHIFT_BETA = 0.5
#: Normal force (N, all fingers) below which a loaded object is lost.
FZ_LOST_N = 0.3
#: Slip velocity (generalised, m/s) below which a decelerating slip may re-stick.
V_STICK = 1e-4

# The mode codes of the trace (per grid point / sample).
NONE, STICK, INCIPIENT, SLIP, GONE = 0, 1, 2, 3, 4


def pwm_to_force(pwm_us: npt.ArrayLike, max_force_n: float, open_us: float = 1100.0,
                 closed_us: float = 1900.0) -> FloatArray:
    """The squeeze (N per finger) a servo PWM commands: linear from open to closed."""
    p = np.asarray(pwm_us, dtype=np.float64)
    return max_force_n * np.clip((p - open_us) / (closed_us - open_us), 0.0, 1.0)


def utilisation(q: FloatArray, mu: npt.ArrayLike, fn: npt.ArrayLike) -> FloatArray:
    """|q| / (μ·Fn) for generalised loads q (..., 3); inf where Fn ≤ 0 and q ≠ 0."""
    mag = np.sqrt(np.sum(np.square(q), axis=-1))
    cap = np.asarray(mu) * np.asarray(fn)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(cap > 0.0, mag / np.where(cap > 0.0, cap, 1.0),
                     np.where(mag > 0.0, np.inf, 0.0))
    return np.asarray(u, dtype=np.float64)


def stick_radius(u: npt.ArrayLike, a_mm: float) -> FloatArray:
    """Cattaneo–Mindlin stick-zone radius c = a·(1 − u)^(1/3) (0 at and past u = 1)."""
    uu = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    return np.asarray(a_mm * np.cbrt(1.0 - uu), dtype=np.float64)


def incipient_shift(q: FloatArray, c_over_a: FloatArray, a_mm: float,
                    pivot_dir: tuple[float, float]) -> FloatArray:
    """Move (T, 2) mm of the effective contact centre toward the trailing edge.

    The linear part moves against the in-plane load; the rotational part toward the
    object's pivot side (``pivot_dir``, unit, the side its weight hangs from), each in
    proportion to its share of |q|.
    """
    mag = np.sqrt(np.sum(q * q, axis=-1))
    safe = np.where(mag > 0.0, mag, 1.0)
    k = SHIFT_BETA * a_mm * (1.0 - c_over_a) / safe
    rot = np.abs(q[:, 2])
    out = np.empty((q.shape[0], 2))
    out[:, 0] = k * (-q[:, 0] + rot * pivot_dir[0])
    out[:, 1] = k * (-q[:, 1] + rot * pivot_dir[1])
    return np.where(mag[:, None] > 0.0, out, 0.0)


def stick_slip(phase: FloatArray) -> FloatArray:
    """The relaxation oscillation of stick-slip: a sawtooth-like wave of unit amplitude."""
    return (np.sin(phase) + 0.35 * np.sin(2.0 * phase) + 0.15 * np.sin(3.0 * phase)) / 1.2


@dataclass
class ObjectFriction:
    """One object's friction and mass: drawn per grasp."""

    mu_s: float
    mu_k: float
    a_mm: float  # contact patch radius
    mass_kg: float  # generalised mass (object + added mass of the water)
    damping: float  # N·s/m, linear slip
    damping_rot: float  # N·s/m on the generalised rotational component
    s_drop_mm: float  # slid this far: the object is off the patch
    phi_drop_rad: float  # rotated this far: twisted out of the pinch
    ss_hz: float  # stick-slip frequency
    ss_gain: float  # micro-vibration amplitude, share of (μs − μk)·Fn


@dataclass
class SlipEvent:
    """One gross slip of an object (scenario times)."""

    kind: str  # linear | rotational
    t_incipient: float
    t_onset: float
    t_end: float = math.nan
    dropped: bool = False
    fn_onset: float = 0.0
    peak_slip_mm: float = 0.0
    peak_rot_deg: float = 0.0


@dataclass
class BlockOut:
    """What the contact carries on a block of grid points (n grid points)."""

    q: FloatArray  # (n, 3) generalised load carried, micro-vibration included
    u: FloatArray  # (n,) utilisation by μs of the applied load (≥ 1 in gross slip)
    c_over_a: FloatArray  # (n,) stick-zone radius / patch radius
    mode: npt.NDArray[np.int8]  # (n,) NONE/STICK/INCIPIENT/SLIP/GONE
    slide_mm: FloatArray  # (n, 2) how far the object has slid on the fingers
    rot_rad: FloatArray  # (n,) how far it has turned
    fn_ripple: FloatArray  # (n,) stick-slip ripple of the normal force (N, total)


@dataclass
class ObjectContact:
    """The stateful friction of one held object (see the module docstring).

    :meth:`advance` takes consecutive blocks of grid points: the applied load without
    the rotation-dependent gravity torque (``q_ext`` (n, 3)), the fingers' total normal
    force ``fn`` (n,), whether the fingers hold the object (``held`` (n,)), and the
    gravity torque of the off-centre pinch at zero rotation ``tau_g`` (n,; q units),
    which falls as cos φ as the object turns.
    """

    obj: ObjectFriction
    mode: int = STICK
    v: FloatArray = field(default_factory=lambda: np.zeros(3))
    slide_mm: FloatArray = field(default_factory=lambda: np.zeros(2))
    rot_rad: float = 0.0
    gone: bool = False
    events: list[SlipEvent] = field(default_factory=list)
    incipient_since: float | None = None
    incipient_s: float = 0.0  # time spent incipient in stick (bait for the detector)
    u_max_stick: float = 0.0
    _ss_t0: float = 0.0

    @property
    def slipping(self) -> bool:
        return self.mode == SLIP

    @staticmethod
    def _q_applied(q_ext: FloatArray, tau_g: FloatArray | float, rot: float) -> FloatArray:
        q = np.array(q_ext, dtype=np.float64)
        q[..., 2] += np.asarray(tau_g) * math.cos(rot)
        return q

    def drop_now(self, t: float) -> None:
        """The object is lost at t (e.g. set down while still sliding)."""
        if self.mode == SLIP and self.events:
            ev = self.events[-1]
            ev.t_end, ev.dropped = t, True
        self.mode, self.gone = GONE, True
        self.v = np.zeros(3)

    def advance(self, t: FloatArray, q_ext: FloatArray, fn: FloatArray,
                held: npt.NDArray[np.bool_], tau_g: FloatArray | None = None) -> BlockOut:
        n = t.shape[0]
        tg = np.zeros(n) if tau_g is None else np.asarray(tau_g, dtype=np.float64)
        out = BlockOut(np.zeros((n, 3)), np.zeros(n), np.ones(n), np.zeros(n, np.int8),
                       np.zeros((n, 2)), np.zeros(n), np.zeros(n))
        i = 0
        while i < n:
            if self.gone:
                out.mode[i:] = GONE
                out.c_over_a[i:] = 0.0
                out.slide_mm[i:] = self.slide_mm
                out.rot_rad[i:] = self.rot_rad
                break
            if self.mode != SLIP:
                i = self._stick_run(t, q_ext, fn, held, tg, i, out)
            else:
                i = self._slip_step(t, q_ext, fn, held, tg, i, out)
        return out

    def _stick_run(self, t: FloatArray, q_ext: FloatArray, fn: FloatArray,
                   held: npt.NDArray[np.bool_], tg: FloatArray, i: int, out: BlockOut,
                   ) -> int:
        """Vectorised stick from grid point i to the first onset (returned)."""
        o = self.obj
        q = self._q_applied(q_ext[i:], tg[i:], self.rot_rad)
        q[~held[i:]] = 0.0
        u = utilisation(q, o.mu_s, fn[i:])
        over = np.flatnonzero(u >= 1.0)
        j = i + (int(over[0]) if len(over) else len(u))
        k = j - i
        uu = u[:k]
        out.q[i:j] = q[:k]
        out.u[i:j] = uu
        ca = np.cbrt(1.0 - np.clip(uu, 0.0, 1.0))
        out.c_over_a[i:j] = ca
        inc = uu >= U_INCIPIENT
        out.mode[i:j] = np.where(held[i:j], np.where(inc, INCIPIENT, STICK), NONE)
        out.slide_mm[i:j] = self.slide_mm
        out.rot_rad[i:j] = self.rot_rad
        if k:
            self.u_max_stick = max(self.u_max_stick, float(np.max(uu)))
            self.incipient_s += float(np.count_nonzero(inc)) * DT
            # the incipient episode: since the first u ≥ U_INCIPIENT after the last
            # u < U_INCIPIENT_OFF (hysteresis)
            below = np.flatnonzero(uu < U_INCIPIENT_OFF)
            start = 0
            if len(below):
                self.incipient_since = None
                start = int(below[-1]) + 1
            if self.incipient_since is None:
                up = np.flatnonzero(inc[start:])
                if len(up):
                    self.incipient_since = float(t[i + start + int(up[0])])
        if j < len(t):  # gross slip starts at j
            qj = q[k]
            lin = math.hypot(qj[0], qj[1])
            kind = "linear" if lin >= abs(qj[2]) else "rotational"
            t_on = float(t[j])
            t_inc = self.incipient_since if self.incipient_since is not None else t_on
            self.events.append(SlipEvent(kind, t_inc, t_on, fn_onset=float(fn[j])))
            self.mode = SLIP
            self.v = np.zeros(3)
            self._ss_t0 = t_on
            self.incipient_since = None
        return j

    def _slip_step(self, t: FloatArray, q_ext: FloatArray, fn: FloatArray,
                   held: npt.NDArray[np.bool_], tg: FloatArray, i: int, out: BlockOut,
                   ) -> int:
        """One grid step of gross slip (semi-implicit friction: it never reverses V)."""
        o = self.obj
        ev = self.events[-1]
        ti = float(t[i])
        if not held[i]:
            self.drop_now(ti)
            return i
        q = self._q_applied(q_ext[i], tg[i], self.rot_rad)
        f_n = float(fn[i])
        damp = np.array([o.damping, o.damping, o.damping_rot])
        # friction capped so that it never reverses V; damping implicit (stiff: c·dt/m
        # may exceed 1)
        v_trial = self.v + DT / o.mass_kg * q
        sp = float(np.sqrt(v_trial @ v_trial))
        fric = o.mu_k * f_n
        dv_fric = DT / o.mass_kg * fric
        u_s = float(utilisation(q, o.mu_s, f_n))
        if sp <= dv_fric and u_s < 1.0:
            # friction stops it and static friction holds: re-stick
            self.v = np.zeros(3)
            self.mode = STICK
            ev.t_end = ti
            return i  # this point is re-evaluated as stick
        if sp > 0.0:
            vhat = v_trial / sp
        else:
            mag = float(np.sqrt(q @ q))
            vhat = q / mag if mag > 0 else np.array([0.0, 1.0, 0.0])
        self.v = (v_trial - min(dv_fric, sp) * vhat) / (1.0 + DT * damp / o.mass_kg)
        self.slide_mm = self.slide_mm + self.v[:2] * DT * 1000.0
        self.rot_rad += float(self.v[2]) * DT / (TORSION_K * o.a_mm / 1000.0)
        # micro-vibration of stick-slip along the slip direction, built up in ~5 ms
        age = ti - self._ss_t0
        amp = o.ss_gain * (o.mu_s - o.mu_k) * f_n * (1.0 - math.exp(-age / 0.005))
        wobble = amp * float(stick_slip(np.asarray(2.0 * math.pi * o.ss_hz * age)))
        out.q[i] = fric * vhat + wobble * vhat
        out.fn_ripple[i] = 0.3 * wobble
        out.u[i] = max(u_s, 1.0)
        out.c_over_a[i] = 0.0
        out.mode[i] = SLIP
        out.slide_mm[i] = self.slide_mm
        out.rot_rad[i] = self.rot_rad
        ev.peak_slip_mm = max(ev.peak_slip_mm, float(np.hypot(*self.slide_mm)))
        ev.peak_rot_deg = max(ev.peak_rot_deg, abs(math.degrees(self.rot_rad)))
        if (np.hypot(*self.slide_mm) >= o.s_drop_mm or abs(self.rot_rad) >= o.phi_drop_rad
                or f_n < FZ_LOST_N):
            self.drop_now(ti)
        return i + 1
