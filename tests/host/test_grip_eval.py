"""``seaskin-host grip evaluate``: the scoring counts what it says, the command runs end
to end on a tiny set and writes its files, and bad input is one clear line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from seaskin_gateway.core.grip import GraspState, GripColumns, GripEvent, SlipKind
from seaskin_host.grip import evaluate as ev

ROOT = Path(__file__).resolve().parents[2]


def _cfg() -> SimpleNamespace:
    return SimpleNamespace(fingers=[SimpleNamespace(node=0)])


def _cols(state: np.ndarray, slip: np.ndarray) -> GripColumns:
    n = len(state)
    return GripColumns(state.astype(np.int8), np.full(n, 0.5), np.zeros(n),
                       slip.astype(np.int8))


def test_scoring_measures_latency_lead_and_false_alarms() -> None:
    t = np.arange(0, 10, 0.002)
    out = SimpleNamespace(node=np.zeros(len(t), np.int64), t=t)
    state = np.full(len(t), GraspState.HOLDING)
    slip = np.zeros(len(t))
    onset = 6.0
    state[(t >= onset + 0.012) & (t < 6.3)] = GraspState.SLIPPING
    slip[(t >= onset - 0.2) & (t < onset + 0.012)] = SlipKind.INCIPIENT
    slip[state == GraspState.SLIPPING] = SlipKind.GROSS
    events = [GripEvent(0, 2.5, "slip"), GripEvent(0, onset + 0.012, "slip")]
    late = state.copy()
    late[(t >= onset) & (t < 6.3)] = GraspState.HOLDING  # never sees the slip
    results = {"good": (_cols(state, slip), events),
               "blind": (_cols(late, np.zeros(len(t))), [])}
    truth = [ev.SlipTruth(0, "linear", onset - 0.3, onset, 6.25, False)]
    holds = [ev.Hold(0, 1.0, 4.6, True), ev.Hold(0, 7.0, 9.0, False)]
    figs: dict[str, ev.DetectorFigures] = {}
    ev.score(out, results, truth, holds, _cfg(), figs)
    good, blind = figs["good"].figures(), figs["blind"].figures()
    assert good["detected"] == 1.0 and blind["detected"] == 0.0
    assert abs(good["latency_median_ms"] - 12.0) < 2.1
    assert abs(good["lead_median_ms"] - 200.0) < 2.1 and good["lead_share"] == 1.0
    assert blind["lead_share"] == 0.0
    assert good["false_alarms"] == 1.0  # the one at 2.5 s, inside the vibrated hold
    assert abs(good["hold_hours"] - 3.6 / 3600) < 1e-9
    assert good["quiet_false_per_hour"] == 0.0


def _run(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        str(ROOT / p) for p in ("gateway", "firmware-sim", "host"))}
    return subprocess.run([sys.executable, "-m", "seaskin_host.cli", "grip", "evaluate",
                           *args], capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=ROOT)


def test_evaluate_runs_end_to_end_on_a_tiny_set(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    plot = tmp_path / "slip.png"
    r = _run("--grasps", "6", "--per-scenario", "6", "--out", str(out), "--plot", str(plot),
             "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "gross slip detection" in r.stdout and "friction cone" in r.stdout
    doc = json.loads((out / "grip_eval.json").read_text())
    figs = next(iter(doc["sections"].values()))
    assert set(figs) == {"detector", "friction cone"}
    assert figs["detector"]["slips"] == figs["friction cone"]["slips"] > 0
    assert doc["seeds"][0] not in range(doc["tuning_seeds"][0], doc["tuning_seeds"][1] + 1)
    rows = (out / "grip_eval.csv").read_text().splitlines()
    assert rows[0] == "section,detector,figure,value" and len(rows) > 10
    assert plot.stat().st_size > 10_000 and plot.read_bytes()[:4] == b"\x89PNG"


def test_bad_input_is_one_clear_line(tmp_path: Path) -> None:
    for args, words in ((["--grasps", "0"], "--grasps 0"),
                        (["--seed", "7"], "tuned the detector"),
                        (["--models", str(tmp_path / "nope")], "no such folder")):
        r = _run(*args, "--out", str(tmp_path / "o"), timeout=60)
        assert r.returncode != 0
        assert words in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_the_report_has_a_place_for_more_sections() -> None:
    names = [fn.__name__ for fn in ev.sections()]
    assert names[0] == "detection_section"
    assert "assist_section" in names  # the drops with the assist off and on (--drops N)
    assert [fn.__name__ for fn in ev.sections(drops=False)] == ["detection_section"]
