"""Joint-axis estimation of 1- and 2-DOF joints from relative rotations (dissertation ch. 2).

  estimate   fit the joint axes of one recording (.npz array F, or .csv quaternions)
  reproduce  the dissertation's simulation study: Tables 2.1/2.2, the noise sweep
             (Fig. 2.6), non-orthogonal axes, timings and the qmt 1-DOF comparison
"""

from __future__ import annotations

import argparse
import json
import sys

NAME = "kinematics"
HELP = "joint-axis estimation (GTM-KC and the fast invariant method)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="kin_command", metavar="ACTION", required=True)
    est = sub.add_parser("estimate", help="estimate the joint axes of one recording",
                         description="Estimate the joint axes w1 (proximal) and w2 of "
                         "F = exp([w1]θ1) exp([w2]θ2), in the proximal frame.")
    est.add_argument("--input", required=True, metavar="FILE",
                     help=".npz with array F (N×3×3) or .csv with qw,qx,qy,qz or "
                     "p_qw..p_qz,d_qw..d_qz columns")
    est.add_argument("--dof", type=int, required=True, choices=(1, 2))
    est.add_argument("--method", choices=("fast", "gtm-kc"), default="fast")
    est.add_argument("--json", action="store_true",
                     help="print exactly one JSON object (axes, method, seconds, …)")
    est.add_argument("--angles", metavar="CSV", help="also write the joint angles (degrees)")
    est.add_argument("--zero-pose", choices=("first", "none"), default="first",
                     help="for p_/d_ CSV input: take the first sample as the zero pose "
                     "(default) or use Pᵀ D as it is")
    est.add_argument("--free-constant", action="store_true",
                     help="fast method: the distal frame has an unknown offset (w2 is then "
                     "reported in the distal frame)")
    est.add_argument("--order", type=int, choices=(1, 2, 3), default=3,
                     help="GTM-KC: BCH order (default 3)")
    est.add_argument("--prior", choices=("learned", "equal"), default=None,
                     help="GTM-KC: latent grid weights (default learned; equal = as published)")
    est.add_argument("--grid", type=int, default=30, help="GTM-KC: grid points per joint")
    est.set_defaults(kin_run=_estimate)

    rep = sub.add_parser("reproduce", help="the dissertation's simulation study, both methods",
                         description="Reproduce Tables 2.1 and 2.2 and Fig. 2.6 of the "
                         "dissertation with GTM-KC and the fast method side by side.")
    rep.add_argument("--datasets", type=int, default=None, metavar="N",
                     help="datasets per cell (default 100; 10 with --quick)")
    rep.add_argument("--quick", action="store_true",
                     help="a small run (10 datasets, 4 noise levels, N = 1000)")
    rep.add_argument("--seed", type=int, default=2022)
    rep.add_argument("--out", default="docs", metavar="DIR",
                     help="where the markdown report and img/kin_*.png go (docs)")
    rep.add_argument("--no-peer", action="store_true", help="skip the qmt comparison")
    rep.add_argument("--prior", choices=("learned", "equal"), default=None,
                     help="GTM-KC grid weights in every section but the prior ablation "
                     "(default learned)")
    rep.add_argument("--sections", default=None, metavar="LIST",
                     help="comma-separated subset of t21,t22,sweep,prior,nonorth,ik,timing,peer")
    rep.set_defaults(kin_run=_reproduce)


def run(args: argparse.Namespace) -> int:
    return int(args.kin_run(args))


def _estimate(args: argparse.Namespace) -> int:
    from seaskin_host.kinematics.estimate import estimate_file

    result = estimate_file(args.input, dof=args.dof, method=args.method,
                           zero_pose=args.zero_pose, free_constant=args.free_constant,
                           order=args.order, prior=args.prior, grid=args.grid,
                           angles_path=args.angles)
    if args.json:
        print(json.dumps(result.to_json()))
        return 0
    print(result.summary())
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from seaskin_host.kinematics.reproduce import ReproduceConfig, reproduce

    cfg = ReproduceConfig.quick(args.seed) if args.quick else ReproduceConfig(seed=args.seed)
    if args.datasets is not None:
        cfg = cfg.with_datasets(args.datasets)
    if args.sections:
        cfg = cfg.with_sections(args.sections.split(","))
    if args.prior:
        cfg = cfg.with_prior(args.prior)
    reproduce(cfg, out_dir=args.out, peer=not args.no_peer, stream=sys.stdout)
    return 0
