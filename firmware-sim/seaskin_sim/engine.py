"""The simulator's pipeline: scenario → skins → MCU framing → faults → frames.

:class:`Simulation` produces time-ordered :class:`FrameBlock` s chunk by chunk (any
chunk size; a file run uses large chunks, a live stream small ones), together with
what the reference F/T sensor saw. Scenario time starts at 0; bus timestamps are
``t0`` + scenario time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.errors import FrameError, SeaskinError
from seaskin_gateway.core.icd import Icd, load_icd
from seaskin_gateway.core.types import SkinError

from .faults import FaultSet
from .mcu.frames import FrameBlock
from .mcu.framing import FRAME_TIME_S, depth_frames, ident_frames, status_frames, taxel_frames
from .physics import SkinModel, fabricate
from .scenarios import Conditions, Scenario

FloatArray = npt.NDArray[np.float64]

STATUS_PERIOD_S = 1.0
#: SKIN_ID: each node's serial at boot (scenario time 0, before its first sample
#: completes) and then at this period; node n's burst starts n·(chunks) frame times later.
IDENT_PERIOD_S = 1.0
DEPTH_PERIOD_S = 0.05
#: Reference F/T sensor noise (1 σ), about one count of an ATI Nano17 (§4.5.2):
#: 1/320 N in force, 1/64 N·mm in torque.
REFERENCE_FORCE_NOISE_N = 0.003
REFERENCE_TORQUE_NOISE_NM = 1.6e-5
#: Depth sensor noise (Pa, °C).
DEPTH_NOISE_PA = 50.0
DEPTH_TEMP_NOISE_C = 0.01


def node_serial(serial: str, node: int) -> str:
    """The skin serial of finger ``node``: the given one for node 0, then numbered."""
    return serial if node == 0 else f"{serial}.{node}"


@dataclass(frozen=True)
class Chunk:
    """One step's output: the frames and what the reference sensor measured."""

    frames: FrameBlock
    t: FloatArray  # (T,) sample instants, scenario time
    reference: FloatArray  # (nodes, T, 6): fx fy fz (N) tx ty tz (N·m), with noise
    conditions: Conditions


