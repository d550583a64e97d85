"""Every fault: reproducible from its seed, and its counters match what it did."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from seaskin_gateway.core.icd import load_icd
from seaskin_gateway.core.types import SkinError
from seaskin_sim.engine import Simulation
from seaskin_sim.faults import FaultError, FaultSet
from seaskin_sim.mcu.frames import FrameBlock
from seaskin_sim.scenarios import build

ICD = load_icd()
TAXEL_IDS = np.fromiter(ICD.taxel, np.int64)


def run(specs: list[str], seed: int = 0, scenario: str = "idle", seconds: float = 3.0,
        nodes: int = 1) -> tuple[FrameBlock, Simulation]:
    sc = build(scenario, nodes=nodes, duration=seconds, seed=1)
    sim = Simulation(sc, 500.0, seed=1, faults=FaultSet(specs, seed))
    blocks = []
    while not sim.done:
        blocks.append(sim.step(200).frames)  # small chunks, as a stream would
    return FrameBlock.concat(blocks), sim


def counts(sim: Simulation, i: int = 0) -> dict[str, int]:
    return sim.faults.summary()["faults"][i]["counts"]


CLEAN, _ = run([])
N_TAXEL = int(np.isin(CLEAN.ids, TAXEL_IDS).sum())


def _frames(block: FrameBlock) -> Counter[tuple[float, int, bytes]]:
    return Counter(zip(block.ts.tolist(), block.ids.tolist(),
                       (bytes(d) for d in block.data.tolist()), strict=True))


def test_drop_is_seeded_and_counted() -> None:
    a, sa = run(["drop:p=0.05"], seed=4)
    b, _ = run(["drop:p=0.05"], seed=4)
    c, sc = run(["drop:p=0.05"], seed=5)
    assert np.array_equal(a.ts, b.ts) and np.array_equal(a.data, b.data)
    clean = _frames(CLEAN)
    gone_a, gone_c = clean - _frames(a), clean - _frames(c)
    assert not _frames(a) - clean and not _frames(c) - clean  # dropping adds nothing
    assert gone_a != gone_c  # another seed drops other frames
    assert all(fid in ICD.taxel for _, fid, _ in gone_a)  # only TAXEL frames are dropped
    dropped = counts(sa)["dropped"]
    assert 0.03 * N_TAXEL < dropped < 0.07 * N_TAXEL
    assert len(CLEAN) - len(a) == dropped == gone_a.total()
    assert counts(sc)["dropped"] == gone_c.total()


def test_duplicate_reorder_delay_wrong_dlc() -> None:
    dup, s = run(["duplicate:every=50"])
    assert len(dup) - len(CLEAN) == counts(s)["duplicated"] == N_TAXEL // 50
    reo, s = run(["reorder:p=0.02"])
    assert len(reo) == len(CLEAN) and counts(s)["reordered"] > 0
    assert sorted(map(tuple, reo.data.tolist())) == sorted(map(tuple, CLEAN.data.tolist()))
    moved = sum(1 for x, y in zip(reo.ids.tolist(), CLEAN.ids.tolist(), strict=True) if x != y)
    assert moved == 2 * counts(s)["reordered"]
    late, s = run(["delay:every=100,ms=7"])
    assert len(late) == len(CLEAN) and counts(s)["delayed"] == N_TAXEL // 100
    assert np.all(np.diff(late.ts) >= 0)  # delivered in bus-time order, later
    assert not np.array_equal(late.ids, CLEAN.ids)
    bad, s = run(["wrong-dlc:every=10,dlc=5"])
    assert int((bad.dlc == 5).sum()) == counts(s)["wrong_dlc"] == N_TAXEL // 10


def test_unknown_ids_and_silence() -> None:
    unk, s = run(["unknown-id:rate=20"])
    extra = unk.ids[[ICD.kind(int(i)) is None for i in unk.ids]]
    assert len(extra) == counts(s)["injected"] == 60
    quiet, s = run(["silence:start=1,duration=0.5"])
    assert not np.any((quiet.ts >= 1.0) & (quiet.ts < 1.5))
    assert counts(s)["silenced"] == int(((CLEAN.ts >= 1.0) & (CLEAN.ts < 1.5)).sum())


def _channel(block: FrameBlock, ch: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    fid = ICD.taxel_id[(0, ch // 2)]
    rows = np.flatnonzero(block.ids == fid)
    frames = [ICD.decode_taxel(fid, block.payload(int(i))) for i in rows]
    return (block.ts[rows], np.array([f.counts[ch % 2] for f in frames]),
            np.array([f.saturated[ch % 2] for f in frames]))


def test_stuck_and_saturated_channels() -> None:
    st, s = run(["stuck:channel=3,start=1,duration=1"])
    t, v, _ = _channel(st, 3)
    window = (t >= 1.0) & (t < 2.0)
    assert len(set(v[window].tolist())) == 1 and len(set(v[~window].tolist())) > 10
    assert counts(s)["samples"] == int(window.sum())
    sat, s = run(["saturate:channel=5,start=0.5,duration=1,sign=-1"])
    t, v, flag = _channel(sat, 5)
    window = (t >= 0.5) & (t < 1.5)
    assert np.all(v[window] == -(2**23)) and np.all(flag[window]) and not flag[~window].any()


def test_status_and_depth_faults() -> None:
    blk, s = run(["adc-fault:start=1,duration=1.2", "brown-out:start=2.2", "depth-fault"])
    errors = [ICD.decode_status(int(i), blk.payload(k)).errors
              for k, i in enumerate(blk.ids) if ICD.kind(int(i)) == "status"]
    # status frames at 0.5, 1.5, 2.5 s
    assert errors == [SkinError.NONE, SkinError.ADC_FAULT, SkinError.BROWN_OUT]
    depth = [ICD.decode_depth(int(i), blk.payload(k))
             for k, i in enumerate(blk.ids) if ICD.kind(int(i)) == "depth"]
    assert all(d.sensor_fault and d.pressure_pa == 0 for d in depth)
    assert counts(s, 2)["depth_frames"] == len(depth) == 60


def test_overload_is_a_physical_load() -> None:
    sc = build("idle", nodes=2, duration=4.0)
    sim = Simulation(sc, 500.0, seed=1,
                     faults=FaultSet(["overload:start=1,duration=1.5,fz=40,node=0"], 0))
    ref = []
    frames = []
    while not sim.done:
        ch = sim.step(500)
        ref.append(ch.reference)
        frames.append(ch.frames)
    r = np.concatenate(ref, axis=1)
    t = np.arange(r.shape[1]) / 500.0
    held = (t > 1.2) & (t < 2.3)
    assert np.allclose(r[0, held, 2], 40.0, atol=0.02)  # the reference F/T sees it
    assert np.allclose(r[1, :, 2], 0.0, atol=0.02)  # the other finger does not
    block = FrameBlock.concat(frames)
    tt, v, flag = _channel(block, 0)  # N1 of node 0
    assert v[(tt > 1.3) & (tt < 2.3)].mean() > v[tt < 0.9].mean() + 3e6  # > 0.4 V
    assert np.any(flag)  # pushed to full scale at 40 N


def test_bad_specs_are_one_line_errors() -> None:
    for spec, words in (("nosuch", "unknown fault"), ("drop:p=2", "p must be"),
                        ("drop:q=1", "takes no"), ("stuck", "needs channel"),
                        ("drop:p", "not key=value"), ("delay:ms=abc", "not a number")):
        with pytest.raises(FaultError, match=words):
            FaultSet([spec])
