"""Keep the gateway publishing when its dive log cannot be written (disk full, I/O error).

The dive log writes files; a full disk makes every write raise ``OSError`` (ENOSPC),
which must not stop the wrenches going out. :class:`GuardedSink` wraps a file-writing
sink: on the first ``OSError`` it closes what it can, raises an alarm, counts everything
it could not log, and every ``retry_s`` checks the free space; once there is
``min_free_bytes`` again it opens a *new* sink (new files; the old ones are left as they
are) and clears the alarm.

Wiring in ``commands/run.py`` (put the guard first, so the health dict every later
sink receives already carries its alarm and counters)::

    from ..diskguard import GuardedSink
    guard = GuardedSink(lambda: DiveLog(cfg), cfg.divelog.folder,
                        announce=lambda a: [s.on_alarm(a) for s in sinks if s is not guard])
    sinks.insert(0, guard)
"""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .core.errors import SeaskinError
from .sinks.base import Alarm, Sink

log = logging.getLogger(__name__)

ALARM = "divelog_suspended"
MAV_SEVERITY_ERROR = 3


class GuardedSink(Sink):
    name = "divelog-guard"
    wants_frames = True  # passes frames on, or counts them lost

    def __init__(self, open_sink: Callable[[], Sink], folder: Path, *, retry_s: float = 2.0,
                 min_free_bytes: int = 8 << 20,
                 announce: Callable[[Alarm], object] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._open_sink = open_sink
        self.folder = Path(folder)
        self.retry_s = retry_s
        self.min_free_bytes = min_free_bytes
        self._announce = announce
        self._clock = clock
        self.inner: Sink | None = None
        self.failures = 0
        self.resumes = 0
        self.lost_frames = 0
        self.lost_samples = 0
        self.reason = ""
        self._next_retry = 0.0
        self._open(initial=True)

    # -- state ----------------------------------------------------------------------------
    @property
    def suspended(self) -> bool:
        return self.inner is None

    def alarms(self) -> list[str]:
        return [ALARM] if self.suspended else []

    def counters(self) -> dict[str, int]:
        return {"divelog_failures": self.failures, "divelog_resumes": self.resumes,
                "divelog_lost_frames": self.lost_frames,
                "divelog_lost_samples": self.lost_samples}

    def free_bytes(self) -> int:
        try:
            return shutil.disk_usage(self.folder).free
        except OSError:
            return 0

    # -- opening and failing --------------------------------------------------------------
    def _open(self, *, initial: bool = False) -> None:
        try:
            self.inner = self._open_sink()
        except (OSError, SeaskinError) as exc:
            if initial and not isinstance(exc, OSError) and self.free_bytes() >= \
                    self.min_free_bytes:
                raise  # a configuration mistake, not a full disk: say so at start-up
            self._suspend(exc, opening=True)
            return
        if not initial:
            self.resumes += 1
            log.warning("dive log resumed in %s after %d frames / %d samples were not "
                        "logged", self.folder, self.lost_frames, self.lost_samples)
            self._say(f"dive log resumed ({self.lost_frames} frames not logged)", 5)

    def _suspend(self, exc: BaseException, *, opening: bool = False) -> None:
        broken, self.inner = self.inner, None
        self.failures += 1
        self.reason = getattr(exc, "strerror", None) or str(exc)
        self._next_retry = self._clock() + self.retry_s
        if broken is not None:
            try:
                broken.close()
            except Exception as close_exc:  # the disk is still full
                log.debug("closing the failed dive log: %s", close_exc)
        log.error("dive log %s in %s: %s; still publishing, retrying every %.0f s",
                  "cannot be opened" if opening else "suspended", self.folder, self.reason,
                  self.retry_s)
        self._say(f"dive log suspended: {self.reason}", MAV_SEVERITY_ERROR)

    def _say(self, text: str, severity: int) -> None:
        if self._announce is not None:
            try:
                self._announce(Alarm("divelog", "", text, severity))
            except Exception:  # an alarm must never stop the loop
                log.exception("announcing %r", text)

    def _call(self, method: str, *args: Any) -> bool:
        inner = self.inner
        if inner is None:
            return False
        try:
            getattr(inner, method)(*args)
        except OSError as exc:
            self._suspend(exc)
            return False
        return True

    # -- the Sink interface ---------------------------------------------------------------
    def on_frames(self, msgs: Sequence[Any]) -> None:
        if not self._call("on_frames", msgs):
            self.lost_frames += len(msgs)

    def on_wrenches(self, batch: Any) -> None:
        if not self._call("on_wrenches", batch):
            self.lost_samples += len(batch)

    def on_grip(self, events: Sequence[Any], mu: Sequence[float]) -> None:
        self._call("on_grip", events, mu)

    def on_depth(self, readings: Sequence[Any]) -> None:
        self._call("on_depth", readings)

    def on_status(self, statuses: Sequence[Mapping[str, Any]]) -> None:
        self._call("on_status", statuses)

    def on_health(self, health: Mapping[str, Any]) -> None:
        # the guard is first: later sinks see its alarm (its counters go through
        # counters(), which the service merges into every health payload)
        if (isinstance(health, dict) and self.suspended
                and isinstance(health.get("alarms"), list)):
            health["alarms"] = sorted({*health["alarms"], ALARM})
        self._call("on_health", health)

    def on_alarm(self, alarm: Alarm) -> None:
        self._call("on_alarm", alarm)

    def on_log(self, record: Mapping[str, Any]) -> None:
        self._call("on_log", record)

    def poll(self, now: float) -> None:
        if self.inner is not None:
            self._call("poll", now)
        elif now >= self._next_retry:
            self._next_retry = now + self.retry_s
            if self.free_bytes() >= self.min_free_bytes:
                self._open()

    def close(self) -> None:
        if self.inner is not None:
            try:
                self.inner.close()
            except OSError as exc:
                log.error("closing the dive log: %s", exc.strerror or exc)
            self.inner = None
