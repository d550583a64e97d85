"""Cross-process: three simulated skins stream their serials; the live gateway with a model
folder gives each finger its skin's model, and says so when a skin has none.

Real processes: the python-can remote server, a Zenoh router, ``seaskin-sim stream``,
``seaskin-gateway run --models``; this test is a Zenoh client and a MAVLink ground station.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
from pathlib import Path

from support import ROOT, free_udp_port, script, stop_process

from gateway_tests.live import ZenohListener, gateway_proc, start_reading, wait_for, wait_line
from gateway_tests.test_live import Gcs

VEHICLE = "rovskins"


def test_live_gateway_picks_models_by_serial_and_alarms_a_skin_without(
        tmp_path: Path, can_remote, zenoh_router) -> None:
    lib = tmp_path / "models"
    for name in ("seed7-cnn", "sk-0001.1-cnn"):  # none for SK-0001.2
        shutil.copytree(ROOT / "models" / name, lib / name)
    mav_port = free_udp_port()
    cfg = tmp_path / "gw.toml"
    cfg.write_text(f"""
[gateway]
vehicle = "{VEHICLE}"
[bus]
interface = "remote"
channel = "{can_remote.channel}"
{"".join(f'[[finger]]{chr(10)}name = "f{i}"{chr(10)}node = {i}{chr(10)}' for i in range(3))}
[model]
path = "{ROOT / 'models' / 'seed7-cnn'}"
[zenoh]
mode = "client"
connect = ["{zenoh_router.endpoint}"]
[mavlink]
url = "udpout:127.0.0.1:{mav_port}"
""")
    gcs = Gcs(mav_port)
    zl = ZenohListener(zenoh_router.endpoint)
    gw = gateway_proc(cfg, "--models", str(lib))  # overrides [model] path
    gw_lines = start_reading(gw)
    sim = None
    try:
        line = wait_line(gw_lines, "seaskin-gateway: running", gw, timeout=60)
        assert f"models from {lib}" in line
        sim = subprocess.Popen(
            [script("seaskin-sim"), "stream", "--scenario", "grasp", "--interface", "remote",
             "--channel", can_remote.channel, "--fingers", "3", "--duration", "6"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_line(start_reading(sim), "streaming", sim, timeout=30)
        texts = wait_for(lambda: [m.text for m in gcs.of("STATUSTEXT") if "no model" in m.text],
                         15, "a no-model STATUSTEXT")
        assert texts[0] == "seaskin: f2: no model for skin SK-0001.2"
        health_key = f"seaskin/{VEHICLE}/gateway/health"
        health = wait_for(lambda: [h for h in zl.of(health_key)
                                   if h["model"]["fingers"]["f2"]["serial"]], 10,
                          "health with the skins' serials")[-1]
        fingers = health["model"]["fingers"]
        assert {f: (v["name"], v["serial"]) for f, v in fingers.items()} == {
            "f0": ("seed7-cnn", "SK-0001"), "f1": ("sk-0001.1-cnn", "SK-0001.1"),
            "f2": (None, "SK-0001.2")}
        assert "no_model:f2" in health["alarms"]
        key = f"seaskin/{VEHICLE}/gripper/{{}}/{{}}"
        f2 = wait_for(lambda: zl.of(key.format("f2", "wrench")), 10, "f2 wrenches")
        assert all("no_model" in w["flags"] and w["raw"]["fz"] is None for w in f2)
        assert wait_for(lambda: zl.of(key.format("f2", "taxels")), 10, "f2 taxels")
        f0 = zl.of(key.format("f0", "wrench"))
        assert f0 and not any("no_model" in w["flags"] for w in f0)
        assert all(w["raw"]["fz"] is not None for w in f0)
        assert [m.text for m in gcs.of("STATUSTEXT") if "no model" in m.text] == texts[:1]
    finally:
        if sim is not None:
            stop_process(sim)
        gw.send_signal(signal.SIGTERM)
        try:
            gw.wait(timeout=20)
        except subprocess.TimeoutExpired:
            gw.kill()
            gw.wait()
        zl.close()
        gcs.close()
    assert gw.returncode == 0, (tmp_path / "gateway.err").read_text()
