"""A paced sender of synthetic skin frames for the live benchmark (its own process).

``python -m seaskin_gateway.bench.pacer --channel ws://… --nodes 2 --rate 1000
--seconds 10 --out sends.npz`` pre-encodes every frame, prints ``pacer: streaming`` and
sends each sample's four TAXEL frames per node at its due time; it records, per sample,
the wall-clock time its last frame left (``time.time()`` after ``bus.send``) and writes
them (node, seq, t_last) to ``--out`` at the end.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    import can

    from ..core.icd import load_icd

    p = argparse.ArgumentParser(prog="seaskin_gateway.bench.pacer")
    p.add_argument("--interface", default="remote")
    p.add_argument("--channel", required=True)
    p.add_argument("--nodes", type=int, default=2)
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    icd = load_icd()
    rng = np.random.default_rng(0)
    n = int(a.seconds * a.rate)
    base = rng.integers(-100_000, 100_000, (a.nodes, 8))
    msgs: list[list[can.Message]] = []
    for i in range(n):
        row = []
        for node in range(a.nodes):
            counts = [int(x) for x in base[node] + rng.integers(-20, 20, 8)]
            for fid, data in icd.encode_sample(node, i % 256, counts):
                row.append(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        msgs.append(row)
    bus = can.Bus(interface=a.interface, channel=a.channel)
    sent = np.zeros((n, a.nodes))
    print("pacer: streaming", flush=True)
    period = 1.0 / a.rate
    t0 = time.monotonic() + 0.05
    try:
        for i in range(n):
            due = t0 + i * period
            d = due - time.monotonic()
            if d > 0:  # sleep, never spin: a spinning sender would take a core from the
                time.sleep(d)  # processes under test (latency counts from the real send)
            row = msgs[i]
            for node in range(a.nodes):
                for k in range(4):
                    bus.send(row[4 * node + k])
                sent[i, node] = time.time()
    finally:
        bus.shutdown()
    nodes = np.tile(np.arange(a.nodes), n)
    seqs = np.repeat(np.arange(n) % 256, a.nodes)
    np.savez(a.out, node=nodes, seq=seqs, t_last=sent.reshape(-1),
             late_s=np.array([time.monotonic() - (t0 + n * period)]))
    print(f"pacer: done {n} samples per node", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
