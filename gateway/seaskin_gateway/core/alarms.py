"""Alarms an operator must see, raised on the rising edge of a condition per finger.

* ``overload``: the OVERLOAD flag (a raw wrench component beyond ``[limits]``).
* ``slip``: in contact and the filtered tangential force beyond the friction cone,
  √(fx² + fy²) > ``slip_mu`` · |fz| with |fz| ≥ ``slip_min_fz`` (a grasp about to slide).
* ``sensor_fault``: the SENSOR_FAULT flag (SKIN_STATUS error bits, DEPTH fault).

A condition re-arms when it clears; sinks rate-limit further (MAVLink's STATUSTEXT).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .flags import BIT
from .pipeline import WrenchBatch
from .types import Flag

_ALARM_BITS = BIT[Flag.OVERLOAD] | BIT[Flag.SENSOR_FAULT]
SLIP_MU = 0.8
SLIP_MIN_FZ = 0.5


class AlarmEdges:
    def __init__(self, finger_names: Mapping[int, str], *, slip_mu: float = SLIP_MU,
                 slip_min_fz: float = SLIP_MIN_FZ) -> None:
        self.names = dict(finger_names)
        self.slip_mu = slip_mu
        self.slip_min_fz = slip_min_fz
        self.active: dict[tuple[str, str], bool] = {}

    def update(self, batch: WrenchBatch) -> list[tuple[str, str, str]]:
        """(kind, finger, text) for each alarm that became active in ``batch``."""
        out: list[tuple[str, str, str]] = []
        if len(batch) == 0:
            return out
        quiet = not (batch.contact.any() or (batch.flags & _ALARM_BITS).any())
        if quiet and not any(self.active.values()):
            return out  # the usual case: nothing to raise, nothing to re-arm
        wf = batch.wrench_filtered
        shear = np.hypot(wf[:, 0], wf[:, 1])
        fz = np.abs(wf[:, 2])
        slip = batch.contact & (fz >= self.slip_min_fz) & (shear > self.slip_mu * fz)
        conds = {"overload": (batch.flags & BIT[Flag.OVERLOAD]) != 0,
                 "slip": slip,
                 "sensor_fault": (batch.flags & BIT[Flag.SENSOR_FAULT]) != 0}
        for node in np.unique(batch.node).tolist():
            sel = batch.node == node
            name = self.names.get(node, f"node{node}")
            for kind, cond in conds.items():
                c = cond[sel]
                was = self.active.get((kind, name), False)
                if c.any() and not was:
                    i = int(np.flatnonzero(c)[0])
                    w = batch.wrench[sel][i]
                    out.append((kind, name, _text(kind, name, w)))
                self.active[(kind, name)] = bool(c[-1])
        return out

    def current(self) -> list[str]:
        return sorted(f"{k}:{f}" for (k, f), on in self.active.items() if on)


def _text(kind: str, finger: str, w: np.ndarray) -> str:
    if kind == "overload":
        return (f"{finger} OVERLOAD fx{w[0]:.1f} fy{w[1]:.1f} fz{w[2]:.1f}N "
                f"tz{w[3] * 1000:.0f}mNm")
    if kind == "slip":
        return f"{finger} SLIP shear {np.hypot(w[0], w[1]):.1f}N fz {w[2]:.1f}N"
    return f"{finger} SENSOR FAULT"
