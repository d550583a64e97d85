"""The ablation harness: Table 4.1's configurations, zeroed taxels, CSV and pattern check."""

from __future__ import annotations

import csv

import numpy as np
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.features import feature_map
from seaskin_host.ablation.configs import CONFIGURATIONS, by_name
from seaskin_host.ablation.study import AblationRow, check_pattern
from seaskin_host.cli import main
from seaskin_host.dataset.store import save_dataset
from seaskin_host.dataset.synthetic import synthetic_dataset
from seaskin_host.training.metrics import score

NAMES = ("N1", "N2", "L", "R", "L'", "R'", "D")


def test_ten_configurations_with_the_published_values() -> None:
    assert len(CONFIGURATIONS) == 10
    assert by_name("all").keep(NAMES) == (True,) * 7
    assert by_name("Distal only").keep(NAMES) == (False,) * 6 + (True,)
    assert by_name("Off-axis + Distal").keep(NAMES) == (False,) * 4 + (True, True, True)
    # Table 4.1's printed means agree with its per-axis values
    printed_means = (0.287, 0.574, 0.516, 0.548, 0.916, 0.871, 0.903, 0.991, 0.993, 0.995)
    for c, m in zip(CONFIGURATIONS, printed_means, strict=True):
        assert abs(sum(c.published_r2) / 4 - m) < 0.0015, c.name


def test_unused_taxels_are_zero_in_the_image() -> None:
    fm = feature_map(load_skin())
    v = np.arange(1, 8, dtype=float)[None]
    img = fm.image(v, keep=by_name("On-axis only").keep(NAMES))[0, 0]
    assert sorted(img[img != 0].tolist()) == [3.0, 4.0]  # L and R only


def _row(name: str, r2: tuple[float, float, float, float]) -> AblationRow:
    # an error orthogonal to y with variance (1 − r2)·var(y) gives exactly that R²
    y = np.tile(np.array([[1.0], [-1.0], [1.0], [-1.0]]), (1, 4))
    e = np.array([[1.0], [1.0], [-1.0], [-1.0]]) * np.sqrt(1 - np.asarray(r2))
    pred = y + e
    return AblationRow(by_name(name), score(y, pred), 0.0)


def test_pattern_check_reports_what_fails() -> None:
    rows = [_row("Distal only", (0.1, 0.9, 0.1, 0.1)), _row("On-axis only", (0.95, 0.1, 0.5, 0.4)),
            _row("Normal only", (0.4, 0.3, 0.7, 0.6)), _row("Off-axis only", (0.8, 0.3, 0.3, 0.5))]
    checks = {c.claim.split(" is ")[0]: c for c in check_pattern(rows)}
    assert checks["Distal only"].holds and checks["On-axis only"].holds
    assert not checks["Off-axis only"].holds  # Normal only is better on τz here
    assert "Normal only 0.6000" in checks["Off-axis only"].detail


def test_ablate_command_writes_the_table(tmp_path, capsys) -> None:
    save_dataset(synthetic_dataset(loads=30, per_load=10, seed=3), tmp_path / "ds")
    assert main(["ablate", "--data", str(tmp_path / "ds"), "--csv", str(tmp_path / "t.csv"),
                 "--only", "Distal only", "--only", "All", "--epochs", "3",
                 "--no-progress"]) == 0
    out = capsys.readouterr().out
    with open(tmp_path / "t.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [r["configuration"] for r in rows] == ["Distal only", "All"]
    assert rows[0]["published_r2_fy"] == "0.918" and rows[1]["published_r2_tz"] == "0.995"
    assert float(rows[1]["r2_mean"]) > float(rows[0]["r2_mean"])
    assert "Distal only" in out and "0.918" in out
    assert main(["ablate", "--data", str(tmp_path / "ds"), "--only", "Nothing"]) == 2
    assert "choose from" in capsys.readouterr().err
