"""The ``taxel_drift`` flag with the shipped cards on held-out dives (a benchmark, not a test).

    python -m seaskin_host.drift_bench [--models models] [--work build/drift-bench] [DIVE …]

Simulated dives of the demo's skins (``seaskin-sim dive --fingers 3 --serial SK-0001``,
seeds ≥ 100000: the cards' patterns were fitted on tuning seed 61, ``make
model-patterns``), each replayed through the gateway's engine with the demo's config and
the model folder (each skin its own card by the serial it sends), as ``seaskin-gateway
replay`` turns a log. Per finger: samples, samples flagged ``taxel_drift`` and, on a
clean finger, the largest move of a taxel's drift baseline since tare that its card's
patterns leave unexplained (the flag's limit is 20 mV); on a finger whose taxel's zero
walks (the simulator's ``drift`` fault), the share flagged once it has walked 30 mV and
the walk at its first flag. One JSON line a dive, then a table. ``--cross``: instead, each
card's patterns on every skin of the first dive (a card is its own skin's)."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Drift:
    node: int
    channel: int
    start_s: float
    mv_s: float

    def spec(self) -> str:
        return (f"drift:node={self.node},channel={self.channel},start={self.start_s:g},"
                f"mv_s={self.mv_s:g}")


@dataclass(frozen=True)
class Dive:
    name: str
    args: tuple[str, ...]  # seaskin-sim dive options besides --fingers, --serial, --out
    drifts: tuple[Drift, ...] = ()


DIVES = (
    Dive("100m", ("--depth-m", "100", "--seed", "100001")),
    Dive("30m-2ms", ("--depth-m", "30", "--descent-m-s", "2", "--seed", "100002")),
    Dive("100m-25to2C", ("--depth-m", "100", "--surface-c", "25", "--deep-c", "2",
                         "--seed", "100003")),
    Dive("60m-0.5ms-15to8C", ("--depth-m", "60", "--descent-m-s", "0.5", "--surface-c",
                              "15", "--deep-c", "8", "--seed", "100004")),
    Dive("30m-demo", ("--depth-m", "30", "--seed", "100005")),
    Dive("150m-28to3C", ("--depth-m", "150", "--surface-c", "28", "--deep-c", "3",
                         "--seed", "100006")),
    Dive("100m-3ms-10C", ("--depth-m", "100", "--descent-m-s", "3", "--surface-c", "10",
                          "--deep-c", "10", "--seed", "100007")),
    Dive("100m-drift", ("--depth-m", "100", "--seed", "100008"),
         (Drift(0, 2, 30.0, 0.5), Drift(1, 6, 100.0, -1.0))),
    Dive("30m-2ms-drift", ("--depth-m", "30", "--descent-m-s", "2", "--seed", "100009"),
         (Drift(2, 4, 10.0, 0.3),)),
)
WALKED_MV = 30.0
FINGERS = 3


def simulate(dive: Dive, work: Path, serial: str) -> Path:
    from seaskin_sim.cli import main as sim

    out = work / dive.name
    if not (out / "taxels.blf").exists():
        faults = [a for d in dive.drifts for a in ("--fault", d.spec())]
        code = sim(["dive", "--out", str(out), "--fingers", str(FINGERS), "--serial", serial,
                    "--no-progress", *dive.args, *faults])
        if code != 0:
            raise SystemExit(f"seaskin-sim dive {dive.name} failed ({code})")
    return out / "taxels.blf"


def replay(log: Path, models: Path) -> dict[str, np.ndarray]:
    """Each sample's time, node, flags and largest unexplained baseline move (V; NaN
    before its finger's tare or without patterns)."""
    from seaskin_gateway.config_files import demo_config_path, load_gateway_config
    from seaskin_gateway.core.baseline import baseline_inconsistency
    from seaskin_gateway.engine import build_engine
    from seaskin_gateway.logs import CanLog
    from seaskin_gateway.replay import turns

    cfg = load_gateway_config(demo_config_path())
    cfg = replace(cfg, model=replace(cfg.model, folder=models, path=None, generic=None))
    eng = build_engine(cfg)
    pipe = eng.pipeline
    index = {f.cfg.node: k for k, f in enumerate(pipe.fingers)}
    cols: dict[str, list[np.ndarray]] = {"t": [], "node": [], "flags": [], "unexplained": []}

    def before(_depth: object) -> None:
        eng.take_serials()

    for b in turns(CanLog(log), eng.assembler, eng.decoder, pipe, before=before):
        if not len(b):
            continue
        assert pipe.last_baseline is not None
        fi = np.array([index[int(n)] for n in b.node])
        r = np.full(len(b), np.nan)
        tare_after = np.asarray(pipe.baselines.tare_after)
        for k, f in enumerate(pipe.fingers):
            rows = np.flatnonzero((fi == k) & (b.t > tare_after[k]))
            if f.drift is not None and rows.shape[0]:
                d = pipe.last_baseline.drift_v[rows] - pipe.baselines.tare_v[k]
                r[rows] = np.abs(baseline_inconsistency(d, f.drift.patterns)).max(axis=1)
        for key, v in (("t", b.t), ("node", b.node), ("flags", b.flags), ("unexplained", r)):
            cols[key].append(np.asarray(v))
    return {k: np.concatenate(v) for k, v in cols.items()}


