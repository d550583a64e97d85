"""Running a scenario to files: the CAN log, reference.csv, loads.csv, meta.json, faults.json.

``reference.csv`` is the reference F/T sensor at the sample rate, on the CAN log's
clock: columns ``t,fx,fy,fz,tx,ty,tz`` (s, N, N·m) for one finger, ``t,node,…`` for
several. ``loads.csv`` is the ground truth of every commanded load (or grasp), with
its phase times; ``meta.json`` says how the run was made; ``faults.json`` what every
injected fault did.
"""

from __future__ import annotations

import csv
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .engine import Simulation, chunk_samples
from .logs import LogSink

log = logging.getLogger("seaskin.sim")

REFERENCE_COLUMNS = ("t", "fx", "fy", "fz", "tx", "ty", "tz")


def run_to_files(sim: Simulation, out: Path, log_name: str = "taxels.blf",
                 meta: dict[str, Any] | None = None, progress: bool = True,
                 ) -> dict[str, Any]:
    """Simulate the whole scenario into ``out``; returns the run summary (meta.json)."""
    from tqdm import tqdm

    if sim.scenario.duration is None:
        raise ValueError("a file run needs a scenario with a duration")
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    sink = LogSink(out / log_name)
    multi = sim.nodes > 1
    n_chunk = chunk_samples(sim.rate_hz, 60.0)
    total = round(sim.scenario.duration * sim.rate_hz)
    with open(out / "reference.csv", "w", newline="") as ref, \
            tqdm(total=total, unit="sample", desc=f"{sim.scenario.name} → {out}",
                 disable=None if progress else True, file=sys.stderr) as bar:
        cols = REFERENCE_COLUMNS[:1] + (("node",) if multi else ()) + REFERENCE_COLUMNS[1:]
        ref.write(",".join(cols) + "\n")
        fmt = "%.6f," + ("%d," if multi else "") + ",".join(["%.6f"] * 3 + ["%.8f"] * 3)
        while not sim.done:
            chunk = sim.step(n_chunk)
            sink.write(chunk.frames)
            t_bus = sim.t0 + chunk.t
            for node in range(sim.nodes):
                parts = [t_bus[:, None]]
                if multi:
                    parts.append(np.full((len(t_bus), 1), node))
                parts.append(chunk.reference[node])
                np.savetxt(ref, np.hstack(parts), fmt=fmt, delimiter=",")
            bar.update(len(chunk.t))
            if not len(chunk.t):
                break
    sink.close()
    elapsed = time.perf_counter() - started
    _write_loads(out / "loads.csv", sim.scenario.loads, sim.t0)
    summary = {
        "version": __version__, "scenario": sim.scenario.name, "log": log_name,
        "t0": sim.t0, "duration_s": round(sim.scenario.duration, 6), "rate_hz": sim.rate_hz,
        "nodes": sim.nodes, "serials": sim.serials, "skin_file": str(sim.geometry.source
                                                                      or sim.geometry.name),
        "frames": sink.frames, "samples_per_node": sim.samples,
        "scenario_meta": sim.scenario.meta, "elapsed_s": round(elapsed, 3),
        **(meta or {}), **sim.faults.summary()}
    (out / "meta.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    (out / "faults.json").write_text(json.dumps(sim.faults.summary(), indent=2) + "\n")
    log.info("%s: %d frames in %.1f s (%.0f frames/s)", out / log_name, sink.frames,
             elapsed, sink.frames / max(elapsed, 1e-9))
    return summary


def _write_loads(path: Path, rows: list[dict[str, Any]], t0: float) -> None:
    """Ground truth per load; times shifted onto the log's clock."""
    if not rows:
        path.write_text("")
        return
    fields = list(rows[0])
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({k: (v + t0 if k.startswith("t_") else v) for k, v in r.items()})
