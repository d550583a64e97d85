"""Commands against a real gateway (``cmdrig``: the service's loop with the real Zenoh and
MAVLink sinks, a virtual CAN bus): the selector form with eclipse-zenoh's Parameters,
replies and puts as ``application/json``, typed refusals, the gateway's log on Zenoh,
the SKIN_CMD frames it sends in the dive log's BLF, and a MAVLink tare with a param1 of
±inf or NaN (once an OverflowError that ended the loop) answered DENIED while the gateway
carries on; a command or a sink's poll failing inside is answered, counted, survived."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import can
import jsonschema
from seaskin_gateway.core import schema
from seaskin_gateway.core.types import Command
from support import free_udp_port

from .cmdrig import ICD, Rig

MAV_CMD_TARE = 31010


def gcs(port: int) -> Any:
    from pymavlink import mavutil
    from seaskin_gateway.mavlink import dialect
    from seaskin_gateway.security.mavsign import use_mavlink2

    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    use_mavlink2(conn, dialect.load())
    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=20)
    assert hb is not None, "no HEARTBEAT from the gateway"
    return conn


def tare(conn: Any, param1: float, command: int = MAV_CMD_TARE) -> tuple[int, list[str]]:
    """COMMAND_LONG → (COMMAND_ACK result, STATUSTEXT texts received until the ACK and
    shortly after it: the gateway sends its STATUSTEXT right after the ACK)."""
    conn.mav.command_long_send(1, 158, command, 0, param1, 0, 0, 0, 0, 0, 0)
    texts: list[str] = []
    result = None
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        m = conn.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.5)
        if m is None:
            if result is not None:
                break
            continue
        if m.get_type() == "STATUSTEXT":
            texts.append(m.text)
            if result is not None and len(m.text) < 50:
                break
        elif m.command == command:
            result = int(m.result)
            if result == 0:
                break
    assert result is not None, "no COMMAND_ACK"
    return result, texts


def test_selector_commands_with_zenoh_parameters(tmp_path: Path, zenoh_router) -> None:
    with Rig(tmp_path, zenoh_router.endpoint, free_udp_port()) as rig:
        status = rig.ask("?command=status")
        assert status["ok"] and [s["finger"] for s in status["status"]] == ["f0", "f1"]
        jsonschema.validate(status, schema.OTHER_SCHEMAS["command"])
        tared = rig.ask("?command=tare;finger=f1")  # valid; no baseline yet: refused
        assert tared["result"] == "refused" and list(tared["fingers"]) == ["f1"]
        rate = rig.ask("?command=set_rate;finger=f0;rate_hz=250")
        assert rate["ok"], rate
        bad = rig.ask("?command=set_rate;rate_hz=500.7")
        assert (bad["result"], bad["code"]) == ("error", "bad_type") and "500.7" in bad["reason"]
        assert rig.ask("?finger=f0")["code"] == "missing"
        sent = rig.marker()
        assert [(m.arbitration_id, ICD.decode_cmd(m.arbitration_id, bytes(m.data)).arg)
                for m in sent] == [(ICD.cmd_id[0], 250)]


def test_refusals_are_typed_and_logged_on_zenoh(tmp_path: Path, zenoh_router) -> None:
    with Rig(tmp_path, zenoh_router.endpoint, free_udp_port()) as rig:
        for payload, code in [(b'{"v":1,"command":"set_rate","args":{"rate_hz":true}}',
                               "bad_type"),
                              (b'{"v":1,"command":"set_rate","args":{"rate_hz":1e309}}',
                               "bad_json"),
                              (b'{"v":1,"command":"set_rate","args":[1,2]}', "bad_type"),
                              (b"[" * 1500 + b"]" * 1500, "bad_json"),
                              (b'{"v":2,"command":"status"}', "bad_version"),
                              (b'{"v":"1","command":"status"}', "bad_version")]:
            reply = rig.ask(payload=payload)
            assert (reply["ok"], reply["result"], reply["code"]) == (False, "error", code), reply
        assert rig.marker() == [], "a refused command reached the skins"
        logs = rig.wait(lambda: [r for r in rig.logs if "refused" in r["message"]], 10,
                        "the refusals on seaskin/rov1/gateway/log")
        for r in logs:
            jsonschema.validate(r, schema.PAYLOAD_SCHEMAS["log"])
        assert logs[0]["level"] == 3 and "bad_type" in logs[0]["message"]
        assert rig.service.counters()["commands_refused"] == 6


def test_mavlink_non_finite_tare_is_denied_and_the_gateway_carries_on(
        tmp_path: Path, zenoh_router) -> None:
    port = free_udp_port()
    with Rig(tmp_path, zenoh_router.endpoint, port, feed_hz=100) as rig:
        conn = gcs(port)
        try:
            for p1 in (math.inf, -math.inf, math.nan, 7.0, 2.5):
                result, texts = tare(conn, p1)
                assert result == 2, (p1, result)  # MAV_RESULT_DENIED: a retry cannot help
                assert texts and texts[0].startswith("seaskin: tare: "), texts
            assert tare(conn, 0, command=31011)[0] == 3  # UNSUPPORTED
            before = rig.wrenches
            rig.wait(lambda: rig.wrenches > before + 20, 10, "wrenches after the commands")
            assert rig.stop.is_set() is False and rig.service.counters()["commands_refused"] == 5
            assert rig.encodings == {"application/json"}
            assert rig.marker() == []
        finally:
            conn.close()


def test_a_failing_command_or_poll_is_answered_counted_and_survived(
        tmp_path: Path, zenoh_router, monkeypatch) -> None:
    port = free_udp_port()
    with Rig(tmp_path, zenoh_router.endpoint, port, feed_hz=100) as rig:
        conn = gcs(port)
        try:
            def broken(finger: object) -> object:
                raise OverflowError("cannot convert float infinity to integer")

            monkeypatch.setattr(rig.service.engine.pipeline, "tare", broken)
            reply = rig.ask(payload=schema.dumps(schema.command_request("tare")))
            assert (reply["result"], reply["code"]) == ("error", "internal")
            assert tare(conn, -1)[0] == 4  # MAV_RESULT_FAILED

            def bad_poll(now: float) -> None:
                raise RuntimeError("a sink's poll failed")

            monkeypatch.setattr(rig.mavlink, "poll", bad_poll)
            errors = rig.service.command_errors
            rig.wait(lambda: rig.service.command_errors > errors + 5, 10, "polls that failed")
            before = rig.wrenches
            rig.wait(lambda: rig.wrenches > before + 20, 10, "wrenches after the failures")
            assert rig.ask("?command=status")["ok"]
            assert rig.service.counters()["command_errors"] >= 7
        finally:
            conn.close()


def test_dive_log_blf_holds_the_gateways_own_skin_cmds(tmp_path: Path, zenoh_router) -> None:
    with Rig(tmp_path, zenoh_router.endpoint, free_udp_port(), divelog=tmp_path / "dl") as rig:
        rig.ask("?command=set_rate;rate_hz=300")
        rig.ask("?command=stop;finger=f1")
        sent = rig.marker()
        assert len(sent) == 3
        blf = rig.dive.can_path
    frames = [m for m in can.BLFReader(str(blf)) if m.arbitration_id in ICD.cmd_id.values()]
    got = [(m.arbitration_id, ICD.decode_cmd(m.arbitration_id, bytes(m.data)).cmd, m.is_rx)
           for m in frames]
    assert got == [(ICD.cmd_id[0], Command.SET_SAMPLE_RATE, False),
                   (ICD.cmd_id[1], Command.SET_SAMPLE_RATE, False),
                   (ICD.cmd_id[1], Command.STOP_STREAMING, False),
                   (ICD.cmd_id[0], Command.START_STREAMING, False)]
    assert all(abs(m.timestamp - time.time()) < 120 for m in frames)
