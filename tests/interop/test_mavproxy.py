"""A real ground station: MAVProxy (its own process, its own parser) on udpin receives the
gateway's HEARTBEAT, DEBUG_VECT, NAMED_VALUE_FLOAT, GRIP_WRENCH and STATUSTEXT at the
documented rates, and sends a signed tare (``signing key <passphrase>``, the gateway's
``passphrase:`` key file) that the gateway answers with COMMAND_ACK ACCEPTED.

MAVProxy parses with pymavlink's ``all`` dialect; it can load only dialects inside
pymavlink's own package (``--dialect`` imports ``pymavlink.dialects.v20.<name>``), so it
cannot decode GRIP_WRENCH (id 52710, the seaskin dialect) without a file installed into
pymavlink. Its tlog keeps what it parsed (with its receive times: the rates); its raw
log (``<tlog>.raw``) keeps every byte, where GRIP_WRENCH frames are found and checked
(CRC with the dialect's CRC_EXTRA) with our dialect."""

from __future__ import annotations

import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from gateway_tests.gwkit import tiny_model
from gateway_tests.live import gateway_proc, start_reading, wait_line
from support import free_udp_port, script, stop_process

pytestmark = pytest.mark.skipif(shutil.which("mavproxy.py", path=os.path.dirname(
    sys.executable)) is None and shutil.which("mavproxy.py") is None,
    reason="MAVProxy is not installed (pip install MAVProxy: the dev extra)")

RATE_HZ = 10.0  # [mavlink] rate_hz: per finger DEBUG_VECT, NAMED_VALUE_FLOAT, GRIP_WRENCH
PASSPHRASE = "seaskin-tether-test"
WINDOW_S = 4.0  # the counting window (MAVProxy's receive times)


def _config(tmp: Path, channel: str, mav_port: int) -> Path:
    model = tiny_model(tmp / "model", scale=(1.0, 1.0, 100.0, 0.001))
    key = tmp / "mav.key"
    key.write_text(f"passphrase:{PASSPHRASE}\n")
    cfg = tmp / "gw.toml"
    cfg.write_text(f"""
[gateway]
vehicle = "rovgcs"
[bus]
interface = "remote"
channel = "{channel}"
[[finger]]
name = "f0"
node = 0
[model]
path = "{model}"
[limits]
fz = 15.0
[zenoh]
enabled = false
[mavlink]
url = "udpout:127.0.0.1:{mav_port}"
system_id = 7
component_id = 158
rate_hz = {RATE_HZ}
heartbeat_s = 1.0
alarm_interval_s = 5.0
signing_key = "{key}"
""")
    return cfg


