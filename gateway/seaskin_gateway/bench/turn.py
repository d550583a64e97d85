"""What one live turn of the pipeline costs: CPU per :meth:`Pipeline.process` call.

Turns of 2, 8, 24 and 72 samples (2 fingers × 1, 4 × 2, 2 × 12, 4 × 18: a turn per
sample at full load, up to a full 4 ms budget at 8,000 frames/s and beyond), after the
baselines have settled, with three estimates: a trivial one (zeros: the pipeline alone),
one model for every finger, and a model per finger (the given models round robin, one
ONNX call per distinct model a turn). Beside each, the same model calls on the same
images alone (what the floor spends a turn): the pipeline's own cost is the difference.
Each figure is the best of ``rounds`` rounds of ``calls`` calls, CPU time of this process.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

TURNS = ((2, 1), (4, 2), (2, 12), (4, 18))  # (fingers, samples per finger)
RATE_HZ = 1000.0


@dataclass(frozen=True)
class TurnCost:
    estimate: str  # "trivial", "one model", "a model per finger"
    fingers: int
    samples: int
    pipeline_us: float  # CPU a Pipeline.process call
    models_us: float  # CPU of the same model calls alone


def _turn(fingers: int, per: int, t0: float, rng: np.random.Generator) -> object:
    from ..core.assemble import SampleArrays

    n = fingers * per
    node = np.tile(np.arange(fingers, dtype=np.int64), per)  # completion order
    k = np.repeat(np.arange(per), fingers)
    counts = (2**21 + rng.normal(0.0, 3.0, (n, 8))).astype(np.int64)
    return SampleArrays(node, (k % 256).astype(np.int64), t0 + k / RATE_HZ + node * 1e-5,
                        counts, np.zeros((n, 8), bool))


def _cpu_us(fn: Callable[[object], object], args: Sequence[object]) -> float:
    c0 = time.process_time_ns()
    for a in args:
        fn(a)
    return (time.process_time_ns() - c0) / len(args) / 1e3


def turn_costs(models: Sequence[Path], *, rounds: int = 5, calls: int = 200,
               ) -> list[TurnCost]:
    from ..config_files import load_gateway_config, load_skin
    from ..core.flags import OodCheck
    from ..core.gateway_config import FingerConfig
    from ..core.pipeline import FingerModel, Pipeline
    from ..onnx_session import open_estimator

    skin = load_skin()
    base = load_gateway_config()
    loaded: dict[Path, FingerModel] = {}

    def model(p: Path) -> FingerModel:
        if p not in loaded:
            est = open_estimator(p, [skin], threads=1, batch=base.model.batch, verify=False)
            loaded[p] = FingerModel(est.run, OodCheck.from_stats(
                est.card.input_stats, len(skin.taxels), str(p)), est.card.name, est.sha256)
        return loaded[p]

    def zeros(images: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
        return np.zeros((images.shape[0], 4))

    kinds: list[tuple[str, Callable[[int], FingerModel]]] = [
        ("trivial", lambda k: FingerModel(zeros)),
        ("one model", lambda k: model(models[0])),
        ("a model per finger", lambda k: model(models[k % len(models)]))]
    rng = np.random.default_rng(0)
    out = []
    for fingers, per in TURNS:
        cfg = dataclasses.replace(base, fingers=tuple(
            FingerConfig(f"f{k}", k, skin) for k in range(fingers)))
        runs = []
        for name, pick in kinds:
            fm = {f"f{k}": pick(k) for k in range(fingers)}
            pipe = Pipeline(cfg, fm)
            t = 0.0
            while any(f.baseline.state != "settled" for f in pipe.fingers) or t < 1.0:
                pipe.process(_turn(fingers, per, t, rng))  # type: ignore[arg-type]
                t += per / RATE_HZ
            distinct = list({id(m): m for m in fm.values()}.values())
            shape = pipe.fingers[0].fmap.image_shape
            images = np.zeros((max(1, fingers * per // len(distinct)), *shape), np.float32)
            runs.append(_Run(name, pipe, t, distinct, images))
        for _ in range(rounds):  # the estimates interleaved, round by round
            for r in runs:
                turns = []
                for _ in range(calls):
                    turns.append(_turn(fingers, per, r.t, rng))
                    r.t += per / RATE_HZ
                r.pipeline_us = min(r.pipeline_us, _cpu_us(r.pipe.process, turns))
                if r.name != "trivial":
                    r.models_us = min(r.models_us, _cpu_us(
                        lambda x, ms=r.models: [m.estimate(x) for m in ms],  # type: ignore[misc]
                        [r.images] * calls))
        out += [TurnCost(r.name, fingers, fingers * per, r.pipeline_us,
                         0.0 if r.name == "trivial" else r.models_us) for r in runs]
    return out


@dataclass
class _Run:
    name: str
    pipe: Any
    t: float
    models: list[Any]
    images: npt.NDArray[np.float32]
    pipeline_us: float = math.inf
    models_us: float = math.inf
