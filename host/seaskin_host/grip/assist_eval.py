"""Drops with the grip assist off and on: held-out simulated grasps, closed loop.

    seaskin-host assist-eval [--grasps 100] [--per-scenario 20] [--seed 200000]

Each scenario is the simulator's ``grip`` scenario (``seaskin_sim.scenarios.grip``,
three fingers on skins SK-0001, .1, .2) run turn by turn (``turn_s``, 20 ms: the live
loop's order of magnitude, its 10–20 ms turns), closed loop::

    Simulation.step → Assembler → Pipeline (a model per skin serial, the shipped models/)
      → core.assist.GripAssist → scenario.set_servo(t, PWM)

The assist sees the link as the gateway would: a HEARTBEAT every turn (the link is
fine), the servo's PWM as an autopilot's SERVO_OUTPUT_RAW at 10 Hz (``pwm_at``: the
script's pilot commands show there, and an assist in ``servo`` stands down on them as it
does live: the scenario's ``opening`` grasps, where the pilot opens the gripper, are
the pilot's to lose). The same seeds run with ``assist = "off"`` and ``"servo"``; a drop
is the scenario's ground truth (``grasps`` rows, ``dropped``). The grip force checked
against ``force_ceiling_n`` is the simulator's true normal force per finger
(``last_trace["fz"]``) and the gateway's estimate (|filtered fz|, the most of any finger).
Evaluation seeds start at :data:`EVAL_SEED0`, apart from every tuning seed (1..99).

The modes and scenarios run in parallel processes (``workers``, default 2: every job is
one mode on one scenario, the same code as in one process). ``seaskin-host grip evaluate
--drops N`` appends :func:`assist_section` to its report (``seaskin-host assist-eval``
is the same table alone). The pilot's grasps (the scenario's ``pilot`` column: the
pilot opens the gripper and commands it, the assist must stand down) are scored apart:
the drops cut is reported over the others.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .evaluate import finger_models, through_gateway

RATE_HZ = 500.0
NODES = 3
SERIAL = "SK-0001"
EVAL_SEED0 = 200_000
TURN_S = 0.02
SERVO_OUTPUT_S = 0.1  # an autopilot's SERVO_OUTPUT_RAW period
MODES = ("off", "servo")
Progress = Callable[[str], None]


@dataclass
class ModeFigures:
    mode: str
    grasps: int = 0
    drops: int = 0
    drops_by_driver: Counter[str] = field(default_factory=Counter)
    grasps_by_driver: Counter[str] = field(default_factory=Counter)
    pilot_grasps: int = 0  # grasps where the pilot commands the gripper (``pilot`` = 1)
    pilot_drops: int = 0
    slips: int = 0
    max_fz_true_n: float = 0.0  # the simulator's normal force, the most on any finger
    max_fz_est_n: float = 0.0  # the gateway's |filtered fz|, the most on any finger
    over_ceiling_s: float = 0.0  # simulated time with the true fz above the ceiling
    commands: int = 0
    stand_downs: int = 0
    sim_s: float = 0.0
    wall_s: float = 0.0
    #: every grasp's hold need: (seed, grasp, driver, pilot, dropped, fz_hold_n) rows
    #: (the scenario's ``fz_hold_n``: the normal force per finger that keeps the object
    #: stuck through its peak load; the same in every mode)
    needs: list[tuple[int, int, str, int, int, float]] = field(default_factory=list)

    def add(self, o: ModeFigures) -> None:
        for f in dataclasses.fields(self):
            a, b = getattr(self, f.name), getattr(o, f.name)
            if f.name == "mode":
                continue
            if isinstance(a, Counter):
                a.update(b)
            elif f.name.startswith("max_"):
                setattr(self, f.name, max(a, b))
            else:
                setattr(self, f.name, a + b)


def gateway_config(mode: str, models: Path) -> Any:
    """The demo's gateway config (three fingers, nodes 0..2) with the assist ``mode``."""
    from seaskin_gateway.config_files import load_gateway_config

    cfg = load_gateway_config().with_models(models)
    return dataclasses.replace(cfg, grip=dataclasses.replace(cfg.grip, enabled=True,
                                                             assist=mode))


