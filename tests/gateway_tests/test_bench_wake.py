"""The bench's wake figures: the gateway's own turn measured both ways in-process, and one
wake hop between two processes."""

from __future__ import annotations

import math
from pathlib import Path

from seaskin_gateway.bench.wake import measure_hop, measure_wake
from seaskin_gateway.config_files import load_gateway_config

from .gwkit import tiny_model


def test_measure_wake_times_the_gateways_turn(tmp_path: Path) -> None:
    model = tiny_model(tmp_path / "model")
    cfg_file = tmp_path / "gw.toml"
    cfg_file.write_text('[[finger]]\nname = "a"\nnode = 0\n[[finger]]\nname = "b"\nnode = 1\n'
                        f'[model]\npath = "{model}"\n')
    w = measure_wake(load_gateway_config(cfg_file), turns=40, idle_s=0.0005)
    figures = (w.turn_back_to_back_us, w.turn_after_idle_us, w.fixed_back_to_back_us,
               w.fixed_after_idle_us)
    assert all(math.isfinite(x) and x > 0 for x in figures), figures
    assert w.idle_s == 0.0005


def test_measure_hop_times_every_byte_through_a_second_process() -> None:
    hop = measure_hop(n=60, period_s=0.0005)
    assert hop.n == 60
    assert 0 < hop.p50_us <= hop.p99_us <= hop.max_us < 5e6
