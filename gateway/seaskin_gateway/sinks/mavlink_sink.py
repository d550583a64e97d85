"""MAVLink 2 for the tether (decimated): HEARTBEAT, DEBUG_VECT + NAMED_VALUE_FLOAT per
finger (so QGroundControl's MAVLink Inspector and Cockpit show them), GRIP_WRENCH (the
seaskin dialect, everything), STATUSTEXT alarms (rate-limited), COMMAND_LONG tare.

* HEARTBEAT every ``heartbeat_s``: type MAV_TYPE_ONBOARD_CONTROLLER, autopilot
  MAV_AUTOPILOT_INVALID, state ACTIVE; system/component ids from ``[mavlink]``.
* Per finger at most ``rate_hz`` (default 10 Hz), the newest sample: DEBUG_VECT
  ``<finger>_F`` (x, y, z = filtered fx, fy, fz in N), NAMED_VALUE_FLOAT ``<finger>_tz``
  (filtered τz in N·m), GRIP_WRENCH (raw and filtered, flags, depth) and, when the
  grip stage runs, NAMED_VALUE_FLOAT ``<finger>_gm``: the grip margin 0..1 (1: far from
  slip, 0: at the friction limit), NaN while there is no grasp.
* STATUSTEXT per alarm, at most one per (kind, finger) every ``alarm_interval_s``;
  overload and sensor faults are MAV_SEVERITY_WARNING, slip MAV_SEVERITY_NOTICE (a slip
  alarm comes at each slip onset and drop: ``seaskin: f0 SLIP linear margin 0.00``). A text
  longer than 50 bytes goes out in MAVLink 2 chunks (same ``id``, ``chunk_seq`` 0, 1, …;
  the last chunk shorter than 50 bytes, empty if need be).
* COMMAND_LONG MAV_CMD_USER_1 (31010) addressed to our ids (or broadcast): tare;
  param1 = finger node, or −1 for all, validated by :mod:`..core.command` as the Zenoh
  queryable validates its requests. Answered by COMMAND_ACK: ACCEPTED; TEMPORARILY_REJECTED
  when it is valid but cannot act now (in contact: unload and retry); DENIED when it is not
  valid (NaN, ±inf, no finger on that node: a retry cannot help); FAILED when it failed
  inside the gateway; UNSUPPORTED for other commands. Whatever is not ACCEPTED gets a
  STATUSTEXT ``seaskin: tare: <reason>``, the reason in the words of the Zenoh reply.
* With ``[mavlink] signing_key`` (MAVLink 2 signing, ``seaskin-gateway keys generate``)
  everything sent is signed and a command is acted on only when signed with that key:
  unsigned, wrongly signed and replayed commands are refused (no ACK) and counted in
  the health counters (``mavlink_refused``…). Without a key, commands are not
  authenticated (the demo); the ROV's config sets one.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import time
from collections.abc import Callable
from typing import Any

from ..core.command import CommandRequest, CommandValidator, Refusal
from ..core.gateway_config import GatewayConfig
from ..core.pipeline import WrenchBatch
from ..mavlink import dialect
from .base import Alarm, Sink

log = logging.getLogger(__name__)
MAV_CMD_TARE = 31010  # MAV_CMD_USER_1
CommandHandler = Callable[[CommandRequest | Refusal], dict[str, Any]]
STATUSTEXT_BYTES = 50


def connect(url: str, system_id: int, component_id: int) -> Any:
    """A pymavlink connection speaking the seaskin dialect (MAVLink 2)."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    mod = dialect.load()
    conn = mavutil.mavlink_connection(url, source_system=system_id,
                                      source_component=component_id, autoreconnect=True)
    conn.mav = mod.MAVLink(conn, srcSystem=system_id, srcComponent=component_id)
    conn.mav.robust_parsing = True
    return conn


