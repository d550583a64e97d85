"""CAN log files → frame batches → sample arrays (the offline edge of the assembler).

::

    from seaskin_gateway.logs import read_samples
    log = read_samples("dive.blf")          # any python-can log suffix
    log.samples.counts      # int64  [N, 8]  ADC counts, channel order ch0..ch7
    log.samples.saturated   # bool   [N, 8]
    log.samples.node, .seq  # int64  [N]
    log.samples.t           # float64 [N] bus time of each sample's earliest frame
    log.depth.t, .pressure_pa, .temperature_c, .sensor_fault   # every DEPTH frame
    log.status              # list[SkinStatus], every SKIN_STATUS frame
    log.counters            # AssemblyCounters: frames, samples, dropped, …
    log.samples.for_node(0) # the SampleArrays of one node

Replay and dataset building read logs through :func:`iter_log_batches` and feed the same
:class:`~seaskin_gateway.core.assemble.Assembler` the live gateway uses.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from .core.assemble import (
    Assembler,
    AssemblyCounters,
    DepthArrays,
    SampleArrays,
    concat_samples,
)
from .core.errors import DataError
from .core.framebatch import BatchDecoder, FrameBatch
from .core.icd import Icd, load_icd
from .core.types import SkinStatus


@dataclass(frozen=True)
class LogSamples:
    samples: SampleArrays
    depth: DepthArrays
    status: list[SkinStatus]
    counters: AssemblyCounters
    source: str = ""


def iter_log_batches(path: str | Path, batch_frames: int = 65536) -> Iterator[FrameBatch]:
    """A python-can log (suffix picks the reader) as FrameBatches of up to ``batch_frames``."""
    import can

    p = Path(path)
    if not p.exists():
        raise DataError(f"{p}: log file not found")
    if p.suffix.lower() == ".blf":
        from .blf import iter_blf_batches  # numpy over the BLF's CAN objects

        yield from iter_blf_batches(p, batch_frames)
        return
    try:
        # .asc gives times relative to its start unless told otherwise
        kwargs = {"relative_timestamp": False} if p.suffix.lower() == ".asc" else {}
        reader = can.LogReader(str(p), **kwargs)
    except ValueError as exc:
        raise DataError(f"{p}: cannot read this log: {exc}") from None
    ids: list[int] = []
    datas: list[bytes] = []
    dlcs: list[int] = []
    ts: list[float] = []
    valid: list[bool] = []
    try:
        for m in reader:
            data = bytes(m.data)
            ok = not (m.is_error_frame or m.is_remote_frame or m.is_extended_id)
            ids.append(m.arbitration_id if ok else 0)
            dlcs.append(len(data))
            datas.append(data if len(data) == 8 else data[:8].ljust(8, b"\0"))
            ts.append(m.timestamp)
            valid.append(ok)
            if len(ids) >= batch_frames:
                yield FrameBatch.from_columns(ids, datas, dlcs, ts, valid)
                ids, datas, dlcs, ts, valid = [], [], [], [], []
    except (OSError, ValueError, EOFError) as exc:
        raise DataError(f"{p}: log is corrupt or truncated: {exc}") from None
    finally:
        stop = getattr(reader, "stop", None)
        if stop is not None:
            stop()
    if ids:
        yield FrameBatch.from_columns(ids, datas, dlcs, ts, valid)


def read_samples(path: str | Path, icd: Icd | None = None, *, window: int = 4,
                 gap_s: float = 0.1) -> LogSamples:
    """Every complete sample, DEPTH and SKIN_STATUS reading of a log, and the counters."""
    icd = icd if icd is not None else load_icd()
    decoder = BatchDecoder(icd)
    asm = Assembler(icd, window=window, gap_s=gap_s)
    parts: list[SampleArrays] = []
    for batch in iter_log_batches(path):
        asm.push_batch(batch, decoder)
        parts.append(asm.take_arrays())
    asm.flush()
    parts.append(asm.take_arrays())
    return LogSamples(concat_samples(parts), DepthArrays.from_readings(asm.take_depth()),
                      asm.take_status(), asm.counters(), str(path))
