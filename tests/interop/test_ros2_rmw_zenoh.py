"""ROS 2 through Zenoh, end to end: ``seaskin-sim stream`` → remote bus → ``seaskin-gateway
run`` with [ros2] on → a real Zenoh router on 127.0.0.1 → the independent rmw_zenoh-style
subscriber (:mod:`interop.rmw_zenoh_peer`, which shares no code with the publisher).

Every wrench the gateway publishes on its JSON key must arrive as a WrenchStamped on
rmw_zenoh's key (3 fingers × 500 Hz, congestion control ``block``: lossless), with an
attachment whose sequence numbers go up by one, a sane source time and one constant gid
per publisher, ``header.stamp`` equal to the sample's bus time and the finger's frame_id;
the liveliness tokens list the node and its topics as ``ros2 topic list`` would.
"""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest
from gateway_tests.gwkit import tiny_model
from gateway_tests.live import ZenohListener, gateway_proc, start_reading, wait_for, wait_line
from support import script, stop_process

from interop.rmw_zenoh_peer import PUBLISHED_HASHES, RmwZenohPeer

VEHICLE = "rosv"
FINGERS = ("f0", "f1", "f2")
WRENCH = "geometry_msgs/msg/WrenchStamped"
PRESSURE = "sensor_msgs/msg/FluidPressure"
STREAM_S = 4.0


def _config(tmp: Path, channel: str, router: str, ros2: str) -> Path:
    model = tiny_model(tmp / "model", scale=(1.0, 1.0, 100.0, 0.001))
    fingers = "".join(f'[[finger]]\nname = "{f}"\nnode = {n}\nframe_id = "{f}_pad"\n'
                      for n, f in enumerate(FINGERS))
    cfg = tmp / "gw.toml"
    cfg.write_text(f"""
[gateway]
vehicle = "{VEHICLE}"
[bus]
interface = "remote"
channel = "{channel}"
{fingers}
[model]
path = "{model}"
[zenoh]
mode = "client"
connect = ["{router}"]
congestion = "block"  # every sample must arrive: lossless
publish_taxels = false
[mavlink]
enabled = false
[ros2]
{ros2}
""")
    return cfg


