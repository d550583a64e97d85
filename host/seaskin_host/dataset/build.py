"""A calibration dataset from a testbed's taxel CAN log and its reference F/T log.

    taxel log ──read_samples (gateway)──► counts ──FeatureMap──► taxel volts ┐
    reference.csv ──interpolated onto the taxel sample times────────────────┤
                                                                             ▼
            find_loads (phases) → per load: baseline mean, hold, equilibrated part
                                 → Ṽ = V − V₀ (eq. 4.11) at ``per_load`` hold samples

The arithmetic is in :func:`assemble_dataset` (no I/O); :func:`build_dataset` reads
the files. Every load found is either kept or listed as dropped with its reason.
"""

from __future__ import annotations

import csv
import json
import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.errors import DataError
from seaskin_gateway.core.features import FeatureMap, feature_map, subtract_baseline

from .phases import PhaseConfig, equilibrated, find_loads, noise_sigma, remedy
from .store import Dataset

log = logging.getLogger(__name__)

REFERENCE_COLUMNS = ("t", "fx", "fy", "fz", "tx", "ty", "tz")
WRENCH_COLUMNS = ("fx", "fy", "fz", "tz")


@dataclass(frozen=True)
class Reference:
    t: npt.NDArray[np.float64]
    wrench: npt.NDArray[np.float64]  # (M, 4): fx, fy, fz, tz
    source: str = ""


@dataclass(frozen=True)
class TaxelSeries:
    """One node's samples: time, taxel volts in skin order, saturation per taxel."""

    t: npt.NDArray[np.float64]
    taxel_v: npt.NDArray[np.float64]
    saturated: npt.NDArray[np.bool_]
    source: str = ""
    # the gateway's own running baseline (depth-aware), when asked for: Ṽ and unsettled
    gateway_v: npt.NDArray[np.float64] | None = None
    gateway_unsettled: npt.NDArray[np.bool_] | None = None


BASELINES = ("trial", "gateway")


@dataclass(frozen=True)
class BuildConfig:
    per_load: int = 40  # equilibrated hold samples kept per load (§4.5.4.2)
    phases: PhaseConfig = field(default_factory=PhaseConfig)
    # "trial": each load's own unloaded mean (eq. 4.11, the dissertation's way);
    # "gateway": the gateway's running, depth-aware baseline, as deployed
    baseline: str = "trial"


def read_reference(path: str | Path) -> Reference:
    """``reference.csv`` (columns t,fx,fy,fz,tx,ty,tz; s, N, N·m); errors name the file."""
    p = Path(path)
    try:
        with open(p, newline="", encoding="utf-8") as f:
            header = next(csv.reader(f), None)
    except FileNotFoundError:
        raise DataError(f"{p}: reference file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{p}: cannot read: {exc}") from None
    if not header:
        raise DataError(f"{p}: empty file; expected a header {','.join(REFERENCE_COLUMNS)}")
    names = [h.strip() for h in header]
    missing = [c for c in ("t", *WRENCH_COLUMNS) if c not in names]
    if missing:
        raise DataError(f"{p}: missing column(s) {', '.join(missing)} (has {', '.join(names)}; "
                        f"expected {','.join(REFERENCE_COLUMNS)})")
    cols = [names.index(c) for c in ("t", *WRENCH_COLUMNS)]
    try:
        data = np.loadtxt(p, delimiter=",", skiprows=1, usecols=cols, ndmin=2)
    except ValueError as exc:
        raise DataError(f"{p}: not numeric: {exc}") from None
    if len(data) < 2:
        raise DataError(f"{p}: fewer than two reference rows")
    if not np.isfinite(data).all():
        bad = int(np.flatnonzero(~np.isfinite(data).all(axis=1))[0]) + 2
        raise DataError(f"{p}: line {bad}: non-finite value")
    if (np.diff(data[:, 0]) <= 0).any():
        bad = int(np.flatnonzero(np.diff(data[:, 0]) <= 0)[0]) + 3
        raise DataError(f"{p}: line {bad}: time does not increase")
    return Reference(data[:, 0].copy(), data[:, 1:].copy(), str(p))


def gateway_baseline(t: npt.NDArray[np.float64], taxel_v: npt.NDArray[np.float64],
                     depth: Any) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Ṽ as the gateway computes it live: its Baseline (auto-tare, drift tracking frozen
    in contact, per-pressure bins, transients after pressure steps) fed by its
    DepthTracker with the log's DEPTH frames."""
    from seaskin_gateway.core.baseline import Baseline
    from seaskin_gateway.core.depth import DepthTracker
    from seaskin_gateway.core.types import DepthReading

    tracker = DepthTracker()
    for i in range(len(depth)):
        tracker.push(DepthReading(int(depth.seq[i]), int(depth.pressure_pa[i]),
                                  float(depth.temperature_c[i]), bool(depth.sensor_fault[i]),
                                  float(depth.t[i])))
    at = tracker.at(t)
    out = Baseline(taxel_v.shape[1]).update(t, taxel_v, at.pressure_pa, at.transient)
    return out.taxel_v, out.unsettled


