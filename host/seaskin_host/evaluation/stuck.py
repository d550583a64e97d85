"""Dead (stuck) taxels on the real path: the ``taxel_stuck`` flag's detection and false alarms.

Each run is a simulated grip run or dive (``seaskin-sim grip`` / ``dive``, tuning seeds)
written to a CAN log, replayed by ``seaskin-gateway replay`` (the demo's config and
models unless ``config`` says otherwise), and scored from the replay's jsonl flags::

    python -m seaskin_host.evaluation.stuck --work DIR [--seeds 1 2 …] [--grasps 10]

* **detection**: one run per wired channel K of node 0 with ``--fault
  stuck:node=0,channel=K,start=S`` (to the end of the run): the share of node 0's
  samples at or after S flagged, the delay from S to the first flag, and any flag
  elsewhere (node 0 before S, the other fingers);
* **false alarms**: clean runs, and runs with each frame fault (drop, duplicate,
  reorder, delay, silence), every sample of every finger counted.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

FLAG = "taxel_stuck"
FRAME_FAULTS = ("drop:p=0.01", "duplicate:p=0.01", "reorder:p=0.01", "delay:p=0.01,ms=5",
                "silence:start=20,duration=0.5,node=0")


@dataclass(frozen=True)
class Flagged:
    """A replay's samples: time, node and whether ``taxel_stuck`` was set."""

    t: npt.NDArray[np.float64]
    node: npt.NDArray[np.int64]
    stuck: npt.NDArray[np.bool_]
    repeats: int = 0  # wired taxels' readings equal to the finger's one before
    pairs: int = 0  # of those compared
    longest: int = 0  # samples of the longest run of one reading on a wired taxel

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class Detection:
    """One stuck-channel run's score (``delay_s`` NaN: never flagged)."""

    label: str
    faulted: int  # node's samples at or after the fault's start
    flagged: int  # of them flagged
    delay_s: float  # start → first flag
    false: int  # flagged samples outside the fault (before it, other fingers)
    samples: int  # every sample of the run
    repeats: int = 0  # clean runs: readings equal to the one before (Flagged's)
    pairs: int = 0
    longest: int = 0

    @property
    def share(self) -> float:
        return self.flagged / self.faulted if self.faulted else math.nan


def _tool(name: str) -> str:
    from seaskin_host.topside.demo import tool

    return tool(name)


def simulate(out: Path, *, scenario: str = "grip", seed: int = 1, faults: Sequence[str] = (),
             fingers: int = 2, grasps: int = 10, extra: Sequence[str] = ()) -> Path:
    """``seaskin-sim <scenario>`` into ``out``; the CAN log's path."""
    argv = [_tool("seaskin-sim"), scenario, "--out", str(out), "--fingers", str(fingers),
            "--grasps", str(grasps), "--seed", str(seed), "--no-progress", *extra]
    for f in faults:
        argv += ["--fault", f]
    subprocess.run(argv, check=True, capture_output=True, timeout=1800)
    return out / "taxels.blf"


def replay(log: Path, work: Path, config: Path | None = None) -> Flagged:
    """``seaskin-gateway replay`` of ``log``; its jsonl read for time, node and the flag
    (then deleted: a grip run's is ~1 kB a sample)."""
    out = work / (log.parent.name + ".jsonl")
    argv = [_tool("seaskin-gateway"), "replay", str(log), "--out", str(out)]
    if config is not None:
        argv += ["--config", str(config)]
    subprocess.run(argv, check=True, capture_output=True, timeout=3600)
    from seaskin_gateway.config_files import load_skin

    wired = list(load_skin().channels)
    t: list[float] = []
    node: list[int] = []
    stuck: list[bool] = []
    raw: list[list[float]] = []
    try:
        with open(out) as f:
            for line in f:
                r = json.loads(line)
                t.append(r["t"])
                node.append(r["node"])
                stuck.append(FLAG in r["flags"])
                raw.append([r["raw_v"][c] for c in wired])
    finally:
        out.unlink(missing_ok=True)
    nodes = np.asarray(node, np.int64)
    v = np.asarray(raw, np.float64).reshape(len(raw), len(wired))
    repeats = pairs = longest = 0
    for nd in np.unique(nodes).tolist():
        same = np.diff(v[nodes == nd], axis=0) == 0
        repeats += int(same.sum())
        pairs += same.size
        for col in same.T:  # the longest run of True, + 1: samples of one reading
            edges = np.diff(np.concatenate([[0], col.astype(np.int8), [0]]))
            runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
            longest = max(longest, int(runs.max()) + 1 if runs.size else 1)
    return Flagged(np.asarray(t), nodes, np.asarray(stuck, bool), repeats, pairs, longest)


def detection(rep: Flagged, node: int, start: float, label: str = "") -> Detection:
    """The fault on ``node`` from ``start`` to the end of the run."""
    inside = (rep.node == node) & (rep.t >= start)
    hit = inside & rep.stuck
    first = rep.t[hit].min() if hit.any() else math.nan
    return Detection(label, int(inside.sum()), int(hit.sum()), float(first - start),
                     int((rep.stuck & ~inside).sum()), len(rep))


