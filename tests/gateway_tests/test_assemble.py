"""Frames → samples: completeness, drops, duplicates, reordering, seq wrap, both paths."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from seaskin_gateway.core.assemble import Assembler
from seaskin_gateway.core.framebatch import BatchDecoder, FrameBatch
from seaskin_gateway.core.icd import load_icd
from seaskin_gateway.logs import read_samples

from gateway_tests.gwkit import T0, Frame, clean_stream, shuffle_within, to_messages, write_log


def stream_assemble(frames: list[Frame]) -> tuple[list, Assembler]:
    asm = Assembler()
    for f, d, t in frames:
        asm.push(f, d, t)
    asm.flush()
    return asm.take_samples(), asm


def batch_assemble(frames: list[Frame], chunk: int = 97) -> tuple[list, Assembler]:
    asm = Assembler()
    dec = BatchDecoder(load_icd())
    out = []
    msgs = to_messages(frames)
    for i in range(0, len(msgs), chunk):
        asm.push_batch(FrameBatch.from_messages(msgs[i:i + chunk]), dec)
        out.extend(asm.take_samples())
    asm.flush()
    return out, asm


def test_clean_stream_every_sample_with_wrap() -> None:
    s = clean_stream([0, 2], 600)  # 600 > 256: seq wraps twice
    samples, asm = stream_assemble(s.frames)
    assert len(samples) == 1200
    c = asm.counters()
    assert (c.samples, c.dropped, c.duplicates, c.late, c.depth) == (1200, 0, 0, 0, 24)
    per_node = [x for x in samples if x.node == 2]
    for i, x in enumerate(per_node):
        assert x.seq == i % 256
        assert list(x.counts) == s.counts[(2, i)]
        assert x.timestamp == s.t[(2, i)]


def test_dropped_frame_drops_its_sample_only_and_never_mixes() -> None:
    s = clean_stream([0], 300)
    frames = [f for f in s.frames if f[0] != 0x300]
    # drop part 2 of samples 10 and 266 (same seq 10 after a wrap)
    drop = {4 * 10 + 2, 4 * 266 + 2}
    frames = [f for i, f in enumerate(frames) if i not in drop]
    samples, asm = stream_assemble(frames)
    c = asm.counters()
    assert (c.samples, c.dropped, c.duplicates) == (298, 2, 0)
    by_index = {(x.seq, round(x.timestamp, 6)): x for x in samples}
    for (nd, i), counts in s.counts.items():
        key = (i % 256, round(s.t[(nd, i)], 6))
        if i in (10, 266):
            assert key not in by_index
        else:
            assert list(by_index[key].counts) == counts


def test_duplicates_and_reordering_within_window() -> None:
    s = clean_stream([0, 1], 200)
    frames = shuffle_within(s.frames, 6)
    dup_idx = [5, 77, 301]
    for i in dup_idx:
        frames.insert(i + 3, frames[i])
    samples, asm = stream_assemble(frames)
    c = asm.counters()
    assert (c.samples, c.dropped, c.duplicates, c.late) == (400, 0, 3, 0)
    got = {(x.node, x.timestamp): list(x.counts) for x in samples}
    for key, counts in s.counts.items():
        assert got[(key[0], s.t[key])] == counts


def test_late_frame_beyond_window_is_counted_not_used() -> None:
    s = clean_stream([0], 50, depth_every=0)
    frames = list(s.frames)
    late = frames.pop(4 * 5 + 1)  # sample 5 part 1 ...
    frames.insert(4 * 20, late)  # ... arrives 15 samples later
    _, asm = stream_assemble(frames)
    c = asm.counters()
    assert (c.samples, c.dropped, c.late) == (49, 1, 1)


def test_bad_and_unknown_frames_counted() -> None:
    s = clean_stream([0], 20, depth_every=0)
    frames = list(s.frames)
    fid, data, t = frames[9]
    frames[9] = (fid, data[:7], t)  # wrong DLC on sample 2
    frames.append((0x7AB, b"\x01\x02", t + 1e-3))
    for path in (stream_assemble, batch_assemble):
        _, asm = path(frames)
        c = asm.counters()
        assert (c.frames, c.samples, c.dropped, c.bad_frames, c.unknown_ids) == (81, 19, 1, 1, 1)


def test_silence_gap_resets_node() -> None:
    s = clean_stream([0], 10, depth_every=0)
    frames = s.frames[:-2]  # sample 9 incomplete ...
    later = clean_stream([0], 3, t0=T0 + 100, depth_every=0).frames  # ... 100 s later
    samples, asm = stream_assemble(frames + later)
    assert asm.counters().dropped == 1
    assert len(samples) == 9 + 3


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**16), st.integers(1, 8), st.integers(0, 20), st.integers(0, 20))
def test_batch_path_equals_streaming_path(seed: int, span: int, n_drop: int, n_dup: int) -> None:
    rnd = random.Random(seed)
    frames = shuffle_within(clean_stream([0, 3], 300, seed=seed).frames, span, seed)
    for _ in range(n_drop):
        frames.pop(rnd.randrange(len(frames)))
    for _ in range(n_dup):
        i = rnd.randrange(len(frames) - 1)
        frames.insert(i + 1, frames[i])
    a, asm_a = stream_assemble(frames)
    b, asm_b = batch_assemble(frames, chunk=rnd.randint(1, 500))
    assert a == b
    assert asm_a.counters() == asm_b.counters()
    c = asm_a.counters()
    assert c.samples + c.dropped <= 600 + n_drop  # nothing invented


@pytest.mark.parametrize("suffix", [".blf", ".log", ".asc"])
def test_read_samples_from_log(tmp_path: Path, suffix: str) -> None:
    s = clean_stream([0, 1, 2], 400)
    frames = [f for i, f in enumerate(s.frames) if i != 13]
    log = read_samples(write_log(frames, tmp_path / f"dive{suffix}"))
    assert len(log.samples) == 1199
    assert log.counters.dropped == 1
    assert len(log.depth) == 16
    assert np.all(log.depth.pressure_pa == 101_325)
    n1 = log.samples.for_node(1)
    want = np.array([s.counts[(1, i)] for i in range(400)])
    assert np.array_equal(n1.counts, want)
    assert np.allclose(n1.t, [s.t[(1, i)] for i in range(400)], atol=2e-6)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-(1 << 23), (1 << 23) - 1), min_size=8, max_size=8),
       st.lists(st.booleans(), min_size=8, max_size=8), st.integers(0, 255),
       st.integers(0, 7))
def test_frame_path_decodes_like_the_icd(counts: list[int], sat: list[bool], seq: int,
                                         node: int) -> None:
    """The per-frame hot path (plain shifts and masks) equals Icd.decode_taxel, at the
    int24 extremes and with saturation bits."""
    icd = load_icd()
    frames = icd.encode_sample(node, seq, counts, sat)
    asm = Assembler(icd)
    for fid, data in frames:
        asm.push(fid, data, 5.0)
    (s,) = asm.take_samples()
    want_c, want_s = [], []
    for fid, data in frames:
        f = icd.decode_taxel(fid, data, 5.0)
        want_c.extend(f.counts)
        want_s.extend(f.saturated)
    assert (s.node, s.seq) == (node, seq)
    assert list(s.counts) == want_c == counts
    assert list(s.saturated) == want_s == sat
