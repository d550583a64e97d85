"""Training on a small synthetic dataset: split by trial, CNN + baselines, ONNX + card."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import onnxruntime as ort
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.features import feature_map
from seaskin_gateway.modelfiles import file_sha256, load_card
from seaskin_host.cli import main
from seaskin_host.dataset.store import TRIAL_STRIDE, combine_datasets, load_dataset, save_dataset
from seaskin_host.dataset.synthetic import synthetic_dataset
from seaskin_host.training.fit import FitConfig
from seaskin_host.training.linear import fit_linear
from seaskin_host.training.metrics import score
from seaskin_host.training.pipeline import TrainOptions, train_all
from seaskin_host.training.split import held_out_of, split_by_trial
from support import ROOT, script

FAST = TrainOptions(fit=FitConfig(epochs=25, patience=25, progress=False))


def test_split_never_shares_a_trial() -> None:
    ds = synthetic_dataset(loads=50, per_load=10)
    s = split_by_trial(ds, test=0.2, val=0.1, seed=3)
    parts = [set(s.train.trial), set(s.val.trial), set(s.test.trial)]
    assert not (parts[0] & parts[1] or parts[0] & parts[2] or parts[1] & parts[2])
    assert sum(len(p) for p in parts) == 50
    assert len(parts[2]) == 10 and len(parts[1]) == 5
    assert len(s.train) + len(s.val) + len(s.test) == len(ds)
    # a different seed gives a different test set; the same seed the same one
    assert set(split_by_trial(ds, seed=3).test.trial) == parts[2]
    assert set(split_by_trial(ds, seed=4).test.trial) != parts[2]


def test_score_is_r2_and_rmse() -> None:
    rng = np.random.default_rng(0)
    y = rng.normal(size=(200, 4))
    assert score(y, y).r2 == {"fx": 1.0, "fy": 1.0, "fz": 1.0, "tz": 1.0}
    mean = np.broadcast_to(y.mean(axis=0), y.shape)
    assert all(abs(v) < 1e-12 for v in score(y, mean).r2.values())
    off = score(y, y + 0.5)
    assert all(abs(v - 0.5) < 1e-12 for v in off.rmse.values())


def test_linear_calibration_recovers_a_linear_map() -> None:
    rng = np.random.default_rng(1)
    v = rng.normal(size=(300, 7))
    c = rng.normal(size=(4, 7))
    cal = fit_linear(v, v @ c.T + [1, 2, 3, 0.01])
    assert np.allclose(cal.matrix, c) and np.allclose(cal.offset, [1, 2, 3, 0.01])


def test_train_exports_a_model_the_card_describes(tmp_path) -> None:
    ds = synthetic_dataset(loads=50, per_load=20, seed=2)
    report = train_all(ds, tmp_path / "m", "tiny", FAST)
    model_file, card = load_card(tmp_path / "m")  # sha256 verified
    assert card.sha256 == file_sha256(model_file)
    assert card.input_shape == (None, 1, 7, 5) and card.input_name == "taxel_image"
    assert card.taxel_names == ds.taxel_names
    assert report.ort_max_diff <= 1e-5
    assert set(report.scores) == {"cnn", "linear", "mlp"}
    assert report.scores["cnn"].mean_r2 > 0.9, report.scores["cnn"]
    assert card.metrics["r2"] == report.scores["cnn"].r2
    assert card.training["split"]["by"] == "trial"
    assert card.training["split"]["test_trials"] == 10
    stats = card.input_stats
    split = split_by_trial(ds)  # the OOD statistics: the rows fitted and validated on
    fitted = np.concatenate([split.train.taxel_v, split.val.taxel_v])
    assert np.allclose(stats["mean"], fitted.mean(axis=0))
    assert stats["ood"]["rate"] == 0.01 and stats["ood"]["cross_fitted_folds"] == 5
    inv = np.asarray(stats["ood_cov_inv"])
    assert inv.shape == (7, 7) and stats["ood_threshold"] > 0
    # ONNX Runtime on the gateway's own images reproduces the card's test metrics
    test = split_by_trial(ds).test
    sess = ort.InferenceSession(str(model_file))
    pred = sess.run(None, {"taxel_image": feature_map(load_skin()).image(test.taxel_v)})[0]
    assert np.allclose(score(test.wrench, pred).r2["fx"], card.metrics["r2"]["fx"], atol=1e-5)


def test_training_is_repeatable(tmp_path) -> None:
    # Same seed, same split, same result to well within the metrics' precision. Not
    # asserted bit for bit: this machine's CPU kernels are not bit-deterministic across
    # runs (one thread, oneDNN off and MKL_CBWR=COMPATIBLE tried).
    ds = synthetic_dataset(loads=30, seed=5)
    opts = TrainOptions(fit=FitConfig(epochs=3, progress=False), baselines=False)
    a = train_all(ds, tmp_path / "a", "a", opts)
    b = train_all(ds, tmp_path / "b", "b", opts)
    assert a.split == b.split
    for axis in ("fx", "fy", "fz", "tz"):
        assert abs(a.scores["cnn"].r2[axis] - b.scores["cnn"].r2[axis]) < 0.01


def test_dataset_round_trip(tmp_path) -> None:
    ds = synthetic_dataset(loads=5, per_load=4)
    save_dataset(ds, tmp_path / "ds")
    back = load_dataset(tmp_path / "ds")
    assert np.array_equal(back.taxel_v, ds.taxel_v) and back.taxel_names == ds.taxel_names
    summary = json.loads((tmp_path / "ds" / "summary.json").read_text())
    assert summary["rows"] == 20 and summary["trials"] == 5


def test_train_and_evaluate_commands(tmp_path, capsys) -> None:
    save_dataset(synthetic_dataset(loads=30, per_load=10, seed=8), tmp_path / "ds")
    assert main(["train", "--data", str(tmp_path / "ds"), "--out", str(tmp_path / "m"),
                 "--epochs", "3", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "cnn" in out and "linear" in out and "mlp" in out and "sha256" in out
    assert main(["evaluate", "--model", str(tmp_path / "m"), "--data", str(tmp_path / "ds"),
                 "--plots", str(tmp_path / "png"), "--json", str(tmp_path / "e.json")]) == 0
    pngs = sorted(p.name for p in (tmp_path / "png").glob("*.png"))
    assert pngs == ["pred_vs_true.png", "pred_vs_true_fx.png", "pred_vs_true_fy.png",
                    "pred_vs_true_fz.png", "pred_vs_true_tz.png"]
    assert (tmp_path / "png" / "pred_vs_true.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(json.loads((tmp_path / "e.json").read_text())["r2"]) == {"fx", "fy", "fz", "tz"}
    # --held-out re-makes the card's split: the gateway's estimator reproduces its metrics
    assert main(["evaluate", "--model", str(tmp_path / "m"), "--data", str(tmp_path / "ds"),
                 "--held-out", "--plots", str(tmp_path / "png2"),
                 "--json", str(tmp_path / "h.json")]) == 0
    held = json.loads((tmp_path / "h.json").read_text())
    card = load_card(tmp_path / "m")[1]
    assert held["rows"] == card.training["split"]["test_rows"]
    for axis, r2 in card.metrics["r2"].items():
        assert abs(held["r2"][axis] - r2) < 1e-5
    # a tampered model is refused with one line naming the hash
    blob = bytearray((tmp_path / "m" / "model.onnx").read_bytes())
    blob[-1] ^= 0xFF
    (tmp_path / "m" / "model.onnx").write_bytes(bytes(blob))
    capsys.readouterr()
    assert main(["evaluate", "--model", str(tmp_path / "m"), "--data", str(tmp_path / "ds")]) == 2
    err = capsys.readouterr().err
    assert "sha256" in err and len(err.strip().splitlines()) == 1


def test_user_errors_are_one_line_without_a_traceback() -> None:
    out = subprocess.run([script("seaskin-host"), "train", "--data", "/nonexistent", "--out",
                          "x"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.startswith("seaskin-host: error: /nonexistent: no dataset here")


def test_evaluate_names_a_missing_model(tmp_path, capsys) -> None:
    save_dataset(synthetic_dataset(loads=5, per_load=2), tmp_path / "ds")
    assert main(["evaluate", "--model", str(tmp_path / "none"), "--data",
                 str(tmp_path / "ds")]) == 2
    assert "no model here" in capsys.readouterr().err


def test_evaluate_takes_the_datasets_a_model_was_trained_on(tmp_path, capsys) -> None:
    """A model trained on two datasets (make model: a testbed and its contact-spread run)
    is scored on its held-out trials of both; --novelty splits them back into the
    in-distribution false alarms and the spread's own held-out trials."""
    a, b = tmp_path / "a", tmp_path / "b"
    save_dataset(synthetic_dataset(loads=24, per_load=5, seed=8), a)
    save_dataset(synthetic_dataset(loads=16, per_load=5, seed=9), b)
    assert main(["train", "--data", str(a), "--data", str(b), "--out", str(tmp_path / "m"),
                 "--epochs", "2", "--no-baselines", "--no-progress"]) == 0
    card = load_card(tmp_path / "m")[1]
    capsys.readouterr()
    assert main(["evaluate", "--model", str(tmp_path / "m"), "--data", str(a)]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--model", str(tmp_path / "m"), "--data", str(a), "--held-out"]) == 2
    assert "trained on 200 rows, this dataset has 120" in capsys.readouterr().err
    assert main(["evaluate", "--model", str(tmp_path / "m"), "--data", str(a), "--data", str(b),
                 "--held-out", "--plots", str(tmp_path / "png"),
                 "--json", str(tmp_path / "h.json")]) == 0
    held = json.loads((tmp_path / "h.json").read_text())
    assert held["rows"] == card.training["split"]["test_rows"]
    for axis, r2 in card.metrics["r2"].items():
        assert abs(held["r2"][axis] - r2) < 1e-5
    capsys.readouterr()
    main(["evaluate", "--model", str(tmp_path / "m"), "--data", str(a), "--data", str(b),
          "--held-out", "--novelty", "--spread", str(b), "--json", str(tmp_path / "n.json")])
    table = json.loads((tmp_path / "n.json").read_text())
    rows = {r["novelty"]: r["rows"] for r in table["rows"]}
    assert table["model"] == card.name and table["threshold"] > 0
    held_out = held_out_of(combine_datasets([load_dataset(a), load_dataset(b)]),
                           card.training["split"])
    of_b = int((held_out.trial // TRIAL_STRIDE == 1).sum())
    assert 0 < of_b < len(held_out)
    assert rows["held-out in-distribution (false alarms)"] == len(held_out) - of_b
    assert rows["contact spread, unseen loads (false alarms)"] == of_b
    assert rows["dead taxel (each in turn)"] == 7 * (len(held_out) - of_b)


def test_refitting_the_ood_detector_keeps_the_skins_baseline_patterns(tmp_path, capsys) -> None:
    """``train --refit-ood`` rewrites the detector's statistics only: the baseline patterns
    ``models patterns`` put in the card (taxel_drift) stay (make model-ood after
    make model-patterns had dropped them)."""
    save_dataset(synthetic_dataset(loads=30, per_load=8, seed=4), tmp_path / "d")
    assert main(["train", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "m"),
                 "--epochs", "1", "--no-progress", "--no-baselines"]) == 0
    shipped = load_card(ROOT / "models" / "seed7-cnn")[1].input_stats["baseline_patterns"]
    card_path = tmp_path / "m" / "card.json"
    card = json.loads(card_path.read_text())
    card["input_stats"]["baseline_patterns"] = shipped
    card_path.write_text(json.dumps(card))
    assert main(["train", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "m"),
                 "--refit-ood"]) == 0
    refit = load_card(tmp_path / "m")[1]
    assert json.loads(json.dumps(refit.input_stats["baseline_patterns"])) == shipped
    assert refit.input_stats["ood"] == card["input_stats"]["ood"]  # the same detector


def test_evaluate_json_where_it_writes_nothing_is_an_error(tmp_path, capsys) -> None:
    """--json with --dive or --skins (whose figures are tables and CSV) says so, rather
    than being ignored."""
    for mode in (["--dive", str(tmp_path), "--models", str(tmp_path)],
                 ["--model", str(tmp_path), "--skins", str(tmp_path)]):
        assert main(["evaluate", *mode, "--json", str(tmp_path / "x.json")]) == 2
        assert "--json is for --data" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()
