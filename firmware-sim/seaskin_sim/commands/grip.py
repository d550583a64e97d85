"""Grasps that slip, to files: the CAN log plus the slip ground truth.

Writes DIR/taxels.blf (TAXEL frames of every finger, SKIN_STATUS, SKIN_ID, DEPTH),
DIR/reference.csv, DIR/loads.csv (= grasps.csv), DIR/slips.csv and DIR/grasps.csv
(columns: :mod:`seaskin_sim.scenarios.grip`), DIR/meta.json and DIR/faults.json. Truth
times are on the log's clock (``--t0`` + scenario time). ``--plot FILE`` draws one
linear and one rotational slip (PNG); ``--bench`` prints the speed (simulated s per wall
s, grasps per wall s) of the physics alone over ``--grasps`` (default 1000) and through
the skins and framing over ``--bench-framed`` grasps (default 300), against the plain
grasp scenario. Neither needs ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

from ._common import add_fault_options, add_file_options, add_skin_options, check_rate

NAME = "grip"
HELP = "grasps that slip (friction physics) to a CAN log + slips.csv + grasps.csv"

FILE_GRASPS = 20
BENCH_GRASPS = 1000
BENCH_FRAMED = 300
#: The plain grasp scenario's speed is measured over at most this many simulated s.
BENCH_GRASP_S = 600.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_file_options(parser, out_required=False)
    parser.add_argument("--fingers", type=int, default=2, help="skin nodes (default 2)")
    parser.add_argument("--grasps", type=int, default=None,
                        help=f"grasps (default {FILE_GRASPS}; --bench: {BENCH_GRASPS})")
    parser.add_argument("--rest-s", type=float, default=1.0, help="open time between grasps")
    parser.add_argument("--vibration", type=float, default=1.0,
                        help="scale of thruster vibration and flow noise (0 = none)")
    parser.add_argument("--vibration-fraction", type=float, default=0.6,
                        help="share of grasps with the thrusters' vibration (default 0.6)")
    parser.add_argument("--slip-fraction", type=float, default=0.5,
                        help="share of grasps with a slip challenge (default 0.5)")
    parser.add_argument("--rotational-fraction", type=float, default=0.3,
                        help="share of the challenges that are in-hand torque (default 0.3)")
    parser.add_argument("--opening-fraction", type=float, default=0.25,
                        help="share of the linear challenges that are the pilot's slow "
                             "opening (default 0.25; pulse and pull share the rest 35:40)")
    parser.add_argument("--plot", type=Path, metavar="FILE",
                        help="draw one linear and one rotational slip to FILE (PNG)")
    parser.add_argument("--bench", action="store_true",
                        help="print simulated s per wall s and grasps per wall s (writes "
                             "nothing)")
    parser.add_argument("--bench-framed", type=int, default=BENCH_FRAMED, metavar="N",
                        help=f"--bench: grasps through skins and framing (default "
                             f"{BENCH_FRAMED})")
    add_skin_options(parser)
    add_fault_options(parser)


def _options(args: argparse.Namespace, grasps: int) -> dict[str, Any]:
    return {"nodes": args.fingers, "seed": args.seed, "grasps": grasps, "rest_s": args.rest_s,
            "vibration": args.vibration, "vibration_fraction": args.vibration_fraction,
            "slip_fraction": args.slip_fraction,
            "rotational_fraction": args.rotational_fraction,
            "opening_fraction": args.opening_fraction}


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import SeaskinError
    from seaskin_gateway.core.types import MAX_NODES

    from ..engine import Simulation
    from ..faults import FaultSet
    from ..files import run_to_files
    from ..scenarios import grip

    if not 1 <= args.fingers <= MAX_NODES:
        raise SeaskinError(f"--fingers {args.fingers}: the ICD has nodes 0..{MAX_NODES - 1}")
    if args.grasps is not None and args.grasps < 1:
        raise SeaskinError(f"--grasps {args.grasps}: need at least one grasp")
    if args.bench:
        return _bench(args)
    if args.out is None and args.plot is None:
        raise SeaskinError("grip: --out DIR is needed (or --plot FILE, or --bench)")
    grasps = FILE_GRASPS if args.grasps is None else args.grasps
    grip.build(**_options(args, 1))  # the options' errors before any work
    if args.plot is not None:
        print(json.dumps(plot_slips(args.plot, args.fingers, args.seed)))
        if args.out is None:
            return 0
    scenario = grip.build(**_options(args, grasps))
    sim = Simulation(scenario, check_rate(args.rate), args.seed, args.serial, args.skin,
                     FaultSet(args.fault, args.fault_seed), args.t0,
                     variability=args.variability)
    meta = {"fingers": args.fingers, "grasps": grasps}
    summary = run_to_files(sim, args.out, f"taxels.{args.format}",
                           {"seed": args.seed, "variability": args.variability, **meta},
                           progress=not args.no_progress)
    grip.write_truth(scenario, args.out, sim.t0)
    slips = [r for r in scenario.slips if r["node"] == 0]
    print(json.dumps({"out": str(args.out), "frames": summary["frames"],
                      "duration_s": summary["duration_s"], "elapsed_s": summary["elapsed_s"],
                      "slips": len(slips), "dropped": sum(r["dropped"] for r in slips),
                      **meta}))
    return 0


def _bench(args: argparse.Namespace) -> int:
    """Simulated seconds and grasps per wall second: grip's physics alone (``--grasps``),
    grip through the skins and framing (``--bench-framed`` grasps), and the plain grasp
    scenario through the skins and framing, the same fingers and rate, one run."""
    import numpy as np

    from ..engine import Simulation
    from ..scenarios import build, grip

    rate = check_rate(args.rate)
    n_phys = BENCH_GRASPS if args.grasps is None else args.grasps
    if args.bench_framed < 1:
        from seaskin_gateway.core.errors import SeaskinError

        raise SeaskinError(f"--bench-framed {args.bench_framed}: need at least one grasp")
    figures: dict[str, float] = {}
    sc = grip.build(**_options(args, n_phys))
    t = np.arange(0.0, sc.duration or 0.0, 1.0 / rate)
    start = time.perf_counter()
    for i in range(0, len(t), 30000):
        sc.conditions(t[i:i + 30000])
    wall = time.perf_counter() - start
    figures["physics_grasps"] = float(n_phys)
    figures["physics_simulated_s"] = float(t[-1])
    figures["physics_wall_s"] = wall
    figures["physics_sim_s_per_wall_s"] = float(t[-1]) / wall
    figures["physics_grasps_per_wall_s"] = n_phys / wall
    figures["physics_slips"] = float(sum(1 for r in sc.slips if r["node"] == 0))
    scen = grip.build(**_options(args, args.bench_framed))
    sim = Simulation(scen, rate, args.seed)
    start = time.perf_counter()
    while not sim.done:
        sim.step(30000)
    wall = time.perf_counter() - start
    figures["framed_grasps"] = float(args.bench_framed)
    figures["framed_simulated_s"] = sim.t
    figures["framed_wall_s"] = wall
    figures["framed_sim_s_per_wall_s"] = sim.t / wall
    figures["framed_grasps_per_wall_s"] = args.bench_framed / wall
    span = min(float(scen.duration or 0.0), BENCH_GRASP_S)
    plain = Simulation(build("grasp", nodes=args.fingers, seed=args.seed, duration=span),
                       rate, args.seed)
    start = time.perf_counter()
    while not plain.done:
        plain.step(30000)
    figures["grasp_scenario_sim_s_per_wall_s"] = plain.t / (time.perf_counter() - start)
    figures["fingers"] = float(args.fingers)
    figures["rate_hz"] = rate
    for key, value in figures.items():
        print(f"{key:>32}: {value:,.2f}")
    print(json.dumps({k: round(v, 2) for k, v in figures.items()}))
    return 0


def _pick(slips: list[dict[str, Any]], kind: str) -> dict[str, Any] | None:
    """The slip to show of ``kind``: the longest incipient lead among those that have one
    and end (re-stick or drop) within the grasp."""
    rows = [r for r in slips if r["node"] == 0 and r["kind"] == kind
            and not math.isnan(r["t_end"])]
    if not rows:
        return None
    return max(rows, key=lambda r: (r["t_onset"] - r["t_incipient"] < 1.5,
                                    r["t_onset"] - r["t_incipient"]))


def plot_slips(path: Path, fingers: int = 2, seed: int = 0, rate: float = 500.0,
               grasps: int = 24) -> dict[str, Any]:
    """Draw one linear slip (and a rotational one) of a seeded grip run to ``path``.

    Per slip, finger 0: (a) the tangential load it carries, |(fx, fy, τz/(k·a))|,
    against μs·fz and μk·fz; (b) the stick-zone ratio c/a and the utilisation u;
    (c) the shear taxels' load strain ΔR/R0 (solid) and what the same wrench gives on a
    stuck contact at the grasp's contact centre (dashed): the gap is the incipient slip's
    pattern. Vertical lines: t_incipient, t_onset, t_end from the ground truth.
    Returns what was drawn (for the command's JSON line).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from seaskin_gateway.config_files import load_skin

    from ..physics import friction as fr
    from ..physics import nominal_params
    from ..physics.mechanics import strain
    from ..scenarios import grip

    sc = grip.build(nodes=fingers, seed=seed, grasps=grasps, slip_fraction=1.0,
                    rotational_fraction=0.4, vibration=0.5)
    t = np.arange(0.0, sc.duration or 0.0, 1.0 / rate)
    parts: dict[str, list[Any]] = {}
    for i in range(0, len(t), 20000):
        c = sc.conditions(t[i:i + 20000])
        for key, v in {"w": c.wrench[0], "c": c.contact_mm[0],
                       "s": None if c.stick is None else c.stick[0],
                       **{k: sc.last_trace[k] for k in ("u", "c_over_a", "mu_s_fz",
                                                         "mu_k_fz", "a_mm", "mode")},
                       "base": sc.last_trace["base_contact"][0]}.items():
            parts.setdefault(key, []).append(v)
    tr = {k: np.concatenate(v, axis=0) for k, v in parts.items()}
    params = nominal_params(load_skin())
    shear = [i for i, tx in enumerate(params.taxels) if tx.kind.name == "SHEAR"]
    chosen = [r for r in (_pick(sc.slips, "linear"), _pick(sc.slips, "rotational"))
              if r is not None]
    if not chosen:
        from seaskin_gateway.core.errors import SeaskinError

        raise SeaskinError(f"grip --plot: seed {seed} has no slip to draw")
    fig, axes = plt.subplots(3, len(chosen), figsize=(7.2 * len(chosen), 9.0),
                             sharex="col", squeeze=False)
    cmap = plt.get_cmap("tab10")
    drawn = []
    for col, r in enumerate(chosen):
        t_end = r["t_end"]
        a, b = r["t_incipient"] - 0.8, t_end + 0.4
        k = (t >= a) & (t <= b)
        tt = t[k]
        w = tr["w"][k]
        ka = fr.TORSION_K * np.maximum(tr["a_mm"][k], 1e-9)
        load = np.sqrt(w[:, 0] ** 2 + w[:, 1] ** 2 + (w[:, 3] / ka) ** 2)
        ax = axes[0][col]
        ax.plot(tt, load, color="k", lw=0.9, label="tangential load |(fx, fy, τz/(k·a))|")
        ax.plot(tt, tr["mu_s_fz"][k], color="tab:red", lw=1.2, ls="--", label="μs·fz")
        ax.plot(tt, tr["mu_k_fz"][k], color="tab:orange", lw=1.2, ls=":", label="μk·fz")
        ax.set_ylabel("per finger (N)")
        g = sc.plans[r["grasp"]]
        ax.set_title(f"{r['kind']} slip ({r['driver']}), grasp {r['grasp']}: μs "
                     f"{g.obj.mu_s:.2f}, μk {g.obj.mu_k:.2f}, a {g.obj.a_mm:.1f} mm, "
                     f"{'dropped' if r['dropped'] else 're-stuck'}", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
        ax = axes[1][col]
        ax.plot(tt, tr["c_over_a"][k], color="tab:blue", lw=1.2, label="stick zone c/a")
        ax.plot(tt, np.minimum(tr["u"][k], 1.5), color="0.5", lw=0.8,
                label="utilisation u = |q|/(μs·Fn)")
        ax.axhline(fr.U_INCIPIENT, color="0.8", lw=0.6)
        ax.fill_between(tt, 0, 1.5, where=tr["mode"][k] == fr.SLIP, color="tab:red",
                        alpha=0.12, lw=0, label="gross slip")
        ax.set_ylim(0, 1.5)
        ax.legend(fontsize=7, loc="upper left")
        ax = axes[2][col]
        seen = strain(params, w, tr["c"][k], tr["s"][k]) * 100.0
        stuck = strain(params, w, tr["base"][k]) * 100.0
        for j, i in enumerate(shear):
            colour = cmap(j)
            ax.plot(tt, seen[:, i], color=colour, lw=1.0, label=params.taxels[i].name)
            ax.plot(tt, stuck[:, i], color=colour, lw=0.7, ls="--")
        ax.set_ylabel("shear taxels ΔR/R0 (%)\n(dashed: same wrench, stuck)")
        ax.set_xlabel("scenario time (s)")
        ax.legend(fontsize=7, ncol=5, loc="upper left")
        for row in axes[:, col]:
            for tv, style in ((r["t_incipient"], ":"), (r["t_onset"], "--"), (t_end, "-")):
                row.axvline(tv, color="tab:purple", ls=style, lw=0.9)
        top = axes[0][col]
        for tv, name in ((r["t_incipient"], "incipient"), (r["t_onset"], "onset"),
                         (t_end, "end")):
            top.annotate(name, (tv, 0.03), xycoords=("data", "axes fraction"), fontsize=7,
                         color="tab:purple", rotation=90, va="bottom", ha="right")
        drawn.append({k: r[k] for k in ("grasp", "kind", "driver", "t_incipient", "t_onset",
                                        "t_end", "dropped")})
    fig.suptitle(f"seaskin-sim grip: slip physics, finger 0 of {fingers} (seed {seed})")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return {"plot": str(path), "slips": drawn}
