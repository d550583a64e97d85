"""Simulated dives scored against their reference sensor (the issue's comparison).

``simulate`` runs the simulator in process (no files) and gives its frames as
:class:`FrameBatch` es with the reference wrench per node; ``run`` drives an Assembler
and a Pipeline over them in chunks of any size; ``score`` compares the result with the
reference per node, by sample time: contact against "loaded" (|F| > 0.3 N), release
delays, lock-ups, unloaded drift and grasp errors. ``load_reference`` / ``load_jsonl``
read a ``seaskin-sim dive`` folder and a ``seaskin-gateway replay`` output for the same
scoring.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.assemble import Assembler
from seaskin_gateway.core.framebatch import BatchDecoder, FrameBatch
from seaskin_gateway.core.icd import load_icd
from seaskin_gateway.core.pipeline import Pipeline, WrenchBatch
from seaskin_sim.engine import Simulation
from seaskin_sim.faults import FaultSet
from seaskin_sim.scenarios import Scenario, dive, grasp

FloatArray = npt.NDArray[np.float64]
LOADED_N = 0.3  # the reference is "loaded" above this |F|
LOCKUP_S = 1.0  # contact on this long with the reference unloaded is a lock-up


@dataclass(frozen=True)
class Reference:
    """Per node: sample times and the reference [fx, fy, fz, tz] (N, N·m)."""

    t: dict[int, FloatArray]
    wrench: dict[int, FloatArray]
    rate_hz: float


@dataclass(frozen=True)
class Output:
    """Per node: what the gateway said (times, contact, filtered wrench)."""

    t: dict[int, FloatArray]
    contact: dict[int, npt.NDArray[np.bool_]]
    wrench: dict[int, FloatArray]

    @staticmethod
    def of(batch: WrenchBatch) -> Output:
        nodes = sorted(set(batch.node.tolist()))
        sel = {n: batch.node == n for n in nodes}
        return Output({n: batch.t[s] for n, s in sel.items()},
                      {n: batch.contact[s] for n, s in sel.items()},
                      {n: batch.wrench_filtered[s] for n, s in sel.items()})


@dataclass(frozen=True)
class NodeScore:
    samples: int
    precision: float
    recall: float
    f1: float
    release_delay_s: list[float]  # per unloading of the reference
    lockups: int  # runs of contact with the reference unloaded longer than LOCKUP_S
    longest_false_contact_s: float
    unloaded_max_abs: FloatArray  # [4] max |estimate − reference| while unloaded
    grasp_mean: FloatArray  # [4] mean error where reference fz > 2 N
    grasp_std: FloatArray

    @property
    def max_release_s(self) -> float:
        return max(self.release_delay_s, default=0.0)


@dataclass(frozen=True)
class DiveScore:
    nodes: dict[int, NodeScore] = field(default_factory=dict)

    @property
    def f1(self) -> float:
        return min(s.f1 for s in self.nodes.values())

    @property
    def lockups(self) -> int:
        return sum(s.lockups for s in self.nodes.values())

    @property
    def max_release_s(self) -> float:
        return max(s.max_release_s for s in self.nodes.values())

    def table(self) -> str:
        rows = ["node  F1     prec   recall  release_max  lockups  false_on_max  "
                "unloaded|f| fx fy fz      grasp mean fx fy fz"]
        for n, s in sorted(self.nodes.items()):
            u, g = s.unloaded_max_abs, s.grasp_mean
            rows.append(f"{n:<5} {s.f1:.4f} {s.precision:.4f} {s.recall:.4f}  "
                        f"{s.max_release_s * 1000:8.0f} ms {s.lockups:8d} "
                        f"{s.longest_false_contact_s:10.2f} s  "
                        f"{u[0]:.2f} {u[1]:.2f} {u[2]:.2f}      "
                        f"{g[0]:+.2f} {g[1]:+.2f} {g[2]:+.2f}")
        return "\n".join(rows)


def _runs(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """[lo, hi) of each run of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(),
                    strict=True))


