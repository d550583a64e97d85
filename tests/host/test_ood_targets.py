"""Issue 14's OOD targets on simulated testbeds (seeded, held out), and the detector's
refit on an existing card (``train --refit-ood``: the weights untouched).

The targets that the detector misses today (docs/host-tools.md says why) are
``xfail(strict=True)``: they fail loudly once a detector meets them."""

from __future__ import annotations

import json

import numpy as np
import pytest
from seaskin_gateway.core.flags import OodCheck
from seaskin_gateway.modelfiles import file_sha256, load_card
from seaskin_host.cli import main as host
from seaskin_host.dataset.store import Dataset, load_dataset, save_dataset
from seaskin_host.dataset.synthetic import synthetic_dataset
from seaskin_host.evaluation.novelty import beyond_rows
from seaskin_host.training.split import split_by_trial
from seaskin_sim.cli import main as sim

#: the simulator's testbeds and dive take minutes on a loaded machine (module fixture)
pytestmark = pytest.mark.timeout(1500)
RATE = 0.01
TOLERANCE = 0.005  # of the held-out false-alarm rate: 60 trials, 40 samples each


@pytest.mark.slow  # a training (1 epoch) and a refit: ~15 s idle, 55 s on a loaded machine
def test_refit_ood_is_what_training_wrote_and_keeps_the_weights(tmp_path, capsys) -> None:
    save_dataset(synthetic_dataset(loads=30, per_load=8, seed=4), tmp_path / "d")
    save_dataset(synthetic_dataset(loads=25, per_load=8, seed=5), tmp_path / "e")
    assert host(["train", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "m"),
                 "--epochs", "1", "--no-progress", "--no-baselines"]) == 0
    card_path = tmp_path / "m" / "card.json"
    card = json.loads(card_path.read_text())
    trained = card["input_stats"]
    card["input_stats"] = {k: v for k, v in trained.items() if k != "ood"}  # an old card
    card_path.write_text(json.dumps(card))
    onnx = file_sha256(tmp_path / "m" / "model.onnx")
    weights = (tmp_path / "m" / "weights.pt").read_bytes()
    capsys.readouterr()
    assert host(["train", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "m"),
                 "--refit-ood"]) == 0
    assert "weights kept" in capsys.readouterr().out
    _, refit = load_card(tmp_path / "m")  # sha256 of model.onnx still checks
    assert file_sha256(tmp_path / "m" / "model.onnx") == onnx == refit.sha256
    assert (tmp_path / "m" / "weights.pt").read_bytes() == weights
    # the detector does not depend on the weights: the refit is what training wrote
    assert json.loads(json.dumps(refit.input_stats)) == trained
    assert refit.metrics["ood_rate_on_test"] == card["metrics"]["ood_rate_on_test"]
    check = OodCheck.from_stats(refit.input_stats, 7, "refit")
    assert type(check).__name__ == "NoveltyCheck"
    # another dataset than the model's: one line, no traceback
    assert host(["train", "--data", str(tmp_path / "e"), "--out", str(tmp_path / "m"),
                 "--refit-ood"]) != 0
    err = capsys.readouterr().err
    assert "trained on 240 rows, this dataset has 200" in err and "Traceback" not in err


# -- on the simulator's testbeds (slow: four testbed runs and their datasets) ----------

