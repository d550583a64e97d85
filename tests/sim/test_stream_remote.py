"""Cross-process: `seaskin-sim stream` over python-can's `remote` interface.

The test process is a separate client of the same remote bus; it must see every frame
with seq continuity, exactly the gaps a seeded drop fault made, and the MCU's answers
to SKIN_CMD.
"""

from __future__ import annotations

import json
import subprocess
import time
from typing import Any

import can
from seaskin_gateway.core.icd import load_icd
from seaskin_gateway.core.types import Command
from support import script, stop_process


def _start(channel: str, *args: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen([script("seaskin-sim"), "stream", "--interface", "remote",
                             "--channel", channel, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()  # blocks until streaming starts (or the process dies)
    assert line.startswith("seaskin-sim: streaming"), (line, proc.stderr.read()
                                                      if proc.stderr else "")
    return proc


def _collect(bus: Any, proc: subprocess.Popen[str], limit_s: float = 30.0,
             on_frame: Any = None) -> tuple[list[can.Message], dict[str, Any]]:
    """Receive until the streamer has exited and the bus has gone quiet."""
    msgs: list[can.Message] = []
    deadline = time.monotonic() + limit_s
    quiet_since: float | None = None
    while time.monotonic() < deadline:
        m = bus.recv(timeout=0.2)
        if m is not None:
            msgs.append(m)
            quiet_since = None
            if on_frame is not None:
                on_frame(m, msgs)
            continue
        if proc.poll() is not None:
            quiet_since = quiet_since or time.monotonic()
            if time.monotonic() - quiet_since > 0.5:
                break
    stop_process(proc)  # type: ignore[arg-type]
    assert proc.stdout is not None
    summary = json.loads(proc.stdout.read().strip().splitlines()[-1])
    return msgs, summary


def _taxels(msgs: list[can.Message]) -> list[tuple[int, int, int]]:
    icd = load_icd()
    out = []
    for m in msgs:
        if icd.kind(m.arbitration_id) == "taxel":
            f = icd.decode_taxel(m.arbitration_id, m.data)
            out.append((f.node, f.seq, f.part))
    return out


def _expected(samples: int, nodes: int) -> list[tuple[int, int, int]]:
    return [(n, i & 0xFF, k) for i in range(samples) for n in range(nodes) for k in range(4)]


def test_stream_every_frame_in_order(can_remote: Any) -> None:
    bus = can_remote.bus()
    try:
        proc = _start(can_remote.channel, "--scenario", "idle", "--fingers", "2",
                      "--duration", "1.5")
        msgs, summary = _collect(bus, proc)
    finally:
        bus.shutdown()
    got = _taxels(msgs)
    assert summary["samples_per_node"] == [750, 750]
    assert got == _expected(750, 2)
    assert summary["frames_sent"] == len(msgs)


def test_stream_drop_fault_makes_exactly_the_expected_gaps(can_remote: Any) -> None:
    bus = can_remote.bus()
    try:
        proc = _start(can_remote.channel, "--scenario", "grasp", "--fingers", "2",
                      "--duration", "1.5", "--fault", "drop:every=37")
        msgs, summary = _collect(bus, proc)
    finally:
        bus.shutdown()
    expected = _expected(750, 2)
    kept = [f for i, f in enumerate(expected) if (i + 1) % 37 != 0]
    assert _taxels(msgs) == kept
    (drop,) = summary["faults"]
    assert drop["counts"]["dropped"] == len(expected) - len(kept) == len(expected) // 37


def test_stream_answers_skin_cmd(can_remote: Any) -> None:
    icd = load_icd()
    bus = can_remote.bus()
    sent: dict[str, bool] = {}

    def command(m: can.Message, msgs: list[can.Message]) -> None:
        taxel = [x for x in msgs if icd.kind(x.arbitration_id) == "taxel"]
        if len(taxel) > 400 and not sent.get("cmds"):
            sent["cmds"] = True
            for cmd, arg in ((Command.STOP_STREAMING, 0), (Command.REQUEST_STATUS, 0)):
                fid, data = icd.encode_cmd(1, cmd, arg)
                bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            fid, data = icd.encode_cmd(0, Command.SET_SAMPLE_RATE, 250)
            bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    try:
        proc = _start(can_remote.channel, "--scenario", "idle", "--fingers", "2",
                      "--duration", "2.5")
        msgs, summary = _collect(bus, proc, on_frame=command)
    finally:
        bus.shutdown()
    assert summary["commands"] == {"STOP_STREAMING": 1, "REQUEST_STATUS": 1,
                                   "SET_SAMPLE_RATE": 1}
    assert summary["rate_hz"] == 250
    statuses = [icd.decode_status(m.arbitration_id, m.data) for m in msgs
                if icd.kind(m.arbitration_id) == "status"]
    assert any(s.node == 1 for s in statuses)
    assert statuses[-1].sample_rate_hz == 250
    per_node = [sum(1 for n, _, k in _taxels(msgs) if n == node and k == 0)
                for node in (0, 1)]
    # node 1 stopped after ~0.5 s; node 0 kept streaming, at 250 Hz after the command
    assert per_node == summary["samples_per_node"]
    assert per_node[1] < per_node[0] < 2.5 * 500


def test_stream_sends_each_skins_serial_at_boot_each_second_and_on_request(
        can_remote: Any) -> None:
    from seaskin_gateway.core.assemble import Assembler

    icd = load_icd()
    bus = can_remote.bus()
    sent: dict[str, int] = {}

    def request(m: can.Message, msgs: list[can.Message]) -> None:
        if "at" not in sent and m.timestamp - msgs[0].timestamp > 1.3:
            sent["at"] = len(msgs)
            fid, data = icd.encode_cmd(1, Command.REQUEST_STATUS, 0)
            bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    try:
        proc = _start(can_remote.channel, "--scenario", "idle", "--fingers", "2",
                      "--duration", "2.5", "--serial", "SK-0042")
        msgs, summary = _collect(bus, proc, on_frame=request)
    finally:
        bus.shutdown()
    ids = [m for m in msgs if icd.kind(m.arbitration_id) == "ident"]
    chunks = [icd.decode_ident(m.arbitration_id, m.data) for m in ids]
    # two chunks a serial ("SK-0042", "SK-0042.1"); bursts at 0, 1, 2 s, and node 1's answer
    assert [c.node for c in chunks].count(0) == 3 * 2
    assert [c.node for c in chunks].count(1) == 4 * 2
    asm = Assembler(icd)
    first_sample: dict[int, int] = {}
    serial_at: dict[int, int] = {}
    for i, m in enumerate(msgs):
        asm.push(m.arbitration_id, m.data, m.timestamp)
        for sr in asm.take_serials():
            serial_at.setdefault(sr.node, i)
        for sm in asm.take_samples():
            first_sample.setdefault(sm.node, i)
    assert asm.serials == {0: "SK-0042", 1: "SK-0042.1"}
    # each node's serial is complete before its first sample is
    assert all(serial_at[n] < first_sample[n] for n in (0, 1)), (serial_at, first_sample)
    assert summary["commands"] == {"REQUEST_STATUS": 1}