def score(out: Output, ref: Reference, *, skip_s: float = 1.0,
          unloaded_after_s: float = 0.05) -> DiveScore:
    """Each node of ``out`` against ``ref``, joined by sample number (t · rate); the first
    ``skip_s`` (the auto-tare) is left out. Unloaded drift is taken over the samples
    unloaded for at least ``unloaded_after_s`` (the moving average's window and the end
    of the ramp)."""
    scores = {}
    for node, t_out in out.t.items():
        k_out = np.rint(t_out * ref.rate_hz).astype(np.int64)
        k_ref = np.rint(ref.t[node] * ref.rate_hz).astype(np.int64)
        _, i_out, i_ref = np.intersect1d(k_out, k_ref, return_indices=True)
        t = ref.t[node][i_ref]
        keep = t >= ref.t[node][0] + skip_s
        i_out, i_ref, t = i_out[keep], i_ref[keep], t[keep]
        w_ref = ref.wrench[node][i_ref]
        loaded = np.linalg.norm(w_ref[:, :3], axis=1) > LOADED_N
        on = out.contact[node][i_out]
        tp = int((on & loaded).sum())
        prec = tp / max(1, int(on.sum()))
        rec = tp / max(1, int(loaded.sum()))
        f1 = 2 * prec * rec / max(1e-12, prec + rec)
        delays = []
        for _, hi in _runs(loaded):
            if hi >= len(t):
                continue
            after = np.flatnonzero(~on[hi:])
            nxt = np.flatnonzero(loaded[hi:])
            end = hi + (int(nxt[0]) if nxt.shape[0] else len(t) - hi)
            if after.shape[0] and hi + int(after[0]) < end:
                delays.append(float(t[hi + int(after[0])] - t[hi]))
            else:
                delays.append(float(t[end - 1] - t[hi]))  # never released before next load
        false_on = [float(t[hi - 1] - t[lo]) for lo, hi in _runs(on & ~loaded)]
        err = out.wrench[node][i_out] - w_ref
        last_loaded = np.maximum.accumulate(np.where(loaded, t, -np.inf))
        free = ~loaded & (t - last_loaded >= unloaded_after_s)
        grasp = w_ref[:, 2] > 2.0
        scores[node] = NodeScore(
            len(t), prec, rec, f1, delays, sum(d > LOCKUP_S for d in false_on),
            max(false_on, default=0.0),
            np.abs(err[free]).max(axis=0) if free.any() else np.zeros(4),
            err[grasp].mean(axis=0) if grasp.any() else np.zeros(4),
            err[grasp].std(axis=0) if grasp.any() else np.zeros(4))
    return DiveScore(scores)


# -- a dive in process ----------------------------------------------------------------
@dataclass(frozen=True)
class Dive:
    frames: FrameBatch
    reference: Reference
    loads: list[dict[str, float]]


def dive_scenario(*, depth_m: float = 10.0, fingers: int = 1, grasps: int = 2, seed: int = 0,
                  descent_m_s: float = 1.0, surface_c: float = 20.0, deep_c: float = 4.0,
                  settle_s: float = 10.0, surface_s: float = 5.0) -> Scenario:
    """``seaskin_sim.scenarios.dive``: ``surface_s`` at the surface, descent, ``settle_s``
    at depth, grasps, ``settle_s``, ascent, ``surface_s``."""
    return dive.build(nodes=fingers, seed=seed, depth_m=depth_m, descent_m_s=descent_m_s,
                      grasps=grasps, settle_s=settle_s, surface_c=surface_c, deep_c=deep_c,
                      surface_s=surface_s)


def grasp_scenario(*, grasps: int = 3, rest_s: float = 1.0, pressure_kpa: float = 101.325,
                   temperature_c: float = 20.0, seed: int = 0) -> Scenario:
    """``seaskin_sim.scenarios.grasp`` at constant conditions, ``rest_s`` between grasps."""
    scen = grasp.build(nodes=1, seed=seed, grasps=grasps, rest_s=rest_s,
                       pressure_kpa=pressure_kpa, temperature_c=temperature_c)
    cycle = float(scen.meta["cycle_s"])
    return grasp.build(nodes=1, seed=seed, grasps=grasps, rest_s=rest_s,
                       pressure_kpa=pressure_kpa, temperature_c=temperature_c,
                       duration=cycle - 0.01)


def simulate(scen: Scenario, *, seed: int = 0, serial: str = "SK-0101",
             rate_hz: float = 500.0, faults: Sequence[str] = (), fault_seed: int = 0) -> Dive:
    """The whole scenario simulated in one step (frames in bus order, as logged)."""
    icd = load_icd()
    fs = FaultSet(list(faults), fault_seed, icd) if faults else None
    sim = Simulation(scen, rate_hz=rate_hz, seed=seed, serial=serial, faults=fs, icd=icd)
    assert scen.duration is not None
    chunk = sim.step(round(scen.duration * rate_hz) + 1, flush=True)
    fb = chunk.frames
    frames = FrameBatch(fb.ids.astype(np.int64), fb.data.copy().view("<u8").reshape(-1),
                        fb.dlc.astype(np.int64), fb.ts.astype(np.float64),
                        np.ones(len(fb), bool))
    nodes = range(scen.nodes)
    ref = Reference({n: chunk.t for n in nodes},
                    {n: chunk.reference[n][:, [0, 1, 2, 5]] for n in nodes}, rate_hz)
    return Dive(frames, ref, list(scen.loads))


