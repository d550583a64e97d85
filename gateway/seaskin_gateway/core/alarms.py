"""Alarms an operator must see, raised on the rising edge of a condition per finger.

* ``overload``: the OVERLOAD flag (a raw wrench component beyond ``[limits]``).
* ``sensor_fault``: the SENSOR_FAULT flag (SKIN_STATUS error bits, DEPTH fault).
* ``taxel_stuck``: the TAXEL_STUCK flag (a taxel's reading stopped changing: a dead
  channel; the wrench is not to be trusted, the servo assist stands down).
* ``taxel_drift``: the TAXEL_DRIFT flag (a taxel's zero walks off the skin's patterns).
* ``slip``: made from the grip stage's events (``core.grip``, ``Pipeline.grip_events``):
  one alarm per ``slip`` event (gross-slip onset) and per ``dropped`` event (the contact
  ended during or right after a slip), its text naming the finger, the slip's mode and
  the margin. This is the one slip rule: whatever detector runs the grip stage decides.
  While a finger's latest grip state is ``slipping``, ``slip:<finger>`` is active.

A condition re-arms when it clears; sinks rate-limit further (MAVLink's STATUSTEXT).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from .flags import BIT
from .grip import GraspState, GripEvent
from .pipeline import WrenchBatch
from .types import Flag

#: alarm kind → its flag, raised on the flag's rising edge per finger
FLAG_ALARMS = {"overload": Flag.OVERLOAD, "sensor_fault": Flag.SENSOR_FAULT,
               "taxel_stuck": Flag.TAXEL_STUCK, "taxel_drift": Flag.TAXEL_DRIFT}
_ALARM_BITS = sum(BIT[f] for f in FLAG_ALARMS.values())  # distinct bits: their OR
_TEXT = {"sensor_fault": "SENSOR FAULT", "taxel_stuck": "TAXEL STUCK",
         "taxel_drift": "TAXEL DRIFT"}
SLIP_EVENTS = ("slip", "dropped")  # grip events that raise the 'slip' alarm


class AlarmEdges:
    def __init__(self, finger_names: Mapping[int, str],
                 finger_order: Iterable[str] | None = None) -> None:
        """``finger_names``: node → name; ``finger_order``: the names in config order (a
        grip event's ``finger`` is its index there; default: by node)."""
        self.names = dict(finger_names)
        self.order = list(finger_order) if finger_order is not None else \
            [self.names[n] for n in sorted(self.names)]
        self.active: dict[tuple[str, str], bool] = {}

    def update(self, batch: WrenchBatch, events: Iterable[GripEvent] = (),
               ) -> list[tuple[str, str, str]]:
        """(kind, finger, text) for each alarm that became active in ``batch``, and one
        'slip' alarm per slip or drop among the call's grip ``events``."""
        out: list[tuple[str, str, str]] = []
        if len(batch) == 0:
            return out
        out.extend(self.grip_alarms(events))
        quiet = not (batch.contact.any() or (batch.flags & _ALARM_BITS).any())
        if quiet and not any(self.active.values()):
            return out  # the usual case: nothing to raise, nothing to re-arm
        conds = {kind: (batch.flags & BIT[f]) != 0 for kind, f in FLAG_ALARMS.items()}
        grip = batch.grip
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
            if grip is not None:
                self.active[("slip", name)] = \
                    int(grip.state[sel][-1]) == GraspState.SLIPPING
        return out

    def grip_alarms(self, events: Iterable[GripEvent]) -> list[tuple[str, str, str]]:
        """A 'slip' alarm per slip onset or drop (see the module docstring)."""
        out = []
        for e in events:
            if e.kind not in SLIP_EVENTS:
                continue
            name = self.order[e.finger] if 0 <= e.finger < len(self.order) \
                else f"finger{e.finger}"
            if e.kind == "slip":
                self.active[("slip", name)] = True
            out.append(("slip", name, grip_text(name, e)))
        return out

    def current(self) -> list[str]:
        return sorted(f"{k}:{f}" for (k, f), on in self.active.items() if on)


def grip_text(finger: str, e: GripEvent) -> str:
    """``f0 SLIP linear margin 0.00`` / ``f0 DROPPED after rotational slip``."""
    margin = "–" if not math.isfinite(e.margin) else f"{e.margin:.2f}"
    if e.kind == "dropped":
        return f"{finger} DROPPED after {e.mode + ' ' if e.mode else ''}slip"
    return f"{finger} SLIP {e.mode or 'linear'} margin {margin}"


def _text(kind: str, finger: str, w: np.ndarray) -> str:
    if kind == "overload":
        return (f"{finger} OVERLOAD fx{w[0]:.1f} fy{w[1]:.1f} fz{w[2]:.1f}N "
                f"tz{w[3] * 1000:.0f}mNm")
    return f"{finger} {_TEXT[kind]}"
