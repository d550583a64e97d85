"""The dive benchmark's OOD on ordinary grasps split by where the reference says the
contact was, against the card's limit and issue 14's 3 mm novelty (no simulator: a
synthetic trace of four grasps at known offsets)."""

from __future__ import annotations

import math

import numpy as np
from seaskin_host.evaluation.dive import OFFSET_BINS, Replayed, offset_edges, score_finger

RATE = 500.0
OFFSETS = (0.6, 1.8, 2.4, 3.3)  # mm: inside, near, past a 2 mm limit, and novel
FLAGGED = (0.0, 0.25, 0.5, 1.0)  # the share of each grasp's samples flagged


def trace() -> tuple[Replayed, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    t = np.arange(0.0, 4 * 3.0, 1 / RATE)
    w = np.zeros((len(t), 4))
    c = np.full((len(t), 2), np.nan)
    ood = np.zeros(len(t), bool)
    for g, (r, share) in enumerate(zip(OFFSETS, FLAGGED, strict=True)):
        on = np.flatnonzero((t >= 3.0 * g + 1.0) & (t < 3.0 * g + 2.0))  # 1 s at 6 N
        w[on, 2] = 6.0
        c[on] = [r, 0.0]
        ood[on[:round(share * len(on))]] = True
    rep = Replayed(t, w, w, w[:, 2] > 0.3, ood, np.full(len(t), 101_325.0))
    return rep, t, w, (t, c)


def test_ordinary_grasps_are_split_by_the_reference_contact_offset() -> None:
    rep, t, w, contact = trace()
    s = score_finger(rep, t, w, None, contact, 2.0)
    assert offset_edges(2.0) == [0.0, 1.5, 2.0, 3.0, math.inf]
    bins = s["by_offset"]
    assert [b.name for b in bins] == list(OFFSET_BINS)
    assert [b.grasps for b in bins] == [1, 1, 1, 1]
    np.testing.assert_allclose([b.flagged for b in bins], FLAGGED, atol=1e-9)
    np.testing.assert_allclose([b.share for b in bins], [0.25] * 4, atol=1e-9)
    # the figure is all of them together
    assert math.isclose(s["ood_ordinary"], float(np.mean(FLAGGED)), abs_tol=1e-9)


def test_no_contact_model_or_no_offsets_no_split() -> None:
    rep, t, w, contact = trace()
    assert score_finger(rep, t, w, None, contact, math.nan)["by_offset"] == ()
    assert score_finger(rep, t, w, None, None, 2.0)["by_offset"] == ()
    unknown = (contact[0], np.full_like(contact[1], np.nan))
    assert score_finger(rep, t, w, None, unknown, 2.0)["by_offset"] == ()
