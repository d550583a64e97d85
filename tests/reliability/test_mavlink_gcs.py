"""A ground station in another process (pymavlink with the stock common dialect, as
MAVProxy or QGroundControl would be) against the real gateway's MAVLink sink.

* A tare refused with a long reason gets its STATUSTEXT in MAVLink 2 chunks (``id``,
  ``chunk_seq``) that put together say all of it (it was cut at 50 characters).
* "no finger on node 7" and a NaN param1 answer DENIED (a retry cannot help), not
  TEMPORARILY_REJECTED; a tare that may succeed later (no baseline yet) is
  TEMPORARILY_REJECTED.
* The STATUSTEXT says what the Zenoh reply to the same command says, in the same words.
* ``seaskin-gateway run`` as a process survives tares with param1 = ±inf and NaN.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from seaskin_gateway.core import schema
from support import free_udp_port

from .cmdrig import Rig

PROBE = Path(__file__).with_name("gcs_probe.py")


def test_a_separate_ground_station_reads_whole_reasons(tmp_path: Path, zenoh_router) -> None:
    port = free_udp_port()
    with Rig(tmp_path, zenoh_router.endpoint, port) as rig:  # no samples: no baseline yet
        zenoh_reply = rig.ask(payload=schema.dumps(schema.command_request("tare", "f1")))
        assert zenoh_reply["result"] == "refused"
        proc = subprocess.run([sys.executable, str(PROBE), str(port), "1", "7", "nan"],
                              capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    got = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [g["ack"] for g in got] == [1, 2, 2], got  # TEMPORARILY_REJECTED, DENIED, DENIED
    refused, node7, nan = got
    assert refused["text"] == f"seaskin: tare: {zenoh_reply['reason']}"
    assert len(refused["text"].encode()) > 50 and refused["chunks"] >= 2 and refused["id"]
    assert node7["text"].startswith("seaskin: tare: no finger on node 7")
    assert "param1 nan" in nan["text"] and nan["text"].endswith("or -1 for all")


def test_non_finite_tares_do_not_end_seaskin_gateway_run(tmp_path: Path, can_remote) -> None:
    """The issue's report as it was: `seaskin-gateway run` (a process, no signing key, as
    in the demo), a ground station in another process sends tares with param1 = +inf,
    −inf and NaN (once: OverflowError, exit 1). Each is DENIED and the gateway runs on,
    then tares all fingers (−1) as asked."""
    from . import rig

    port = free_udp_port()
    cfg = rig.write_config(tmp_path / "gw.toml", channel=can_remote.channel,
                           model_dir=rig.model(tmp_path / "model"),
                           mavlink=f"udpout:127.0.0.1:{port}")
    gw = rig.gateway(cfg)
    try:
        proc = subprocess.run([sys.executable, str(PROBE), str(port), "inf", "-inf", "nan",
                               "-1"], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        got = [json.loads(line) for line in proc.stdout.splitlines()]
        assert [g["ack"] for g in got] == [2, 2, 2, 1], got  # -1: no baseline yet
        assert gw.popen.poll() is None, "the gateway ended"
    finally:
        rc = gw.stop()
    assert rc == 0
    stopped = json.loads(next(line for line in gw.out if '"stopped"' in line))
    assert stopped["commands_refused"] == 3 and stopped["command_errors"] == 0
