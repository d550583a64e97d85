"""A MAVLink router in miniature for the demo (what mavlink-router does on a vehicle).

The gateway sends to :attr:`MavRelay.port` (``udpout``); every datagram goes on, as is,
to the simulated gripper (the autopilot, ``udpin`` on ``autopilot_port``) and to the
ground station's address (``udpout:host:port``, 14550 by default, as before); what the
gripper sends comes back to the gateway and goes to the ground station too; what a
ground station sends (a pilot's DO_SET_SERVO) reaches both the gripper and the gateway,
so the gateway's grip assist sees the pilot take the gripper. Nothing is parsed.
"""

from __future__ import annotations

import contextlib
import selectors
import socket
import threading


def udp_address(url: str) -> tuple[str, int] | None:
    """``udpout:HOST:PORT`` (or ``udp:``) → (host, port); None for other URLs."""
    kind, _, rest = url.partition(":")
    host, _, port = rest.rpartition(":")
    if kind not in ("udpout", "udp") or not port.isdigit():
        return None
    return host, int(port)


class MavRelay:
    def __init__(self, autopilot_port: int, gcs: tuple[str, int] | None) -> None:
        self.gw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gw.bind(("127.0.0.1", 0))
        self.port = int(self.gw.getsockname()[1])
        self.ap = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.ap.connect(("127.0.0.1", autopilot_port))
        self.gcs_addr = gcs
        self.gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gcs.bind(("127.0.0.1", 0))
        self.gw_addr: tuple[str, int] | None = None
        self.datagrams = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mavrelay", daemon=True)
        self._thread.start()

    def _send(self, sock: socket.socket, data: bytes, addr: tuple[str, int] | None = None,
              ) -> None:
        with contextlib.suppress(OSError):  # nobody listening (no ground station): fine
            if addr is None:
                sock.send(data)
            else:
                sock.sendto(data, addr)

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        for s in (self.gw, self.ap, self.gcs):
            sel.register(s, selectors.EVENT_READ)
        while not self._stop.is_set():
            for key, _ in sel.select(timeout=0.2):
                sock = key.fileobj
                try:
                    data, addr = sock.recvfrom(65536)  # type: ignore[union-attr]
                except OSError:
                    continue
                self.datagrams += 1
                if sock is self.gw:
                    self.gw_addr = addr
                    self._send(self.ap, data)
                    if self.gcs_addr is not None:
                        self._send(self.gcs, data, self.gcs_addr)
                elif sock is self.ap:
                    if self.gw_addr is not None:
                        self._send(self.gw, data, self.gw_addr)
                    if self.gcs_addr is not None:
                        self._send(self.gcs, data, self.gcs_addr)
                else:  # a ground station answering on our source port
                    self._send(self.ap, data)
                    if self.gw_addr is not None:
                        self._send(self.gw, data, self.gw_addr)
        sel.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for s in (self.gw, self.ap, self.gcs):
            s.close()
