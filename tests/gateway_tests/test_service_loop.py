"""The live loop's turns on a real python-can bus (``virtual``), coalescing adaptively: it
takes at most a turn per sample (never one per frame), loses no frame, reports its turns
in its health, and does not spin once frames stop; with and without a sink that wants
the frames (then the loop reads python-can Messages, otherwise raw frame tuples)."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import can
import pytest
from seaskin_gateway import intake as intake_mod
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.icd import load_icd
from seaskin_gateway.engine import build_engine
from seaskin_gateway.service import GatewayService
from seaskin_gateway.sinks.base import Sink

from .gwkit import tiny_model

PERIODS = 150
PERIOD_S = 0.002


class _Turns(Sink):
    """Counts the turns that published (one ``on_wrenches`` each), the frames it was
    given (``wants_frames``: python-can Messages, else none) and sets ``done`` once every
    sample was published."""

    name = "turns"

    def __init__(self, expect: int, wants_frames: bool) -> None:
        self.wants_frames = wants_frames
        self.turns = 0
        self.frames = 0
        self.samples = 0
        self.expect = expect
        self.done = threading.Event()
        self.turn_figures: list[dict[str, float]] = []  # the health's, per period

    def on_health(self, health: Any) -> None:
        if health["turns"]:
            self.turn_figures.append(health["turns"])

    def on_frames(self, msgs: Any) -> None:
        assert all(isinstance(m, can.Message) for m in msgs)
        self.frames += len(msgs)

    def on_wrenches(self, batch: Any) -> None:
        self.turns += 1
        self.samples += len(batch)
        if self.samples >= self.expect:
            self.done.set()


def _run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, max_coalesce_ms: float,
         wants_frames: bool) -> tuple[_Turns, GatewayService, int]:
    """Stream PERIODS × 2 samples, 2 ms apart, into a running service; its turns, the
    service, and the intake calls it made in 0.2 s of silence afterwards."""
    model = tmp_path / "model"
    if not model.exists():
        tiny_model(model)
    cfg_file = tmp_path / "gw.toml"
    cfg_file.write_text(f'[[finger]]\nname = "a"\nnode = 0\n[[finger]]\nname = "b"\n'
                        f'node = 1\n[bus]\nmax_coalesce_ms = {max_coalesce_ms}\n'
                        f'[model]\npath = "{model}"\n')
    eng = build_engine(load_gateway_config(cfg_file))
    icd = load_icd()
    channel = f"loop{max_coalesce_ms}-{id(tmp_path)}"
    rx = can.Bus(interface="virtual", channel=channel)
    tx = can.Bus(interface="virtual", channel=channel)
    sink = _Turns(2 * PERIODS, wants_frames)
    svc = GatewayService(eng, rx, [sink])
    drains = [0]
    real_open = intake_mod.open_intake

    def counting_open(bus: Any, kind: Any = "auto") -> Any:
        inner = real_open(bus, kind)

        class Counting:
            name = inner.name

            def drain(self, timeout: Any = 0.02, max_frames: int = 2048) -> Any:
                drains[0] += 1
                return inner.drain(timeout, max_frames)

            def drain_raw(self, timeout: Any = 0.02, max_frames: int = 2048) -> Any:
                drains[0] += 1
                return inner.drain_raw(timeout, max_frames)

            def close(self) -> None:
                inner.close()

        return Counting()

    monkeypatch.setattr(intake_mod, "open_intake", counting_open)
    stop = threading.Event()
    loop = threading.Thread(target=svc.run, args=(stop,), daemon=True)
    loop.start()
    try:
        for i in range(PERIODS):
            for node in (0, 1):
                for fid, data in icd.encode_sample(node, i % 256, list(range(8))):
                    tx.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False,
                                        timestamp=time.time()))
            time.sleep(PERIOD_S)  # the sender's pace (the stimulus, not a wait)
        assert sink.done.wait(10), f"{sink.samples} of {2 * PERIODS} samples published"
        before = drains[0]
        time.sleep(0.2)  # silence: what the loop does with nothing to read
        idle_drains = drains[0] - before
    finally:
        stop.set()
        loop.join(5)
        rx.shutdown()
        tx.shutdown()
    assert sink.frames == (8 * PERIODS if wants_frames else 0)
    counters = svc.counters()
    assert counters["frames"] == 8 * PERIODS and counters["samples"] == 2 * PERIODS
    assert counters["dropped"] == 0
    return sink, svc, idle_drains


@pytest.mark.parametrize("wants_frames", [False, True], ids=["raw-frames", "messages"])
def test_turns_take_every_frame_and_at_most_one_turn_per_sample(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, wants_frames: bool) -> None:
    sink, svc, idle = _run(tmp_path, monkeypatch, 4.0, wants_frames)
    # every frame of a sample goes into one turn: never a turn per frame
    assert sink.turns <= 2 * PERIODS, sink.turns
    # silence: a blocking wait per 20 ms (two intake calls), not a spin
    assert idle <= 2 * 0.2 / 0.02 + 6, idle
    sink.on_health(svc.health())  # the last period's
    # the health counts every turn (those that published, and those that completed none)
    assert sum(t["n"] for t in sink.turn_figures) >= sink.turns
    for t in sink.turn_figures:
        assert 1 <= t["frames_p50"] <= t["frames_p99"]
        assert 0 <= t["coalesce_ms_p50"] <= t["coalesce_ms_p99"] <= t["coalesce_ms_max"]
        assert 0 < t["cost_ms_p50"] <= t["cost_ms_p99"]
