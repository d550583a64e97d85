"""Choosing the servo assist's defaults on TUNING seeds only (never the evaluation's).

    python -m seaskin_host.grip.tune_assist [--seeds 1,2,3] [--grasps 15] [--workers 2]
                                            [key=value[,key=value …] …]

Closed loop as ``seaskin-host grip evaluate --drops`` (``assist_eval.run_closed_loop``),
on scenarios of the tuning seeds (``evaluate.TUNING_SEEDS``, 1..99) with a
challenge-dense mix (every grasp challenged, no pilot's opening: the drops the assist
could act on are all there is, so a variant's difference shows in fewer grasps). The
assist off once per seed, then ``servo`` with the [grip] defaults and each variant of
``key=value`` overrides; prints the drops, by driver, and the true and estimated
grip-force maxima against the ceiling.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from . import assist_eval as ae
from . import evaluate as ev

TUNING_MIX: dict[str, Any] = {"slip_fraction": 1.0, "rotational_fraction": 0.15,
                              "opening_fraction": 0.0}


def _overrides(grip: Any, spec: str) -> Any:
    if spec == "defaults":
        return grip
    for kv in spec.split(","):
        k, v = kv.split("=")
        grip = dataclasses.replace(grip, **{k: type(getattr(grip, k))(v)})
    return grip


def _job(mode: str, spec: str, seed: int, grasps: int, models: Path) -> ae.ModeFigures:
    cfg = ae.gateway_config(mode, models)
    cfg = dataclasses.replace(cfg, grip=_overrides(cfg.grip, spec))
    return ae.run_closed_loop(mode, seed, grasps, models=models, cfg=cfg,
                              scenario_opts=TUNING_MIX)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--grasps", type=int, default=15)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--models", type=Path, default=Path("models"))
    p.add_argument("variants", nargs="*")
    a = p.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    bad = [s for s in seeds if s not in ev.TUNING_SEEDS]
    if bad:
        raise SystemExit(f"seeds {bad} are not tuning seeds (1..99)")
    specs = ["defaults", *a.variants]
    jobs = [("off", "defaults", s) for s in seeds]
    jobs += [("servo", v, s) for v in specs for s in seeds]
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=a.workers, mp_context=mp.get_context("spawn")) as ex:
        futs = [(j, ex.submit(_job, j[0], j[1], j[2], a.grasps, a.models)) for j in jobs]
        res: dict[str, ae.ModeFigures] = {}
        for (mode, spec, seed), fut in futs:
            f = fut.result()
            key = "off" if mode == "off" else spec
            print(f"seed {seed} {key}: {f.drops}/{f.grasps} dropped "
                  f"{dict(f.drops_by_driver)}, true fz max {f.max_fz_true_n:.2f}, est "
                  f"{f.max_fz_est_n:.2f}, {f.commands} commands", flush=True)
            res.setdefault(key, ae.ModeFigures(key)).add(f)
    off = res["off"].drops
    for key, f in res.items():
        by = Counter(f.drops_by_driver)
        print(f"{key:40} dropped {f.drops:3}/{f.grasps} {dict(by)}  true fz max "
              f"{f.max_fz_true_n:.2f} N (> ceiling {f.over_ceiling_s:.3f} s), est max "
              f"{f.max_fz_est_n:.2f}, {f.commands} commands"
              + (f", cut {100 * (1 - f.drops / off):.0f} %" if off and key != "off" else ""))


if __name__ == "__main__":
    main()
