"""The ``taxel_drift`` flag, end to end: a skin's baseline patterns fitted from one clean
simulated dive (host/seaskin_host/evaluation/drift.py ``card_with_patterns``) ride in its
model card (``input_stats.baseline_patterns``), and the gateway's Pipeline flags a finger
whose taxel's zero walks (the simulator's ``drift`` fault) on another dive of the same
skins: on that finger only, on ≥ 90 % of its samples once the walk passes 30 mV; never on a
clean dive, never without patterns. The card field is checked at load; old cards load
unchanged."""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.assemble import Assembler
from seaskin_gateway.core.baseline import Baselines, DriftCheck, baseline_inconsistency
from seaskin_gateway.core.errors import ModelError
from seaskin_gateway.core.flags import BIT
from seaskin_gateway.core.framebatch import BatchDecoder, FrameBatch
from seaskin_gateway.core.modelcard import ModelCard, card_from_json
from seaskin_gateway.core.pipeline import FingerModel, Pipeline, WrenchBatch
from seaskin_gateway.core.types import Flag
from seaskin_gateway.modelfiles import load_card
from seaskin_host.evaluation.drift import LIMIT_V, card_with_patterns
from support import ROOT

from gateway_tests.dive import chunks_of, dive_scenario, run, simulate

RATE = 100.0
SERIAL = "DR-0031"  # node 0's skin; node 1's is DR-0031.1
NODES = (0, 1)
DRIFT_NODE, CHANNEL, DRIFT_START_S, DRIFT_MV_S = 1, 3, 8.0, 1.5
_B = BIT[Flag.TAXEL_DRIFT]


def _zeros(images: np.ndarray) -> np.ndarray:
    return np.zeros((images.shape[0], 4))


@cache
def _config_path() -> Path:
    cfg = Path(tempfile.mkdtemp()) / "gw.toml"
    cfg.write_text('[[finger]]\nname = "a"\nnode = 0\n[[finger]]\nname = "b"\nnode = 1\n'
                   f"[filter]\nrate_hz = {RATE}\n")
    return cfg


@cache
def dive(seed: int, drift: bool) -> tuple[WrenchBatch, np.ndarray]:
    """A two-finger dive of skins SERIAL, SERIAL.1 through a Pipeline without patterns,
    in one turn: its output and the rows' drift baselines."""
    pipe = Pipeline(load_gateway_config(_config_path()),
                    {"a": FingerModel(_zeros), "b": FingerModel(_zeros)})
    asm = Assembler(pipe.icd)
    asm.push_batch(_frames(seed, drift), BatchDecoder(pipe.icd))
    asm.flush()
    pipe.push_depth(asm.take_depth())
    out = pipe.process(asm.take_arrays())
    assert pipe.last_baseline is not None
    return out, pipe.last_baseline.drift_v


@cache
def _frames(seed: int, drift: bool) -> FrameBatch:
    scen = dive_scenario(depth_m=40.0, descent_m_s=2.0, fingers=2, grasps=2, settle_s=4.0,
                         surface_s=2.0, seed=seed)
    faults = ([f"drift:node={DRIFT_NODE},channel={CHANNEL},start={DRIFT_START_S},"
               f"mv_s={DRIFT_MV_S}"] if drift else [])
    return simulate(scen, seed=seed, serial=SERIAL, rate_hz=RATE, faults=faults).frames


def _replay(seed: int, drift: bool, models: dict[str, FingerModel | None]) -> WrenchBatch:
    out, _ = run(Pipeline(load_gateway_config(_config_path()), models),
                 chunks_of(_frames(seed, drift), list(range(997, 10**6, 997))))
    return out


@cache
def cards() -> dict[int, ModelCard]:
    """Per node: the shipped card with that node's skin's patterns, fitted from clean
    dive 1 and read back from JSON as the gateway reads it."""
    card = load_card(ROOT / "models" / "seed7-cnn", verify=False)[1]
    clean, drift_v = dive(1, False)
    out = {}
    for node in NODES:
        rows = clean.node == node
        fitted = card_with_patterns(card, clean.t[rows], drift_v[rows], 0.5,
                                    f"clean dive 1 node {node}")
        out[node] = card_from_json(json.loads(json.dumps(fitted.to_json())), "card.json")
    return out


