"""`seaskin-gateway replay` as a real process on a BLF log with injected faults."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.sinks.mcap_out import CDR_DTYPE
from support import script

from gateway_tests.gwkit import clean_stream, model_weights, tiny_model, write_log

VPC = 1.2 / 2**23


def write_config(tmp: Path, model: Path, *, extra: str = "", nodes: tuple[int, ...] = (0, 1),
                 ) -> Path:
    fingers = "".join(f'[[finger]]\nname = "f{n}"\nnode = {n}\n\n' for n in nodes)
    cfg = tmp / "gw.toml"
    cfg.write_text(f'[gateway]\nvehicle = "testrov"\n\n{fingers}[model]\npath = "{model}"\n'
                   f'\n{extra}\n')
    return cfg


def loaded_counts(seed: int = 5):
    """Node 0: unloaded 1 s, then N1/N2 pressed (a +50 mV step) for 1 s; node 1 idle."""
    rng = np.random.default_rng(seed)
    base = {0: rng.integers(-100_000, 100_000, 8), 1: rng.integers(-100_000, 100_000, 8)}
    press = np.zeros(8, np.int64)
    press[[0, 1]] = int(0.05 / VPC)

    def counts(node: int, i: int) -> list[int]:
        c = base[node] + rng.integers(-4, 5, 8)
        if node == 0 and 500 <= i < 1000:
            c = c + press
        return [int(x) for x in c]
    return counts


def run_replay(log: Path, out: Path, cfg: Path) -> dict[str, int]:
    proc = subprocess.run([script("seaskin-gateway"), "replay", str(log), "--config", str(cfg),
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_replay_jsonl_counts_volts_baseline_wrench(tmp_path: Path) -> None:
    s = clean_stream([0, 1], 1200, counts=loaded_counts())
    frames = list(s.frames)
    taxel_idx = [i for i, f in enumerate(frames) if f[0] < 0x180]
    drop = {taxel_idx[k] for k in (4 * 2 * 700 + 1, 4 * 2 * 900 + 6)}  # one frame each
    dup = taxel_idx[4 * 2 * 800 + 3]
    frames = [f for i, f in enumerate(frames) if i not in drop]
    frames.insert(frames.index(s.frames[dup]) + 2, s.frames[dup])
    frames.append((0x7F0, b"\x00" * 8, frames[-1][2] + 1e-4))  # unknown id
    log = write_log(frames, tmp_path / "dive.blf")
    model = tiny_model(tmp_path / "model")
    out = tmp_path / "out.jsonl"
    counters = run_replay(log, out, write_config(tmp_path, model))

    assert counters["frames"] == len(frames)
    assert counters["samples"] == 2400 - 2
    assert counters["dropped"] == 2
    assert counters["duplicates"] == 1
    assert counters["unknown_ids"] == 1
    assert counters["bad_frames"] == 0
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(recs) == counters["samples"]

    skin = load_skin()
    ch = list(skin.channels)
    w = model_weights(model)
    for node in (0, 1):
        r = [x for x in recs if x["node"] == node]
        index = [round((x["t"] - s.t[(node, 0)]) * 500) for x in r]
        counts = np.array([s.counts[(node, i)] for i in index])
        raw_v = np.array([x["raw_v"] for x in r])
        assert np.allclose(raw_v, counts * VPC, atol=1e-12)
        taxel_v = np.array([x["taxel_v"] for x in r])
        base_v = np.array([x["baseline_v"] for x in r])
        assert np.allclose(taxel_v, counts[:, ch] * VPC - base_v, atol=1e-12)
        # the auto-tare: the mean of the first 0.5 s (250 samples at 500 Hz)
        tare = (counts[:250, ch] * VPC).mean(axis=0)
        first_settled = next(i for i, x in enumerate(r) if "baseline_unsettled" not in x["flags"])
        assert first_settled == 250
        assert np.allclose(base_v[first_settled], tare, atol=1e-9)
        wr = np.array([[x["wrench"][k] for k in ("fx", "fy", "fz", "tz")] for x in r])
        assert np.allclose(wr, taxel_v @ w.T, rtol=1e-4, atol=1e-5)
        wf = np.array([[x["wrench_filtered"][k] for k in ("fx", "fy", "fz", "tz")] for x in r])
        assert np.allclose(wf[20:], [wr[i - 9:i + 1].mean(axis=0) for i in range(20, len(wr))],
                           atol=1e-6)
        # the first DEPTH frame comes just after each node's first sample
        assert r[0]["depth_pa"] is None and "depth_unknown" in r[0]["flags"]
        assert all(x["depth_pa"] == 101_325 for x in r[1:])
    f0 = [x for x in recs if x["node"] == 0]
    contact = [("contact" in x["flags"]) for x in f0]
    t_rel = [round((x["t"] - s.t[(0, 0)]) * 500) for x in f0]
    assert all(c == (500 <= i < 1000) for c, i in zip(contact, t_rel, strict=True))
    # the press is far outside the card's training statistics: flagged once more than
    # 55 % of the flag's 50 ms window (25 samples) saw it, and cleared with the contact
    # (never at rest, though the window still held it for 13 samples)
    ood = [i for x, i in zip(f0, t_rel, strict=True) if "out_of_distribution" in x["flags"]]
    assert ood == [i for i in t_rel if 500 + 13 <= i < 1000]
    assert not any("contact" in x["flags"] for x in recs if x["node"] == 1)


def test_replay_mcap_has_every_sample(tmp_path: Path) -> None:
    s = clean_stream([0, 1], 300)
    log = write_log(s.frames, tmp_path / "dive.log")
    out = tmp_path / "out.mcap"
    counters = run_replay(log, out, write_config(tmp_path, tiny_model(tmp_path / "m")))
    jsonl = tmp_path / "out.jsonl"
    run_replay(log, jsonl, tmp_path / "gw.toml")
    want = {(r["node"], r["t"]): r for r in map(json.loads, jsonl.read_text().splitlines())}
    with open(out, "rb") as f:
        topics: dict[str, int] = {}
        for schema, channel, msg in make_reader(f).iter_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if channel.topic.endswith("/wrench"):
                assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
                row = np.frombuffer(msg.data, CDR_DTYPE)[0]
                ref = want[(int(row["node"]), float(row["t"]))]
                assert row["seq"] == ref["seq"] and msg.log_time == int(row["t"] * 1e9)
                assert np.allclose(row["w"], [ref["wrench"][k] for k in ["fx", "fy", "fz", "tz"]])
                assert np.allclose(row["wf"], [ref["wrench_filtered"][k]
                                               for k in ["fx", "fy", "fz", "tz"]])
                assert bool(row["contact"]) == ref["contact"]
    assert topics["/seaskin/testrov/gripper/f0/wrench"] == 300
    assert topics["/seaskin/testrov/gripper/f1/wrench"] == 300
    assert topics["/seaskin/testrov/depth"] == 12
    assert counters["samples"] == 600


@pytest.mark.parametrize("problem, needle", [
    ("missing", "no model here"),
    ("corrupt", "sha256"),
    ("unloadable", "not a loadable ONNX model"),
    ("wrong-skin", "expects taxels"),
])
def test_replay_model_errors_are_one_line(tmp_path: Path, problem: str, needle: str) -> None:
    model = tiny_model(tmp_path / "m")
    if problem == "missing":
        model = tmp_path / "nothing"
    elif problem == "corrupt":
        with open(model / "model.onnx", "ab") as f:
            f.write(b"\0")
    elif problem == "unloadable":
        (model / "model.onnx").write_bytes(b"not onnx")
        card = json.loads((model / "card.json").read_text())
        from seaskin_gateway.modelfiles import file_sha256
        card["sha256"] = file_sha256(model / "model.onnx")
        (model / "card.json").write_text(json.dumps(card))
    else:
        card = json.loads((model / "card.json").read_text())
        card["input"]["taxels"][0], card["input"]["taxels"][1] = (card["input"]["taxels"][1],
                                                                  card["input"]["taxels"][0])
        (model / "card.json").write_text(json.dumps(card))
    log = write_log(clean_stream([0], 10).frames, tmp_path / "d.blf")
    proc = subprocess.run([script("seaskin-gateway"), "replay", str(log), "--config",
                           str(write_config(tmp_path, model)), "--out",
                           str(tmp_path / "o.jsonl")], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert needle in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
