"""Adaptive coalescing (seaskin_gateway.coalesce): the policy's decisions, and the
Coalescer applying them to a real python-can ``virtual`` bus on a clock the test owns
(its sleeps advance the clock and let the frames that would arrive meanwhile in)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import can
import pytest
from hypothesis import given
from hypothesis import strategies as st
from seaskin_gateway.coalesce import (
    FRAME_S,
    GAIN,
    MIN_WAIT_S,
    Coalescer,
    coalesce_wait,
    missing_parts,
)
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.errors import ConfigError
from seaskin_gateway.core.icd import load_icd
from seaskin_gateway.intake import open_intake

BUDGET = 0.004
ICD = load_icd()


# ------------------------------------------------------------------------ the policy


def test_keeping_up_with_a_whole_sample_takes_the_turn_now() -> None:
    assert coalesce_wait(held_age_s=0.0, missing_frames=0, backlog=False,
                         last_cost_s=0.003, budget_s=BUDGET) == 0.0


def test_a_sample_short_of_parts_waits_for_them() -> None:
    assert coalesce_wait(held_age_s=0.0, missing_frames=3, backlog=False,
                         last_cost_s=0.0, budget_s=BUDGET) == pytest.approx(3 * FRAME_S)


def test_busy_gathers_gain_times_the_last_turns_cost() -> None:
    # until the oldest held frame is GAIN × the cost old
    assert coalesce_wait(held_age_s=0.0001, missing_frames=0, backlog=True,
                         last_cost_s=0.0005, budget_s=BUDGET) == pytest.approx(
                             GAIN * 0.0005 - 0.0001)
    assert coalesce_wait(held_age_s=GAIN * 0.0005, missing_frames=0, backlog=True,
                         last_cost_s=0.0005, budget_s=BUDGET) == 0.0
    # a cheap turn under backlog, a sample short of parts: the longer of the two
    assert coalesce_wait(held_age_s=0.0, missing_frames=2, backlog=True,
                         last_cost_s=1e-5, budget_s=BUDGET) == pytest.approx(2 * FRAME_S)


def test_the_budget_caps_every_wait() -> None:
    assert coalesce_wait(held_age_s=0.003, missing_frames=0, backlog=True,
                         last_cost_s=0.002, budget_s=BUDGET) == pytest.approx(0.001)
    assert coalesce_wait(held_age_s=0.004, missing_frames=3, backlog=True,
                         last_cost_s=0.002, budget_s=BUDGET) == 0.0
    # max_coalesce_ms = 0: coalescing off
    assert coalesce_wait(held_age_s=0.0, missing_frames=3, backlog=True,
                         last_cost_s=0.002, budget_s=0.0) == 0.0


@given(age=st.floats(0, 0.1), missing=st.integers(0, 64), backlog=st.booleans(),
       cost=st.floats(0, 1.0), budget=st.floats(0, 0.1))
def test_a_wait_never_takes_a_frame_past_the_budget(age: float, missing: int, backlog: bool,
                                                     cost: float, budget: float) -> None:
    wait = coalesce_wait(held_age_s=age, missing_frames=missing, backlog=backlog,
                         last_cost_s=cost, budget_s=budget)
    assert 0.0 <= wait <= max(0.0, budget - age)
    assert wait == 0.0 or wait >= MIN_WAIT_S  # no wake for less
    if missing and budget - age >= FRAME_S:  # parts still to come, time to wait for them
        assert wait >= FRAME_S


def test_missing_parts_follows_the_icd() -> None:
    miss = missing_parts(ICD.taxel, lambda f: f)
    for (node, part), fid in ICD.taxel_id.items():
        assert miss([fid]) == 3 - part, (node, part)
    assert miss([0x7FF]) == 0  # not a TAXEL frame


# ------------------------------------------------------------- the Coalescer, real bus


class World:
    """A virtual bus with a clock the test owns. ``arrivals``: (time, frames) the sender
    puts on the bus once the clock passes that time (the Coalescer's sleeps move it)."""

    def __init__(self, channel: str) -> None:
        self.rx = can.Bus(interface="virtual", channel=channel)
        self.tx = can.Bus(interface="virtual", channel=channel)
        self.now = 100.0
        self.arrivals: list[tuple[float, list[tuple[int, bytes]]]] = []
        self.sleeps: list[float] = []

    def clock(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.advance(s)

    def advance(self, s: float) -> None:
        self.now += s
        due = [a for a in self.arrivals if a[0] <= self.now]
        self.arrivals = [a for a in self.arrivals if a[0] > self.now]
        for _, frames in due:
            self.send(frames)

    def drain(self, inner: Callable[..., list[object]], timeout: float,
              max_frames: int) -> list[object]:
        """``inner`` (the intake's drain) with its blocking wait on this clock: to the
        next arrival, if one comes within ``timeout``."""
        got = inner(timeout=0.0, max_frames=max_frames)
        if got or timeout == 0.0:
            return got
        due = [a[0] for a in self.arrivals if a[0] <= self.now + timeout]
        self.advance(min(due) - self.now if due else timeout)
        return inner(timeout=0.0, max_frames=max_frames)

    def send(self, frames: list[tuple[int, bytes]]) -> None:
        for fid, data in frames:
            self.tx.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    def coalescer(self, budget: float = BUDGET) -> Coalescer:
        raw = open_intake(self.rx).drain_raw

        def drain(timeout: float, max_frames: int) -> list[object]:
            return self.drain(raw, timeout, max_frames)

        return Coalescer(drain, budget, missing_parts(ICD.taxel, lambda f: f[1]),
                         sleep=self.sleep, clock=self.clock)


@pytest.fixture
def world(request: pytest.FixtureRequest) -> Iterator[World]:
    w = World(f"coalesce-{request.node.name}")
    yield w
    w.rx.shutdown()
    w.tx.shutdown()


def sample(node: int, seq: int) -> list[tuple[int, bytes]]:
    return ICD.encode_sample(node, seq, list(range(8)))


def ids(frames: list[tuple[float, int, int, bytes]]) -> list[int]:
    return [f[1] for f in frames]


def test_light_load_takes_one_turn_per_sample_not_per_frame(world: World) -> None:
    """A sample's first frame is readable; its other three come within 3 frame times."""
    c = world.coalescer()
    for seq in range(5):  # a sample every 10 ms
        frames = sample(0, seq)
        t = world.now + 0.01 * (seq + 1)
        world.arrivals += [(t, frames[:1]), (t + 2.5 * FRAME_S, frames[1:])]
    turns = []
    for _ in range(5):
        turns.append(c.take(0.02))
        c.done(0.0005)
        world.advance(0.0005)  # the turn's cost
    assert [ids(t) for t in turns] == [[fid for fid, _ in sample(0, s)] for s in range(5)]
    assert world.sleeps == []  # waited in the read: back as soon as the parts came
    assert c.delay_s == pytest.approx(2.5 * FRAME_S) and not c.busy


def test_parts_trickling_in_one_by_one_still_make_one_turn(world: World) -> None:
    c = world.coalescer()
    frames = sample(2, 0)
    world.arrivals = [(world.now + 0.001 + k * FRAME_S, frames[k:k + 1]) for k in range(4)]
    assert ids(c.take(0.02)) == [fid for fid, _ in frames]
    assert c.delay_s == pytest.approx(3 * FRAME_S)


def test_busy_gathers_then_stops_at_the_budget(world: World) -> None:
    """Frames keep coming while the last turn (2 ms) ran: gather up to the budget."""
    c = world.coalescer()
    world.arrivals = [(world.now + 0.001, sample(0, 0))]
    assert len(c.take(0.02)) == 4  # idle: a whole sample, at once
    assert world.sleeps == []
    c.done(0.002)
    world.advance(0.002)  # the turn ran 2 ms; a sample arrived meanwhile, more follow
    world.send(sample(0, 1))
    world.arrivals = [(world.now + (k + 0.5) * 0.0005, sample(0, 2 + k)) for k in range(20)]
    turn = c.take(0.0)
    # held since the last read (2 ms ago): only 2 ms of the 4 ms budget are left
    assert world.sleeps == pytest.approx([BUDGET - 0.002])  # one wake
    assert c.busy and c.delay_s == pytest.approx(BUDGET - 0.002)
    assert len(turn) == 4 * (1 + 4)  # sample 1, and the 4 that came in the 2 ms


def test_an_unfinished_sample_is_held_no_longer_than_the_budget(world: World) -> None:
    c = world.coalescer()
    world.arrivals = [(world.now + 0.001, sample(1, 0)[:2])]  # its last two never come
    turn = c.take(0.02)
    assert len(turn) == 2
    assert c.delay_s == pytest.approx(BUDGET) and world.sleeps == []


def test_the_floor_coalesces_with_the_gateways_cost_and_backlog(world: World) -> None:
    """Hints: a turn that found nothing waiting still gathers as the busy gateway did."""
    raw = open_intake(world.rx).drain_raw
    c = Coalescer(lambda timeout, max_frames: world.drain(raw, timeout, max_frames), BUDGET,
                  missing_parts(ICD.taxel, lambda f: f[1]), cost_hint=0.0005, busy_hint=True,
                  sleep=world.sleep, clock=world.clock)
    world.arrivals = [(world.now + 0.001 + k * 0.0005, sample(0, k)) for k in range(10)]
    turn = c.take(0.02)
    assert world.sleeps == pytest.approx([GAIN * 0.0005]) and c.busy
    assert len(turn) == 4 * 5  # the first sample, and 4 more in the 2 ms gathered


def test_no_budget_no_coalescing(world: World) -> None:
    c = world.coalescer(budget=0.0)
    world.arrivals = [(world.now + 0.001, sample(0, 0)[:1])]
    assert len(c.take(0.02)) == 1 and world.sleeps == []


def test_idle_returns_nothing_after_the_timeout(world: World) -> None:
    c = world.coalescer()
    t0 = world.now
    assert c.take(0.01) == [] and world.now == pytest.approx(t0 + 0.01)


# ------------------------------------------------------------------------ config


def _config(tmp_path: Path, bus: str) -> Callable[[], object]:
    f = tmp_path / "gw.toml"
    f.write_text(f'[bus]\n{bus}\n[[finger]]\nname = "a"\nnode = 0\n')
    return lambda: load_gateway_config(f)


def test_max_coalesce_ms_is_read_and_batch_s_names_its_successor(tmp_path: Path) -> None:
    assert load_gateway_config().bus.max_coalesce_ms == 4.0
    cfg = _config(tmp_path, "max_coalesce_ms = 1.5")()
    assert cfg.bus.max_coalesce_ms == 1.5  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match=r"bus\.batch_s.*max_coalesce_ms"):
        _config(tmp_path, "batch_s = 0.004")()
    with pytest.raises(ConfigError, match=r"bus\.max_coalesce_ms"):
        _config(tmp_path, "max_coalesce_ms = -1")()


def test_the_floor_infers_an_image_for_every_sample_a_turn_completes() -> None:
    """The floor's count of a turn's samples: a node's last TAXEL part, once a node."""
    from seaskin_gateway.bench.floor import sample_ends

    ends = sample_ends(ICD.taxel)
    nodes = {node for node, _ in ICD.taxel.values()}
    assert sorted(ends.values()) == sorted(nodes)
    frames = sample(0, 0) + sample(1, 0) + sample(0, 1)[:3]  # 2 whole samples, 1 unfinished
    assert sum(1 for fid, _ in frames if fid in ends) == 2
