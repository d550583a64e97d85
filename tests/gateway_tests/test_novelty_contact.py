"""The OOD detector's contact model (core/novelty.py, v3 and v4), on a synthetic skin
whose response to a contact c mm off the calibrated centre is known: Ṽ = M·w + (c_x·Gx +
c_y·Gy)·w (+ products of the loads, for v4's degree-2 terms) + noise. A regrasp within
the spread is not flagged, 3 mm off is."""

from __future__ import annotations

import numpy as np
import pytest
from seaskin_gateway.core.flags import OodCheck
from seaskin_gateway.core.novelty import NoveltyCheck
from seaskin_host.training.ood import fit_ood

RNG = np.random.default_rng(5)
M = RNG.normal(0.0, 0.02, (4, 7)) + np.array([[0.03] * 7, [0.0] * 7, [0.02] * 7, [0.0] * 7])
GX, GY = RNG.normal(0.0, 0.004, (4, 7)), RNG.normal(0.0, 0.004, (4, 7))
HALF = np.array([5.0, 5.0, 5.0, 0.03])


def skin(w: np.ndarray, c: np.ndarray, seed: int) -> np.ndarray:
    u = w / HALF
    v = u @ M * 5 + (c[:, :1] * (u @ GX) + c[:, 1:] * (u @ GY)) * 5
    return v + np.random.default_rng(seed).normal(0.0, 2e-4, v.shape)


def loads(n: int, per: int, seed: int, spread_mm: float) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    w = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(0, 10, n),
                         rng.uniform(-0.03, 0.03, n)])
    c = np.clip(rng.normal(0.0, spread_mm, (n, 2)), -2.5 * spread_mm, 2.5 * spread_mm)
    return np.repeat(w, per, axis=0), np.repeat(c, per, axis=0), np.repeat(np.arange(n), per)


@pytest.fixture(scope="module")
def check() -> NoveltyCheck:
    w1, c1, t1 = loads(200, 8, 1, 0.25)  # the testbed
    w2, c2, t2 = loads(200, 8, 2, 1.0)   # the contact-spread run
    w, c, t = np.vstack([w1, w2]), np.vstack([c1, c2]), np.concatenate([t1, t2 + 1000])
    stats = fit_ood(skin(w, c, 3), w, t, 0.01, contact=c)
    got = OodCheck.from_stats(stats, 7, "synthetic")
    assert isinstance(got, NoveltyCheck) and got.components_names[-1] == "contact"
    return got


def test_the_contact_centre_is_estimated_at_firm_loads(check) -> None:
    w, c, _ = loads(100, 1, 7, 1.0)
    w[:, 2] = np.maximum(w[:, 2], 6.0)  # firm: the offset is well seen
    err = check.contact_mm(skin(w, c, 8)) - c
    assert float(np.sqrt((err ** 2).mean())) < 0.3


def test_a_regrasp_within_the_spread_is_not_flagged_and_3_mm_off_is(check) -> None:
    w, c, _ = loads(300, 1, 9, 1.0)
    inside = np.hypot(c[:, 0], c[:, 1]) < 1.5
    flagged = check.distance(skin(w, c, 10)) > check.threshold
    assert flagged[inside].mean() <= 0.02
    angle = np.random.default_rng(11).uniform(0, 2 * np.pi, len(w))
    off = 3.0 * np.column_stack([np.cos(angle), np.sin(angle)])
    firm = w[:, 2] > 3.0
    assert (check.distance(skin(w, off, 12)) > check.threshold)[firm].mean() >= 0.9


def test_the_scores_are_per_row(check) -> None:
    w, c, _ = loads(64, 1, 13, 1.0)
    v = skin(w, c, 14)
    whole = check.components(v)
    parts = np.vstack([check.components(v[i:i + 5]) for i in range(0, len(v), 5)])
    np.testing.assert_allclose(parts, whole, rtol=1e-9)  # BLAS blocking: last bits only
    assert ((parts.max(axis=1) > 1) == (whole.max(axis=1) > 1)).all()


def test_a_malformed_contact_model_is_a_model_error(check) -> None:
    from seaskin_gateway.core.errors import ModelError

    w, c, t = loads(40, 4, 15, 1.0)
    stats = fit_ood(skin(w, c, 16), w, t, 0.01, contact=c)
    stats["ood"]["contact"]["gain"] = [[0.0] * 7] * 4
    with pytest.raises(ModelError, match=r"contact\.gain"):
        OodCheck.from_stats(stats, 7, "card")



def test_v3_and_v4_cards_estimate_the_contact_alike_on_a_skin_without_products() -> None:
    """The degree-2 terms (v4) are the degree-1 model (v3) plus terms this skin does not
    have: both find the contact at firm loads, and a v3 card (no ``degree`` key, gain
    over the 4 loads) still reads."""
    w1, c1, t1 = loads(200, 8, 1, 0.25)
    w2, c2, t2 = loads(200, 8, 2, 1.0)
    w, c, t = np.vstack([w1, w2]), np.vstack([c1, c2]), np.concatenate([t1, t2 + 1000])
    wt, ct, _ = loads(100, 1, 7, 1.0)
    wt[:, 2] = np.maximum(wt[:, 2], 6.0)
    for degree, terms in ((1, 4), (2, 14)):
        stats = fit_ood(skin(w, c, 3), w, t, 0.01, contact=c, contact_degree=degree)
        cm = stats["ood"]["contact"]
        assert ("degree" in cm) == (degree != 1) and np.shape(cm["gain"]) == (2, terms, 7)
        chk = OodCheck.from_stats(stats, 7, "synthetic")
        assert isinstance(chk, NoveltyCheck) and chk.contact_degree == degree
        err = chk.contact_mm(skin(wt, ct, 8)) - ct
        assert float(np.sqrt((err ** 2).mean())) < 0.4, degree


def test_a_degree_1_gain_on_a_degree_2_card_is_a_model_error() -> None:
    from seaskin_gateway.core.errors import ModelError

    w, c, t = loads(40, 4, 15, 1.0)
    stats = fit_ood(skin(w, c, 16), w, t, 0.01, contact=c, contact_degree=1)
    stats["ood"]["contact"]["degree"] = 2
    with pytest.raises(ModelError, match=r"contact\.gain"):
        OodCheck.from_stats(stats, 7, "card")


def test_scales_need_ordinary_loads() -> None:
    """The scales are set on the loads the detector must accept: a contact-spread run whose
    every contact is beyond the limit gives none (one line, no traceback)."""
    from seaskin_gateway.core.errors import DataError

    w, c, t = loads(50, 4, 21, 1.0)
    off = np.full_like(c, 3.0)  # every load 4.2 mm off
    with pytest.raises(DataError, match="no ordinary loads"):
        fit_ood(skin(w, off, 22), w, t, 0.01, contact=off)
