"""The live gateway's CPU a turn at full load, A/B interleaved in one process (a
benchmark, not a test).

    python -m seaskin_host.gateway_cost [--before REV] [--blocks 40] [--profile OUT]

The gateway as ``seaskin-gateway bench`` runs it: the demo's config with the bench's
fingers and model (the grip stage and its advising assist, the ROS 2 publisher, Zenoh
as a client of a router in a process of its own, MAVLink to a UDP port nobody reads),
fed a paced stream's frames (:mod:`seaskin_gateway.bench.pacer`'s samples) in turns of
the size the bench's gateway takes at 8,000 frames/s (``--frames``, default 40) through
``GatewayService.process_raw`` and its periodic work, as its loop does, with bus times
a turn's span apart. With ``--before REV`` the gateway package at that git revision is
loaded beside this one (as ``seaskin_gateway_before``) and run on the same frames in
round-robin blocks of ``BLOCK`` turns, so a load that drifts (other processes on the
machine) falls on both alike. Per variant and load: the main thread's CPU a sample
(``thread_time``: Zenoh's own threads are left out; their work a put is the same
either way) summed over the blocks, and the median of the blocks' ratios. Before
timing, both variants' outputs are compared: every Zenoh and ROS 2 payload a turn
(the wrench payloads' ``t_pub`` aside) must be the same bytes.

``--profile OUT``: instead, cProfile this revision's turns (one load) into OUT.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

BLOCK = 20
LOADS = ((2, 1000.0), (4, 500.0))  # fingers, Hz: 8,000 frames/s each


def _package_at(rev: str) -> str:
    """The gateway package at ``rev``, importable as ``seaskin_gateway_before``."""
    root = Path(tempfile.mkdtemp(prefix="gateway_before_"))
    tar = subprocess.run(["git", "archive", rev, "gateway/seaskin_gateway"], check=True,
                         capture_output=True, timeout=60).stdout
    subprocess.run(["tar", "-x", "-C", str(root)], input=tar, check=True, timeout=60)
    shutil.move(root / "gateway" / "seaskin_gateway", root / "seaskin_gateway_before")
    sys.path.insert(0, str(root))
    return "seaskin_gateway_before"


def _frames(pkg: str, fingers: int, rate_hz: float, seconds: float) -> list[Any]:
    """The pacer's frames (its counts) as ``RawFrame`` tuples, bus time from 0."""
    import numpy as np

    icd = importlib.import_module(f"{pkg}.core.icd").load_icd()
    rng = np.random.default_rng(0)
    base = rng.integers(-100_000, 100_000, (fingers, 8))
    out = []
    for i in range(int(seconds * rate_hz)):
        t = i / rate_hz
        for node in range(fingers):
            counts = [int(x) for x in base[node] + rng.integers(-20, 20, 8)]
            for k, (fid, data) in enumerate(icd.encode_sample(node, i % 256, counts)):
                out.append((t + node * 4e-5 + k * 1e-5, fid, 0, bytes(data)))
    return out


class _Capture:
    """Records every put of a Zenoh publisher it wraps (the A/B's output check)."""

    def __init__(self, pub: Any, sink: list[bytes]) -> None:
        self.pub, self.sink = pub, sink

    def put(self, payload: Any, **kw: Any) -> None:
        self.sink.append(bytes(payload))
        self.pub.put(payload, **kw)


def _gateway(pkg: str, fingers: int, rate_hz: float, router: str, mav_port: int,
             model: Path) -> Any:
    """A ``GatewayService`` of package ``pkg`` with the bench's sinks (no bus: the
    harness hands it frames)."""
    tmp = Path(tempfile.mkdtemp(prefix="gateway_cost_"))
    live = importlib.import_module("seaskin_gateway.bench.live")
    transport = live.Transport("virtual", "gateway_cost", "virtual", "virtual")
    cfg_path = live._gateway_config(tmp, transport, router, live.Load(fingers, rate_hz),
                                    model.resolve(), mav_port, 4.0)
    cfg = importlib.import_module(f"{pkg}.config_files").load_gateway_config(cfg_path)
    engine = importlib.import_module(f"{pkg}.engine").build_engine(cfg)
    service = importlib.import_module(f"{pkg}.service").GatewayService(engine, None, [])
    zsink = importlib.import_module(f"{pkg}.sinks.zenoh_sink").ZenohSink(
        cfg, service.handle_command)
    mav = importlib.import_module(f"{pkg}.sinks.mavlink_sink").MavlinkSink(
        cfg, service.handle_command)
    service.assist = importlib.import_module(f"{pkg}.assist").AssistLink(cfg, mav)
    ros2 = importlib.import_module(f"{pkg}.sinks.ros2_sink").Ros2Sink(cfg, zsink.session)
    service.sinks = [ros2, zsink, mav]
    return service


def _capture(service: Any) -> list[bytes]:
    """Wrap the service's wrench, taxel, grip and ROS 2 publishers: their puts recorded."""
    out: list[bytes] = []
    z = next(s for s in service.sinks if s.name == "zenoh")
    for name in ("_wrench", "_taxels", "_grip"):
        pubs = getattr(z, name)
        for k in pubs:
            pubs[k] = _Capture(pubs[k], out)
    r = next(s for s in service.sinks if s.name == "ros2")
    for p in r.pubs:
        p.publisher = _Capture(p.publisher, out)
    return out


_T_PUB = re.compile(rb'"t_pub":[^,}]*')


