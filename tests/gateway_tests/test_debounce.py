"""The OOD flag held over a window (core/debounce.py): no flicker, same bits over any cut."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from seaskin_gateway.core.debounce import WindowedFlag

RATE = 500.0
W = 0.05  # 25 samples


def _held(raw: np.ndarray, window_s: float = W, t: np.ndarray | None = None) -> np.ndarray:
    t = np.arange(len(raw)) / RATE if t is None else t
    return WindowedFlag(1, window_s).apply(t, np.zeros(len(raw), np.int64), raw.astype(bool))


def _onsets(x: np.ndarray) -> int:
    return int((np.diff(np.concatenate([[0], x.astype(int)])) == 1).sum())


def test_scattered_hits_never_set_it() -> None:
    raw = np.zeros(2000, bool)
    raw[::5] = True  # a fifth of the samples, evenly spread
    assert raw.sum() == 400 and not _held(raw).any()


def test_hits_after_a_silence_wait_for_half_a_window() -> None:
    t = np.concatenate([np.arange(100), 1000 + np.arange(100)]) / RATE
    raw = np.zeros(200, bool)
    raw[100:104] = True  # four hits as the stream resumes, then none
    held = _held(raw, t=t)
    assert not held.any()  # 4 of 14 samples by the time they span half the window
    raw[100:112] = True  # twelve: on at the 14th sample, the first 26 ms after the first
    held = _held(raw, t=t)
    assert np.flatnonzero(held)[0] == 100 + 13


def test_a_sustained_condition_sets_it_within_half_a_window_and_clears_a_window_after() -> None:
    raw = np.zeros(1000, bool)
    raw[300:600] = True
    held = _held(raw)
    on = np.flatnonzero(held)
    # on at the 14th hit of 25 (more than 55 %); off at the first window of 25 samples
    # with at most 11 hits (45 %): 589..613, so on through the last hit (599) and 13 more
    assert on[0] == 300 + 13 and on[-1] == 600 + 12 and len(on) == on[-1] - on[0] + 1


def test_a_flickering_decision_gives_one_alarm() -> None:
    rng = np.random.default_rng(3)
    raw = np.zeros(3000, bool)
    raw[1000:2000] = rng.random(1000) < 0.8  # on 8 samples in 10, off the others
    assert _onsets(raw) > 100
    held = _held(raw)
    assert _onsets(held) == 1 and held[1100:2000].all() and not held[:1000].any()
    # a decision about one half: runs, as many samples flagged as the raw decision
    raw = np.repeat(rng.random(3000) < 0.5, 1)
    held = _held(raw)
    assert _onsets(raw) > 500 and _onsets(held) < _onsets(raw) / 10
    assert abs(int(held.sum()) - int(raw.sum())) < 0.1 * raw.sum()


def test_window_zero_is_the_raw_decision() -> None:
    raw = np.random.default_rng(1).random(500) < 0.3
    assert np.array_equal(_held(raw, 0.0), raw)


def test_the_window_is_in_time_not_samples() -> None:
    # at 100 Hz the 50 ms window holds 5 samples: the third hit sets it (3/5 > 55 %)
    raw = np.zeros(200, bool)
    raw[50:100] = True
    held = _held(raw, t=np.arange(200) / 100.0)
    assert np.flatnonzero(held)[0] == 52


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 300))
def test_any_cutting_into_calls_gives_the_same_bits(seed: int, biggest: int) -> None:
    rng = np.random.default_rng(seed)
    n = 1500
    finger = rng.integers(0, 3, n)
    t = np.zeros(n)
    for k in range(3):  # each finger's own clock, with a silence now and then
        rows = np.flatnonzero(finger == k)
        dt = np.where(rng.random(len(rows)) < 0.01, 0.2, 1 / RATE)
        t[rows] = np.cumsum(dt)
    p = np.repeat(rng.random(n // 50 + 1), 50)[:n]  # the hit rate drifts in blocks
    raw = rng.random(n) < p
    whole = WindowedFlag(3, W).apply(t, finger, raw)
    hold = WindowedFlag(3, W)
    cuts = np.cumsum(rng.integers(1, biggest + 1, n))
    bounds = [0, *cuts[cuts < n].tolist(), n]
    parts = [hold.apply(t[a:b], finger[a:b], raw[a:b]) for a, b in itertools.pairwise(bounds)]
    assert np.array_equal(np.concatenate(parts), whole)
    for k in range(3):  # each finger as if alone
        rows = finger == k
        alone = WindowedFlag(1, W).apply(t[rows], np.zeros(rows.sum(), np.int64), raw[rows])
        assert np.array_equal(alone, whole[rows])
