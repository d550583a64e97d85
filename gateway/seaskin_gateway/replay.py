"""Offline replay: a CAN log through the pipeline into a file sink. Used by the
``replay`` and ``bench`` commands."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from .core import schema
from .core.assemble import Assembler
from .core.estimate import Estimator
from .core.flags import BIT
from .core.framebatch import BatchDecoder
from .core.gateway_config import GatewayConfig
from .core.pipeline import Pipeline, WrenchBatch
from .core.types import DepthReading, Flag
from .engine import Engine, build_engine
from .logs import CanLog
from .service import finger_statuses
from .sinks.base import Sink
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
    clock = _BusClock(cfg.zenoh.status_period_s)

    def out(batch: WrenchBatch) -> None:
        nonlocal no_model
        sink.on_wrenches(batch)
        if len(batch):
            clock.tick(float(batch.t[-1]), eng, sink)
        lacking = (batch.flags & _NO_MODEL) != 0
        if lacking.any():
            no_model += int(lacking.sum())
            for _, _, text in eng.models.alarms(batch):
                log.warning("alarm: %s", text)

    try:
        def before(depth: list[DepthReading]) -> None:
            sink.on_depth(depth)
            eng.take_serials()

        for batch in turns(can_log, asm, eng.decoder, pipe, batch_frames=batch_frames,
                           before=before):
            out(batch)
            if progress is not None and time.monotonic() >= next_report:
                c = asm.counters()
                progress(c.frames, c.samples)
                next_report += progress_s
        if clock.last is not None:
            clock.report(clock.last, eng, sink)
    finally:
        sink.close()
    counters = asm.counters().as_dict()
    counters["unconfigured_samples"] = pipe.unconfigured
    counters.update(can_log.counts.as_dict())
    counters["no_model_samples"] = no_model
    return counters


def turns(can_log: CanLog, asm: Assembler, decoder: BatchDecoder, pipe: Pipeline, *,
          batch_frames: int = 16384,
          before: Callable[[list[DepthReading]], object] | None = None,
          ) -> Iterator[WrenchBatch]:
    """The offline turn over a log: each batch of frames into the assembler, its
    statuses and depth readings into the pipeline, ``before(depth)`` (e.g. writing the
    readings, taking the skins' serials so a finger's model is chosen before its
    samples), then its complete samples processed; last the assembler flushed and its
    remaining samples processed. Yields each turn's wrenches."""
    for batch in can_log.batches(batch_frames):
        asm.push_batch(batch, decoder)
        pipe.push_status(asm.take_status())
        depth = asm.take_depth()
        pipe.push_depth(depth)
        if before is not None:
            before(depth)
        yield pipe.process(asm.take_arrays())
    asm.flush()
    yield pipe.process(asm.take_arrays())


class _BusClock:
    """Status and health into the replay's output every ``period_s`` of the log's bus
    time, as the live gateway writes them (at the batch's newest sample)."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.first: float | None = None
        self.last: float | None = None
        self.due = 0.0

    def tick(self, t: float, eng: Engine, sink: Sink) -> None:
        if self.first is None:
            self.first = self.due = t
        self.last = t
        if t >= self.due:
            self.report(t, eng, sink)
            self.due = t + self.period_s

    def report(self, t: float, eng: Engine, sink: Sink) -> None:
        sink.on_status(finger_statuses(eng, t, {}))
        counters = eng.assembler.counters().as_dict()
        counters["unconfigured_samples"] = eng.pipeline.unconfigured
        sink.on_health(schema.health_payload(
            vehicle=eng.cfg.vehicle, uptime_s=t - (self.first or t), counters=counters,
            rates_hz={}, latency_ms={}, model=eng.models.health()))
