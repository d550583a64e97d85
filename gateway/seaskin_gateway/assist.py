"""The grip assist on the live link: :mod:`.core.assist` fed by the service's turns and
the MAVLink sink's incoming messages, its actions sent over the same link.

* Every turn the service hands over the batch and the pipeline's grip events
  (:meth:`AssistLink.on_batch`); between turns, :meth:`AssistLink.tick` lets time pass
  (stale data, a lost link, re-arming).
* The MAVLink sink calls :meth:`AssistLink.on_message` for every message it receives
  (``MavlinkSink.on_message``): the autopilot's HEARTBEAT (``[grip] autopilot_system_id``
  / ``autopilot_component_id``, default 1/1) is the link; its SERVO_OUTPUT_RAW gives the
  servo's position (a value the assist did not command is the pilot); a COMMAND_LONG
  MAV_CMD_DO_SET_SERVO on ``servo_channel`` or MAV_CMD_DO_GRIPPER from anyone but the
  gateway itself is the pilot commanding the gripper. MANUAL_CONTROL is not read: which
  joystick button drives the gripper is the autopilot's setting (ArduSub's
  ``BTNn_FUNCTION``), not in the message; what the button does shows in SERVO_OUTPUT_RAW.
* A :class:`~.core.assist.ServoCommand` goes out as COMMAND_LONG MAV_CMD_DO_SET_SERVO
  (param1 = channel, param2 = PWM µs) to the autopilot; an
  :class:`~.core.assist.Advice` as a STATUSTEXT ``seaskin: f1 slipping: tighten``.
* Times are the monotonic clock's. Health carries ``assist`` (:meth:`status`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .core.assist import Action, Advice, GripAssist, ServoCommand
from .core.gateway_config import GatewayConfig
from .core.grip import GripEvent
from .core.pipeline import WrenchBatch
from .core.types import MAX_NODES

log = logging.getLogger(__name__)
MAV_CMD_DO_SET_SERVO = 183
MAV_CMD_DO_GRIPPER = 211


class AssistLink:
    def __init__(self, cfg: GatewayConfig, sink: Any,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """``sink``: the :class:`~.sinks.mavlink_sink.MavlinkSink` (its ``mav`` sends;
        its ``on_message`` hook is set here)."""
        self.cfg = cfg
        self.grip = cfg.grip
        self.sink = sink
        self.clock = clock
        self.core = GripAssist(cfg.grip, [f.name for f in cfg.fingers],
                               stale_s=cfg.flags.stale_s)
        self._finger_of = np.full(MAX_NODES + 1, -1, np.int64)
        for k, f in enumerate(cfg.fingers):
            self._finger_of[f.node] = k
        self._ours = (cfg.mavlink.system_id, cfg.mavlink.component_id)
        self._autopilot = (cfg.grip.autopilot_system_id, cfg.grip.autopilot_component_id)
        self.sent_commands = 0
        self.sent_texts = 0
        self.acks = 0
        self.pilot_seen = 0
        sink.on_message = self.on_message

    # -- inputs ---------------------------------------------------------------------------
    def on_batch(self, batch: WrenchBatch, events: Sequence[GripEvent]) -> None:
        if len(batch) == 0:
            return
        fi = self._finger_of[np.minimum(np.maximum(batch.node, 0), MAX_NODES)]
        self._do(self.core.step(self.clock(), fi, batch.wrench_filtered, batch.flags,
                                batch.grip, events))

    def tick(self, now: float | None = None) -> None:
        self._do(self.core.tick(self.clock() if now is None else now))

    def on_message(self, msg: Any) -> None:
        """One message the MAVLink sink received (any type)."""
        kind = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        now = self.clock()
        if kind == "HEARTBEAT":
            if src == self._autopilot:
                self.core.heartbeat(now)
        elif kind == "SERVO_OUTPUT_RAW":
            if src[0] == self._autopilot[0]:
                pwm = servo_raw(msg, self.grip.servo_channel)
                if pwm:
                    self._do(self.core.servo_output(now, pwm))
        elif kind == "COMMAND_LONG" and src != self._ours:
            what = pilot_command(msg, self.grip.servo_channel)
            if what:
                self.pilot_seen += 1
                log.info("assist: %s from %d/%d", what, *src)
                self._do(self.core.pilot(now, f"{what} from {src[0]}/{src[1]}"))
        elif kind == "COMMAND_ACK" and msg.command == MAV_CMD_DO_SET_SERVO:
            self.acks += 1

    # -- outputs --------------------------------------------------------------------------
    def _do(self, actions: list[Action]) -> None:
        for a in actions:
            if isinstance(a, ServoCommand):
                self.sink.mav.command_long_send(
                    self._autopilot[0], self._autopilot[1], MAV_CMD_DO_SET_SERVO, 0,
                    float(a.channel), float(a.pwm_us), 0, 0, 0, 0, 0)
                self.sent_commands += 1
                log.debug("assist: servo %d → %d µs (%s)", a.channel, a.pwm_us, a.reason)
            elif isinstance(a, Advice):
                self.sink.send_text(a.severity, a.text)
                self.sent_texts += 1
                if a.finger == "":  # the pilot taking the gripper is routine
                    log.log(logging.INFO if "(pilot)" in a.text else logging.WARNING, "%s",
                            a.text)

    def status(self) -> dict[str, Any]:
        return {**self.core.status.as_dict(), "sent_commands": self.sent_commands,
                "acks": self.acks, "pilot_commands": self.pilot_seen}

    def counters(self) -> dict[str, int]:
        return {"assist_commands": self.sent_commands, "assist_texts": self.sent_texts,
                "assist_acks": self.acks, "assist_stand_downs": self.core.status.stand_downs}


def servo_raw(msg: Any, channel: int) -> int:
    """The PWM of servo ``channel`` (1–16) in a SERVO_OUTPUT_RAW (0: not in it). Port 0
    carries outputs 1–16 (9–16 in the MAVLink 2 extension); port 1 carries 9–16 in
    fields 1–8 (older autopilots)."""
    port = int(getattr(msg, "port", 0))
    index = channel - 8 * port
    if not 1 <= index <= 16:
        return 0
    return int(getattr(msg, f"servo{index}_raw", 0) or 0)


def pilot_command(msg: Any, channel: int) -> str:
    """What a COMMAND_LONG from someone else does to the gripper ('' : nothing)."""
    if msg.command == MAV_CMD_DO_SET_SERVO and round(float(msg.param1)) == channel:
        return f"DO_SET_SERVO {channel} {float(msg.param2):g} µs"
    if msg.command == MAV_CMD_DO_GRIPPER:
        return "DO_GRIPPER " + ("release" if float(msg.param2) == 0 else "grab")
    return ""
