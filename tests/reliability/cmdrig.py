"""A real gateway for command tests, in-process: ``GatewayService`` running its loop in a
thread on a python-can ``virtual`` bus, with the real Zenoh sink (a client of a router
process) and the real MAVLink sink (UDP on 127.0.0.1). The "skins" side of the bus feeds
samples (so the gateway keeps publishing) and records every SKIN_CMD frame the gateway
sends; a Zenoh client session of its own asks the command queryable and counts the
wrenches it receives.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
from gateway_tests.gwkit import tiny_model
from gateway_tests.live import wait_for
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core import schema
from seaskin_gateway.core.icd import load_icd
from seaskin_gateway.core.types import Command
from seaskin_gateway.engine import build_engine
from seaskin_gateway.service import GatewayService
from seaskin_gateway.sinks.mavlink_sink import MavlinkSink
from seaskin_gateway.sinks.zenoh_sink import ZenohSink
from seaskin_gateway.zenoh_conf import client_settings

VEHICLE = "rov1"
ICD = load_icd()
CMD_IDS = set(ICD.cmd_id.values())


@dataclass
class Rig:
    tmp: Path
    router: str  # tcp/127.0.0.1:PORT
    mav_port: int
    feed_hz: float = 0.0  # samples per finger per second fed on the bus (0: none)
    divelog: Path | None = None  # a dive log in this folder when given
    skin_cmds: list[can.Message] = field(default_factory=list)
    wrenches: int = 0
    encodings: set[str] = field(default_factory=set)  # of every wrench and log sample
    logs: list[dict[str, Any]] = field(default_factory=list)

    def __enter__(self) -> Rig:
        model = self.tmp / "model"
        tiny_model(model)
        cfg_file = self.tmp / "gw.toml"
        cfg_file.write_text(
            f'[gateway]\nvehicle = "{VEHICLE}"\n'
            '[[finger]]\nname = "f0"\nnode = 0\n[[finger]]\nname = "f1"\nnode = 1\n'
            f'[model]\npath = "{model}"\n'
            f'[zenoh]\nmode = "client"\nconnect = ["{self.router}"]\nhealth_period_s = 0.5\n'
            f'[mavlink]\nurl = "udpout:127.0.0.1:{self.mav_port}"\nheartbeat_s = 0.2\n')
        cfg = load_gateway_config(cfg_file)
        channel = f"cmdrig-{id(self)}"
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.skins = can.Bus(interface="virtual", channel=channel)
        self.service = GatewayService(build_engine(cfg), self.bus, [])
        self.zenoh = ZenohSink(cfg, self.service.handle_command)
        self.mavlink = MavlinkSink(cfg, self.service.handle_command)
        self.service.sinks += [self.zenoh, self.mavlink]
        if self.divelog is not None:
            from seaskin_gateway.sinks.divelog import DiveLog

            self.dive = DiveLog(cfg, self.divelog)
            self.service.sinks.append(self.dive)
        self.client = client_settings([self.router]).open()
        self._lock = threading.Lock()
        self._subs = [
            self.client.declare_subscriber(schema.key_wrench(VEHICLE, "*"), self._on_wrench),
            self.client.declare_subscriber(schema.key_log(VEHICLE), self._on_log)]
        self.stop = threading.Event()
        self._threads = [threading.Thread(target=self.service.run, args=(self.stop,),
                                          daemon=True),
                         threading.Thread(target=self._skin_side, daemon=True)]
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        for t in self._threads:
            t.join(timeout=10)
        for s in self._subs:
            s.undeclare()
        self.client.close()
        self.service.close()
        self.bus.shutdown()
        self.skins.shutdown()

    # -- the skins' side of the bus -----------------------------------------------------
    def _skin_side(self) -> None:
        seq = 0
        period = 1.0 / self.feed_hz if self.feed_hz else 0.01
        next_t = time.monotonic()
        while not self.stop.is_set():
            msg = self.skins.recv(timeout=max(0.0, next_t - time.monotonic()))
            if msg is not None:
                if msg.arbitration_id in CMD_IDS:
                    with self._lock:
                        self.skin_cmds.append(msg)
                continue
            next_t += period
            if self.feed_hz:
                for node in (0, 1):
                    # a few counts of noise, never the same twice running (a skin whose
                    # channels repeat their reading is a dead one: taxel_stuck)
                    counts = [1000 * node + (7 * seq + 13 * i) % 41 for i in range(8)]
                    for fid, data in ICD.encode_sample(node, seq % 256, counts):
                        self.skins.send(can.Message(arbitration_id=fid, data=data,
                                                    is_extended_id=False))
                seq += 1

    def _on_wrench(self, sample: Any) -> None:
        with self._lock:
            self.wrenches += 1
            self.encodings.add(str(sample.encoding))

    def _on_log(self, sample: Any) -> None:
        with self._lock:
            self.encodings.add(str(sample.encoding))
            self.logs.append(schema.loads(sample.payload.to_bytes()))

    def commands_seen(self) -> list[can.Message]:
        with self._lock:
            return list(self.skin_cmds)

    # -- asking -------------------------------------------------------------------------
    def get(self, selector: str, payload: bytes | None = None) -> list[Any]:
        """Every reply of one ``get`` on the command key (``selector``: ``?…`` or "")."""
        return list(self.client.get(schema.key_command(VEHICLE) + selector, payload=payload,
                                    timeout=5.0))

    def ask(self, selector: str = "", payload: bytes | None = None) -> dict[str, Any]:
        replies = self.get(selector, payload)
        assert len(replies) == 1, replies
        ok = replies[0].ok
        assert ok is not None, replies[0].err
        assert str(ok.encoding) == "application/json", ok.encoding
        return schema.loads(ok.payload.to_bytes())

    def wait(self, cond: Any, timeout: float, what: str) -> Any:
        return wait_for(cond, timeout, what)

    def marker(self) -> list[can.Message]:
        """Send a valid ``start`` for f0 and wait for its SKIN_CMD: every frame the
        gateway queued before it (its outbox is in order) has reached the bus by then.
        Returns the SKIN_CMD frames seen before the marker. The marker is found by what it
        is (f0's START after the count taken here), not by the count growing: a frame
        queued before the marker may still be in flight when the count is taken."""
        before = len(self.commands_seen())

        def marker_at() -> int | None:
            for i, m in enumerate(self.commands_seen()[before:], start=before):
                if (m.arbitration_id == ICD.cmd_id[0]
                        and ICD.decode_cmd(m.arbitration_id, bytes(m.data)).cmd
                        == Command.START_STREAMING):
                    return i
            return None

        reply = self.ask(payload=schema.dumps(schema.command_request("start", "f0")))
        assert reply["ok"], reply
        self.wait(lambda: marker_at() is not None, 10, "the marker's SKIN_CMD")
        at = marker_at()
        assert at is not None
        with self._lock:
            seen = list(self.skin_cmds)
            del self.skin_cmds[:at + 1]  # what came after the marker stays for the next
        return seen[:at]
