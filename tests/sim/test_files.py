"""`seaskin-sim testbed` and `dive` end to end: real processes, real python-can logs."""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import can
import numpy as np
from seaskin_gateway.core.icd import default_dbc_path, load_icd
from support import script


def _run(*args: str) -> dict[str, object]:
    out = subprocess.run([script("seaskin-sim"), *args, "--no-progress"], check=True,
                         capture_output=True, text=True, timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _taxel_samples(path: Path) -> dict[int, list[tuple[float, int]]]:
    """Per node: (first-frame timestamp, seq) of every complete sample, log order."""
    icd = load_icd()
    parts: dict[tuple[int, int], list[int]] = {}
    out: dict[int, list[tuple[float, int]]] = {}
    for msg in can.LogReader(str(path)):
        if icd.kind(msg.arbitration_id) != "taxel":
            continue
        f = icd.decode_taxel(msg.arbitration_id, msg.data, msg.timestamp)
        parts.setdefault((f.node, f.seq), []).append(f.part)
        if f.part == 0:
            out.setdefault(f.node, []).append((msg.timestamp, f.seq))
    return out


def test_testbed_blf_decodes_and_reference_shares_the_clock(tmp_path: Path) -> None:
    summary = _run("testbed", "--out", str(tmp_path), "--loads", "4", "--seed", "2")
    log = tmp_path / "taxels.blf"
    samples = _taxel_samples(log)[0]
    seqs = np.array([s for _, s in samples])
    assert np.all(np.diff(seqs) % 256 == 1), "seq must count up by one, wrapping at 255"
    with open(tmp_path / "reference.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "fx", "fy", "fz", "tx", "ty", "tz"]
    ref = np.array(rows[1:], dtype=float)
    assert len(ref) == len(samples)
    assert np.allclose(ref[:, 0], [t for t, _ in samples], atol=1e-6)
    assert np.allclose(np.diff(ref[:, 0]), 1 / 500, atol=1e-6)
    with open(tmp_path / "loads.csv") as f:
        loads = list(csv.DictReader(f))
    assert len(loads) == 4
    # during each hold the reference reads the commanded load (N and N·m)
    for load in loads:
        hold = (ref[:, 0] > float(load["t_hold"]) + 0.2) & (ref[:, 0] < float(load["t_ramp_down"]))
        mean = ref[hold].mean(axis=0)
        assert abs(mean[3] - float(load["fz"])) < 0.01
        assert abs(mean[6] - float(load["tz"])) < 1e-4
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["frames"] == summary["frames"]
    n_msgs = sum(1 for _ in can.LogReader(str(log)))
    assert n_msgs == summary["frames"]


def test_testbed_log_format_decodes_with_cantools(tmp_path: Path) -> None:
    _run("testbed", "--out", str(tmp_path), "--loads", "1", "--format", "log")
    text = (tmp_path / "taxels.log").read_text()
    first = "\n".join(text.splitlines()[:40]) + "\n"
    out = subprocess.run([script("cantools"), "decode", str(default_dbc_path())], input=first,
                         capture_output=True, text=True, check=True, timeout=60)
    assert "TAXEL_0_0(" in out.stdout and "TAXEL_0_3(" in out.stdout
    assert "seq: 0" in out.stdout and "seq: 1" in out.stdout
    assert "Unknown" not in out.stdout


def test_dive_has_depth_status_and_node_column(tmp_path: Path) -> None:
    _run("dive", "--out", str(tmp_path), "--fingers", "2", "--depth-m", "10",
         "--descent-m-s", "2", "--grasps", "1", "--rate", "100")
    icd = load_icd()
    kinds: dict[str, list[float]] = {}
    pressures = []
    for msg in can.LogReader(str(tmp_path / "taxels.blf")):
        kind = icd.kind(msg.arbitration_id) or "unknown"
        kinds.setdefault(kind, []).append(msg.timestamp)
        if kind == "depth":
            pressures.append(icd.decode_depth(msg.arbitration_id, msg.data).pressure_pa)
    depth_t = np.array(kinds["depth"])
    status_t = np.array(kinds["status"])
    assert np.allclose(np.diff(depth_t), 0.05, atol=1e-6)
    assert len(status_t) >= 2 * int(depth_t[-1]) - 2  # two nodes, 1 Hz each
    assert "unknown" not in kinds
    assert max(pressures) > 190_000  # 10 m of seawater on top of the atmosphere
    with open(tmp_path / "reference.csv") as f:
        header = next(csv.reader(f))
    assert header == ["t", "node", "fx", "fy", "fz", "tx", "ty", "tz"]
