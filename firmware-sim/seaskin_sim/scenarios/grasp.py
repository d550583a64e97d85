"""Repeated grasps: approach, squeeze, hold (with in-hand rotation), slip, release.

One grasp on every finger at once (the fingers oppose: they share the squeeze, see
mirrored shear and opposite torque). Values are drawn per grasp from ``seed``. The
contact centre moves by ``jitter_mm`` (1 σ) between grasps, a millimetre or two as a
gripper regrasps (issue 3; §4.4.2 assumes it "generally known and repeatable").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Scenario, constant
from .tracks import Track

Keys = list[tuple[float, list[float]]]


def grasp_keys(rng: np.random.Generator, t0: float, nodes: int, slip: bool,
               ) -> tuple[list[Keys], dict[str, Any], float]:
    """Keyframes of one grasp starting at t0 for every node; returns (keys, row, end)."""
    approach, squeeze, hold, rotate, release = 0.8, 0.6, 2.4, 0.8, 0.5
    fz = float(rng.uniform(4.0, 12.0))
    weight = float(rng.uniform(0.5, 3.0))  # the object's weight, shared as fy
    push = float(rng.uniform(-1.5, 1.5))
    twist = float(rng.uniform(-25.0, 25.0))
    t_contact = t0 + approach
    t_held = t_contact + squeeze
    t_rot = t_held + 0.6
    t_rot_end = t_rot + rotate
    t_release = t_held + hold
    t_end = t_release + release
    keys: list[Keys] = []
    for node in range(nodes):
        sign = 1.0 if node % 2 == 0 else -1.0
        held = [sign * push, weight / max(nodes, 1), fz, 0.0]
        rot = [held[0], held[1], held[2], sign * twist]
        k: Keys = [(t0, [0.0] * 4), (t_contact, [0.0] * 4), (t_held, held), (t_rot, held),
                   (t_rot_end, rot)]
        if slip:
            # rotational slip: the torque lets go in ~20 ms, then sticks again lower
            t_slip = t_rot_end + 0.4
            slipped = [rot[0] * 0.8, rot[1] * 0.7, rot[2], rot[3] * 0.3]
            k += [(t_slip, rot), (t_slip + 0.02, slipped), (t_release, slipped)]
        else:
            k += [(t_release, rot)]
        k.append((t_end, [0.0] * 4))
        keys.append(k)
    row = {"t_start": t0, "t_contact": t_contact, "t_held": t_held, "t_release": t_release,
           "t_end": t_end, "fz": fz, "fy": weight, "fx": push, "tz": twist / 1000.0,
           "slip": slip}
    return keys, row, t_end


def grasp_series(rng: np.random.Generator, t: float, nodes: int, grasps: int,
                 jitter_mm: float, gap_s: float,
                 ) -> tuple[list[Keys], list[Keys], list[dict[str, Any]], float]:
    """``grasps`` grasps from time t, ``gap_s`` apart; every third one slips.

    Returns per-node wrench keys, per-node contact keys (the contact moves while the
    finger is open), one row per grasp, and the time after the last gap.
    """
    keys: list[Keys] = [[(0.0, [0.0] * 4)] for _ in range(nodes)]
    ckeys: list[Keys] = [[(0.0, [0.0, 0.0])] for _ in range(nodes)]
    rows = []
    for g in range(grasps):
        gk, row, t_end = grasp_keys(rng, t, nodes, slip=bool(g % 3 == 2))
        for n in range(nodes):
            keys[n] += gk[n]
            c = np.clip(rng.normal(0.0, jitter_mm, 2), -2.5 * jitter_mm, 2.5 * jitter_mm)
            ckeys[n] += [(t + 0.1, ckeys[n][-1][1]), (t + 0.3, [float(c[0]), float(c[1])])]
        rows.append({"grasp": g, **row})
        t = t_end + gap_s
    return keys, ckeys, rows, t


def build(nodes: int = 1, seed: int = 0, grasps: int = 20, rest_s: float = 1.0,
          pressure_kpa: float = 101.325, temperature_c: float = 20.0,
          jitter_mm: float = 1.0, duration: float | None = None, **_: Any) -> Scenario:
    rng = np.random.default_rng(seed)
    keys, ckeys, rows, period = grasp_series(rng, 1.0, nodes, grasps, jitter_mm, rest_s)
    return Scenario("grasp", [Track.of(k, period=period) for k in keys],
                    [Track.of(k, period=period) for k in ckeys], constant([pressure_kpa]),
                    constant([temperature_c]), duration, rows,
                    {"grasps": grasps, "cycle_s": period, "jitter_mm": jitter_mm})
