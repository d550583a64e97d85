"""Hostile commands (hypothesis) against a live gateway (``cmdrig``: the service's loop with
the real Zenoh and MAVLink sinks on a virtual CAN bus, samples streaming in).

* Zenoh payloads: request objects of every shape (wrong types, booleans for numbers,
  fractions, huge numbers, lists, nesting, unknown fields and versions) and raw bytes
  (truncated JSON, deep nesting, NaN, 1e309, invalid UTF-8). The reply agrees with the
  request's JSON Schema (``core.command.request_schema``, checked by the independent
  ``jsonschema``): what the schema refuses gets a typed refusal (a code of
  ``REFUSAL_CODES`` and a reason), never ``internal``; what it accepts is acted on.
* Zenoh selectors: any parameters; a typed answer, never ``internal``.
* MAVLink over UDP: raw datagrams of any bytes, then COMMAND_LONG with any command id and
  params (NaN, ±inf, huge): a tare for a configured node or −1 is ACCEPTED or
  TEMPORARILY_REJECTED, any other tare DENIED, any other command UNSUPPORTED.

Nothing reaches the skins (no SKIN_CMD frame on the bus but the test's own marker) and the
gateway keeps publishing. Figures (requests tried per path, refusals by code) are printed.
"""

from __future__ import annotations

import json
import math
import string
import time
from collections import Counter
from pathlib import Path
from typing import Any

import jsonschema
import orjson
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from seaskin_gateway.core import command
from support import Figures, free_udp_port

from .cmdrig import Rig
from .test_commands_live import gcs

FUZZ = settings(deadline=None, suppress_health_check=list(HealthCheck), database=None)
SCHEMA = jsonschema.Draft202012Validator(command.request_schema(["f0", "f1"]))
MAX_MAVLINK_FRAME = 280  # bytes: MAVLink 2 header, 255-byte payload, CRC, signature
SENDS = ("start", "stop", "set_rate")  # valid ones would send SKIN_CMDs: not generated

scalars = (st.none() | st.booleans() | st.integers(-(2**70), 2**70)
           | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=12))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3)
                      | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=12)
rates = (st.integers(-5, 70000) | st.floats(-10, 1e6) | st.booleans() | st.text(max_size=5)
         | st.just(500.7) | st.just(10**30) | values)
requests = st.fixed_dictionaries({}, optional={
    "v": st.just(1) | st.sampled_from([2, "1", True, 1.0, 0, None]) | values,
    "command": st.sampled_from([*command.COMMAND_ARGS, "reboot", ""]) | values,
    "finger": st.sampled_from([None, "f0", "f1", "f9", "", "F0"]) | values,
    "args": (st.just({}) | st.fixed_dictionaries({}, optional={"rate_hz": rates, "x": values})
             | values),
    "extra": values,
})


def _deep(depth: int) -> bytes:
    return b'{"v":1,"command":"tare","finger":' + b"[" * depth + b"]" * depth + b"}"


raw_payloads = (st.binary(min_size=1, max_size=64)
                | st.integers(1, 3000).map(_deep)
                | st.sampled_from([b'{"v":1,"command":"set_rate","args":{"rate_hz":1e309}}',
                                   b'{"v":1,"command":NaN}', b'{"v":1,', b"\xff\xfe\x00",
                                   b'{"v":1,"command":"tare","finger":"\\ud800"}',
                                   b" " * 5000, b"null", b"[]", b'"tare"']))
safe = string.ascii_letters + string.digits + "._-+"
selectors = st.lists(st.tuples(st.sampled_from(["command", "finger", "rate_hz", "v", "x"])
                               | st.text(safe, min_size=1, max_size=6),
                               st.text(safe, max_size=8)), max_size=5)


def _check_refusal(reply: dict[str, Any], what: object, codes: Counter[str]) -> None:
    assert reply["ok"] is False and reply["result"] == "error", (what, reply)
    assert reply.get("code") in command.REFUSAL_CODES, (what, reply)
    assert isinstance(reply["reason"], str) and reply["reason"], (what, reply)
    codes[reply["code"]] += 1


