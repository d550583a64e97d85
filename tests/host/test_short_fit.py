"""The short per-skin fit's input map: closed form through the model, with a prior."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from seaskin_gateway.core.errors import DataError
from seaskin_host.dataset.store import Dataset
from seaskin_host.evaluation.skins import study
from seaskin_host.training.adapt import AdaptConfig, adapt, fit_input_map
from seaskin_host.training.fit import FitConfig, predict
from seaskin_host.training.nets import tactile_cnn

CELLS = np.array([1, 2, 5, 6, 9, 10, 13])


def _images(v: np.ndarray) -> np.ndarray:
    x = np.zeros((len(v), 1, 4, 4), np.float32)
    x.reshape(len(v), -1)[:, CELLS] = v
    return x


def _skin() -> tuple[torch.nn.Module, np.ndarray, np.ndarray]:
    """A network (random weights: a nonlinear model) and a skin whose taxels it reads
    through a known map: gains and cross-talk about 8 % and an offset."""
    rng = np.random.default_rng(3)
    torch.manual_seed(3)
    base = tactile_cnn(_images(rng.normal(size=(400, 7))), rng.normal(size=(400, 4)))
    true_map = np.eye(7) + rng.normal(0.0, 0.08, (7, 7))
    return base, true_map, rng.normal(0.0, 0.05, 7)


def test_the_input_map_is_recovered_from_twenty_loads() -> None:
    base, true_map, offset = _skin()
    rng = np.random.default_rng(4)
    v_fit, v_test = rng.normal(size=(20, 7)), rng.normal(size=(300, 7))

    def wrench(v: np.ndarray) -> np.ndarray:  # what this skin's loads are, through base
        return predict(base, _images(v @ true_map.T + offset))

    # without the prior the closed form finds the map itself (the gradient-descent fit
    # it replaced ended 0.18 off in the worst entry, its predictions 5.6 % RMS off)
    exact = fit_input_map(base, _images(v_fit), wrench(v_fit), ridge=0.0)
    assert np.abs(np.eye(7) + exact.delta.detach().numpy() - true_map).max() < 1e-3
    assert np.abs(exact.offset.detach().numpy() - offset).max() < 1e-3
    # each load held for 5 samples (near-copies): grouped, the fit sees the loads' means;
    # the default prior costs a little here (a model with nothing it cannot see)
    x = _images(np.repeat(v_fit, 5, axis=0) + rng.normal(0.0, 1e-4, (100, 7)))
    y = np.repeat(wrench(v_fit), 5, axis=0)
    groups = np.repeat(np.arange(20), 5)
    fitted, result = adapt(base, x, y, AdaptConfig("input"), FitConfig(progress=False), groups)
    assert result is None  # closed form: no training loop
    err = predict(fitted, _images(v_test)) - wrench(v_test)
    rel = np.sqrt((err ** 2).mean(axis=0)) / wrench(v_test).std(axis=0)
    assert rel.mean() < 0.03 and rel.max() < 0.05, rel
    # a stronger prior keeps the map nearer the identity
    delta = fitted.delta.detach().numpy()  # type: ignore[union-attr]
    stiff = fit_input_map(base, _images(v_fit), wrench(v_fit), ridge=1e3)
    assert np.abs(stiff.delta.detach().numpy()).max() < 0.5 * np.abs(delta).max()


def test_the_input_map_leaves_the_model_and_its_inputs_unchanged() -> None:
    base, _, _ = _skin()
    x = _images(np.random.default_rng(5).normal(size=(20, 7)))
    before = predict(base, x)
    fitted, _ = adapt(base, x, before, AdaptConfig("input"), FitConfig(progress=False))
    assert np.allclose(predict(base, x), before)  # the model given is a copy's base
    # loads the model already reads right: the map stays at the identity
    assert np.abs(fitted.delta.detach().numpy()).max() < 1e-3  # type: ignore[union-attr]
    assert np.allclose(predict(fitted, x), before, atol=1e-4 * np.abs(before).max())


def test_study_wants_one_short_fit_dataset_per_skin() -> None:
    ds = Dataset(np.zeros((3, 7)), np.zeros((3, 4)), np.arange(3), np.zeros(3),
                 tuple(f"t{k}" for k in range(7)))
    with pytest.raises(DataError, match="2 short-fit datasets for 1 skins"):
        study("nowhere", [ds], fit_sets=[ds, ds])


def test_a_designed_run_keeps_its_design_in_the_fit(tmp_path, capsys) -> None:
    from seaskin_host.cli import main as host
    from seaskin_host.dataset.store import load_dataset
    from seaskin_host.training.split import designed_trials, split_by_trial
    from seaskin_sim.cli import main as sim

    tb = tmp_path / "tb"
    assert sim(["testbed", "--out", str(tb), "--loads", "25", "--design", "corners",
                "--seed", "3", "--no-progress"]) == 0
    assert host(["dataset", "build", "--taxels", str(tb / "taxels.blf"), "--reference",
                 str(tb / "reference.csv"), "--out", str(tmp_path / "ds")]) == 0
    ds = load_dataset(tmp_path / "ds")
    assert ds.summary["conditions"]["design"] == "corners"
    assert designed_trials(ds).tolist() == list(range(17))
    sp = split_by_trial(ds, 0.2, 0.1, 7)
    fitted = np.concatenate([sp.train.trials, sp.val.trials])
    assert set(range(17)) <= set(sp.train.trials.tolist())  # every corner fitted
    assert len(sp.test.trials) == 5 and len(fitted) == 20  # 3 random loads with them
    assert sp.test.trials.min() >= 17
    # without a design the split is the one it always was
    plain = Dataset(ds.taxel_v, ds.wrench, ds.trial, ds.t, ds.taxel_names, {})
    order = np.random.default_rng(7).permutation(plain.trials)
    assert split_by_trial(plain, 0.2, 0.1, 7).test.trials.tolist() == sorted(order[:5])
    few = ds.of_trials(np.arange(20))  # too few loads after the design for a test split
    with pytest.raises(DataError, match="--loads 25"):
        split_by_trial(few, 0.2, 0.1, 7)
