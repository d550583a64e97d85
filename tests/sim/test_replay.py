"""`seaskin-sim replay`: a recorded log back onto a bus, exactly, with faults, paced."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path
from typing import Any

import can
import pytest
from support import script, stop_process


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay")
    subprocess.run([script("seaskin-sim"), "testbed", "--out", str(out), "--loads", "1",
                    "--hold-s", "0.5", "--no-progress"], check=True, capture_output=True,
                   timeout=120)
    return out / "taxels.blf"


def _replay(channel: str, log: Path, bus: Any, *args: str) -> tuple[list[can.Message],
                                                                    dict[str, Any]]:
    proc = subprocess.Popen([script("seaskin-sim"), "replay", str(log), "--interface",
                             "remote", "--channel", channel, *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().startswith("seaskin-sim: replaying")
    msgs: list[can.Message] = []
    deadline = time.monotonic() + 60
    quiet = None
    while time.monotonic() < deadline:
        m = bus.recv(timeout=0.2)
        if m is not None:
            msgs.append(m)
            quiet = None
        elif proc.poll() is not None:
            quiet = quiet or time.monotonic()
            if time.monotonic() - quiet > 0.5:
                break
    stop_process(proc)  # type: ignore[arg-type]
    return msgs, json.loads(proc.stdout.read().strip().splitlines()[-1])


def test_replay_sends_the_log_with_exact_drops(log: Path, can_remote: Any) -> None:
    recorded = [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(str(log))]
    bus = can_remote.bus()
    try:
        msgs, summary = _replay(can_remote.channel, log, bus, "--speed", "max",
                                "--fault", "drop:every=25,id=all")
    finally:
        bus.shutdown()
    want = [f for i, f in enumerate(recorded) if (i + 1) % 25 != 0]
    assert [(m.arbitration_id, bytes(m.data)) for m in msgs] == want
    assert summary["faults"][0]["counts"]["dropped"] == len(recorded) // 25
    assert summary["frames_sent"] == len(want)


def test_replay_paces_at_the_requested_speed(log: Path, can_remote: Any) -> None:
    stamps = [m.timestamp for m in can.LogReader(str(log))]
    span = stamps[-1] - stamps[0]
    bus = can_remote.bus()
    try:
        msgs, summary = _replay(can_remote.channel, log, bus, "--speed", "4")
    finally:
        bus.shutdown()
    assert len(msgs) == len(stamps)
    # paced: it cannot finish before a quarter of the log's span
    assert summary["elapsed_s"] >= 0.9 * span / 4


def test_replay_rejects_channel_faults_and_missing_logs(
        log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from seaskin_sim.cli import main

    for args, words in ((["nolog.blf"], "no such log"),
                        ([str(log), "--fault", "stuck:channel=1"], "replay can only")):
        assert main(["replay", *args]) == 2
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err
