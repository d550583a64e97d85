"""The grip assist in the loop, every part a real process: the simulator streaming the
``grip`` scenario on a python-can ``remote`` bus with its gripper on MAVLink (the
autopilot: HEARTBEAT, SERVO_OUTPUT_RAW, obeys DO_SET_SERVO), the gateway (``seaskin-gateway
run``, ``[grip] assist = "servo"``, the shipped models) and between them a small MAVLink
router in this process (as mavlink-router joins a vehicle's endpoints), through which the
test watches both directions and, as the pilot, sends its own DO_SET_SERVO to both.

* The gateway's DO_SET_SERVO commands reach the gripper (ACKed) and make it squeeze harder
  (its SERVO_OUTPUT_RAW follows them up), in steps ≤ pwm_step_us, at most rate_hz a
  second, and never to a squeeze above the force ceiling (the sim's PWM → force);
* the pilot's DO_SET_SERVO makes the assist stand down at once: its STATUSTEXT, and no
  assist command after it while the simulator goes on (ten servo reports, 2 s).
"""

from __future__ import annotations

import itertools
import json
import os
import queue
import socket
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from support import ROOT, free_udp_port

from . import rig

os.environ.setdefault("MAVLINK20", "1")
pytestmark = pytest.mark.slow

SEED = 114  # the first grasp (t 1 s) holds, then a pull from 3.85 s past μs·Fn
CHANNEL = 9
CEILING_N = 12.0
STEP_US = 25
RATE_HZ = 10.0
MAX_SQUEEZE_N = 20.0  # the sim's gripper at 1900 µs (1100 µs: 0 N)
DO_SET_SERVO = 183


def squeeze_n(pwm: float) -> float:
    return MAX_SQUEEZE_N * min(max((pwm - 1100.0) / 800.0, 0.0), 1.0)


class Router:
    """gateway (udpout → ``port``) ⇄ here ⇄ the sim's gripper (udpin ``sim_port``):
    every datagram forwarded as is, and parsed into (monotonic time, message) queues."""

    def __init__(self, sim_port: int) -> None:
        from pymavlink.dialects.v20 import common

        self.common = common
        self.gw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gw.bind(("127.0.0.1", 0))
        self.port = int(self.gw.getsockname()[1])
        self.sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sim.connect(("127.0.0.1", sim_port))
        self.gw_addr: tuple[str, int] | None = None
        self.from_gateway: queue.Queue[tuple[float, Any]] = queue.Queue()
        self.from_sim: queue.Queue[tuple[float, Any]] = queue.Queue()
        self._stop = threading.Event()
        for fn in (self._gateway_side, self._sim_side):
            threading.Thread(target=fn, daemon=True).start()

    def _parse(self, parser: Any, data: bytes, q: queue.Queue[tuple[float, Any]]) -> None:
        now = time.monotonic()
        for m in parser.parse_buffer(data) or []:
            if m.get_type() != "BAD_DATA":
                q.put((now, m))

    def _gateway_side(self) -> None:
        parser = self.common.MAVLink(None)
        parser.robust_parsing = True
        self.gw.settimeout(0.2)
        while not self._stop.is_set():
            try:
                data, addr = self.gw.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            self.gw_addr = addr
            self.sim.send(data)
            self._parse(parser, data, self.from_gateway)

    def _sim_side(self) -> None:
        parser = self.common.MAVLink(None)
        parser.robust_parsing = True
        self.sim.settimeout(0.2)
        while not self._stop.is_set():
            try:
                data = self.sim.recv(65536)
            except (TimeoutError, OSError):
                continue
            if self.gw_addr is not None:
                self.gw.sendto(data, self.gw_addr)
            self._parse(parser, data, self.from_sim)

    def pilot_set_servo(self, pwm: int) -> float:
        """A ground station's (255/190) DO_SET_SERVO to the autopilot, seen by both."""
        enc = self.common.MAVLink(None, srcSystem=255, srcComponent=190)
        data = enc.command_long_encode(1, 1, DO_SET_SERVO, 0, CHANNEL, pwm, 0, 0, 0, 0,
                                       0).pack(enc)
        t = time.monotonic()
        self.sim.send(data)
        assert self.gw_addr is not None
        self.gw.sendto(data, self.gw_addr)
        return t

    def close(self) -> None:
        self._stop.set()
        self.gw.close()
        self.sim.close()


LOG: dict[str, list[str]] = {"err": []}  # the gateway's stderr, for failures' messages


def take(q: queue.Queue[tuple[float, Any]], pred: Any, timeout: float, seen: list[Any]
         ) -> tuple[float, Any]:
    """The next message matching ``pred`` (every message on the way kept in ``seen``)."""
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise AssertionError(f"timed out after {timeout} s; the gateway said: "
                                 + "".join(x for x in LOG["err"] if "assist" in x)[-3000:])
        try:
            t, m = q.get(timeout=left)
        except queue.Empty:
            continue
        seen.append((t, m))
        if pred(m):
            return t, m


