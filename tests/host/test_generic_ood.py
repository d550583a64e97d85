"""Models across skins (several datasets, --generic), the short fit from one (--init),
and the OOD detector set for a stated false-alarm rate."""

from __future__ import annotations

import json

import numpy as np
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.flags import OodCheck
from seaskin_gateway.core.modelcard import ModelCard
from seaskin_gateway.core.novelty import COMPONENTS, NoveltyCheck
from seaskin_gateway.modelfiles import file_sha256, load_card, save_card
from seaskin_gateway.onnx_session import open_estimator
from seaskin_host.cli import main
from seaskin_host.dataset.store import Dataset, combine_datasets, save_dataset
from seaskin_host.dataset.synthetic import synthetic_dataset
from seaskin_host.evaluation.novelty import format_table, novelty_table
from seaskin_host.training.ood import (
    DEGREE,
    FOLDS,
    RIDGE,
    conditions_of,
    fit_ood,
    held_out_scores,
)
from seaskin_host.training.split import split_by_trial


def other_skin(ds: Dataset, seed: int, spread: float = 0.2) -> Dataset:
    """The same loads read by a skin whose taxels' gains differ by ``spread`` (1 σ)."""
    gains = 1.0 + np.random.default_rng(seed).normal(0.0, spread, ds.taxel_v.shape[1])
    return Dataset(ds.taxel_v * gains, ds.wrench, ds.trial, ds.t, ds.taxel_names, {})


def test_combined_datasets_keep_trials_apart() -> None:
    a, b = synthetic_dataset(loads=5, per_load=4, seed=1), synthetic_dataset(loads=6, seed=2)
    both = combine_datasets([a, b])
    assert len(both) == len(a) + len(b) and len(both.trials) == 11
    assert len(both.summary["parts"]) == 2 and both.summary["parts"][1]["trials"] == 6