def run_closed_loop(mode: str, seed: int, grasps: int, *, models: Path,
                    turn_s: float = TURN_S, cfg: Any = None,
                    model_set: dict[str, Any] | None = None,
                    scenario_opts: dict[str, Any] | None = None) -> ModeFigures:
    """One scenario (``seed``, ``grasps`` grasps; ``scenario_opts``: more of
    ``grip.build``'s options, e.g. the tuning's challenge-dense mix) with the assist in
    ``mode``."""
    from seaskin_gateway.core.assemble import Assembler
    from seaskin_gateway.core.assist import GripAssist, ServoCommand
    from seaskin_gateway.core.framebatch import BatchDecoder
    from seaskin_gateway.core.icd import load_icd
    from seaskin_gateway.core.pipeline import Pipeline
    from seaskin_sim.engine import Simulation
    from seaskin_sim.scenarios import grip

    t_wall = time.perf_counter()
    cfg = cfg if cfg is not None else gateway_config(mode, models)
    sc = grip.build(nodes=NODES, seed=seed, grasps=grasps, **(scenario_opts or {}))
    icd = load_icd()
    sim = Simulation(sc, rate_hz=RATE_HZ, seed=seed, serial=SERIAL, icd=icd)
    if model_set is None:
        model_set = finger_models(cfg, models, sim.serials)
    pipe = Pipeline(cfg, model_set, icd=icd)
    asm = Assembler(icd, window=cfg.bus.window)
    dec = BatchDecoder(icd)
    of = np.full(max(f.node for f in cfg.fingers) + 1, -1, np.int64)
    for k, f in enumerate(cfg.fingers):
        of[f.node] = k
    assist = GripAssist(cfg.grip, [f.name for f in cfg.fingers], stale_s=cfg.flags.stale_s)
    ceiling = cfg.grip.force_ceiling_n
    fig = ModeFigures(mode)
    step = max(1, round(turn_s * RATE_HZ))
    total = round(float(sc.duration or 0.0) * RATE_HZ) + 1
    done = 0
    next_output = 0.0
    while done < total:
        n = min(step, total - done)
        done += n
        chunk = sim.step(n, flush=done >= total)
        now = sim.t
        fz_true = sc.last_trace.get("fz")
        if fz_true is not None and len(fz_true):
            fz_true = np.asarray(fz_true, float)
            fig.max_fz_true_n = max(fig.max_fz_true_n, float(np.max(fz_true)))
            fig.over_ceiling_s += float((fz_true > ceiling).sum()) / RATE_HZ
        fb = chunk.frames
        if len(fb) == 0:
            continue
        batch = through_gateway(fb, asm, dec, pipe)
        if len(batch):
            fz = np.abs(batch.wrench_filtered[:, 2])
            fz = fz[np.isfinite(fz)]
            if fz.size:
                fig.max_fz_est_n = max(fig.max_fz_est_n, float(fz.max()))
        if mode == "off":
            continue
        assist.heartbeat(now)
        if now >= next_output:
            assist.servo_output(now, int(sc.pwm_at([now])[0]))
            next_output = now + SERVO_OUTPUT_S
        fi = of[batch.node] if len(batch) else np.zeros(0, np.int64)
        for a in assist.step(now, fi, batch.wrench_filtered, batch.flags, batch.grip,
                             pipe.grip_events):
            if isinstance(a, ServoCommand):
                sc.set_servo(a.t, a.pwm_us)
    sc.finalize()
    for row in sc.loads:
        fig.grasps += 1
        fig.grasps_by_driver[str(row["driver"])] += 1
        fig.slips += int(row.get("slips", 0))
        pilot = int(row.get("pilot", 0)) == 1
        fig.pilot_grasps += pilot
        if int(row.get("dropped", 0)):
            fig.drops += 1
            fig.drops_by_driver[str(row["driver"])] += 1
            fig.pilot_drops += pilot
        fig.needs.append((seed, int(row["grasp"]), str(row["driver"]), int(pilot),
                          int(row.get("dropped", 0)), float(row.get("fz_hold_n", math.nan))))
    fig.commands = assist.status.commands
    fig.stand_downs = assist.status.stand_downs
    fig.sim_s = float(sc.duration or 0.0)
    fig.wall_s = time.perf_counter() - t_wall
    return fig


_MODELS: dict[Path, dict[str, Any]] = {}  # per process: the model set per library


