"""The live bench's floor, a process of its own (as the gateway is, pinned the same way).

``python -m seaskin_gateway.bench.floor --interface remote --channel ws://… --fingers 2
--model DIR --budget-ms 4 --cost-hint-s 0.0015 --busy-hint 1 --out turns.npz`` reads the
bus through the gateway's intake and :class:`~..coalesce.Coalescer` (deciding with the
gateway's turn cost and backlog) and runs one inference a turn, of an image for every
sample the turn completed (its node's last TAXEL part read: every wrench needs its own),
nothing else; prints ``floor: ready``; on SIGTERM it writes each turn's end
(``time.monotonic()``, the system-wide clock) and frame count to ``--out``.

With ``--publish CONFIG`` (the gateway's config file) it is the **publication floor**:
the same, plus every sample's Zenoh publications as the gateway makes them, through the
same sinks' publishers on one Zenoh session (the keys, encoding, congestion control and
express setting of :class:`~..sinks.zenoh_sink.ZenohSink`, and of
:class:`~..sinks.ros2_sink.Ros2Sink` with its per-put attachment when ``[ros2]`` is on),
but with payloads built once at start: for each sample completed in the turn (its
node's last TAXEL part read) a ``wrench`` and a ``taxels`` put (when published), a ROS 2
wrench put, and ``grip`` puts at ``[zenoh] grip_rate_hz`` a finger. What it costs beyond
the floor is what the per-sample publications alone cost, whatever the pipeline does.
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
    p.add_argument("--publish", type=Path, help="the gateway's config: publish as it does")
    a = p.parse_args(argv)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    est = open_estimator(a.model, [load_skin()])
    shape = tuple(int(d or 1) for d in est.card.input_shape[1:])
    images = np.zeros((64, *shape), np.float32)  # grown when a turn completes more
    icd = load_icd()
    completes = sample_ends(icd.taxel)
    bus = can.Bus(interface=a.interface, channel=a.channel)
    intake = open_intake(bus)
    coalescer = Coalescer(intake.drain_raw, a.budget_ms / 1000,
                          missing_parts(icd.taxel, lambda f: f[1]),
                          cost_hint=a.cost_hint_s, busy_hint=bool(a.busy_hint))
    publish = None if a.publish is None else Publications(a.publish)
    ends: list[float] = []
    sizes: list[int] = []
    print("floor: ready", flush=True)
    try:
        while not stop.is_set():
            frames = coalescer.take(0.1)
            if frames:
                t0 = time.perf_counter()
                n = sum(1 for f in frames if f[1] in completes)
                if n > len(images):
                    images = np.zeros((2 * n, *shape), np.float32)
                if n:
                    est.run(images[:n])
                if publish is not None:
                    publish.turn(frames)
                coalescer.done(time.perf_counter() - t0)
                ends.append(time.monotonic())
                sizes.append(len(frames))
    finally:
        intake.close()
        bus.shutdown()
        puts = -1 if publish is None else publish.close()
        np.savez(a.out, end=np.asarray(ends), frames=np.asarray(sizes), puts=puts)
    return 0


def sample_ends(taxel: dict[int, tuple[int, int]]) -> dict[int, int]:
    """The TAXEL frame ids that complete a sample (a node's last part) → their node, from
    the ICD's frame id → (node, part) table."""
    last: dict[int, int] = {}
    for node, part in taxel.values():
        last[node] = max(part, last.get(node, part))
    return {fid: node for fid, (node, part) in taxel.items() if part == last[node]}


class Publications:
    """The gateway's per-sample Zenoh publications with payloads built once (the
    publication floor): its sinks' publishers, pre-built bytes."""

    def __init__(self, config: Path) -> None:
        from ..config_files import load_gateway_config
        from ..core import schema
        from ..core.icd import load_icd
        from ..core.pipeline import WrenchBatch
        from ..sinks.zenoh_sink import ZenohSink

        cfg = load_gateway_config(config)
        self.zenoh = ZenohSink(cfg, lambda req: {})
        self.ros2 = None
        if cfg.ros2.enabled:
            from ..sinks.ros2_sink import Ros2Sink

            self.ros2 = Ros2Sink(cfg, self.zenoh.session)
        self.completes = sample_ends(load_icd().taxel)
        rng = np.random.default_rng(1)
        n_tax = len(cfg.fingers[0].skin.taxels)
        nodes = [f.node for f in cfg.fingers]
        n = len(nodes)
        batch = WrenchBatch(np.asarray(nodes, np.int64), np.full(n, 201, np.int64),
                            time.time() + rng.random(n), rng.normal(0, 1, (n, 8)),
                            rng.normal(0, 1e-3, (n, n_tax)), rng.normal(0, 1, (n, n_tax)),
                            rng.normal(0, 1, (n, 4)), rng.normal(0, 1, (n, 4)),
                            np.full(n, 2e5), np.zeros(n, np.int64), np.zeros(n, bool),
                            np.zeros((n, n_tax), bool))
        rows = self.zenoh._fmt.rows(batch, time.time())
        self.payloads = {node: (w, tx) for node, w, tx in rows}
        self.grip = {f.node: schema.dumps(schema.grip_payload(
            vehicle=cfg.vehicle, finger=f.name, node=f.node, seq=201, t=time.time(),
            state="free", margin=float("nan"), confidence=0.0, slip="none", mu=cfg.grip.mu))
            for f in cfg.fingers}
        self.grip_period = 1.0 / cfg.zenoh.grip_rate_hz if cfg.zenoh.grip_rate_hz > 0 else 0.0
        self._grip_due: dict[int, float] = {}
        self.cdr = {}
        if self.ros2 is not None:
            from ..ros2 import cdr

            for node, (_, packer) in self.ros2._wrench.items():
                sec, nsec = cdr.stamp(time.time())
                self.cdr[node] = packer.pack(sec, nsec, *rng.normal(0, 1, 4).tolist())
        self.puts = 0

    def turn(self, frames: list[tuple[float, int, int, bytes]]) -> None:
        z, completes = self.zenoh, self.completes
        wrench, taxels, grip = z._wrench, z._taxels, z._grip
        ros2 = self.ros2
        now_ns = time.time_ns()
        puts = 0
        for t, fid, _, _ in frames:
            node = completes.get(fid)
            if node is None or node not in wrench:
                continue
            w, tx = self.payloads[node]
            wrench[node].put(w)
            puts += 1
            if tx is not None:
                taxels[node].put(tx)
                puts += 1
            if grip:
                due = self._grip_due.get(node)
                if due is None or t >= due or self.grip_period == 0.0:
                    grip[node].put(self.grip[node])
                    puts += 1
                    due = (t if due is None else due) + self.grip_period
                    self._grip_due[node] = due if due > t else t + self.grip_period
            if ros2 is not None and node in self.cdr:
                ros2._put(ros2._wrench[node][0], self.cdr[node], now_ns)
                puts += 1
        self.puts += puts

    def close(self) -> int:
        if self.ros2 is not None:
            self.ros2.close()
        self.zenoh.close()
        return self.puts


if __name__ == "__main__":
    sys.exit(main())
