"""The simulated gripper's MAVLink servo: a real pymavlink sender on loopback UDP."""

from __future__ import annotations

import socket

import numpy as np
from seaskin_sim.gripper import GripperLink
from seaskin_sim.scenarios import grip


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_set_servo_over_mavlink_changes_the_squeeze() -> None:
    import os

    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    sc = grip.build(nodes=2, seed=1, grasps=3, slip_fraction=0.0, vibration=0.0)
    p = sc.plans[0]
    t = np.arange(0.0, p.t_hold, 1 / 500)
    sc.conditions(t)  # the grasp is closed and holding at the pilot's PWM
    before = float(sc.squeeze_n(sc.horizon)[()])
    port = _free_port()
    with GripperLink(sc, f"udpin:127.0.0.1:{port}", channel=9) as link:
        gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                         source_component=190, dialect="ardupilotmega")
        try:
            gcs.mav.command_long_send(1, 1, 183, 0, 9, 1850, 0, 0, 0, 0, 0)
            ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
            assert ack is not None and ack.command == 183 and ack.result == 0
            t_eff, pwm = link.applied.get(timeout=5)
            assert pwm == 1850 and t_eff >= t[-1]
            assert float(sc.squeeze_n(sc.horizon)[()]) > before
            # the force follows the command: the fingers squeeze harder
            tt = np.arange(t[-1] + 1 / 500, t[-1] + 0.3, 1 / 500)
            c = sc.conditions(tt)
            assert c.wrench[0, -1, 2] > before * 1.1
            # another servo channel: acknowledged, the gripper untouched
            gcs.mav.command_long_send(1, 1, 183, 0, 5, 1200, 0, 0, 0, 0, 0)
            ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
            assert ack is not None and ack.command == 183
            assert link.applied.empty()
            hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
            assert hb is not None and hb.type == 12 and hb.get_srcSystem() == 1
            servo = gcs.recv_match(type="SERVO_OUTPUT_RAW", blocking=True, timeout=5)
            assert servo is not None and servo.servo9_raw in (1850, p.pwm)
            # DO_GRIPPER release opens it
            gcs.mav.command_long_send(1, 1, 211, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
            assert ack is not None and ack.command == 211
            assert link.applied.get(timeout=5)[1] == 1100
        finally:
            gcs.close()
    assert link.commands["DO_SET_SERVO"] == 2 and link.commands["DO_GRIPPER"] == 1
    assert float(sc.squeeze_n(sc.horizon)[()]) == 0.0
