"""A dive: surface, descent, grasps at depth, ascent — several fingers.

Depth → absolute pressure for seawater (1025 kg/m³). The water cools with depth
through a thermocline (``surface_c`` to ``deep_c`` with a 30 m scale). The skin's
baseline transient after each change of pressure (§3.4.2) is the skin model's; the
scenario only sets the pressure. Grasps are :mod:`.grasp`'s.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Scenario, depth_to_kpa
from .grasp import grasp_series
from .tracks import Track

THERMOCLINE_M = 30.0


def water_temperature(depth_m: np.ndarray, surface_c: float, deep_c: float) -> np.ndarray:
    return deep_c + (surface_c - deep_c) * np.exp(-np.asarray(depth_m) / THERMOCLINE_M)


def build(nodes: int = 2, seed: int = 0, depth_m: float = 100.0, descent_m_s: float = 1.0,
          grasps: int = 6, surface_s: float = 5.0, settle_s: float = 10.0,
          surface_c: float = 20.0, deep_c: float = 4.0, jitter_mm: float = 1.0,
          **_: Any) -> Scenario:
    rng = np.random.default_rng(seed)
    t_desc = surface_s
    t_bottom = t_desc + depth_m / descent_m_s
    t = t_bottom + settle_s
    keys, ckeys, rows, t = grasp_series(rng, t, nodes, grasps, jitter_mm, 2.0)
    t_ascent = t + settle_s
    t_surface = t_ascent + depth_m / descent_m_s
    end = t_surface + surface_s
    depth_keys = [(0.0, [0.0]), (t_desc, [0.0]), (t_bottom, [depth_m]), (t_ascent, [depth_m]),
                  (t_surface, [0.0]), (end, [0.0])]
    grid = np.arange(0.0, end + 1.0, 1.0)
    depth = Track.of(depth_keys, ease=False)(grid)[:, 0]
    pressure = Track(grid, depth_to_kpa(depth)[:, None], ease=False)
    water = Track(grid, water_temperature(depth, surface_c, deep_c)[:, None], ease=False)
    return Scenario("dive", [Track.of(k) for k in keys], [Track.of(k) for k in ckeys],
                    pressure, water, end, rows,
                    {"depth_m": depth_m, "descent_m_s": descent_m_s, "grasps": grasps,
                     "t_bottom": t_bottom, "t_ascent": t_ascent, "t_surface": t_surface,
                     "surface_c": surface_c, "deep_c": deep_c, "jitter_mm": jitter_mm})
