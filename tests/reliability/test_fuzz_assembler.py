"""Property-based fuzzing of the frame decoder and the sample assembler (hypothesis).

Three properties, each bounded (``max_examples``) so the file runs in well under 30 s:

* the ICD decoder, fed any id and any payload, returns a value or raises FrameError;
* the assembler, fed a structured hostile stream (see ``hostile.py``), emits exactly the
  samples that were complete on the bus, each once, bit-exact (never mixed from two
  seqs, never incomplete), and counts every anomaly exactly; the live path
  (``push_message``) and the batch path (``push_batch``) agree;
* the assembler, fed unstructured random frames (any id, DLC 0..64, timestamps jumping
  backwards), never raises and its counters add up.

Figures (frames tried, anomalies counted, crashes) are printed at the end of each test.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass

import can
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from seaskin_gateway.core.assemble import Assembler
from seaskin_gateway.core.errors import FrameError
from seaskin_gateway.core.framebatch import BatchDecoder, FrameBatch, raw_of
from seaskin_gateway.core.icd import load_icd
from support import Figures as SummaryLines

from .hostile import GAP_S, Plan, build_stream

ICD = load_icd()
NODES = ICD.nodes
FUZZ = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None,
                derandomize=False)


@dataclass
class Figures:
    examples: int = 0
    frames: int = 0
    anomalies: int = 0
    samples: int = 0
    crashes: int = 0
    started: float = 0.0

    def report(self, figures: SummaryLines, what: str, **extra: int) -> None:
        more = "".join(f", {k} {v}" for k, v in extra.items())
        figures(f"\n[fuzz] {what}: {self.examples} examples, {self.frames} frames tried, "
                f"{self.anomalies} anomalies counted, {self.samples} samples emitted"
                f"{more}, crashes {self.crashes}, {time.monotonic() - self.started:.1f} s")


# -- the decoder ----------------------------------------------------------------------------
def test_decoder_never_fails_unexpectedly(figures: SummaryLines) -> None:
    fig = Figures(started=time.monotonic())
    rejected = Counter[str]()
    decoders = {"taxel": ICD.decode_taxel, "status": ICD.decode_status,
                "ident": ICD.decode_ident, "depth": ICD.decode_depth}

    @settings(FUZZ, max_examples=1000)
    @given(st.one_of(st.sampled_from(sorted(ICD.messages)), st.integers(0, 0x1FFFFFFF)),
           st.binary(max_size=64))
    def check(frame_id: int, data: bytes) -> None:
        fig.examples += 1
        fig.frames += 1
        kind = ICD.kind(frame_id)
        try:
            if kind in decoders:
                decoders[kind](frame_id, data, 0.0)
            elif kind == "cmd":
                ICD.decode_cmd(frame_id, data)
            else:
                with pytest.raises(FrameError):
                    ICD.decode_taxel(frame_id, data)
                raise FrameError("unknown id")
            if kind in decoders and len(data) != ICD.messages[frame_id].length:
                pytest.fail(f"0x{frame_id:X} decoded with DLC {len(data)}")
        except FrameError as exc:
            fig.anomalies += 1
            rejected[kind or "unknown"] += 1
            assert str(exc)
        except Exception:
            fig.crashes += 1
            raise

    check()
    fig.report(figures, "ICD decoder", **{f"rejected_{k}": v for k, v in rejected.items()})
    assert fig.crashes == 0


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(NODES), st.integers(0, 255),
       st.lists(st.integers(-(1 << 23), (1 << 23) - 1), min_size=8, max_size=8),
       st.lists(st.booleans(), min_size=8, max_size=8))
def test_taxel_encode_decode_round_trip(node: int, seq: int, counts: list[int],
                                        sat: list[bool]) -> None:
    for k, (fid, data) in enumerate(ICD.encode_sample(node, seq, counts, sat)):
        f = ICD.decode_taxel(fid, data)
        assert (f.node, f.part, f.seq) == (node, k, seq)
        assert f.counts == (counts[2 * k], counts[2 * k + 1])
        assert f.saturated == (sat[2 * k], sat[2 * k + 1])


# -- the assembler, structured hostile streams ---------------------------------------------
probability = st.sampled_from([0.0, 0.0, 0.01, 0.05, 0.2])
plans = st.builds(
    Plan,
    seed=st.integers(0, 2**32 - 1),
    nodes=st.lists(st.sampled_from(NODES), min_size=1, max_size=3, unique=True).map(tuple),
    segments=st.integers(1, 4),
    samples=st.integers(1, 150),
    drop_p=probability, truncate_p=probability, oversize_p=probability, dup_p=probability,
    swap_p=probability,
    garbage=st.integers(0, 20),
    reboot_p=st.sampled_from([0.0, 0.5, 1.0]),
    saturated_channel=st.one_of(st.none(), st.integers(0, 7)),
    stuck_channel=st.one_of(st.none(), st.integers(0, 7)),
    rate_hz=st.sampled_from([250.0, 500.0, 1000.0, 2000.0]),
)


def _live(msgs: list[can.Message]) -> Assembler:
    asm = Assembler(ICD, gap_s=GAP_S)
    for m in msgs:
        asm.push_message(m)
    return asm


def _batched(msgs: list[can.Message], chunk: int) -> Assembler:
    asm = Assembler(ICD, gap_s=GAP_S)
    decoder = BatchDecoder(ICD)
    for i in range(0, len(msgs), chunk):
        asm.push_batch(FrameBatch.from_messages(msgs[i:i + chunk]), decoder)
    return asm


def test_assembler_hostile_streams(figures: SummaryLines) -> None:
    fig = Figures(started=time.monotonic())
    totals = Counter[str]()

    @settings(FUZZ, max_examples=80)
    @given(plans, st.integers(1, 700))
    def check(plan: Plan, chunk: int) -> None:
        msgs, truth = build_stream(ICD, plan)
        fig.examples += 1
        fig.frames += len(msgs)
        try:
            live = _live(msgs)
            samples = live.take_samples()
            live.flush()
            batch = _batched(msgs, chunk)
            batch_samples = batch.take_samples()
            batch.flush()
            raw = Assembler(ICD, gap_s=GAP_S)  # the live loop without Messages
            raw.push_frames([raw_of(m) for m in msgs])  # (the batch path goes through
            # FrameBatch.from_raw too: from_messages converts with raw_of)
            raw_samples = raw.take_samples()
            raw.flush()
        except Exception:
            fig.crashes += 1
            raise
        c = live.counters()
        # every frame counted, every anomaly counted exactly
        assert c.frames == truth.frames == len(msgs)
        assert c.unknown_ids == truth.unknown_ids
        assert c.bad_frames == truth.bad_frames
        assert c.duplicates == truth.duplicates
        assert c.late == 0
        assert c.dropped == truth.partial
        assert (c.depth, c.status, c.commands) == (truth.depth, truth.status, truth.commands)
        # exactly the complete samples, each once, bit-exact: never mixed or incomplete
        got = {}
        for s in samples:
            key = (s.node, s.seq, s.timestamp)
            assert key not in got, f"sample {key} emitted twice"
            assert key in truth.complete, f"sample {key} was not complete on the bus"
            assert (s.counts, s.saturated) == truth.complete[key], f"{key} mixed"
            got[key] = s
        assert len(got) == len(truth.complete) == c.samples
        # the replay path agrees with the live path
        assert batch.counters() == c
        assert batch_samples == samples
        assert raw.counters() == c
        assert raw_samples == samples
        fig.samples += c.samples
        fig.anomalies += (c.dropped + c.duplicates + c.late + c.unknown_ids + c.bad_frames)
        totals.update(dropped=c.dropped, duplicates=c.duplicates, unknown_ids=c.unknown_ids,
                      bad_frames=c.bad_frames, reboots=truth.reboots,
                      silences=truth.silences)

    check()
    fig.report(figures, "assembler, hostile streams", **dict(totals))
    assert fig.crashes == 0


# -- the assembler, unstructured noise -----------------------------------------------------
def _taxel_frame(node: int, part: int, seq: int, a: int, b: int) -> tuple[int, bytes]:
    return ICD.encode_taxel(node, part, seq, (a, b))


counts24 = st.integers(-(1 << 23), (1 << 23) - 1)
frames = st.tuples(
    st.one_of(  # well-formed TAXEL frames of few (node, seq), so samples do complete
        st.builds(_taxel_frame, st.sampled_from(NODES[:2]), st.integers(0, 3),
                  st.integers(0, 2), counts24, counts24),
        st.tuples(st.one_of(st.sampled_from(sorted(ICD.messages)), st.integers(0, 0x7FF)),
                  st.binary(max_size=8))),
    st.one_of(st.sampled_from([2e-4] * 8 + [-0.5, 0.3, 2.0]),  # steps may run backwards
              st.floats(-1.0, 1.0)),
    st.sampled_from(["data"] * 12 + ["error", "remote", "extended"]),
)


def test_assembler_random_noise(figures: SummaryLines) -> None:
    fig = Figures(started=time.monotonic())

    @settings(FUZZ, max_examples=60)
    @given(st.lists(frames, min_size=20, max_size=250))
    def check(raw: list[tuple[tuple[int, bytes], float, str]]) -> None:
        fig.examples += 1
        fig.frames += len(raw)
        msgs = []
        t = 0.0
        for (fid, data), dt, kind in raw:
            t += dt
            msgs.append(can.Message(arbitration_id=fid, data=data, timestamp=t,
                                    is_error_frame=kind == "error",
                                    is_remote_frame=kind == "remote",
                                    is_extended_id=kind == "extended", check=False))
        try:
            asm = _live(msgs)
            out = asm.take_samples()
            asm.flush()
            batch = _batched(msgs, 64)
            batch.flush()
        except Exception:
            fig.crashes += 1
            raise
        c = asm.counters()
        taxel_ok = c.frames - (c.unknown_ids + c.bad_frames + c.depth + c.status + c.commands)
        assert c.frames == len(msgs)
        assert taxel_ok >= 0
        assert 4 * c.samples + c.duplicates + c.late <= taxel_ok
        assert len(out) == c.samples
        for s in out:
            assert s.node in NODES and 0 <= s.seq < 256 and len(s.counts) == 8
        assert batch.counters() == c
        fig.samples += c.samples
        fig.anomalies += c.dropped + c.duplicates + c.late + c.unknown_ids + c.bad_frames

    check()
    fig.report(figures, "assembler, random noise")
    assert fig.crashes == 0


# -- findings of the fuzzers: fixed ones stay as tests; open ones are strict xfails ------
def _frames(specs: list[tuple[int, int, list[int], tuple[int, ...], float]]) -> list[can.Message]:
    out = []
    for node, seq, counts, parts, t in specs:
        frames = ICD.encode_sample(node, seq, counts)
        for i, k in enumerate(parts):
            fid, data = frames[k]
            out.append(can.Message(arbitration_id=fid, data=data, timestamp=t + i * 1e-4,
                                   is_extended_id=False))
    return out


def test_fast_reboot_with_seq_collision_is_not_mixed() -> None:
    """Found by this fuzzer (session 1, a strict xfail until session 2): a node that
    reboots faster than gap_s and restarts its seq on a pending one got its old and new
    parts mixed. Every SKIN_STATUS now says when its node booted (time − uptime); parts
    started before that are dropped and counted."""
    old = [100 + c for c in range(8)]
    new = [5000 + c for c in range(8)]
    msgs = _frames([(0, 0, old, (0, 1, 2, 3), 0.0), (0, 1, old, (0, 1), 0.002)])
    fid, data = ICD.encode_status(0, 3, 500, 3)  # uptime 3 ms: the node just booted
    msgs.append(can.Message(arbitration_id=fid, data=data, timestamp=0.004,
                            is_extended_id=False))
    msgs += _frames([(0, 1, new, (0, 1, 2, 3), 0.006)])
    for asm in (_live(msgs), _batched(msgs, 5)):
        out = asm.take_samples()
        for s in out:
            assert len({c // 1000 for c in s.counts}) == 1, f"seq {s.seq} mixed: {s.counts}"
        assert [(s.seq, s.counts[0]) for s in out] == [(0, 100), (1, 5000)]
        assert asm.counters().dropped == 1  # the old life's half sample


def test_new_life_frames_before_the_boot_status_are_kept() -> None:
    """The other side of the reboot rule: a rebooted node's first TAXEL frames may reach
    the bus before its SKIN_STATUS (a swap); they started after its boot and are kept,
    while its old life's pending parts are dropped."""
    old = [100 + c for c in range(8)]
    new = [5000 + c for c in range(8)]
    msgs = _frames([(0, 10, old, (0, 1), 0.0), (0, 200, new, (0, 1), 0.300)])
    fid, data = ICD.encode_status(0, 50, 500, 3)  # booted 50 ms before this status
    msgs.append(can.Message(arbitration_id=fid, data=data, timestamp=0.301,
                            is_extended_id=False))
    msgs += _frames([(0, 200, new, (2, 3), 0.302)])
    for asm in (_live(msgs), _batched(msgs, 3)):
        out = asm.take_samples()
        assert [(s.seq, s.counts) for s in out] == [(200, tuple(new))]
        assert asm.counters().dropped == 1


