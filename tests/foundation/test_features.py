"""Counts → volts → taxel order → tactile image (eq. 4.11, 4.14)."""

from __future__ import annotations

import numpy as np
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.features import feature_map, subtract_baseline


def test_volts_taxels_and_image() -> None:
    fm = feature_map(load_skin())
    counts = np.array([[2**23 - 1, -(2**23), 0, 1, 2, 3, 4, 99]])
    v = fm.volts(counts)
    assert v[0, 0] == (2**23 - 1) * 1.2 / 2**23 and v[0, 1] == -1.2
    tv = fm.taxel_volts(v)
    assert tv.shape == (1, 7)  # ch7 (spare) is not a taxel
    img = fm.image(subtract_baseline(tv, tv))
    assert img.shape == (1, 1, 7, 5) and img.dtype == np.float32 and not img.any()
    img = fm.image(np.arange(1, 8, dtype=float))
    assert img.shape == (1, 7, 5)
    for i, t in enumerate(fm.geometry.taxels):
        assert img[0, t.cell[0], t.cell[1]] == i + 1
    assert np.count_nonzero(img) == 7


def test_ablation_mask_zeroes_taxels() -> None:
    fm = feature_map(load_skin())
    keep = [name == "D" for name in fm.geometry.taxel_names]
    img = fm.image(np.ones((3, 7)), keep=keep)
    assert img.shape == (3, 1, 7, 5)
    assert img.sum() == 3 and img[:, 0, 0, 2].tolist() == [1, 1, 1]
