"""The dive accuracy benchmark on a short simulated dive, through the gateway's replay."""

from __future__ import annotations

import csv
import shutil
import subprocess

import pytest
from seaskin_host.cli import main
from seaskin_host.evaluation.dive import run_benchmark
from support import ROOT, script

MODEL = ROOT / "models" / "seed7-cnn"


@pytest.fixture(scope="module")
def dive(tmp_path_factory):
    out = tmp_path_factory.mktemp("dive") / "dv"
    sim = subprocess.run([script("seaskin-sim"), "dive", "--out", str(out), "--fingers", "2",
                          "--depth-m", "3", "--grasps", "2", "--seed", "5", "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0, sim.stderr
    return out


def test_benchmark_scores_each_finger_with_its_skins_model(dive, tmp_path, capsys) -> None:
    models = tmp_path / "models"
    for serial in ("SK-0001", "SK-0001.1"):  # a folder per skin, as `skins` lays them out
        shutil.copytree(MODEL, models / serial)
    assert main(["evaluate", "--dive", str(dive), "--models", str(models),
                 "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "grasp errors" in out and "targets (issue 14)" in out
    png = (tmp_path / "b" / "dive.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    with open(tmp_path / "b" / "dive_metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    fingers = {r["finger"] for r in rows}
    assert fingers == {"f0", "f1"} and {r["serial"] for r in rows} == {"SK-0001", "SK-0001.1"}
    value = {(r["finger"], r["quantity"], r["axis"]): r["value"] for r in rows}
    # f0 is the model's own skin: its grasp fz error is a fraction of a newton
    assert float(value[("f0", "grasp_error_rmse", "fz")]) < 1.0
    assert float(value[("f0", "contact_recall", "")]) > 0.9
    targets = [r for r in rows if r["quantity"] == "target"]
    assert len(targets) == 2 * 16 and {r["unit"] for r in targets} <= {"pass", "FAIL"}


def test_one_model_for_every_finger_and_a_missing_one(dive, tmp_path, capsys) -> None:
    results, meta = run_benchmark(dive, MODEL, tmp_path / "one", plot=False)
    assert [r.finger for r in results] == ["f0", "f1"] and meta["fingers"] == 2
    assert all(r.samples > 10_000 for r in results)
    models = tmp_path / "models"
    shutil.copytree(MODEL, models / "SK-0001")
    assert main(["evaluate", "--dive", str(dive), "--models", str(models)]) == 2
    err = capsys.readouterr().err
    assert "no model for skin SK-0001.1" in err and len(err.strip().splitlines()) == 1


def test_the_gateway_library_picks_each_skins_model(dive, tmp_path) -> None:
    results, _ = run_benchmark(dive, ROOT / "models", tmp_path / "lib", plot=False)
    names = {r.finger: r.model.split(" (")[0] for r in results}
    assert names == {"f0": "seed7-cnn", "f1": "sk-0001.1-cnn"}  # by the cards' serials
