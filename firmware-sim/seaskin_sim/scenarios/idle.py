"""An unloaded skin at a constant pressure and temperature (tare, baseline, noise)."""

from __future__ import annotations

from typing import Any

from .base import Scenario, constant


def build(nodes: int = 1, pressure_kpa: float = 101.325, temperature_c: float = 20.0,
          duration: float | None = None, **_: Any) -> Scenario:
    return Scenario("idle", [constant([0.0] * 4) for _ in range(nodes)],
                    [constant([0.0, 0.0]) for _ in range(nodes)], constant([pressure_kpa]),
                    constant([temperature_c]), duration)
