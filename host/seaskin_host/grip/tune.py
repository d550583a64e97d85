"""Choosing the slip detector's defaults on the TUNING seeds only (never the evaluation's).

    python -m seaskin_host.grip.tune [--scenarios 3] [--grasps 20] [key=value …]

Simulates scenarios of seeds 1, 2, … (``evaluate.TUNING_SEEDS``), runs them once through
the gateway's Pipeline (cached in build/grip-tune), then re-runs the detector with the
[grip] defaults and each ``key=value`` override over the cached output and prints the
figures (the same scoring as ``seaskin-host grip evaluate``).
"""

from __future__ import annotations

import argparse
import dataclasses
import pickle
from pathlib import Path
from typing import Any

from . import evaluate as ev


def cached(seed: int, grasps: int, cache: Path, cfg: Any, models: Any) -> tuple[Any, ...]:
    path = cache / f"seed{seed}-g{grasps}.pkl"
    if path.exists():
        with open(path, "rb") as f:
            return tuple(pickle.load(f))
    sc = ev.scenario(seed, grasps)
    wb, _ = ev.run_scenario(sc, seed, cfg, models)
    slips, holds = ev.truth_of(sc)
    cache.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        pickle.dump((wb, slips, holds), f)
    return wb, slips, holds


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--scenarios", type=int, default=3)
    p.add_argument("--grasps", type=int, default=20)
    p.add_argument("--models", type=Path, default=Path("models"))
    p.add_argument("--cache", type=Path, default=Path("build/grip-tune"))
    p.add_argument("overrides", nargs="*")
    a = p.parse_args()
    from seaskin_gateway.core.grip import FrictionCone
    from seaskin_sim.engine import node_serial

    cfg = ev.gateway_config(a.models)
    models = ev.finger_models(cfg, a.models, [node_serial(ev.SERIAL, n)
                                              for n in range(ev.NODES)])
    seeds = list(ev.TUNING_SEEDS)[:a.scenarios]
    runs = [cached(s, a.grasps, a.cache, cfg, models) for s in seeds]
    variants: list[tuple[str, Any]] = [("defaults", cfg.grip)]
    for o in a.overrides:
        grip = cfg.grip
        for kv in o.split(","):
            k, v = kv.split("=")
            typ = type(getattr(grip, k))  # bool("false") is True: parse it
            val = v.lower() in ("1", "true", "yes") if typ is bool else typ(v)
            grip = dataclasses.replace(grip, **{k: val})
        variants.append((o, grip))
    figs: dict[str, ev.DetectorFigures] = {}
    for wb, slips, holds in runs:
        res: dict[str, Any] = {}
        for name, grip in variants:
            res[name] = ev.detect_offline(wb, cfg, grip)
        cone = FrictionCone(len(cfg.fingers), mu=cfg.grip.mu, min_fz=cfg.grip.min_fz)
        res["friction cone"] = cone.update(wb.t, ev.finger_index(wb, cfg),
                                           wb.wrench_filtered, wb.contact)
        ev.score(wb, res, slips, holds, cfg, figs)
    ctx = ev.EvalContext(a.grasps * len(seeds), seeds, a.models, a.cache, print, figs)
    print("\n".join(ev.detection_section(ctx).lines))


if __name__ == "__main__":
    main()
