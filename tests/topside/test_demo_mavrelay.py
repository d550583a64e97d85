"""The demo's MAVLink relay on real UDP sockets: gateway, simulated autopilot (the
gripper) and a ground station each see what they would on a vehicle's router."""

from __future__ import annotations

import socket

from seaskin_host.topside.mavrelay import MavRelay, udp_address


def _udp() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(5.0)
    return s


def test_every_side_hears_the_others() -> None:
    ap, gcs, gw = _udp(), _udp(), _udp()
    relay = MavRelay(ap.getsockname()[1], gcs.getsockname())
    try:
        gw.sendto(b"from-gateway", ("127.0.0.1", relay.port))
        data, ap_peer = ap.recvfrom(100)
        assert data == b"from-gateway"
        data, gcs_peer = gcs.recvfrom(100)
        assert data == b"from-gateway"
        ap.sendto(b"from-autopilot", ap_peer)  # udpin answers whoever spoke last
        assert gw.recvfrom(100)[0] == b"from-autopilot"
        assert gcs.recvfrom(100)[0] == b"from-autopilot"
        gcs.sendto(b"from-pilot", gcs_peer)  # a ground station answers the source port
        assert ap.recvfrom(100)[0] == b"from-pilot"
        assert gw.recvfrom(100)[0] == b"from-pilot"
    finally:
        relay.close()
        for s in (ap, gcs, gw):
            s.close()


def test_udp_address() -> None:
    assert udp_address("udpout:127.0.0.1:14550") == ("127.0.0.1", 14550)
    assert udp_address("tcp:127.0.0.1:5760") is None
    assert udp_address("udpout:host") is None
