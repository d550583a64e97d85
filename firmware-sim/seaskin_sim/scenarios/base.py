"""The scenario contract and the registry of named scenarios."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import SeaskinError

from .tracks import Track

FloatArray = npt.NDArray[np.float64]

#: Seawater: ρ = 1025 kg/m³, g = 9.81 m/s²; surface pressure 101.325 kPa.
SURFACE_KPA = 101.325
KPA_PER_M = 1025.0 * 9.81 / 1000.0


def depth_to_kpa(depth_m: npt.ArrayLike) -> FloatArray:
    return SURFACE_KPA + KPA_PER_M * np.asarray(depth_m, dtype=np.float64)


def kpa_to_depth(kpa: npt.ArrayLike) -> FloatArray:
    return (np.asarray(kpa, dtype=np.float64) - SURFACE_KPA) / KPA_PER_M


@dataclass(frozen=True)
class Conditions:
    """What every node feels at sample times t (T,).

    ``wrench`` (nodes, T, 4): fx, fy, fz in N (fz > 0 presses), τz in N·mm;
    ``contact_mm`` (nodes, T, 2); ``pressure_kpa`` and ``water_c`` (T,); ``stick``
    (nodes, T, 3), optional: partial slip at the contact, (1 − c/a, stick-zone centre
    x, y in mm) — see :func:`seaskin_sim.physics.mechanics.stick_weights`.
    """

    t: FloatArray
    wrench: FloatArray
    contact_mm: FloatArray
    pressure_kpa: FloatArray
    water_c: FloatArray
    stick: FloatArray | None = None


@dataclass
class Scenario:
    """Tracks per node plus environment; ``duration`` None runs until stopped."""

    name: str
    wrench: list[Track]
    contact: list[Track]
    pressure_kpa: Track
    water_c: Track
    duration: float | None
    loads: list[dict[str, Any]] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def nodes(self) -> int:
        return len(self.wrench)

    def conditions(self, t: npt.ArrayLike) -> Conditions:
        tt = np.asarray(t, dtype=np.float64)
        return Conditions(
            tt,
            np.stack([w(tt) for w in self.wrench]),
            np.stack([c(tt) for c in self.contact]),
            self.pressure_kpa(tt)[:, 0],
            self.water_c(tt)[:, 0])


def constant(value: list[float] | tuple[float, ...]) -> Track:
    return Track.of([(0.0, value)], ease=False)


def names() -> tuple[str, ...]:
    return ("testbed", "dive", "grasp", "idle", "grip")


def build(name: str, **options: Any) -> Scenario:
    """A scenario by name with its options (see each module's ``build``)."""
    from . import dive, grasp, grip, idle, testbed

    table: dict[str, Callable[..., Scenario]] = {
        "testbed": testbed.build, "dive": dive.build, "grasp": grasp.build, "idle": idle.build,
        "grip": grip.build}
    if name not in table:
        raise SeaskinError(f"unknown scenario {name!r}; choose from {', '.join(names())}")
    return table[name](**options)
