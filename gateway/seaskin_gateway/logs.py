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
    log.serials             # {node: serial}: each node's last skin serial (SKIN_ID frames)
    log.counters            # AssemblyCounters: frames, samples, dropped, …
    log.samples.for_node(0) # the SampleArrays of one node

Replay and dataset building read logs through :class:`CanLog` and feed the same
:class:`~seaskin_gateway.core.assemble.Assembler` the live gateway uses.

The ICD is classic CAN on one channel. A log with more channels is read on one (the
first it names, or ``channel``: the name python-can gives it, ``0``/``1`` in BLF and ASC,
``can0`` in candump logs) and the frames of the others are counted and left out; so are
CAN FD frames. A log that cannot be read (unknown or foreign format, a reader that is not
installed, candump's screen output) is a :class:`DataError` naming the format and what is
supported; a BLF cut short is read up to the cut, with a warning and the count.
"""

from __future__ import annotations

import gzip
import importlib.util
import logging
import re
import sqlite3
import struct
import zlib
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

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

log = logging.getLogger(__name__)


SUPPORTED = (".asc", ".blf", ".csv", ".db", ".log", ".mf4", ".trc")  # python-can reads them
_SUPPORTED_TEXT = (".blf, .asc, .log (candump -l/-L), .csv, .trc, .db (python-can SQLite), "
                   ".mf4 (needs asammdf); any of them .gz")
_NO_CHANNELS = (".csv", ".db")  # python-can's CSV and SQLite logs record no channel
# what python-can's readers raise on a file they cannot parse
_PARSE_ERRORS = (OSError, ValueError, EOFError, IndexError, KeyError, struct.error,
                 sqlite3.Error, zlib.error)
_PLAIN_CANDUMP = re.compile(rb"^\s*(\(\d+\.\d+\)\s+)?\S+\s+[0-9A-Fa-f]{1,8}\s+\[\d+\]")


@dataclass
class LogCounts:
    """Which frames of a log are ICD frames, classic CAN on one channel (``channel``, or
    the first one the log names), and what it held besides (filled while it is read)."""

    frames: int = 0  # frames handed on (classic CAN, the channel read)
    fd_frames: int = 0  # CAN FD frames left out: the ICD is classic CAN
    per_channel: Counter[str] = field(default_factory=Counter)  # every frame, by channel
    channel: str | None = None  # the channel read (None: the log names none)
    truncated: str = ""  # why the log ends early, "" if it does not

    @property
    def other_channel_frames(self) -> int:
        return sum(n for ch, n in self.per_channel.items() if ch != self.channel)

    def as_dict(self) -> dict[str, int]:
        return {"log_fd_frames": self.fd_frames,
                "log_other_channel_frames": self.other_channel_frames,
                "log_truncated": int(bool(self.truncated))}

    def keep_message(self, m: Any) -> bool:
        """Whether a python-can Message is an ICD frame (else it is counted)."""
        if m.channel is not None:
            ch = str(m.channel)
            self.per_channel[ch] += 1
            if self.channel is None:
                self.channel = ch
            elif ch != self.channel:
                return False
        if m.is_fd or len(m.data) > 8:
            self.fd_frames += 1
            return False
        return True

    def keep_channels(self, ch: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
        """Which classic frames, by (python-can) channel number, are ICD frames."""
        values, n = np.unique(ch, return_counts=True)
        for v, k in zip(values.tolist(), n.tolist(), strict=True):
            self.per_channel[str(v)] += k
        if self.channel is None and ch.size:
            self.channel = str(int(ch[0]))
        want = self.channel
        if want is None or not want.lstrip("-").isdigit():
            return np.zeros(ch.shape, bool)
        return ch == int(want)


@dataclass(frozen=True)
class LogSamples:
    samples: SampleArrays
    depth: DepthArrays
    status: list[SkinStatus]
    counters: AssemblyCounters
    source: str = ""
    log: LogCounts = field(default_factory=LogCounts)
    serials: dict[int, str] = field(default_factory=dict)  # node -> its skin's last serial


class CanLog:
    """A CAN log file, checked when opened: it exists, python-can reads its format, and
    what it needs is installed. :meth:`batches` reads it; :attr:`counts` then says what
    was left out, and :meth:`warnings` says it in lines for the user."""

    def __init__(self, path: str | Path, *, channel: str | None = None) -> None:
        p = Path(path)
        self.path = p
        self.channel = channel
        self.counts = LogCounts(channel=channel)
        if not p.exists():
            raise DataError(f"{p}: log file not found")
        if p.is_dir():
            raise DataError(f"{p}: a folder, not a log file")
        suffixes = [s.lower() for s in p.suffixes]
        self.gz = gz = suffixes[-1:] == [".gz"]
        self.suffix = suffixes[-2 if gz else -1] if len(suffixes) > gz else ""
        if self.suffix not in SUPPORTED:
            what = (f"unknown log format {self.suffix!r}" if self.suffix else
                    "no suffix names its format")
            raise DataError(f"{p}: {what}; supported: {_SUPPORTED_TEXT}")
        if channel is not None and self.suffix in _NO_CHANNELS:
            raise DataError(f"{p}: a {self.suffix} log records no channels; --channel cannot "
                            "pick one")
        if self.suffix == ".mf4" and importlib.util.find_spec("asammdf") is None:
            raise DataError(f"{p}: reading MF4 (ASAM MDF) logs needs asammdf, which is not "
                            "installed: pip install 'python-can[mf4]'")
        head = self._head()
        if self.suffix == ".db" and not gz and not head.startswith(b"SQLite format 3\0"):
            raise DataError(f"{p}: not an SQLite database (python-can's .db logs are SQLite)")
        if self.suffix == ".log" and _PLAIN_CANDUMP.match(head.lstrip(b"\r\n")):
            raise DataError(f"{p}: this is candump's screen output (`candump can0`), which has "
                            "no usable timestamps; record a log with `candump -L can0 > "
                            f"dive.log` (or -l); supported: {_SUPPORTED_TEXT}")

    def _head(self) -> bytes:
        opener: Any = gzip.open if self.gz else open
        try:
            with opener(self.path, "rb") as f:
                return bytes(f.read(256))
        except OSError as exc:
            raise DataError(f"{self.path}: cannot read: {exc}") from None

    def batches(self, batch_frames: int = 65536) -> Iterator[FrameBatch]:
        """The log's ICD frames as FrameBatches of up to ``batch_frames``."""
        self.counts = LogCounts(channel=self.channel)
        if self.suffix == ".blf" and not self.gz:
            from .blf import iter_blf_batches  # numpy over the BLF's CAN objects

            batches = iter_blf_batches(self.path, batch_frames, self.counts)
        else:
            batches = self._python_can(batch_frames)
        for b in batches:
            self.counts.frames += len(b)
            yield b
        self._finish()

    def _python_can(self, batch_frames: int) -> Iterator[FrameBatch]:
        import can

        p = self.path
        try:
            # .asc gives times relative to its start unless told otherwise
            kwargs = {"relative_timestamp": False} if self.suffix == ".asc" else {}
            reader = can.LogReader(str(p), **kwargs)
        except _PARSE_ERRORS as exc:
            raise DataError(f"{p}: cannot read this {self.suffix} log: {exc}") from None
        ids: list[int] = []
        datas: list[bytes] = []
        dlcs: list[int] = []
        ts: list[float] = []
        valid: list[bool] = []
        n = 0
        try:
            for m in reader:
                n += 1
                if not self.counts.keep_message(m):
                    continue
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
        except _PARSE_ERRORS as exc:
            if n and _at_end(reader):  # frames, then a cut last line: read up to it
                self.counts.truncated = (f"truncated {self.suffix} log: its last line is cut "
                                         f"({exc.__class__.__name__}: {exc})")
            else:
                raise DataError(f"{p}: cannot parse this {self.suffix} log after {n} frames "
                                f"({exc.__class__.__name__}: {exc}): it is corrupt or not this "
                                f"format; supported: {_SUPPORTED_TEXT}") from None
        finally:
            stop = getattr(reader, "stop", None)
            if stop is not None:
                stop()
        if ids:
            yield FrameBatch.from_columns(ids, datas, dlcs, ts, valid)

    def _finish(self) -> None:
        c = self.counts
        if self.channel is not None and c.per_channel and self.channel not in c.per_channel:
            raise DataError(f"{self.path}: no frames on channel {self.channel!r}; the log has "
                            f"channel{'s' if len(c.per_channel) > 1 else ''} "
                            f"{', '.join(sorted(c.per_channel))}")
        for line in self.warnings():
            log.warning("%s", line)

    def warnings(self) -> list[str]:
        """What was left out or cut short, one line each (empty: nothing)."""
        c = self.counts
        out = []
        if c.truncated:
            out.append(f"{self.path}: {c.truncated}; read the {c.frames} frames before the cut")
        if c.other_channel_frames:
            chans = ", ".join(f"{ch} ({n})" for ch, n in sorted(c.per_channel.items()))
            out.append(f"{self.path}: frames on channels {chans}: read channel {c.channel}, "
                       f"left out {c.other_channel_frames} (pick another with --channel)")
        if c.fd_frames:
            out.append(f"{self.path}: left out {c.fd_frames} CAN FD frames (the ICD is "
                       "classic CAN)")
        if not c.frames and not c.truncated:
            out.append(f"{self.path}: no CAN frames in this log")
        return out


def _at_end(reader: Any) -> bool:
    """Whether a python-can text reader has nothing left after the line it failed on."""
    f = getattr(reader, "file", None)
    try:
        return f is not None and not f.read(1)
    except (OSError, ValueError):
        return False


def read_samples(path: str | Path, icd: Icd | None = None, *, window: int = 4,
                 gap_s: float = 0.1, channel: str | None = None) -> LogSamples:
    """Every complete sample, DEPTH and SKIN_STATUS reading of a log, and the counters."""
    icd = icd if icd is not None else load_icd()
    decoder = BatchDecoder(icd)
    asm = Assembler(icd, window=window, gap_s=gap_s)
    parts: list[SampleArrays] = []
    can_log = CanLog(path, channel=channel)
    for batch in can_log.batches():
        asm.push_batch(batch, decoder)
        parts.append(asm.take_arrays())
    asm.flush()
    parts.append(asm.take_arrays())
    return LogSamples(concat_samples(parts), DepthArrays.from_readings(asm.take_depth()),
                      asm.take_status(), asm.counters(), str(path), can_log.counts,
                      asm.serials)
