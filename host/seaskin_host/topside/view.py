"""What an operator reads, per vehicle and finger, from the hub's latest messages; no I/O.

Used by the terminal view and by the dashboard's ``/api/state``. Data is *stale* when
nothing arrived for ``stale_after`` seconds (a cut tether shows as stale, never as the
last good value passing for a live one).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from .hub import Message, alarms_of

STALE = "stale"


@dataclass(frozen=True, slots=True)
class FingerView:
    vehicle: str
    finger: str
    fx: float | None
    fy: float | None
    fz: float | None
    tz: float | None
    contact: bool
    alarms: tuple[str, ...]
    baseline: str
    age_s: float | None
    grasp: str = ""  # the grip payload's state ('' before any)
    margin: float | None = None  # 0..1, None without a grasp
    slip: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle, "finger": self.finger, "fx": self.fx, "fy": self.fy,
                "fz": self.fz, "tz": self.tz, "contact": self.contact,
                "alarms": list(self.alarms), "baseline": self.baseline, "age_s": self.age_s,
                "grasp": self.grasp, "margin": self.margin, "slip": self.slip}


@dataclass(frozen=True, slots=True)
class VehicleView:
    vehicle: str
    depth_m: float | None
    pressure_kpa: float | None
    temperature_c: float | None
    alarms: tuple[str, ...]
    rate_hz: float | None
    dropped: int | None
    latency_ms: float | None
    model: str
    uptime_s: float | None
    stale: bool
    fingers: tuple[FingerView, ...]

    def to_json(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle, "depth_m": self.depth_m,
                "pressure_kpa": self.pressure_kpa, "temperature_c": self.temperature_c,
                "alarms": list(self.alarms), "rate_hz": self.rate_hz, "dropped": self.dropped,
                "latency_ms": self.latency_ms, "model": self.model, "uptime_s": self.uptime_s,
                "stale": self.stale, "fingers": [f.to_json() for f in self.fingers]}


def _num(d: Any, key: str) -> float | None:
    x = d.get(key) if isinstance(d, dict) else None
    if isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x):
        return float(x)
    return None


def _strings(x: Any) -> list[str]:
    return [s for s in x if isinstance(s, str)] if isinstance(x, list) else []


def first_number(d: Any, *preferred: str) -> float | None:
    """The first of ``preferred`` keys present in a dict of numbers, else any number."""
    if not isinstance(d, dict):
        return None
    for k in preferred:
        v = _num(d, k)
        if v is not None:
            return v
    for k in d:
        v = _num(d, k)
        if v is not None:
            return v
    return None


def model_label(model: Any) -> str:
    """``name sha256[:12]`` from a health payload's model table."""
    if not isinstance(model, dict):
        return ""
    name = str(model.get("name", ""))
    sha = str(model.get("sha256") or model.get("hash") or "")
    return " ".join(p for p in (name, sha[:12]) if p)


def finger_view(vehicle: str, finger: str, wrench: Message | None, status: Message | None,
                now: float, stale_after: float, grip: Message | None = None) -> FingerView:
    w = wrench.payload.get("filtered") if wrench is not None else None
    # The wrench's flags are the current ones; the 1 Hz status only stands in before
    # the first wrench (e.g. a finger not streaming).
    if wrench is not None:
        alarms = set(alarms_of(wrench.payload))
    elif status is not None:
        alarms = set(alarms_of(status.payload))
    else:
        alarms = set()
    age = None if wrench is None else now - wrench.received
    if age is None or age > stale_after:
        alarms.add(STALE)
    contact = wrench is not None and wrench.payload.get("contact") is True
    baseline = status.payload.get("baseline", "") if status is not None else ""
    if not isinstance(baseline, str):
        baseline = ""
    g = grip.payload if grip is not None else {}
    grasp, slip = g.get("state", ""), g.get("slip", "")
    if grasp == "slipping":
        alarms.add("slip")
    return FingerView(vehicle, finger, _num(w, "fx"), _num(w, "fy"), _num(w, "fz"),
                      _num(w, "tz"), contact, tuple(sorted(alarms)), baseline, age,
                      grasp if isinstance(grasp, str) else "", _num(g, "margin"),
                      slip if isinstance(slip, str) else "")


def build_view(messages: Iterable[Message], now: float, *, stale_after: float = 1.0,
               vehicle_stale_after: float = 3.0) -> list[VehicleView]:
    """One :class:`VehicleView` per vehicle seen, sorted by name, fingers sorted; one
    pass over the messages (the latest per key wins), then one per vehicle."""
    by_vehicle: dict[str, dict[tuple[str | None, str], Message]] = {}
    newest: dict[str, float] = {}
    for m in messages:
        by_vehicle.setdefault(m.vehicle, {})[(m.finger, m.topic)] = m
        if m.received > newest.get(m.vehicle, float("-inf")):
            newest[m.vehicle] = m.received
    out = []
    for v in sorted(by_vehicle):
        latest = by_vehicle[v]
        fingers = sorted({f for f, _ in latest if f is not None})
        fviews = tuple(finger_view(v, f, latest.get((f, "wrench")), latest.get((f, "status")),
                                   now, stale_after, latest.get((f, "grip")))
                       for f in fingers)
        depth = latest.get((None, "depth"))
        health = latest.get((None, "health"))
        dp = depth.payload if depth is not None else {}
        hp = health.payload if health is not None else {}
        alarms = set(_strings(hp.get("alarms")))
        if dp.get("sensor_fault") is True:
            alarms.add("depth_sensor_fault")
        stale = now - newest[v] > vehicle_stale_after
        if stale:
            alarms.add(STALE)
        pa = _num(dp, "pressure_pa")
        counters = hp.get("counters")
        dropped = counters.get("dropped") if isinstance(counters, dict) else None
        out.append(VehicleView(
            v, _num(dp, "depth_m"), None if pa is None else pa / 1000.0,
            _num(dp, "temperature_c"), tuple(sorted(alarms)),
            first_number(hp.get("rates_hz"), "samples", "wrench", "frames"),
            dropped if isinstance(dropped, int) and not isinstance(dropped, bool) else None,
            first_number(hp.get("latency_ms"), "p99", "p50", "mean"),
            model_label(hp.get("model")), _num(hp, "uptime_s"), stale, fviews))
    return out
