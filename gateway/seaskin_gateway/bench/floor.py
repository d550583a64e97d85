"""The live bench's floor, a process of its own (as the gateway is, pinned the same way).

``python -m seaskin_gateway.bench.floor --interface remote --channel ws://… --fingers 2
--model DIR --budget-ms 4 --cost-hint-s 0.0015 --busy-hint 1 --out turns.npz`` reads the
bus through the gateway's intake and :class:`~..coalesce.Coalescer` (deciding with the
gateway's turn cost and backlog) and runs one inference of every finger's image a turn,
nothing else; prints ``floor: ready``; on SIGTERM it writes each turn's end
(``time.monotonic()``, the system-wide clock) and frame count to ``--out``.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    import can

    from ..coalesce import Coalescer, missing_parts
    from ..config_files import load_skin
    from ..core.icd import load_icd
    from ..intake import open_intake
    from ..onnx_session import open_estimator

    p = argparse.ArgumentParser(prog="seaskin_gateway.bench.floor")
    p.add_argument("--interface", required=True)
    p.add_argument("--channel", required=True)
    p.add_argument("--fingers", type=int, required=True)
    p.add_argument("--model", type=Path, required=True)
    p.add_argument("--budget-ms", type=float, required=True)
    p.add_argument("--cost-hint-s", type=float, required=True)
    p.add_argument("--busy-hint", type=int, choices=(0, 1), required=True)
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    est = open_estimator(a.model, [load_skin()])
    images = np.zeros((a.fingers, *[int(d or 1) for d in est.card.input_shape[1:]]),
                      np.float32)
    bus = can.Bus(interface=a.interface, channel=a.channel)
    intake = open_intake(bus)
    coalescer = Coalescer(intake.drain_raw, a.budget_ms / 1000,
                          missing_parts(load_icd().taxel, lambda f: f[1]),
                          cost_hint=a.cost_hint_s, busy_hint=bool(a.busy_hint))
    ends: list[float] = []
    sizes: list[int] = []
    print("floor: ready", flush=True)
    try:
        while not stop.is_set():
            frames = coalescer.take(0.1)
            if frames:
                t0 = time.perf_counter()
                est.run(images)
                coalescer.done(time.perf_counter() - t0)
                ends.append(time.monotonic())
                sizes.append(len(frames))
    finally:
        intake.close()
        bus.shutdown()
        np.savez(a.out, end=np.asarray(ends), frames=np.asarray(sizes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
