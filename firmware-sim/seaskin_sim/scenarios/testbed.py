"""The calibration protocol of §4.5.3–4.5.4: N random loads on one finger.

Each load is (1) baseline, no load; (2) a ramp while the platform moves; (3) a 2 s
hold (§4.5.2: "held constant for two seconds"); (4) a ramp down. Loads are uniform in
fx, fy ∈ [−5, 5] N, fz ∈ [0, 10] N, τz ∈ [−30, 30] N·mm (§4.5.4.1). The contact
centre jitters between loads by ``jitter_mm`` (1 σ, clipped at 3σ): care was taken to
hold it constant (§4.7.2.1), so the default is small; ``offset_mm`` moves it that far
from the calibrated centre, in a random direction per load (a finger pressed elsewhere).
``load_scale`` scales every range (2: loads up to twice the calibrated ones). The
chamber's pressure and temperature are constant and equilibrated.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Scenario, constant
from .tracks import Track

FX_RANGE = (-5.0, 5.0)
FY_RANGE = (-5.0, 5.0)
FZ_RANGE = (0.0, 10.0)
TZ_RANGE_NMM = (-30.0, 30.0)
DESIGNS = ("random", "corners")


def design_loads(design: str, ranges: list[tuple[float, float]]) -> list[list[float]]:
    """The designed loads (fx, fy, fz, τz, in the units of ``ranges``) that come first;
    the testbed's further loads are uniform in the box.

    ``random``: none (every load uniform in the box). ``corners``: the box's 16 corners
    (every combination of each load's two ends, fx fastest), then its centre. A short
    per-skin fit from these sees every load's extremes together, where 20 random loads
    leave gaps (docs/host-tools.md: the worst R² of the fit on tuning skins 0.990 from
    the corners against 0.984 from random loads).
    """
    if design not in DESIGNS:
        raise ValueError(f"design {design!r}: choose one of {', '.join(DESIGNS)}")
    lo = np.array([r[0] for r in ranges])
    hi = np.array([r[1] for r in ranges])
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    if design == "random":
        return []
    signs = [np.array([(i >> b & 1) * 2 - 1 for b in range(4)], float) for i in range(16)]
    signs.append(np.zeros(4))
    return [[float(v) for v in mid + s * half] for s in signs]


def designed_count(design: str, loads: int) -> int:
    """How many of ``loads`` are the design's (the first ones)."""
    return min(loads, len(design_loads(design, [(0.0, 1.0)] * 4)))


def build(loads: int = 1000, seed: int = 0, nodes: int = 1, pressure_kpa: float = 101.325,
          temperature_c: float = 20.0, jitter_mm: float = 0.25, lead_in_s: float = 1.0,
          baseline_s: float = 0.6, ramp_s: float = 0.5, hold_s: float = 2.0,
          endless: bool = False, offset_mm: float = 0.0, load_scale: float = 1.0,
          design: str = "random", **_: Any) -> Scenario:
    rng = np.random.default_rng(seed)
    k = float(load_scale)
    ranges = [(lo * k, hi * k) for lo, hi in (FX_RANGE, FY_RANGE, FZ_RANGE, TZ_RANGE_NMM)]
    period = baseline_s + 2 * ramp_s + hold_s
    wrench_tracks, contact_tracks = [], []
    rows: list[dict[str, Any]] = []
    for node in range(nodes):
        keys: list[tuple[float, list[float]]] = [(0.0, [0.0] * 4)]
        ckeys: list[tuple[float, list[float]]] = [(0.0, [0.0, 0.0])]
        designed = design_loads(design, ranges)
        for k in range(loads):
            w = designed[k] if k < len(designed) else [float(rng.uniform(*r)) for r in ranges]
            c = np.clip(rng.normal(0.0, jitter_mm, 2), -3 * jitter_mm, 3 * jitter_mm)
            if offset_mm:
                a = float(rng.uniform(0.0, 2 * np.pi))
                c = c + offset_mm * np.array([np.cos(a), np.sin(a)])
            t0 = lead_in_s + k * period
            t_up, t_hold = t0 + baseline_s, t0 + baseline_s + ramp_s
            t_down, t_end = t_hold + hold_s, t_hold + hold_s + ramp_s
            keys += [(t_up, [0.0] * 4), (t_hold, w), (t_down, w), (t_end, [0.0] * 4)]
            # the contact point moves while the finger is lifted (during the baseline)
            ckeys += [(t0 + 0.1 * baseline_s, ckeys[-1][1]),
                      (t0 + 0.2 * baseline_s, [float(c[0]), float(c[1])])]
            rows.append({"node": node, "load": k, "t_baseline": t0, "t_ramp_up": t_up,
                         "t_hold": t_hold, "t_ramp_down": t_down, "t_end": t_end,
                         "fx": w[0], "fy": w[1], "fz": w[2], "tz": w[3] / 1000.0,
                         "contact_x_mm": float(c[0]), "contact_y_mm": float(c[1])})
        end = lead_in_s + loads * period
        keys.append((end + baseline_s, [0.0] * 4))
        cycle = end + baseline_s if endless else None
        wrench_tracks.append(Track.of(keys, ease=True, period=cycle))
        contact_tracks.append(Track.of(ckeys, ease=True, period=cycle))
    duration = None if endless else lead_in_s + loads * period + baseline_s
    return Scenario("testbed", wrench_tracks, contact_tracks,
                    constant([pressure_kpa]), constant([temperature_c]), duration, rows,
                    {"loads": loads, "period_s": period, "baseline_s": baseline_s,
                     "ramp_s": ramp_s, "hold_s": hold_s, "lead_in_s": lead_in_s,
                     "jitter_mm": jitter_mm, "offset_mm": offset_mm,
                     "load_scale": load_scale, "design": design,
                     "designed_loads": designed_count(design, loads),
                     "ranges": {"fx": ranges[0], "fy": ranges[1], "fz": ranges[2],
                                "tz_nmm": ranges[3]}})
