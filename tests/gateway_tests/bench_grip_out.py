"""What publishing the grip costs the gateway per turn: a benchmark that prints figures
(not a test). ``python tests/gateway_tests/bench_grip_out.py`` (PYTHONPATH as in
COMMON.md, plus tests/).

A real gateway run of two fingers' grasps (``gripkit``) gives the batches; the real
``ZenohSink`` (a client of a real router, one subscriber of ``seaskin/**`` attached so
every put goes out) publishes live-turn-sized slices of them with ``[zenoh]
publish_grip`` off and on: CPU per ``on_wrenches`` call, best of 5 rounds × 300 calls,
on one core. Beside it the formatter alone (``GripFormatter.rows``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.engine import build_engine
from seaskin_gateway.service import GatewayService
from seaskin_gateway.sinks.records import GripFormatter
from seaskin_gateway.sinks.zenoh_sink import ZenohSink
from seaskin_gateway.zenoh_conf import client_settings
from support import free_port, script, stop_process, wait_port

from gateway_tests.gripkit import config_text, grasp_frames, slip_model
from gateway_tests.test_grip_out import Keep

TURNS = (2, 8, 24, 72)


def best_cpu_us(fn, calls: int = 300, rounds: int = 5) -> float:
    best = float("inf")
    for _ in range(rounds):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - t0) / calls)
    return best * 1e6


def main() -> None:
    os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
    tmp = Path(tempfile.mkdtemp())
    port = free_port()
    router = subprocess.Popen([script("seaskin-gateway"), "router", "--listen",
                               f"tcp/127.0.0.1:{port}"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        wait_port(port, router)
        endpoint = f"tcp/127.0.0.1:{port}"
        model = slip_model(tmp / "model")
        keep = Keep()
        sinks = {}
        for grip in (False, True):
            (tmp / f"gw{grip}.toml").write_text(
                config_text(model, vehicle=f"bench{int(grip)}", fingers=("f0", "f1")) +
                f'[zenoh]\nconnect = ["{endpoint}"]\npublish_grip = {str(grip).lower()}\n'
                "[mavlink]\nenabled = false\n")
            cfg = load_gateway_config(tmp / f"gw{grip}.toml")
            sinks[grip] = ZenohSink(cfg, lambda r: {})
        service = GatewayService(build_engine(cfg), None, [keep])
        service.process_raw(grasp_frames(nodes=(0, 1), n=1000))
        batch = WrenchBatch.concat(keep.batches).select(np.arange(1200, 1800))  # grasping
        sub_session = client_settings([endpoint]).open()
        got = [0]
        sub = sub_session.declare_subscriber("seaskin/**", lambda s: got.__setitem__(0, got[0] + 1))
        fmt = GripFormatter("bench1", {0: "f0", 1: "f1"}, [0, 1])
        print("grip publishing: CPU of ZenohSink.on_wrenches (wrench + taxels [+ grip]) per "
              "live turn, a real router and subscriber; best of 5 × 300, one core")
        print(f"  {'samples a turn':>16} {'grip off':>10} {'grip on':>10} {'added':>9} "
              f"{'per sample':>11} {'formatter alone':>16}")
        for n in TURNS:
            part = batch.select(np.arange(n))
            off = best_cpu_us(lambda p=part: sinks[False].on_wrenches(p))
            on = best_cpu_us(lambda p=part: (sinks[True].on_grip((), [0.8, 0.8]),
                                             sinks[True].on_wrenches(p)))
            alone = best_cpu_us(lambda p=part: fmt.rows(p, (), [0.8, 0.8]))
            print(f"  {n:>16} {off:>8.0f} µs {on:>8.0f} µs {on - off:>7.0f} µs "
                  f"{(on - off) / n:>8.1f} µs {alone / n:>13.1f} µs/sample")
        sub.undeclare()
        sub_session.close()
        for s in sinks.values():
            s.close()
    finally:
        stop_process(router)


if __name__ == "__main__":
    main()
