"""Zenoh: every wrench, taxel vector and grip state at full rate, status, depth and
health, and the command queryable. Keys and payloads are :mod:`seaskin_gateway.core.schema`'s.

Every put and reply carries the encoding ``application/json``. ``…/gateway/log`` carries
the gateway's warnings and errors (``on_log``: Foxglove Log shape, rate-limited by the
service's log tap).

The queryable ``seaskin/<vehicle>/gateway/command`` takes a ``command_request`` JSON
payload (or, without payload, the selector parameters ``command=…;finger=…;rate_hz=…``),
validates it with :mod:`..core.command` and replies one ``command_reply``. The validated
request (or its refusal) is handed to ``handler`` (the service's thread-safe command
entry) from Zenoh's thread; a reply always goes back.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ..core import schema
from ..core.command import CommandRequest, CommandValidator, Refusal
from ..core.depth import depth_m
from ..core.gateway_config import GatewayConfig
from ..core.grip import GripEvent
from ..core.pipeline import WrenchBatch
from ..core.types import DepthReading
from ..zenoh_conf import ZenohSettings
from .base import Sink
from .records import GripFormatter, GripThinner, PayloadFormatter

log = logging.getLogger(__name__)
CommandHandler = Callable[[CommandRequest | Refusal], dict[str, Any]]


class ZenohSink(Sink):
    name = "zenoh"

    def __init__(self, cfg: GatewayConfig, handler: CommandHandler) -> None:
        import zenoh

        z = cfg.zenoh
        self.cfg = cfg
        self.validator = CommandValidator([f.name for f in cfg.fingers])
        self.vehicle = cfg.vehicle
        self.handler = handler
        # mode "auto": a client of the vehicle's router if one answers, else our own
        self.settings = ZenohSettings(z.config_file, z.mode, z.connect,
                                      z.listen).resolve(z.probe_timeout_s)
        self.session = self.settings.open()
        self._json = zenoh.Encoding.APPLICATION_JSON
        declare = self.session.declare_publisher

        def dec(key: str, **kw: Any) -> Any:
            return declare(key, encoding=self._json, **kw)
        # A subscriber too slow for the full-rate streams must not stall the gateway (with
        # BLOCK, back-pressure through the router held its loop up to ~1 s in the demo);
        # the dive log keeps every sample and every payload carries its seq, so a
        # consumer sees what it missed. [zenoh] congestion = "block" restores lossless
        # delivery at the price of that stall. Not express: an express put flushes its
        # own batch (36 µs a put against 5 µs here, same delivery latency) and at 4,000
        # puts/s overflowed the queue, dropping ~2 % (docs/gateway.md, Zenoh).
        cc = (zenoh.CongestionControl.BLOCK if z.congestion == "block"
              else zenoh.CongestionControl.DROP)
        self._wrench = {f.node: dec(schema.key_wrench(cfg.vehicle, f.name), express=False,
                                    congestion_control=cc) for f in cfg.fingers}
        self._taxels = ({f.node: dec(schema.key_taxels(cfg.vehicle, f.name), express=False,
                                     congestion_control=cc) for f in cfg.fingers}
                        if z.publish_taxels else {})
        # …/grip: as the wrench (same options: the same stream's rows), thinned (GripThinner)
        self._grip = ({f.node: dec(schema.key_grip(cfg.vehicle, f.name), express=False,
                                   congestion_control=cc) for f in cfg.fingers}
                      if z.publish_grip and cfg.grip.enabled else {})
        self._grip_fmt = GripFormatter(cfg.vehicle, {f.node: f.name for f in cfg.fingers},
                                       [f.node for f in cfg.fingers])
        self._grip_events: Sequence[GripEvent] = ()
        self._grip_thin = GripThinner(z.grip_rate_hz, [f.node for f in cfg.fingers])
        self._mu: Sequence[float] = ()
        self._status = {f.name: dec(schema.key_status(cfg.vehicle, f.name))
                        for f in cfg.fingers}
        self._depth = dec(schema.key_depth(cfg.vehicle))
        self._health = dec(schema.key_health(cfg.vehicle))
        self._log = dec(schema.key_log(cfg.vehicle))
        self._fmt = PayloadFormatter(
            cfg.vehicle, {f.node: (f.name, f.frame_id) for f in cfg.fingers},
            {f.node: list(f.skin.taxel_names) for f in cfg.fingers} if self._taxels else None)
        self._queryable = self.session.declare_queryable(schema.key_command(cfg.vehicle),
                                                         self._on_query)
        self.published = 0

    # -- publishing ---------------------------------------------------------------------
    def on_wrenches(self, batch: WrenchBatch) -> None:
        if len(batch) == 0:
            return
        rows = self._fmt.rows(batch, time.time())
        for node, wrench, taxels in rows:
            self._wrench[node].put(wrench)
            if taxels is not None:
                self._taxels[node].put(taxels)
        if self._grip:
            keep = self._grip_thin.rows(batch, self._grip_events)
            for node, grip in self._grip_fmt.rows(batch, self._grip_events, self._mu, keep):
                self._grip[node].put(grip)
            self._grip_events = ()
        self.published += len(rows)

    def on_grip(self, events: Sequence[GripEvent], mu: Sequence[float]) -> None:
        self._grip_events = events
        self._mu = mu

    def on_depth(self, readings: Sequence[DepthReading]) -> None:
        for r in readings:
            self._depth.put(schema.dumps(schema.depth_payload(
                vehicle=self.vehicle, t=r.timestamp, pressure_pa=r.pressure_pa,
                depth_m=depth_m(r.pressure_pa), temperature_c=r.temperature_c,
                sensor_fault=r.sensor_fault, source=r.source, attitude=r.attitude)))

    def on_status(self, statuses: Sequence[Mapping[str, Any]]) -> None:
        for s in statuses:
            pub = self._status.get(str(s["finger"]))
            if pub is not None:
                pub.put(schema.dumps(s))

    def on_health(self, health: Mapping[str, Any]) -> None:
        self._health.put(schema.dumps(health))

    def on_log(self, record: Mapping[str, Any]) -> None:
        self._log.put(schema.dumps(record))

    # -- commands -----------------------------------------------------------------------
    def _on_query(self, query: Any) -> None:
        try:
            reply = self.handler(self.request(query.payload, query.parameters))
        except Exception as exc:  # a reply must always go back
            log.exception("command failed")
            reply = schema.command_reply(ok=False, result="error", code="internal",
                                         reason=f"the gateway failed: {type(exc).__name__}")
        try:
            query.reply(schema.key_command(self.vehicle), schema.dumps(reply),
                        encoding=self._json)
        except Exception:
            log.exception("cannot reply to a command query")
        finally:  # the query ends now, not when the last reference to it goes (a logged
            query.drop()  # traceback's frames can keep it alive: the asker then waits)

    def request(self, payload: Any, parameters: Any) -> CommandRequest | Refusal:
        """A query's ``command_request`` payload, or without one its selector parameters
        (``zenoh.Parameters``: iterating gives (key, value) pairs), validated."""
        try:
            data = payload.to_bytes() if payload is not None else b""
            if data:
                return self.validator.from_json(data)
            return self.validator.from_selector(iter(parameters))
        except Refusal as exc:
            return exc

    def close(self) -> None:
        try:
            self._queryable.undeclare()
        finally:
            self.session.close()