def read_taxels(path: str | Path, fm: FeatureMap, node: int | None = None,
                with_gateway_baseline: bool = False) -> tuple[TaxelSeries, dict[str, Any]]:
    """One node's samples from a CAN log via the gateway's reader; plus log facts."""
    from seaskin_gateway.logs import read_samples

    logs = read_samples(path)
    nodes = sorted(set(logs.samples.node.tolist()))
    if not nodes:
        raise DataError(f"{path}: no complete taxel samples in this log")
    if node is None:
        if len(nodes) > 1:
            raise DataError(f"{path}: samples from nodes {nodes}; choose one with --node")
        node = nodes[0]
    elif node not in nodes:
        raise DataError(f"{path}: no samples from node {node} (nodes here: {nodes})")
    s = logs.samples.for_node(node)
    order = np.argsort(s.t, kind="stable")
    counts, t, sat = s.counts[order], s.t[order], s.saturated[order]
    taxel_v = fm.taxel_volts(fm.volts(counts))
    facts: dict[str, Any] = {"node": node, "assembly": logs.counters.as_dict()}
    if logs.serials.get(node):
        facts["serial"] = logs.serials[node]  # the skin's SKIN_ID serial
    if len(logs.depth):
        facts["depth"] = {"pressure_kpa": round(float(np.median(logs.depth.pressure_pa)) / 1e3, 2),
                          "temperature_c": round(float(np.median(logs.depth.temperature_c)), 2)}
    gv, unsettled = (gateway_baseline(t, taxel_v, logs.depth) if with_gateway_baseline
                     else (None, None))
    return TaxelSeries(t, taxel_v, sat[:, list(fm.geometry.channels)], str(path), gv,
                       unsettled), facts


def _overlap(taxels: TaxelSeries, ref: Reference) -> tuple[float, float]:
    lo = max(float(taxels.t[0]), float(ref.t[0]))
    hi = min(float(taxels.t[-1]), float(ref.t[-1]))
    if hi - lo <= 0:
        raise DataError(
            f"the taxel log ({taxels.source}: {taxels.t[0]:.3f}–{taxels.t[-1]:.3f} s) and the "
            f"reference ({ref.source}: {ref.t[0]:.3f}–{ref.t[-1]:.3f} s) do not overlap in "
            "time; both must be on the CAN log's clock (are they from the same run?)")
    return lo, hi


def sample_rate(t: npt.NDArray[np.float64]) -> float:
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        raise DataError("taxel samples have no positive time step")
    return 1.0 / dt


def _pick(start: int, stop: int, n: int) -> npt.NDArray[np.intp]:
    return np.round(np.linspace(start, stop - 1, n)).astype(np.intp)


