"""Two "hosts" in network namespaces joined by a veth pair (root only; cleaned up always).

Addresses 10.213.0.1 (the ROV) and 10.213.0.2 (the top-side) exist only on this veth,
inside these namespaces. Processes run in a host with :meth:`Host.prefix`
(``ip netns exec NAME``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

ROV_IP = "10.213.0.1"
TOP_IP = "10.213.0.2"


class NetnsUnavailable(Exception):
    pass


def _ip(*args: str) -> None:
    proc = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)
    if proc.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {proc.stderr.strip()}")


@dataclass(frozen=True)
class Host:
    ns: str
    dev: str
    ip: str

    @property
    def prefix(self) -> list[str]:
        return ["ip", "netns", "exec", self.ns]

    def link(self, up: bool) -> None:
        _ip("-n", self.ns, "link", "set", self.dev, "up" if up else "down")

    def run(self, *cmd: str, timeout: float = 20.0) -> subprocess.CompletedProcess[str]:
        return subprocess.run([*self.prefix, *cmd], capture_output=True, text=True,
                              timeout=timeout)


@contextmanager
def two_hosts() -> Iterator[tuple[Host, Host]]:
    if os.geteuid() != 0 or shutil.which("ip") is None:
        raise NetnsUnavailable("needs root and iproute2")
    tag = f"{os.getpid() % 100000}"
    rov = Host(f"ssk-rov-{tag}", f"sskr{tag}", ROV_IP)
    top = Host(f"ssk-top-{tag}", f"sskt{tag}", TOP_IP)
    try:
        _ip("netns", "add", rov.ns)
    except RuntimeError as exc:
        raise NetnsUnavailable(str(exc)) from None
    try:
        _ip("netns", "add", top.ns)
        _ip("link", "add", rov.dev, "type", "veth", "peer", "name", top.dev)
        for h in (rov, top):
            _ip("link", "set", h.dev, "netns", h.ns)
            _ip("-n", h.ns, "addr", "add", f"{h.ip}/24", "dev", h.dev)
            _ip("-n", h.ns, "link", "set", "lo", "up")
            h.link(True)
        yield rov, top
    finally:
        for h in (rov, top):
            subprocess.run(["ip", "netns", "del", h.ns], capture_output=True, timeout=20)