def with_patterns(seed: int, drift: bool) -> WrenchBatch:
    models: dict[str, FingerModel | None] = {}
    for name, node in zip("ab", NODES, strict=True):
        check = DriftCheck.from_stats(cards()[node].input_stats, 7, "card.json")
        assert check is not None and check.patterns.shape == (7, 2)
        models[name] = FingerModel(_zeros, drift=check)
    return _replay(seed, drift, models)


def test_a_drifting_taxel_is_flagged_on_its_finger_only() -> None:
    out = with_patterns(3, True)
    flag = (out.flags & _B) != 0
    walked = out.t > DRIFT_START_S + 30.0 / DRIFT_MV_S
    on = out.node == DRIFT_NODE
    assert (walked & on).sum() > 1000
    assert flag[walked & on].mean() >= 0.9
    assert not flag[out.t < DRIFT_START_S].any()
    assert not flag[~on].any()  # the other finger's skin is sound


def test_a_clean_dive_is_never_flagged() -> None:
    out = with_patterns(2, False)
    assert len(out) > 10_000 and not (out.flags & _B).any()


def test_without_patterns_the_flag_is_never_set() -> None:
    out = dive(3, True)[0]
    assert not (out.flags & _B).any()
    # and the same dive with patterns differs only in that flag
    other = with_patterns(3, True)
    assert np.array_equal(out.flags, other.flags & ~_B)
    assert np.array_equal(out.baseline_v, other.baseline_v)


def test_the_flag_is_a_new_bit_after_the_old_ones() -> None:
    assert list(Flag)[9] is Flag.TAXEL_DRIFT and _B == 1 << 9
    assert BIT[Flag.NO_MODEL] == 1 << 8 and BIT[Flag.SATURATED] == 1


def test_a_tare_measures_from_the_new_level() -> None:
    b = Baselines(2, fingers=1)
    t = np.arange(0.0, 2.0, 0.01)
    v = np.full((t.shape[0], 2), 1.0)
    b.update(t, v)
    assert b.tare_v[0].tolist() == [1.0, 1.0] and b.tare_after[0] < 0.6
    b.update(t + 2.0, v + 0.002)  # below the contact threshold
    assert b.tare(0).applied
    assert np.allclose(b.tare_v[0], 1.002, atol=1e-6) and b.tare_after[0] == pytest.approx(3.99)


def test_baseline_inconsistency_is_row_by_row() -> None:
    rng = np.random.default_rng(0)
    p = np.linalg.qr(rng.normal(size=(7, 2)))[0]
    d = rng.normal(size=(257, 7)) * 0.1
    whole = baseline_inconsistency(d, p)
    assert np.allclose(whole, d - (d @ p) @ p.T, atol=1e-15)
    for i, j in ((0, 1), (100, 101), (256, 257), (3, 70), (1, 256)):
        assert np.array_equal(baseline_inconsistency(d[i:j], p), whole[i:j])
    # each row its own patterns (the pipeline's fingers): the same as one at a time
    ps = np.stack([p, np.linalg.qr(rng.normal(size=(7, 2)))[0]])
    f = rng.integers(0, 2, d.shape[0])
    mixed = baseline_inconsistency(d, ps[f])
    for k in (0, 1):
        assert np.array_equal(mixed[f == k], baseline_inconsistency(d[f == k], ps[k]))


def _plain_card_json() -> dict[str, object]:
    """The shipped card as it was before it carried patterns (an old card)."""
    card = load_card(ROOT / "models" / "seed7-cnn", verify=False)[1].to_json()
    card["input_stats"] = {k: v for k, v in card["input_stats"].items()
                           if k != "baseline_patterns"}
    return card


def _card_json(**patterns: object) -> dict[str, object]:
    card = _plain_card_json()
    card["input_stats"] = {**card["input_stats"], "baseline_patterns": patterns}
    return card