def _same_outputs(a: Any, b: Any, frames: list[Any], per: int) -> int:
    """Both services through the same turns: their payloads must be equal (``t_pub``
    and the ROS 2 attachment's clock aside: the CDR bytes are compared). Returns the
    payloads compared."""
    ca, cb = _capture(a), _capture(b)
    for i in range(0, len(frames), per):
        a.process_raw(frames[i:i + per])
        b.process_raw(frames[i:i + per])
    if len(ca) != len(cb):
        raise SystemExit(f"outputs differ: {len(ca)} payloads against {len(cb)}")
    for x, y in zip(ca, cb, strict=True):
        if _T_PUB.sub(b"", x) != _T_PUB.sub(b"", y):
            raise SystemExit(f"outputs differ:\n{x!r}\n{y!r}")
    return len(ca)


def _run_turns(service: Any, frames: list[Any], start: int, per: int, turns: int,
               shift: float) -> int:
    """``turns`` turns from frame ``start`` (wrapping, bus times moved on by ``shift`` a
    lap); each as the loop's: ``process_raw`` then ``periodic``. Returns the next start."""
    n = len(frames)
    clock = time.monotonic
    for _ in range(turns):
        lap, i = divmod(start, n)
        chunk = frames[i:i + per]
        if lap:
            dt = lap * shift
            chunk = [(t + dt, fid, fl, d) for t, fid, fl, d in chunk]
        service.process_raw(chunk)
        service.periodic(clock())
        start += len(chunk)
    return start


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m seaskin_host.gateway_cost")
    p.add_argument("--before", default="", help="a git revision to compare against")
    p.add_argument("--blocks", type=int, default=40)
    p.add_argument("--frames", type=int, default=40, help="frames a turn")
    p.add_argument("--model", type=Path, default=Path("models/seed7-cnn").resolve())
    p.add_argument("--profile", type=Path, help="cProfile this revision's turns into this file")
    p.add_argument("--load", type=int, default=0, help="with --profile: 0 or 1 (LOADS)")
    a = p.parse_args()
    from seaskin_gateway.ports import free_ports

    zport, mav_port = free_ports(2)
    router = f"tcp/127.0.0.1:{zport}"
    rp = subprocess.Popen([sys.executable, "-m", "seaskin_gateway.cli", "-q", "router",
                           "--listen", router], stdout=subprocess.PIPE, text=True)
    try:
        assert rp.stdout is not None
        rp.stdout.readline()  # "zenoh router listening: …"
        _main(a, router, mav_port)
    finally:
        rp.terminate()
        rp.wait(10)


def _main(a: argparse.Namespace, router: str, mav_port: int) -> None:
    variants = ["seaskin_gateway"]
    if a.before:
        variants.insert(0, _package_at(a.before))
    print(f"{time.strftime('%H:%M:%S', time.gmtime())} UTC, load average "
          f"{os.getloadavg()[0]:.1f}; {a.frames} frames a turn, blocks of {BLOCK} turns",
          flush=True)
    loads = [LOADS[a.load]] if a.profile else list(LOADS)
    for fingers, rate in loads:
        frames = _frames("seaskin_gateway", fingers, rate, 4.0)
        shift = len(frames) / (4 * fingers) / rate
        gws = {v: _gateway(v, fingers, rate, router, mav_port, a.model) for v in variants}
        starts = dict.fromkeys(variants, 0)
        warm = 2000 // a.frames * a.frames  # past the baselines' settling (~1 s of frames)
        if len(variants) == 2:
            x, y = (gws[v] for v in variants)
            _run_turns(x, frames, 0, a.frames, warm // a.frames, shift)
            _run_turns(y, frames, 0, a.frames, warm // a.frames, shift)
            k = _same_outputs(x, y, frames[warm:warm + 8000], a.frames)
            print(f"  {fingers}f × {rate:g} Hz: outputs equal ({k} payloads)", flush=True)
        for v in variants:
            starts[v] = _run_turns(gws[v], frames, 0, a.frames, 3000 // a.frames, shift)
        if a.profile:
            import cProfile

            gw = gws[variants[-1]]
            prof = cProfile.Profile()
            prof.enable()
            _run_turns(gw, frames, starts[variants[-1]], a.frames, a.blocks * BLOCK, shift)
            prof.disable()
            prof.dump_stats(a.profile)
            print(f"  profile of {a.blocks * BLOCK} turns in {a.profile}")
            gws[variants[-1]].close()
            continue
        cpu: dict[str, list[int]] = {v: [] for v in variants}
        tt: Callable[[], int] = time.thread_time_ns
        for _ in range(a.blocks):
            for v in variants:
                c0 = tt()
                starts[v] = _run_turns(gws[v], frames, starts[v], a.frames, BLOCK, shift)
                cpu[v].append(tt() - c0)
        samples = a.blocks * BLOCK * a.frames / 4
        line = [f"  {fingers}f × {rate:g} Hz:"]
        for v in variants:
            line.append(f"{'before' if v != 'seaskin_gateway' else 'now'} "
                        f"{sum(cpu[v]) / samples / 1e3:.1f} µs a sample")
        if len(variants) == 2:
            b, n = (cpu[v] for v in variants)
            med = statistics.median(y / x for x, y in zip(b, n, strict=True))
            line.append(f"now/before {sum(n) / sum(b):.3f} (blocks' median {med:.3f})")
        print("  ".join(line), flush=True)
        for gw in gws.values():
            gw.close()
    print(f"{time.strftime('%H:%M:%S', time.gmtime())} UTC, load average "
          f"{os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