def _job(mode: str, seed: int, grasps: int, models: Path, turn_s: float) -> ModeFigures:
    """One mode on one scenario (a worker process's job; models opened once a process)."""
    cfg = gateway_config(mode, models)
    if models not in _MODELS:
        from seaskin_sim.engine import node_serial

        _MODELS[models] = finger_models(cfg, models,
                                        [node_serial(SERIAL, k) for k in range(NODES)])
    return run_closed_loop(mode, seed, grasps, models=models, turn_s=turn_s, cfg=cfg,
                           model_set=_MODELS[models])


def evaluate(grasps: int, *, models: Path, seed0: int = EVAL_SEED0, per_scenario: int = 20,
             turn_s: float = TURN_S, progress: Progress | None = None, workers: int = 1,
             ) -> dict[str, ModeFigures]:
    """``grasps`` held-out grasps (scenarios of ``per_scenario``), each mode on the same
    seeds; ``workers`` > 1 runs the (mode, scenario) jobs in that many processes."""
    out = {m: ModeFigures(m) for m in MODES}
    jobs: list[tuple[str, int, int]] = []
    left, seed = grasps, seed0
    while left > 0:
        n = min(per_scenario, left)
        jobs += [(m, seed, n) for m in MODES]
        left -= n
        seed += 1

    def done(job: tuple[str, int, int], f: ModeFigures) -> None:
        out[job[0]].add(f)
        if progress is not None:
            progress(f"seed {job[1]}: {job[0]}: {f.drops}/{f.grasps} dropped, max fz "
                     f"{f.max_fz_true_n:.2f} N ({f.wall_s:.0f} s)")

    if workers <= 1:
        for job in jobs:
            done(job, _job(*job, models, turn_s))
        return out
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
        futs = [(job, ex.submit(_job, *job, models, turn_s)) for job in jobs]
        for job, fut in futs:
            done(job, fut.result())
    return out


def reduction(figs: dict[str, ModeFigures]) -> float:
    """The share of assist-off drops the servo assist saved (NaN with none off)."""
    off, on = figs["off"].drops, figs["servo"].drops
    return math.nan if off == 0 else 1.0 - on / off


#: the need buckets: at or below the assist's stop (ceiling × (1 − margin)), between the
#: stop and the ceiling, above the ceiling (no squeeze within it holds the object stuck)
BUCKETS = ("at or below the stop", "between the stop and the ceiling", "above the ceiling")


def need_bucket(need_n: float, ceiling_n: float, margin: float) -> int:
    """0, 1 or 2: where a grasp's hold need falls (see :data:`BUCKETS`)."""
    if need_n <= ceiling_n * (1.0 - margin):
        return 0
    return 1 if need_n <= ceiling_n else 2


def assist_stop(grip: Any) -> tuple[float, str]:
    """Where the servo assist stops, as a share below ``force_ceiling_n`` (what
    :func:`need_bucket` takes), and how it is reached: on the force commanded when the
    gripper is calibrated (``servo_force_n``), else on the estimate (``ceiling_margin``)."""
    ceiling = grip.force_ceiling_n
    if grip.servo_force_n > 0:
        tol = grip.servo_force_tolerance
        return tol / (1.0 + tol), (f"the force it commands at most {ceiling:g} / (1 + "
                                   f"{tol:g}) = {ceiling / (1.0 + tol):.2f} N")
    m = grip.ceiling_margin
    return m, f"the estimate at {ceiling:g} × (1 − {m:g}) = {ceiling * (1.0 - m):g} N"


def need_split(figs: dict[str, ModeFigures], ceiling_n: float, margin: float,
               how: str | None = None) -> list[str]:
    """The drops the assist could act on (the pilot not commanding), split by their
    grasp's hold need (``fz_hold_n``), off beside servo, and the cut over the drops
    holdable within the ceiling (buckets 0 and 1). ``how``: the stop's wording
    (:func:`assist_stop`)."""
    stop = ceiling_n * (1.0 - margin)
    bounds = (f"≤ {stop:.4g} N", f"{stop:.4g}–{ceiling_n:g} N", f"> {ceiling_n:g} N")
    count = {m: [0, 0, 0] for m in figs}
    grasps = [0, 0, 0]
    for m, f in figs.items():
        for _seed, _g, _d, pilot, dropped, need in f.needs:
            if pilot:
                continue
            b = need_bucket(need, ceiling_n, margin)
            count[m][b] += dropped
            if m == "off":
                grasps[b] += 1
    off, on = count.get("off", [0, 0, 0]), count.get("servo", [0, 0, 0])
    how = how or f"{ceiling_n:g} × (1 − {margin:g}) = {stop:g} N"
    lines = [f"  by the grasp's hold need (fz_hold_n per finger; the assist stops at {how}):"]
    for b, name in enumerate(BUCKETS):
        lines.append(f"    {name} ({bounds[b]}): {off[b]} → {on[b]} dropped "
                     f"({grasps[b]} grasps)")
    a, z = off[0] + off[1], on[0] + on[1]
    cut = f"cut by {100 * (1 - z / a):.0f} %" if a else "none with the assist off"
    lines.append(f"drops holdable within the ceiling: {a} → {z}, {cut}")
    return lines


