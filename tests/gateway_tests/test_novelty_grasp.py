"""The contact score decided per grasp (core/novelty.py ``GraspNovelty``), on the
synthetic skin of test_novelty_contact with more noise: each sample's contact estimate
then scatters by a few tenths of a mm about the grasp's (as the simulated skins' do), so
sample by sample a grasp just inside the limit is flagged now and then; pooled over the
grasp it is decided on the grasp's estimate, a grasp 3 mm off is flagged from its first
firm samples, and the pool restarts with each contact. The decision is stateful, and
the same however the samples are cut into calls."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from seaskin_gateway.core.flags import OodCheck
from seaskin_gateway.core.novelty import GraspNovelty, NoveltyCheck
from seaskin_host.training.ood import fit_ood

from gateway_tests.test_novelty_contact import loads, skin

NOISE = 1e-2  # V, per taxel and sample


def noisy(w: np.ndarray, c: np.ndarray, seed: int, noise: float = NOISE) -> np.ndarray:
    v = skin(w, c, seed)
    return v + np.random.default_rng(seed + 1000).normal(0.0, noise, v.shape)


@pytest.fixture(scope="module")
def check() -> NoveltyCheck:
    w1, c1, t1 = loads(400, 40, 1, 0.25)  # enough rows for the noise: a fit that is good
    w2, c2, t2 = loads(400, 40, 2, 1.0)
    w, c, t = np.vstack([w1, w2]), np.vstack([c1, c2]), np.concatenate([t1, t2 + 1000])
    got = OodCheck.from_stats(fit_ood(noisy(w, c, 3), w, t, 0.01, contact=c), 7, "noisy")
    assert isinstance(got, NoveltyCheck)
    return got


def grasp(offset_mm: float, seed: int, hold: int = 400, ramp: int = 40, noise: float = NOISE,
          ) -> tuple[np.ndarray, np.ndarray]:
    """Ṽ of one grasp (free, ramp up, hold, ramp down, free) at one load, its contact
    ``offset_mm`` off in a random direction, and contact per row (fz > 0.3 N)."""
    rng = np.random.default_rng(seed)
    shape = np.concatenate([np.zeros(20), np.linspace(0, 1, ramp), np.ones(hold),
                            np.linspace(1, 0, ramp), np.zeros(20)])
    load = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(5, 9),
                     rng.uniform(-0.02, 0.02)])
    w = shape[:, None] * load
    a = rng.uniform(0, 2 * np.pi)
    c = np.tile([offset_mm * np.cos(a), offset_mm * np.sin(a)], (len(w), 1))
    return noisy(w, c, seed + 1, noise), w[:, 2] > 0.3


def decide(check: NoveltyCheck, v: np.ndarray, contact: np.ndarray, band: float = 0.0,
           ) -> np.ndarray:
    return GraspNovelty(1, band).flag(check, v, contact, np.zeros(len(v), np.int64))


def test_a_grasp_is_judged_on_its_pooled_centre_not_on_each_sample_s(check) -> None:
    """Grasps 1.6–2.4 mm off, the limit 2 mm: where the grasp's noise-free estimate is
    inside the limit (by 0.15 mm) pooling clears what the noise flagged sample by sample;
    where it is beyond, the grasp is flagged once its pool has the firm samples."""
    limit = float(check.scales[-1])
    inside_sample, inside_pooled, beyond_pooled = [], [], []
    for s in range(24):
        off = 1.6 + 0.2 * (s % 5)
        v, on = grasp(off, 200 + s)
        v0, _ = grasp(off, 200 + s, noise=0.0)
        hold = np.zeros(len(v), bool)
        hold[60:460] = True
        r0 = float(np.median(np.hypot(*check.contact_mm(v0[hold]).T)))
        pooled = decide(check, v, on)
        if r0 <= limit - 0.15:
            inside_sample.append((check.distance(v) > check.threshold)[on].mean())
            inside_pooled.append(pooled[on].mean())
        elif r0 >= limit + 0.15:
            beyond_pooled.append(pooled[hold][100:].mean())
    assert len(inside_pooled) >= 8 and len(beyond_pooled) >= 3
    assert np.mean(inside_sample) >= 0.05  # the noise decides, sample by sample
    assert np.mean(inside_pooled) <= 0.01
    assert np.mean(beyond_pooled) >= 0.95


def test_a_grasp_3_mm_off_is_flagged_soon_after_its_ramp(check) -> None:
    """Where the grasp's load shows the offset at all (its noise-free estimate beyond
    limit + 0.3 mm), flagged from at most 40 samples after the ramp, unbroken."""
    limit = float(check.scales[-1])
    seen = 0
    for s in range(20):
        v, on = grasp(3.0, 300 + s)
        v0, _ = grasp(3.0, 300 + s, noise=0.0)
        if np.median(np.hypot(*check.contact_mm(v0[60:460]).T)) < limit + 0.3:
            continue
        seen += 1
        flagged = decide(check, v, on)
        assert flagged[on].mean() >= 0.85, s
        assert flagged[on][80:].all(), s
    assert seen >= 15


def test_the_pool_restarts_with_each_contact(check) -> None:
    v1, on1 = grasp(3.5, 401)
    v2, on2 = grasp(0.5, 402, ramp=5)
    v, on = np.vstack([v1, v2]), np.concatenate([on1, on2])
    flagged = decide(check, v, on)
    assert flagged[:len(v1)][on1].mean() >= 0.9
    assert not flagged[len(v1):].any()  # the second grasp's pool has none of the first's


def test_a_band_gives_hysteresis_about_the_limit(check) -> None:
    limit = float(check.scales[-1])
    v, on = grasp(2.0, 501, noise=0.0)
    r0 = np.hypot(*check.contact_mm(v[60:460]).T)
    assert limit + 0.1 < r0.min() and r0.max() < limit + 0.55  # this grasp's estimate
    assert decide(check, v, on)[100:460].all()  # past the limit
    assert not decide(check, v, on, band=0.6)[on].any()  # not past limit + band
    for s in range(502, 520):  # a 3 mm grasp whose load shows it beyond limit + band
        v0, _ = grasp(3.0, s, noise=0.0)
        if np.median(np.hypot(*check.contact_mm(v0[60:460]).T)) > limit + 0.9:
            break
    v, on = grasp(3.0, s)
    assert decide(check, v, on, band=0.6)[on][80:].all()


def test_any_cutting_into_calls_gives_the_same_flags(check) -> None:
    """Two fingers interleaved, contacts starting and ending inside calls and at their
    edges: the flags equal the one-call run's, bit for bit."""
    parts = [grasp(o, 600 + i) for i, o in enumerate((1.9, 3.0, 2.1, 0.5))]
    v = np.vstack([p[0] for p in parts])
    on = np.concatenate([p[1] for p in parts])
    finger = (np.arange(len(v)) % 2).astype(np.int64)  # rows alternate between fingers
    whole = GraspNovelty(2).flag(check, v, on, finger)
    assert whole.any() and not whole.all()
    rng = np.random.default_rng(8)
    for biggest in (1, 3, 50, 700):
        g = GraspNovelty(2)
        cuts = np.cumsum(rng.integers(1, biggest + 1, len(v)))
        bounds = [0, *cuts[cuts < len(v)].tolist(), len(v)]
        got = np.concatenate([g.flag(check, v[lo:hi], on[lo:hi], finger[lo:hi])
                              for lo, hi in itertools.pairwise(bounds)])
        assert np.array_equal(got, whole), biggest