def run(work: Path, *, seeds: Sequence[int], channels: Sequence[int], start: float = 5.0,
        grasps: int = 10, clean_runs: int = 2, dive: bool = True, frame_faults: bool = True,
        config: Path | None = None) -> tuple[list[Detection], list[Detection]]:
    """Detection runs (one per channel, seeds in turn) and false-alarm runs (clean grip
    runs, a clean dive, each frame fault; their ``false``: every flagged sample)."""
    det: list[Detection] = []
    for i, ch in enumerate(channels):
        seed = seeds[i % len(seeds)]
        log = simulate(work / f"stuck{ch}", seed=seed, grasps=grasps,
                       faults=[f"stuck:node=0,channel={ch},start={start:g}"])
        det.append(detection(replay(log, work, config), 0, start,
                             f"grip seed {seed}, channel {ch}"))
    clean: list[tuple[str, Path]] = []
    for j in range(clean_runs):
        seed = seeds[(len(channels) + j) % len(seeds)]
        clean.append((f"clean grip seed {seed}", simulate(work / f"clean{j}", seed=seed,
                                                          grasps=grasps)))
    if dive:
        seed = seeds[0]
        clean.append((f"clean dive 100 m seed {seed}",
                      simulate(work / "dive", scenario="dive", seed=seed, grasps=6)))
    if frame_faults:
        for j, fault in enumerate(FRAME_FAULTS):
            seed = seeds[j % len(seeds)]
            clean.append((f"grip seed {seed}, {fault}",
                          simulate(work / f"frame{j}", seed=seed, grasps=grasps,
                                   faults=[fault])))
    false = []
    for label, log in clean:
        rep = replay(log, work, config)
        false.append(Detection(label, 0, 0, math.nan, int(rep.stuck.sum()), len(rep),
                               rep.repeats, rep.pairs, rep.longest))
    return det, false


def format_results(det: Sequence[Detection], false: Sequence[Detection]) -> str:
    rows = [f"{'stuck channel run':<28}{'faulted':>9}{'flagged':>9}{'share':>9}"
            f"{'first flag':>12}{'elsewhere':>11}"]
    for d in det:
        rows.append(f"{d.label:<28}{d.faulted:>9}{d.flagged:>9}{100 * d.share:>8.2f}%"
                    f"{1000 * d.delay_s:>9.1f} ms{d.false:>11}")
    faulted = sum(d.faulted for d in det)
    flagged = sum(d.flagged for d in det)
    rows.append(f"{'all':<28}{faulted:>9}{flagged:>9}"
                f"{100 * flagged / max(1, faulted):>8.2f}%"
                f"{1000 * max((d.delay_s for d in det), default=math.nan):>6.1f} ms max"
                f"{sum(d.false for d in det):>8}")
    rows.append("")
    rows.append(f"{'false-alarm run':<52}{'samples':>9}{'flagged':>9}"
                f"{'repeats':>9}{'longest':>9}")
    for d in false:
        rows.append(f"{d.label:<52}{d.samples:>9}{d.false:>9}{d.repeats:>9}{d.longest:>9}")
    clean = sum(d.samples for d in false) + sum(d.samples - d.faulted for d in det)
    wrong = sum(d.false for d in false) + sum(d.false for d in det)
    rows.append(f"{'all samples outside a fault':<52}{clean:>9}{wrong:>9}")
    pairs = sum(d.pairs for d in false)
    rows.append(f"false-alarm runs' wired taxels: a reading equal to the one before in "
                f"{sum(d.repeats for d in false)} of {pairs} "
                f"({sum(d.repeats for d in false) / max(1, pairs):.2e}); the longest run of "
                f"one reading {max((d.longest for d in false), default=0)} samples")
    return "\n".join(rows)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m seaskin_host.evaluation.stuck",
                                description=__doc__.split("\n\n")[0] if __doc__ else None)
    p.add_argument("--work", help="folder for the runs (default: a temporary one)")
    p.add_argument("--seeds", type=int, nargs="+", default=list(range(1, 8)),
                   help="tuning seeds (1-99), used in turn (default 1..7)")
    p.add_argument("--channels", type=int, nargs="+", default=None,
                   help="node 0's channels to stick (default: every wired one)")
    p.add_argument("--start", type=float, default=5.0, help="the fault's start, s")
    p.add_argument("--grasps", type=int, default=10, help="grasps a grip run")
    p.add_argument("--clean-runs", type=int, default=2, help="clean grip runs")
    p.add_argument("--no-dive", action="store_true", help="no clean 100 m dive")
    p.add_argument("--no-frame-faults", action="store_true")
    p.add_argument("--config", type=Path, help="gateway config (default: the demo's)")
    a = p.parse_args(argv)
    if any(not 1 <= s <= 99 for s in a.seeds):
        p.error("--seeds: tuning seeds are 1..99")
    channels = a.channels
    if channels is None:
        from seaskin_gateway.config_files import load_skin

        channels = list(load_skin().channels)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(a.work) if a.work else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        det, false = run(work, seeds=a.seeds, channels=channels, start=a.start,
                         grasps=a.grasps, clean_runs=a.clean_runs, dive=not a.no_dive,
                         frame_faults=not a.no_frame_faults, config=a.config)
    print(format_results(det, false))
    return 0


if __name__ == "__main__":
    sys.exit(main())
