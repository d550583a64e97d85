"""Assembling the gateway from its config: the ICD, the models, the pipeline.

Shared by ``run``, ``replay`` and ``bench`` so that all three process samples the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

from .core.assemble import Assembler
from .core.estimate import Estimator
from .core.framebatch import BatchDecoder
from .core.gateway_config import GatewayConfig
from .core.icd import Icd, load_icd
from .core.pipeline import Pipeline
from .model_library import ModelChooser, load_estimator

__all__ = ["Engine", "build_engine", "load_estimator"]


@dataclass
class Engine:
    cfg: GatewayConfig
    icd: Icd
    models: ModelChooser
    pipeline: Pipeline
    assembler: Assembler
    decoder: BatchDecoder

    @property
    def estimator(self) -> Estimator | None:
        """The one model of every finger (``[model] path``); None with a model folder."""
        return self.models.single

    def take_serials(self) -> None:
        """Skin serials the assembler completed: each finger's model follows its skin."""
        serials = self.assembler.take_serials()
        if serials:
            self.models.on_serials(serials, self.pipeline)


def build_engine(cfg: GatewayConfig, estimator: Estimator | None = None) -> Engine:
    """``estimator``: one model for every finger, instead of the config's models."""
    icd = load_icd()
    models = ModelChooser(cfg, estimator)
    pipe = Pipeline(cfg, models.initial(), icd=icd)
    asm = Assembler(icd, window=cfg.bus.window, gap_s=cfg.bus.gap_s)
    return Engine(cfg, icd, models, pipe, asm, BatchDecoder(icd))