class MavlinkSink(Sink):
    name = "mavlink"

    def __init__(self, cfg: GatewayConfig, handler: CommandHandler) -> None:
        m = cfg.mavlink
        self.cfg = cfg
        self.handler = handler
        self.validator = CommandValidator([f.name for f in cfg.fingers])
        self._text_id = 0
        self.mod = dialect.load()
        try:
            self.conn = connect(m.url, m.system_id, m.component_id)
        except Exception as exc:
            from ..core.errors import ConfigError

            raise ConfigError(cfg.source, "mavlink.url", f"cannot open {m.url!r}: {exc}"
                              ) from None
        self.signing = self._signing(cfg) if m.signing_key is not None else None
        self.mav = self.conn.mav  # after signing: use_mavlink2 makes a new MAVLink object
        self._period = 1.0 / m.rate_hz
        self._last_sent: dict[int, float] = {}
        self._last_alarm: dict[tuple[str, str], float] = {}
        self._next_heartbeat = 0.0
        self._t0 = time.monotonic()
        self._names = {f.node: f.name for f in cfg.fingers}
        self._nodes = {f.name: f.node for f in cfg.fingers}
        self.sent = 0
        # every received message also goes here (the grip assist: ..assist.AssistLink)
        self.on_message: Callable[[Any], None] | None = None

    def _signing(self, cfg: GatewayConfig) -> Any:
        from ..core.errors import ConfigError
        from ..security.mavsign import CommandSigning, use_mavlink2

        key = cfg.mavlink.signing_key
        try:
            signing = CommandSigning.from_file(key)  # type: ignore[arg-type]
        except (OSError, ValueError) as exc:
            raise ConfigError(cfg.source, "mavlink.signing_key",
                              f"cannot use {key}: {exc}; make one with "
                              "`seaskin-gateway keys generate`") from None
        use_mavlink2(self.conn, self.mod)
        self.conn.mav.robust_parsing = True
        signing.install(self.conn)
        log.info("MAVLink signing on: only commands signed with %s are accepted", key)
        return signing

    def counters(self) -> dict[str, int]:
        return {} if self.signing is None else self.signing.counters(self.conn)

    def _boot_ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000) & 0xFFFFFFFF

    def on_wrenches(self, batch: WrenchBatch) -> None:
        if len(batch) == 0:
            return
        now = time.monotonic()
        nodes = batch.node
        for node, name in self._names.items():
            last = self._last_sent.get(node, -math.inf)
            if now - last < self._period:
                continue
            idx = (nodes == node).nonzero()[0]
            if idx.size == 0:
                continue
            i = int(idx[-1])
            # on a fixed grid, so that turns arriving late do not lower the rate below
            # rate_hz (Cockpit/QGC show rates; a GCS counts them); re-anchored after a gap
            self._last_sent[node] = last + self._period if now - last < 2 * self._period \
                else now
            self._send(name, node, batch, i)

    def _send(self, name: str, node: int, b: WrenchBatch, i: int) -> None:
        w = [float(x) for x in b.wrench[i]]
        wf = [float(x) for x in b.wrench_filtered[i]]
        t_us = max(0, int(float(b.t[i]) * 1e6))
        mav = self.mav
        mav.debug_vect_send(f"{name[:8]}_F".encode(), t_us, wf[0], wf[1], wf[2])
        mav.named_value_float_send(self._boot_ms(), f"{name[:7]}_tz".encode(), wf[3])
        mav.grip_wrench_send(t_us, node, int(b.seq[i]) & 0xFF, int(b.flags[i]) & 0xFFFF,
                             w[0], w[1], w[2], w[3], wf[0], wf[1], wf[2], wf[3],
                             float(b.depth_pa[i]))
        self.sent += 3
        if b.grip is not None:  # the grip margin 0..1; NaN (MAVLink's unknown): no grasp
            mav.named_value_float_send(self._boot_ms(), grip_margin_name(name),
                                       float(b.grip.margin[i]))
            self.sent += 1

    def on_alarm(self, alarm: Alarm) -> None:
        now = time.monotonic()
        key = (alarm.kind, alarm.finger)
        if now - self._last_alarm.get(key, -math.inf) < self.cfg.mavlink.alarm_interval_s:
            return
        self._last_alarm[key] = now
        self._statustext(alarm.severity, alarm.text)

    def send_text(self, severity: int, text: str) -> None:
        """A STATUSTEXT ``seaskin: <text>`` now (chunked as needed; not rate-limited)."""
        self._statustext(severity, text)

    def _statustext(self, severity: int, text: str) -> None:
        chunks = statustext_chunks(f"seaskin: {text}")
        if len(chunks) == 1:
            self.mav.statustext_send(severity, chunks[0])
            return
        self._text_id = self._text_id % 0xFFFF + 1
        for seq, chunk in enumerate(chunks):
            self.mav.statustext_send(severity, chunk, id=self._text_id, chunk_seq=seq)

    def poll(self, now: float) -> None:
        if now >= self._next_heartbeat:
            m = self.mod
            self.mav.heartbeat_send(m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID,
                                    0, 0, m.MAV_STATE_ACTIVE)
            self._next_heartbeat = now + self.cfg.mavlink.heartbeat_s
        for _ in range(64):  # bounded: never starve the sample loop
            try:
                msg = self.conn.recv_msg()
            except OSError:
                return
            if msg is None:
                return
            if self.on_message is not None:
                self.on_message(msg)
            if msg.get_type() == "COMMAND_LONG":
                self._command(msg)

    def _command(self, msg: Any) -> None:
        m = self.mod
        ours = (msg.target_system in (0, self.cfg.mavlink.system_id)
                and msg.target_component in (0, self.cfg.mavlink.component_id))
        if not ours:
            return
        if self.signing is not None and not self.signing.accepts(self.conn, msg):
            return  # unauthenticated: refused and counted, never answered
        if msg.command != MAV_CMD_TARE:
            self.mav.command_ack_send(msg.command, m.MAV_RESULT_UNSUPPORTED, 0, 0,
                                      msg.get_srcSystem(), msg.get_srcComponent())
            return
        request: CommandRequest | Refusal
        try:
            request = self.validator.tare_node(float(msg.param1), self._names)
        except Refusal as exc:
            request = exc
        try:
            reply = self.handler(request)
        except Exception:  # answered all the same; the service counts its own failures
            log.exception("tare failed")
            reply = {"result": "error", "code": "internal", "reason": "failed inside the gateway"}
        result = {"applied": m.MAV_RESULT_ACCEPTED, "refused": m.MAV_RESULT_TEMPORARILY_REJECTED,
                  }.get(str(reply.get("result")), m.MAV_RESULT_DENIED)
        if reply.get("code") == "internal":
            result = m.MAV_RESULT_FAILED
        self.mav.command_ack_send(MAV_CMD_TARE, result, 0, 0, msg.get_srcSystem(),
                                  msg.get_srcComponent())
        if result != m.MAV_RESULT_ACCEPTED:
            self._statustext(m.MAV_SEVERITY_WARNING, f"tare: {reply.get('reason', '')}")

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.close()


def grip_margin_name(finger: str) -> bytes:
    """NAMED_VALUE_FLOAT name of a finger's grip margin: ``<finger>_gm`` in ≤ 10 bytes
    (the finger's name cut to 7)."""
    return f"{finger[:7]}_gm".encode()[:10]


def statustext_chunks(text: str) -> list[bytes]:
    """``text`` as UTF-8 STATUSTEXT chunks: one when it fits in 50 bytes; else chunks of
    exactly 50 bytes but the last, which is shorter (empty if need be), as a receiver
    finds the end. A character that would straddle two chunks moves to the next one,
    its place padded with spaces, so that every chunk is valid UTF-8 on its own."""
    data = text.encode()
    if len(data) <= STATUSTEXT_BYTES:
        return [data]
    out = []
    while len(data) >= STATUSTEXT_BYTES:
        cut = STATUSTEXT_BYTES
        while cut < len(data) and (data[cut] & 0xC0) == 0x80:  # inside a UTF-8 character
            cut -= 1
        out.append(data[:cut].ljust(STATUSTEXT_BYTES))
        data = data[cut:]
    out.append(data)
    return out