def exact_taxel_volts(scen: Scenario, node: int, serial: str, rate_hz: float = 500.0,
                      ) -> tuple[FloatArray, FloatArray]:
    """(t, Ṽ) with a perfect baseline: the skin's noise-free volts under the scenario's
    load minus the same skin's noise-free volts unloaded, under the same pressure and
    temperature history (what any baseline can at best subtract)."""
    from seaskin_gateway.config_files import load_skin
    from seaskin_sim.engine import node_serial
    from seaskin_sim.physics import SkinModel, fabricate

    assert scen.duration is not None
    t = np.arange(round(scen.duration * rate_hz)) / rate_hz
    c = scen.conditions(t)
    params = fabricate(load_skin(), node_serial(serial, node), 1.0)
    ch = list(params.channels)

    def volts(w: FloatArray) -> FloatArray:
        skin = SkinModel(params, rate_hz, 0, noise=False)
        return skin.respond(t, w, c.contact_mm[node], c.pressure_kpa, c.water_c).volts[:, ch]

    return t, volts(c.wrench[node]) - volts(np.zeros_like(c.wrench[node]))


def chunks_of(frames: FrameBatch, cuts: Iterable[int]) -> list[FrameBatch]:
    """``frames`` cut at the given indices (sorted, in range)."""
    bounds = [0, *sorted(set(cuts)), len(frames)]
    return [FrameBatch(frames.ids[lo:hi], frames.raw[lo:hi], frames.dlc[lo:hi],
                       frames.t[lo:hi], frames.valid[lo:hi])
            for lo, hi in itertools.pairwise(bounds) if hi > lo]


def run(pipe: Pipeline, batches: Iterable[FrameBatch], *, window: int = 4,
        on_turn: Callable[[Pipeline], None] | None = None) -> tuple[WrenchBatch, Assembler]:
    """Assembler + ``pipe`` over ``batches``, one turn each (as the replay does)."""
    icd = pipe.icd
    asm = Assembler(icd, window=window)
    dec = BatchDecoder(icd)
    outs = []
    for b in batches:
        asm.push_batch(b, dec)
        pipe.push_status(asm.take_status())
        pipe.push_depth(asm.take_depth())
        outs.append(pipe.process(asm.take_arrays()))
        if on_turn is not None:
            on_turn(pipe)
    asm.flush()
    outs.append(pipe.process(asm.take_arrays()))
    return concat(outs), asm


def concat(parts: Sequence[WrenchBatch]) -> WrenchBatch:
    return WrenchBatch.concat(parts)


# -- files of the command-line tools --------------------------------------------------
def load_reference(folder: Path) -> Reference:
    """``seaskin-sim dive``'s reference.csv (t,node,fx,fy,fz,tx,ty,tz) and meta.json."""
    meta = json.loads((folder / "meta.json").read_text())
    a = np.loadtxt(folder / "reference.csv", delimiter=",", skiprows=1)
    nodes = a[:, 1].astype(int)
    return Reference({n: a[nodes == n, 0] for n in set(nodes.tolist())},
                     {n: a[nodes == n][:, [2, 3, 4, 7]] for n in set(nodes.tolist())},
                     float(meta["rate_hz"]))


def load_jsonl(path: Path) -> Output:
    """``seaskin-gateway replay``'s .jsonl records."""
    t: dict[int, list[float]] = {}
    c: dict[int, list[bool]] = {}
    w: dict[int, list[list[float]]] = {}
    with open(path) as f:
        for line in f:
            r = json.loads(line)
            n = int(r["node"])
            wf = r["wrench_filtered"]
            t.setdefault(n, []).append(r["t"])
            c.setdefault(n, []).append(bool(r["contact"]))
            w.setdefault(n, []).append([wf["fx"], wf["fy"], wf["fz"], wf["tz"]])
    return Output({n: np.asarray(v) for n, v in t.items()},
                  {n: np.asarray(v, bool) for n, v in c.items()},
                  {n: np.asarray(v, dtype=np.float64) for n, v in w.items()})
