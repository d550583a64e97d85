"""The real gateway with ``[mavlink] signing_key``: only signed tares are acted on.

A ground station sends COMMAND_LONG tare three ways over real UDP: unsigned, signed
with another key, and signed with the gateway's key. Only the last is answered
(COMMAND_ACK); the gateway's health counts what it refused.
"""

from __future__ import annotations

import secrets
import time
from pathlib import Path
from typing import Any

from support import free_udp_port

from . import rig

MAV_CMD_TARE = 31010


def _gcs(port: int, key: bytes | None) -> Any:
    from pymavlink import mavutil
    from seaskin_gateway.mavlink import dialect
    from seaskin_gateway.security.mavsign import use_mavlink2

    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                     source_component=190)
    use_mavlink2(gcs, dialect.load())
    if key is not None:
        gcs.setup_signing(key, sign_outgoing=True)
    return gcs


def _acks(gcs: Any, tries: int = 3) -> list[int]:
    """Send ``tries`` tares for all fingers, giving each a second to be acknowledged."""
    acks: list[int] = []
    for _ in range(tries):
        gcs.mav.command_long_send(1, 158, MAV_CMD_TARE, 0, -1, 0, 0, 0, 0, 0, 0)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            m = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
            if m is not None and m.command == MAV_CMD_TARE:
                acks.append(int(m.result))
                break
    return acks


def test_only_signed_commands_are_acted_on(tmp_path: Path, can_remote) -> None:
    key = secrets.token_bytes(32)
    key_file = tmp_path / "mavlink.key"
    key_file.write_text(key.hex() + "\n")
    port = free_udp_port()
    cfg = rig.write_config(tmp_path / "gw.toml", channel=can_remote.channel,
                           model_dir=rig.model(tmp_path / "model"),
                           mavlink=f"udpout:127.0.0.1:{port}",
                           extra=f'signing_key = "{key_file}"\n')
    sim = rig.sim(can_remote.channel, "--duration", "120")
    gw = rig.gateway(cfg)
    try:
        unsigned = _gcs(port, None)
        try:
            hb = unsigned.recv_match(type="HEARTBEAT", blocking=True, timeout=30)
            assert hb is not None, "no HEARTBEAT from the gateway"
            assert _acks(unsigned) == [], "an unsigned tare was answered"
        finally:
            unsigned.close()
        forged = _gcs(port, secrets.token_bytes(32))
        try:
            assert _acks(forged) == [], "a tare signed with another key was answered"
        finally:
            forged.close()
        operator = _gcs(port, key)
        try:
            hb = operator.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
            assert hb is not None and hb.get_signed(), "the gateway must sign what it sends"
            got = _acks(operator, tries=5)
            assert got, "a correctly signed tare was never acknowledged"
        finally:
            operator.close()
    finally:
        gw.stop()
        sim.stop()
