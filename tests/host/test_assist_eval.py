"""The drops benchmark end to end on one grasp (the figures come from
``seaskin-host assist-eval``; this checks the closed loop runs and obeys its bounds)."""

from __future__ import annotations

import pytest
from seaskin_host.grip.assist_eval import evaluate, gateway_config, reduction, table
from support import ROOT

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1200)]  # ~1 min on an idle machine


def test_one_grasp_closed_loop_off_and_servo() -> None:
    # seed 114: the grasp holds, then a pull past μs·Fn
    figs = evaluate(1, models=ROOT / "models", seed0=114, per_scenario=1)
    off, on = figs["off"], figs["servo"]
    ceiling = gateway_config("servo", ROOT / "models").grip.force_ceiling_n
    assert off.grasps == on.grasps == 1
    assert off.commands == 0 and on.commands > 0  # the servo assist acted on the pull
    assert on.drops <= off.drops
    assert on.max_fz_true_n <= ceiling and on.over_ceiling_s == 0.0
    assert on.max_fz_true_n > off.max_fz_true_n  # it squeezed harder than the pilot
    lines = table(figs, ceiling)
    assert lines[1].split()[-2:] == ["1", "1"]
    assert any("force ceiling" in x for x in lines)
    assert reduction(figs) != reduction(figs) or 0.0 <= reduction(figs) <= 1.0


def test_the_pilots_releases_are_counted_apart_from_the_cut() -> None:
    from collections import Counter

    from seaskin_host.grip.assist_eval import ModeFigures, table

    off = ModeFigures("off", grasps=20, drops=7, pilot_grasps=4, pilot_drops=3,
                      drops_by_driver=Counter(pull=4, opening=3),
                      grasps_by_driver=Counter(pull=6, opening=4, none=10))
    on = ModeFigures("servo", grasps=20, drops=4, pilot_grasps=4, pilot_drops=3,
                     drops_by_driver=Counter(pull=1, opening=3),
                     grasps_by_driver=Counter(pull=6, opening=4, none=10))
    text = "\n".join(table({"off": off, "servo": on}, 12.0))
    assert "drops the assist could act on (16 grasps, the pilot not commanding): 4 → 1, " \
           "cut by 75 %" in text, text
    assert "the pilot's own releases (pilot = 1, the assist stands down; not in the cut): " \
           "3/4 → 3/4" in text, text
    assert "all grasps: 7 → 4 (43 %)" in text, text
