"""Replay of a simulator dive log with injected faults, checked against the faults the
simulator reports and against an independent decode of the log (python-can + cantools)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import can
import cantools
import numpy as np
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.icd import default_dbc_path
from support import script

from gateway_tests.gwkit import tiny_model
from gateway_tests.test_replay import VPC, run_replay, write_config

T0 = 1_780_000_000.0
FAULTS = ["drop:every=997", "duplicate:every=1499", "unknown-id:rate=3",
          "wrong-dlc:every=2003,dlc=5", "reorder:every=701"]


def sample_index(t: float, seq: int, rate: float) -> int:
    """The sample number: the one nearest the frame's time whose seq (mod 256) it carries
    (the simulator numbers samples from 0 at T0; reordering moves frames in time)."""
    near = round((t - T0) * rate)
    return near + ((seq - near + 128) % 256 - 128)


def independent_samples(log: Path, rate: float) -> dict[tuple[int, int], dict[int, list[int]]]:
    """(node, sample index) → {part: [ch_a, ch_b]} from cantools, well-formed frames only."""
    db = cantools.database.load_file(str(default_dbc_path()))
    out: dict[tuple[int, int], dict[int, list[int]]] = {}
    for m in can.BLFReader(str(log)):
        try:
            msg = db.get_message_by_frame_id(m.arbitration_id)
        except KeyError:
            continue
        if not msg.name.startswith("TAXEL_") or len(m.data) != msg.length:
            continue
        _, node, part = msg.name.split("_")
        sig = msg.decode(bytes(m.data), scaling=False)
        k = 2 * int(part)
        i = sample_index(m.timestamp, sig["seq"], rate)
        out.setdefault((int(node), i), {})[int(part)] = [sig[f"ch{k}"], sig[f"ch{k + 1}"]]
    return out


def test_replay_of_simulated_dive_with_faults(tmp_path: Path) -> None:
    dive = tmp_path / "dive"
    argv = [script("seaskin-sim"), "dive", "--out", str(dive), "--fingers", "2",
            "--depth-m", "2", "--grasps", "1", "--rate", "250", "--no-progress",
            "--t0", str(T0)]
    for f in FAULTS:
        argv += ["--fault", f]
    subprocess.run(argv, check=True, capture_output=True, timeout=120)
    meta = json.loads((dive / "meta.json").read_text())
    faults = {f["name"]: f["counts"] for f in json.loads((dive / "faults.json").read_text())
              ["faults"]}
    log = dive / "taxels.blf"
    out = tmp_path / "out.jsonl"
    cfg = write_config(tmp_path, tiny_model(tmp_path / "model"),
                       extra="[filter]\nrate_hz = 250.0\n")
    counters = run_replay(log, out, cfg)

    truth = independent_samples(log, meta["rate_hz"])
    complete = {k: v for k, v in truth.items() if len(v) == 4}
    sent = sum(meta["samples_per_node"])
    # counters exact against what the simulator says it injected
    assert counters["frames"] == meta["frames"]
    assert counters["duplicates"] == faults["duplicate"]["duplicated"]
    assert counters["unknown_ids"] == faults["unknown-id"]["injected"]
    assert counters["bad_frames"] == faults["wrong-dlc"]["wrong_dlc"]
    assert counters["late"] == 0
    assert counters["dropped"] == sent - len(complete)
    assert counters["dropped"] == faults["drop"]["dropped"] + faults["wrong-dlc"]["wrong_dlc"]
    assert counters["samples"] == len(complete)

    # every complete sample out, once
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    keys = [(r["node"], sample_index(r["t"], r["seq"], meta["rate_hz"])) for r in recs]
    assert len(keys) == len(set(keys)) == len(complete)
    assert set(keys) == set(complete)

    # taxel volts = counts × 1.2 / 2^23 (wired channels, taxel order) − baseline
    ch = list(load_skin().channels)
    for node in (0, 1):
        rows = [(k, r) for k, r in zip(keys, recs, strict=True) if r["node"] == node]
        counts = np.array([[c for part in range(4) for c in complete[k][part]] for k, _ in rows])
        raw_v = np.array([r["raw_v"] for _, r in rows])
        assert np.allclose(raw_v, counts * VPC, rtol=0, atol=1e-12)
        taxel_v = np.array([r["taxel_v"] for _, r in rows])
        base = np.array([r["baseline_v"] for _, r in rows])
        assert np.allclose(taxel_v, counts[:, ch] * VPC - base, rtol=0, atol=1e-12)
        # the auto-tare is the mean of the first 0.5 s of (unloaded, surface) samples
        t = np.array([r["t"] for _, r in rows])
        window = t < t[0] + 0.5
        settled = next(i for i, (_, r) in enumerate(rows)
                       if "baseline_unsettled" not in r["flags"])
        assert settled == int(window.sum())
        assert np.allclose(base[settled], (counts[window][:, ch] * VPC).mean(axis=0),
                           rtol=0, atol=1e-9)
        # depth is known once the first DEPTH frame is in, and it is the descent's
        depth = np.array([np.nan if r["depth_pa"] is None else r["depth_pa"] for _, r in rows])
        assert np.nanmax(depth) > 101_325 + 1.5 * 1025 * 9.8


def test_blf_and_its_logconvert_csv_replay_the_same(tmp_path: Path) -> None:
    """The same dive from its BLF and from the .csv python-can's ``logconvert`` makes of
    it (the same frames at the same times, read by another reader in other batches): the
    same samples, wrenches, flags and contact, record for record."""
    import sys

    dive = tmp_path / "dive"
    subprocess.run([script("seaskin-sim"), "dive", "--out", str(dive), "--fingers", "2",
                    "--depth-m", "3", "--grasps", "1", "--rate", "250", "--no-progress",
                    "--t0", str(T0)], check=True, capture_output=True, timeout=120)
    blf = dive / "taxels.blf"
    csv = dive / "taxels.csv"
    subprocess.run([sys.executable, "-m", "can.logconvert", str(blf), str(csv)], check=True,
                   capture_output=True, timeout=300)
    cfg = write_config(tmp_path, tiny_model(tmp_path / "model"))
    outs = []
    for log in (blf, csv):
        out = tmp_path / f"{log.suffix[1:]}.jsonl"
        counters = run_replay(log, out, cfg)
        outs.append((counters, out.read_text().splitlines()))
    (c_blf, r_blf), (c_csv, r_csv) = outs
    assert c_blf == c_csv and c_blf["samples"] > 2 * 250 * 20
    assert len(r_blf) == len(r_csv)
    differ = [i for i, (a, b) in enumerate(zip(r_blf, r_csv, strict=True)) if a != b]
    assert not differ, f"{len(differ)} records differ, first: {r_blf[differ[0]]}"
    assert any('"contact":true' in r for r in r_blf)
