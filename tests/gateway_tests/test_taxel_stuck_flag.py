"""taxel_stuck: a taxel that repeats its exact reading (core/stuck.py), unit and end to end.

A live channel's noise is hundreds of ADC counts, so it practically never repeats its
count; a frozen channel (the simulator's ``stuck`` fault) repeats it every sample. The
flag is checked against a row-by-row reference over any cutting of the stream, against
the simulator's faults in process (stuck on a wired channel, on the spare one, a
saturated channel, the frame faults), and through the real path: ``seaskin-sim grip``
with a stuck channel, replayed by ``seaskin-gateway replay``.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import tempfile
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from seaskin_gateway.config_files import load_gateway_config, load_skin
from seaskin_gateway.core.errors import ConfigError
from seaskin_gateway.core.flags import BIT
from seaskin_gateway.core.pipeline import Pipeline, WrenchBatch
from seaskin_gateway.core.stuck import MIN_SAMPLES, StuckTaxels
from seaskin_gateway.core.types import Flag
from support import script

from gateway_tests.dive import grasp_scenario, run, simulate

_B = BIT[Flag.TAXEL_STUCK]
RATE = 500.0


def reference(t: np.ndarray, f: np.ndarray, v: np.ndarray, sat: np.ndarray,
              stuck_s: float, fingers: int) -> np.ndarray:
    """Row by row: the run of identical unsaturated readings each taxel is in."""
    last: list[list[float | None]] = [[None] * v.shape[1] for _ in range(fingers)]
    since = [[0.0] * v.shape[1] for _ in range(fingers)]
    count = [[0] * v.shape[1] for _ in range(fingers)]
    out = []
    for i in range(len(t)):
        k = int(f[i])
        hit = False
        for j in range(v.shape[1]):
            x = float(v[i, j])
            if not sat[i, j] and last[k][j] == x:
                count[k][j] += 1
            else:
                since[k][j], count[k][j] = float(t[i]), 1
            last[k][j] = x
            hit |= t[i] - since[k][j] >= stuck_s - 1e-6 and count[k][j] >= MIN_SAMPLES
        out.append(hit)
    return np.array(out, bool)


@st.composite
def streams(draw: st.DrawFn) -> tuple[np.ndarray, ...]:
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(1, 400))
    rng = np.random.default_rng(seed)
    fingers = 3
    f = rng.integers(0, fingers, n)
    t = np.zeros(n)
    for k in range(fingers):  # each finger's own clock, with gaps now and then
        rows = np.flatnonzero(f == k)
        steps = np.where(rng.random(len(rows)) < 0.05, 0.2, 1 / RATE)
        t[rows] = 10.0 + np.cumsum(steps)
    # readings from few values (repeats), runs held for a while, a saturated one now and then
    v = rng.integers(0, 3, (n, 4)).astype(np.float64) * 0.001
    hold = rng.random(n) < 0.9
    for i in range(1, n):
        if hold[i]:
            prev = np.flatnonzero(f[:i] == f[i])
            if prev.shape[0]:
                v[i, :2] = v[prev[-1], :2]
    sat = rng.random((n, 4)) < 0.01
    cuts = np.sort(rng.integers(0, n + 1, draw(st.integers(0, 20))))
    return t, f, v, sat, cuts


@settings(max_examples=60, deadline=None)
@given(streams(), st.sampled_from([0.004, 0.05, 0.3]))
def test_same_bits_as_row_by_row_over_any_cutting(s: tuple[np.ndarray, ...],
                                                  stuck_s: float) -> None:
    t, f, v, sat, cuts = s
    ref = reference(t, f, v, sat, stuck_s, 3)
    check = StuckTaxels(3, 4, stuck_s)
    bounds = [0, *cuts.tolist(), len(t)]
    got = np.concatenate([check.apply(t[a:b], f[a:b], v[a:b], sat[a:b])
                          for a, b in itertools.pairwise(bounds)])
    assert np.array_equal(got, ref)


def test_set_after_stuck_s_cleared_at_the_first_change() -> None:
    n = 200
    t = np.arange(n) / RATE
    v = np.random.default_rng(1).normal(size=(n, 7))
    v[50:120, 3] = v[50, 3]  # 70 samples the same: from sample 50 + 25 on (0.05 s)
    hit = StuckTaxels(1, 7, 0.05).apply(t, np.zeros(n, np.int64), v, np.zeros((n, 7), bool))
    assert np.flatnonzero(hit).tolist() == list(range(75, 120))


def test_a_lone_repeat_after_a_silence_is_not_stuck() -> None:
    # a sample retransmitted after 0.2 s: the same reading twice, 0.2 s apart
    t = np.array([0.0, 0.002, 0.2, 0.4])
    v = np.array([[1.0], [2.0], [2.0], [3.0]])
    no_sat = np.zeros((4, 1), bool)
    assert not StuckTaxels(1, 1, 0.05).apply(t, np.zeros(4, np.int64), v, no_sat).any()
    v[3] = 2.0  # the third time it is a run: stuck
    assert StuckTaxels(1, 1, 0.05).apply(t, np.zeros(4, np.int64), v, no_sat).tolist() == [
        False, False, False, True]


def test_saturated_samples_never_extend_a_run() -> None:
    n = 100
    t = np.arange(n) / RATE
    v = np.full((n, 2), 0.5)
    v[:, 1] = np.arange(n)
    sat = np.zeros((n, 2), bool)
    sat[:, 0] = True
    assert not StuckTaxels(1, 2, 0.05).apply(t, np.zeros(n, np.int64), v, sat).any()


def test_the_flag_is_bit_10_after_the_others() -> None:
    from seaskin_gateway.core.flags import ORDER

    assert ORDER[-1] is Flag.TAXEL_STUCK and _B == 1 << 10
    assert BIT[Flag.TAXEL_DRIFT] == 1 << 9 and BIT[Flag.NO_MODEL] == 1 << 8


def test_the_mavlink_enum_lists_every_flag_by_its_bit() -> None:
    import xml.etree.ElementTree as ET

    from seaskin_gateway.mavlink.dialect import xml_path

    enum = ET.parse(xml_path()).getroot().find("enums/enum[@name='SEASKIN_WRENCH_FLAG']")
    assert enum is not None
    got = {e.get("name"): int(e.get("value", "0")) for e in enum.findall("entry")}
    assert got == {f"SEASKIN_WRENCH_FLAG_{f.name}": BIT[f] for f in Flag}


@pytest.mark.parametrize("value", ["0", "-0.1", '"long"'])
def test_stuck_s_must_be_positive(tmp_path: Path, value: str) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(f'[[finger]]\nname = "a"\nnode = 0\n[flags]\nstuck_s = {value}\n')
    with pytest.raises(ConfigError) as e:
        load_gateway_config(p)
    assert str(p) in str(e.value) and "flags.stuck_s" in str(e.value)


# -- the simulator's faults, in process -------------------------------------------------
def _pipe(tmp: Path) -> Pipeline:
    cfg = tmp / "gw.toml"
    cfg.write_text('[[finger]]\nname = "a"\nnode = 0\n')
    return Pipeline(load_gateway_config(cfg), lambda im: np.zeros((im.shape[0], 4)))


@cache
def grip_with(*faults: str) -> tuple[WrenchBatch, dict[str, int]]:
    scen = grasp_scenario(grasps=2, rest_s=1.0, seed=11)
    d = simulate(scen, seed=11, rate_hz=RATE, faults=faults)
    out, asm = run(_pipe(Path(tempfile.mkdtemp())), [d.frames])
    return out, asm.counters().as_dict()


def test_a_stuck_wired_channel_is_flagged_from_stuck_s_on_until_it_moves() -> None:
    out = grip_with("stuck:node=0,channel=4,start=2.0,duration=3.0")[0]
    stuck = (out.flags & _B) != 0
    inside = (out.t >= 2.0) & (out.t < 5.0)
    assert not stuck[~inside].any()
    first = out.t[stuck].min()
    assert 2.0 + 0.05 - 1e-6 <= first < 2.0 + 0.05 + 2.5 / RATE
    assert stuck[inside & (out.t >= first)].all()


def test_the_spare_channel_and_a_saturated_one_are_not_stuck() -> None:
    spare = [c for c in range(8) if c not in load_skin().channels]
    assert spare
    out = grip_with(f"stuck:node=0,channel={spare[0]},start=1.0")[0]
    assert not (out.flags & _B).any()
    out = grip_with("saturate:node=0,channel=2,start=2.0,duration=1.0")[0]
    sat = (out.flags & BIT[Flag.SATURATED]) != 0
    assert sat.sum() > 400 and not (out.flags & _B).any()


@pytest.mark.parametrize("fault, shows", [
    ("drop:p=0.05", "dropped"), ("duplicate:p=0.05", "duplicates"),
    ("reorder:p=0.05", None),  # frames swapped within the window: the same samples
    ("delay:p=0.05,ms=8", "late"),  # samples completed out of time order, some dropped
    ("silence:start=2.0,duration=0.5", "silence")])
def test_frame_faults_never_set_it(fault: str, shows: str | None) -> None:
    """The assembler drops an incomplete sample (it never holds a channel's last value):
    a drop is a gap between live readings; duplicates are ignored, reorders are
    other live readings."""
    out, counters = grip_with(fault)
    clean, _ = grip_with()
    if shows == "silence":
        assert len(out) <= len(clean) - 0.5 * RATE
    elif shows is not None:
        assert counters[shows] > 0
    assert len(out) > 2000 and not (out.flags & _B).any()
    # no emitted sample is a copy of the one before it (no held values)
    ch = list(load_skin().channels)
    assert not (np.diff(out.raw_v[:, ch], axis=0) == 0).all(axis=1).any()


# -- the real path: seaskin-sim grip, seaskin-gateway replay ---------------------------
def test_replay_flags_a_stuck_taxel_of_a_simulated_grip_run(tmp_path: Path) -> None:
    """Channel 6 (the distal shear taxel D, which reads ~0 unless fy is loaded: the OOD
    score found it on 76 % of held-out rows) stuck from 3 s on node 0 of a two-finger
    grip run: at least 90 % of its samples after the start flagged, none elsewhere."""
    sim = tmp_path / "grip"
    subprocess.run([script("seaskin-sim"), "grip", "--out", str(sim), "--fingers", "2",
                    "--grasps", "1", "--seed", "3", "--no-progress",
                    "--fault", "stuck:node=0,channel=6,start=3"],
                   check=True, capture_output=True, timeout=300)
    out = tmp_path / "out.jsonl"
    proc = subprocess.run([script("seaskin-gateway"), "replay", str(sim / "taxels.blf"),
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    t = np.array([r["t"] for r in rows])
    node = np.array([r["node"] for r in rows])
    stuck = np.array(["taxel_stuck" in r["flags"] for r in rows])
    faulted = (node == 0) & (t >= 3.0)
    assert faulted.sum() > 1000
    assert stuck[faulted].mean() >= 0.9
    assert not stuck[~faulted].any()
    assert t[stuck].min() - 3.0 < 0.06