def _testbed(tmp, name: str, *args: str) -> Dataset:
    out = tmp / name
    assert sim(["testbed", "--out", str(out / "tb"), "--no-progress", *args]) == 0
    assert host(["dataset", "build", "--taxels", str(out / "tb" / "taxels.blf"),
                 "--reference", str(out / "tb" / "reference.csv"), "--out",
                 str(out / "ds")]) == 0
    return load_dataset(out / "ds")


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ood")
    from seaskin_host.training.ood import detector_for

    own = _testbed(tmp, "own", "--loads", "200", "--seed", "31", "--serial", "OT-0001")
    spread = _testbed(tmp, "spread", "--loads", "200", "--seed", "35", "--serial", "OT-0001",
                      "--jitter-mm", "1")
    split = {"seed": 7, "test_fraction": 0.3, "val_fraction": 0.1}
    sp = split_by_trial(own, 0.3, 0.1, 7)
    stats, rates = detector_for([sp.train, sp.val], sp.test, [spread], split, RATE, None)
    check = OodCheck.from_stats(stats, 7, "test")
    return {"check": check, "held": sp.test.taxel_v, "train_w": own.wrench, "rates": rates,
            "other": _testbed(tmp, "other", "--loads", "40", "--seed", "32",
                              "--serial", "OT-0002"),
            "offset": _testbed(tmp, "offset", "--loads", "40", "--seed", "33",
                               "--serial", "OT-0001", "--offset-mm", "3"),
            "beyond": _testbed(tmp, "beyond", "--loads", "40", "--seed", "34",
                               "--serial", "OT-0001", "--load-scale", "2")}


def _rate(check, v) -> float:
    return float((check.distance(v) > check.threshold).mean())


@pytest.mark.slow
def test_false_alarms_on_held_out_trials_within_the_rate(sets) -> None:
    assert _rate(sets["check"], sets["held"]) <= RATE + TOLERANCE


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="the 2 mm limit flags the spread's regrasps beyond it: "
                   "1.0 % (DV-0100, v4) to 8 % (this seed) of unseen loads")
def test_regrasps_within_the_contact_spread_are_seldom_flagged(sets) -> None:
    assert sets["rates"]["ood_rate_on_spread_test"] <= 0.02


@pytest.mark.slow
def test_another_skin_is_detected(sets) -> None:
    assert _rate(sets["check"], sets["other"].taxel_v) >= 0.90


@pytest.mark.slow
def test_loads_beyond_the_training_ranges_are_detected(sets) -> None:
    b = sets["beyond"]
    assert _rate(sets["check"], b.taxel_v[beyond_rows(b, sets["train_w"])]) >= 0.90


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="near the target: 89.8 % (DV-0100, v4; v3 84 %), "
                   "≥ 90 % on this seed")
def test_contact_3_mm_off_is_detected(sets) -> None:
    assert _rate(sets["check"], sets["offset"].taxel_v) >= 0.90


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="a dead D taxel reads as another fy to a per-sample "
                   "score (in the gateway a frozen channel is taxel_stuck: "
                   "test_taxel_stuck_flag.py)")
def test_a_dead_taxel_is_detected(sets) -> None:
    v = sets["held"]
    per = [_rate(sets["check"], np.where(np.arange(v.shape[1]) == k, 0.0, v))
           for k in range(v.shape[1])]
    assert float(np.mean(per)) >= 0.90


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="±30 mV is inside the residual spread")
def test_a_drifting_taxel_is_detected(sets) -> None:
    v = sets["held"]
    per = [_rate(sets["check"], v + s * 0.03 * (np.arange(v.shape[1]) == k))
           for k in range(v.shape[1]) for s in (1.0, -1.0)]
    assert float(np.mean(per)) >= 0.90


# -- a short seeded dive: its ordinary grasps with the skin's own v4 detector ----------