def dropped_needs(figs: dict[str, ModeFigures], ceiling_n: float, margin: float,
                  ) -> list[str]:
    """One line per dropped grasp, each mode: seed/grasp, driver, need, bucket."""
    lines = []
    for m, f in figs.items():
        for seed, g, d, pilot, dropped, need in sorted(f.needs):
            if dropped:
                b = need_bucket(need, ceiling_n, margin)
                lines.append(f"    {m:>5} dropped: seed {seed} grasp {g:>2} {d:<8} "
                             f"needs {need:6.2f} N ({'pilot' if pilot else BUCKETS[b]})")
    return lines


def table(figs: dict[str, ModeFigures], ceiling_n: float,
          margin: float | None = None, how: str | None = None) -> list[str]:
    """The drops table (lines), off beside servo."""
    off, on = figs["off"], figs["servo"]
    drivers = sorted(set(off.grasps_by_driver) | set(on.grasps_by_driver))
    lines = [f"{'':28}{'assist off':>12}{'servo':>12}",
             f"{'grasps':28}{off.grasps:>12}{on.grasps:>12}",
             f"{'dropped':28}{off.drops:>12}{on.drops:>12}"]
    for d in drivers:
        lines.append(f"{'  dropped, ' + d:28}"
                     f"{off.drops_by_driver[d]:>7}/{off.grasps_by_driver[d]:<4}"
                     f"{on.drops_by_driver[d]:>7}/{on.grasps_by_driver[d]:<4}")
    lines += [f"{'gross slips':28}{off.slips:>12}{on.slips:>12}",
              f"{'max fz, true (N)':28}{off.max_fz_true_n:>12.2f}{on.max_fz_true_n:>12.2f}",
              f"{'max |fz|, estimated (N)':28}{off.max_fz_est_n:>12.2f}{on.max_fz_est_n:>12.2f}",
              f"{'s with true fz > ceiling':28}{off.over_ceiling_s:>12.3f}"
              f"{on.over_ceiling_s:>12.3f}",
              f"{'servo commands':28}{off.commands:>12}{on.commands:>12}",
              f"{'stand-downs':28}{off.stand_downs:>12}{on.stand_downs:>12}"]
    label = "  dropped, pilot = 1"
    lines.append(f"{label:28}{off.pilot_drops:>7}/{off.pilot_grasps:<4}"
                 f"{on.pilot_drops:>7}/{on.pilot_grasps:<4}")
    # the pilot's grasps (pilot = 1: the pilot opens the gripper and commands it; the
    # assist stands down at once, as issue 18 asks, and the scenario ignores any other
    # command meanwhile): a release the pilot commands is no drop the assist could
    # prevent, so the cut is over the other grasps; the pilot's are counted apart
    p_off, p_on = off.drops - off.pilot_drops, on.drops - on.pilot_drops
    n_free = off.grasps - off.pilot_grasps
    if p_off:
        lines.append(f"drops the assist could act on ({n_free} grasps, the pilot not "
                     f"commanding): {p_off} → {p_on}, cut by {100 * (1 - p_on / p_off):.0f} %"
                     " (target ≥ 80 %)")
    else:
        lines.append(f"drops the assist could act on ({n_free} grasps): none with the "
                     "assist off, nothing to cut")
    if margin is not None:
        lines += need_split(figs, ceiling_n, margin, how)
    lines.append(f"  the pilot's own releases (pilot = 1, the assist stands down; not in "
                 f"the cut): {off.pilot_drops}/{off.pilot_grasps} → "
                 f"{on.pilot_drops}/{on.pilot_grasps} dropped")
    r = reduction(figs)
    if math.isfinite(r):
        lines.append(f"  all grasps: {off.drops} → {on.drops} ({100 * r:.0f} %)")
    lines.append(f"force ceiling {ceiling_n:g} N: true fz max {on.max_fz_true_n:.2f} N with "
                 f"servo ({'never above' if on.over_ceiling_s == 0 else 'ABOVE'})")
    return lines


