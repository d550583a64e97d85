"""deploy/: the systemd units pass `systemd-analyze verify`, and the ROV config loads.

The units start the gateway through ``/usr/bin/env`` with the install's venv first on
PATH, so `systemd-analyze verify deploy/*.service` is clean as it stands, on the ROV and
here alike.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from seaskin_gateway.config_files import load_gateway_config
from support import ROOT

DEPLOY = ROOT / "deploy"
UNITS = sorted(DEPLOY.glob("*.service"))
PREFIX = "/opt/seaskin/venv"  # install.sh's venv, first on the units' PATH


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="no systemd-analyze")
def test_systemd_analyze_verify_is_clean() -> None:
    assert len(UNITS) >= 3
    proc = subprocess.run(["systemd-analyze", "verify", *map(str, UNITS)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip() == "" and proc.stderr.strip() == "", proc.stderr
    for name in ("seaskin-gateway.service", "seaskin-router.service"):
        text = (DEPLOY / name).read_text()
        assert f"Environment=PATH={PREFIX}/bin:" in text and "ExecStart=/usr/bin/env " in text


def _directives(unit: Path) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in unit.read_text().splitlines():
        if m := re.match(r"^([A-Za-z]+)=(.*)$", line):
            out.setdefault(m[1], []).append(m[2])
    return out


def test_gateway_unit_is_supervised_and_confined() -> None:
    d = _directives(DEPLOY / "seaskin-gateway.service")
    assert d["Type"] == ["notify"] and d["Restart"] == ["always"]
    assert d["WatchdogSec"] and d["MemoryMax"] and d["CPUQuota"]
    assert d["User"] == ["seaskin"] and d["StandardOutput"] == ["journal"]
    assert d["NoNewPrivileges"] == ["yes"] and d["ProtectSystem"] == ["strict"]
    assert "AF_CAN" in d["RestrictAddressFamilies"][0]
    router = _directives(DEPLOY / "seaskin-router.service")
    assert router["Restart"] == ["always"] and router["User"] == ["seaskin"]
    can = (DEPLOY / "seaskin-can0.service").read_text()
    assert "bitrate 1000000" in can


def test_rov_config_loads(tmp_path: Path) -> None:
    """The ROV config is valid for the gateway (with its /etc paths staged in tmp)."""
    text = (DEPLOY / "rov.toml").read_text()
    secrets = tmp_path / "etc" / "secrets"
    secrets.mkdir(parents=True)
    (secrets / "zenoh-gateway.json5").write_text("{}")
    (secrets / "mavlink.key").write_text("00" * 32 + "\n")
    cfg_path = tmp_path / "rov.toml"
    cfg_path.write_text(text.replace("/etc/seaskin/", f"{tmp_path}/etc/"))
    cfg = load_gateway_config(cfg_path)
    assert (cfg.bus.interface, cfg.bus.channel) == ("seaskin_socketcan", "can0")
    assert cfg.divelog.enabled and cfg.divelog.flush_s < 1.0
    assert all(e.startswith("tls/") for e in cfg.zenoh.connect)
    assert cfg.zenoh.config_file == secrets / "zenoh-gateway.json5"
    assert cfg.mavlink.signing_key == secrets / "mavlink.key"  # commands must be signed


def test_install_script_parses() -> None:
    proc = subprocess.run(["bash", "-n", str(DEPLOY / "install.sh")], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr


def _labels(dockerfile: Path) -> dict[str, str]:
    text = dockerfile.read_text().replace("\\\n", "")
    out = {}
    for m in re.finditer(r"^LABEL (\w+)=(?:'([^']*)'|\"([^\"]*)\")\s*$", text, re.M):
        out[m[1]] = m[2] if m[2] is not None else m[3]
    return out


def test_blueos_extension_metadata() -> None:
    import json
    import tomllib

    dockerfile = DEPLOY / "blueos" / "Dockerfile"
    labels = _labels(dockerfile)
    for name in ("version", "permissions", "authors", "company", "type", "tags", "readme",
                 "links", "requirements"):
        assert name in labels, f"BlueOS label {name!r} missing"
    for name in ("permissions", "authors", "company", "tags", "links"):
        json.loads(labels[name])  # BlueOS parses these as JSON
    perms = json.loads(labels["permissions"])
    assert perms["HostConfig"]["NetworkMode"] == "host"  # can0 and the vehicle's routers
    assert labels["version"] == tomllib.loads((ROOT / "pyproject.toml").read_text())[
        "project"]["version"]
    text = dockerfile.read_text()
    assert 'pip install --no-cache-dir ".[edge]"' in text  # edge install only, never torch
    assert "[host]" not in text and "[dev]" not in text
    blueos = tomllib.loads((DEPLOY / "blueos" / "blueos.toml").read_text())
    assert blueos["bus"] == {"interface": "socketcan", "channel": "can0"}
