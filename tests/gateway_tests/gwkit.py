"""Helpers for the gateway tests: frame streams with named faults, tiny ONNX models, configs.

Frames are made with the ICD's own encoders (the simulator does the same); faults are
applied to the frame list so a test knows exactly what it injected.
"""

from __future__ import annotations

import json
import random
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import numpy as np
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.icd import load_icd
from seaskin_gateway.core.modelcard import ModelCard
from seaskin_gateway.modelfiles import file_sha256, save_card
from seaskin_gateway.sinks.mavlink_sink import connect

Frame = tuple[int, bytes, float]  # id, data, timestamp


@dataclass
class Stream:
    frames: list[Frame]
    counts: dict[tuple[int, int], list[int]] = field(default_factory=dict)  # (node, i) -> counts
    t: dict[tuple[int, int], float] = field(default_factory=dict)  # (node, i) -> first frame t


T0 = 1_780_000_000.0


def clean_stream(nodes: Sequence[int], n: int, *, rate_hz: float = 500.0, t0: float = T0,
                 counts: Callable[[int, int], list[int]] | None = None,
                 depth_every: int = 25, pressure_pa: Callable[[float], float] | None = None,
                 seed: int = 1) -> Stream:
    """``n`` samples per node, interleaved in time; DEPTH every ``depth_every`` samples."""
    icd = load_icd()
    rng = np.random.default_rng(seed)
    base = {nd: rng.integers(-200_000, 200_000, 8) for nd in nodes}
    if counts is None:
        def counts(nd: int, i: int) -> list[int]:
            return [int(x) for x in base[nd] + rng.integers(-30, 30, 8)]
    out = Stream([])
    dt = 1.0 / rate_hz
    for i in range(n):
        for j, nd in enumerate(nodes):
            c = counts(nd, i)
            ts = t0 + i * dt + j * dt / (len(nodes) + 1)
            out.counts[(nd, i)] = c
            out.t[(nd, i)] = ts
            for k, (fid, data) in enumerate(icd.encode_sample(nd, i % 256, c)):
                out.frames.append((fid, data, ts + k * 1e-5))
        if depth_every and i % depth_every == 0:
            ts = t0 + i * dt + 0.9 * dt
            p = pressure_pa(ts) if pressure_pa else 101_325
            fid, data = icd.encode_depth(i // depth_every, int(p), 12.5)
            out.frames.append((fid, data, ts))
    return out


def to_messages(frames: Sequence[Frame]) -> list[can.Message]:
    return [can.Message(arbitration_id=f, data=d, timestamp=t, is_extended_id=False)
            for f, d, t in frames]


def write_log(frames: Sequence[Frame], path: Path) -> Path:
    with can.Logger(str(path)) as log:
        for m in to_messages(frames):
            log.on_message_received(m)
    return path


def tiny_model(folder: Path, *, scale: Sequence[float] = (10.0, -5.0, 3.0, 0.02),
               seed: int = 0, stats: bool = True) -> Path:
    """A linear 'CNN' (one Conv over the whole image) exported with onnx.helper, plus card.

    wrench = W · image where W maps taxel volts to fx, fy, fz, tz; returns the folder.
    """
    import onnx
    from onnx import TensorProto, helper

    skin = load_skin()
    rows, cols = skin.image_shape
    rng = np.random.default_rng(seed)
    w = np.zeros((4, 1, rows, cols), np.float32)
    for ax in range(4):
        for t in skin.taxels:
            w[ax, 0, t.cell[0], t.cell[1]] = scale[ax] * rng.uniform(0.5, 1.5)
    conv = helper.make_node("Conv", ["taxel_image", "W"], ["c"])
    flat = helper.make_node("Flatten", ["c"], ["wrench"], axis=1)
    graph = helper.make_graph(
        [conv, flat], "tiny",
        [helper.make_tensor_value_info("taxel_image", TensorProto.FLOAT, [None, 1, rows, cols])],
        [helper.make_tensor_value_info("wrench", TensorProto.FLOAT, [None, 4])],
        [helper.make_tensor("W", TensorProto.FLOAT, w.shape, w.flatten().tolist())])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    folder.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(folder / "model.onnx"))
    n = len(skin.taxels)
    input_stats = {}
    if stats:
        input_stats = {"mean": [0.0] * n, "std": [0.01] * n, "min": [-0.1] * n,
                       "max": [0.1] * n,
                       "ood_cov_inv": (np.eye(n) / 0.01**2).tolist(), "ood_threshold": 5.0}
    card = ModelCard(name="tiny", sha256=file_sha256(folder / "model.onnx"),
                     input_name="taxel_image", input_shape=(None, 1, rows, cols),
                     taxels=tuple((t.name, t.cell) for t in skin.taxels),
                     output_name="wrench", input_stats=input_stats)
    save_card(card, folder)
    (folder / "weights.json").write_text(json.dumps(w[:, 0].tolist()))
    return folder


def model_weights(folder: Path) -> np.ndarray:
    """The tiny model's weights as [4, n_taxels] in the skin's taxel order."""
    w = np.array(json.loads((folder / "weights.json").read_text()))
    skin = load_skin()
    return np.stack([[w[ax, t.cell[0], t.cell[1]] for t in skin.taxels] for ax in range(4)])


def shuffle_within(frames: list[Frame], span: int, seed: int = 3) -> list[Frame]:
    """Reorder frames locally: each swapped only with neighbours up to ``span`` away."""
    rnd = random.Random(seed)
    out = list(frames)
    for i in range(0, len(out) - span, span):
        chunk = out[i:i + span]
        rnd.shuffle(chunk)
        out[i:i + span] = chunk
    return out


class Gcs:
    """A pymavlink ground station on udpin, keeping every message it receives."""

    def __init__(self, port: int) -> None:
        self.conn = connect(f"udpin:127.0.0.1:{port}", 255, 190)
        self.msgs: list[Any] = []
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            m = self.conn.recv_match(blocking=True, timeout=0.2)
            if m is not None and m.get_type() != "BAD_DATA":
                with self.lock:
                    self.msgs.append(m)

    def of(self, kind: str) -> list[Any]:
        with self.lock:
            return [m for m in self.msgs if m.get_type() == kind]

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2)
        self.conn.close()