class Simulation:
    """A running simulated gripper (see the module docstring)."""

    def __init__(self, scenario: Scenario, rate_hz: float = 500.0, seed: int = 0,
                 serial: str = "SK-0001", skin_file: str | Path | None = None,
                 faults: FaultSet | None = None, t0: float = 0.0,
                 icd: Icd | None = None, variability: float = 1.0,
                 aux: bool = True) -> None:
        self.scenario = scenario
        self.icd = icd or load_icd()
        self.geometry = load_skin(skin_file)
        self.rate_hz = float(rate_hz)
        self.t0 = float(t0)
        self.faults = faults if faults is not None else FaultSet([], 0, self.icd)
        if self.faults.icd is None:
            self.faults.icd = self.icd
        self.aux = aux
        self.serials = [node_serial(serial, n) for n in range(scenario.nodes)]
        for n, s in enumerate(self.serials):
            try:
                self.icd.encode_serial(n, s)  # the MCU sends it in SKIN_ID: it must fit
            except FrameError as exc:
                raise SeaskinError(f"--serial {serial!r}: {exc}") from None
        self.params = [fabricate(self.geometry, s, variability) for s in self.serials]
        self.skins = [SkinModel(p, self.rate_hz, seed * 1000 + n,
                                self.icd.volts_per_count, self.icd.full_scale_counts)
                      for n, p in enumerate(self.params)]
        self._ref_rng = np.random.default_rng([seed, 7])
        self._depth_rng = np.random.default_rng([seed, 11])
        self.seq = [0] * scenario.nodes
        self.samples = [0] * scenario.nodes
        self.t = 0.0  # scenario time of the next sample
        self._t_base = 0.0  # sample k since the last rate change is at t_base + k/rate
        self._k = 0
        self._status_k = [0] * scenario.nodes  # status k of node n at 0.5 + 0.01 n + k s
        self._ident_k = [0] * scenario.nodes  # SKIN_ID burst k of node n at k s + n slots
        self._ident_slot_s = self.icd.serial_chunks * FRAME_TIME_S
        self._depth_k = 0  # DEPTH k at k·50 ms
        self._depth_seq = 0
        self.streaming = [True] * scenario.nodes
        self.frames_out = 0

    @property
    def nodes(self) -> int:
        return self.scenario.nodes

    @property
    def done(self) -> bool:
        d = self.scenario.duration
        return d is not None and self.t >= d - 1e-12

    def set_rate(self, rate_hz: float) -> None:
        self._t_base, self._k = self.t, 0
        self.rate_hz = float(rate_hz)
        for s in self.skins:
            s.set_rate(rate_hz)

    def sample_times(self, n: int) -> FloatArray:
        """The next n sample instants (fewer if the scenario ends)."""
        t = self._t_base + (self._k + np.arange(n)) / self.rate_hz
        if self.scenario.duration is not None:
            t = t[t < self.scenario.duration - 1e-12]
        return t

    def step(self, n: int, flush: bool = False) -> Chunk:
        """Simulate the next n samples of every node; frames in bus-time order."""
        t = self.sample_times(n)
        cond = self.scenario.conditions(t)
        blocks: list[FrameBlock] = []
        reference = np.zeros((self.nodes, len(t), 6))
        wrench = cond.wrench.copy()
        for node, skin in enumerate(self.skins):
            wrench[node] = self.faults.apply_load(t, node, cond.wrench[node])
            reference[node] = self._reference(wrench[node], cond.contact_mm[node])
            if not len(t):
                continue
            resp = skin.respond(t, wrench[node], cond.contact_mm[node], cond.pressure_kpa,
                                cond.water_c,
                                None if cond.stick is None else cond.stick[node])
            counts, sat = resp.counts, resp.saturated
            self.faults.apply_channels(t, node, counts, sat, self.icd.full_scale_counts,
                                       self.icd.volts_per_count)
            if not self.streaming[node]:
                continue  # stopped by SKIN_CMD: the MCU neither samples nor counts
            seq = (self.seq[node] + np.arange(len(t))) & 0xFF
            self.seq[node] = int(seq[-1] + 1) & 0xFF
            self.samples[node] += len(t)
            blocks.append(taxel_frames(self.icd, node, seq, counts, sat,
                                           self.t0 + t, slot=node))
        self._k += len(t)
        t_end = self._t_base + self._k / self.rate_hz
        if self.aux:
            blocks.append(self._aux_frames(self.t, t_end, cond))
        self.t = t_end
        frames = FrameBlock.concat(blocks).sorted()
        frames = self.faults.apply_frames(
            frames, self.t0, None if (flush or self.done) else self.t0 + t_end,
            self.t0 + t_end)
        self.frames_out += len(frames)
        cond = Conditions(cond.t, wrench, cond.contact_mm, cond.pressure_kpa, cond.water_c,
                          cond.stick)
        return Chunk(frames, t, reference, cond)

    def status_now(self, node: int, t_rel: float) -> FrameBlock:
        """The answer to REQUEST_STATUS for ``node`` at scenario time t_rel: a SKIN_STATUS
        frame, then the node's SKIN_ID frames."""
        return FrameBlock.concat([
            status_frames(self.icd, node, [self.t0 + t_rel], [int(t_rel * 1000)],
                          [round(self.rate_hz)], [self.faults.status_bits(t_rel, node)]),
            ident_frames(self.icd, node, [self.t0 + t_rel + FRAME_TIME_S],
                         self.serials[node])])

    def _aux_frames(self, t_a: float, t_b: float, cond: Conditions) -> FrameBlock:
        blocks = []
        for node in range(self.nodes):
            times = []
            while (due := 0.5 + 0.01 * node + self._status_k[node] * STATUS_PERIOD_S) < t_b:
                times.append(due)
                self._status_k[node] += 1
            if times:
                errs: list[SkinError] = [self.faults.status_bits(x, node) for x in times]
                blocks.append(status_frames(self.icd, node, [self.t0 + x for x in times],
                                            [int(x * 1000) for x in times],
                                            [round(self.rate_hz)] * len(times), errs))
            times = []
            while (due := self._ident_k[node] * IDENT_PERIOD_S
                   + node * self._ident_slot_s) < t_b:
                times.append(due)
                self._ident_k[node] += 1
            if times:
                blocks.append(ident_frames(self.icd, node, [self.t0 + x for x in times],
                                           self.serials[node]))
        times = []
        while (due := self._depth_k * DEPTH_PERIOD_S) < t_b - 1e-9:
            times.append(due)
            self._depth_k += 1
        if times:
            tt = np.asarray(times)
            if len(cond.t):
                p = np.interp(tt, cond.t, cond.pressure_kpa) * 1000.0
                temp = np.interp(tt, cond.t, cond.water_c)
            else:
                p = self.scenario.pressure_kpa(tt)[:, 0] * 1000.0
                temp = self.scenario.water_c(tt)[:, 0]
            p = p + self._depth_rng.normal(0.0, DEPTH_NOISE_PA, len(tt))
            temp = temp + self._depth_rng.normal(0.0, DEPTH_TEMP_NOISE_C, len(tt))
            faults = [self.faults.depth_fault(x) for x in times]
            p = np.where(faults, 0.0, np.maximum(p, 0.0))
            seqs = [(self._depth_seq + i) & 0xFF for i in range(len(times))]
            self._depth_seq = (self._depth_seq + len(times)) & 0xFF
            blocks.append(depth_frames(self.icd, [self.t0 + x for x in times], seqs,
                                       p.tolist(), temp.tolist(), faults))
        return FrameBlock.concat(blocks)

    def _reference(self, wrench: FloatArray, contact_mm: FloatArray) -> FloatArray:
        """The reference F/T sensor: the applied wrench in N and N·m, with its noise.

        The normal force acting at the (jittered) contact point gives the sensor small
        moments about x and y: tx = c_y·fz, ty = −c_x·fz.
        """
        n = wrench.shape[0]
        out = np.empty((n, 6))
        out[:, 0:3] = wrench[:, 0:3]
        out[:, 3] = contact_mm[:, 1] * wrench[:, 2] / 1000.0
        out[:, 4] = -contact_mm[:, 0] * wrench[:, 2] / 1000.0
        out[:, 5] = wrench[:, 3] / 1000.0
        out[:, 0:3] += self._ref_rng.normal(0.0, REFERENCE_FORCE_NOISE_N, (n, 3))
        out[:, 3:6] += self._ref_rng.normal(0.0, REFERENCE_TORQUE_NOISE_NM, (n, 3))
        return out


def chunk_samples(rate_hz: float, seconds: float = 60.0) -> int:
    return max(1, math.ceil(rate_hz * seconds))
