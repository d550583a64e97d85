"""One stream, any cutting into turns: the same output to the bit.

A short simulated dive (two fingers, a descent and ascent: pressure steps and their
transients; a grasp; a DEPTH fault; a stuck channel for a second) with the simulator's
frame faults (drops, duplicates, reorders, delays, a silence of one node) goes through
the Assembler and the Pipeline in random chunkings, from one frame a turn to all at
once. Every WrenchBatch field, the flags, contact and the counters must equal those of
the one-turn run bit for bit. The estimate is a fixed linear map computed row by row and
the OOD check runs, so every stage takes part (the taxel_drift check too, with patterns
that do not fit this skin so that it is set and cleared); nothing is compared with a
tolerance.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.baseline import DriftCheck
from seaskin_gateway.core.flags import OodCheck
from seaskin_gateway.core.pipeline import FingerModel, Pipeline, WrenchBatch

from gateway_tests.dive import Dive, chunks_of, dive_scenario, run, simulate

FAULTS = ("drop:p=0.003", "duplicate:p=0.003", "reorder:p=0.003", "delay:p=0.002,ms=3",
          "silence:start=4.0,duration=0.4,node=1", "depth-fault:start=2.5,duration=0.3",
          "stuck:node=0,channel=1,start=1.0,duration=1.0")
RATE = 100.0
_W = np.random.default_rng(3).normal(size=(4, 7 * 7)) * 50.0


@cache
def stream() -> Dive:
    scen = dive_scenario(depth_m=3.0, descent_m_s=2.0, fingers=2, grasps=1, settle_s=0.3,
                         surface_s=1.2, seed=5)
    return simulate(scen, seed=5, serial="SK-0707", rate_hz=RATE, faults=FAULTS)


def estimate(images: np.ndarray) -> np.ndarray:
    """Row by row (a row's bits never depend on the rows beside it)."""
    flat = images.reshape(images.shape[0], -1).astype(np.float64)
    return np.stack([(flat * _W[k, :flat.shape[1]]).sum(axis=1) for k in range(4)], axis=1)


def pipeline(tmp: Path) -> Pipeline:
    cfg = tmp / "gw.toml"
    cfg.write_text('[[finger]]\nname = "a"\nnode = 0\n[[finger]]\nname = "b"\nnode = 1\n'
                   f"[filter]\nrate_hz = {RATE}\n")
    a = np.random.default_rng(4).normal(size=(7, 7))
    ood = OodCheck(np.full(7, 0.01), (a @ a.T + 7 * np.eye(7)) * 1e4, 20.0)
    drift = DriftCheck(np.linalg.qr(np.random.default_rng(6).normal(size=(7, 2)))[0], 0.004)
    return Pipeline(load_gateway_config(cfg), FingerModel(estimate, ood, drift=drift))


def outputs(tmp: Path, cuts: list[int]) -> tuple[WrenchBatch, dict[str, int], list[int]]:
    pipe = pipeline(tmp)
    out, asm = run(pipe, chunks_of(stream().frames, cuts))
    counters = asm.counters().as_dict()
    counters["unconfigured"] = pipe.unconfigured
    return out, counters, [f.samples for f in pipe.fingers]


@cache
def whole() -> tuple[WrenchBatch, dict[str, int], list[int]]:
    import tempfile

    return outputs(Path(tempfile.mkdtemp()), [])


@st.composite
def cuttings(draw: st.DrawFn) -> list[int]:
    """Cut points: turns of 1..max frames, max itself drawn from 1 to the whole stream."""
    n = len(stream().frames)
    biggest = draw(st.sampled_from([1, 3, 16, 100, 2000, n]))
    seed = draw(st.integers(0, 2**32 - 1))
    sizes = np.random.default_rng(seed).integers(1, biggest + 1, n)
    return np.cumsum(sizes)[np.cumsum(sizes) < n].tolist()


@settings(max_examples=4, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@example(cuts=list(range(1, 20_000_000)))  # one frame a turn (clipped to the stream)
@given(cuts=cuttings())
def test_any_chunking_gives_the_same_bits(tmp_path: Path, cuts: list[int]) -> None:
    n = len(stream().frames)
    cuts = [c for c in cuts if c < n]
    ref, ref_counters, ref_samples = whole()
    out, counters, samples = outputs(tmp_path, cuts)
    assert counters == ref_counters
    assert samples == ref_samples
    got = out.columns()
    assert got.keys() == ref.columns().keys()
    for k, col in ref.columns().items():
        assert np.array_equal(got[k], col, equal_nan=True), k


def test_the_stream_exercises_every_stage() -> None:
    """The stream is worth cutting: contact, faults and transients all occur."""
    from seaskin_gateway.core.flags import BIT
    from seaskin_gateway.core.types import Flag

    ref, counters, _ = whole()
    assert counters["dropped"] > 0 and counters["duplicates"] > 0
    for flag in (Flag.CONTACT, Flag.STALE, Flag.BASELINE_UNSETTLED, Flag.DEPTH_UNKNOWN,
                 Flag.SENSOR_FAULT, Flag.OUT_OF_DISTRIBUTION, Flag.TAXEL_DRIFT,
                 Flag.TAXEL_STUCK):
        assert (ref.flags & BIT[flag]).any(), flag
    assert not (ref.flags & BIT[Flag.TAXEL_DRIFT]).all()
    stuck = (ref.flags & BIT[Flag.TAXEL_STUCK]) != 0
    assert not stuck[ref.node == 1].any() and 0.049 < ref.t[stuck].min() - 1.0 < 0.07
