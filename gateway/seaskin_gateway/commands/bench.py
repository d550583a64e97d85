"""Benchmark the gateway and print its figures (``make bench``).

Offline (this process pinned to one core): a BLF dive log (``seaskin-sim dive`` makes one
unless --log is given) replayed with inference into MCAP, beside the ceiling (python-can's
BLF read rate ÷ 4 frames a sample, combined with onnxruntime's batch-64 inference rate)
and a straightforward loop (cantools per frame, one inference and one json.dumps per
sample), all measured in this run; each figure is the best of --rounds.

A live turn (:mod:`..bench.turn`): the CPU of one ``Pipeline.process`` call of 2, 8, 24
and 72 samples, with a trivial estimate, the model, and a model per finger, beside the
model calls alone.

Live (:mod:`..bench.live`): at 2 fingers × 1 kHz, 4 fingers × 500 Hz (8,000 frames/s,
the limit of a 1 Mbit/s bus) and 1 finger × 100 Hz, paced frames through ``seaskin-gateway
run`` and through its floor (the same intake and coalescing, one inference a turn),
both on one core: CPU and its ratio to the floor, latency inside the gateway, frames a
turn, wrenches delivered, memory; and what a frame costs to read through python-can's
public ``recv`` and through the gateway's intake. The bus: python-can-remote (spawned
here, the dev extra) or, with ``--channel`` (or without python-can-remote installed, as on
the vehicle), SocketCAN.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

NAME = "bench"
HELP = "measure replay throughput, live CPU against its floor, latency and memory"
FULL_TARGET, LIGHT_TARGET = 1.2, 2.0  # gateway CPU ÷ floor
LIGHT_P99_MS = 1.5  # latency inside the gateway at light load; full: budget + 2 ms


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", type=Path,
                        help="model folder (default: the demo's, for skin SK-0001)")
    parser.add_argument("--log", type=Path, help="BLF dive log (default: simulate one)")
    parser.add_argument("--rounds", type=int, default=3, help="offline rounds (best of)")
    parser.add_argument("--seconds", type=float, default=6.0, help="live streaming time a pass")
    parser.add_argument("--max-coalesce-ms", type=float, default=4.0,
                        help="the gateway's [bus] max_coalesce_ms (default 4, its default)")
    parser.add_argument("--channel", help="a SocketCAN interface to measure on (can0, vcan0): "
                        "read with seaskin_socketcan, sent with python-can's socketcan; "
                        "default: python-can-remote on a virtual bus, or can0 without it")
    parser.add_argument("--skip-live", action="store_true")
    parser.add_argument("--skip-offline", action="store_true")
    parser.add_argument("--skip-turn", action="store_true",
                        help="skip the pipeline-turn figures")
    parser.add_argument("--skip-ros2", action="store_true",
                        help="skip the ROS 2 publisher's cost")
    parser.add_argument("--skip-pub-floor", action="store_true",
                        help="skip the publication floor (the floor plus every sample's "
                        "Zenoh puts of pre-built payloads)")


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


def _channel(args: argparse.Namespace) -> str | None:
    if args.channel:
        return str(args.channel)
    try:
        import can_remote  # noqa: F401
    except ImportError:  # the vehicle: no dev extra
        return "can0"
    return None


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from ..bench.offline import best_offline
    from ..config_files import load_gateway_config, load_skin
    from ..core.gateway_config import FingerConfig
    from ..model_library import first_skin_model

    t_start = time.monotonic()
    cfg = load_gateway_config()
    # one model for both fingers: the given one, or the demo's model of skin SK-0001
    cfg = cfg.with_model(args.model or first_skin_model(cfg, "SK-0001"))
    cfg = dataclasses.replace(cfg, fingers=tuple(
        FingerConfig(f"f{n}", n, load_skin()) for n in range(2)))
    core = sorted(os.sched_getaffinity(0))[-1]
    model = cfg.model.path
    _say(f"seaskin-gateway bench: model {model}; pinned to cpu {core}")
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
                 f"  = {f.vs_straightforward:.1f}× the straightforward loop (target ≥ 5×), "
                 f"{100 * f.vs_ceiling:.0f} % of the ceiling (target ≥ 100 %)")
    if not args.skip_turn:
        assert model is not None
        _turns(model, core)
    if not args.skip_turn:
        assert model is not None
        _grip_turns(model, core)
    if not args.skip_ros2:
        assert model is not None
        _ros2(model, core)
    if not args.skip_live:
        assert model is not None
        _live(model, args, core)
    elapsed = time.monotonic() - t_start
    _say(f"bench run time {elapsed // 60:.0f} min {elapsed % 60:02.0f} s")
    return 0


def _turns(model: Path, core: int) -> None:
    from ..bench.turn import turn_costs
    from ..config_files import load_gateway_config
    from ..model_library import ModelLibrary

    folder = load_gateway_config().model.folder  # the demo's: a model per skin
    others = [m.folder for m in ModelLibrary.scan(folder, verify=False).models] \
        if folder is not None else []
    models = [model, *(p for p in others if p.resolve() != model.resolve())][:3]
    saved = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {core})
    try:
        costs = turn_costs(models)
    finally:
        os.sched_setaffinity(0, saved)
    _say(f"a live turn: CPU a Pipeline.process call (no sinks), one core, best of 5 × 200; "
         f"the model calls alone beside it; a model per finger: {len(models)} models")
    for name in dict.fromkeys(c.estimate for c in costs):
        row = [c for c in costs if c.estimate == name]
        cells = "  ".join(f"{c.samples:>2} ({c.fingers}f) {c.pipeline_us:>6,.0f} µs"
                          + (f" ({c.models_us:,.0f})" if c.models_us else "") for c in row)
        _say(f"  {name:<20} {cells}")


def _grip_turns(model: Path, core: int) -> None:
    from ..bench.grip import grip_costs

    saved = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {core})
    try:
        costs = grip_costs(model)
    finally:
        os.sched_setaffinity(0, saved)
    _say("the grip stage: CPU a Pipeline.process call with grip on (the slip detector) vs "
         "off, fingers in contact, one model, one core, best of 5 × 200 (target ≤ 1.10×)")
    _say("  " + "  ".join(f"{c.samples:>2} ({c.fingers}f) {c.off_us:,.0f} → {c.on_us:,.0f} µs "
                          f"= {c.ratio:.2f}×" for c in costs))


def _live(model: Path, args: argparse.Namespace, core: int) -> None:
    from ..bench.live import Load, run_live

    full = (Load(2, 1000.0), Load(4, 500.0))
    light = Load(1, 100.0)
    budget = float(args.max_coalesce_ms)
    bus, cost, figures = run_live(model, loads=(*full, light), seconds=args.seconds,
                                  budget_ms=budget, channel=_channel(args), say=_say,
                                  pin_core=core, intake_load=full[0],
                                  pub_floor=not args.skip_pub_floor)
    where = ("python-can-remote on a virtual bus" if bus.interface == "remote"
             else f"SocketCAN {bus.channel}")
    _say(f"live over {where}, [bus] max_coalesce_ms {budget:g}, {args.seconds:g} s a pass; "
         f"the gateway and its floor on cpu {core}")
    if cost is not None:
        _say(f"  reading {full[0]} every {cost.turn_s * 1e3:g} ms: {cost.public_us:.1f} µs of "
             f"CPU a frame through python-can's {bus.public} recv, {cost.gateway_us:.1f} µs "
             f"through the gateway's intake ({bus.interface})")
    rss = peak = 0.0
    for lf in figures:
        g, fl = lf.gateway, lf.floor
        is_light = lf.load.frames_per_s < 1000
        cpu_target = LIGHT_TARGET if is_light else FULL_TARGET
        p99_target = LIGHT_P99_MS if is_light else budget + 2.0
        _say(f"  {lf.load} ({lf.load.frames_per_s:,.0f} frames/s): gateway CPU "
             f"{100 * g.cpu_share:.1f} % of a core, its floor {100 * fl.cpu_share:.1f} %: "
             f"{lf.ratio:.2f}× (target ≤ {cpu_target:g}×)")
        if lf.pub_floor is not None:
            pf = lf.pub_floor
            _say(f"      its publication floor (the floor + {pf.puts / args.seconds:,.0f} Zenoh "
                 f"puts/s of pre-built payloads, {100 * pf.received:.1f} % of its wrenches "
                 f"arrived) {100 * pf.cpu_share:.1f} %: the floor's "
                 f"{pf.cpu_share / fl.cpu_share:.2f}×, the gateway {lf.pub_ratio:.2f}× it")
        _say(f"      inside the gateway p50 {g.inner_p50_ms:.2f} / p99 {g.inner_p99_ms:.2f} ms "
             f"(target p99 ≤ {p99_target:g} ms); {g.turns_per_s:,.0f} turns/s, "
             f"{g.frames_p50:.0f} frames a turn (p99 {g.frames_p99:.0f}; the floor's "
             f"{fl.frames_p50:.0f} at {fl.turns_per_s:,.0f} turns/s), gathering p99 "
             f"{g.coalesce_p99_ms:.2f} ms, a turn p50 {g.cost_p50_ms:.2f} ms, "
             f"{100 * g.busy:.0f} % of turns busy")
        _say(f"      {100 * g.received:.1f} % of wrenches delivered (target 100 %; the "
             f"gateway published {g.published:,}, its assembler dropped {g.dropped:,}); end "
             f"to end p50 {g.e2e_p50_ms:.2f} / p99 {g.e2e_p99_ms:.2f} ms")
        rss, peak = max(rss, g.rss_mb), max(peak, g.peak_rss_mb)
    _say(f"  gateway resident memory {rss:.0f} MB, peak {peak:.0f} MB (target < 150 MB)")


def _ros2(model: Path, core: int) -> None:
    from ..bench.ros2 import ros2_cost

    saved = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {core})
    try:
        c = ros2_cost(model)
    finally:
        os.sched_setaffinity(0, saved)
    _say(f"the ROS 2 publisher (rmw_zenoh, WrenchStamped + attachment a sample): a live turn "
         f"of {c.samples} samples, pipeline + Zenoh sink {c.off_us:,.0f} µs of CPU, with the "
         f"ROS 2 sink {c.on_us:,.0f} µs: +{100 * c.added:.1f} % (target ≤ 10 %), one core, "
         "best of 3 × 1500")
