"""The assist wiring over real MAVLink on UDP loopback: the gateway's MavlinkSink and an
autopilot's link (pymavlink, stock common dialect) in this process."""

from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np
from seaskin_gateway.assist import MAV_CMD_DO_SET_SERVO, AssistLink
from seaskin_gateway.config_files import load_gateway_config as make_config
from seaskin_gateway.core.gateway_config import GatewayConfig
from seaskin_gateway.core.grip import GraspState, GripColumns
from seaskin_gateway.core.pipeline import _empty
from support import free_udp_port

os.environ.setdefault("MAVLINK20", "1")


def _batch(state: int, margin: float, fz: float, n_tax: int):
    b = _empty(2, n_tax)
    w = np.zeros((2, 4))
    w[:, 2] = fz
    return replace(b, node=np.array([0, 1]), wrench_filtered=w,
                   grip=GripColumns(np.array([state, GraspState.HOLDING], np.int8),
                                    np.array([margin, 0.9]), np.zeros(2),
                                    np.zeros(2, np.int8)))


def _pump(sink, link, until, timeout=10.0):
    """Poll the gateway's sink and read the autopilot's side until ``until(msg)``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sink.poll(time.monotonic())
        m = link.recv_match(blocking=True, timeout=0.02)
        if m is not None and until(m):
            return m
    return None


def test_servo_commands_go_to_the_autopilot_and_a_pilot_command_stands_it_down() -> None:
    from pymavlink import mavutil
    from seaskin_gateway.sinks.mavlink_sink import MavlinkSink

    port = free_udp_port()
    base: GatewayConfig = make_config()
    cfg = replace(base, mavlink=replace(base.mavlink, url=f"udpin:127.0.0.1:{port}"),
                  grip=replace(base.grip, assist="servo", rate_hz=50.0, link_timeout_s=5.0))
    sink = MavlinkSink(cfg, lambda req: {"result": "applied"})
    assist = AssistLink(cfg, sink)
    link = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                      source_component=1, dialect="common")
    n_tax = len(cfg.fingers[0].skin.taxels)
    try:
        assert assist.status()["state"] == "stood_down"
        link.mav.heartbeat_send(12, 3, 0, 0, 4)  # ArduSub: MAV_TYPE_SUBMARINE, ARDUPILOTMEGA
        servo = [0] * 16
        servo[cfg.grip.servo_channel - 1] = 1500
        link.mav.servo_output_raw_send(0, 0, *servo)
        assert _pump(sink, link, lambda m: False, timeout=0.3) is None  # let them arrive
        assist.on_batch(_batch(GraspState.FREE, np.nan, 0.0, n_tax), [])
        assert assist.status()["state"] == "armed", assist.status()
        assert assist.status()["pwm_us"] == 1500
        got = []
        deadline = time.monotonic() + 10
        while len(got) < 3 and time.monotonic() < deadline:
            assist.on_batch(_batch(GraspState.SLIPPING, 0.0, 4.0, n_tax), [])
            m = _pump(sink, link, lambda m: m.get_type() == "COMMAND_LONG", timeout=0.1)
            if m is not None:
                got.append(m)
        # the demo's gripper is calibrated (servo_force_n 20 N at 1900 µs): the third
        # step is cut at the force commanded, 12 / 1.02 N at most (1570 µs, 11.75 N)
        assert [(m.command, m.param1, m.param2) for m in got] == [
            (MAV_CMD_DO_SET_SERVO, 9.0, 1525.0), (MAV_CMD_DO_SET_SERVO, 9.0, 1550.0),
            (MAV_CMD_DO_SET_SERVO, 9.0, 1570.0)]
        assert {(m.target_system, m.target_component) for m in got} == {(1, 1)}
        assert assist.status()["state"] == "active"
        # the pilot (a ground station, 255/190) commands the servo: stand down at once
        link.mav.srcSystem, link.mav.srcComponent = 255, 190
        link.mav.command_long_send(1, 1, MAV_CMD_DO_SET_SERVO, 0, 9, 1200, 0, 0, 0, 0, 0)
        text = _pump(sink, link, lambda m: m.get_type() == "STATUSTEXT")
        assert text is not None and text.text == "seaskin: assist stood down (pilot)"
        assert assist.status()["state"] == "stood_down"
        after = assist.sent_commands
        for _ in range(20):
            assist.on_batch(_batch(GraspState.SLIPPING, 0.0, 4.0, n_tax), [])
            assert _pump(sink, link, lambda m: m.get_type() == "COMMAND_LONG",
                         timeout=0.02) is None
        assert assist.sent_commands == after
        assert sink.counters() == {} and assist.counters()["assist_stand_downs"] == 1
    finally:
        sink.close()
        link.close()


def test_advise_sends_statustext() -> None:
    from pymavlink import mavutil
    from seaskin_gateway.sinks.mavlink_sink import MavlinkSink

    port = free_udp_port()
    base = make_config()
    cfg = replace(base, mavlink=replace(base.mavlink, url=f"udpin:127.0.0.1:{port}"),
                  grip=replace(base.grip, assist="advise"))
    sink = MavlinkSink(cfg, lambda req: {"result": "applied"})
    assist = AssistLink(cfg, sink)
    link = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                      source_component=1, dialect="common")
    try:
        link.mav.heartbeat_send(12, 3, 0, 0, 4)
        _pump(sink, link, lambda m: False, timeout=0.3)
        assist.on_batch(_batch(GraspState.SLIPPING, 0.0, 4.0, len(cfg.fingers[0].skin.taxels)),
                        [])
        m = _pump(sink, link, lambda m: m.get_type() == "STATUSTEXT")
        assert m is not None and m.text == "seaskin: f0 slipping: tighten"
        assert assist.sent_commands == 0
    finally:
        sink.close()
        link.close()
