"""Full-size: a generic model across simulated skins, then a short fit on an unseen skin
(`make model-generic` is the bigger version whose figures docs/host-tools.md shows)."""

from __future__ import annotations

import subprocess

import pytest
from seaskin_host.cli import main
from seaskin_host.dataset.store import load_dataset
from seaskin_host.evaluation.skins import study, worst
from seaskin_host.training.fit import FitConfig
from seaskin_host.training.pipeline import TrainOptions
from support import script

pytestmark = pytest.mark.slow


def _testbed(out, serial: str, seed: int, loads: int, pressure: float = 101.325) -> str:
    for cmd in ([script("seaskin-sim"), "testbed", "--out", str(out / "tb"), "--loads",
                 str(loads), "--seed", str(seed), "--serial", serial, "--pressure-kpa",
                 str(pressure), "--no-progress"],
                [script("seaskin-host"), "dataset", "build", "--taxels",
                 str(out / "tb" / "taxels.blf"), "--reference", str(out / "tb" / "reference.csv"),
                 "--out", str(out / "ds")]):
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        assert run.returncode == 0, run.stderr
    return str(out / "ds")


def test_generic_then_short_fit_on_an_unseen_skin(tmp_path) -> None:
    data = [_testbed(tmp_path / f"g{k}", f"GT-{k}", 50 + k, 150, 101.325 + 300 * k)
            for k in range(5)]
    unseen = _testbed(tmp_path / "u", "GT-unseen", 9, 150)
    args = ["train", *[a for d in data for a in ("--data", d)], "--generic", "--out",
            str(tmp_path / "generic"), "--no-baselines", "--no-progress", "--epochs", "20"]
    assert main(args) == 0
    rows = study(tmp_path / "generic", [load_dataset(unseen)], 20, ("linear", "finetune"),
                 full=True, opts=TrainOptions(fit=FitConfig(epochs=20, progress=False)))
    generic = worst(rows, "generic")
    fitted = max(worst(rows, "short fit (linear"), worst(rows, "short fit (finetune"))
    assert fitted > generic, rows  # 20 loads of the skin beat none
    assert worst(rows, "full calibration") > 0.98, rows
