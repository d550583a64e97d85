"""The shipped default model, judged by what it does: its card matches the file, and the
gateway running it (``seaskin-gateway replay``: assembly, auto-tare baseline, image,
ONNX) estimates the wrenches of a fresh simulated testbed run against the run's own
reference, not against what the card says of itself."""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.modelfiles import file_sha256, load_card
from seaskin_gateway.onnx_session import open_estimator
from support import ROOT, script

MODEL = ROOT / "models" / "seed7-cnn"
AXES = ("fx", "fy", "fz", "tz")
# RMSE bounds against the reference during holds, per axis (N, N, N, N·m). The testbed's
# loads span ±5 N shear, 0–10 N normal, ±30 N·mm (in this run their std during holds is
# 2.4, 2.8, 2.8 N and 18 N·mm): a model that swapped, zeroed or mis-scaled an axis is far
# outside these.
HOLD_RMSE = (0.5, 0.5, 0.5, 0.0015)
UNLOADED_ABS = (0.3, 0.3, 0.3, 0.001)  # |mean wrench| between loads


def test_card_sha256_matches_the_file() -> None:
    model_file, card = load_card(MODEL)
    assert file_sha256(model_file) == card.sha256
    assert model_file.stat().st_size < 1_000_000  # small enough to ship in the repo
    est = open_estimator(MODEL, [load_skin()])  # the gateway's own checks accept it
    assert est.card.name == "seed7-cnn"


@pytest.fixture(scope="module")
def replayed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, np.ndarray]]:
    tmp = tmp_path_factory.mktemp("shipped")
    run = tmp / "run"
    sim = subprocess.run([script("seaskin-sim"), "testbed", "--out", str(run), "--loads", "12",
                          "--seed", "12345", "--no-progress"],
                         capture_output=True, text=True, timeout=120)
    assert sim.returncode == 0, sim.stderr
    out = tmp / "wrench.jsonl"
    rep = subprocess.run([script("seaskin-gateway"), "replay", str(run / "taxels.blf"),
                          "--model", str(MODEL), "--out", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert rep.returncode == 0, rep.stderr
    rows = [json.loads(ln) for ln in out.read_text().splitlines()]
    return run, {
        "t": np.array([r["t"] for r in rows]),
        "wrench": np.array([[r["wrench"][a] for a in AXES] for r in rows]),
        "ood": np.array(["out_of_distribution" in r["flags"] for r in rows]),
    }


def _phases(run: Path, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(reference wrench at t, hold mask, unloaded-between-loads mask)."""
    ref = np.genfromtxt(run / "reference.csv", delimiter=",", names=True)
    want = np.stack([np.interp(t, ref["t"], ref[a]) for a in AXES], axis=1)
    hold = np.zeros(t.shape, bool)
    unloaded = np.zeros(t.shape, bool)
    with (run / "loads.csv").open() as f:
        for load in csv.DictReader(f):
            # a hold's first 0.2 s (right after the ramp) is left out
            hold |= (t >= float(load["t_hold"]) + 0.2) & (t <= float(load["t_ramp_down"]))
            unloaded |= (t >= float(load["t_baseline"]) + 0.1) & (t < float(load["t_ramp_up"]))
    return want, hold, unloaded


def test_the_gateway_with_it_estimates_a_new_testbed_run(
        replayed: tuple[Path, dict[str, np.ndarray]]) -> None:
    run, got = replayed
    want, hold, unloaded = _phases(run, got["t"])
    assert len(got["t"]) == 22_400 and hold.sum() > 10_000 and unloaded.sum() > 2_000
    err = got["wrench"][hold] - want[hold]
    rmse = np.sqrt((err ** 2).mean(axis=0))
    assert np.all(rmse <= HOLD_RMSE), (
        f"hold RMSE {dict(zip(AXES, rmse.round(4), strict=True))} > {HOLD_RMSE}: the shipped "
        "model no longer fits the simulator's default skin; if the skin model changed, run "
        "`make model`")
    # the loads themselves vary far more than the error: the estimate follows them
    spread = want[hold].std(axis=0)
    assert np.all(rmse < 0.15 * spread), (rmse, spread)
    rest = np.abs(got["wrench"][unloaded].mean(axis=0))
    assert np.all(rest <= UNLOADED_ABS), rest


def test_in_distribution_data_is_seldom_flagged(
        replayed: tuple[Path, dict[str, np.ndarray]]) -> None:
    """The testbed is the training distribution: the card's OOD gate passes nearly all."""
    _, got = replayed
    assert got["ood"].mean() <= 0.05, got["ood"].mean()


def _replay_flags(run: Path, model: Path, out: Path) -> tuple[np.ndarray, np.ndarray]:
    rep = subprocess.run([script("seaskin-gateway"), "replay", str(run / "taxels.blf"),
                          "--model", str(model), "--out", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert rep.returncode == 0, rep.stderr
    rows = [json.loads(ln) for ln in out.read_text().splitlines()]
    return (np.array([r["t"] for r in rows]),
            np.array(["out_of_distribution" in r["flags"] for r in rows]))


def test_loads_beyond_the_calibration_are_flagged_through_the_replay(tmp_path: Path) -> None:
    """A testbed run at twice the dissertation's ranges (1.6 times the card's) through the
    gateway: the hold samples of loads more than 10 % of a half-range beyond the card's
    calibrated loads on some axis are out of distribution (issue 14: ≥ 90 %); the card's
    bounds on the estimate do it, the score of Ṽ alone flags fewer of them."""
    run = tmp_path / "run"
    sim = subprocess.run([script("seaskin-sim"), "testbed", "--out", str(run), "--loads", "16",
                          "--seed", "12346", "--serial", "SK-0001", "--load-scale", "2",
                          "--no-progress"], capture_output=True, text=True, timeout=120)
    assert sim.returncode == 0, sim.stderr
    t, ood = _replay_flags(run, MODEL, tmp_path / "with.jsonl")
    want, hold, _ = _phases(run, t)
    _, card = load_card(MODEL)
    ranges = np.array([card.training["load_ranges"][a] for a in AXES])
    margin = 0.1 * (ranges[:, 1] - ranges[:, 0]) / 2
    beyond = hold & ((want < ranges[:, 0] - margin) | (want > ranges[:, 1] + margin)).any(axis=1)
    assert beyond.sum() > 3000, beyond.sum()  # most of the run's loads
    assert ood[beyond].mean() >= 0.90, ood[beyond].mean()
    # the same card without its bounds on the estimate (the weights' sha256 unchanged)
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "model.onnx").write_bytes((MODEL / "model.onnx").read_bytes())
    raw = json.loads((MODEL / "card.json").read_text())
    del raw["input_stats"]["ood"]["estimate_range"]
    (bare / "card.json").write_text(json.dumps(raw))
    t2, score_only = _replay_flags(run, bare, tmp_path / "without.jsonl")
    assert np.array_equal(t, t2)
    assert score_only[beyond].mean() < ood[beyond].mean()
    assert not (score_only & ~ood).any()  # the bounds only add flags
