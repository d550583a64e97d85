"""seaskin_host.evaluation.stuck: the scoring of a stuck-channel run and the replay's reading.

The whole evaluation (many simulated runs) is a benchmark; here one short grip run with
channel 2 stuck goes through it, and the scoring is checked on made-up flags."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from seaskin_host.evaluation.stuck import Flagged, detection, format_results, run


def test_detection_counts_the_faulted_node_after_the_start() -> None:
    t = np.repeat(np.arange(10) * 0.1, 2)
    node = np.tile([0, 1], 10)
    stuck = (node == 0) & (t >= 0.65)
    stuck[1] = True  # a false flag on node 1
    d = detection(Flagged(t, node, stuck), 0, 0.5)
    assert (d.faulted, d.flagged, d.false, d.samples) == (5, 3, 1, 20)
    assert math.isclose(d.delay_s, 0.2) and math.isclose(d.share, 0.6)
    never = detection(Flagged(t, node, np.zeros(20, bool)), 0, 0.5)
    assert never.flagged == 0 and math.isnan(never.delay_s)


def test_one_stuck_channel_and_one_clean_run_through_the_replay(tmp_path: Path) -> None:
    det, false = run(tmp_path, seeds=[4], channels=[2], start=3.0, grasps=1, clean_runs=1,
                     dive=False, frame_faults=False)
    assert len(det) == 1 and det[0].faulted > 1000 and det[0].share > 0.9
    assert det[0].false == 0 and 0.049 < det[0].delay_s < 0.06
    assert len(false) == 1 and false[0].samples > 5000 and false[0].false == 0
    assert false[0].pairs > 0 and false[0].repeats < 1e-3 * false[0].pairs
    assert false[0].longest < 10  # a live channel may repeat a reading, but not for long
    text = format_results(det, false)
    assert "grip seed 4, channel 2" in text and "clean grip seed 4" in text
