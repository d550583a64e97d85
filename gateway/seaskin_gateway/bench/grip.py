"""What the grip stage costs: CPU of Pipeline.process with grip on (the slip detector)
against grip off, the same turns, one model for every finger, in the same run.

Turns of 2 fingers × 12 samples and 4 × 2 (the live turn sizes of ``bench.turn``) after
the baselines settled, every finger in contact under a load with noise (the detector's
busiest path: margins, band energy, pattern, state), the runs interleaved round by
round; each figure the best of ``rounds`` rounds of ``calls`` calls.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .turn import RATE_HZ, _cpu_us

GRIP_TURNS = ((2, 12), (4, 2), (4, 18))
LOAD_COUNTS = (6000, 6000, 3000, -1500, 2500, -1200, 2200, 0)  # a grasp, per channel


@dataclass(frozen=True)
class GripCost:
    fingers: int
    samples: int
    off_us: float  # CPU a Pipeline.process call, grip disabled
    on_us: float  # with the slip detector

    @property
    def ratio(self) -> float:
        return self.on_us / self.off_us


def _loaded_turn(fingers: int, per: int, t0: float, rng: np.random.Generator,
                 load: bool) -> object:
    from ..core.assemble import SampleArrays

    n = fingers * per
    node = np.tile(np.arange(fingers, dtype=np.int64), per)
    k = np.repeat(np.arange(per), fingers)
    counts = 2**21 + rng.normal(0.0, 3.0, (n, 8))
    if load:
        counts += np.asarray(LOAD_COUNTS) * (1.0 + 0.05 * np.sin(t0 * 7.0))
    return SampleArrays(node, (k % 256).astype(np.int64), t0 + k / RATE_HZ + node * 1e-5,
                        counts.astype(np.int64), np.zeros((n, 8), bool))


def grip_costs(model: Path, *, rounds: int = 5, calls: int = 200) -> list[GripCost]:
    from ..config_files import load_gateway_config, load_skin
    from ..core.flags import OodCheck
    from ..core.gateway_config import FingerConfig
    from ..core.pipeline import FingerModel, Pipeline
    from ..onnx_session import open_estimator

    skin = load_skin()
    base = load_gateway_config()
    est = open_estimator(model, [skin], threads=1, batch=base.model.batch, verify=False)
    fm = FingerModel(est.run, OodCheck.from_stats(est.card.input_stats, len(skin.taxels),
                                                  str(model)), est.card.name, est.sha256)
    rng = np.random.default_rng(0)
    out = []
    for fingers, per in GRIP_TURNS:
        cfg = dataclasses.replace(base, fingers=tuple(
            FingerConfig(f"f{k}", k, skin) for k in range(fingers)))
        pipes: list[_Run] = []
        for on in (False, True):
            c = dataclasses.replace(cfg, grip=dataclasses.replace(cfg.grip, enabled=on))
            pipe = Pipeline(c, fm)
            t = 0.0
            while any(f.baseline.state != "settled" for f in pipe.fingers) or t < 1.0:
                pipe.process(_loaded_turn(fingers, per, t, rng, False))  # type: ignore[arg-type]
                t += per / RATE_HZ
            for _ in range(100):  # into contact, past min_hold_s
                pipe.process(_loaded_turn(fingers, per, t, rng, True))  # type: ignore[arg-type]
                t += per / RATE_HZ
            pipes.append(_Run(pipe, t))
        for _ in range(rounds):
            for p in pipes:
                turns = []
                for _ in range(calls):
                    turns.append(_loaded_turn(fingers, per, p.t, rng, True))
                    p.t += per / RATE_HZ
                p.us = min(p.us, _cpu_us(p.pipe.process, turns))
        out.append(GripCost(fingers, fingers * per, pipes[0].us, pipes[1].us))
    return out


@dataclass
class _Run:
    pipe: Any
    t: float
    us: float = math.inf
