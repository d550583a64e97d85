"""Latest values per vehicle and finger, decimated for display; no I/O.

Zenoh delivers every wrench and taxel sample at the gateway's full rate (500 Hz per
finger); a display needs ~30 Hz. :class:`Hub` keeps the latest message per
(vehicle, finger, topic) and hands out what changed since the last :meth:`Hub.drain`.
Wrenches are also kept as a *series*, one per ``1/series_hz`` of sample time (the
payload's ``t``), so a plot stays evenly sampled even when the gateway publishes in
bursts.
Decimation must never hide an alarm: a wrench whose flags or contact state differ from
the previous one is queued as an *event* and delivered in order, as are every status,
health and log message and every series point. Events beyond ``max_events`` between two
drains are counted (``events_dropped``), never dropped silently.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from seaskin_gateway.core.schema import loads, parse_key

# Topics whose every message is an event (low rate, and each one says something new).
EVENT_TOPICS = frozenset({"status", "health", "log"})

# Topics only ever shown as their latest value: kept as bytes, parsed when drained (at
# the display rate, not the full rate: the taxels are half of all messages).
LAZY_TOPICS = frozenset({"taxels"})

# Flags that are not alarms: "contact" is a state, shown on its own.
NOT_ALARMS = frozenset({"contact"})


@dataclass(frozen=True, slots=True)
class Message:
    """One payload as the top-side shows it; ``received`` is the hub's clock."""

    topic: str
    vehicle: str
    finger: str | None
    payload: dict[str, Any]
    received: float

    def to_json(self) -> dict[str, Any]:
        return {"topic": self.topic, "vehicle": self.vehicle, "finger": self.finger,
                "data": self.payload}


@dataclass(frozen=True, slots=True)
class HubCounters:
    received: int
    bad_payloads: int
    foreign_keys: int
    events_dropped: int

    def to_json(self) -> dict[str, int]:
        return {"received": self.received, "bad_payloads": self.bad_payloads,
                "foreign_keys": self.foreign_keys, "events_dropped": self.events_dropped}


def wrench_signature(payload: dict[str, Any]) -> tuple[bool, tuple[str, ...]]:
    """What must never be decimated away: contact state and the set of flags."""
    flags = payload.get("flags") or ()
    return bool(payload.get("contact")), tuple(sorted(str(f) for f in flags))


def alarms_of(payload: dict[str, Any]) -> list[str]:
    """The alarm flags of a wrench or status payload, sorted."""
    return sorted({str(f) for f in payload.get("flags") or ()} - NOT_ALARMS)


Key = tuple[str, str | None, str]


@dataclass
class _Pending:
    events: deque[Message] = field(default_factory=deque)
    dirty: dict[Key, Message] = field(default_factory=dict)
    raw: set[Key] = field(default_factory=set)  # lazy keys with new bytes


class Hub:
    """Thread-safe: Zenoh callbacks :meth:`ingest`, the display side drains."""

    def __init__(self, *, max_events: int = 2000, series_hz: float = 30.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._lock = threading.Lock()
        # called (from the ingesting thread) when an alarm or contact change arrives
        self.on_alarm: Callable[[], None] | None = None
        self._series_period = 1.0 / series_hz
        self._series_t: dict[tuple[str, str], float] = {}
        self._clock = clock
        self._max_events = max_events
        self._latest: dict[Key, Message] = {}
        self._signature: dict[tuple[str, str], tuple[bool, tuple[str, ...]]] = {}
        self._pending = _Pending()
        self._received = 0
        self._bad = 0
        self._foreign = 0
        self._events_dropped = 0
        self._raw: dict[Key, tuple[bytes, float]] = {}  # lazy topics' unparsed latest

    def ingest(self, key: str, data: bytes | bytearray | memoryview | str) -> Message | None:
        """Take one Zenoh sample; returns the message, or None if it is not ours, bad, or
        of a lazy topic (parsed later)."""
        parsed = parse_key(key)
        if parsed is None:
            with self._lock:
                self._foreign += 1
            return None
        vehicle, finger, topic = parsed
        if topic in LAZY_TOPICS:
            raw = data.encode() if isinstance(data, str) else bytes(data)
            with self._lock:
                self._received += 1
                self._raw[(vehicle, finger, topic)] = (raw, self._clock())
                self._pending.raw.add((vehicle, finger, topic))
            return None
        try:
            payload = loads(data)
        except ValueError:
            with self._lock:
                self._bad += 1
            return None
        msg = Message(topic, vehicle, finger, payload, self._clock())
        k: Key = (vehicle, finger, topic)
        with self._lock:
            self._received += 1
            self._latest[k] = msg
            event = topic in EVENT_TOPICS
            changed = False
            if topic == "wrench" and finger is not None:
                sig = wrench_signature(payload)
                if self._signature.get((vehicle, finger)) != sig:
                    self._signature[(vehicle, finger)] = sig
                    event = changed = True
                t = payload.get("t")
                if isinstance(t, int | float):
                    last = self._series_t.get((vehicle, finger))
                    if event or last is None or not 0 <= t - last < self._series_period:
                        self._series_t[(vehicle, finger)] = float(t)
                        event = True
            if event:
                if len(self._pending.events) >= self._max_events:
                    self._pending.events.popleft()
                    self._events_dropped += 1
                self._pending.events.append(msg)
                self._pending.dirty.pop(k, None)
            else:
                self._pending.dirty[k] = msg
        if changed and self.on_alarm is not None:
            self.on_alarm()
        return msg

    def _parse_raw(self, k: Key) -> Message | None:
        """The lazy key's pending bytes as the latest message (under the lock)."""
        entry = self._raw.pop(k, None)
        if entry is None:
            return self._latest.get(k)
        try:
            payload = loads(entry[0])
        except ValueError:
            self._bad += 1
            return None
        msg = Message(k[2], k[0], k[1], payload, entry[1])
        self._latest[k] = msg
        return msg

    def drain(self) -> list[Message]:
        """Events in arrival order, then the latest of everything else that changed."""
        with self._lock:
            pending, self._pending = self._pending, _Pending()
            lazy = [m for m in (self._parse_raw(k) for k in pending.raw) if m is not None]
        return [*pending.events, *pending.dirty.values(), *lazy]

    def snapshot(self) -> list[Message]:
        """The latest message of every (vehicle, finger, topic) seen so far."""
        with self._lock:
            for k in list(self._raw):
                self._parse_raw(k)
            return list(self._latest.values())

    def latest(self, vehicle: str, finger: str | None, topic: str) -> Message | None:
        with self._lock:
            return self._parse_raw((vehicle, finger, topic))

    def counters(self) -> HubCounters:
        with self._lock:
            return HubCounters(self._received, self._bad, self._foreign, self._events_dropped)

    def now(self) -> float:
        return self._clock()
