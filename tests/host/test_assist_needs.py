"""The drops split by the grasp's hold need (``fz_hold_n``): the buckets, the lines."""

from __future__ import annotations

import math

from seaskin_host.grip.assist_eval import ModeFigures, dropped_needs, need_bucket, need_split, table
from seaskin_sim.scenarios import grip


def test_need_buckets_at_their_edges() -> None:
    # ceiling 12 N, margin 0.1: the assist stops at 10.8 N
    assert need_bucket(10.8, 12.0, 0.1) == 0
    assert need_bucket(10.81, 12.0, 0.1) == 1
    assert need_bucket(12.0, 12.0, 0.1) == 1
    assert need_bucket(12.01, 12.0, 0.1) == 2
    assert need_bucket(3.0, 12.0, 0.1) == 0


def test_a_scenario_grasp_with_a_known_need_lands_in_its_bucket() -> None:
    # a pull grasp built past μs·Fn: its need is what the scenario drew (u_pk · the
    # pilot's squeeze, the friction's own quantities), and the bucket follows it
    sc = grip.build(nodes=3, seed=11, grasps=12, slip_fraction=1.0, vibration=0.0)
    run_scenario(sc)
    rows = [r for r in sc.loads if r["driver"] == "pull"]
    assert rows
    for r in rows:
        p = sc.plans[r["grasp"]]
        _t0, _rise, _hold, _fall, peak = p.ramps[0]
        q = p.weight_q + peak
        q[2] += p.tau_g_q
        expect = float(math.sqrt(q @ q)) / (p.obj.mu_s * 3)
        assert math.isclose(r["fz_hold_n"], expect, rel_tol=2e-3), (r, expect)
        assert r["fz_hold_n"] > r["fz_n"]  # the pull goes past the pilot's squeeze
        # put it in each bucket by the ceiling: the bucket follows
        need = r["fz_hold_n"]
        assert need_bucket(need, need / 0.95, 0.1) == 1
        assert need_bucket(need, need * 1.2, 0.1) == 0
        assert need_bucket(need, need * 0.9, 0.1) == 2


def run_scenario(sc: grip.GripScenario, rate: float = 500.0, chunk: int = 2500) -> None:
    """Drive the scenario in time order, as Simulation.step does."""
    import numpy as np

    t = np.arange(0.0, float(sc.duration or 0.0), 1.0 / rate)
    for i in range(0, len(t), chunk):
        sc.conditions(t[i:i + chunk])
    sc.finalize()


def _figs() -> dict[str, ModeFigures]:
    # needs: 4 N (holdable below the stop), 11.5 N (between), 13 N (above), a pilot drop
    off = ModeFigures("off", grasps=5, drops=4, pilot_grasps=1, pilot_drops=1)
    on = ModeFigures("servo", grasps=5, drops=2, pilot_grasps=1, pilot_drops=1)
    off.needs = [(7, 0, "pull", 0, 1, 4.0), (7, 1, "pull", 0, 1, 11.5),
                 (7, 2, "pulse", 0, 1, 13.0), (7, 3, "opening", 1, 1, 5.0),
                 (7, 4, "none", 0, 0, 2.0)]
    on.needs = [(7, 0, "pull", 0, 0, 4.0), (7, 1, "pull", 0, 0, 11.5),
                (7, 2, "pulse", 0, 1, 13.0), (7, 3, "opening", 1, 1, 5.0),
                (7, 4, "none", 0, 0, 2.0)]
    return {"off": off, "servo": on}


def test_the_split_lines_and_the_cut_within_the_ceiling() -> None:
    figs = _figs()
    lines = need_split(figs, 12.0, 0.1)
    text = "\n".join(lines)
    assert "at or below the stop (≤ 10.8 N): 1 → 0 dropped (2 grasps)" in text, text
    assert "between the stop and the ceiling (10.8–12 N): 1 → 0 dropped (1 grasps)" in text
    assert "above the ceiling (> 12 N): 1 → 1 dropped (1 grasps)" in text, text
    assert lines[-1] == "drops holdable within the ceiling: 2 → 0, cut by 100 %"
    # beneath the unchanged "could act on" line and its target
    full = table(figs, 12.0, 0.1)
    k = next(i for i, x in enumerate(full) if x.startswith("drops the assist could act on"))
    assert full[k].endswith("3 → 1, cut by 67 % (target ≥ 80 %)"), full[k]
    assert full[k + 1].startswith("  by the grasp's hold need")
    assert full[k + 5].startswith("drops holdable within the ceiling: 2 → 0")
    assert not any("hold need" in x for x in table(figs, 12.0))  # without a margin: as before
    per = dropped_needs(figs, 12.0, 0.1)
    assert sum("off dropped" in x for x in per) == 4
    assert any("servo dropped: seed 7 grasp  2 pulse    needs  13.00 N (above the ceiling)"
               in x for x in per), per
    assert any("needs   5.00 N (pilot)" in x for x in per)


def test_needs_add_across_scenarios() -> None:
    a, b = _figs()["off"], _figs()["off"]
    a.add(b)
    assert len(a.needs) == 10 and a.drops == 8


def test_a_constant_squeeze_at_the_need_saves_the_grasp_and_below_it_does_not() -> None:
    # seed 11 (not an evaluation seed), 3 grasps: every pilot-free drop at the pilot's
    # squeeze is saved by a squeeze above its need, and none whose need is above it
    from seaskin_host.grip.assist_eval import constant_squeeze_drops

    low = constant_squeeze_drops(4.0, seed0=11, grasps=3, per_scenario=3)
    assert low  # 4 N per finger: below what the loaded grasps need
    high = constant_squeeze_drops(19.0, seed0=11, grasps=3, per_scenario=3)
    assert all(need > 19.0 for _s, _g, _d, need in high), high
    assert len(high) < len(low)
    assert all(need > 4.0 for _s, _g, _d, need in low)


def test_the_stop_the_buckets_use_follows_the_gripper_calibration() -> None:
    from dataclasses import replace

    from seaskin_gateway.core.gateway_config import GripConfig
    from seaskin_host.grip.assist_eval import assist_stop

    m, how = assist_stop(GripConfig(force_ceiling_n=12.0, ceiling_margin=0.1))
    assert m == 0.1 and "10.8 N" in how
    cal = replace(GripConfig(force_ceiling_n=12.0), servo_force_n=20.0,
                  servo_force_tolerance=0.02)
    m, how = assist_stop(cal)
    assert abs(12.0 * (1 - m) - 12.0 / 1.02) < 1e-12 and "11.76 N" in how
    assert need_bucket(11.72, 12.0, m) == 0 and need_bucket(11.8, 12.0, m) == 1
