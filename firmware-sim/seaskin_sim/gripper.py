"""The simulated gripper's servo on MAVLink, as the autopilot (ArduSub) would present it.

:class:`GripperLink` listens on a pymavlink URL (``udpin:127.0.0.1:PORT``, or any URL
pymavlink takes) and obeys:

* ``COMMAND_LONG`` ``MAV_CMD_DO_SET_SERVO`` (183): param1 = servo instance, param2 =
  PWM µs. For the configured channel (default 9) the PWM goes to the scenario's
  ``set_servo``; other channels are acknowledged and ignored (another servo);
* ``COMMAND_LONG`` ``MAV_CMD_DO_GRIPPER`` (211): param2 0 release (1100 µs), 1 grab
  (1900 µs).

Each is answered with ``COMMAND_ACK`` (ACCEPTED, or DENIED for a PWM outside
500..2500 µs, or TEMPORARILY_REJECTED while the pilot commands the gripper — the
scenario's slow opening, ``pilot_active`` —: the command is logged but has no effect,
counted as ``overridden``). The link also sends what an autopilot sends: ``HEARTBEAT`` at 1 Hz
(sysid 1, compid 1, MAV_TYPE_SUBMARINE, ArduPilot) and ``SERVO_OUTPUT_RAW`` with the
channel's PWM at 5 Hz. On ``udpin`` nothing leaves before a peer has sent a packet
(pymavlink learns the peer's address from it). pymavlink is imported here only.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import Counter
from typing import Any, Protocol

from seaskin_gateway.core.errors import SeaskinError

log = logging.getLogger("seaskin.sim.gripper")

PWM_RELEASE_US = 1100
PWM_GRAB_US = 1900
HEARTBEAT_PERIOD_S = 1.0
SERVO_PERIOD_S = 0.2
MAV_CMD_DO_SET_SERVO = 183
MAV_CMD_DO_GRIPPER = 211


class Servoed(Protocol):
    """What the link drives: the grip scenario's servo."""

    @property
    def horizon(self) -> float: ...

    def set_servo(self, t: float, pwm_us: int) -> float: ...

    def pwm_at(self, t: Any) -> Any: ...


class GripperLink:
    """A MAVLink endpoint that drives ``scenario.set_servo`` (see the module docstring)."""

    def __init__(self, scenario: Servoed, url: str, channel: int = 9, sysid: int = 1,
                 compid: int = 1) -> None:
        if not 1 <= channel <= 16:
            raise SeaskinError(f"--servo-channel {channel}: ArduSub servos are 1..16")
        self.scenario = scenario
        self.url = url
        self.channel = channel
        self.sysid, self.compid = sysid, compid
        self.commands: Counter[str] = Counter()
        #: every applied command: (scenario time it takes effect, PWM µs)
        self.applied: queue.Queue[tuple[float, int]] = queue.Queue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._conn: Any = None
        self._last_pwm = PWM_RELEASE_US

    def start(self) -> GripperLink:
        import os

        os.environ.setdefault("MAVLINK20", "1")  # as the gateway: MAVLink 2 (servo9+ fields)
        from pymavlink import mavutil

        try:
            self._conn = mavutil.mavlink_connection(
                self.url, source_system=self.sysid, source_component=self.compid,
                dialect="ardupilotmega")
        except (OSError, ValueError) as exc:
            raise SeaskinError(f"--gripper-mavlink {self.url}: {exc}") from None
        self._thread = threading.Thread(target=self._run, name="gripper-mavlink", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._conn is not None:
            self._conn.close()

    def __enter__(self) -> GripperLink:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.close()

    # -- the loop --------------------------------------------------------------------

    def _run(self) -> None:
        conn = self._conn
        mav = conn.mav
        next_hb = next_servo = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                self._send(lambda: mav.heartbeat_send(12, 3, 0, 0, 4))  # SUBMARINE, ARDUPILOTMEGA
                next_hb = now + HEARTBEAT_PERIOD_S
            if now >= next_servo:
                self._send_servo(mav)
                next_servo = now + SERVO_PERIOD_S
            try:
                msg = conn.recv_match(type="COMMAND_LONG", blocking=True,
                                      timeout=min(next_hb, next_servo) - time.monotonic())
            except (OSError, ValueError) as exc:  # a closed socket on shutdown
                if not self._stop.is_set():
                    log.warning("gripper link: %s", exc)
                continue
            if msg is not None:
                self._handle(msg)

    def _send(self, fn: Any) -> None:
        try:
            fn()
        except OSError as exc:
            log.debug("gripper link send: %s", exc)

    def _send_servo(self, mav: Any) -> None:
        try:
            pwm = int(self.scenario.pwm_at(self.scenario.horizon))
        except (TypeError, ValueError):
            pwm = self._last_pwm
        raw = {f"servo{k}_raw": 0 for k in range(1, 17)}
        raw[f"servo{self.channel}_raw"] = pwm
        usec = int(time.monotonic() * 1e6) & 0xFFFFFFFF
        self._send(lambda: mav.servo_output_raw_send(usec, 0, **raw))

    def _handle(self, msg: Any) -> None:
        if msg.target_system not in (0, self.sysid):
            return
        cmd = int(msg.command)
        mav = self._conn.mav
        from pymavlink.dialects.v20 import ardupilotmega as m

        result = m.MAV_RESULT_ACCEPTED
        pwm: int | None = None
        if cmd == MAV_CMD_DO_SET_SERVO:
            self.commands["DO_SET_SERVO"] += 1
            if round(msg.param1) == self.channel:
                pwm = round(msg.param2)
        elif cmd == MAV_CMD_DO_GRIPPER:
            self.commands["DO_GRIPPER"] += 1
            pwm = PWM_GRAB_US if round(msg.param2) == 1 else PWM_RELEASE_US
        else:
            self.commands["other"] += 1
            result = m.MAV_RESULT_UNSUPPORTED
        if pwm is not None:
            try:
                t_eff = self.scenario.set_servo(self.scenario.horizon, pwm)
                pilot = getattr(self.scenario, "pilot_active", None)
                if pilot is not None and bool(pilot(t_eff)):
                    self.commands["overridden"] += 1
                    result = m.MAV_RESULT_TEMPORARILY_REJECTED
                else:
                    self._last_pwm = pwm
                    self.applied.put((t_eff, pwm))
            except SeaskinError as exc:
                log.warning("gripper: %s", exc)
                result = m.MAV_RESULT_DENIED
        self._send(lambda: mav.command_ack_send(cmd, result, 0, 0, msg.get_srcSystem(),
                                                msg.get_srcComponent()))
