"""What a wake from idle costs on this machine: in CPU time, and in latency.

The live gateway sleeps between turns (in ``select`` or, batched, in ``sleep``). On the
project's 2-core VM the same work costs more CPU right after an idle stretch than back to
back: caches and TLBs are cold (the host may run other work on the core meanwhile). The
live CPU share pays this once per turn. Measured here on the gateway's own turn (one
sample period of every finger through :meth:`GatewayService.process_raw`, no sinks, no bus)
and on a fixed numpy + dict workload that has nothing to do with the gateway, both back
to back and after a short sleep, in this process's thread CPU time.

Every hop of the live chain (relay → gateway → Zenoh router → subscriber) is a process
woken from a blocking read. :func:`measure_hop` times one such hop alone: a paced writer
here, a reader blocked in ``recv`` in a child process, on an otherwise idle machine.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.gateway_config import GatewayConfig


@dataclass(frozen=True)
class WakeCost:
    idle_s: float
    turn_back_to_back_us: float  # the gateway's turn, CPU µs
    turn_after_idle_us: float
    fixed_back_to_back_us: float  # the fixed workload, CPU µs
    fixed_after_idle_us: float

    @property
    def per_wake_us(self) -> float:
        return self.turn_after_idle_us - self.turn_back_to_back_us

    @property
    def fixed_per_wake_us(self) -> float:
        return self.fixed_after_idle_us - self.fixed_back_to_back_us


def _cpu_per_call(calls: list[Callable[[], Any]], idle_s: float) -> float:
    """Median thread CPU µs of each call, after ``idle_s`` of sleep when > 0."""
    cost = []
    for call in calls:
        if idle_s:
            time.sleep(idle_s)
        c0 = time.thread_time_ns()
        call()
        cost.append(time.thread_time_ns() - c0)
    return float(np.median(cost)) / 1000


def _fixed_workload() -> Callable[[], Any]:
    a = np.random.default_rng(0).random((64, 64))
    table = {i: i for i in range(5000)}

    def work() -> float:
        s = 0.0
        for i in range(300):
            s += table[i * 7 % 5000]
        for _ in range(20):
            s += float((a @ a).sum())
        return s

    return work


def measure_wake(cfg: GatewayConfig, *, turns: int = 1000, idle_s: float = 0.001,
                 rate_hz: float = 1000.0) -> WakeCost:
    """``cfg``'s fingers at ``rate_hz``: ``turns`` turns each way after a warm-up that
    settles the baselines (the live path's plain-float branch). Frames go in as the live
    loop takes them without a dive log (:meth:`GatewayService.process_raw`)."""
    from ..core.framebatch import RawFrame
    from ..engine import build_engine
    from ..service import GatewayService

    eng = build_engine(cfg)
    svc = GatewayService(eng, None, [])
    nodes = [f.node for f in cfg.fingers]
    rng = np.random.default_rng(1)
    base = {n: rng.integers(-100_000, 100_000, 8) for n in nodes}
    t0 = time.time()
    warm = int(rate_hz)  # 1 s of samples: past the 0.5 s auto-tare
    periods: list[list[RawFrame]] = []
    for i in range(warm + 2 * turns):
        t = t0 + i / rate_hz
        periods.append([(t + k * 1e-5, fid, 0, data)
                        for n in nodes
                        for k, (fid, data) in enumerate(eng.icd.encode_sample(
                            n, i % 256, [int(x) for x in base[n] + rng.integers(-20, 20, 8)]))])
    for p in periods[:warm]:
        svc.process_raw(p)

    def turn(p: list[RawFrame]) -> Callable[[], None]:
        return lambda: svc.process_raw(p)

    back = _cpu_per_call([turn(p) for p in periods[warm:warm + turns]], 0.0)
    after = _cpu_per_call([turn(p) for p in periods[warm + turns:]], idle_s)
    work = _fixed_workload()
    fixed_back = _cpu_per_call([work] * turns, 0.0)
    fixed_after = _cpu_per_call([work] * turns, idle_s)
    return WakeCost(idle_s, back, after, fixed_back, fixed_after)


@dataclass(frozen=True)
class HopLatency:
    p50_us: float
    p99_us: float
    max_us: float
    n: int


# The child: blocks in recv on the inherited socket, stamps each byte's arrival, writes
# the stamps back.
_READER = """
import socket, struct, sys, time
n, fd = int(sys.argv[1]), int(sys.argv[2])
s = socket.socket(fileno=fd)
s.sendall(b"r")
stamps = []
while len(stamps) < n:
    got = s.recv(4096)
    if not got:
        break
    now = time.time()
    stamps.extend([now] * len(got))
s.sendall(struct.pack(f"<{len(stamps)}d", *stamps))
"""


def measure_hop(n: int = 2000, period_s: float = 0.001) -> HopLatency:
    """One byte every ``period_s`` to a child process blocked in ``recv``: send → wake
    latency percentiles (µs)."""
    mine, theirs = socket.socketpair()
    child = subprocess.Popen([sys.executable, "-c", _READER, str(n), str(theirs.fileno())],
                             pass_fds=(theirs.fileno(),))
    try:
        theirs.close()
        if mine.recv(1) != b"r":  # the child is up and about to read
            raise OSError("the reader process did not start")
        sent = []
        for _ in range(n):
            time.sleep(period_s)
            sent.append(time.time())
            mine.send(b"x")
        raw = b""
        while len(raw) < 8 * n:
            chunk = mine.recv(1 << 20)
            if not chunk:
                break
            raw += chunk
        child.wait(10)
    finally:
        mine.close()
        if child.poll() is None:
            child.kill()
            child.wait(5)
    got = np.frombuffer(raw, "<f8")
    lat = (got - np.asarray(sent[:got.shape[0]])) * 1e6
    if lat.size == 0:
        return HopLatency(float("nan"), float("nan"), float("nan"), 0)
    return HopLatency(float(np.percentile(lat, 50)), float(np.percentile(lat, 99)),
                      float(lat.max()), int(lat.size))
