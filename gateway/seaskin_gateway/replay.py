"""Offline replay: a CAN log through the pipeline into a file sink. Used by the
``replay`` and ``bench`` commands."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path

from .core.estimate import Estimator
from .core.flags import BIT
from .core.gateway_config import GatewayConfig
from .core.pipeline import WrenchBatch
from .core.types import Flag
from .engine import build_engine
from .logs import CanLog
from .sinks.jsonl_out import open_output

Progress = Callable[[int, int], None]
log = logging.getLogger(__name__)
_NO_MODEL = BIT[Flag.NO_MODEL]


def replay_log(log_path: str | Path, out_path: str | Path, cfg: GatewayConfig, *,
               estimator: Estimator | None = None, progress: Progress | None = None,
               batch_frames: int = 16384, progress_s: float = 2.0,
               channel: str | None = None) -> dict[str, int]:
    """Replay ``log_path`` (its ``channel``: see :class:`CanLog`) into ``out_path``;
    returns the counters (``no_model_samples``: samples of fingers that had no model)."""
    can_log = CanLog(log_path, channel=channel)
    eng = build_engine(cfg, estimator)
    sink = open_output(out_path, cfg)
    asm, pipe = eng.assembler, eng.pipeline
    next_report = time.monotonic() + progress_s
    no_model = 0

    def out(batch: WrenchBatch) -> None:
        nonlocal no_model
        sink.on_wrenches(batch)
        lacking = (batch.flags & _NO_MODEL) != 0
        if lacking.any():
            no_model += int(lacking.sum())
            for _, _, text in eng.models.alarms(batch):
                log.warning("alarm: %s", text)

    try:
        for batch in can_log.batches(batch_frames):
            asm.push_batch(batch, eng.decoder)
            pipe.push_status(asm.take_status())
            depth = asm.take_depth()
            pipe.push_depth(depth)
            sink.on_depth(depth)
            eng.take_serials()
            out(pipe.process(asm.take_arrays()))
            if progress is not None and time.monotonic() >= next_report:
                c = asm.counters()
                progress(c.frames, c.samples)
                next_report += progress_s
        asm.flush()
        out(pipe.process(asm.take_arrays()))
    finally:
        sink.close()
    counters = asm.counters().as_dict()
    counters["unconfigured_samples"] = pipe.unconfigured
    counters.update(can_log.counts.as_dict())
    counters["no_model_samples"] = no_model
    return counters
