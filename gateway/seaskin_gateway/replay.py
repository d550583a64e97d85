"""Offline replay: a CAN log through the pipeline into a file sink. Used by the
``replay`` and ``bench`` commands."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from .core.estimate import Estimator
from .core.gateway_config import GatewayConfig
from .engine import build_engine
from .logs import CanLog
from .sinks.jsonl_out import open_output

Progress = Callable[[int, int], None]


def replay_log(log_path: str | Path, out_path: str | Path, cfg: GatewayConfig, *,
               estimator: Estimator | None = None, progress: Progress | None = None,
               batch_frames: int = 16384, progress_s: float = 2.0,
               channel: str | None = None) -> dict[str, int]:
    """Replay ``log_path`` (its ``channel``: see :class:`CanLog`) into ``out_path``;
    returns the counters."""
    can_log = CanLog(log_path, channel=channel)
    eng = build_engine(cfg, estimator)
    sink = open_output(out_path, cfg)
    asm, pipe = eng.assembler, eng.pipeline
    next_report = time.monotonic() + progress_s
    try:
        for batch in can_log.batches(batch_frames):
            asm.push_batch(batch, eng.decoder)
            pipe.push_status(asm.take_status())
            depth = asm.take_depth()
            pipe.push_depth(depth)
            sink.on_depth(depth)
            sink.on_wrenches(pipe.process(asm.take_arrays()))
            if progress is not None and time.monotonic() >= next_report:
                c = asm.counters()
                progress(c.frames, c.samples)
                next_report += progress_s
        asm.flush()
        sink.on_wrenches(pipe.process(asm.take_arrays()))
    finally:
        sink.close()
    counters = asm.counters().as_dict()
    counters["unconfigured_samples"] = pipe.unconfigured
    counters.update(can_log.counts.as_dict())
    return counters