def assemble_dataset(taxels: TaxelSeries, ref: Reference, taxel_names: tuple[str, ...],
                     cfg: BuildConfig = BuildConfig()) -> tuple[Dataset, dict[str, Any]]:
    """The pure part: sync, phases, per-load baseline subtraction, hold samples."""
    if cfg.per_load < 1:
        raise DataError(f"samples per load must be at least 1, not {cfg.per_load}")
    if cfg.baseline not in BASELINES:
        raise DataError(f"baseline {cfg.baseline!r}: choose one of {', '.join(BASELINES)}")
    lo, hi = _overlap(taxels, ref)
    inside = (taxels.t >= lo) & (taxels.t <= hi)
    t, v, sat = taxels.t[inside], taxels.taxel_v[inside], taxels.saturated[inside]
    gateway = cfg.baseline == "gateway"
    if gateway and (taxels.gateway_v is None or taxels.gateway_unsettled is None):
        raise DataError("the gateway baseline was asked for but not computed")
    gv = taxels.gateway_v[inside] if taxels.gateway_v is not None else None
    unsettled = (taxels.gateway_unsettled[inside] if taxels.gateway_unsettled is not None
                 else None)
    if len(t) < 10:
        raise DataError("the taxel log and the reference overlap by fewer than 10 samples")
    rate = sample_rate(t)
    w = np.column_stack([np.interp(t, ref.t, ref.wrench[:, i]) for i in range(4)])
    loads, rejected = find_loads(w, rate, cfg.phases)
    dropped: list[dict[str, Any]] = [{"t": round(float(t[a]), 3), "reason": why}
                                     for a, why in rejected]
    gap_limit = 3.0 / rate  # a hold with a gap of 3 sample periods lost samples
    rows_v, rows_w, rows_trial, rows_t = [], [], [], []
    settle_s: list[float] = []
    for ph in loads:
        h0, h1 = ph.hold
        base = v[ph.baseline[0]:ph.baseline[1]]
        v0 = base.mean(axis=0)
        noise = noise_sigma(base)
        why = None
        if sat[ph.baseline[0]:h1].any():
            hit = np.asarray(sat[ph.baseline[0]:h1].any(axis=0)).tolist()
            names = [n for n, s in zip(taxel_names, hit, strict=True) if s]
            why = f"taxel(s) {', '.join(names)} saturated"
        elif np.diff(t[h0:h1]).max(initial=0.0) > gap_limit:
            why = "samples missing in the hold (gap in the taxel log)"
        else:
            stop = h1 - round(cfg.phases.hold_guard_s * rate)
            settled = equilibrated(v[h0:stop], v0, noise, rate, cfg.phases)
            if settled is None or stop - (h0 + settled) < cfg.per_load:
                why = (f"taxels never settle during the {(h1 - h0) / rate:.2f} s hold "
                       f"(rate of change above {cfg.phases.settle_rate:.0%}/s of the "
                       "response)")
            elif gateway and unsettled is not None and unsettled[h0:h1].any():
                why = "the gateway's baseline is not settled (pressure transient)"
            else:
                idx = _pick(h0 + settled, stop, cfg.per_load)
                rows_v.append(gv[idx] if gateway and gv is not None
                              else subtract_baseline(v[idx], v0))
                rows_w.append(w[idx])
                rows_trial.append(np.full(len(idx), ph.load, np.int64))
                rows_t.append(t[idx])
                settle_s.append(settled / rate)
        if why is not None:
            dropped.append({"load": ph.load, "t": round(float(t[h0]), 3), "reason": why})
    if not rows_v:
        reasons = Counter(d["reason"].split(" (")[0] for d in dropped)
        detail = "; ".join(f"{n}× {r}" for r, n in reasons.most_common(3)) or \
            "no loads found in the reference"
        fix = remedy(reasons.most_common(1)[0][0] if reasons else detail)
        raise DataError(f"no load gave equilibrated samples ({len(loads) + len(rejected)} "
                        f"found: {detail})" + (f"; to keep them, {fix}" if fix else ""))
    summary: dict[str, Any] = {
        "loads_found": len(loads) + len(rejected),
        "loads_kept": len(rows_v),
        "loads_dropped": len(dropped),
        "dropped_reasons": dict(Counter(d["reason"].split(" (")[0] for d in dropped)),
        "dropped": dropped,
        "per_load": cfg.per_load,
        "sample_rate_hz": round(rate, 3),
        "overlap_s": [round(lo, 3), round(hi, 3)],
        "settle_after_hold_start_s": {"median": round(float(np.median(settle_s)), 3),
                                      "max": round(float(np.max(settle_s)), 3)},
        "baseline": ("the gateway's running depth-aware baseline (as deployed)" if gateway
                     else "per load: mean of the unloaded samples before its ramp (eq. 4.11)"),
    }
    ds = Dataset(np.concatenate(rows_v), np.concatenate(rows_w), np.concatenate(rows_trial),
                 np.concatenate(rows_t), taxel_names, summary)
    return ds, summary


def _sidecar(folder: Path) -> dict[str, Any]:
    meta = folder / "meta.json"
    if not meta.exists():
        return {}
    try:
        data = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        log.warning("%s: ignored (%s)", meta, exc)
        return {}
    return data if isinstance(data, dict) else {}


def _meta_serial(meta: dict[str, Any], node: int) -> str | None:
    """The skin serial a simulator's meta.json gives for ``node`` (for logs without SKIN_ID)."""
    serials = meta.get("serials")
    if isinstance(serials, list) and 0 <= node < len(serials) and isinstance(serials[node], str):
        return serials[node]
    return None


@dataclass(frozen=True)
class Built:
    dataset: Dataset
    taxels: TaxelSeries  # what it was built from, for plots
    reference: Reference


def build_dataset(taxel_log: str | Path, reference: str | Path, cfg: BuildConfig = BuildConfig(),
                  skin: str | Path | None = None, node: int | None = None) -> Built:
    """Read both logs and assemble the dataset; its summary records sources and counts."""
    fm = feature_map(load_skin(skin))
    ref = read_reference(reference)
    taxels, facts = read_taxels(taxel_log, fm, node, cfg.baseline == "gateway")
    ds, summary = assemble_dataset(taxels, ref, fm.geometry.taxel_names, cfg)
    meta = _sidecar(Path(taxel_log).parent)
    conditions = dict(facts.get("depth", {}))
    for key in ("pressure_kpa", "temperature_c", "serial", "seed", "loads", "load_scale",
                "design", "designed_loads"):
        if key in meta:
            conditions.setdefault(key, meta[key])
    if isinstance(meta.get("loads"), int) and meta["loads"] != summary["loads_found"]:
        log.warning("%s: meta.json says %d loads, the reference shows %d (loads too small to "
                    "see in the reference are not counted)", taxel_log, meta["loads"],
                    summary["loads_found"])
    serial = facts.get("serial") or _meta_serial(meta, facts["node"])
    source = {"taxels": str(taxel_log), "reference": str(reference), "node": facts["node"],
              "skin": fm.geometry.name, **({"serial": serial} if serial else {})}
    summary = {**summary, "source": source,
               "conditions": conditions, "assembly": facts["assembly"]}
    return Built(Dataset(ds.taxel_v, ds.wrench, ds.trial, ds.t, ds.taxel_names, summary),
                 taxels, ref)