def is_cmd(m: Any) -> bool:
    return m.get_type() == "COMMAND_LONG" and m.command == DO_SET_SERVO


def test_the_assist_squeezes_the_sims_gripper_and_stands_down_for_the_pilot(
        tmp_path: Path, can_remote: Any) -> None:
    sim_port = free_udp_port()
    router = Router(sim_port)
    extra = (f"\n[grip]\nassist = \"servo\"\nservo_channel = {CHANNEL}\n"
             f"force_ceiling_n = {CEILING_N}\npwm_step_us = {STEP_US}\nrate_hz = {RATE_HZ}\n"
             "settle_s = 0.5\n\n[flags]\nstale_s = 0.5\n")  # a loaded machine's gaps
    cfg = rig.write_config(tmp_path / "gw.toml", channel=can_remote.channel,
                           model_dir=ROOT / "models", fingers=3,
                           mavlink=f"udpout:127.0.0.1:{router.port}", extra=extra)
    text = cfg.read_text().replace(f'path = "{ROOT / "models"}"', f'folder = "{ROOT / "models"}"')
    cfg.write_text(text)
    gw = rig.gateway(cfg)
    LOG["err"] = gw.err
    sim = None
    try:
        sim = rig.sim(can_remote.channel, "--scenario", "grip", "--seed", str(SEED),
                      "--grasps", "2", "--gripper-mavlink", f"udpin:127.0.0.1:{sim_port}",
                      "--servo-channel", str(CHANNEL), fingers=3)
        from_gw: list[Any] = []
        from_sim: list[Any] = []
        # the autopilot's view of the servo before the assist acts
        take(router.from_sim, lambda m: m.get_type() == "SERVO_OUTPUT_RAW", 30, from_sim)
        cmds = [take(router.from_gateway, is_cmd, 90, from_gw)]
        for _ in range(5):  # the next second of the sim's servo reports: more steps
            take(router.from_sim, lambda m: m.get_type() == "SERVO_OUTPUT_RAW", 10, from_sim)
            while not router.from_gateway.empty():
                t, m = router.from_gateway.get()
                from_gw.append((t, m))
                if is_cmd(m):
                    cmds.append((t, m))
        for _, m in cmds:
            assert (m.target_system, m.target_component, int(m.param1)) == (1, 1, CHANNEL)
        pwms = [int(m.param2) for _, m in cmds]
        # it squeezes harder: toward closed, one bounded step at a time, rate-limited
        assert all(0 < b - a <= STEP_US for a, b in itertools.pairwise(pwms)), pwms
        assert all(t2 - t1 > 0.5 / RATE_HZ for (t1, _), (t2, _) in
                   itertools.pairwise(cmds)), [t for t, _ in cmds]
        # the gripper obeyed: ACKs, and its servo output reaches the last command
        take(router.from_sim, lambda m: m.get_type() == "COMMAND_ACK"
             and m.command == DO_SET_SERVO and m.result == 0, 10, from_sim)
        take(router.from_sim, lambda m: m.get_type() == "SERVO_OUTPUT_RAW"
             and m.servo9_raw >= pwms[-1], 10, from_sim)
        before = [int(m.servo9_raw) for _, m in from_sim if m.get_type() == "SERVO_OUTPUT_RAW"]
        assert max(before) > before[0], before  # harder than the pilot's squeeze
        # the pilot takes the gripper: the assist stands down at once
        t_pilot = router.pilot_set_servo(pwms[-1] - 100)
        _, txt = take(router.from_gateway, lambda m: m.get_type() == "STATUSTEXT"
                      and "stood down" in m.text, 10, from_gw)
        assert txt.text == "seaskin: assist stood down (pilot)", txt.text
        in_flight = [m for t, m in from_gw if is_cmd(m) and t > t_pilot]
        assert len(in_flight) <= 1, in_flight
        # ten more servo reports (2 s of the sim's time): not one assist command
        n_before = len([1 for _, m in from_gw if is_cmd(m)])
        for _ in range(10):
            take(router.from_sim, lambda m: m.get_type() == "SERVO_OUTPUT_RAW", 10, from_sim)
        while not router.from_gateway.empty():
            from_gw.append(router.from_gateway.get())
        after = [(round(t - t_pilot, 3), m.get_type(), getattr(m, "param2", None),
                  getattr(m, "text", None)) for t, m in from_gw
                 if t > t_pilot and m.get_type() in ("COMMAND_LONG", "STATUSTEXT")]
        assert len([1 for _, m in from_gw if is_cmd(m)]) == n_before, (
            after, [x for x in LOG["err"] if "assist" in x])
        every = [int(m.param2) for _, m in from_gw if is_cmd(m)]
        assert squeeze_n(max(every)) <= CEILING_N, (every, squeeze_n(max(every)))
        assert gw.popen.poll() is None
    finally:
        if sim is not None:
            sim.stop()
        rc = gw.stop()
        router.close()
    assert rc == 0
    stopped = json.loads(next(line for line in gw.out if '"stopped"' in line))
    assert stopped["assist_commands"] >= 1 and stopped["assist_stand_downs"] >= 1
