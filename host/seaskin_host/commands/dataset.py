"""Calibration datasets: build one from a testbed run, or make a synthetic one.

    seaskin-host dataset build --taxels run/taxels.blf --reference run/reference.csv --out DS
    seaskin-host dataset info DS
    seaskin-host dataset synth --out DS      (no physics: for trying the tools)

`build` synchronises the taxel log with the reference F/T log (both on the CAN log's
clock), finds each load's baseline, ramp, hold and ramp-down from the reference,
subtracts each load's own baseline (eq. 4.11), keeps --per-load equilibrated hold
samples per load with the load's id, and prints what it kept and dropped.
"""

from __future__ import annotations

import argparse

NAME = "dataset"
HELP = "build calibration datasets from testbed logs (build, info, synth)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from seaskin_host.dataset.phases import PHASE_OPTIONS, PhaseConfig

    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    b = sub.add_parser("build", help="taxel CAN log + reference.csv → dataset folder")
    b.add_argument("--taxels", required=True, help="taxel CAN log (.blf, .asc, .log, …)")
    b.add_argument("--reference", required=True,
                   help="reference F/T CSV: t,fx,fy,fz,tx,ty,tz (s, N, N·m)")
    b.add_argument("--out", required=True, help="dataset folder to write")
    b.add_argument("--per-load", type=int, default=40,
                   help="equilibrated hold samples kept per load (default %(default)s)")
    b.add_argument("--baseline", choices=("trial", "gateway"), default="trial",
                   help="trial: each load's own unloaded mean (eq. 4.11); gateway: the "
                        "gateway's running depth-aware baseline, as deployed (default "
                        "%(default)s)")
    b.add_argument("--node", type=int, help="skin node to use (default: the only one)")
    b.add_argument("--skin", help="skin geometry TOML (default: the seed's seven-taxel skin)")
    b.add_argument("--plot", action="store_true",
                   help="also write phases.png (one load's phases) into the dataset folder")
    g = b.add_argument_group("phases (how loads, holds and baselines are found)")
    for name, (what, _, _) in PHASE_OPTIONS.items():
        g.add_argument(f"--{name.replace('_', '-')}", dest=f"phase_{name}", type=float,
                       metavar="S" if name.endswith("_s") else "X",
                       default=getattr(PhaseConfig(), name),
                       help=f"{what} (default %(default)s)")
    i = sub.add_parser("info", help="print a dataset's summary")
    i.add_argument("data", help="dataset folder")
    s = sub.add_parser("synth", help="a synthetic dataset (no physics), for dry runs")
    s.add_argument("--out", required=True)
    s.add_argument("--loads", type=int, default=60)
    s.add_argument("--per-load", type=int, default=40)
    s.add_argument("--seed", type=int, default=0)


def _print_summary(summary: dict[str, object]) -> None:
    keys = ("rows", "trials", "loads_found", "loads_kept", "loads_dropped", "dropped_reasons",
            "per_load", "sample_rate_hz", "settle_after_hold_start_s", "conditions", "source")
    for k in keys:
        if k in summary:
            print(f"  {k:<26} {summary[k]}")


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from seaskin_gateway.core.errors import SeaskinError

    from seaskin_host.dataset.store import SUMMARY_FILE, load_dataset, save_dataset

    if args.action == "info":
        ds = load_dataset(args.data)
        print(f"{args.data}: {len(ds)} rows, {len(ds.trials)} trials, taxels "
              f"{' '.join(ds.taxel_names)}")
        _print_summary(ds.summary)
        return 0
    if args.action == "synth":
        from seaskin_host.dataset.synthetic import synthetic_dataset

        if args.loads < 3 or args.per_load < 1:
            raise SeaskinError("--loads must be at least 3 and --per-load at least 1")
        save_dataset(synthetic_dataset(args.loads, args.per_load, args.seed), args.out)
        print(f"wrote {args.out} ({args.loads} synthetic loads × {args.per_load})")
        return 0
    from seaskin_host.dataset.build import BuildConfig, build_dataset
    from seaskin_host.dataset.phases import PHASE_OPTIONS, PhaseConfig, remedy

    phases = PhaseConfig(**{name: getattr(args, f"phase_{name}") for name in PHASE_OPTIONS})
    cfg = BuildConfig(per_load=args.per_load, baseline=args.baseline, phases=phases)
    built = build_dataset(args.taxels, args.reference, cfg, skin=args.skin, node=args.node)
    ds = built.dataset
    out = save_dataset(ds, args.out)
    summary = json.loads((out / SUMMARY_FILE).read_text(encoding="utf-8"))
    print(f"wrote {out}: {len(ds)} rows from {len(ds.trials)} loads")
    _print_summary(summary)
    for d in summary.get("dropped", [])[:10]:
        print(f"  dropped load at t={d['t']} s: {d['reason']}")
    if summary.get("dropped_reasons"):
        top = max(summary["dropped_reasons"].items(), key=lambda kv: kv[1])[0]
        fix = remedy(top)
        if fix:
            print(f"  to keep the loads dropped as {top!r}: {fix}")
    if args.plot:
        from seaskin_host.dataset.plots import plot_phases

        print(f"plot: {plot_phases(built, Path(out) / 'phases.png')}")
    return 0