def test_old_cards_load_unchanged_and_malformed_patterns_are_refused() -> None:
    plain = card_from_json(_plain_card_json(), "card.json")
    assert "baseline_patterns" not in plain.input_stats
    assert DriftCheck.from_stats(plain.input_stats, 7, "x") is None
    good = np.linalg.qr(np.random.default_rng(1).normal(size=(7, 2)))[0].tolist()
    card = card_from_json(_card_json(patterns=good, limit_v=LIMIT_V, fitted_from="t"), "c")
    check = DriftCheck.from_stats(card.input_stats, 7, "c")
    assert check is not None and check.limit_v == LIMIT_V
    for bad, words in ((dict(patterns=good), "missing 'limit_v'"),
                       (dict(patterns=good[:6], limit_v=0.02), "must be 7 rows"),
                       (dict(patterns=[[1.0, 1.0]] * 7, limit_v=0.02), "orthonormal"),
                       (dict(patterns=good, limit_v=-1.0), "positive"),
                       (dict(patterns=good, limit_v=math.nan), "positive"),
                       (dict(patterns="x", limit_v=0.02), "not numbers")):
        with pytest.raises(ModelError, match="baseline_patterns") as exc:
            card_from_json(_card_json(**bad), "card.json")
        assert words in str(exc.value) and "\n" not in str(exc.value)


def test_the_gateway_takes_the_patterns_from_the_card(tmp_path: Path) -> None:
    """The engine the service and the replay run gives a finger its card's patterns: with
    one model for every finger, only to a skin the card names (another skin's baselines
    move along patterns of their own); a card naming no skin, to every finger."""
    from dataclasses import replace

    from seaskin_gateway.core.types import SkinSerial
    from seaskin_gateway.engine import build_engine
    from seaskin_gateway.modelfiles import save_card

    unnamed = replace(cards()[0], serials=())
    folders = {"named": tmp_path / "m", "plain": tmp_path / "plain", "unnamed": tmp_path / "u"}
    for key, card in (("named", cards()[0]), ("unnamed", unnamed),
                      ("plain", card_from_json(_plain_card_json(), "c"))):
        shutil.copytree(ROOT / "models" / "seed7-cnn", folders[key])
        save_card(card, folders[key])
    cfg = load_gateway_config(_config_path())
    skins = [SkinSerial(0, "SK-0001"), SkinSerial(1, "SK-0001.1")]  # the card names SK-0001
    for key, at_start, with_serials in (("named", [False, False], [True, False]),
                                        ("unnamed", [True, True], [True, True]),
                                        ("plain", [False, False], [False, False])):
        eng = build_engine(replace(cfg, model=replace(cfg.model, path=folders[key],
                                                      folder=None)))
        assert [f.drift is not None for f in eng.pipeline.fingers] == at_start, key
        eng.models.on_serials(skins, eng.pipeline)
        assert [f.drift is not None for f in eng.pipeline.fingers] == with_serials, key
        assert len({id(f.model) for f in eng.pipeline.fingers}) == 1  # one batch still


def test_patterns_set_apart_from_the_model_test_that_finger_only() -> None:
    """``Pipeline.set_drift`` (one model for every finger, the patterns of the skin its
    card names): the drifting dive flags node 1 as with a model per finger, node 0 never."""
    check = DriftCheck.from_stats(cards()[DRIFT_NODE].input_stats, 7, "card.json")
    assert check is not None
    pipe = Pipeline(load_gateway_config(_config_path()), FingerModel(_zeros))
    pipe.set_drift("b", check)
    out, _ = run(pipe, chunks_of(_frames(3, True), list(range(997, 10**6, 997))))
    per_finger = with_patterns(3, True)
    on = out.node == DRIFT_NODE
    assert np.array_equal(out.flags[on], per_finger.flags[per_finger.node == DRIFT_NODE])
    assert ((out.flags[on] & _B) != 0).any() and not (out.flags[~on] & _B).any()
