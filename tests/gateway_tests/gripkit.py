"""Grasps that slip, through the real gateway: frames a skin would send, a model that
reads fz and fx off two taxels, and a config; the grip stage (whatever rule runs it)
sees the shear pass μ·fz in each grasp, and the contact end while slipping.

Used by the grip-output tests (Zenoh, MAVLink, MCAP) and the dashboard's grip test.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.framebatch import RawFrame
from seaskin_gateway.core.icd import load_icd
from seaskin_gateway.core.modelcard import ModelCard
from seaskin_gateway.modelfiles import file_sha256, save_card

from gateway_tests.gwkit import T0

RATE_HZ = 500.0
VOLTS_PER_N = 0.01  # the model: fz = taxel 0's volts / 0.01, fx = taxel 1's
FZ_N = 5.0  # the grasp's normal force
MU = 0.8  # the config's [grip] mu: the limit is 4 N of shear


@dataclass(frozen=True)
class Grasp:
    """One grasp (sample indices at RATE_HZ): fz rises over ``on``…``on+50``, the shear
    is 0.1·fz until ``ramp``, then rises to ``shear_max`` N at ``ramp+200``, and the load
    goes at once at ``off`` (the object falls while slipping)."""

    on: int
    ramp: int
    off: int
    shear_max: float = 6.0

    def load(self, i: int) -> tuple[float, float]:
        """(fz, fx) in N at sample ``i``."""
        if not self.on <= i < self.off:
            return 0.0, 0.0
        fz = FZ_N * min(1.0, (i - self.on) / 50.0)
        fx = 0.1 * fz
        if i >= self.ramp:
            fx = 0.1 * fz + (self.shear_max - 0.1 * fz) * min(1.0, (i - self.ramp) / 200.0)
        return fz, fx

    def onset_sample(self) -> int:
        """The first sample whose shear is beyond μ·fz (before filtering)."""
        return next(i for i in range(self.ramp, self.off)
                    if self.load(i)[1] > MU * self.load(i)[0])


GRASPS = (Grasp(400, 700, 950), Grasp(1400, 1700, 1950))
N_SAMPLES = 2300


def slip_model(folder: Path) -> Path:
    """A linear model over the tactile image: fz from taxel 0's cell, fx from taxel 1's
    (ONNX Conv, with its card), so the test knows the wrench it loads."""
    import onnx
    from onnx import TensorProto, helper

    skin = load_skin()
    rows, cols = skin.image_shape
    w = np.zeros((4, 1, rows, cols), np.float32)
    t0, t1 = skin.taxels[0].cell, skin.taxels[1].cell
    w[2, 0, t0[0], t0[1]] = 1.0 / VOLTS_PER_N
    w[0, 0, t1[0], t1[1]] = 1.0 / VOLTS_PER_N
    conv = helper.make_node("Conv", ["taxel_image", "W"], ["c"])
    flat = helper.make_node("Flatten", ["c"], ["wrench"], axis=1)
    graph = helper.make_graph(
        [conv, flat], "slip",
        [helper.make_tensor_value_info("taxel_image", TensorProto.FLOAT, [None, 1, rows, cols])],
        [helper.make_tensor_value_info("wrench", TensorProto.FLOAT, [None, 4])],
        [helper.make_tensor("W", TensorProto.FLOAT, w.shape, w.flatten().tolist())])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    folder.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(folder / "model.onnx"))
    card = ModelCard(name="slip-linear", sha256=file_sha256(folder / "model.onnx"),
                     input_name="taxel_image", input_shape=(None, 1, rows, cols),
                     taxels=tuple((t.name, t.cell) for t in skin.taxels),
                     output_name="wrench", input_stats={})
    save_card(card, folder)
    return folder


def grasp_frames(nodes: Sequence[int] = (0,), grasps: Sequence[Grasp] = GRASPS,
                 n: int = N_SAMPLES, seed: int = 3) -> list[RawFrame]:
    """Every node's samples (each the same grasps), DEPTH every 25 samples; frames as the
    live loop's raw tuples (t, id, flags, data), in time order."""
    icd = load_icd()
    skin = load_skin()
    ch_fz, ch_fx = skin.channels[0], skin.channels[1]
    vpc = icd.volts_per_count
    rng = np.random.default_rng(seed)
    base = {nd: rng.integers(-200_000, 200_000, 8) for nd in nodes}
    dt = 1.0 / RATE_HZ
    out: list[RawFrame] = []
    for i in range(n):
        for j, nd in enumerate(nodes):
            fz, fx = 0.0, 0.0
            for g in grasps:
                a, b = g.load(i)
                fz, fx = fz + a, fx + b
            c = base[nd] + rng.integers(-30, 30, 8)
            c[ch_fz] += round(fz * VOLTS_PER_N / vpc)
            c[ch_fx] += round(fx * VOLTS_PER_N / vpc)
            ts = T0 + i * dt + j * dt / (len(nodes) + 1)
            for k, (fid, data) in enumerate(icd.encode_sample(nd, i % 256,
                                                               [int(x) for x in c])):
                out.append((ts + k * 1e-5, fid, 0, data))
        if i % 25 == 0:
            fid, data = icd.encode_depth(i // 25, 101_325, 12.5)
            out.append((T0 + i * dt + 0.9 * dt, fid, 0, data))
    return out


def config_text(model: Path, *, vehicle: str = "rovgrip", fingers: Sequence[str] = ("f0",),
                extra: str = "") -> str:
    """A gateway config for the grasps: the slip model, the fixed-μ rule with [grip] mu =
    MU (its events fall where these synthetic grasps put them; the slip detector, tested
    on the simulator's slip physics, would judge a bare ramp otherwise), wide limits."""
    finger_tables = "".join(f'[[finger]]\nname = "{f}"\nnode = {k}\n'
                            for k, f in enumerate(fingers))
    return f"""
[gateway]
vehicle = "{vehicle}"
{finger_tables}
[model]
path = "{model}"
[limits]
fx = 100.0
fy = 100.0
fz = 100.0
tz = 100.0
[grip]
mu = {MU}
detector = "cone"  # the outputs are under test: the rule whose events these grasps fix
{extra}
"""


def turns(frames: Sequence[RawFrame], turn_s: float = 0.01) -> Iterator[list[RawFrame]]:
    """The frames cut into turns of ``turn_s`` of bus time."""
    cur: list[RawFrame] = []
    edge = frames[0][0] + turn_s
    for f in frames:
        if f[0] >= edge and cur:
            yield cur
            cur = []
            while f[0] >= edge:
                edge += turn_s
        cur.append(f)
    if cur:
        yield cur


def paced(frames: Sequence[RawFrame], feed: Callable[[list[RawFrame]], None],
          speed: float = 1.0, turn_s: float = 0.01) -> None:
    """Feed the turns at ``speed`` × real time (the sinks' rate limits run on the wall
    clock), each when its bus time is due."""
    start = time.monotonic()
    t0 = frames[0][0]
    for turn in turns(frames, turn_s):
        due = start + (turn[-1][0] - t0) / speed
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        feed(turn)