def _stream(channel: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [script("seaskin-sim"), "stream", "--scenario", "idle", "--interface", "remote",
         "--channel", channel, "--fingers", str(len(FINGERS)), "--duration", str(STREAM_S)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _run(tmp: Path, can_remote: Any, router: Any, ros2: str,
         setup: Any) -> tuple[ZenohListener, dict[str, Any], dict[str, Any]]:
    """The gateway streaming STREAM_S seconds; ``setup()`` subscribes before the stream
    starts. Returns the JSON listener, the gateway's final counters and the simulator's
    summary (``samples_per_node``: what each skin sent, on its 500 Hz sample clock)."""
    zl = ZenohListener(router.endpoint)
    gw = gateway_proc(_config(tmp, can_remote.channel, router.endpoint, ros2))
    lines = start_reading(gw)
    sim = None
    try:
        wait_line(lines, "seaskin-gateway: running", gw, timeout=60)
        wait_for(lambda: zl.of(f"seaskin/{VEHICLE}/gateway/health"), 15, "gateway health")
        setup()
        sim = _stream(can_remote.channel)
        sim_lines = start_reading(sim)
        wait_line(sim_lines, "streaming", sim, timeout=30)
        assert sim.wait(STREAM_S + 120) == 0
        sent = json.loads([ln for ln in iter(lambda: sim_lines.get(timeout=5), None)
                           if ln.startswith("{")][-1])
        # the last sample is in once the gateway's published count stops growing
        # (its health carries it; a second health after the stream's end covers it all)
        n_health = len(zl.of(f"seaskin/{VEHICLE}/gateway/health"))
        wait_for(lambda: len(zl.of(f"seaskin/{VEHICLE}/gateway/health")) >= n_health + 2,
                 10, "two more health messages")
    finally:
        if sim is not None:
            stop_process(sim)
        gw.send_signal(2)
        try:
            gw.wait(30)
        finally:
            stop_process(gw)
    final = [ln for ln in iter(lambda: lines.get(timeout=5), None) if '"stopped"' in ln]
    return zl, json.loads(final[-1]), sent


def _json_wrenches(zl: ZenohListener, finger: str) -> list[dict[str, Any]]:
    return zl.of(f"seaskin/{VEHICLE}/gripper/{finger}/wrench")


def test_every_wrench_reaches_an_rmw_zenoh_subscriber(tmp_path: Path, can_remote,
                                                      zenoh_router) -> None:
    peer = RmwZenohPeer(zenoh_router.endpoint)
    t_start = time.time_ns()

    def setup() -> None:
        for f in FINGERS:
            peer.subscribe(f"/seaskin/{VEHICLE}/gripper/{f}/wrench", WRENCH)
        peer.subscribe(f"/seaskin/{VEHICLE}/depth", PRESSURE)

    graph = tokens = None
    try:
        def setup_and_graph() -> None:
            nonlocal graph, tokens
            setup()
            tokens = peer.tokens()
            graph = peer.graph()

        zl, counters, sent = _run(tmp_path, can_remote, zenoh_router, "enabled = true\n",
                                  setup_and_graph)
        t_end = time.time_ns()
        samples = peer.samples()
    finally:
        peer.close()

    # the ROS graph, as `ros2 node list` / `ros2 topic list -t` would show it
    assert graph is not None and tokens is not None
    nodes, topics = graph
    assert nodes == ["/seaskin_gateway"], tokens
    want = {f"/seaskin/{VEHICLE}/gripper/{f}/wrench": [WRENCH] for f in FINGERS}
    want[f"/seaskin/{VEHICLE}/depth"] = [PRESSURE]
    assert topics == want, tokens

    by_key: dict[str, list[Any]] = defaultdict(list)
    for rec in samples:
        by_key[rec.key].append(rec)
    total = 0
    for f in FINGERS:
        topic = f"seaskin/{VEHICLE}/gripper/{f}/wrench"
        key = f"0/{topic}/geometry_msgs::msg::dds_::WrenchStamped_/{PUBLISHED_HASHES[WRENCH]}"
        assert set(k for k in by_key if k.startswith(f"0/{topic}/")) == {key}, list(by_key)
        ros = [peer.decode(r, WRENCH) for r in by_key[key]]
        js = _json_wrenches(zl, f)
        # every sample the skin sent at 500 Hz, the whole stream long (the bus times may
        # spread wider: on a loaded machine the simulator's pacing falls behind)
        # (the gateway's own losses, its assembler's on a starved machine, are counted)
        n_sent = sent["samples_per_node"][FINGERS.index(f)]
        assert sent["rate_hz"] == 500 and n_sent >= 500 * STREAM_S - 1, sent
        assert n_sent - counters["dropped"] <= len(js) <= n_sent, (f, len(js), counters)
        assert len(ros) == len(js), (f, len(ros), len(js))  # 100 % of the wrenches
        assert [d.seq for d in ros] == list(range(1, len(ros) + 1))  # no gap, from 1
        assert len({d.gid for d in ros}) == 1 and len(ros[0].gid) == 16
        assert all(t_start <= d.source_ns <= t_end for d in ros)
        assert all(a.source_ns <= b.source_ns for a, b in itertools.pairwise(ros))
        for d, j in zip(ros, js, strict=True):
            h = d.msg.header
            sec = math.floor(j["t"])
            assert (h.stamp.sec, h.frame_id) == (sec, f"{f}_pad")
            assert abs(h.stamp.nanosec - (j["t"] - sec) * 1e9) <= 0.5 + 1e-3
            w = d.msg.wrench
            raw = j["raw"]
            assert (w.force.x, w.force.y, w.force.z, w.torque.z) == (
                raw["fx"], raw["fy"], raw["fz"], raw["tz"])
            assert (w.torque.x, w.torque.y) == (0.0, 0.0)
        total += len(ros)
    gids = {peer.decode(by_key[k][0], WRENCH).gid for k in by_key if "Wrench" in k}
    assert len(gids) == len(FINGERS)  # one gid per publisher
    dkey = [k for k in by_key if "FluidPressure" in k]
    assert dkey == [f"0/seaskin/{VEHICLE}/depth/sensor_msgs::msg::dds_::FluidPressure_/"
                    f"{PUBLISHED_HASHES[PRESSURE]}"]
    depth = [peer.decode(r, PRESSURE) for r in by_key[dkey[0]]]
    jdepth = zl.of(f"seaskin/{VEHICLE}/depth")
    assert depth and len(depth) == len(jdepth)
    assert [d.msg.fluid_pressure for d in depth] == [float(j["pressure_pa"]) for j in jdepth]
    assert [d.seq for d in depth] == list(range(1, len(depth) + 1))
    assert counters["ros2_published"] == total + len(depth)
    assert total == counters["published"]
    zl.close()


def test_plain_mode_for_zenoh_plugin_ros2dds(tmp_path: Path, can_remote,
                                             zenoh_router) -> None:
    """``mode = "ros2dds"``: the topic name without '/' as key, raw CDR, no attachment,
    no tokens."""
    peer = RmwZenohPeer(zenoh_router.endpoint)
    root = "ros2/seaskin"
    tokens: list[str] = []

    def setup() -> None:
        peer.subscribe_plain(f"{root}/{VEHICLE}/gripper/*/wrench")
        tokens.extend(peer.tokens())

    try:
        zl, counters, sent = _run(tmp_path, can_remote, zenoh_router,
                            f'enabled = true\nmode = "ros2dds"\ntopic_root = "/{root}"\n'
                            "publish_depth = false\n", setup)
        samples = peer.samples()
    finally:
        peer.close()
    assert tokens == []
    total = 0
    for f in FINGERS:
        got = [r for r in samples if r.key == f"{root}/{VEHICLE}/gripper/{f}/wrench"]
        js = _json_wrenches(zl, f)
        n_sent = sent["samples_per_node"][FINGERS.index(f)]
        assert len(got) == len(js) >= n_sent - counters["dropped"] > 0
        assert all(r.attachment is None for r in got)
        for r, j in zip(got, js, strict=True):
            m = peer.store.deserialize_cdr(r.payload, WRENCH)
            assert m.header.frame_id == f"{f}_pad"
            assert m.wrench.force.z == j["raw"]["fz"]
        total += len(got)
    assert counters["ros2_published"] == total == counters["published"]
    zl.close()


@pytest.mark.parametrize("ros2", ['enabled = true\nmode = "ros2dds"\n'])
def test_plain_mode_on_the_json_keys_is_a_config_error(tmp_path: Path, ros2: str) -> None:
    cfg = _config(tmp_path, "ws://127.0.0.1:1/", "tcp/127.0.0.1:1", ros2)
    p = subprocess.run([script("seaskin-gateway"), "run", "--config", str(cfg)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "ros2.topic_root" in p.stderr and "Traceback" not in p.stderr, p.stderr
