"""`seaskin-host models list|check`, and a skin's serial from the testbed log to the card.

Real processes for the CLI (its exit codes and one-line errors), the simulator's logs
with their SKIN_ID frames, the shipped models.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from seaskin_gateway.config_files import default_skin_path
from seaskin_gateway.modelfiles import file_sha256, load_card
from seaskin_host.cli import main
from support import ROOT, script

MODELS = ROOT / "models"
SHIPPED = {"seed7-cnn": "SK-0001", "sk-0001.1-cnn": "SK-0001.1", "sk-0001.2-cnn": "SK-0001.2"}


def host(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([script("seaskin-host"), "models", *args], capture_output=True,
                          text=True, timeout=120)


def sim_log(tmp: Path, *args: str) -> Path:
    out = tmp / "sim"
    subprocess.run([script("seaskin-sim"), *args, "--out", str(out), "--no-progress"],
                   check=True, capture_output=True, timeout=300)
    return out / "taxels.blf"


@pytest.fixture
def lib(tmp_path: Path) -> Path:
    folder = tmp_path / "models"
    for name in SHIPPED:
        shutil.copytree(MODELS / name, folder / name)
    return folder


def test_each_shipped_skin_model_is_sound() -> None:
    for name, serial in SHIPPED.items():
        model_file, card = load_card(MODELS / name)
        assert file_sha256(model_file) == card.sha256 and card.serials == (serial,)
        assert not card.generic
        assert card.training["split"]["by"] == "trial"
        assert all(card.metrics["r2"][a] >= 0.99 for a in ("fx", "fy", "fz", "tz"))


def test_list_shows_which_skin_has_which_model_and_from_what_data(lib: Path) -> None:
    r = host("list", "--folder", str(lib))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == f"{lib}: 3 models"
    for name, serial in SHIPPED.items():
        card = load_card(lib / name)[1]
        (row,) = [ln for ln in lines if ln.startswith(name + " ")]
        r2 = " ".join(f"{card.metrics['r2'][a]:.4f}" for a in ("fx", "fy", "fz", "tz"))
        # the loads it was calibrated on: the split's trials (1000 testbed loads and the
        # 300 of the contact-spread run, less any the dataset build dropped as never
        # settling), and both runs' logs
        split = card.training["split"]
        loads = sum(split[k] for k in ("train_trials", "val_trials", "test_trials"))
        assert 1290 <= loads <= 1300, split
        logs = [d["source"]["taxels"] for d in card.training["datasets"]]
        assert len(logs) == 2 and logs[0] != logs[1]
        for part in (serial, f" {loads} ", r2, card.sha256[:12], " + ".join(logs)):
            assert part in row, (part, row)


def test_check_maps_a_logs_serials_to_models(lib: Path, tmp_path: Path) -> None:
    log = sim_log(tmp_path, "dive", "--fingers", "3", "--depth-m", "1", "--grasps", "1")
    r = host("check", "--folder", str(lib), "--log", str(log))
    assert r.returncode == 0, r.stderr
    for node, (name, serial) in enumerate(SHIPPED.items()):
        assert f"node {node} skin {serial} " in r.stdout and f"→ {name}" in r.stdout
    assert r.stdout.rstrip().endswith("3 models, no problems")
    # a skin the folder has no model for is a problem, unless a generic model is given
    shutil.rmtree(lib / "sk-0001.2-cnn")
    r = host("check", "--folder", str(lib), "--log", str(log))
    assert r.returncode == 2
    assert f"problem: {log}: node 2 skin SK-0001.2 has no model in {lib}" in r.stderr
    assert r.stderr.splitlines()[-1] == f"seaskin-host: error: models: 1 problem in {lib}"
    generic = MODELS / "sk-0001.2-cnn"
    r = host("check", "--folder", str(lib), "--log", str(log), "--generic", str(generic))
    assert r.returncode == 0, r.stderr
    assert "node 2 skin SK-0001.2 → generic sk-0001.2-cnn" in r.stdout


def test_check_finds_bad_cards_duplicates_and_wrong_skins(lib: Path, tmp_path: Path) -> None:
    card_file = lib / "sk-0001.1-cnn" / "card.json"
    card = json.loads(card_file.read_text())
    card["serials"] = ["SK-0001"]
    card_file.write_text(json.dumps(card))
    (lib / "sk-0001.2-cnn" / "model.onnx").write_bytes(b"changed")
    skin = tmp_path / "skin.toml"
    skin.write_text(default_skin_path().read_text().replace("cell = [0, 2]", "cell = [1, 2]"))
    r = host("check", "--folder", str(lib), "--skin", str(skin))
    assert r.returncode == 2
    problems = [ln for ln in r.stderr.splitlines() if ln.startswith("problem: ")]
    assert len(problems) == 4, r.stderr
    assert any("sha256" in p and "sk-0001.2-cnn" in p for p in problems)
    assert any("serial SK-0001 is named by" in p for p in problems)
    assert sum("the model expects taxels" in p for p in problems) == 2
    assert "Traceback" not in r.stderr
    assert r.stderr.splitlines()[-1] == f"seaskin-host: error: models: 4 problems in {lib}"


def test_user_errors_are_one_line(tmp_path: Path) -> None:
    for args in (("list", "--folder", str(tmp_path / "none")),
                 ("check", "--folder", str(MODELS), "--log", str(tmp_path / "x.blf"))):
        r = host(*args)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert r.stderr.startswith("seaskin-host: error: ")
    # a log without SKIN_ID frames: its skins would get no model
    from gateway_tests.gwkit import clean_stream, write_log

    old = write_log(clean_stream([0], 20).frames, tmp_path / "old.blf")
    r = host("check", "--folder", str(MODELS), "--log", str(old))
    assert r.returncode == 2 and "no SKIN_ID frames" in r.stderr


def test_the_skins_serial_goes_from_the_testbed_log_into_the_card(tmp_path: Path,
                                                                  capsys) -> None:
    log = sim_log(tmp_path, "testbed", "--loads", "8", "--serial", "SK-0042", "--seed", "2")
    (log.parent / "meta.json").unlink()  # a real testbed has none: the log must say it
    ds, model = tmp_path / "ds", tmp_path / "m"
    assert main(["dataset", "build", "--taxels", str(log), "--reference",
                 str(log.parent / "reference.csv"), "--out", str(ds)]) == 0
    summary = json.loads((ds / "summary.json").read_text())
    assert summary["source"]["serial"] == "SK-0042"
    assert main(["train", "--data", str(ds), "--out", str(model), "--epochs", "2",
                 "--no-baselines", "--no-progress"]) == 0
    card = load_card(model)[1]
    assert card.serials == ("SK-0042",) and card.created.endswith("+00:00")
    capsys.readouterr()
    assert main(["models", "list", "--folder", str(tmp_path)]) == 0
    assert "SK-0042" in capsys.readouterr().out


def test_a_card_trained_on_several_datasets_names_their_skins(tmp_path: Path) -> None:
    """``make bench-dive`` trains each skin on its testbed and its contact-spread run: the
    card must still name that skin, or a gateway picking models by serial finds none."""
    def dataset(name: str, serial: str, seed: str) -> Path:
        log = sim_log(tmp_path / name, "testbed", "--loads", "8", "--serial", serial,
                      "--seed", seed)
        assert main(["dataset", "build", "--taxels", str(log), "--reference",
                     str(log.parent / "reference.csv"), "--out", str(tmp_path / name)]) == 0
        return tmp_path / name

    tb, spread, other = (dataset("tb", "SK-0042", "2"), dataset("sp", "SK-0042", "3"),
                         dataset("ot", "SK-0043", "4"))
    for data, extra, serials in (((tb, spread), (), ("SK-0042",)),
                                 ((tb, other), (), ("SK-0042", "SK-0043")),
                                 ((tb, other), ("--generic",), ())):
        out = tmp_path / f"m{len(serials)}{len(extra)}"
        args = [a for d in data for a in ("--data", str(d))]
        assert main(["train", *args, "--out", str(out), "--epochs", "2", "--no-baselines",
                     "--no-progress", *extra]) == 0
        assert load_card(out)[1].serials == serials


def test_patterns_fits_a_clean_dive_into_the_card_and_nothing_else(tmp_path: Path) -> None:
    """`models patterns`: the skin's baseline patterns from a clean dive into its card (the
    gateway's taxel_drift flag); the model file, its sha256 and the rest of the card stay."""
    model = tmp_path / "m"
    shutil.copytree(MODELS / "seed7-cnn", model)
    before = json.loads((model / "card.json").read_text())
    shipped = before["input_stats"].pop("baseline_patterns")  # `make model-patterns`'
    dive = ("dive", "--fingers", "1", "--depth-m", "40", "--descent-m-s", "2", "--grasps",
            "2", "--rate", "100", "--seed", "1")
    clean = sim_log(tmp_path / "clean", *dive).parent
    r = host("patterns", "--model", str(model), "--dive", str(clean))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"{model / 'card.json'}: 2 baseline patterns of skin SK-0001")
    after = json.loads((model / "card.json").read_text())
    bp = after["input_stats"].pop("baseline_patterns")
    assert after == before  # nothing else in the card changed
    assert len(bp["patterns"]) == 7 and len(bp["patterns"][0]) == 2
    assert bp["limit_v"] == 0.02 and "SK-0001" in bp["fitted_from"]
    assert bp["fitted_from"] != shipped["fitted_from"]  # this dive's, written over them
    model_file, card = load_card(model)  # the gateway reads it (sha256 verified)
    assert file_sha256(model_file) == card.sha256 == before["sha256"]
    # bad input: each a one-line error, the card untouched
    written = (model / "card.json").read_text()
    drifting = sim_log(tmp_path / "drift", *dive, "--fault",
                       "drift:channel=3,start=8,mv_s=1.5").parent
    other = sim_log(tmp_path / "other", *dive, "--serial", "SK-0009").parent
    for args, words in (
            (("--dive", str(tmp_path / "none")), "no such log"),
            (("--dive", str(clean), "--node", "7"), "no finger on node 7"),
            (("--dive", str(other)), "skin is SK-0009, not the card's (SK-0001)"),
            (("--dive", str(drifting)), "not a clean run: taxel 3"),
            (("--dive", str(clean), "--limit-mv", "-1"), "--limit-mv -1")):
        r = host("patterns", "--model", str(model), *args)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert r.stderr.startswith("seaskin-host: error: ") and words in r.stderr, r.stderr
    assert (model / "card.json").read_text() == written
    r = host("patterns", "--model", str(tmp_path / "nomodel"), "--dive", str(clean))
    assert r.returncode == 2 and "no model here" in r.stderr
