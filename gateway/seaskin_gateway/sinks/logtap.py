"""The gateway's own warnings and errors as ``log`` payloads (``seaskin/<v>/gateway/log``).

A :class:`LogTap` is a logging handler on the ``seaskin_gateway`` logger (it changes no
logger's level and configures nothing else). It keeps WARNING and above as
``core.schema.log_payload`` records, at most ``burst`` at once and ``per_s`` a second on
average (a token bucket; the rest are counted in ``dropped``); the service hands them to
the sinks (``Sink.on_log``) from its loop. Thread-safe: records come from any thread.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from typing import Any

from ..core import schema


class LogTap(logging.Handler):
    def __init__(self, *, per_s: float = 2.0, burst: int = 10) -> None:
        super().__init__(logging.WARNING)
        self.per_s = per_s
        self.burst = burst
        self._tokens = float(burst)
        self._last: float | None = None
        self._records: deque[dict[str, Any]] = deque(maxlen=burst)
        self._mutex = threading.Lock()
        self.dropped = 0
        self.logger: logging.Logger | None = None

    @classmethod
    def attach(cls, logger: logging.Logger, **kw: Any) -> LogTap:
        tap = cls(**kw)
        tap.logger = logger
        logger.addHandler(tap)
        return tap

    def detach(self) -> None:
        if self.logger is not None:
            self.logger.removeHandler(self)
            self.logger = None

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno < self.level:  # a logger checks it; a direct handle() does not
            return
        text = record.getMessage()
        if record.exc_info and record.exc_info[1] is not None:
            text += f": {type(record.exc_info[1]).__name__}: {record.exc_info[1]}"
        with self._mutex:
            t = record.created
            if self._last is not None:
                self._tokens = min(float(self.burst),
                                   self._tokens + (t - self._last) * self.per_s)
            self._last = t
            if self._tokens < 1.0:
                self.dropped += 1
                return
            self._tokens -= 1.0
            self._records.append(schema.log_payload(t=t, level=record.levelno,
                                                    message=text[:1000], name=record.name))

    def take(self) -> list[dict[str, Any]]:
        """The records kept since the last call (oldest first)."""
        if not self._records:
            return []
        with self._mutex:
            out = list(self._records)
            self._records.clear()
        return out
