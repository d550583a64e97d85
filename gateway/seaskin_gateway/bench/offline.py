"""Offline benchmark: replaying a BLF dive log with inference and MCAP output.

Measured in one run, on the same log and model:

* **ceiling**: python-can's BLF read rate ÷ 4 frames a sample, combined with
  onnxruntime's batch-64 inference rate: 1 / (4 / read_rate + 1 / infer_rate);
* **straightforward loop**: cantools decode per frame, a dict to assemble samples, the
  feature map per sample, one onnxruntime call per sample, ``json.dumps`` per sample
  to a .jsonl file;
* **the gateway's replay** (:func:`seaskin_gateway.replay.replay_log`) to MCAP.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.features import FeatureMap
from ..core.gateway_config import GatewayConfig
from ..core.icd import default_dbc_path, load_icd
from ..engine import load_estimator
from ..replay import replay_log


@dataclass(frozen=True)
class OfflineFigures:
    frames: int
    samples: int
    blf_frames_per_s: float
    infer_samples_per_s: float
    ceiling_samples_per_s: float
    straightforward_samples_per_s: float
    replay_samples_per_s: float

    @property
    def vs_straightforward(self) -> float:
        return self.replay_samples_per_s / self.straightforward_samples_per_s

    @property
    def vs_ceiling(self) -> float:
        return self.replay_samples_per_s / self.ceiling_samples_per_s


def blf_read_rate(log: Path) -> tuple[float, int]:
    import can

    t0 = time.perf_counter()
    n = 0
    for _ in can.BLFReader(str(log)):
        n += 1
    return n / (time.perf_counter() - t0), n


def inference_rate(cfg: GatewayConfig, batch: int = 64, min_s: float = 1.0) -> float:
    est = load_estimator(cfg)
    shape = (batch, *[int(d or 1) for d in est.card.input_shape[1:]])
    x = np.random.default_rng(0).normal(0, 0.01, shape).astype(np.float32)
    est._run(x)  # warm-up
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < min_s:
        est._run(x)
        n += batch
    return n / (time.perf_counter() - t0)


def straightforward(log: Path, out: Path, cfg: GatewayConfig,
                    max_samples: int | None = None) -> int:
    """The loop a first version would be: per frame, per sample, no batching.

    Stops after ``max_samples`` (a prefix of the same log: it is slow)."""
    import can
    import cantools

    db: Any = cantools.database.load_file(str(default_dbc_path()))
    icd = load_icd()
    est = load_estimator(cfg)
    skin = cfg.fingers[0].skin
    fmap = FeatureMap(skin, icd.volts_per_count)
    nodes = {f.node for f in cfg.fingers}
    pending: dict[tuple[int, int], dict[str, Any]] = {}
    tare: dict[int, list[np.ndarray]] = {n: [] for n in nodes}
    base: dict[int, np.ndarray] = {}
    n = 0
    with open(out, "w", encoding="utf-8") as f:
        for msg in can.BLFReader(str(log)):
            kind = icd.kind(msg.arbitration_id)
            if kind != "taxel":
                continue
            node, part = icd.taxel[msg.arbitration_id]
            sig: dict[str, int] = db.decode_message(msg.arbitration_id, bytes(msg.data),
                                                    scaling=False)
            key = (node, sig["seq"])
            p = pending.setdefault(key, {"t": msg.timestamp, "parts": {}})
            p["parts"][part] = sig
            if len(p["parts"]) < 4 or node not in nodes:
                continue
            del pending[key]
            counts = [p["parts"][k // 2][f"ch{k}"] for k in range(8)]
            raw_v = fmap.volts(counts)
            tv = fmap.taxel_volts(raw_v)
            if node not in base:
                tare[node].append(tv)
                b = np.mean(tare[node], axis=0)
                if len(tare[node]) >= 250:
                    base[node] = b
            else:
                b = base[node]
            img = fmap.image(tv - b)[None]
            w = est._run(img)[0]
            f.write(json.dumps({"t": p["t"], "node": node, "seq": sig["seq"],
                                "raw_v": raw_v.tolist(), "taxel_v": (tv - b).tolist(),
                                "wrench": dict(zip(("fx", "fy", "fz", "tz"),
                                                   map(float, w), strict=True))}) + "\n")
            n += 1
            if max_samples is not None and n >= max_samples:
                break
    return n


def run_offline(log: Path, cfg: GatewayConfig, tmp: Path, say: Any = print,
                simple_samples: int = 10_000) -> OfflineFigures:
    """One round of every figure, interleaved (so a load change hits them all alike)."""
    blf, frames = blf_read_rate(log)
    infer = inference_rate(cfg)
    t0 = time.perf_counter()
    n_simple = straightforward(log, tmp / "straightforward.jsonl", cfg, simple_samples)
    simple = n_simple / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    counters = replay_log(log, tmp / "replay.mcap", cfg)
    replay = counters["samples"] / (time.perf_counter() - t0)
    ceiling = 1.0 / (4.0 / blf + 1.0 / infer)
    say(f"  round: read {blf:,.0f} frames/s, infer {infer:,.0f}/s, ceiling {ceiling:,.0f}/s, "
        f"straightforward {simple:,.0f}/s, replay {replay:,.0f} samples/s")
    return OfflineFigures(frames, counters["samples"], blf, infer, ceiling, simple, replay)


def best_offline(log: Path, cfg: GatewayConfig, tmp: Path, *, rounds: int = 3,
                 say: Any = print) -> OfflineFigures:
    """Each figure's best over ``rounds`` (a shared machine's load only ever slows)."""
    runs = [run_offline(log, cfg, tmp, say) for _ in range(max(1, rounds))]
    blf = max(r.blf_frames_per_s for r in runs)
    infer = max(r.infer_samples_per_s for r in runs)
    return OfflineFigures(runs[0].frames, runs[0].samples, blf, infer,
                          1.0 / (4.0 / blf + 1.0 / infer),
                          max(r.straightforward_samples_per_s for r in runs),
                          max(r.replay_samples_per_s for r in runs))
