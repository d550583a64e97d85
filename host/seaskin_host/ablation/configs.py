"""Table 4.1's ten taxel configurations and the dissertation's R² for each.

The published values (Peltola 2022, Table 4.1) were obtained with a per-sample 80/20
split on the real skin; ours use a split by trial on the simulated skin.
"""

from __future__ import annotations

from dataclasses import dataclass

from seaskin_gateway.core.modelcard import OUTPUT_AXES

ON_AXIS = ("L", "R")
OFF_AXIS = ("L'", "R'")
NORMAL = ("N1", "N2")
DISTAL = ("D",)


@dataclass(frozen=True)
class Configuration:
    name: str
    taxels: tuple[str, ...]
    published_r2: tuple[float, float, float, float]  # fx, fy, fz, tz

    @property
    def published(self) -> dict[str, float]:
        return dict(zip(OUTPUT_AXES, self.published_r2, strict=True))

    def keep(self, taxel_names: tuple[str, ...]) -> tuple[bool, ...]:
        unknown = set(self.taxels) - set(taxel_names)
        if unknown:
            raise KeyError(f"configuration {self.name!r} needs taxels {sorted(unknown)} that "
                           f"this skin lacks")
        return tuple(n in self.taxels for n in taxel_names)


CONFIGURATIONS: tuple[Configuration, ...] = (
    Configuration("Distal only", DISTAL, (0.023, 0.918, 0.104, 0.102)),
    Configuration("On-axis only", ON_AXIS, (0.991, 0.081, 0.711, 0.514)),
    Configuration("Normal only", NORMAL, (0.432, 0.347, 0.699, 0.588)),
    Configuration("Off-axis only", OFF_AXIS, (0.875, 0.309, 0.313, 0.694)),
    Configuration("On-axis + Distal", ON_AXIS + DISTAL, (0.994, 0.978, 0.929, 0.763)),
    Configuration("Normal + Distal", NORMAL + DISTAL, (0.751, 0.970, 0.887, 0.877)),
    Configuration("Off-axis + Distal", OFF_AXIS + DISTAL, (0.990, 0.979, 0.719, 0.923)),
    Configuration("On-axis + Distal + Normal", ON_AXIS + DISTAL + NORMAL,
                  (0.997, 0.993, 0.988, 0.984)),
    Configuration("Off-axis + Distal + Normal", OFF_AXIS + DISTAL + NORMAL,
                  (0.997, 0.995, 0.987, 0.995)),
    Configuration("All", NORMAL + ON_AXIS + OFF_AXIS + DISTAL, (0.998, 0.996, 0.991, 0.995)),
)

# The dissertation groups configurations by taxel count; within each group with an
# off-axis member, that member was best on τz (§4.6.2).
TORQUE_GROUPS: tuple[tuple[str, ...], ...] = (
    ("On-axis only", "Normal only", "Off-axis only"),
    ("On-axis + Distal", "Normal + Distal", "Off-axis + Distal"),
    ("On-axis + Distal + Normal", "Off-axis + Distal + Normal"),
)


def by_name(name: str) -> Configuration:
    for c in CONFIGURATIONS:
        if c.name.lower() == name.lower():
            return c
    raise KeyError(name)
