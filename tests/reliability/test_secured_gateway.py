"""The real gateway behind a secured router, and its MAVLink command path.

* Zenoh: `seaskin-gateway router` with mutual TLS + access control (from `keys
  generate`), `seaskin-gateway run` attached with its gateway certificate
  (``[zenoh] config_file``). A top-side session receives wrenches but its commands
  never reach the gateway; the operator's `status` command is answered; a session
  without a certificate cannot open.
* MAVLink signing of the real gateway's commands: ``test_signed_commands.py``.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import pytest
from seaskin_gateway.core import schema
from support import free_port, script

from . import rig

# real gateway processes (~25 s): the ACL itself is shown in make test by
# test_keys_and_zenoh_acl.py; these run with `make test-slow`
pytestmark = pytest.mark.slow


_session = rig.zenoh_session


def test_only_the_operator_commands_the_real_gateway(tmp_path: Path, can_remote) -> None:
    keys = tmp_path / "secrets"
    port = free_port()
    endpoint = f"tls/localhost:{port}"
    subprocess.run([script("seaskin-gateway"), "keys", "generate", "--out", str(keys),
                    "--endpoint", endpoint], check=True, capture_output=True, timeout=60)
    router = rig.Proc([script("seaskin-gateway"), "router", "--zenoh",
                       str(keys / "zenoh-router.json5")])
    procs = [router]
    try:
        router.wait_line("zenoh router listening")
        cfg = rig.write_config(tmp_path / "gw.toml", channel=can_remote.channel,
                               model_dir=rig.model(tmp_path / "model"), zenoh=[endpoint],
                               zenoh_file=keys / "zenoh-gateway.json5")
        procs.append(rig.sim(can_remote.channel, "--duration", "120"))
        procs.append(rig.gateway(cfg))
        key = schema.key_command("rov1")
        request = schema.dumps(schema.command_request("status"))
        answers: dict[str, list[dict[str, Any]]] = {}
        for role in ("topside", "operator"):
            s = _session(keys / f"zenoh-{role}.json5")
            try:
                got: list[Any] = []
                s.declare_subscriber(schema.key_wrench("rov1", "*"), got.append)
                rig.wait_for(lambda g=got: len(g) > 10, 90, f"wrenches at the {role}")
                answers[role] = [schema.loads(r.ok.payload.to_bytes())
                                 for r in s.get(key, payload=request, timeout=3.0)
                                 if r.ok is not None]
            finally:
                s.close()
        assert answers["topside"] == []
        assert [a["result"] for a in answers["operator"]] == ["applied"]
        assert answers["operator"][0]["health"]["vehicle"] == "rov1"
        with pytest.raises(Exception, match="connect"):
            _session({"mode": "client", "connect/endpoints": [endpoint],
                      "scouting/multicast/enabled": False,
                      "transport/link/tls": {"root_ca_certificate": str(keys / "ca.crt")}})
    finally:
        for p in reversed(procs):
            p.stop()
