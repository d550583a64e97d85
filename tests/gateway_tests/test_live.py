"""Cross-process: seaskin-sim stream → remote bus → seaskin-gateway run → Zenoh + MAVLink.

Real processes: the python-can remote server, a Zenoh router, the simulator, the
gateway; this test is a Zenoh client of the router and a pymavlink ground station.
"""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import can
from seaskin_gateway.sinks.mavlink_sink import MAV_CMD_TARE
from support import free_udp_port, script, stop_process

from gateway_tests.gwkit import Gcs, tiny_model
from gateway_tests.live import (
    ZenohListener,
    gateway_proc,
    start_reading,
    wait_for,
    wait_line,
)

VEHICLE = "rovtest"


def live_config(tmp: Path, channel: str, router: str, mav_port: int) -> Path:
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
[[finger]]
name = "f1"
node = 1
[model]
path = "{model}"
[limits]
fz = 15.0
fx = 1000.0
fy = 1000.0
tz = 1000.0
[zenoh]
mode = "client"
connect = ["{router}"]
congestion = "block"  # this test checks that every sample reaches Zenoh: lossless
[mavlink]
url = "udpout:127.0.0.1:{mav_port}"
system_id = 7
component_id = 158
rate_hz = 20.0
[divelog]
enabled = true
folder = "{tmp / 'divelog'}"
""")
    return cfg


def test_sim_to_gateway_to_zenoh_and_mavlink(tmp_path: Path, can_remote, zenoh_router) -> None:
    mav_port = free_udp_port()
    gcs = Gcs(mav_port)
    zl = ZenohListener(zenoh_router.endpoint)
    cfg = live_config(tmp_path, can_remote.channel, zenoh_router.endpoint, mav_port)
    gw = gateway_proc(cfg)
    sim = None
    gw_lines = start_reading(gw)
    try:
        wait_line(gw_lines, "seaskin-gateway: running", gw, timeout=60)
        health_key = f"seaskin/{VEHICLE}/gateway/health"
        wait_for(lambda: zl.of(health_key), 10, "gateway health before any frame")
        sim = subprocess.Popen(
            [script("seaskin-sim"), "stream", "--scenario", "idle", "--interface", "remote",
             "--channel", can_remote.channel, "--fingers", "2", "--duration", "7",
             "--fault", "overload:start=2.5,duration=2.5,fz=40,node=0"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        sim_lines = start_reading(sim)
        wait_line(sim_lines, "streaming", sim, timeout=30)

        # unloaded and settled: a tare over Zenoh is applied
        f0_status = f"seaskin/{VEHICLE}/gripper/f0/status"
        wait_for(lambda: any(s["baseline"] == "settled" for s in zl.of(f0_status)), 10,
                 "a settled baseline")
        reply = zl.command(VEHICLE, "tare", "f0")
        assert reply["ok"] and reply["result"] == "applied", reply
        assert len(reply["fingers"]["f0"]["baseline_v"]) == 7
        # and a MAVLink COMMAND_LONG tare is acknowledged
        gcs.conn.mav.command_long_send(7, 158, MAV_CMD_TARE, 0, -1, 0, 0, 0, 0, 0, 0)
        ack = wait_for(lambda: gcs.of("COMMAND_ACK"), 5, "COMMAND_ACK")[0]
        assert ack.command == MAV_CMD_TARE and ack.result == 0  # MAV_RESULT_ACCEPTED

        # the injected overload: contact, then a tare is refused with the reason
        f0_wrench = f"seaskin/{VEHICLE}/gripper/f0/wrench"
        wait_for(lambda: any(w["contact"] for w in zl.of(f0_wrench)), 10, "contact on f0")
        reply = zl.command(VEHICLE, "tare", "f0")
        assert not reply["ok"] and reply["result"] == "refused", reply
        assert "contact" in reply["reason"]
        wait_for(lambda: any("overload" in w["flags"] for w in zl.of(f0_wrench)), 10,
                 "overload flag on Zenoh")
        texts = wait_for(lambda: [m.text for m in gcs.of("STATUSTEXT") if "OVERLOAD" in m.text],
                         10, "an overload STATUSTEXT")
        assert "f0" in texts[0]
        assert len(texts) == 1  # rate-limited: one alarm for one overload
        status = reply_status = zl.command(VEHICLE, "status")
        assert reply_status["ok"] and status["health"]["counters"]["samples"] > 0
        sim_summary = json.loads(wait_line(sim_lines, '"scenario"', sim, timeout=30))
        total = sum(sim_summary["samples_per_node"])
        # let the gateway drain what is still in flight before stopping it
        wait_for(lambda: zl.of(health_key)[-1]["counters"]["samples"]
                 + zl.of(health_key)[-1]["counters"]["dropped"] >= total, 10, "every sample")
    finally:
        if sim is not None:
            stop_process(sim)
        gw.send_signal(signal.SIGTERM)
        try:  # stdout belongs to the reading thread: wait, then read stderr only
            gw.wait(timeout=20)
        except subprocess.TimeoutExpired:
            gw.kill()
            gw.wait()
        err = (tmp_path / "gateway.err").read_text()
        zl.close()
        gcs.close()
    assert gw.returncode == 0, err
    final = json.loads(wait_line(gw_lines, '"stopped"', gw, timeout=5))
    assert final["stopped"] and final["bad_frames"] == 0

    # Zenoh: wrenches of both fingers, taxels, depth, health with the model hash
    sent = sim_summary["samples_per_node"]
    for i, finger in enumerate(("f0", "f1")):
        ws = zl.of(f"seaskin/{VEHICLE}/gripper/{finger}/wrench")
        assert len(ws) == final["samples"] - len(zl.of(
            f"seaskin/{VEHICLE}/gripper/{'f1' if i == 0 else 'f0'}/wrench"))
        # every sample sent reached Zenoh, except those the assembler counted as dropped
        assert sent[i] - final["dropped"] <= len(ws) <= sent[i]
        assert {"fx", "fy", "fz", "tz"} <= set(ws[-1]["raw"]) and ws[-1]["v"] == 1
        assert zl.of(f"seaskin/{VEHICLE}/gripper/{finger}/taxels")
    assert zl.of(f"seaskin/{VEHICLE}/depth")[-1]["pressure_pa"] > 90_000
    health = zl.of(health_key)[-1]
    assert len(health["model"]["sha256"]) == 64
    assert health["counters"]["samples"] > 0 and health["rates_hz"]["frames"] > 0
    # the backlog in front of the gateway: the remote server stamps frames with the wall
    # clock, so a turn's newest frame is a little in the past when the loop takes it
    lags = [h["bus_lag_ms"] for h in zl.of(health_key) if h["bus_lag_ms"]]
    assert lags, "no health period with turns reported bus_lag_ms"
    assert all(0 <= g["p50"] <= g["p99"] <= g["max"] < 30_000 for g in lags), lags
    # the loop's turns: frames per turn, and how long coalescing held frames back
    turns = [h["turns"] for h in zl.of(health_key) if h["turns"]]
    assert turns and all(1 <= t["frames_p50"] <= t["frames_p99"] and t["per_s"] > 0
                         and 0 <= t["coalesce_ms_p50"] <= t["coalesce_ms_max"]
                         for t in turns), turns
    # MAVLink: heartbeat from our ids, per-finger DEBUG_VECT/NAMED_VALUE_FLOAT, GRIP_WRENCH
    hb = gcs.of("HEARTBEAT")
    assert hb and hb[0].get_srcSystem() == 7 and hb[0].get_srcComponent() == 158
    assert {m.name for m in gcs.of("DEBUG_VECT")} == {"f0_F", "f1_F"}
    assert {m.name for m in gcs.of("NAMED_VALUE_FLOAT")} == {"f0_tz", "f1_tz",
                                                             "f0_gm", "f1_gm"}  # grip margin
    grip = gcs.of("GRIP_WRENCH")
    assert {m.finger for m in grip} == {0, 1}
    assert any(m.flags & 2 for m in grip if m.finger == 0)  # overload bit
    # the dive log: every frame in the BLF, wrenches in the MCAP
    blf = next((tmp_path / "divelog").glob("can-*.blf"))
    assert sum(1 for _ in can.BLFReader(str(blf))) == final["frames"]
    assert next((tmp_path / "divelog").glob("gateway-*.mcap")).stat().st_size > 0


def test_dive_log_mcap_holds_the_zenoh_wrench_payloads(tmp_path: Path) -> None:
    """The live dive log's wrench stream is the Zenoh JSON payload (Foxglove-readable)."""
    import numpy as np
    from mcap.reader import make_reader
    from seaskin_gateway.config_files import load_gateway_config
    from seaskin_gateway.core import schema
    from seaskin_gateway.core.pipeline import WrenchBatch
    from seaskin_gateway.sinks.divelog import DiveLog

    cfg = load_gateway_config()
    n = 30
    b = WrenchBatch(np.arange(n) % 3, np.arange(n), 1.78e9 + np.arange(n) / 500,
                    np.zeros((n, 8)), np.zeros((n, 7)), np.zeros((n, 7)), np.ones((n, 4)),
                    np.ones((n, 4)) / 2, np.full(n, 2e5), np.zeros(n, np.int64),
                    np.zeros(n, bool), np.zeros((n, 7), bool))
    log = DiveLog(cfg, tmp_path)
    log.on_frames([can.Message(arbitration_id=0x100, data=bytes(8), timestamp=1.78e9)])
    log.on_wrenches(b)
    log.flush()  # what a crash right now would leave: the messages are readable already
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    seen = 0
    wrench_channels: set[int] = set()
    with open(log.mcap_path, "rb") as f:
        try:
            for r in StreamReader(f, skip_magic=False).records:
                if isinstance(r, Channel) and r.topic.endswith("/wrench"):
                    wrench_channels.add(r.id)
                seen += isinstance(r, Message) and r.channel_id in wrench_channels
        except Exception:  # the unfinished tail (no footer yet)
            pass
    assert seen == n
    log.close()
    with open(log.mcap_path, "rb") as f:
        msgs = [(c.topic, schema.loads(m.data)) for _, c, m in make_reader(f).iter_messages()
                if c.topic.endswith("/wrench")]
    assert len(msgs) == n
    topic, p = msgs[0]
    assert topic == "/seaskin/rov1/gripper/f0/wrench" and p["raw"]["fx"] == 1.0
    assert p["filtered"]["tz"] == 0.5 and p["t"] == b.t[0]
    assert sum(1 for _ in can.BLFReader(str(log.can_path))) == 1