def _mavproxy(tmp: Path, port: int) -> subprocess.Popen[str]:
    exe = shutil.which("mavproxy.py", path=os.path.dirname(sys.executable)) or "mavproxy.py"
    return subprocess.Popen(
        [sys.executable, exe, f"--master=udpin:127.0.0.1:{port}", "--mav20",
         "--source-system=255", "--source-component=190", f"--logfile={tmp / 'gcs.tlog'}",
         f"--state-basedir={tmp}", "--default-modules=signing,cmdlong,log",
         "--show-errors"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        cwd=tmp, env={**os.environ, "MAVLINK20": "1"})


def _send(proc: subprocess.Popen[str], line: str) -> None:
    assert proc.stdin is not None
    proc.stdin.write(line + "\n")
    proc.stdin.flush()


def _wait(lines: queue.Queue[str | None], needle: str, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=0.2)
        except queue.Empty:
            continue
        if line is None:
            raise RuntimeError(f"MAVProxy exited before {needle!r}: {seen[-20:]}")
        seen.append(line)
        if needle in line:
            return line
    raise TimeoutError(f"MAVProxy printed no {needle!r} within {timeout}s: {seen[-20:]}")


@pytest.mark.slow
def test_mavproxy_receives_the_set_and_tares(tmp_path: Path, can_remote) -> None:
    from pymavlink import mavutil
    from seaskin_gateway.mavlink import dialect

    port = free_udp_port()
    gcs = _mavproxy(tmp_path, port)
    gcs_lines = start_reading(gcs)
    gw = gateway_proc(_config(tmp_path, can_remote.channel, port))
    gw_lines = start_reading(gw)
    sim = None
    try:
        wait_line(gw_lines, "seaskin-gateway: running", gw, timeout=60)
        _wait(gcs_lines, "Detected vehicle 7:158", 30)
        sim = subprocess.Popen(
            [script("seaskin-sim"), "stream", "--scenario", "idle", "--interface", "remote",
             "--channel", can_remote.channel, "--fingers", "1", "--duration", "40",
             "--fault", "overload:start=6,duration=1,fz=40,node=0"],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        wait_line(start_reading(sim), "streaming", sim, timeout=30)
        _send(gcs, f"signing key {PASSPHRASE}")
        _wait(gcs_lines, "Setup signing key", 10)
        # a tare until ACCEPTED: refused (TEMPORARILY_REJECTED) until the baseline settles
        deadline = time.monotonic() + 20
        while True:
            _send(gcs, "long 31010 -1")
            ack = _wait(gcs_lines, "COMMAND_ACK", 10)
            if "ACCEPTED" in ack or time.monotonic() > deadline:
                break
        assert "USER_1: ACCEPTED" in ack, ack  # MAV_CMD_USER_1 (31010): the tare
        _wait(gcs_lines, "OVERLOAD", 20)  # the injected overload's STATUSTEXT, shown
    finally:
        if sim is not None:
            stop_process(sim)
        gw.send_signal(signal.SIGTERM)
        try:
            gw.wait(timeout=20)
        except subprocess.TimeoutExpired:
            gw.kill()
            gw.wait()
        stop_process(gcs)
    final = json.loads(wait_line(gw_lines, '"stopped"', gw, timeout=5))
    assert final["mavlink_refused"] == 0  # MAVProxy's signed tare was accepted

    # the tlog: MAVProxy's parse, stamped with its receive time
    tlog = mavutil.mavlink_connection(str(tmp_path / "gcs.tlog"), dialect="all")
    got: list[tuple[float, str, str]] = []
    while (m := tlog.recv_match()) is not None:
        if m.get_srcSystem() == 7 and m.get_srcComponent() == 158:
            kind = m.get_type()
            name = m.name if kind in ("DEBUG_VECT", "NAMED_VALUE_FLOAT") else (
                m.text if kind == "STATUSTEXT" else "")
            got.append((m._timestamp, kind, name))
    # the window: the last WINDOW_S of the skin's stream (not the heartbeats after it)
    t_end = max(t for t, k, _ in got if k == "DEBUG_VECT") - 0.5
    t0 = t_end - WINDOW_S
    n = Counter((k, name) for t, k, name in got if t0 <= t < t_end)
    assert abs(n[("HEARTBEAT", "")] - WINDOW_S) <= 1, n
    for key in (("DEBUG_VECT", "f0_F"), ("NAMED_VALUE_FLOAT", "f0_tz")):
        assert abs(n[key] / WINDOW_S - RATE_HZ) <= 0.15 * RATE_HZ, (key, n)
    texts = [name for _, k, name in got if k == "STATUSTEXT"]
    assert any(k == "STATUSTEXT" for _, k, _ in got)
    assert {k for _, k, _ in got} >= {"HEARTBEAT", "DEBUG_VECT", "NAMED_VALUE_FLOAT",
                                       "COMMAND_ACK", "STATUSTEXT"}, texts
    # GRIP_WRENCH: not in MAVProxy's dialect; CRC-valid frames in its raw log
    mod = dialect.load()
    parser = mod.MAVLink(None)
    parser.robust_parsing = True
    raw = (tmp_path / "gcs.tlog.raw").read_bytes()
    parsed = [m for m in parser.parse_buffer(raw) or [] if m.get_srcSystem() == 7]
    frames = Counter(m.get_type() for m in parsed)
    grip = [m for m in parsed if m.get_type() == "GRIP_WRENCH"]
    assert grip and all(m.finger == 0 for m in grip)
    # sent with every DEBUG_VECT (same decimation): as many of each in the same bytes
    assert frames["DEBUG_VECT"] > 0 and abs(frames["GRIP_WRENCH"] - frames["DEBUG_VECT"]) <= 1, \
        frames