def test_hostile_commands_are_refused_and_never_reach_the_skins(
        tmp_path: Path, zenoh_router, figures: Figures) -> None:
    port = free_udp_port()
    tried: Counter[str] = Counter()
    codes: Counter[str] = Counter()
    acks: Counter[int] = Counter()
    resent: Counter[str] = Counter()
    started = time.monotonic()
    with Rig(tmp_path, zenoh_router.endpoint, port, feed_hz=100) as rig:
        conn = gcs(port)
        wrenches_before = rig.wrenches

        @settings(FUZZ, max_examples=250)
        @given(requests)
        def zenoh_objects(req: dict[str, Any]) -> None:
            valid = SCHEMA.is_valid(req)
            assume(not (valid and req.get("command") in SENDS))
            tried["zenoh payload"] += 1
            reply = rig.ask(payload=json.dumps(req).encode())
            if valid:
                assert reply["result"] in ("applied", "refused"), (req, reply)
            else:
                _check_refusal(reply, req, codes)

        @settings(FUZZ, max_examples=80)
        @given(raw_payloads)
        def zenoh_bytes(data: bytes) -> None:
            try:
                valid = SCHEMA.is_valid(orjson.loads(data))
            except orjson.JSONDecodeError:
                valid = False
            assume(not valid)
            tried["zenoh payload"] += 1
            _check_refusal(rig.ask(payload=data), data[:40], codes)

        @settings(FUZZ, max_examples=100)
        @given(selectors)
        def zenoh_selectors(params: list[tuple[str, str]]) -> None:
            assume(not any(k == "command" and v in SENDS for k, v in params))
            tried["zenoh selector"] += 1
            selector = "?" + ";".join(f"{k}={v}" for k, v in params) if params else ""
            reply = rig.ask(selector)
            if reply["result"] == "error":
                _check_refusal(reply, params, codes)

        floats = st.floats(width=32) | st.sampled_from([math.nan, math.inf, -math.inf, -1.0,
                                                         0.0, 1.0, 7.0, 3e38, -2.0])

        @settings(FUZZ, max_examples=150)
        @given(st.just(31010) | st.integers(0, 65535), floats, st.lists(floats, min_size=6,
                                                                        max_size=6))
        def mavlink(cmd: int, p1: float, rest: list[float]) -> None:
            tried["mavlink"] += 1
            result = None
            for attempt in range(3):  # a ground station resends a command not acknowledged
                conn.mav.command_long_send(1, 158, cmd, attempt, p1, *rest)
                deadline = time.monotonic() + 2
                while result is None and time.monotonic() < deadline:
                    m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
                    if m is not None and m.command == cmd:
                        result = int(m.result)
                if result is not None:
                    break
                resent["mavlink"] += 1
            assert result is not None, f"no COMMAND_ACK for {cmd} {p1}"
            acks[result] += 1
            if cmd != 31010:
                assert result == 3, (cmd, result)  # UNSUPPORTED
            elif p1 in (-1.0, 0.0, 1.0):
                assert result in (0, 1), (p1, result)  # ACCEPTED / TEMPORARILY_REJECTED
            else:
                assert result == 2, (p1, result)  # DENIED

        @settings(FUZZ, max_examples=60)
        @given(st.binary(min_size=1, max_size=280))
        def mavlink_bytes(data: bytes) -> None:
            tried["mavlink raw datagram"] += 1
            # garbage, truncated or foreign packets on the command socket: pymavlink parses
            # a stream, so a truncated packet can swallow the next datagram (the next
            # command goes unanswered once and is resent, as ground stations do)
            conn.write(data)

        try:
            zenoh_objects()
            zenoh_bytes()
            zenoh_selectors()
            mavlink_bytes()
            # the last garbage datagram may have left the gateway's stream parser inside a
            # packet that declared up to 280 bytes: zeros complete it (it fails its CRC)
            # and are then skipped, as a ground station's heartbeats would do in time
            conn.write(bytes(MAX_MAVLINK_FRAME))
            mavlink()  # each answered as before: the garbage changed nothing
            sent = rig.marker()
            assert sent == [], f"SKIN_CMD frames reached the skins: {sent}"
            after = rig.wrenches
            rig.wait(lambda: rig.wrenches > after + 20, 10, "wrenches after the fuzzing")
            internal = rig.service.command_errors
        finally:
            conn.close()
    figures(f"\n[fuzz] commands: {sum(tried.values())} requests tried ("
            + ", ".join(f"{k} {v}" for k, v in sorted(tried.items()))
            + "), refusals " + ", ".join(f"{k} {v}" for k, v in sorted(codes.items()))
            + ", MAVLink ACKs " + ", ".join(f"{k}: {v}" for k, v in sorted(acks.items()))
            + f" (resent after no ACK {resent['mavlink']})"
            + f", internal errors {internal}, SKIN_CMDs reaching the skins 0, "
            f"{rig.wrenches - wrenches_before} wrenches published meanwhile, "
            f"{time.monotonic() - started:.1f} s")
    assert internal == 0
