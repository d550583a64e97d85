"""MAVLink 2 signing over real UDP: signed commands accepted, the rest refused and counted.

The receiving side is set up exactly as the gateway's MAVLink sink must be
(:class:`seaskin_gateway.security.mavsign.CommandSigning`); the sender is a pymavlink
ground station, with the right key, a wrong key, or none; a captured signed command
replayed later is refused too (pymavlink's per-link timestamp check).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from seaskin_gateway.core.errors import ConfigError
from seaskin_gateway.security import mavsign, pki
from support import free_udp_port

MAV_CMD_USER_1 = 31010  # stands in for the gateway's tare command


@pytest.fixture
def link(tmp_path: Path) -> Iterator[tuple[Any, mavsign.CommandSigning, bytes, int]]:
    from pymavlink import mavutil

    key = pki.write_signing_key(tmp_path / "mavlink.key")
    port = free_udp_port()
    rx = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1,
                                    source_component=191)
    mavsign.use_mavlink2(rx)
    signing = mavsign.CommandSigning.from_file(tmp_path / "mavlink.key")
    signing.install(rx)
    try:
        yield rx, signing, key, port
    finally:
        rx.close()


def _ground(port: int, key: bytes | None, link_id: int = 1) -> Any:
    from pymavlink import mavutil

    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                     source_component=190)
    mavsign.use_mavlink2(gcs)
    if key is not None:
        gcs.setup_signing(key, sign_outgoing=True, link_id=link_id)
    return gcs


def _command(gcs: Any, param1: float) -> None:
    gcs.mav.command_long_send(1, 191, MAV_CMD_USER_1, 0, param1, 0, 0, 0, 0, 0, 0)


def _drain(rx: Any, want: int, timeout: float = 3.0) -> list[Any]:
    """Everything received until ``want`` messages (good or BAD_DATA) or the deadline."""
    out: list[Any] = []
    deadline = time.monotonic() + timeout
    while len(out) < want and time.monotonic() < deadline:
        m = rx.recv_match(blocking=True, timeout=0.1)
        if m is not None:
            out.append(m)
    return out


def test_only_correctly_signed_commands_are_accepted(link: Any) -> None:
    rx, signing, key, port = link
    good, unsigned, wrong = _ground(port, key), _ground(port, None), _ground(port, bytes(32))
    try:
        _command(good, 1.0)
        _command(unsigned, 2.0)
        _command(wrong, 3.0)
        unsigned.mav.heartbeat_send(6, 8, 0, 0, 0)  # telemetry may come unsigned
        _command(good, 4.0)
        msgs = _drain(rx, 5)
    finally:
        for g in (good, unsigned, wrong):
            g.close()
    commands = [m for m in msgs if m.get_type() == "COMMAND_LONG"]
    assert [m.param1 for m in commands] == [1.0, 4.0]
    assert all(signing.accepts(rx, m) for m in commands)
    assert [m.get_type() for m in msgs].count("BAD_DATA") == 2
    assert [m.get_type() for m in msgs].count("HEARTBEAT") == 1
    c = signing.counters(rx)
    assert c["mavlink_refused"] == 2
    assert c["mavlink_bad_signature"] == 1
    assert c["mavlink_signed_ok"] == 2
    assert c["mavlink_unsigned_accepted"] == 1


def test_a_replayed_signed_command_is_refused(link: Any) -> None:
    import socket

    rx, signing, key, port = link
    good = _ground(port, key)
    try:
        msg = good.mav.command_long_encode(1, 191, MAV_CMD_USER_1, 0, 9.0, 0, 0, 0, 0, 0, 0)
        raw = msg.pack(good.mav)
        good.write(raw)
        first = _drain(rx, 1)
    finally:
        good.close()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(bytes(raw), ("127.0.0.1", port))  # an eavesdropper replays it
    again = _drain(rx, 1)
    assert [m.get_type() for m in first] == ["COMMAND_LONG"]
    assert [m.get_type() for m in again] == ["BAD_DATA"]
    assert signing.counters(rx)["mavlink_refused"] == 1


def test_a_command_from_an_unsigned_parser_is_not_trusted() -> None:
    from pymavlink.dialects.v20 import common

    signing = mavsign.CommandSigning(bytes(range(32)))
    mav = common.MAVLink(None)
    msg = mav.command_long_encode(1, 191, MAV_CMD_USER_1, 0, 1.0, 0, 0, 0, 0, 0, 0)
    assert not signing.accepts(object(), msg)
    assert signing.refused_extra == 1


def test_a_forged_future_timestamp_does_not_lock_out_the_operator(link: Any) -> None:
    rx, _, key, port = link
    good = _ground(port, key)
    forger = _ground(port, bytes(32))  # same link id, system and component as `good`
    try:
        forger.mav.signing.timestamp += 10**12  # far in the future
        _command(forger, 5.0)
        _command(good, 6.0)
        msgs = _drain(rx, 2)
    finally:
        good.close()
        forger.close()
    assert [m.get_type() for m in msgs] == ["BAD_DATA", "COMMAND_LONG"]
    assert msgs[1].param1 == 6.0


@pytest.mark.parametrize("text, message", [
    ("", "64 hex digits"), ("abc", "64 hex digits"), ("passphrase:short", "shorter than 8")])
def test_bad_key_files_name_the_file(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "mavlink.key"
    p.write_text(text)
    with pytest.raises(ConfigError, match=message) as err:
        mavsign.load_signing_key(p)
    assert str(p) in str(err.value)
    with pytest.raises(ConfigError, match="not found"):
        mavsign.load_signing_key(tmp_path / "missing.key")


def test_passphrase_keys_match_mavproxy() -> None:
    import hashlib

    assert mavsign.passphrase_key("correct horse") == hashlib.sha256(b"correct horse").digest()