def score(dive: Dive, got: dict[str, np.ndarray]) -> dict[str, Any]:
    from seaskin_gateway.core.flags import BIT
    from seaskin_gateway.core.types import Flag

    hit = (got["flags"] & BIT[Flag.TAXEL_DRIFT]) != 0
    out: dict[str, Any] = {"dive": dive.name, "args": " ".join(dive.args)}
    for node in range(FINGERS):
        m = got["node"] == node
        e: dict[str, Any] = {"samples": int(m.sum()), "flagged": int(hit[m].sum())}
        drift = next((d for d in dive.drifts if d.node == node), None)
        if drift is None:
            u = got["unexplained"][m]
            e["max_unexplained_mv"] = (round(float(np.nanmax(u)) * 1e3, 2)
                                       if np.isfinite(u).any() else None)
        else:
            walked = (got["t"][m] - drift.start_s) * abs(drift.mv_s)
            past = walked >= WALKED_MV
            e["walked_30mv"] = int(past.sum())
            e["walked_30mv_flagged_pct"] = (round(100.0 * float(hit[m][past].mean()), 2)
                                            if past.any() else None)
            e["flagged_before_walk"] = int(hit[m][walked < 0].sum())
            first = np.flatnonzero(hit[m] & (walked >= 0))
            e["first_flag_mv"] = round(float(walked[first[0]]), 1) if len(first) else None
        out[f"f{node}"] = e
    return out


def cross(log: Path, models: Path) -> list[dict[str, Any]]:
    """Per skin of ``log`` and card of ``models`` (by the serials the cards name): the
    largest move of the skin's drift baselines since tare that the card's patterns leave
    unexplained, and the share of samples beyond the card's limit."""
    from seaskin_gateway.config_files import demo_config_path, load_gateway_config
    from seaskin_gateway.core.baseline import DriftCheck, baseline_inconsistency
    from seaskin_gateway.model_library import ModelLibrary

    from .evaluation.drift import replay_baselines, since_tare

    cfg = load_gateway_config(demo_config_path())
    checks = {}
    for m in ModelLibrary.scan(models, verify=False).models:
        c = DriftCheck.from_stats(m.card.input_stats, len(m.card.taxels), m.card.name)
        if c is not None:
            checks[m.card.name] = c
    out = []
    for node in range(FINGERS):
        t, v, serial = replay_baselines(log, cfg, node)
        d, i0 = since_tare(t, v, cfg.baseline.tare_s)
        for name, c in checks.items():
            r = np.abs(baseline_inconsistency(d[i0:], c.patterns)).max(axis=1)
            out.append({"skin": serial, "card": name, "max_unexplained_mv":
                        round(float(r.max()) * 1e3, 2), "beyond_limit_pct":
                        round(100.0 * float((r > c.limit_v).mean()), 1)})
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m seaskin_host.drift_bench")
    p.add_argument("dives", nargs="*", help=f"of {', '.join(d.name for d in DIVES)} "
                   "(default all)")
    p.add_argument("--models", type=Path, default=Path("models"))
    p.add_argument("--work", type=Path, default=Path("build/drift-bench"))
    p.add_argument("--serial", default="SK-0001", help="the dives' skins: SERIAL, SERIAL.1, …")
    p.add_argument("--cross", action="store_true",
                   help="each card's patterns on every skin of the first dive instead")
    a = p.parse_args(argv)
    by_name = {d.name: d for d in DIVES}
    unknown = [n for n in a.dives if n not in by_name]
    if unknown:
        p.error(f"unknown dive {', '.join(unknown)}")
    dives = [by_name[n] for n in a.dives] or list(DIVES)
    if a.cross:
        for row in cross(simulate(dives[0], a.work, a.serial), a.models):
            print(json.dumps(row), flush=True)
        return 0
    rows = []
    for dive in dives:
        rows.append(score(dive, replay(simulate(dive, a.work, a.serial), a.models)))
        print(json.dumps(rows[-1]), flush=True)
    clean = [(r, f"f{n}") for r in rows for n in range(FINGERS) if "max_unexplained_mv" in
             r[f"f{n}"]]
    samples = sum(r[f]["samples"] for r, f in clean)
    flagged = sum(r[f]["flagged"] for r, f in clean)
    worst = max((r[f]["max_unexplained_mv"] or 0.0 for r, f in clean), default=0.0)
    print(f"clean fingers: {flagged} of {samples:,} samples flagged taxel_drift, largest "
          f"unexplained move {worst:.2f} mV")
    for r in rows:
        for n in range(FINGERS):
            e = r[f"f{n}"]
            if "walked_30mv" in e:
                share = (f"{e['walked_30mv_flagged_pct']} % of {e['walked_30mv']:,} samples "
                         f"after {WALKED_MV:g} mV walked flagged" if e["walked_30mv"] else
                         f"never {WALKED_MV:g} mV walked")
                print(f"{r['dive']} f{n}: {share}, first flag at {e['first_flag_mv']} mV, "
                      f"{e['flagged_before_walk']} before the walk")
    return 0


if __name__ == "__main__":
    sys.exit(main())
