"""Benchmark the gateway and print its figures (``make bench``).

Offline (this process pinned to one core): a BLF dive log (``seaskin-sim dive`` makes one
unless --log is given) replayed with inference into MCAP, beside the ceiling (python-can's
BLF read rate ÷ 4 frames a sample, combined with onnxruntime's batch-64 inference rate)
and a straightforward loop (cantools per frame, one inference and one json.dumps per
sample), all measured in this run; each figure is the best of --rounds.

Live: a paced sender (2 fingers × 1 kHz × 4 frames = 8,000 frames/s) over python-can's
``remote`` interface, first to a plain receiver (the transport alone), then through
``seaskin-gateway run`` (pinned to one core) to a Zenoh subscriber: latency p50/p99 from
a sample's last frame leaving the sender to its wrench arriving, the gateway's CPU share
of its core and its resident memory; then the same through a gateway batching its turns
(``--also-batch-ms``, default 4 ms). Before them, in-process: what a wake from idle costs
this machine in CPU (the gateway's own turn) and in latency (one hop between processes).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

NAME = "bench"
HELP = "measure replay throughput, live latency, CPU and memory"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", type=Path, help="model folder (default: the demo's)")
    parser.add_argument("--log", type=Path, help="BLF dive log (default: simulate one)")
    parser.add_argument("--rounds", type=int, default=3, help="offline rounds (best of)")
    parser.add_argument("--seconds", type=float, default=8.0, help="live streaming time")
    parser.add_argument("--rate", type=float, default=1000.0, help="live sample rate, Hz")
    parser.add_argument("--fingers", type=int, default=2, help="live fingers")
    parser.add_argument("--batch-ms", type=float, default=0.0,
                        help="the gateway's [bus] batch_s in ms (a turn at most this often)")
    parser.add_argument("--also-batch-ms", type=float, nargs="*", default=[4.0],
                        metavar="MS", help="more gateway passes at these batch_s, ms (default "
                        "4; none: no more passes), to see what batching buys in the same run")
    parser.add_argument("--skip-live", action="store_true")
    parser.add_argument("--skip-offline", action="store_true")


def _say(text: str) -> None:
    print(text, flush=True)


def _simulated_log(tmp: Path) -> Path:
    exe = Path(sys.executable).parent / "seaskin-sim"
    if not exe.exists():
        from ..core.errors import SeaskinError

        raise SeaskinError("no --log given and seaskin-sim is not installed to make one")
    _say("making a dive log with seaskin-sim (2 fingers, 20 m, 3 grasps)…")
    subprocess.run([str(exe), "dive", "--out", str(tmp / "dive"), "--fingers", "2",
                    "--depth-m", "20", "--grasps", "3", "--no-progress",
                    "--t0", "1780000000"], check=True, stdout=subprocess.DEVNULL)
    return tmp / "dive" / "taxels.blf"


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from ..bench.live import run_live
    from ..bench.offline import best_offline
    from ..bench.wake import measure_hop, measure_wake
    from ..config_files import load_gateway_config, load_skin
    from ..core.gateway_config import FingerConfig

    cfg = load_gateway_config().with_model(args.model)
    cfg = dataclasses.replace(cfg, fingers=tuple(
        FingerConfig(f"f{n}", n, load_skin()) for n in range(2)))
    core = sorted(os.sched_getaffinity(0))[-1]
    model = cfg.model.path
    _say(f"seaskin-gateway bench: model {model}; offline pinned to cpu {core}")
    with tempfile.TemporaryDirectory(prefix="seaskin-bench-") as d:
        tmp = Path(d)
        if not args.skip_offline:
            log = args.log or _simulated_log(tmp)
            saved = os.sched_getaffinity(0)
            os.sched_setaffinity(0, {core})
            try:
                f = best_offline(log, cfg, tmp, rounds=args.rounds, say=_say)
            finally:
                os.sched_setaffinity(0, saved)
            _say(f"offline replay of {log.name}: {f.frames:,} frames, {f.samples:,} samples, "
                 f"one core, best of {args.rounds}")
            _say(f"  python-can BLF read              {f.blf_frames_per_s:>10,.0f} frames/s  "
                 f"({f.blf_frames_per_s / 4:,.0f} samples/s)")
            _say(f"  onnxruntime batch-64 inference   {f.infer_samples_per_s:>10,.0f} samples/s")
            _say(f"  ceiling (read ÷ 4 + inference)   {f.ceiling_samples_per_s:>10,.0f} samples/s")
            _say(f"  straightforward loop             "
                 f"{f.straightforward_samples_per_s:>10,.0f} samples/s")
            _say(f"  seaskin-gateway replay → MCAP    {f.replay_samples_per_s:>10,.0f} samples/s"
                 f"  = {f.vs_straightforward:.1f}× the straightforward loop (target ≥ 2×), "
                 f"{100 * f.vs_ceiling:.0f} % of the ceiling (target ≥ 60 %)")
        if not args.skip_live:
            assert model is not None
            _say("live: what a wake from idle costs on this machine (in-process)")
            saved = os.sched_getaffinity(0)
            os.sched_setaffinity(0, {core})
            try:
                wake = measure_wake(dataclasses.replace(cfg, fingers=tuple(
                    FingerConfig(f"f{n}", n, load_skin()) for n in range(args.fingers))),
                    rate_hz=args.rate)
            finally:
                os.sched_setaffinity(0, saved)
            hop = measure_hop()
            lv = run_live(model, nodes=args.fingers, rate=args.rate, seconds=args.seconds,
                          say=_say, pin_core=core, batch_s=args.batch_ms / 1000,
                          also_batch_s=tuple(b / 1000 for b in args.also_batch_ms))
            g = lv.gateway
            _say(f"live: {args.fingers} fingers × {args.rate:g} Hz = {lv.frames_per_s:,.0f} "
                 f"frames/s over python-can remote for {args.seconds:g} s, gateway batch "
                 f"{args.batch_ms:g} ms")
            _say(f"  transport alone      p50 {lv.transport_p50_ms:8.2f} ms  p99 "
                 f"{lv.transport_p99_ms:8.2f} ms  ({100 * lv.transport_received:.1f} % "
                 "of samples received)")
            _say(f"  through the gateway  p50 {g.p50_ms:8.2f} ms  p99 "
                 f"{g.p99_ms:8.2f} ms  ({100 * g.received:.1f} % of "
                 "wrenches received)")
            _say(f"  inside the gateway   p50 {g.inner_p50_ms:8.2f} ms  p99 "
                 f"{g.inner_p99_ms:8.2f} ms  (first frame's bus time → publish, its health;"
                 f" {g.turns_per_s:,.0f} loop turns/s)")
            _say(f"  in front of it       p50 {g.lag_p50_ms:8.2f} ms  p99 "
                 f"{g.lag_p99_ms:8.2f} ms  (a turn's newest frame's age when the gateway "
                 "takes it: the relay's backlog; its health's bus_lag_ms)")
            _say(f"  Zenoh hop alone      p50 {g.hop_p50_ms:8.2f} ms  p99 "
                 f"{g.hop_p99_ms:8.2f} ms  (publish → subscriber, through the router)")
            _say(f"  p99 beyond the transport's: "
                 f"{g.p99_ms - lv.transport_p99_ms:.2f} ms (target < 1 ms)")
            if lv.transport_p50_ms > 1.0:
                _say("  note: the transport alone is backlogged (p50 > 1 ms): at this rate "
                     "python-can remote, not the gateway, sets the latency on this machine")
            _say(f"  gateway CPU {100 * g.cpu_share:.0f} % of one core (target < 25 %)")
            _say(f"  floors, same frames: a bare python-can receiver "
                 f"{100 * lv.transport_cpu_share:.0f} %; the gateway's batch intake plus one "
                 f"inference of {args.fingers} images per sample period, nothing else "
                 f"{100 * lv.floor_cpu_share:.0f} %")
            for run_b in lv.also:
                _say(f"  with [bus] batch_s = {run_b.batch_s * 1e3:g} ms, same frames: CPU "
                     f"{100 * run_b.cpu_share:.0f} % at {run_b.turns_per_s:,.0f} turns/s, end "
                     f"to end p50 {run_b.p50_ms:.2f} / p99 {run_b.p99_ms:.2f} ms "
                     f"({100 * run_b.received:.1f} % of wrenches received)")
            busy = [f"{name} {100 * share:.0f} %" for name, share in g.threads if share >= 0.005]
            if busy:
                _say("  gateway CPU by thread: " + ", ".join(busy))
            _say(f"  wake cost on this machine: the gateway's turn ({args.fingers} samples, no "
                 f"sinks) takes {wake.turn_back_to_back_us:.0f} µs of CPU back to back, "
                 f"{wake.turn_after_idle_us:.0f} µs after {wake.idle_s * 1e3:g} ms idle: "
                 f"+{wake.per_wake_us:.0f} µs a wake (a fixed numpy workload: "
                 f"+{wake.fixed_per_wake_us:.0f} µs); at {g.turns_per_s:,.0f} turns/s that "
                 f"is ~{100 * wake.per_wake_us * 1e-6 * g.turns_per_s:.0f} % of the CPU above")
            _say(f"  one wake hop on this machine, idle (a paced writer, a reader blocked in recv "
                 f"in another process): p50 {hop.p50_us:.0f} µs, p99 {hop.p99_us / 1000:.2f} ms,"
                 f" max {hop.max_us / 1000:.1f} ms; beyond the transport the chain has two "
                 "(router, subscriber) besides the gateway's own turn")
            _say(f"  the test harness itself (remote server, sender, Zenoh router, subscriber) "
                 f"took {g.harness_cpu_share:.2f} of this machine's {lv.cores} cores meanwhile")
            _say(f"  gateway resident memory {g.rss_mb:.0f} MB, peak {g.peak_rss_mb:.0f} MB "
                 "(target < 150 MB)")
    return 0
