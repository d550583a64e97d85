"""``…/grip`` thinned to ``[zenoh] grip_rate_hz``: never a sample with an event or a new
grasp/slip state left out, at most the rate otherwise, and the same however the stream
is cut."""

from __future__ import annotations

import numpy as np
from seaskin_gateway.core.grip import GraspState, GripColumns, GripEvent, SlipKind
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.sinks.records import GripThinner

RATE = 500.0


def _batch(n: int = 3000) -> tuple[WrenchBatch, list[GripEvent]]:
    """Two fingers (nodes 4 and 7) at 500 Hz: free, holding, a slip, free again."""
    node = np.tile([4, 7], n // 2)
    t = 100.0 + np.repeat(np.arange(n // 2), 2) / RATE
    state = np.full(n, GraspState.FREE, np.int8)
    state[400:2400] = GraspState.HOLDING
    state[1500:1700] = GraspState.SLIPPING
    slip = np.where(state == GraspState.SLIPPING, SlipKind.GROSS, SlipKind.NONE).astype(np.int8)
    state[2400:2402] = GraspState.DROPPED
    margin = np.where(state == GraspState.HOLDING, 0.5, np.nan)
    z = np.zeros(n)
    grip = GripColumns(state, margin, margin, slip)
    b = WrenchBatch(node, np.arange(n) % 256, t, np.zeros((n, 8)), np.zeros((n, 7)),
                    np.zeros((n, 7)), np.zeros((n, 4)), np.zeros((n, 4)), z,
                    np.zeros(n, np.int64), state != GraspState.FREE, np.zeros((n, 7), bool),
                    grip)
    events = [GripEvent(0, float(t[1500]), "slip", "linear"),
              GripEvent(1, float(t[1001]), "incipient", "linear")]  # mid-hold
    return b, events


def _kept(thin: GripThinner, b: WrenchBatch, events: list[GripEvent],
          cuts: list[int]) -> WrenchBatch:
    parts = []
    for a, z in zip([0, *cuts], [*cuts, len(b)], strict=True):
        rows = np.arange(a, z)
        ts = set(b.t[rows].tolist())
        parts.append(thin.select(b.select(rows), [e for e in events if e.t in ts]))
    return WrenchBatch.concat(parts)


def test_events_and_changes_always_pass_and_the_rest_is_thinned() -> None:
    b, events = _batch()
    out = GripThinner(100.0, [4, 7]).select(b, events)
    assert out.grip is not None
    for n in (4, 7):
        mine = out.node == n
        t = out.t[mine]
        src = b.node == n
        # every change of state of the finger's stream is published
        st = b.grip.state[src]  # type: ignore[union-attr]
        changes = set(b.t[src][np.flatnonzero(np.diff(st) != 0) + 1].tolist())
        assert changes <= set(t.tolist())
        # otherwise about 100 a second: never more, and no gap beyond one period + a sample
        dt = np.diff(t)
        duration = b.t[src][-1] - b.t[src][0]
        assert len(t) <= duration * 100 + 1 + len(changes) + 1
        assert dt.max() <= 0.01 + 1 / RATE + 1e-9
    for e in events:
        n = (4, 7)[e.finger]
        assert e.t in set(out.t[out.node == n].tolist())
    assert len(out) < len(b) / 4


def test_thinning_does_not_depend_on_the_cuts() -> None:
    b, events = _batch()
    whole = GripThinner(100.0, [4, 7]).select(b, events)
    for cuts in ([1], [7, 8, 999, 1500, 1501], list(range(3, 3000, 37))):
        got = _kept(GripThinner(100.0, [4, 7]), b, events, cuts)
        assert np.array_equal(got.t, whole.t) and np.array_equal(got.node, whole.node)


def test_zero_rate_keeps_every_row() -> None:
    b, events = _batch()
    assert GripThinner(0.0, [4, 7]).select(b, events) is b
