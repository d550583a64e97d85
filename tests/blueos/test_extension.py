"""The extension on a BlueOS-like vehicle, all real processes on 127.0.0.1: the vehicle's
``zenohd`` (a Python Zenoh router process, multicast scouting off), mavlink-server's keys
emulated from its published format (``mavlink/1/1/SCALED_PRESSURE2`` at 10 Hz,
``…/ATTITUDE`` at 25 Hz, its MAVLinkJSON), a skin bus without a depth node (the
simulator's DEPTH frames silenced) and the gateway with ``[zenoh] mode = "auto"``,
``[depth] source = "auto"`` and ``[blueos]`` on."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import urllib.request
from pathlib import Path
from typing import Any

from gateway_tests.gwkit import tiny_model
from gateway_tests.live import ZenohListener, gateway_proc, start_reading, wait_for, wait_line
from seaskin_gateway.blueos import mavjson
from seaskin_gateway.zenoh_conf import client_settings
from support import free_port, script, stop_process

VEHICLE = "bluerov"
PRESS_HPA = 2018.77  # ≈ 10 m of seawater


def _config(tmp: Path, channel: str, endpoint: str, **extra: str) -> Path:
    model = tiny_model(tmp / "model", scale=(1.0, 1.0, 100.0, 0.001))
    cfg = tmp / "gw.toml"
    cfg.write_text(f"""
[gateway]
vehicle = "{VEHICLE}"
[bus]
interface = "remote"
channel = "{channel}"
[[finger]]
name = "f0"
node = 0
[model]
path = "{model}"
[zenoh]
mode = "auto"
connect = ["{endpoint}"]
[depth]
source = "{extra.get('source', 'auto')}"
[mavlink]
enabled = false
[blueos]
enabled = true
port = 0
host = "127.0.0.1"
log_folder = "{tmp / 'logs'}"
""")
    return cfg


class MavlinkServer:
    """mavlink-server's Zenoh output for one autopilot (sysid 1, compid 1), paced."""

    def __init__(self, endpoint: str) -> None:
        self.session = client_settings([endpoint]).open()
        self.stop = threading.Event()
        self.sent: dict[str, int] = {}
        self.threads = [threading.Thread(target=self._run, args=(name, hz), daemon=True)
                        for name, hz in (("SCALED_PRESSURE2", 10.0), ("ATTITUDE", 25.0))]
        for t in self.threads:
            t.start()

    def _message(self, name: str, seq: int) -> str:
        if name == "ATTITUDE":
            return mavjson.payload(1, 1, name, seq & 0xFF, 30, time_boot_ms=seq * 40,
                                   roll=0.05, pitch=-0.02, yaw=1.25, rollspeed=0.0,
                                   pitchspeed=0.0, yawspeed=0.0)
        return mavjson.payload(1, 1, name, seq & 0xFF, 137, time_boot_ms=seq * 100,
                               press_abs=PRESS_HPA, press_diff=0.0, temperature=1520,
                               temperature_press_diff=0)

    def _run(self, name: str, hz: float) -> None:
        import zenoh

        pub = self.session.declare_publisher(mavjson.key(1, 1, name),
                                             encoding=zenoh.Encoding.APPLICATION_JSON)
        seq = 0
        while not self.stop.wait(1.0 / hz):  # the autopilot's stream rate
            pub.put(self._message(name, seq))
            seq += 1
            self.sent[name] = seq

    def close(self) -> None:
        self.stop.set()
        for t in self.threads:
            t.join(2)
        self.session.close()