@pytest.mark.parametrize(("new_seqs", "order"), [((1, 2), (0, 1, 2, 3)),
                                                  ((1, 2), (1, 0, 2, 3)),
                                                  ((255, 0, 1, 2), (0, 1, 2, 3))])
def test_fast_reboot_before_any_status_is_not_mixed(new_seqs: tuple[int, ...],
                                                    order: tuple[int, ...]) -> None:
    """A node reboots faster than gap_s and its new life's seq hits a pending one of the
    old life before any SKIN_STATUS says so (statuses come at 1 Hz): the repeated part
    with other data does. The new life may start on that seq or walk into it, its parts
    in the order a node sends them; in one run (the batch path's fast lane) or frame by
    frame."""
    old = [100 + c for c in range(8)]
    new = [5000 + c for c in range(8)]
    specs = [(0, 0, old, (0, 1, 2, 3), 0.0), (0, 1, old, (0, 1), 0.002)]
    specs += [(0, q, new, order, 0.012 + 0.002 * i) for i, q in enumerate(new_seqs)]
    msgs = _frames(specs)
    for asm in (_live(msgs), _batched(msgs, 1), _batched(msgs, 4), _batched(msgs, 64)):
        out = asm.take_samples()
        for s in out:
            assert len({c // 1000 for c in s.counts}) == 1, f"seq {s.seq} mixed: {s.counts}"
        assert (0, 100) in [(s.seq, s.counts[0]) for s in out]
        assert all(s.counts[0] == 5000 for s in out if s.seq in (1, 2)), out
        assert [s.seq for s in out if s.counts[0] == 5000][-2:] == [1, 2]
        assert asm.counters().dropped == 1  # the old life's half sample


def test_running_node_statuses_change_nothing() -> None:
    """A running node's SKIN_STATUS (boot long ago) between its frames, even one per
    sample, leaves assembly exactly as without it."""
    counts = [[1000 * i + c for c in range(8)] for i in range(40)]
    base = _frames([(0, i % 256, counts[i], (0, 2, 1, 3), 100.0 + i * 0.002)
                    for i in range(40)])
    with_status = []
    for i, m in enumerate(base):
        with_status.append(m)
        if i % 4 == 1:  # mid-sample
            fid, data = ICD.encode_status(0, 99_000_000 + i, 500, 3)
            with_status.append(can.Message(arbitration_id=fid, data=data,
                                           timestamp=m.timestamp, is_extended_id=False))
    a, b = _live(base), _live(with_status)
    assert a.take_samples() == b.take_samples()
    ca, cb = a.counters(), b.counters()
    assert (ca.samples, ca.dropped, ca.duplicates) == (cb.samples, cb.dropped, cb.duplicates)
    assert ca.samples == 40 and cb.status == 40


def test_batch_path_survives_standard_ids_above_11_bits() -> None:
    """Found by this fuzzer: the batch path once masked ids with 0x7FF (a corrupt log's
    standard id above 11 bits aliased onto a TAXEL id and raised KeyError)."""
    fid, data = ICD.encode_sample(0, 0, [0] * 8)[0]
    msg = can.Message(arbitration_id=fid + 0x800, data=data, is_extended_id=False, check=False)
    batch = _batched([msg], 1)
    assert batch.counters() == _live([msg]).counters()


def test_paths_agree_on_unknown_fd_frames() -> None:
    """Found by this fuzzer: an unknown id with a CAN FD payload (> 8 bytes) once counted
    as unknown_ids live but as bad_frames in push_batch."""
    msg = can.Message(arbitration_id=0x7FF, data=bytes(12), is_extended_id=False, check=False)
    assert _batched([msg], 1).counters() == _live([msg]).counters()
