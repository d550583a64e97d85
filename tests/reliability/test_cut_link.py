"""Cut the tether for 10 s: the gateway keeps running and logging, Zenoh and MAVLink
resume by themselves, and the top-side monitor marks the data stale meanwhile.

Two network namespaces joined by a veth pair. On the "ROV": the remote CAN bus, the
simulator, a Zenoh router and the gateway. On the "top-side": `seaskin-host monitor` (a
client of the ROV's router across the veth) and a pymavlink ground station. The link is
set down with `ip link`, then up again.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from support import free_ports, script

from . import rig
from .netns import Host, NetnsUnavailable, two_hosts

pytestmark = pytest.mark.netns

DOWN_S = 10.0
STALE_AFTER_S = 1.0

GCS = """
import os, sys, time
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil
conn = mavutil.mavlink_connection(sys.argv[1])
print("gcs: listening", flush=True)
while True:
    m = conn.recv_match(blocking=True, timeout=1.0)
    if m is not None and m.get_type() in ("HEARTBEAT", "DEBUG_VECT"):
        print("mav", m.get_type(), f"{time.time():.3f}", flush=True)
"""

STATE = """
import sys, urllib.request
print(urllib.request.urlopen(sys.argv[1], timeout=2).read().decode())
"""


@pytest.fixture
def hosts() -> Iterator[tuple[Host, Host]]:
    try:
        with two_hosts() as pair:
            yield pair
    except NetnsUnavailable as exc:
        pytest.skip(f"network namespaces unavailable: {exc}")


def _state(top: Host, port: int) -> dict[str, Any] | None:
    proc = top.run(script("python"), "-c", STATE, f"http://127.0.0.1:{port}/api/state")
    if proc.returncode != 0:
        return None
    data = json.loads(proc.stdout)
    for v in data["vehicles"]:
        if v["vehicle"] == "rov1":
            return v
    return None


def _stale(v: dict[str, Any] | None) -> bool:
    return v is None or v["stale"] or any("stale" in f["alarms"] for f in v["fingers"])


def _mav_times(gcs: rig.Proc) -> list[float]:
    return [float(line.split()[2]) for line in list(gcs.out) if line.startswith("mav ")]


def test_tether_cut_for_10_s(tmp_path: Path, hosts: tuple[Host, Host]) -> None:
    rov, top = hosts
    can_port, router_port, mav_port, web_port = free_ports(4)
    channel = f"ws://127.0.0.1:{can_port}/"
    dives = tmp_path / "dives"
    cfg = rig.write_config(tmp_path / "gw.toml", channel=channel,
                           model_dir=rig.model(tmp_path / "model"),
                           zenoh=[f"tcp/127.0.0.1:{router_port}"],
                           mavlink=f"udpout:{top.ip}:{mav_port}", divelog=dives)
    procs: list[rig.Proc] = []
    try:
        bus = rig.Proc([script("python"), "-m", "can_remote", "-i", "virtual", "-c", "vbus0",
                        "-H", "127.0.0.1", "-p", str(can_port)], prefix=rov.prefix)
        procs.append(bus)
        bus.wait_line("listening")
        router = rig.Proc([script("seaskin-gateway"), "router",
                           "--listen", f"tcp/127.0.0.1:{router_port}",
                           "--listen", f"tcp/{rov.ip}:{router_port}"], prefix=rov.prefix)
        procs.append(router)
        router.wait_line("zenoh router listening")
        procs.append(rig.sim(channel, "--duration", "300", prefix=rov.prefix))
        gw = rig.gateway(cfg, prefix=rov.prefix)
        procs.append(gw)
        gcs = rig.Proc([script("python"), "-c", GCS, f"udpin:{top.ip}:{mav_port}"],
                       prefix=top.prefix)
        procs.append(gcs)
        gcs.wait_line("gcs: listening")
        monitor = rig.Proc([script("seaskin-host"), "monitor", "--mode", "client",
                            "--connect", f"tcp/{rov.ip}:{router_port}", "--port",
                            str(web_port), "--stale-after", str(STALE_AFTER_S)],
                           prefix=top.prefix)
        procs.append(monitor)
        monitor.wait_line("dashboard:")

        rig.wait_for(lambda: not _stale(_state(top, web_port)), 60, "live data top-side",
                     every=0.25)
        rig.wait_for(lambda: len(_mav_times(gcs)) > 5, 90, "MAVLink top-side")

        # -- cut ------------------------------------------------------------------------
        mcap = next(dives.glob("gateway-*.mcap"))
        size_at_cut = mcap.stat().st_size
        top.link(False)
        cut = time.monotonic()
        cut_wall = time.time()
        rig.wait_for(lambda: _stale(_state(top, web_port)), STALE_AFTER_S + 4,
                     "the monitor to mark the data stale", every=0.25)
        stale_after = time.monotonic() - cut
        stale_polls = 0
        while time.monotonic() - cut < DOWN_S:  # bounded: the 10 s of link-down
            assert _stale(_state(top, web_port)), "fresh data with the link down?"
            stale_polls += 1
            time.sleep(0.5)
        assert gw.popen.poll() is None, "".join(gw.err)[-2000:]
        grew = mcap.stat().st_size - size_at_cut
        up_wall = time.time()  # before: packets queued while down flush at once
        top.link(True)
        up = time.monotonic()

        # -- resume by themselves -------------------------------------------------------
        rig.wait_for(lambda: not _stale(_state(top, web_port)), 60,
                     "Zenoh data top-side again", every=0.25)
        zenoh_back = time.monotonic() - up
        rig.wait_for(lambda: any(t > up_wall for t in _mav_times(gcs)), 90,
                     "MAVLink top-side again")
        mav_back = min(t for t in _mav_times(gcs) if t > up_wall) - up_wall
        during = [t for t in _mav_times(gcs) if cut_wall + 0.5 < t < up_wall]
        print(f"\n[cut-link] link down {up - cut:.1f} s: monitor stale after "
              f"{stale_after:.2f} s ({stale_polls} stale checks), dive log grew "
              f"{grew / 1e6:.2f} MB meanwhile; after link up, Zenoh back in "
              f"{zenoh_back:.2f} s, MAVLink in {mav_back:.2f} s")
        assert stale_after <= STALE_AFTER_S + 4
        assert grew > 100_000  # the gateway kept logging
        assert during == []  # nothing crossed a cut link
        assert gw.popen.poll() is None
    finally:
        for p in reversed(procs):
            p.stop()