def pilot_free_reduction(figs: dict[str, ModeFigures]) -> float:
    """The drops cut over the grasps the pilot did not command (NaN with none off)."""
    off = figs["off"].drops - figs["off"].pilot_drops
    on = figs["servo"].drops - figs["servo"].pilot_drops
    return math.nan if off == 0 else 1.0 - on / off


def assist_section(ctx: Any) -> Any:
    """``seaskin-host grip evaluate --drops N``: drops with the assist off and servo on,
    closed loop on ``ctx.drops`` held-out grasps (from the detection's first seed), in
    parallel processes."""
    from .evaluate import Section

    t0 = time.monotonic()
    figs = evaluate(ctx.drops, models=ctx.models, seed0=ctx.seeds[0],
                    per_scenario=ctx.per_scenario, progress=ctx.progress,
                    workers=ctx.workers)
    gcfg = gateway_config("servo", ctx.models).grip
    ceiling = gcfg.force_ceiling_n
    margin, how = assist_stop(gcfg)
    lines = table(figs, ceiling, margin, how)
    lines.append("  the drops, each with its grasp's hold need:")
    lines += dropped_needs(figs, ceiling, margin)
    lines.append(f"{figs['off'].grasps} grasps per mode closed loop ({TURN_S * 1e3:.0f} ms "
                 f"turns), seeds from {ctx.seeds[0]}, {time.monotonic() - t0:.0f} s")
    data: dict[str, Any] = {m: {fl.name: (dict(getattr(f, fl.name))
                                          if isinstance(getattr(f, fl.name), Counter)
                                          else getattr(f, fl.name))
                                for fl in dataclasses.fields(f)}
                            for m, f in figs.items()}
    data["reduction"] = reduction(figs)
    data["reduction_without_pilot"] = pilot_free_reduction(figs)
    data["ceiling_n"] = ceiling
    data["ceiling_margin"] = gcfg.ceiling_margin
    data["stop_n"] = ceiling * (1.0 - margin)
    return Section("drops with the grip assist off and servo on (closed loop, held-out "
                   "grasps)", lines, data)


def constant_squeeze_drops(force_n: float, *, seed0: int = EVAL_SEED0, grasps: int = 60,
                           per_scenario: int = 20, rate_hz: float = RATE_HZ,
                           ) -> list[tuple[int, int, str, float]]:
    """A bound, not an assist: the pilot-free grasps (seeds from ``seed0``, as
    :func:`evaluate` draws them) that still drop when the gripper squeezes ``force_n``
    per finger from every grasp's hold on (the simulator alone, open loop: no skin, no
    gateway, the force known exactly). (seed, grasp, driver, fz_hold_n) per drop. At the
    ceiling it is the fewest drops any assist within the ceiling that squeezes from the
    hold could leave; at the assist's stop, the fewest one that stops there could."""
    from seaskin_sim.scenarios import grip

    out: list[tuple[int, int, str, float]] = []
    left, seed = grasps, seed0
    while left > 0:
        n = min(per_scenario, left)
        sc = grip.build(nodes=NODES, seed=seed, grasps=n)
        pwm = math.floor(grip.PWM_OPEN_US + (grip.PWM_CLOSED_US - grip.PWM_OPEN_US)
                         * force_n / sc.max_squeeze_n + 1e-9)  # never above force_n
        for p in sc.plans:  # commands for times ahead take effect at those times
            if p.pilot is None:
                sc.set_servo(p.t_hold, pwm)
        t = np.arange(0.0, float(sc.duration or 0.0), 1.0 / rate_hz)
        step = round(rate_hz)  # the result does not depend on the chunks
        for i in range(0, len(t), step):
            sc.conditions(t[i:i + step])
        sc.finalize()
        out += [(seed, int(r["grasp"]), str(r["driver"]), float(r["fz_hold_n"]))
                for r in sc.loads if r["dropped"] and not r["pilot"]]
        left -= n
        seed += 1
    return out
