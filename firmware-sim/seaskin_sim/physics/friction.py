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
#: A slip that re-sticks and slips again within this (s) is one event (stick-slip).
MERGE_S = 0.05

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


def stick_zone_offset(q: FloatArray, c_over_a: FloatArray, a_mm: float,
                      pivot_dir: tuple[float, float]) -> FloatArray:
    """Where the stick zone's centre sits (T, 2; mm from the patch centre): inside the
    patch against its trailing edge, a − c from the centre along the direction of
    :func:`incipient_shift` (0 for a stuck patch, c = a)."""
    rot = np.abs(q[:, 2])
    vx = -q[:, 0] + rot * pivot_dir[0]
    vy = -q[:, 1] + rot * pivot_dir[1]
    mag = np.hypot(vx, vy)
    k = np.where(mag > 0.0, a_mm * (1.0 - c_over_a) / np.where(mag > 0.0, mag, 1.0), 0.0)
    return np.stack([k * vx, k * vy], axis=1)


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
                i = self._slip_run(t, q_ext, fn, held, tg, i, out)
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
            last = self.events[-1] if self.events else None
            merged = last is not None and not last.dropped and t_on - last.t_end < MERGE_S
            if merged and last is not None:
                last.t_end = math.nan  # stick-slip: the same slip goes on
            else:
                self.events.append(SlipEvent(kind, t_inc, t_on, fn_onset=float(fn[j])))
            self.mode = SLIP
            self.v = np.zeros(3)
            if not merged:
                self._ss_t0 = t_on
            self.incipient_since = None
        return j

    def _slip_run(self, t: FloatArray, q_ext: FloatArray, fn: FloatArray,
                  held: npt.NDArray[np.bool_], tg: FloatArray, i: int, out: BlockOut,
                  ) -> int:
        """Gross slip from grid point i, one step at a time (plain floats: a few µs a
        step), until re-stick, drop or the block's end; returns the next point."""
        o = self.obj
        ev = self.events[-1]
        n = t.shape[0]
        m = o.mass_kg
        h = DT / m
        dl = 1.0 + DT * o.damping / m
        dr = 1.0 + DT * o.damping_rot / m
        ka_m = TORSION_K * o.a_mm / 1000.0
        w_ss = 2.0 * math.pi * o.ss_hz
        gain = o.ss_gain * (o.mu_s - o.mu_k)
        vx, vy, vr = (float(x) for x in self.v)
        sx, sy = float(self.slide_mm[0]), float(self.slide_mm[1])
        rot = self.rot_rad
        j = i
        stop = n
        rows: list[tuple[float, float, float, float, float, float, float, float]] = []
        while j < stop:
            ti = float(t[j])
            if not held[j]:
                self.drop_now(ti)
                break
            qx, qy, q3 = (float(x) for x in q_ext[j])
            q3 += float(tg[j]) * math.cos(rot)
            f_n = float(fn[j])
            tx, ty, tr = vx + h * qx, vy + h * qy, vr + h * q3
            sp = math.sqrt(tx * tx + ty * ty + tr * tr)
            fric = o.mu_k * f_n
            dv = h * fric
            qmag = math.sqrt(qx * qx + qy * qy + q3 * q3)
            cap = o.mu_s * f_n
            u_s = qmag / cap if cap > 0 else math.inf
            if sp <= dv and u_s < 1.0:
                # friction stops it and static friction holds: re-stick
                vx = vy = vr = 0.0
                self.mode = STICK
                ev.t_end = ti
                break
            if sp > 0.0:
                hx, hy, hr = tx / sp, ty / sp, tr / sp
            elif qmag > 0.0:
                hx, hy, hr = qx / qmag, qy / qmag, q3 / qmag
            else:
                hx, hy, hr = 0.0, 1.0, 0.0
            cut = min(dv, sp)
            vx, vy, vr = (tx - cut * hx) / dl, (ty - cut * hy) / dl, (tr - cut * hr) / dr
            sx += vx * DT * 1000.0
            sy += vy * DT * 1000.0
            rot += vr * DT / ka_m
            # micro-vibration of stick-slip along the slip direction, built up in ~5 ms
            age = ti - self._ss_t0
            ph = w_ss * age
            wob = (gain * f_n * (1.0 - math.exp(-age / 0.005))
                   * (math.sin(ph) + 0.35 * math.sin(2 * ph) + 0.15 * math.sin(3 * ph)) / 1.2)
            f = fric + wob
            rows.append((f * hx, f * hy, f * hr, 0.3 * wob, max(u_s, 1.0), sx, sy, rot))
            slid = math.hypot(sx, sy)
            ev.peak_slip_mm = max(ev.peak_slip_mm, slid)
            ev.peak_rot_deg = max(ev.peak_rot_deg, abs(math.degrees(rot)))
            j += 1
            if slid >= o.s_drop_mm or abs(rot) >= o.phi_drop_rad or f_n < FZ_LOST_N:
                self.slide_mm, self.rot_rad = np.array([sx, sy]), rot
                self.drop_now(ti)
                break
        if rows:
            a = np.asarray(rows)
            k = slice(i, i + len(rows))
            out.q[k] = a[:, 0:3]
            out.fn_ripple[k] = a[:, 3]
            out.u[k] = a[:, 4]
            out.c_over_a[k] = 0.0
            out.mode[k] = SLIP
            out.slide_mm[k] = a[:, 5:7]
            out.rot_rad[k] = a[:, 7]
        if not self.gone:
            self.v = np.array([vx, vy, vr]) if self.mode == SLIP else np.zeros(3)
            self.slide_mm, self.rot_rad = np.array([sx, sy]), rot
        return i + len(rows)
