"""Grasp state, grip margin and slip, per sample: the pure core's last stage.

Every processed sample gets :class:`GripColumns` (one row per row of the call, in input
order) and the call's :class:`GripEvent` list (slip onsets, re-sticks, releases, drops).
The labels of the codes are ``core.schema``'s ``GRASP_STATES`` and ``SLIP_STATES`` (in
code order). The grasp state runs free → contact → holding → slipping → released | dropped:

* ``free``: the skin is unloaded (no contact);
* ``contact``: loaded, but too lightly (|fz| < ``grip.min_fz``) to call it a grasp;
* ``holding``: a grasp with tangential load inside the friction limit;
* ``slipping``: the object moves on the skin (gross slip);
* ``released``: the contact ended while holding (the gripper opened);
* ``dropped``: the contact ended during or right after gross slip (the object fell).

``released`` and ``dropped`` last one sample each; the next is ``free`` (or a new
contact). ``margin`` is 0..1 (1: far from slip, 0: at the friction limit) while in
``contact``/``holding``/``slipping``, NaN otherwise; ``confidence`` 0..1 says how much
of the margin rests on measurement rather than on the prior μ.

:class:`FrictionCone` is today's rule (a fixed μ, ``core.alarms``) written as a margin:
1 − |f_t| / (μ·|fz|). It is the baseline a slip detector is judged against.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class GraspState(IntEnum):
    FREE = 0
    CONTACT = 1
    HOLDING = 2
    SLIPPING = 3
    RELEASED = 4
    DROPPED = 5

    @property
    def label(self) -> str:
        return self.name.lower()


class SlipKind(IntEnum):
    NONE = 0
    INCIPIENT = 1  # partial slip at the patch edge: the grasp still holds
    GROSS = 2  # the object moves


EVENT_KINDS = ("incipient", "slip", "restick", "released", "dropped")
SLIP_MODES = ("linear", "rotational", "")


@dataclass(frozen=True)
class GripColumns:
    """One row per sample: ``state`` (GraspState codes), ``margin`` and ``confidence``
    (0..1, NaN when no grasp), ``slip`` (SlipKind codes)."""

    state: npt.NDArray[np.int8]
    margin: FloatArray
    confidence: FloatArray
    slip: npt.NDArray[np.int8]

    def __len__(self) -> int:
        return int(self.state.shape[0])

    def select(self, rows: npt.NDArray[np.intp]) -> GripColumns:
        return GripColumns(self.state[rows], self.margin[rows], self.confidence[rows],
                           self.slip[rows])

    @staticmethod
    def concat(parts: Sequence[GripColumns]) -> GripColumns:
        cols = {f: np.concatenate([getattr(p, f) for p in parts]) for f in GRIP_FIELDS}
        return GripColumns(**cols)

    @staticmethod
    def empty(n: int) -> GripColumns:
        return GripColumns(np.zeros(n, np.int8), np.full(n, np.nan), np.full(n, np.nan),
                           np.zeros(n, np.int8))


GRIP_FIELDS: tuple[str, ...] = tuple(GripColumns.__dataclass_fields__)


@dataclass(frozen=True)
class GripEvent:
    """A change an operator (or the assist) acts on. ``finger``: the finger's index in
    the config; ``t``: the sample's bus time; ``kind``: one of :data:`EVENT_KINDS`;
    ``mode``: 'linear' or 'rotational' for slips ('' otherwise); ``margin`` at the event."""

    finger: int
    t: float
    kind: str
    mode: str = ""
    margin: float = float("nan")


class FrictionCone:
    """The fixed-μ rule as a margin and a state (see the module docstring).

    ``update`` takes one call's rows: bus times ``t``, finger index per row ``fi``, the
    filtered wrenches [N, 4] and the contact flags; state carries across calls, so the
    result does not depend on how the stream is cut."""

    def __init__(self, n_fingers: int, *, mu: float, min_fz: float) -> None:
        self.mu = float(mu)
        self.min_fz = float(min_fz)
        self._prev_contact = np.zeros(n_fingers, bool)
        self._prev_slip = np.zeros(n_fingers, bool)

    def update(self, t: FloatArray, fi: IntArray, wrench: FloatArray,
               contact: npt.NDArray[np.bool_]) -> tuple[GripColumns, list[GripEvent]]:
        fz = np.abs(wrench[:, 2])
        shear = np.hypot(wrench[:, 0], wrench[:, 1])
        grasp = contact & (fz >= self.min_fz)
        with np.errstate(divide="ignore", invalid="ignore"):
            margin = np.clip(1.0 - shear / (self.mu * fz), 0.0, 1.0)
        margin = np.where(contact, np.where(grasp, margin, 1.0), np.nan)
        slipping = grasp & (margin <= 0.0)
        state = np.where(contact, GraspState.CONTACT, GraspState.FREE).astype(np.int8)
        state[grasp] = GraspState.HOLDING
        state[slipping] = GraspState.SLIPPING
        events: list[GripEvent] = []
        for k in np.unique(fi).tolist():
            rows = np.flatnonzero(fi == k)
            c = contact[rows]
            s = slipping[rows]
            pc = np.concatenate(([self._prev_contact[k]], c[:-1]))
            ps = np.concatenate(([self._prev_slip[k]], s[:-1]))
            ended = rows[pc & ~c]
            state[ended] = np.where(ps[pc & ~c], GraspState.DROPPED, GraspState.RELEASED)
            for i in rows[s & ~ps].tolist():
                events.append(GripEvent(k, float(t[i]), "slip", "linear", float(margin[i])))
            for i, dropped in zip(ended.tolist(), ps[pc & ~c].tolist(), strict=True):
                events.append(GripEvent(k, float(t[i]), "dropped" if dropped else "released"))
            self._prev_contact[k] = bool(c[-1])
            self._prev_slip[k] = bool(s[-1])
        conf = np.where(np.isnan(margin), np.nan, 0.0)  # the margin rests on the prior μ
        events.sort(key=lambda e: e.t)
        return GripColumns(state, margin, conf, np.where(slipping, SlipKind.GROSS,
                                                         SlipKind.NONE).astype(np.int8)), events
