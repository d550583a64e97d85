"""The card's bounds on the model's own estimate (``ood.estimate_range``): a sample whose
estimate lies more than the limit (1.1 half-ranges) from the centre of the calibrated
loads is out of distribution, whatever the score of its Ṽ; in the pipeline judged only
in contact, as the score is, per sample and per grasp alike."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.assemble import SampleArrays
from seaskin_gateway.core.errors import ModelError
from seaskin_gateway.core.flags import OodCheck, names
from seaskin_gateway.core.novelty import NoveltyCheck
from seaskin_gateway.core.pipeline import FingerModel, Pipeline
from seaskin_host.training.ood import RANGE_FLOOR, fit_ood

from gateway_tests.test_novelty_contact import loads, skin

RATE = 500.0


@pytest.fixture(scope="module")
def fitted() -> tuple[dict, np.ndarray]:
    w, c, t = loads(200, 8, 1, 0.25)
    return fit_ood(skin(w, c, 3), w, t, 0.01), w


def test_the_bounds_are_the_calibrated_loads_widened_by_the_range_floor(fitted) -> None:
    stats, w = fitted
    er = stats["ood"]["estimate_range"]
    lo, hi = w.min(axis=0), w.max(axis=0)
    assert np.allclose(er["centre"], (lo + hi) / 2) and np.allclose(er["half"], (hi - lo) / 2)
    assert er["limit"] == RANGE_FLOOR
    check = OodCheck.from_stats(stats, 7, "synthetic")
    assert isinstance(check, NoveltyCheck) and check.estimate_lo is not None
    centre, half = np.asarray(er["centre"]), np.asarray(er["half"])
    # each axis in turn, just inside and just past the limit, the others at the centre
    for k in range(4):
        for sign in (1.0, -1.0):
            inside, past = np.tile(centre, (2, 1))
            inside[k] += sign * (RANGE_FLOOR - 0.01) * half[k]
            past[k] += sign * (RANGE_FLOOR + 0.01) * half[k]
            got = check.beyond_range(np.vstack([inside, past]))
            assert got is not None and got.tolist() == [False, True], (k, sign)


def test_outside_is_the_score_or_the_estimate_beyond(fitted) -> None:
    stats, _ = fitted
    check = OodCheck.from_stats(stats, 7, "synthetic")
    assert check is not None
    w, c, _ = loads(60, 1, 9, 0.25)
    v = skin(w, c, 10)
    by_score = check.distance(v) > check.threshold
    assert np.array_equal(check.outside(v), by_score)  # no estimate: the score alone
    assert np.array_equal(check.outside(v, w), by_score)  # estimates inside the bounds
    far = w.copy()
    far[::2, 2] = np.asarray(stats["ood"]["estimate_range"]["centre"])[2] + 20.0
    got = check.outside(v, far)
    assert got[::2].all() and np.array_equal(got[1::2], by_score[1::2])


def test_cards_without_bounds_check_the_score_alone(fitted) -> None:
    stats, w = fitted
    ood = {k: v for k, v in stats["ood"].items() if k != "estimate_range"}
    check = OodCheck.from_stats({**stats, "ood": ood}, 7, "older card")
    assert check is not None and check.beyond_range(w * 10) is None
    v = skin(w[:50], np.zeros((50, 2)), 4)
    assert np.array_equal(check.outside(v, w[:50] * 10), check.distance(v) > check.threshold)


@pytest.mark.parametrize("bad", [{"centre": [0, 0, 0], "half": [1, 1, 1, 1], "limit": 1.1},
                                 {"centre": [0, 0, 0, 0], "half": [1, 1, 1, 1], "limit": 0},
                                 {"centre": [0, 0, 0, 0], "limit": 1.1}])
def test_malformed_bounds_are_a_model_error(fitted, bad) -> None:
    stats, _ = fitted
    with pytest.raises(ModelError, match=r"models/x/card\.json: .*ood\.estimate_range"):
        OodCheck.from_stats({**stats, "ood": {**stats["ood"], "estimate_range": bad}}, 7,
                            "models/x/card.json")


class _Quiet(OodCheck):
    """A check whose score of Ṽ never trips: only the estimate's bounds can."""

    def __init__(self, lo: float, hi: float) -> None:
        super().__init__(np.zeros(7), np.zeros((7, 7)), 1.0)
        self.estimate_lo, self.estimate_hi = np.full(4, lo), np.full(4, hi)


@pytest.mark.parametrize("per_grasp", [False, True])
def test_the_pipeline_flags_an_estimate_beyond_the_bounds_in_contact(
        tmp_path: Path, per_grasp: bool) -> None:
    cfg_file = tmp_path / "gw.toml"
    cfg_file.write_text('[[finger]]\nname = "a"\nnode = 0\n'
                        f"[flags]\nood_per_grasp = {str(per_grasp).lower()}\n")
    n = 900
    counts = np.tile(np.arange(8) * 1000, (n, 1))
    counts[500:, 0] += 400_000  # loaded from sample 500 on: contact
    t = 100.0 + np.arange(n) / RATE

    def run(value: float) -> list[set[str]]:
        est = FingerModel(lambda img: np.full((img.shape[0], 4), value), _Quiet(-5.0, 5.0))
        pipe = Pipeline(load_gateway_config(cfg_file), {"a": est})
        out = pipe.process(SampleArrays(np.zeros(n, np.int64), np.arange(n) % 256, t, counts,
                                        np.zeros((n, 8), bool)))
        assert out.contact[600:].all() and not out.contact[300:499].any()
        return [set(names(int(m))) for m in out.flags]

    beyond, inside = run(6.0), run(4.0)
    # at rest never (the same estimate beyond the bounds there); in contact once the
    # window's majority holds (50 ms), to the end
    assert not any("out_of_distribution" in f for f in beyond[:500])
    assert all("out_of_distribution" in f for f in beyond[600:])
    assert not any("out_of_distribution" in f for f in inside)
