"""Run the gateway live: CAN (any python-can interface) → wrenches → Zenoh, MAVLink, dive log.

Prints one line ``seaskin-gateway: running …`` when it is up, and on SIGINT/SIGTERM
stops, flushes and closes the dive log, and prints its final counters as JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import logging
import signal
import threading
from pathlib import Path

from ._model_args import add_model_arguments

NAME = "run"
HELP = "run the live gateway from a config file"
log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, help="gateway config (default: the demo's)")
    add_model_arguments(parser)
    parser.add_argument("--interface", help="override [bus] interface")
    parser.add_argument("--channel", help="override [bus] channel")
    parser.add_argument("--divelog", type=Path, metavar="DIR",
                        help="write the dive log into DIR (enables [divelog])")
    parser.add_argument("--duration", type=float, default=0.0,
                        help="stop after this many seconds (0: until signalled)")


def run(args: argparse.Namespace) -> int:
    from ..bus import open_bus
    from ..config_files import load_gateway_config
    from ..engine import build_engine
    from ..model_library import models_summary
    from ..service import GatewayService
    from ..sinks.base import Alarm, Sink

    cfg = load_gateway_config(args.config).with_models(args.models).with_model(args.model)
    if args.interface or args.channel:
        cfg = dataclasses.replace(cfg, bus=dataclasses.replace(
            cfg.bus, interface=args.interface or cfg.bus.interface,
            channel=args.channel or cfg.bus.channel))
    if args.divelog:
        cfg = dataclasses.replace(cfg, divelog=dataclasses.replace(
            cfg.divelog, enabled=True, folder=args.divelog))
    engine = build_engine(cfg)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    bus = open_bus(cfg)
    sinks: list[Sink] = []
    zenoh_out = ""
    service = GatewayService(engine, bus, sinks)
    try:
        if cfg.zenoh.enabled:
            from ..sinks.zenoh_sink import ZenohSink

            zsink = ZenohSink(cfg, service.handle_command)
            sinks.append(zsink)
            zenoh_out = f"zenoh {zsink.settings.describe()}" + (
                f" ({zsink.settings.note})" if zsink.settings.note else "")
            if cfg.depth.source != "bus":  # the vehicle's depth (BlueOS mavlink-server)
                from ..blueos.vehicle import VehicleDepth

                service.vehicle = VehicleDepth(cfg, zsink.session)
                zenoh_out += f"; {service.vehicle.describe()}"
        if cfg.mavlink.enabled:
            from ..sinks.mavlink_sink import MavlinkSink

            sinks.append(MavlinkSink(cfg, service.handle_command))
            if cfg.grip.enabled and cfg.grip.assist != "off":
                from ..assist import AssistLink

                service.assist = AssistLink(cfg, sinks[-1])
        if cfg.blueos.enabled:  # the extension's page: /register_service, status
            from ..blueos.page import BlueosPage

            page = BlueosPage(cfg, zenoh_out)
            sinks.append(page)
            zenoh_out += f"; {page.describe()}"
        if cfg.ros2.enabled:  # first in the list: closed before a shared session is
            from ..sinks.ros2_sink import Ros2Sink

            zenoh_sink = next((s for s in sinks if s.name == "zenoh"), None)
            sinks.insert(0, Ros2Sink(cfg, getattr(zenoh_sink, "session", None)))
        if cfg.divelog.enabled:  # first: health then carries the guard's alarm and counters
            from ..diskguard import GuardedSink
            from ..sinks.divelog import DiveLog

            def announce(alarm: Alarm) -> None:
                for s in sinks:
                    if s is not guard:
                        s.on_alarm(alarm)

            guard = GuardedSink(lambda: DiveLog(cfg), cfg.divelog.folder, announce=announce)
            sinks.insert(0, guard)
        from ..watchdog import Watchdog

        sinks.append(Watchdog.from_environment())  # systemd sd_notify; inert outside it
        service.sinks = sinks
        outs = [zenoh_out,
                f"mavlink {cfg.mavlink.url}" if cfg.mavlink.enabled else "",
                f"divelog {cfg.divelog.folder}" if cfg.divelog.enabled else "",
                f"ros2 {cfg.ros2.mode} domain {cfg.ros2.domain_id}" if cfg.ros2.enabled else ""]
        print(f"seaskin-gateway: running: vehicle {cfg.vehicle}, bus {cfg.bus.interface} "
              f"{cfg.bus.channel}, {len(cfg.fingers)} fingers, "
              f"{models_summary(engine.models)}; "
              + "; ".join(o for o in outs if o), flush=True)
        # what exists now (modules, the engine, the sinks, their sessions: ~72,000
        # objects) lives as long as the process: out of the collector's scans. Unfrozen,
        # the start's allocations brought on a full collection in the first second of
        # streaming that stalled every finger's wrenches 21-30 ms; a steady loop then
        # collects nothing but a few young generations (0.03 ms)
        gc.collect()
        gc.freeze()
        service.run(stop, args.duration or None)
    finally:
        service.close()
        bus.shutdown()
    print(json.dumps({"stopped": True, **service.counters()}), flush=True)
    return 0