def _dive_taxels(folder) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ṽ of node 0 through the gateway's pipeline (its baseline, contact, depth), the
    reference wrench at each sample, the samples' times and the gateway's contact."""
    from seaskin_gateway.config_files import load_gateway_config
    from seaskin_gateway.core.assemble import Assembler
    from seaskin_gateway.core.framebatch import BatchDecoder
    from seaskin_gateway.core.icd import load_icd
    from seaskin_gateway.core.pipeline import FingerModel, Pipeline, WrenchBatch
    from seaskin_gateway.logs import CanLog
    from seaskin_host.evaluation.dive import read_reference

    cfg = load_gateway_config(None)
    icd = load_icd()
    pipe = Pipeline(cfg, FingerModel(lambda im: np.zeros((im.shape[0], 4))), icd=icd)
    asm, dec = Assembler(icd, window=cfg.bus.window, gap_s=cfg.bus.gap_s), BatchDecoder(icd)
    parts = []
    for b in CanLog(folder / "taxels.blf").batches(16384):
        asm.push_batch(b, dec)
        pipe.push_status(asm.take_status())
        pipe.push_depth(asm.take_depth())
        parts.append(pipe.process(asm.take_arrays()))
    asm.flush()
    parts.append(pipe.process(asm.take_arrays()))
    wb = WrenchBatch.concat([p for p in parts if len(p)])
    rows = wb.node == 0
    (rt, rw), = [v for k, v in read_reference(folder)[0].items() if k == 0]
    t = wb.t[rows]
    return (wb.taxel_v[rows], np.column_stack([np.interp(t, rt, rw[:, i]) for i in range(4)]),
            t, wb.contact[rows])


@pytest.fixture(scope="module")
def od_dive(tmp_path_factory):
    """A short 40 m dive of skin OD-0400, its v4 detector (300 loads + a 300-load spread
    run), and per ordinary grasp sample the flag (as the gateway decides it by default:
    sample by sample), the reference's contact offset and the flag per grasp
    (``GraspNovelty``, ``[flags] ood_per_grasp``)."""
    from seaskin_host.evaluation.dive import read_contact
    from seaskin_host.training.ood import detector_for

    tmp_path = tmp_path_factory.mktemp("od")
    dive = tmp_path / "dive"
    assert sim(["dive", "--out", str(dive), "--fingers", "1", "--depth-m", "40",
                "--grasps", "9", "--serial", "OD-0400", "--seed", "41", "--no-progress"]) == 0
    own = _testbed(tmp_path, "own", "--loads", "300", "--seed", "42", "--serial", "OD-0400")
    spread = _testbed(tmp_path, "spread", "--loads", "300", "--seed", "43", "--serial",
                      "OD-0400", "--jitter-mm", "1")
    sp = split_by_trial(own, 0.2, 0.1, 7)
    stats, rates = detector_for([sp.train, sp.val], sp.test, [spread],
                                {"seed": 7, "test_fraction": 0.2, "val_fraction": 0.1},
                                RATE, None)
    assert rates["ood_rate_on_test"] <= RATE + TOLERANCE
    check = OodCheck.from_stats(stats, 7, "OD-0400")
    v, ref, t, contact = _dive_taxels(dive)
    ordinary = ref[:, 2] > 2.0
    for i in range(4):
        ordinary &= (ref[:, i] >= own.wrench[:, i].min()) & (ref[:, i] <= own.wrench[:, i].max())
    assert ordinary.sum() > 1000
    (ct, cc), = read_contact(dive).values()
    r = np.hypot(cc[:, 0], cc[:, 1])[np.clip(np.searchsorted(ct, t), 0, len(ct) - 1)]
    from seaskin_gateway.core.novelty import GraspNovelty

    per_grasp = GraspNovelty(1).flag(check, v, contact, np.zeros(len(v), np.int64))
    flagged = check.distance(v) > check.threshold
    return (flagged[ordinary], r[ordinary], stats["ood"]["contact"]["limit_mm"],
            per_grasp[ordinary])


@pytest.mark.slow
def test_ordinary_dive_grasps_inside_the_contact_limit_are_seldom_flagged(od_dive) -> None:
    """The detector's own errors: grasps more than 0.5 mm (its estimate's error) inside
    the contact limit."""
    flagged, r, limit, per_grasp = od_dive
    inside = r <= limit - 0.5
    assert inside.sum() > 1000
    assert flagged[inside].mean() <= 0.02
    assert per_grasp[inside].mean() <= 0.02


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="v4, sample by sample: 3.0 % (per grasp 2.5 %; v3 1.8 "
                   "%), all on one grasp 1.90 mm off against the 2 mm limit (the estimate's "
                   "error is the grasp's, not each sample's: pooling does not clear it)")
@pytest.mark.parametrize("decision", ["per sample", "per grasp"])
def test_ordinary_dive_grasps_are_seldom_flagged(od_dive, decision) -> None:
    flagged, _, _, per_grasp = od_dive
    assert (flagged if decision == "per sample" else per_grasp).mean() <= 0.02