def _listening_ports(pid: int) -> set[int]:
    """TCP ports a process listens on (its sockets' inodes in /proc/net/tcp*)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and cols[9] in inodes:  # LISTEN
                    ports.add(int(cols[1].rsplit(":", 1)[1], 16))
    return ports


def _get(port: int, path: str) -> Any:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=5) as r:
        return json.loads(r.read())


def _stop(gw: subprocess.Popen[str]) -> None:
    gw.send_signal(signal.SIGTERM)
    try:
        gw.wait(timeout=20)
    except subprocess.TimeoutExpired:
        gw.kill()
        gw.wait()


def test_on_a_blueos_vehicle(tmp_path: Path, can_remote, zenoh_router) -> None:
    mls = MavlinkServer(zenoh_router.endpoint)
    zl = ZenohListener(zenoh_router.endpoint)
    gw = gateway_proc(_config(tmp_path, can_remote.channel, zenoh_router.endpoint))
    lines = start_reading(gw)
    sim = None
    try:
        running = wait_line(lines, "seaskin-gateway: running", gw, timeout=60)
        # a client of the vehicle's router, not a router of its own
        assert f"mode=client connect={zenoh_router.endpoint}" in running, running
        assert "answered: a client of it" in running
        assert "depth auto: vehicle mavlink/1/1/SCALED_PRESSURE2" in running
        page = int(running.split("blueos page :")[1].split(";")[0].split()[0])
        assert _listening_ports(gw.pid) == {page}  # only its page: no Zenoh listener
        sim = subprocess.Popen(
            [script("seaskin-sim"), "stream", "--scenario", "idle", "--interface", "remote",
             "--channel", can_remote.channel, "--fingers", "1", "--duration", "30",
             "--fault", "silence:id=768"],  # no DEPTH frames: a gripper without a depth node
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        wait_line(start_reading(sim), "streaming", sim, timeout=30)

        depth_key = f"seaskin/{VEHICLE}/depth"
        wrench_key = f"seaskin/{VEHICLE}/gripper/f0/wrench"
        depths = wait_for(lambda: zl.of(depth_key), 10, "a depth payload")
        assert all(d["source"] == "vehicle" for d in depths)
        assert depths[-1]["pressure_pa"] == round(PRESS_HPA * 100)
        assert abs(depths[-1]["depth_m"] - 10.0) < 0.05
        assert depths[-1]["temperature_c"] == 15.2
        assert depths[-1]["attitude"] == {"roll": 0.05, "pitch": -0.02, "yaw": 1.25}
        # depth-aware baselines: no depth_unknown on the wrenches (the bus has no DEPTH)
        n0 = len(zl.of(wrench_key))
        wait_for(lambda: len(zl.of(wrench_key)) >= n0 + 200, 10, "200 more wrenches")
        recent = zl.of(wrench_key)[-200:]
        assert all("depth_unknown" not in w["flags"] for w in recent), recent[-1]["flags"]
        status = wait_for(lambda: [s for s in zl.of(f"seaskin/{VEHICLE}/gripper/f0/status")
                                   if "depth_unknown" not in s["flags"]], 10,
                          "a status without depth_unknown")
        assert status[-1]["baseline"] in ("settled", "settling")

        reg = _get(page, "/register_service")
        assert reg["name"] == "seaskin" and reg["icon"].startswith("mdi-")
        assert {"description", "company", "version", "webpage", "api", "new_page",
                "works_in_relative_paths"} <= set(reg)
        assert reg["api"] == "/api/state"
        state = _get(page, reg["api"])
        assert state["depth"]["source"] == "vehicle" and state["status"][0]["finger"] == "f0"
        health = wait_for(lambda: [h for h in zl.of(f"seaskin/{VEHICLE}/gateway/health")
                                   if h["counters"].get("vehicle_depth_used", 0) > 0], 10,
                          "health counting vehicle depth")
        assert health[-1]["counters"]["vehicle_depth_bad"] == 0
        assert mls.sent["ATTITUDE"] > mls.sent["SCALED_PRESSURE2"] > 0
    finally:
        if sim is not None:
            stop_process(sim)
        _stop(gw)
        zl.close()
        mls.close()
    assert gw.returncode == 0, (tmp_path / "gateway.err").read_text()
    logged = (tmp_path / "logs" / "gateway.log").read_text()  # [blueos] log_folder
    assert f"BlueOS page on 127.0.0.1:{page}" in logged and "bus intake" in logged


def test_without_a_vehicle_router_it_runs_its_own(tmp_path: Path, can_remote) -> None:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    gw = gateway_proc(_config(tmp_path, can_remote.channel, endpoint, source="bus"))
    lines = start_reading(gw)
    zl = None
    try:
        running = wait_line(lines, "seaskin-gateway: running", gw, timeout=60)
        assert f"mode=router listen={endpoint}" in running and "no router answered" in running
        assert port in _listening_ports(gw.pid)
        zl = ZenohListener(endpoint)  # a client of the gateway's own router
        wait_for(lambda: zl.of(f"seaskin/{VEHICLE}/gateway/health"), 10, "health")
    finally:
        if zl is not None:
            zl.close()
        _stop(gw)
    assert gw.returncode == 0, (tmp_path / "gateway.err").read_text()
