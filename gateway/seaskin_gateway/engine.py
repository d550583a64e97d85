"""Assembling the gateway from its config: the ICD, the estimator, the pipeline.

Shared by ``run``, ``replay`` and ``bench`` so that all three process samples the same way.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from .core.assemble import Assembler
from .core.errors import ModelError
from .core.estimate import Estimator
from .core.flags import OodCheck
from .core.framebatch import BatchDecoder
from .core.gateway_config import GatewayConfig
from .core.icd import Icd, load_icd
from .core.pipeline import Pipeline
from .onnx_session import open_estimator

log = logging.getLogger(__name__)


@dataclass
class Engine:
    cfg: GatewayConfig
    icd: Icd
    estimator: Estimator
    pipeline: Pipeline
    assembler: Assembler
    decoder: BatchDecoder


def load_estimator(cfg: GatewayConfig) -> Estimator:
    if cfg.model.path is None:
        raise ModelError(f"{cfg.source or '<config>'}: no [model] path; give one or --model")
    return open_estimator(cfg.model.path, [f.skin for f in cfg.fingers],
                          threads=cfg.model.threads, batch=cfg.model.batch,
                          verify=cfg.model.verify_sha256)


def build_engine(cfg: GatewayConfig, estimator: Estimator | None = None) -> Engine:
    icd = load_icd()
    est = estimator if estimator is not None else load_estimator(cfg)
    n = len(cfg.fingers[0].skin.taxels)
    ood = OodCheck.from_stats(est.card.input_stats, n, str(est.model_path))
    if ood is None and cfg.flags.ood:
        log.warning("%s: the model card has no OOD statistics; out_of_distribution is "
                    "never set", est.model_path)
    pipe = Pipeline(cfg, est.run, ood=ood, icd=icd)
    asm = Assembler(icd, window=cfg.bus.window, gap_s=cfg.bus.gap_s)
    return Engine(cfg, icd, est, pipe, asm, BatchDecoder(icd))
