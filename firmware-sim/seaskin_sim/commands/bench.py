"""Measure the simulator's speed: the BLF writer paths and a full testbed run.

Prints, from one run on this machine: python-can's ``BLFWriter`` fed one
``can.Message`` at a time (the baseline), the same frames through the block writer
(:class:`seaskin_sim.logs.LogSink`), their ratio, and the wall time of a ``--loads``
testbed (default 1000; the target is under 2 minutes).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

NAME = "bench"
HELP = "benchmark the log writers and a full testbed run (figures printed)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=500_000,
                        help="frames for the writer comparison (default 500000)")
    parser.add_argument("--loads", type=int, default=1000,
                        help="testbed loads to time (default 1000; 0 skips)")


def run(args: argparse.Namespace) -> int:
    import can
    from can.io.blf import BLFWriter

    from ..engine import Simulation
    from ..files import run_to_files
    from ..logs import LogSink
    from ..scenarios import build

    sim = Simulation(build("testbed", loads=max(1, args.frames // 7000 + 1)), 500.0)
    block = sim.step(args.frames // 4).frames
    block = block.take(slice(0, args.frames))
    figures: dict[str, float] = {"frames": len(block)}
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline.blf"
        t = time.perf_counter()
        w = BLFWriter(base, compression_level=1, max_container_size=1 << 20)
        for ts, fid, payload in block.iter_frames():
            w.on_message_received(can.Message(timestamp=ts, arbitration_id=fid, data=payload,
                                              is_extended_id=False))
        w.stop()
        figures["per_message_frames_per_s"] = len(block) / (time.perf_counter() - t)
        fast = Path(tmp) / "block.blf"
        t = time.perf_counter()
        sink = LogSink(fast)
        sink.write(block)
        sink.close()
        figures["block_frames_per_s"] = len(block) / (time.perf_counter() - t)
        figures["speedup"] = figures["block_frames_per_s"] / figures["per_message_frames_per_s"]
        same = [(m.timestamp, m.arbitration_id, bytes(m.data)) for m in can.LogReader(fast)]
        ref = [(m.timestamp, m.arbitration_id, bytes(m.data)) for m in can.LogReader(base)]
        figures["identical_on_read_back"] = float(
            len(same) == len(ref) and all(a[1:] == b[1:] and abs(a[0] - b[0]) < 2e-9
                                          for a, b in zip(same, ref, strict=True)))
        if args.loads:
            t = time.perf_counter()
            tb = Simulation(build("testbed", loads=args.loads), 500.0)
            summary = run_to_files(tb, Path(tmp) / "testbed", progress=False)
            figures["testbed_loads"] = args.loads
            figures["testbed_frames"] = summary["frames"]
            figures["testbed_wall_s"] = time.perf_counter() - t
    for key, value in figures.items():
        print(f"{key:>28}: {value:,.3f}" if isinstance(value, float) else f"{key:>28}: {value}")
    print(json.dumps({k: round(v, 3) for k, v in figures.items()}))
    return 0