def test_generic_training_then_a_short_fit(tmp_path, capsys) -> None:
    for k in (1, 2):
        save_dataset(synthetic_dataset(loads=30, per_load=10, seed=k), tmp_path / f"d{k}")
    # the third skin's taxels have gains 30 % (1 σ) off: the generic model misreads it
    save_dataset(other_skin(synthetic_dataset(loads=30, per_load=10, seed=3), 9, 0.3),
                 tmp_path / "d3")
    assert main(["train", "--data", str(tmp_path / "d1"), "--data", str(tmp_path / "d2"),
                 "--generic", "--out", str(tmp_path / "g"), "--epochs", "10", "--no-progress",
                 "--no-baselines", "--ood-rate", "0.02"]) == 0
    out = capsys.readouterr().out
    assert "from 2 dataset(s)" in out and "OOD:" in out
    _, card = load_card(tmp_path / "g")
    assert card.training["generic"] is True and len(card.training["datasets"]) == 2
    assert set(card.training["load_ranges"]) == {"fx", "fy", "fz", "tz"}
    assert card.input_stats["ood_rate"] == 0.02 and card.input_stats["ood"]["rate"] == 0.02
    assert (tmp_path / "g" / "weights.pt").exists()
    # the short fit starts from it, on a third dataset, and is a model like any other
    assert main(["train", "--data", str(tmp_path / "d3"), "--init", str(tmp_path / "g"),
                 "--out", str(tmp_path / "s"), "--no-progress", "--no-baselines"]) == 0
    out = capsys.readouterr().out
    assert "starting from" in out and "init" in out
    _, fitted = load_card(tmp_path / "s")
    assert fitted.training["init"]["model"] == "g" and fitted.training["generic"] is False
    assert fitted.training["init"]["method"] == "input"
    before = fitted.training["init"]["before_on_test"]["r2_mean"]
    assert fitted.metrics["r2_mean"] > before + 0.05, (before, fitted.metrics)
    open_estimator(tmp_path / "s", [load_skin()])  # sha256 and I/O checked by the gateway
    # a model folder without torch weights cannot be fitted further: one line
    (tmp_path / "g" / "weights.pt").unlink()
    capsys.readouterr()
    assert main(["train", "--data", str(tmp_path / "d3"), "--init", str(tmp_path / "g"),
                 "--out", str(tmp_path / "s2"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "weights.pt" in err and len(err.strip().splitlines()) == 1


def test_ood_threshold_is_set_for_the_rate_on_held_out_trials() -> None:
    ds = synthetic_dataset(loads=400, per_load=10, seed=4)
    split = split_by_trial(ds, test=0.4, val=0.1, seed=1)
    stats = fit_ood(split.train.taxel_v, split.train.wrench, split.train.trial, 0.05,
                    {"pressure_kpa": [90.0, 1200.0]})
    check = OodCheck.from_stats(stats, 7, "card")
    assert isinstance(check, NoveltyCheck) and check.rate == 0.05
    fit = float((check.distance(split.train.taxel_v) > check.threshold).mean())
    assert fit <= 0.05  # on its own rows at most the rate
    test = float((check.distance(split.test.taxel_v) > check.threshold).mean())
    assert 0.005 <= test <= 0.08, test  # 160 loads it never saw: at most near the rate
    assert check.components(split.test.taxel_v).shape == (len(split.test), len(COMPONENTS))
    # the Mahalanobis-only gate is set for the same rate (and old cards still use it)
    old = {k: v for k, v in stats.items() if k != "ood"}
    plain = OodCheck.from_stats(old, 7, "card")
    assert type(plain) is OodCheck
    assert float((plain.distance(split.test.taxel_v) > plain.threshold).mean()) <= 0.06
    # conditions are checked from the DEPTH frames
    assert check.conditions_ok(np.array([101e3, 2000e3])).tolist() == [True, False]


def test_ood_scales_bound_the_loads_not_the_samples() -> None:
    """A load's samples are one draw: each score's scale leaves at most k − 1 of the n
    cross-fitted loads beyond it anywhere, k = ⌊(n + 1)·rate/3⌋, so a new load is beyond
    it with probability ≤ rate/3. (A row quantile left 4-5 of 200 loads beyond the
    residual's at rate 0.05, where k − 1 = 2: a held-out set flagged loads whole.)"""
    for seed in (4, 5):
        train = split_by_trial(synthetic_dataset(loads=400, per_load=10, seed=seed),
                               test=0.4, val=0.1, seed=1).train
        for rate in (0.05, 0.01):
            stats = fit_ood(train.taxel_v, train.wrench, train.trial, rate)
            scales = np.array([stats["ood"]["scales"][c] for c in COMPONENTS])
            raw = held_out_scores(train.taxel_v, train.wrench, train.trial, FOLDS, DEGREE,
                                  RIDGE)  # what fit_ood scored, by the same folds
            ids, inv = np.unique(train.trial, return_inverse=True)
            peak = np.full((len(ids), len(COMPONENTS)), -np.inf)
            np.maximum.at(peak, inv, raw)
            k = int(np.floor((len(ids) + 1) * rate / len(COMPONENTS)))
            assert ((peak > scales).sum(axis=0) <= max(k - 1, 0)).all(), (seed, rate)
            # the residual's scale is a load's peak: the k-th largest, or the largest
            assert np.isclose(np.sort(peak[:, 0])[::-1][max(k, 1) - 1], scales[0])
            assert stats["ood"]["cross_fitted_loads"] == len(ids) == 200


def test_novelty_table(tmp_path) -> None:
    ds = synthetic_dataset(loads=300, per_load=10, seed=6)
    split = split_by_trial(ds, test=0.2, val=0.1, seed=2)
    stats = fit_ood(split.train.taxel_v, split.train.wrench, split.train.trial, 0.01,
                    conditions_of([{"conditions": {"pressure_kpa": 101.3,
                                                   "temperature_c": 20.0}}]))
    assert stats["ood"]["conditions"] == {"pressure_kpa": [91.3, 111.3],
                                          "temperature_c": [18.0, 22.0]}
    # a card holding these statistics, as written (JSON round trip)
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "model.onnx").write_bytes(b"not read here")
    save_card(ModelCard("m", file_sha256(tmp_path / "m" / "model.onnx"), "taxel_image",
                        (None, 1, 7, 5), tuple((t.name, t.cell) for t in load_skin().taxels),
                        "wrench", input_stats=json.loads(json.dumps(stats))), tmp_path / "m")
    deep = Dataset(split.test.taxel_v, split.test.wrench, split.test.trial, split.test.t,
                   ds.taxel_names, {"conditions": {"pressure_kpa": 2500.0,
                                                   "temperature_c": 1.0}})
    # an estimate that reads the first four taxels (scaled well inside the card's bounds
    # on the estimate): a dead taxel matters where it is one of them and did not read
    # zero anyway
    v = split.test.taxel_v
    rows = novelty_table(tmp_path / "m", split.test, split.train.wrench,
                         [("skin B", other_skin(split.test, 3))], conditions=deep,
                         estimator=(lambda tv: tv[:, :4] * 1e-3, np.full(4, 1e-9)))
    by = {r.novelty.strip().split(" (")[0]: r for r in rows}
    assert by["where it moves the estimate > its RMSE"].rows == int((np.abs(v[:, :4]) > 1e-6)
                                                                   .sum())
    assert by["held-out in-distribution"].flagged <= 0.05  # 60 loads: one is 1.7 %
    assert by["another skin"].flagged >= 0.9 and by["another skin"].ok
    assert by["dead taxel"].flagged > 0.5
    assert by["drifting taxel"].rows == len(split.test) * 14
    assert by["pressure or temperature beyond the training's"].flagged == 1.0
    text = format_table(rows)
    assert "another skin (skin B)" in text and "pass" in text


def test_skin_maps_share_one_network_in_the_average_skins_frame(tmp_path, capsys) -> None:
    import torch
    from seaskin_gateway.core.features import feature_map
    from seaskin_host.training.joint import SkinMaps, taxel_cells, with_skin
    from seaskin_host.training.nets import tactile_cnn

    ds = synthetic_dataset(loads=6, per_load=5, seed=1)
    x = feature_map(load_skin()).image(ds.taxel_v)
    base = tactile_cnn(x, ds.wrench)
    joint = SkinMaps(base, taxel_cells(x), 3)
    skins = np.arange(len(x)) % 3
    xs = torch.as_tensor(with_skin(x, skins))
    with torch.no_grad():
        assert torch.allclose(joint(xs), base(torch.as_tensor(x)), atol=1e-6)  # maps at 0
        joint.delta[1] += 0.3  # one skin's map moved: the centred maps move all of them
        moved = joint(xs) - base(torch.as_tensor(x))
    assert all(float(moved[skins == k].abs().max()) > 1e-4 for k in range(3))
    save_dataset(ds, tmp_path / "d")
    assert main(["train", "--data", str(tmp_path / "d"), "--skin-maps", "--out",
                 str(tmp_path / "m")]) == 2
    assert "--skin-maps needs several --data" in capsys.readouterr().err
