"""A miniature ``reproduce`` run: every table prints, the box-plot PNG is written."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from seaskin_gateway.core.errors import DataError
from seaskin_host.kinematics.reproduce import ReproduceConfig, reproduce


def test_tiny_reproduce_prints_tables_and_writes_the_figure(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch
                                                            ) -> None:
    monkeypatch.setenv("SEASKIN_NO_PROGRESS", "1")
    cfg = ReproduceConfig(datasets=2, samples=300, noise_levels=(0.0, 12.0), grid_points=10,
                          timing_samples=300, timing_repeats=2,
                          sections=("t21", "sweep", "timing"))
    out = io.StringIO()
    reproduce(cfg, out_dir=tmp_path, peer=False, stream=out)
    text = out.getvalue()
    assert "Table 2.1" in text and "Noise sweep" in text and "Timing" in text
    assert "| 12° |" in text
    png = tmp_path / "img" / "kin_noise_boxplots.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_config_rejects_unknown_sections_and_one_dataset() -> None:
    with pytest.raises(DataError, match="unknown section"):
        ReproduceConfig().with_sections(["t21", "fig9"])
    with pytest.raises(DataError, match="at least 2"):
        ReproduceConfig().with_datasets(1)
