"""The simulator's named, seeded faults through `seaskin-gateway replay`.

A short two-finger dive is written by `seaskin-sim dive` with faults; the gateway
replays it. The expected counters come from an independent reading of the same log
(python-can's reader, seq unwrapped per node — not the gateway's assembler): every
sample complete on the bus comes out, each partial one is counted as dropped, every
duplicate, unknown id and wrong DLC is counted; faulted channels and status bits show
up as flags on exactly the affected finger.
"""

from __future__ import annotations

import json
import subprocess
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import pytest
from seaskin_gateway.core.icd import load_icd
from support import script

from . import rig

GAP_S = 0.1  # the assembler's silence timeout
DIVE = ["--fingers", "2", "--depth-m", "2", "--grasps", "1", "--rate", "250", "--no-progress"]


def _dive(out: Path, *faults: str) -> dict[str, Any]:
    args = [a for f in faults for a in ("--fault", f)]
    subprocess.run([script("seaskin-sim"), "dive", "--out", str(out), *DIVE, *args,
                    "--fault-seed", "7"], check=True, capture_output=True, timeout=300)
    return json.loads((out / "faults.json").read_text())


def _replay(log: Path, model: Path, out: Path) -> tuple[dict[str, int], list[dict[str, Any]]]:
    proc = subprocess.run([script("seaskin-gateway"), "-q", "replay", str(log), "--model",
                           str(model), "--out", str(out)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    counters = json.loads(proc.stdout.strip().splitlines()[-1])
    records = [json.loads(line) for line in out.read_text().splitlines()]
    return counters, records


def _truth(*logs: Path) -> dict[str, Any]:
    """Samples complete / partial on the bus, duplicates, unknown ids, bad DLCs.

    A node's frames more than GAP_S apart (log time) start a new run of seqs."""
    import can

    icd = load_icd()
    parts: dict[tuple[int, int], Counter[int]] = defaultdict(Counter)
    head: dict[int, int] = {}
    last_t: dict[int, float] = {}
    c: Counter[str] = Counter()
    frames = (m for log in logs for m in can.LogReader(str(log)))
    for m in frames:
        kind = icd.kind(m.arbitration_id)
        if kind is None:
            c["unknown_ids"] += 1
            continue
        if len(m.data) != icd.messages[m.arbitration_id].length:
            c["bad_frames"] += 1
            continue
        if kind != "taxel":
            continue
        f = icd.decode_taxel(m.arbitration_id, bytes(m.data))
        if m.timestamp - last_t.get(f.node, m.timestamp) > GAP_S:
            head[f.node] += 1024  # a silence: a new run of seqs (never merged with the old)
        last_t[f.node] = m.timestamp
        prev = head.get(f.node)
        if prev is None:
            useq = f.seq
        else:  # unwrap: nearest to the newest seq seen on this node
            d = (f.seq - prev) % 256
            useq = prev + d if d < 128 else prev + d - 256
        head[f.node] = max(useq, prev) if prev is not None else useq
        parts[(f.node, useq)][f.part] += 1
    complete = {k for k, p in parts.items() if len(p) == 4}
    c["partial"] = sum(1 for p in parts.values() if len(p) < 4)
    c["duplicates"] = sum(n - 1 for p in parts.values() for n in p.values())
    return {"complete": complete, **c}


FAULTS = ("drop:p=0.01", "duplicate:p=0.005", "reorder:p=0.01", "wrong-dlc:p=0.002",
          "unknown-id:rate=5", "saturate:node=0,channel=2,start=12,duration=2",
          "adc-fault:node=1,start=15,duration=3", "depth-fault:start=20,duration=2")


@pytest.fixture(scope="module")
def replayed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One faulted dive, replayed once; both tests read it."""
    d = tmp_path_factory.mktemp("simfaults")
    model = rig.model(d / "model")
    faults = _dive(d / "dive", *FAULTS)
    counters, records = _replay(d / "dive" / "taxels.blf", model, d / "o.jsonl")
    return {"faults": faults, "counters": counters, "records": records,
            "truth": _truth(d / "dive" / "taxels.blf")}


def test_frame_faults_are_all_counted(replayed: dict[str, Any]) -> None:
    counters, truth, records = replayed["counters"], replayed["truth"], replayed["records"]
    did = {f["name"]: sum(f["counts"].values()) for f in replayed["faults"]["faults"]}
    print(f"\n[sim-faults] injected {did}; gateway counted {counters}")
    for name in ("drop", "duplicate", "reorder", "wrong-dlc", "unknown-id"):
        assert did[name] > 0, did
    assert counters["unknown_ids"] == truth["unknown_ids"] == did["unknown-id"]
    assert counters["bad_frames"] == truth["bad_frames"] >= did["wrong-dlc"]
    assert counters["duplicates"] == truth["duplicates"]
    assert counters["dropped"] == truth["partial"]
    assert counters["samples"] == len(truth["complete"]) == len(records)
    assert {(r["node"], r["seq"]) for r in records} <= {(n, s % 256)
                                                        for n, s in truth["complete"]}
    assert counters["late"] == 0


def test_channel_and_status_faults_flag_the_right_finger(replayed: dict[str, Any]) -> None:
    records = replayed["records"]
    t0 = records[0]["t"]

    def flagged(flag: str, node: int, lo: float, hi: float) -> tuple[int, int]:
        inside = [r for r in records if r["node"] == node and lo <= r["t"] - t0 < hi]
        return sum(flag in r["flags"] for r in inside), len(inside)

    sat_in, n_in = flagged("saturated", 0, 12.1, 13.9)
    sat_other, _ = flagged("saturated", 1, 12.1, 13.9)
    sat_out, _ = flagged("saturated", 0, 15.0, 20.0)
    assert n_in > 300 and sat_in == n_in and sat_other == 0 and sat_out == 0
    fault_in, n_in = flagged("sensor_fault", 1, 16.5, 17.9)  # SKIN_STATUS is 1 Hz
    fault_other, _ = flagged("sensor_fault", 0, 16.5, 17.9)
    assert n_in > 300 and fault_in == n_in and fault_other == 0
    depth = [r for r in records if 20.2 <= r["t"] - t0 < 21.8]
    assert depth and all({"depth_unknown", "sensor_fault"} & set(r["flags"]) for r in depth)
