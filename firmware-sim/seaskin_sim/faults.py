"""Named, seeded fault injection for every scenario and replay.

A fault is ``NAME[:key=value,...]`` (``--fault``, repeatable). Times (``start``,
``duration``) are seconds from the start of the run; a fault without them lasts the
whole run. ``node`` limits a fault to one skin node. Each fault draws from its own
generator seeded by (``--fault-seed``, its position), so a run reproduces exactly,
and counts what it did (:meth:`FaultSet.summary`), so tests can compare exactly.

========== =========================================================== ==============
name       what it does                                                keys
========== =========================================================== ==============
drop       removes frames                                              p | every, id
duplicate  sends a frame twice                                         p | every, id
reorder    swaps a frame with the next one                             p | every, id
delay      delivers a frame ``ms`` late (after later frames)           p | every, ms
wrong-dlc  truncates a frame's payload to ``dlc`` bytes                p | every, dlc
unknown-id injects frames with an id the DBC doesn't know              rate, id
silence    no frames at all (of ``node`` only, if given)               node
stuck      a channel repeats its first value in the window             node, channel
saturate   a channel pinned at ADC full scale (sat bit set)            node, channel,
                                                                       sign
drift      a channel's zero walks: ``mv_s`` mV/s of its volts from         node, channel,
           ``start`` (a taxel whose zero creeps), held after the window    mv_s
adc-fault  SKIN_STATUS ADC-fault bit set                               node
brown-out  SKIN_STATUS brown-out bit set                               node
depth-fault DEPTH sensor-fault bit set, pressure reads 0               —
overload   a physical load beyond the skin's range, added to the       fx, fy, fz (N),
           scenario's (ramped over ``ramp`` s)                         tz (N·m), ramp
========== =========================================================== ==============

Frame faults (drop … silence) apply to TAXEL frames unless ``id`` says otherwise
(``id=all`` for every frame, or one id such as ``id=0x300``).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import SeaskinError
from seaskin_gateway.core.icd import Icd
from seaskin_gateway.core.types import SkinError

from .mcu.frames import FrameBlock

FRAME_FAULTS = ("drop", "duplicate", "reorder", "delay", "wrong-dlc", "unknown-id", "silence")
CHANNEL_FAULTS = ("stuck", "saturate", "drift")
STATUS_FAULTS = ("adc-fault", "brown-out", "depth-fault")
PHYSICAL_FAULTS = ("overload",)
ALL_FAULTS = FRAME_FAULTS + CHANNEL_FAULTS + STATUS_FAULTS + PHYSICAL_FAULTS

_KEYS: dict[str, set[str]] = {
    "drop": {"p", "every", "id"}, "duplicate": {"p", "every", "id"},
    "reorder": {"p", "every", "id"}, "delay": {"p", "every", "id", "ms"},
    "wrong-dlc": {"p", "every", "id", "dlc"}, "unknown-id": {"rate", "id"},
    "silence": {"id"}, "stuck": {"channel"}, "saturate": {"channel", "sign"},
    "drift": {"channel", "mv_s"},
    "adc-fault": set(), "brown-out": set(), "depth-fault": set(),
    "overload": {"fx", "fy", "fz", "tz", "ramp"},
}
_COMMON = {"start", "duration", "node"}
UNKNOWN_ID_DEFAULT = 0x7A5


class FaultError(SeaskinError):
    """A --fault spec that cannot be used."""


@dataclass
class Fault:
    """One parsed fault with its generator and counters."""

    name: str
    params: dict[str, float | str]
    index: int
    seed: int
    counts: Counter[str] = field(default_factory=Counter)
    rng: np.random.Generator = field(init=False)
    _carry: float = 0.0  # unknown-id: fractional frames owed
    _covered: float = 0.0  # unknown-id: run time already injected into
    _stuck: dict[int, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([self.seed, self.index])

    @property
    def start(self) -> float:
        return float(self.params.get("start", 0.0))

    @property
    def end(self) -> float:
        d = float(self.params.get("duration", math.inf))
        return self.start + d

    @property
    def node(self) -> int | None:
        n = self.params.get("node")
        return None if n is None else int(n)

    def active(self, t: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        return (t >= self.start) & (t < self.end)

    def spec(self) -> str:
        if not self.params:
            return self.name
        return self.name + ":" + ",".join(f"{k}={v}" for k, v in self.params.items())


def parse_fault(text: str, index: int, seed: int) -> Fault:
    """``NAME[:key=value,...]`` → :class:`Fault` (a clear error for a bad spec)."""
    name, _, rest = text.strip().partition(":")
    name = name.strip().lower().replace("_", "-")
    if name not in ALL_FAULTS:
        raise FaultError(f"--fault {text!r}: unknown fault {name!r}; known: "
                         f"{', '.join(ALL_FAULTS)}")
    params: dict[str, float | str] = {}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq:
            raise FaultError(f"--fault {text!r}: {item!r} is not key=value")
        if key not in _KEYS[name] | _COMMON:
            raise FaultError(f"--fault {text!r}: {name} takes no {key!r} (it takes "
                             f"{', '.join(sorted(_KEYS[name] | _COMMON))})")
        if key == "id":
            params[key] = value.strip().lower()
            if value.strip().lower() != "all":
                try:
                    int(value, 0)
                except ValueError:
                    raise FaultError(f"--fault {text!r}: id must be 'all' or an integer"
                                     ) from None
            continue
        try:
            params[key] = float(value)
        except ValueError:
            raise FaultError(f"--fault {text!r}: {key}={value!r} is not a number") from None
    p = params.get("p")
    if p is not None and not 0.0 <= float(p) <= 1.0:
        raise FaultError(f"--fault {text!r}: p must be in [0, 1]")
    if float(params.get("duration", 1.0)) < 0 or float(params.get("start", 0.0)) < 0:
        raise FaultError(f"--fault {text!r}: start and duration must be >= 0")
    if name in CHANNEL_FAULTS and "channel" not in params:
        raise FaultError(f"--fault {text!r}: {name} needs channel=0..7")
    if name in FRAME_FAULTS[:5] and "p" not in params and "every" not in params:
        params["p"] = 0.01
    return Fault(name, params, index, seed)


class FaultSet:
    """All faults of a run, applied at each stage of the pipeline."""

    def __init__(self, specs: list[str] | tuple[str, ...], seed: int = 0,
                 icd: Icd | None = None) -> None:
        self.seed = int(seed)
        self.faults = [parse_fault(s, i, self.seed) for i, s in enumerate(specs)]
        self.icd = icd
        self._pending = FrameBlock.empty()  # delayed frames not yet due
        self._frame_index: dict[int, int] = {}  # per fault: frames seen (for every=N)

    def __bool__(self) -> bool:
        return bool(self.faults)

    def of(self, *names: str) -> list[Fault]:
        return [f for f in self.faults if f.name in names]

    # -- physics ----------------------------------------------------------------
    def apply_load(self, t: npt.NDArray[np.float64], node: int,
                   wrench: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Overloads add their wrench (N, N, N, N·mm) with smooth ramps."""
        out = wrench
        for f in self.of("overload"):
            if f.node is not None and f.node != node:
                continue
            ramp = max(float(f.params.get("ramp", 0.1)), 1e-3)
            up = np.clip((t - f.start) / ramp, 0.0, 1.0)
            down = np.clip((f.end - t) / ramp, 0.0, 1.0)
            env = np.minimum(up, down)
            env = env * env * (3.0 - 2.0 * env)
            if not np.any(env > 0):
                continue
            add = np.array([float(f.params.get("fx", 0.0)), float(f.params.get("fy", 0.0)),
                            float(f.params.get("fz", 0.0)),
                            float(f.params.get("tz", 0.0)) * 1000.0])
            out = out + env[:, None] * add[None, :]
            f.counts["samples"] += int(np.count_nonzero(env >= 1.0))
        return out

    def apply_channels(self, t: npt.NDArray[np.float64], node: int,
                       counts: npt.NDArray[np.int32], sat: npt.NDArray[np.bool_],
                       full_scale: int, volts_per_count: float) -> None:
        """Stuck, saturated and drifting channels, in place on counts (T, 8) and sat (T,
        8); ``volts_per_count`` (the DBC's scale) turns a drift's mV/s into counts."""
        for f in self.of(*CHANNEL_FAULTS):
            if f.node is not None and f.node != node:
                continue
            ch = int(f.params["channel"])
            if f.name == "drift":  # from its start on; after its end the offset stays
                since = np.minimum(t, f.end) - f.start
                mask = since > 0
                if not mask.any():
                    continue
                step = float(f.params.get("mv_s", 1.0)) * 1e-3 / volts_per_count
                moved = counts[mask, ch].astype(np.int64) + np.round(since[mask] * step
                                                                     ).astype(np.int64)
                counts[mask, ch] = np.clip(moved, -full_scale - 1, full_scale)
                sat[mask, ch] |= (moved >= full_scale) | (moved <= -full_scale - 1)
                f.counts["samples"] += int(mask.sum())
                continue
            mask = f.active(t)
            if not mask.any():
                continue
            if f.name == "stuck":
                if node not in f._stuck:
                    f._stuck[node] = int(counts[np.argmax(mask), ch])
                counts[mask, ch] = f._stuck[node]
                sat[mask, ch] = abs(f._stuck[node]) >= full_scale
            else:
                sign = 1 if float(f.params.get("sign", 1.0)) >= 0 else -1
                counts[mask, ch] = full_scale if sign > 0 else -full_scale - 1
                sat[mask, ch] = True
            f.counts["samples"] += int(mask.sum())

    # -- status -----------------------------------------------------------------
    def status_bits(self, t: float, node: int) -> SkinError:
        bits = SkinError.NONE
        for f in self.of("adc-fault", "brown-out"):
            if (f.node is None or f.node == node) and f.start <= t < f.end:
                bits |= SkinError.ADC_FAULT if f.name == "adc-fault" else SkinError.BROWN_OUT
                f.counts["status_frames"] += 1
        return bits

    def depth_fault(self, t: float) -> bool:
        hit = False
        for f in self.of("depth-fault"):
            if f.start <= t < f.end:
                f.counts["depth_frames"] += 1
                hit = True
        return hit

    # -- frames -----------------------------------------------------------------
    def _targets(self, f: Fault, block: FrameBlock, t_rel: npt.NDArray[np.float64],
                 ) -> npt.NDArray[np.bool_]:
        mask = f.active(t_rel)
        ident = f.params.get("id")
        icd = self.icd
        if ident is None and f.name == "silence":
            ident = "all"  # bus silence: nothing at all (of the node, if given)
        if ident == "all":
            pass
        elif ident is not None:
            mask &= block.ids == int(str(ident), 0)
        elif icd is not None:
            mask &= np.isin(block.ids, np.fromiter(icd.taxel, np.int64))
        if f.node is not None and icd is not None:
            node_ids = [fid for fid, (n, _) in icd.taxel.items() if n == f.node]
            node_ids += [fid for fid, n in icd.status.items() if n == f.node]
            node_ids += [fid for fid, n in icd.ident.items() if n == f.node]
            mask &= np.isin(block.ids, np.asarray(node_ids, np.int64))
        return mask

    def _pick(self, f: Fault, candidates: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
        """Which candidate frames this fault hits: every N-th, or with probability p."""
        n = int(candidates.sum())
        hit = np.zeros_like(candidates)
        if n == 0:
            return hit
        if "every" in f.params:
            every = max(1, int(float(f.params["every"])))
            seen = self._frame_index.get(f.index, 0)
            k = np.arange(seen + 1, seen + n + 1)
            self._frame_index[f.index] = seen + n
            hit[np.flatnonzero(candidates)] = (k % every) == 0
        else:
            hit[np.flatnonzero(candidates)] = f.rng.random(n) < float(f.params["p"])
        return hit

    def apply_frames(self, block: FrameBlock, t0: float, until: float | None = None,
                     end: float | None = None) -> FrameBlock:
        """Frame faults on a sorted block; ``t0`` is the run's start on the bus clock.

        Delayed frames due after ``until`` (bus clock) are held for the next call;
        ``until=None`` flushes them (the end of a run). ``end`` is the bus time this
        block covers up to (default ``until``, else its last frame): injected frames
        fill the time up to it.
        """
        if not self.faults:
            return block
        t_rel = block.ts - t0
        for f in self.of("silence", "drop"):
            hit = self._targets(f, block, t_rel)
            if f.name == "drop":
                hit = self._pick(f, hit)
            if hit.any():
                f.counts["dropped" if f.name == "drop" else "silenced"] += int(hit.sum())
                keep = ~hit
                block, t_rel = block.take(keep), t_rel[keep]
        for f in self.of("wrong-dlc"):
            hit = self._pick(f, self._targets(f, block, t_rel))
            if hit.any():
                dlc = block.dlc.copy()
                dlc[hit] = np.minimum(dlc[hit], int(float(f.params.get("dlc", 7))))
                block = FrameBlock(block.ts, block.ids, block.data, dlc)
                f.counts["wrong_dlc"] += int(hit.sum())
        for f in self.of("duplicate"):
            hit = self._pick(f, self._targets(f, block, t_rel))
            if hit.any():
                rep = np.where(hit, 2, 1)
                idx = np.repeat(np.arange(len(block)), rep)
                block, t_rel = block.take(idx), t_rel[idx]
                f.counts["duplicated"] += int(hit.sum())
        for f in self.of("reorder"):
            hit = self._pick(f, self._targets(f, block, t_rel))
            hit[-1:] = False
            hits = np.flatnonzero(hit)
            # no overlapping swaps: skip a hit right after a swapped one
            if hits.size:
                keep = np.ones(hits.size, bool)
                for j in range(1, hits.size):
                    if keep[j - 1] and hits[j] == hits[j - 1] + 1:
                        keep[j] = False
                hits = hits[keep]
                order = np.arange(len(block))
                order[hits], order[hits + 1] = hits + 1, hits
                moved = block.take(order)
                block = FrameBlock(block.ts, moved.ids, moved.data, moved.dlc)
                f.counts["reordered"] += int(hits.size)
        for f in self.of("delay"):
            hit = self._pick(f, self._targets(f, block, t_rel))
            if hit.any():
                ts = block.ts.copy()
                ts[hit] += float(f.params.get("ms", 5.0)) / 1000.0
                block = FrameBlock(ts, block.ids, block.data, block.dlc)
                f.counts["delayed"] += int(hit.sum())
        for f in self.of("unknown-id"):
            upto = end if end is not None else until if until is not None else (
                float(block.ts[-1]) if len(block) else t0)
            block = self._inject_unknown(f, block, t0, upto - t0)
        block = FrameBlock.concat([self._pending, block]).sorted()
        if until is None:
            self._pending = FrameBlock.empty()
            return block
        ready, self._pending = block.split_at(until)
        return ready

    def _inject_unknown(self, f: Fault, block: FrameBlock, t0: float, upto: float,
                        ) -> FrameBlock:
        """``rate`` frames/s of an unknown id over run time [covered, upto)."""
        rate = float(f.params.get("rate", 10.0))
        lo, hi = max(f._covered, f.start), min(upto, f.end)
        f._covered = max(f._covered, upto)
        if hi <= lo or rate <= 0:
            return block
        owed = f._carry + (hi - lo) * rate
        n = int(owed + 1e-9)
        f._carry = owed - n
        if n == 0:
            return block
        ident = f.params.get("id")
        fid = UNKNOWN_ID_DEFAULT if ident in (None, "all") else int(str(ident), 0)
        ts = t0 + np.sort(f.rng.uniform(lo, hi, n))
        data = f.rng.integers(0, 256, (n, 8), dtype=np.uint8)
        extra = FrameBlock(ts, np.full(n, fid, np.int64), data, np.full(n, 8, np.uint8))
        f.counts["injected"] += n
        return FrameBlock.concat([block, extra])

    # -- reporting --------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        return {"fault_seed": self.seed,
                "faults": [{"name": f.name, "spec": f.spec(), "params": f.params,
                            "index": f.index, "counts": dict(f.counts)}
                           for f in self.faults]}
