"""``seaskin-host watch --once`` prints real Zenoh data as a table."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from support import script

from .fake_gateway import FakeGateway, Pump


def test_watch_once_prints_every_finger_with_alarms(router: str) -> None:
    g = FakeGateway(router, "rov7", ("a", "b"))
    g.set("a", fx=1.5, fy=-0.25, fz=7.125, tz=0.0031, contact=True)
    g.set("b", fz=41.0, contact=True, flags={"overload"})
    try:
        with Pump([g], rate_hz=50.0):
            out = subprocess.run([script("seaskin-host"), "watch", "--once", "--mode", "client",
                                  "--connect", router, "--wait", "15"],
                                 capture_output=True, text=True, timeout=60)
    finally:
        g.close()
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    row_a = next(line for line in lines if line.lstrip("│ ").startswith("a "))
    assert all(x in row_a for x in ("1.50", "-0.25", "7.12", "0.0031", "contact", "none"))
    row_b = next(line for line in lines if line.lstrip("│ ").startswith("b "))
    assert "41.00" in row_b and "overload" in row_b
    title = next(line for line in lines if "rov7" in line)
    assert "12.50 m" in title and "227.0 kPa" in title
    assert "seed7-cnn ab12cd34ef56" in out.stdout and "1:02:05" in out.stdout


def test_watch_once_with_a_zenoh_config_file(router: str, tmp_path: Path) -> None:
    conf = tmp_path / "topside.json5"
    conf.write_text(json.dumps({"mode": "client", "connect": {"endpoints": [router]},
                                "scouting": {"multicast": {"enabled": False}}}))
    g = FakeGateway(router, "rov9", ("d",))
    g.set("d", fz=2.75)
    try:
        with Pump([g], rate_hz=50.0):
            out = subprocess.run([script("seaskin-host"), "watch", "--once", "--zenoh",
                                  str(conf), "--wait", "15"],
                                 capture_output=True, text=True, timeout=60)
    finally:
        g.close()
    assert out.returncode == 0, out.stderr
    assert "rov9" in out.stdout and "2.75" in out.stdout


def test_watch_once_without_data_says_so(router: str) -> None:
    out = subprocess.run([script("seaskin-host"), "watch", "--once", "--mode", "client",
                          "--connect", router, "--wait", "1"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1
    assert "no wrench within 1 s" in out.stderr and "Traceback" not in out.stderr


def test_watch_live_redraws_until_its_duration(router: str) -> None:
    g = FakeGateway(router, "rov8", ("c",))
    g.set("c", fz=3.25, contact=True)
    try:
        with Pump([g], rate_hz=50.0):
            out = subprocess.run([script("seaskin-host"), "watch", "--mode", "client",
                                  "--connect", router, "--duration", "2", "--rate", "4"],
                                 capture_output=True, text=True, timeout=60)
    finally:
        g.close()
    assert out.returncode == 0, out.stderr
    row = next(line for line in out.stdout.splitlines() if line.lstrip("│ ").startswith("c "))
    assert "3.25" in row and "contact" in row