# -- in the gateway's pipeline: the chunking test's stream (two fingers, a grasp each) ---

def _pipeline(tmp, check: NoveltyCheck, per_grasp: bool):
    from seaskin_gateway.config_files import load_gateway_config
    from seaskin_gateway.core.pipeline import FingerModel, Pipeline

    from gateway_tests.test_chunking import RATE, estimate

    cfg = tmp / f"gw-{per_grasp}.toml"
    cfg.write_text('[[finger]]\nname = "a"\nnode = 0\n[[finger]]\nname = "b"\nnode = 1\n'
                   f"[filter]\nrate_hz = {RATE}\n[flags]\n"
                   f"ood_per_grasp = {str(per_grasp).lower()}\n"
                   "ood_window_s = 0\n")  # the decisions themselves, not held
    return Pipeline(load_gateway_config(cfg), FingerModel(estimate, check))


@pytest.fixture(scope="module")
def stream_check(check, tmp_path_factory):
    """The synthetic skin's check, told to judge only the contact (the other scores'
    scales made huge, no bounds on the estimate) with its limit at the median of the
    stream's per-sample estimate in contact: on another skin's Ṽ the estimate means
    nothing, but both decisions then flag some contact rows and not others, and
    differ."""
    import copy

    from seaskin_gateway.core.pipeline import FingerModel

    from gateway_tests.dive import run
    from gateway_tests.test_chunking import stream

    tmp = tmp_path_factory.mktemp("grasp")
    probe = _pipeline(tmp, check, False)
    probe.set_model("a", FingerModel(lambda im: np.zeros((len(im), 4))))
    probe.set_model("b", probe.finger("a").model)
    out, _ = run(probe, [stream().frames])
    r = np.hypot(*check.contact_mm(out.taxel_v[out.contact]).T)
    c = copy.copy(check)
    c.scales = np.array([1e9, 1e9, 1e9, float(np.median(r))])
    c.estimate_lo = c.estimate_hi = None  # the stream's estimator is not the skin's model
    return c, tmp


def test_the_pipeline_decides_per_grasp_and_any_chunking_gives_the_same_bits(stream_check,
                                                                             ) -> None:
    from seaskin_gateway.core.flags import BIT
    from seaskin_gateway.core.types import Flag

    from gateway_tests.dive import chunks_of, run
    from gateway_tests.test_chunking import stream

    c, tmp = stream_check
    frames = stream().frames
    ood = BIT[Flag.OUT_OF_DISTRIBUTION]
    sample, _ = run(_pipeline(tmp, c, False), [frames])
    whole, _ = run(_pipeline(tmp, c, True), [frames])
    fs, fg = (sample.flags & ood) > 0, (whole.flags & ood) > 0
    assert fg[whole.contact].any() and not fg[whole.contact].all()
    assert (fs != fg).any() and (fs[~sample.contact] == fg[~whole.contact]).all()
    rng = np.random.default_rng(9)
    for biggest in (7, 2000):  # one frame a turn: test_chunking (this stream, per sample)
        sizes = np.cumsum(rng.integers(1, biggest + 1, len(frames)))
        got, _ = run(_pipeline(tmp, c, True), chunks_of(frames, sizes[sizes < len(frames)]))
        assert np.array_equal(got.flags, whole.flags), biggest
