"""The shipped default model: its card matches the file, the gateway loads it, and it
estimates wrenches on a fresh simulated testbed run of the default skin."""

from __future__ import annotations

import subprocess

import numpy as np
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.features import feature_map
from seaskin_gateway.modelfiles import file_sha256, load_card
from seaskin_gateway.onnx_session import open_estimator
from seaskin_host.dataset.store import load_dataset
from seaskin_host.training.metrics import score
from support import ROOT, script

MODEL = ROOT / "models" / "seed7-cnn"


def test_card_sha256_matches_the_file() -> None:
    model_file, card = load_card(MODEL)
    assert file_sha256(model_file) == card.sha256
    assert model_file.stat().st_size < 1_000_000  # small enough to ship in the repo
    assert card.metrics["held_out"].startswith("test trials")
    assert all(card.metrics["r2"][a] >= 0.99 for a in ("fx", "fy", "fz", "tz")), card.metrics


def test_gateway_loads_it_and_it_works_on_a_new_testbed_run(tmp_path) -> None:
    est = open_estimator(MODEL, [load_skin()])
    assert est.card.name == "seed7-cnn"
    run = tmp_path / "run"
    sim = subprocess.run([script("seaskin-sim"), "testbed", "--out", str(run), "--loads", "12",
                          "--seed", "12345", "--no-progress"],
                         capture_output=True, text=True, timeout=120)
    assert sim.returncode == 0, sim.stderr
    build = subprocess.run([script("seaskin-host"), "dataset", "build", "--taxels",
                            str(run / "taxels.blf"), "--reference", str(run / "reference.csv"),
                            "--out", str(tmp_path / "ds")], capture_output=True, text=True,
                           timeout=120)
    assert build.returncode == 0, build.stderr
    ds = load_dataset(tmp_path / "ds")
    assert ds.summary["loads_kept"] == 12
    pred = est.run(feature_map(load_skin()).image(ds.taxel_v))
    r2 = score(ds.wrench, pred).r2
    assert min(r2.values()) > 0.95, (f"{r2}: the shipped model no longer fits the simulator's "
                                     "default skin; if the skin model changed, run `make model`")
    # unloaded skin (zero baseline-subtracted volts) is inside the OOD gate, and predicts ~0
    stats = est.card.input_stats
    d = np.zeros(7) - np.asarray(stats["mean"])
    assert np.sqrt(d @ np.asarray(stats["ood_cov_inv"]) @ d) < stats["ood_threshold"]
    zero = est.run(feature_map(load_skin()).image(np.zeros((1, 7))))[0]
    assert np.all(np.abs(zero[:3]) < 0.5) and abs(zero[3]) < 3e-3, zero
