"""The grip stage's contract: codes and labels agree, the fixed-μ rule's margin and
states, and the result does not depend on how the stream is cut."""

from __future__ import annotations

import numpy as np
from seaskin_gateway.core import schema
from seaskin_gateway.core.grip import EVENT_KINDS, FrictionCone, GraspState, SlipKind


def test_labels_follow_the_codes() -> None:
    assert tuple(s.label for s in GraspState) == schema.GRASP_STATES
    assert tuple(s.name.lower() for s in SlipKind) == schema.SLIP_STATES
    kinds = schema.PAYLOAD_SCHEMAS["grip"]["properties"]["event"]["properties"]["kind"]
    assert tuple(kinds["enum"]) == EVENT_KINDS


def _grasp(n: int = 400) -> tuple[np.ndarray, ...]:
    """Two fingers: a grasp whose shear ramps past μ·fz, then the contact ends."""
    t = np.repeat(np.arange(n // 2) / 500.0, 2)
    fi = np.tile([0, 1], n // 2)
    w = np.zeros((n, 4))
    contact = np.zeros(n, bool)
    contact[40:300] = True
    w[40:300, 2] = 5.0
    w[40:300, 1] = np.linspace(0.0, 6.0, 260)  # μ = 0.8: the limit is 4 N
    return t, fi, w, contact


def test_friction_cone_margin_states_and_events() -> None:
    t, fi, w, contact = _grasp()
    cols, events = FrictionCone(2, mu=0.8, min_fz=0.5).update(t, fi, w, contact)
    assert np.isnan(cols.margin[~contact]).all()
    inside = contact & (w[:, 1] < 3.9)
    np.testing.assert_allclose(cols.margin[inside], 1 - w[inside, 1] / 4.0)
    assert (cols.state[inside] == GraspState.HOLDING).all()
    assert (cols.state[contact & (w[:, 1] > 4.01)] == GraspState.SLIPPING).all()
    assert (cols.slip[contact & (w[:, 1] > 4.01)] == SlipKind.GROSS).all()
    assert (cols.state[300:302] == GraspState.DROPPED).all()  # slipping as it ended
    assert [e.kind for e in events] == ["slip", "slip", "dropped", "dropped"]
    assert {e.finger for e in events} == {0, 1}


def test_friction_cone_is_cut_invariant() -> None:
    t, fi, w, contact = _grasp()
    whole, ev = FrictionCone(2, mu=0.8, min_fz=0.5).update(t, fi, w, contact)
    rule = FrictionCone(2, mu=0.8, min_fz=0.5)
    parts = []
    events = []
    for a, b in ((0, 7), (7, 150), (150, 299), (299, 301), (301, 400)):
        c, e = rule.update(t[a:b], fi[a:b], w[a:b], contact[a:b])
        parts.append(c)
        events += e
    for f in ("state", "margin", "confidence", "slip"):
        got = np.concatenate([getattr(p, f) for p in parts])
        assert np.array_equal(got, getattr(whole, f), equal_nan=True), f
    assert events == ev
