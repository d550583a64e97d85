"""Latest values per vehicle and finger, validated, bounded and decimated; no I/O.

Zenoh delivers every wrench and taxel sample at the gateway's full rate (500 Hz per
finger), and on a plain router anyone can publish anything under ``seaskin/**``.
:class:`Hub` takes a message only if it is strict JSON (no NaN or infinity), at most
``max_payload_bytes``, and valid against its topic's schema (``checks.CHECKS``, compiled
from ``PAYLOAD_SCHEMAS``) with names that agree with its key; it keeps only the fields
the schema lists. Everything refused is counted, per reason and topic.

State is bounded: at most ``max_vehicles`` vehicles and ``max_fingers`` fingers per
vehicle (newcomers beyond are refused and counted; the ones already shown keep their
place), and a key silent for ``expire_after_s`` is forgotten (a vehicle with no key left
goes with it; :meth:`take_expired` says which, so the pages drop them too).

It keeps the latest message per (vehicle, finger, topic) and hands out what changed
since the last :meth:`drain`. Wrenches are also kept as a *series*, one per
``1/series_hz`` of sample time (the payload's ``t``), so a plot stays evenly sampled
even when the gateway publishes in bursts. Decimation never hides an alarm: a wrench
whose flags or contact state differ from the previous one is an *event*, delivered in
order, as are every status, health and log message and every series point; so is a
grip payload whose grasp state or slip differs from the previous one, or that carries a
grip event (the page marks slips on its plots). Events
beyond ``max_events`` (or ``max_event_bytes``) between two drains are counted
(``events_dropped``), never dropped silently.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from seaskin_gateway.core.schema import PAYLOAD_SCHEMAS, parse_key

from .checks import CHECKS, KNOWN_FIELDS, compile_schema, strict_loads

# Topics whose every message is an event (low rate, and each one says something new).
EVENT_TOPICS = frozenset({"status", "health", "log"})

# Flags that are not alarms: "contact" is a state, shown on its own.
NOT_ALARMS = frozenset({"contact"})

# A vehicle or finger name inside a key: the schema's own name rule.
_NAME = compile_schema(PAYLOAD_SCHEMAS["wrench"]["properties"]["vehicle"], "name")


@dataclass(frozen=True)
class Limits:
    """The hub's bounds (defaults hold a fleet of gateways with room to spare)."""

    max_vehicles: int = 16
    max_fingers: int = 16  # per vehicle
    max_payload_bytes: int = 16384  # a real health message is ~1 kB, a wrench ~0.3 kB
    max_events: int = 2000  # between two drains
    max_event_bytes: int = 262144  # between two drains
    expire_after_s: float = 120.0  # a key silent this long is forgotten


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
    received: int  # taken
    bad_payloads: int  # not strict JSON, not an object, or too large
    refused: int  # against the schema, a bad name, or names differing from the key's
    foreign_keys: int
    events_dropped: int
    vehicles_refused: int  # beyond max_vehicles
    fingers_refused: int  # beyond max_fingers
    expired_keys: int
    vehicles: int
    keys: int
    refused_by_topic: tuple[tuple[str, int], ...] = ()
    last_refusal: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"received": self.received, "bad_payloads": self.bad_payloads,
                "refused": self.refused, "foreign_keys": self.foreign_keys,
                "events_dropped": self.events_dropped,
                "vehicles_refused": self.vehicles_refused,
                "fingers_refused": self.fingers_refused, "expired_keys": self.expired_keys,
                "vehicles": self.vehicles, "keys": self.keys,
                "refused_by_topic": dict(self.refused_by_topic),
                "last_refusal": self.last_refusal}


def wrench_signature(payload: dict[str, Any]) -> tuple[bool, tuple[str, ...]]:
    """What must never be decimated away: contact state and the set of flags."""
    return bool(payload.get("contact")), tuple(sorted(_flags(payload)))


def grip_signature(payload: dict[str, Any]) -> tuple[str, str]:
    """What of a grip payload must never be decimated away: grasp state and slip."""
    return str(payload.get("state")), str(payload.get("slip"))


def _flags(payload: dict[str, Any]) -> list[str]:
    flags = payload.get("flags")
    return [f for f in flags if isinstance(f, str)] if isinstance(flags, list) else []


