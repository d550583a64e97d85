"""`seaskin-gateway keys generate`, and a Zenoh router secured with what it writes.

The router runs in its own process (``seaskin-gateway router --zenoh zenoh-router.json5``);
sessions of each role connect with the generated client configs. Shown: the top-side
subscribes but its command queries never reach the gateway; the operator's do; a
session without a certificate, or with one from another CA, cannot open at all.
"""

from __future__ import annotations

import stat
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from seaskin_gateway.core import schema
from seaskin_gateway.security import pki
from support import free_port, script, stop_process, wait_port

from . import rig

VEHICLE = "rov1"


def _keys(out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([script("seaskin-gateway"), "keys", "generate", "--out", str(out),
                           *extra], capture_output=True, text=True, timeout=60)


@pytest.fixture(scope="module")
def secured(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, int]]:
    out = tmp_path_factory.mktemp("secrets")
    port = free_port()
    proc = _keys(out, "--endpoint", f"tls/localhost:{port}")
    assert proc.returncode == 0, proc.stderr
    router = subprocess.Popen([script("seaskin-gateway"), "router", "--zenoh",
                               str(out / "zenoh-router.json5")],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_port(port, router)
        yield out, port
    finally:
        stop_process(router)


def test_generated_keys_are_private_and_chain_to_the_ca(secured: tuple[Path, int]) -> None:
    out, _ = secured
    assert stat.S_IMODE(out.stat().st_mode) == 0o700
    for key in [*out.glob("*.key")]:
        assert stat.S_IMODE(key.stat().st_mode) == 0o600, key
    assert len(bytes.fromhex((out / "mavlink.key").read_text().strip())) == 32
    for name in ("router", "gateway", "topside", "operator"):
        assert pki.verify(out / "ca.crt", out / f"{name}.crt")
    text = subprocess.run(["openssl", "x509", "-in", str(out / "router.crt"), "-noout",
                           "-ext", "subjectAltName"], capture_output=True, text=True).stdout
    assert "IP Address:127.0.0.1" in text and "DNS:localhost" in text


def test_keys_are_never_silently_overwritten(secured: tuple[Path, int]) -> None:
    out, _ = secured
    before = (out / "mavlink.key").read_bytes()
    proc = _keys(out)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "--force" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert (out / "mavlink.key").read_bytes() == before


_open = rig.zenoh_session


def _wait(cond: Any, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return bool(cond())


def test_topside_subscribes_only_the_operator_commands(secured: tuple[Path, int]) -> None:
    out, _ = secured
    key_cmd = schema.key_command(VEHICLE)
    key_wrench = schema.key_wrench(VEHICLE, "f0")
    seen: list[bytes] = []
    gateway = _open(out / "zenoh-gateway.json5")
    try:
        gateway.declare_queryable(key_cmd, lambda q: (
            seen.append(q.payload.to_bytes() if q.payload else b""),
            q.reply(key_cmd, schema.dumps(schema.command_reply(ok=True, result="applied")))))
        pub = gateway.declare_publisher(key_wrench)
        results = {}
        for role in ("topside", "operator"):
            session = _open(out / f"zenoh-{role}.json5")
            try:
                got: list[Any] = []
                session.declare_subscriber(f"{schema.ROOT}/**", got.append)
                # publish until the subscription has propagated through the router
                assert _wait(lambda p=pub, g=got: (p.put(b"{}"), bool(g))[1]), role
                request = schema.dumps(schema.command_request("tare", "f0"))
                replies = list(session.get(key_cmd, payload=request, timeout=2.0))
                results[role] = [r.ok is not None for r in replies]
            finally:
                session.close()
        assert results["topside"] == []  # refused by the router's ACL
        assert results["operator"] == [True]
        assert len(seen) == 1  # only the operator's query reached the gateway
        # nor may a watcher publish into seaskin/**: a forged wrench reaches nobody
        forged: list[Any] = []
        honest: list[Any] = []
        listener = _open(out / "zenoh-operator.json5")
        forger = _open(out / "zenoh-topside.json5")
        try:
            listener.declare_subscriber(key_wrench, lambda s: (
                forged if s.payload.to_bytes() == b"forged" else honest).append(s))
            fake = forger.declare_publisher(key_wrench)
            # both publish; once the honest samples flow, the forged ones had every chance
            assert _wait(lambda: (pub.put(b"{}"), fake.put(b"forged"), len(honest) > 5)[2])
            assert forged == []
        finally:
            forger.close()
            listener.close()
    finally:
        gateway.close()


def test_sessions_without_our_certificate_cannot_open(secured: tuple[Path, int],
                                                      tmp_path: Path) -> None:
    out, port = secured
    base = {"mode": "client", "connect/endpoints": [f"tls/localhost:{port}"],
            "scouting/multicast/enabled": False}
    with pytest.raises(Exception, match="connect"):
        _open({**base, "transport/link/tls": {"root_ca_certificate": str(out / "ca.crt")}})
    # a certificate named "operator", but signed by a CA the router does not trust
    rogue = tmp_path / "rogue"
    ca = pki.make_ca(rogue, common_name="rogue-ca")
    pki.make_leaf(ca, rogue, "operator")
    assert not pki.verify(out / "ca.crt", rogue / "operator.crt")
    tls = {"root_ca_certificate": str(out / "ca.crt"), "enable_mtls": True,
           "connect_private_key": str(rogue / "operator.key"),
           "connect_certificate": str(rogue / "operator.crt")}
    with pytest.raises(Exception, match="connect"):
        _open({**base, "transport/link/tls": tls})
    # and plain TCP to the TLS port gets nowhere either
    with pytest.raises(Exception, match="connect"):
        _open({**base, "connect/endpoints": [f"tcp/127.0.0.1:{port}"]})
