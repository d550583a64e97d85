"""The characterisation sweeps through the whole chain (creep, bridge, ADC, noise)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from seaskin_gateway.config_files import load_skin
from seaskin_sim.characterize import force_sweeps, torque_sweep
from seaskin_sim.physics import fabricate
from support import script

PARAMS = fabricate(load_skin(), "SK-0042")


def test_torque_sweep_keeps_fig_4_7_order_through_the_electronics() -> None:
    sweep = torque_sweep(PARAMS, seed=3)
    slope = dict(zip(sweep.names, np.polyfit(sweep.values, sweep.response_mv, 1)[0],
                     strict=True))
    off = min(slope["L'"], slope["R'"])
    assert off > 0
    assert all(off > abs(slope[n]) for n in ("N1", "N2", "L", "R", "D"))


def test_force_sweeps_are_signed_on_the_principal_axis() -> None:
    sx, sy = force_sweeps(PARAMS, seed=3)
    i = {n: k for k, n in enumerate(sx.names)}
    fit_x = np.polyfit(sx.values, sx.response_mv, 1)[0]
    fit_y = np.polyfit(sy.values, sy.response_mv, 1)[0]
    assert fit_x[i["L"]] > 0 > fit_x[i["R"]] and fit_y[i["D"]] > 0
    assert abs(fit_y[i["D"]]) > 3 * max(abs(fit_y[i[n]]) for n in ("L", "R", "L'", "R'"))


@pytest.mark.slow
def test_characterize_writes_three_pngs(tmp_path: Path) -> None:
    out = subprocess.run([script("seaskin-sim"), "characterize", "--out", str(tmp_path)],
                         capture_output=True, text=True, check=True, timeout=300)
    paths = [Path(p) for p in out.stdout.split()]
    assert [p.name for p in paths] == ["sim_fig3_5.png", "sim_fig4_6.png", "sim_fig4_7.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000


@pytest.mark.slow
def test_thousand_load_testbed_runs_within_two_minutes(tmp_path: Path) -> None:
    """The issue's figure, as a slow test (the bench command prints it too)."""
    import json
    import time

    t = time.perf_counter()
    out = subprocess.run([script("seaskin-sim"), "testbed", "--out", str(tmp_path),
                          "--no-progress"], capture_output=True, text=True, check=True,
                         timeout=600)
    wall = time.perf_counter() - t
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    assert summary["loads"] == 1000 and summary["frames"] > 7_000_000
    assert wall < 120.0, f"1000-load testbed took {wall:.0f} s"