def alarms_of(payload: dict[str, Any]) -> list[str]:
    """The alarm flags of a wrench or status payload, sorted."""
    return sorted(set(_flags(payload)) - NOT_ALARMS)


Key = tuple[str, str | None, str]


@dataclass
class _Pending:
    events: deque[tuple[Message, int]] = field(default_factory=deque)  # with its size
    event_bytes: int = 0
    dirty: dict[Key, Message] = field(default_factory=dict)


class Hub:
    """Thread-safe: Zenoh callbacks :meth:`ingest`, the display side drains."""

    def __init__(self, *, limits: Limits = Limits(), series_hz: float = 30.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.limits = limits
        self._lock = threading.Lock()
        # called (from the ingesting thread) when an alarm or contact change arrives
        self.on_alarm: Callable[[], None] | None = None
        self._series_period = 1.0 / series_hz
        self._series_t: dict[tuple[str, str], float] = {}
        self._clock = clock
        self._latest: dict[Key, Message] = {}
        self._fingers: dict[str, set[str]] = {}  # vehicle -> its fingers
        self._signature: dict[tuple[str, str], tuple[bool, tuple[str, ...]]] = {}
        self._grip_sig: dict[tuple[str, str], tuple[str, str]] = {}
        self._pending = _Pending()
        self._expired: list[tuple[str, str | None]] = []  # (vehicle, None) for a vehicle
        self._next_expiry = clock() + 1.0
        self._n = Counter[str]()
        self._refused_by_topic = Counter[str]()
        self._last_refusal = ""
        self._closed = False

    def close(self) -> None:
        """Take nothing more: from now on :meth:`ingest` returns at once (no parsing, no
        lock, no ``on_alarm``), so Zenoh callbacks still in flight during a shutdown
        cost next to nothing."""
        self._closed = True
        self.on_alarm = None

    def _refuse(self, what: str, topic: str, reason: str) -> None:
        with self._lock:
            self._n[what] += 1
            if what == "refused":
                self._refused_by_topic[topic] += 1
            self._last_refusal = f"{topic}: {reason}"

    def ingest(self, key: str, data: bytes | bytearray | memoryview | str) -> Message | None:
        """Take one Zenoh sample; returns the message, or None if it is not ours, bad,
        refused, or beyond a cap (each counted); None, uncounted, once closed."""
        if self._closed:
            return None
        parsed = parse_key(key)
        if parsed is None:
            with self._lock:
                self._n["foreign"] += 1
            return None
        vehicle, finger, topic = parsed
        bad_name = _NAME(vehicle) or (None if finger is None else _NAME(finger))
        if bad_name is not None:
            self._refuse("refused", topic, f"key {key[:80]!r}: {bad_name}")
            return None
        size = len(data)
        if size > self.limits.max_payload_bytes:
            self._refuse("bad", topic, f"{size} bytes, more than "
                                       f"{self.limits.max_payload_bytes}")
            return None
        try:
            payload = strict_loads(data)
        except ValueError as exc:
            self._refuse("bad", topic, f"not strict JSON: {str(exc)[:80]}")
            return None
        if not isinstance(payload, dict):
            self._refuse("bad", topic, "not a JSON object")
            return None
        err = CHECKS[topic](payload)
        if err is None and payload.get("vehicle", vehicle) != vehicle:
            err = f"vehicle {payload['vehicle']!r} on {vehicle!r}'s key"
        if err is None and finger is not None and payload.get("finger") != finger:
            err = f"finger {payload.get('finger')!r} on {finger!r}'s key"
        if err is not None:
            self._refuse("refused", topic, err)
            return None
        known = KNOWN_FIELDS[topic]
        if not known.issuperset(payload):
            payload = {k: v for k, v in payload.items() if k in known}
        now = self._clock()
        msg = Message(topic, vehicle, finger, payload, now)
        k: Key = (vehicle, finger, topic)
        with self._lock:
            fingers = self._fingers.get(vehicle)
            if fingers is None:
                if len(self._fingers) >= self.limits.max_vehicles:
                    self._n["vehicles_refused"] += 1
                    return None
                fingers = self._fingers[vehicle] = set()
            if finger is not None and finger not in fingers:
                if len(fingers) >= self.limits.max_fingers:
                    self._n["fingers_refused"] += 1
                    return None
                fingers.add(finger)
            self._n["received"] += 1
            self._latest[k] = msg
            event = topic in EVENT_TOPICS
            changed = False
            if topic == "wrench" and finger is not None:
                sig = wrench_signature(payload)
                if self._signature.get((vehicle, finger)) != sig:
                    self._signature[(vehicle, finger)] = sig
                    event = changed = True
                t = float(payload["t"])
                last = self._series_t.get((vehicle, finger))
                if event or last is None or not 0 <= t - last < self._series_period:
                    self._series_t[(vehicle, finger)] = t
                    event = True
            elif topic == "grip" and finger is not None:
                # a change of grasp state or slip, or a grip event (a slip marker on the
                # plots), is never decimated away; margins follow as the latest
                gsig = grip_signature(payload)
                if "event" in payload or self._grip_sig.get((vehicle, finger)) != gsig:
                    self._grip_sig[(vehicle, finger)] = gsig
                    event = changed = True
            pending = self._pending
            if event:
                pending.events.append((msg, size))
                pending.event_bytes += size
                while (len(pending.events) > self.limits.max_events
                       or pending.event_bytes > self.limits.max_event_bytes):
                    pending.event_bytes -= pending.events.popleft()[1]
                    self._n["events_dropped"] += 1
                pending.dirty.pop(k, None)
            else:
                pending.dirty[k] = msg
        on_alarm = self.on_alarm  # read once: close() may clear it meanwhile
        if changed and on_alarm is not None:
            on_alarm()
        return msg

    def _expire(self, now: float) -> None:
        """Forget keys silent for ``expire_after_s`` (under the lock; linear in keys)."""
        cutoff = now - self.limits.expire_after_s
        old = [k for k, m in self._latest.items() if m.received < cutoff]
        for k in old:
            del self._latest[k]
            self._pending.dirty.pop(k, None)
        self._n["expired_keys"] += len(old)
        live_fingers = {(k[0], k[1]) for k in self._latest if k[1] is not None}
        live_vehicles = {k[0] for k in self._latest}
        for vehicle, fingers in list(self._fingers.items()):
            if vehicle not in live_vehicles:
                del self._fingers[vehicle]
                self._expired.append((vehicle, None))
                gone = set(fingers)
            else:
                gone = {f for f in fingers if (vehicle, f) not in live_fingers}
                fingers -= gone
                self._expired.extend((vehicle, f) for f in sorted(gone))
            for f in gone:
                self._signature.pop((vehicle, f), None)
                self._grip_sig.pop((vehicle, f), None)
                self._series_t.pop((vehicle, f), None)

    def drain(self) -> list[Message]:
        """Events in arrival order, then the latest of everything else that changed;
        forgets silent keys (at most once a second)."""
        with self._lock:
            now = self._clock()
            if now >= self._next_expiry:
                self._next_expiry = now + 1.0
                self._expire(now)
            pending, self._pending = self._pending, _Pending()
        return [*(m for m, _ in pending.events), *pending.dirty.values()]

    def take_expired(self) -> list[tuple[str, str | None]]:
        """What was forgotten since the last call: (vehicle, finger), or (vehicle, None)
        for a whole vehicle."""
        with self._lock:
            out, self._expired = self._expired, []
        return out

    def snapshot(self) -> list[Message]:
        """The latest message of every (vehicle, finger, topic) kept."""
        with self._lock:
            return list(self._latest.values())

    def latest(self, vehicle: str, finger: str | None, topic: str) -> Message | None:
        with self._lock:
            return self._latest.get((vehicle, finger, topic))

    def knows(self, vehicle: str, finger: str | None) -> bool:
        """Is this vehicle (and finger) one the hub keeps?"""
        with self._lock:
            fingers = self._fingers.get(vehicle)
            return fingers is not None and (finger is None or finger in fingers)

    def counters(self) -> HubCounters:
        with self._lock:
            n = self._n
            return HubCounters(
                n["received"], n["bad"], n["refused"], n["foreign"], n["events_dropped"],
                n["vehicles_refused"], n["fingers_refused"], n["expired_keys"],
                len(self._fingers), len(self._latest),
                tuple(sorted(self._refused_by_topic.items())), self._last_refusal)

    def now(self) -> float:
        return self._clock()

