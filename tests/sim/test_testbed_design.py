"""The testbed's designed load set (--design corners): the set a short per-skin fit is
meant to start from (docs/host-tools.md), and the random stream it leaves alone."""

from __future__ import annotations

import numpy as np
import pytest
from seaskin_sim.scenarios import build
from seaskin_sim.scenarios.testbed import design_loads


def test_the_corners_design_spans_the_load_box_then_random_loads() -> None:
    ranges = [(-5.0, 5.0), (-5.0, 5.0), (0.0, 10.0), (-30.0, 30.0)]
    corners = np.array(design_loads("corners", ranges))
    assert corners.shape == (17, 4)
    assert len({tuple(c) for c in corners[:16]}) == 16  # every corner once
    for i, (lo, hi) in enumerate(ranges):
        assert set(corners[:16, i]) == {lo, hi}
    assert corners[16].tolist() == [0.0, 0.0, 5.0, 0.0]
    assert design_loads("random", ranges) == []
    with pytest.raises(ValueError, match="design 'grid'"):
        design_loads("grid", ranges)
    sc = build("testbed", loads=20, seed=3, design="corners", load_scale=0.5)
    rows = sc.loads
    assert [r["fx"] for r in rows[:4]] == [-2.5, 2.5, -2.5, 2.5]
    assert {r["tz"] for r in rows[:16]} == {-0.015, 0.015}  # N·m
    assert rows[16]["fz"] == 2.5 and rows[16]["fx"] == 0.0
    assert len(rows) == 20 and len({r["fx"] for r in rows[17:]}) == 3  # uniform after
    assert sc.meta["design"] == "corners"


def test_a_random_testbed_draws_the_loads_it_always_drew() -> None:
    # the design option must not move the random stream: datasets stay reproducible
    rng = np.random.default_rng(11)
    first = []
    for _ in range(3):
        first.append([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(0, 10),
                      rng.uniform(-30, 30) / 1000.0])
        rng.normal(0.0, 0.25, 2)  # the contact jitter drawn after each load
    rows = build("testbed", loads=3, seed=11).loads
    assert np.allclose([[r["fx"], r["fy"], r["fz"], r["tz"]] for r in rows], first)
