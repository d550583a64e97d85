"""The grip stage's CPU share, A/B interleaved in one process (a benchmark, not a test).

    python -m seaskin_host.grip.cost [--blocks 60] [--before REV] [--model models/seed7-cnn]

Pipelines with grip off and grip on (and, with ``--before REV``, grip on with the slip
detector of ``core/grip.py`` at that git revision, loaded beside this one) run the
bench's loaded turns (``seaskin_gateway.bench.grip``: 2 fingers × 12 samples, 4 × 2,
4 × 18, every finger in contact) in round-robin blocks of 20 calls, so a load that
drifts (other processes on the machine) falls on every pipeline alike; per pipeline the
process CPU of its calls is summed. Prints each grip-on pipeline's CPU against grip off
(the summed ratio, and the median of the blocks' ratios).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

BLOCK = 20


def _module_at(rev: str) -> Any:
    src = subprocess.run(["git", "show", f"{rev}:gateway/seaskin_gateway/core/grip.py"],
                         check=True, capture_output=True, text=True, timeout=30).stdout
    path = Path(tempfile.mkdtemp()) / "grip_before.py"
    path.write_text(src, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("seaskin_gateway.core._grip_before", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--blocks", type=int, default=60)
    p.add_argument("--before", default="")
    p.add_argument("--model", type=Path, default=Path("models/seed7-cnn"))
    a = p.parse_args()
    import seaskin_gateway.core.pipeline as pl
    from seaskin_gateway.bench import grip as bg
    from seaskin_gateway.config_files import load_gateway_config, load_skin
    from seaskin_gateway.core import grip as now
    from seaskin_gateway.core.flags import OodCheck
    from seaskin_gateway.core.gateway_config import FingerConfig
    from seaskin_gateway.onnx_session import open_estimator

    variants: list[tuple[str, bool, Any]] = [("off", False, now), ("on", True, now)]
    if a.before:
        variants.insert(1, (f"on@{a.before}", True, _module_at(a.before)))
    skin = load_skin()
    base = load_gateway_config()
    est = open_estimator(a.model, [skin], threads=1, batch=base.model.batch, verify=False)
    fm = pl.FingerModel(est.run, OodCheck.from_stats(est.card.input_stats, len(skin.taxels),
                                                     str(a.model)), est.card.name, est.sha256)
    print(f"load average {os.getloadavg()[0]:.1f}", flush=True)
    make_grip = pl.make_grip
    loaded: Any = bg._loaded_turn  # SampleArrays (typed object there)
    for fingers, per in bg.GRIP_TURNS:
        cfg = dataclasses.replace(base, fingers=tuple(
            FingerConfig(f"f{k}", k, skin) for k in range(fingers)))
        runs: dict[str, list[Any]] = {}
        for name, on, mod in variants:
            pl.make_grip = mod.make_grip
            c = dataclasses.replace(cfg, grip=dataclasses.replace(cfg.grip, enabled=on))
            pipe = pl.Pipeline(c, fm)
            rng = np.random.default_rng(0)
            t = 0.0
            while any(f.baseline.state != "settled" for f in pipe.fingers) or t < 1.0:
                pipe.process(loaded(fingers, per, t, rng, False))
                t += per / bg.RATE_HZ
            for _ in range(100):  # into contact, past min_hold_s
                pipe.process(loaded(fingers, per, t, rng, True))
                t += per / bg.RATE_HZ
            runs[name] = [pipe, t, rng, []]
        pl.make_grip = make_grip
        for _ in range(a.blocks):
            for r in runs.values():
                turns = []
                for _ in range(BLOCK):
                    turns.append(loaded(fingers, per, r[1], r[2], True))
                    r[1] += per / bg.RATE_HZ
                c0 = time.process_time_ns()
                for x in turns:
                    r[0].process(x)
                r[3].append(time.process_time_ns() - c0)
        off = runs["off"][3]
        n = a.blocks * BLOCK
        line = [f"{fingers * per} ({fingers}f): off {sum(off) / n / 1e3:,.0f} µs"]
        for name, r in runs.items():
            if name == "off":
                continue
            med = statistics.median(x / y for x, y in zip(r[3], off, strict=True))
            line.append(f"{name} {sum(r[3]) / n / 1e3:,.0f} µs = {sum(r[3]) / sum(off):.3f}× "
                        f"(blocks' median {med:.3f}×)")
        print("   ".join(line), flush=True)
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
