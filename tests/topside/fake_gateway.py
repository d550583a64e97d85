"""A stand-in gateway for top-side tests: real Zenoh, schema payloads, a real queryable.

It publishes what ``seaskin-gateway run`` publishes (wrench, taxels, status per finger;
depth and health per vehicle) through a router, and answers tare like the gateway:
applied when free, refused during contact.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core import schema
from seaskin_gateway.zenoh_conf import client_settings


@dataclass
class FingerState:
    fx: float = 0.0
    fy: float = 0.0
    fz: float = 0.0
    tz: float = 0.0
    contact: bool = False
    flags: set[str] = field(default_factory=set)


class FakeGateway:
    def __init__(self, endpoint: str, vehicle: str, fingers: tuple[str, ...]) -> None:
        self.vehicle = vehicle
        self.fingers = {f: FingerState() for f in fingers}
        self.names = load_skin().taxel_names
        self.session = client_settings([endpoint]).open()
        self.seq = 0
        self.commands: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self._queryable = self.session.declare_queryable(schema.key_command(vehicle),
                                                         self._on_query)

    def _on_query(self, query: Any) -> None:
        request = json.loads(query.payload.to_bytes())
        self.commands.append(request)
        with self._lock:
            st = self.fingers.get(request.get("finger"))
            if st is None:
                reply = schema.command_reply(ok=False, result="error", reason="unknown finger")
            elif st.contact:
                reply = schema.command_reply(ok=False, result="refused", reason="in contact")
            else:
                reply = schema.command_reply(ok=True, result="applied")
        query.reply(query.key_expr, schema.dumps(reply))

    def set(self, finger: str, **values: Any) -> None:
        with self._lock:
            st = self.fingers[finger]
            for k, v in values.items():
                setattr(st, k, v)

    def publish_samples(self) -> None:
        """One wrench and one taxels sample per finger."""
        self.seq += 1
        now = time.time()
        with self._lock:
            states = {f: (s.fx, s.fy, s.fz, s.tz, s.contact, set(s.flags))
                      for f, s in self.fingers.items()}
        for i, (f, (fx, fy, fz, tz, contact, flags)) in enumerate(states.items()):
            w = (fx, fy, fz, tz)
            raw = (fx * 1.05, fy * 0.95, fz * 1.02, tz)
            flags = flags | ({"contact"} if contact else set())
            self.session.put(schema.key_wrench(self.vehicle, f), schema.dumps(
                schema.wrench_payload(vehicle=self.vehicle, finger=f, node=i, seq=self.seq,
                                      t=now, t_pub=now, raw=raw, filtered=w,
                                      flags=flags, contact=contact)))
            taxel_v = [0.01 * fz * (k + 1) / 7 - 0.002 * fx for k in range(len(self.names))]
            self.session.put(schema.key_taxels(self.vehicle, f), schema.dumps(
                schema.taxels_payload(vehicle=self.vehicle, finger=f, node=i, seq=self.seq,
                                      t=self.seq / 500, names=self.names, taxel_v=taxel_v,
                                      saturated=[False] * len(self.names))))

    def publish_slow(self, depth_m: float = 12.5) -> None:
        """Status per finger, depth and health: the 1 Hz topics."""
        with self._lock:
            states = {f: (s.contact, set(s.flags)) for f, s in self.fingers.items()}
        for i, (f, (contact, flags)) in enumerate(states.items()):
            self.session.put(schema.key_status(self.vehicle, f), schema.dumps(
                schema.status_payload(vehicle=self.vehicle, finger=f, node=i, contact=contact,
                                      baseline="settled", flags=flags, skin=None,
                                      rate_hz=500.0)))
        self.session.put(schema.key_depth(self.vehicle), schema.dumps(schema.depth_payload(
            vehicle=self.vehicle, t=self.seq / 500, pressure_pa=101325 + 10055 * depth_m,
            depth_m=depth_m, temperature_c=8.25, sensor_fault=False)))
        self.session.put(schema.key_health(self.vehicle), schema.dumps(schema.health_payload(
            vehicle=self.vehicle, uptime_s=3725.0,
            counters={"frames": 40000, "samples": 10000, "dropped": 3},
            rates_hz={"samples": 1500.0}, latency_ms={"p50": 0.21, "p99": 0.48},
            model={"name": "seed7-cnn", "sha256": "ab12cd34ef56" + "0" * 52})))

    def log(self, level: int, message: str) -> None:
        """A gateway log line (Foxglove Log shape: level 3 is a warning)."""
        self.session.put(schema.key_log(self.vehicle), schema.dumps(
            {"v": schema.SCHEMA_VERSION, "timestamp": {"sec": int(time.time()), "nsec": 0},
             "level": level, "message": message, "name": "seaskin.gateway"}))

    def close(self) -> None:
        self._queryable.undeclare()
        self.session.close()


class Pump:
    """Publishes a fake gateway's samples at ``rate_hz`` in a thread (a paced source)."""

    def __init__(self, gateways: list[FakeGateway], rate_hz: float = 100.0) -> None:
        self.gateways = gateways
        self.period = 1.0 / rate_hz
        self.stop = threading.Event()
        self.running = threading.Event()
        self.running.set()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        n = 0
        while not self.stop.wait(self.period):  # pacing a publisher, not awaiting a result
            if not self.running.is_set():
                continue
            for g in self.gateways:
                g.publish_samples()
                if n % 20 == 0:
                    g.publish_slow()
            n += 1

    def __enter__(self) -> Pump:
        self.thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self.stop.set()
        self.thread.join(5)
