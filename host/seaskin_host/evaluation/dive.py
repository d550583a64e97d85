"""The dive accuracy benchmark: a simulated dive with its reference, through the
gateway's own offline replay, scored against the reference wrench.

    seaskin-sim dive --out DIR --fingers 3 …      (taxels.blf, reference.csv, meta.json)
    seaskin-host evaluate --dive DIR --models MODELS

Each finger gets the model the gateway's model library holds for its skin's serial
(from ``meta.json``), or the folder named after the serial, or one model for every
finger. The replay is
:func:`seaskin_gateway.replay.replay_log`, once per finger with that finger alone in the
config and its model (fingers are independent in the pipeline, so this is what a
gateway with a model per finger computes). Definitions:

* **grasp** samples: reference fz > 2 N; errors are the raw estimate − reference;
* **loaded** (contact truth): |F| of the reference > 0.3 N; the gateway's ``contact``
  flag is scored against it (precision, recall, F1);
* **release delay**: from each unloading (reference |F| falls to ≤ 0.3 N and stays so
  for 1 s) to the gateway's contact turning off; a **lock-up** is contact on for more
  than 1 s with the reference unloaded all that time;
* **free** samples: reference unloaded for at least 1 s before and after; the
  unloaded **drift** is the filtered estimate's largest |value| there (the reference
  is zero), during the descent and ascent too;
* **tare available**: the share of free samples with contact off (the gateway refuses
  a tare in contact);
* **OOD**: the share of grasp samples flagged ``out_of_distribution``, and of the
  *ordinary* grasp samples: those whose reference is inside the loads the model was
  calibrated on (the card's ``training.load_ranges``; a grasp harder than the testbed
  went is rightly out of distribution). With a contact model on the card and a
  reference that has tx and ty, the ordinary samples are also split by where the
  reference says the contact was (c = (−ty, tx) / fz: the simulated F/T sensor sees the
  normal force at the contact centre), r = |c| against the card's ``contact.limit_mm``
  L (:data:`OFFSET_BINS`): **inside** (r < L − :data:`NEAR_LIMIT_MM`: a flag there is
  the detector's error), **near** (L − that ≤ r < L: the contact estimate's own error,
  0.3–0.5 mm rms, decides), **past** the limit (L ≤ r < :data:`NOVEL_OFFSET_MM`: flagged
  by the operating point's choice, not a novelty of the issue's) and **novel** (r ≥
  3 mm, issue 14's "contact centre ≥ 3 mm off": to be flagged). With the dive's 1 mm
  (1 σ) regrasp jitter 13.5 % of the grasps land past a 2 mm limit, so the issue's
  ≤ 2 % on all ordinary grasps cannot be met by a detector that flags past the limit;
  the target stays on all ordinary ones and the split says what the figure is made of.
"""

from __future__ import annotations

import csv
import json
import math
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import DataError, ModelError
from seaskin_gateway.core.modelcard import OUTPUT_AXES
from seaskin_gateway.modelfiles import load_card

from ..dataset.phases import runs

FloatArray = npt.NDArray[np.float64]
LOADED_N = 0.3
GRASP_FZ_N = 2.0
QUIET_S = 1.0
AXIS_SCALE = {"fx": 1.0, "fy": 1.0, "fz": 1.0, "tz": 1000.0}  # τz reported in N·mm
AXIS_UNIT = {"fx": "N", "fy": "N", "fz": "N", "tz": "N·mm"}


@dataclass(frozen=True)
class Replayed:
    """One finger's gateway output, as the replay wrote it."""

    t: FloatArray
    wrench: FloatArray  # [N, 4] raw
    filtered: FloatArray
    contact: npt.NDArray[np.bool_]
    ood: npt.NDArray[np.bool_]
    depth_pa: FloatArray


@dataclass(frozen=True)
class OffsetBin:
    """The ordinary grasp samples whose reference contact offset is in [lo_mm, hi_mm)."""

    name: str
    lo_mm: float
    hi_mm: float
    flagged: float  # share of the bin's samples flagged out_of_distribution (NaN: none)
    share: float  # the bin's share of the ordinary samples with a known contact
    grasps: int  # grasps (runs of grasp samples) whose median offset is in the bin


@dataclass(frozen=True)
class FingerResult:
    finger: str
    node: int
    serial: str
    model: str
    testbed_rmse: dict[str, float]  # the model card's held-out RMSE per axis
    grasp: dict[str, dict[str, float]]  # axis → mean, std, rmse, r2
    contact: dict[str, float]  # precision, recall, f1, release_median_s, release_max_s, …
    drift: dict[str, float]  # axis → max |filtered| in free time
    ood_grasp: float
    ood_ordinary: float  # grasp samples inside the model's calibrated load ranges
    ood_all: float
    tare_available: float
    samples: int
    checks: list[tuple[str, str, bool]] = field(default_factory=list)  # (what, figures, ok)
    # ordinary grasp samples by the reference's contact offset (:data:`OFFSET_BINS`;
    # empty when not known)
    contact_limit_mm: float = math.nan
    by_offset: tuple[OffsetBin, ...] = ()


def read_reference(folder: Path) -> tuple[dict[int, tuple[FloatArray, FloatArray]],
                                          dict[str, Any]]:
    """Per node (t, [M, 4] fx fy fz tz) from ``reference.csv``, and ``meta.json``."""
    meta_path, ref_path = folder / "meta.json", folder / "reference.csv"
    for p in (meta_path, ref_path, folder / "taxels.blf"):
        if not p.exists():
            raise DataError(f"{p}: missing; --dive needs a folder written by `seaskin-sim dive`")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise DataError(f"{meta_path}: unreadable: {exc}") from None
    with open(ref_path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    need = ["t", "fx", "fy", "fz", "tz"]
    if any(c not in header for c in need):
        raise DataError(f"{ref_path}: needs columns {','.join(need)} (has {','.join(header)})")
    data = np.loadtxt(ref_path, delimiter=",", skiprows=1, ndmin=2)
    cols = [header.index(c) for c in ("fx", "fy", "fz", "tz")]
    nodes = (data[:, header.index("node")].astype(int) if "node" in header
             else np.zeros(len(data), int))
    t = data[:, header.index("t")]
    out = {int(n): (t[nodes == n], data[nodes == n][:, cols]) for n in np.unique(nodes)}
    return out, meta


#: Reference fz below which the contact centre is not taken from its moments.
CONTACT_REF_FZ_N = 0.5
#: Width of the band inside the card's contact limit where the contact estimate's own
#: error (0.3–0.5 mm rms on the simulated skins) decides whether a grasp is flagged.
NEAR_LIMIT_MM = 0.5
#: Issue 14's contact novelty: a contact centre this far off or more is to be detected.
NOVEL_OFFSET_MM = 3.0
#: The offset bins: name, and the lower edge as a function of the card's limit L.
OFFSET_BINS = ("inside", "near", "past", "novel")


def offset_edges(limit_mm: float) -> list[float]:
    """The bins' edges (mm): 0, L − NEAR_LIMIT_MM, L, max(L, NOVEL_OFFSET_MM), ∞."""
    lo = max(0.0, limit_mm - NEAR_LIMIT_MM)
    return [0.0, lo, limit_mm, max(limit_mm, NOVEL_OFFSET_MM), math.inf]


def read_contact(folder: Path) -> dict[int, tuple[FloatArray, FloatArray]]:
    """Per node (t, [M, 2] mm) the contact centre the reference's moments give,
    c = (−ty, tx) / fz (NaN where fz < :data:`CONTACT_REF_FZ_N`); empty when the
    reference has no tx, ty."""
    ref_path = folder / "reference.csv"
    with open(ref_path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    if not {"t", "tx", "ty", "fz"} <= set(header):
        return {}
    data = np.loadtxt(ref_path, delimiter=",", skiprows=1, ndmin=2)
    nodes = (data[:, header.index("node")].astype(int) if "node" in header
             else np.zeros(len(data), int))
    fz, tx, ty = (data[:, header.index(c)] for c in ("fz", "tx", "ty"))
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.column_stack([-ty / fz, tx / fz]) * 1000.0
    c[fz < CONTACT_REF_FZ_N] = np.nan
    t = data[:, header.index("t")]
    return {int(n): (t[nodes == n], c[nodes == n]) for n in np.unique(nodes)}


def contact_limit_of(card: Any) -> float:
    """The card's contact limit (mm), NaN without a contact model."""
    cm = ((card.input_stats or {}).get("ood") or {}).get("contact") or {}
    return float(cm.get("limit_mm", math.nan))


def model_for(models: Path, serial: str) -> Path:
    """The model for a skin: ``models`` itself when it is one model folder, else what the
    gateway's model library holds for ``serial`` (the card naming it), else the
    sub-folder named ``serial``."""
    from seaskin_gateway.model_library import ModelLibrary

    if (models / "card.json").exists():
        return models
    if not models.is_dir():
        raise DataError(f"{models}: not a model folder nor a folder of models")
    entry = ModelLibrary.scan(models, verify=False).for_serial(serial)
    if entry is not None:
        return entry.folder
    named = models / serial
    if (named / "card.json").exists():
        return named
    raise ModelError(f"{models}: no model for skin {serial} (no card names it, no folder "
                     f"{named.name}/); calibrate one with `seaskin-host train`")


def _read_jsonl(path: Path) -> Replayed:
    t, w, wf, contact, ood, depth = [], [], [], [], [], []
    with open(path, encoding="utf-8") as f:
        for line in f:
            r = json.loads(line)
            t.append(r["t"])
            w.append([r["wrench"][a] for a in OUTPUT_AXES])
            wf.append([r["wrench_filtered"][a] for a in OUTPUT_AXES])
            contact.append(bool(r["contact"]))
            ood.append("out_of_distribution" in r["flags"])
            depth.append(math.nan if r["depth_pa"] is None else r["depth_pa"])
    def arr(x: list[Any]) -> FloatArray:
        return np.asarray(x, dtype=np.float64)
    return Replayed(arr(t), arr(w).reshape(-1, 4), arr(wf).reshape(-1, 4),
                    np.asarray(contact, bool), np.asarray(ood, bool), arr(depth))


def replay_finger(log: Path, cfg: Any, finger: Any, model: Path, work: Path) -> Replayed:
    """The gateway's replay of one finger with its own model."""
    from seaskin_gateway.onnx_session import open_estimator
    from seaskin_gateway.replay import replay_log

    one = replace(cfg, fingers=(finger,))
    est = open_estimator(model, [finger.skin], batch=4096)
    out = work / f"{finger.name}.jsonl"
    replay_log(log, out, one, estimator=est)
    return _read_jsonl(out)


def _quiet(loaded: npt.NDArray[np.bool_], t: FloatArray, s: float) -> npt.NDArray[np.bool_]:
    """Unloaded, and at least ``s`` from any loaded sample on both sides."""
    idx = np.flatnonzero(loaded)
    if not len(idx):
        return np.ones(len(t), bool)
    tl = t[idx]
    k = np.searchsorted(tl, t)
    before = np.where(k > 0, t - tl[np.maximum(k - 1, 0)], np.inf)
    after = np.where(k < len(tl), tl[np.minimum(k, len(tl) - 1)] - t, np.inf)
    return ~loaded & (before >= s) & (after >= s)


def score_finger(rep: Replayed, ref_t: FloatArray, ref_w: FloatArray,
                 load_ranges: Mapping[str, Any] | None = None,
                 contact: tuple[FloatArray, FloatArray] | None = None,
                 limit_mm: float = math.nan) -> dict[str, Any]:
    ref = np.column_stack([np.interp(rep.t, ref_t, ref_w[:, i]) for i in range(4)])
    loaded = np.linalg.norm(ref[:, :3], axis=1) > LOADED_N
    grasp = ref[:, 2] > GRASP_FZ_N
    out: dict[str, Any] = {"grasp": {}, "drift": {}}
    err = rep.wrench - ref
    for i, a in enumerate(OUTPUT_AXES):
        k = AXIS_SCALE[a]
        e, y = err[grasp, i] * k, ref[grasp, i] * k
        tot = float(((y - y.mean()) ** 2).sum()) if len(y) else 0.0
        out["grasp"][a] = {"mean": float(e.mean()) if len(e) else math.nan,
                           "std": float(e.std()) if len(e) else math.nan,
                           "rmse": float(np.sqrt((e ** 2).mean())) if len(e) else math.nan,
                           "r2": 1.0 - float((e ** 2).sum()) / tot if tot > 0 else math.nan}
    c = rep.contact
    tp = float((c & loaded).sum())
    prec = tp / max(float(c.sum()), 1.0)
    rec = tp / max(float(loaded.sum()), 1.0)
    delays, lockups = [], 0
    for lo, hi in runs(~loaded):
        if lo == 0 or rep.t[hi - 1] - rep.t[lo] < QUIET_S:
            continue  # not an unloading, or the finger is loaded again within a second
        off = np.flatnonzero(~c[lo:hi])
        delays.append(float(rep.t[lo + off[0]] - rep.t[lo]) if len(off) else
                      float(rep.t[hi - 1] - rep.t[lo]))
    for lo, hi in runs(c & ~loaded):
        if rep.t[hi - 1] - rep.t[lo] > QUIET_S:
            lockups += 1
    out["contact"] = {"precision": prec, "recall": rec,
                      "f1": 2 * prec * rec / max(prec + rec, 1e-12),
                      "release_median_s": float(np.median(delays)) if delays else math.nan,
                      "release_max_s": float(np.max(delays)) if delays else math.nan,
                      "releases": float(len(delays)), "lockups": float(lockups),
                      "contact_on_unloaded_samples": float((c & ~loaded).sum())}
    free = _quiet(loaded, rep.t, QUIET_S)
    for i, a in enumerate(OUTPUT_AXES):
        v = np.abs(rep.filtered[free, i]) * AXIS_SCALE[a]
        out["drift"][a] = float(v.max()) if len(v) else math.nan
    out["ood_grasp"] = float(rep.ood[grasp].mean()) if grasp.any() else math.nan
    ordinary = grasp.copy()
    for i, a in enumerate(OUTPUT_AXES):
        if load_ranges and a in load_ranges:
            lo, hi = load_ranges[a]
            ordinary &= (ref[:, i] >= lo) & (ref[:, i] <= hi)
    out["ood_ordinary"] = float(rep.ood[ordinary].mean()) if ordinary.any() else math.nan
    out["by_offset"] = ()
    if contact is not None and math.isfinite(limit_mm) and ordinary.any():
        out["by_offset"] = offset_bins(rep, ordinary, grasp, contact, limit_mm)
    out["ood_all"] = float(rep.ood.mean())
    out["tare_available"] = float((~c[free]).mean()) if free.any() else math.nan
    out["ref"] = ref
    out["free"] = free
    return out


def offset_bins(rep: Replayed, ordinary: npt.NDArray[np.bool_], grasp: npt.NDArray[np.bool_],
                contact: tuple[FloatArray, FloatArray], limit_mm: float,
                ) -> tuple[OffsetBin, ...]:
    """The ordinary grasp samples' OOD by the reference's contact offset (the reference's
    sample nearest each output sample: a contact moves only while the finger is open, so
    within a grasp it is one value); empty when no ordinary sample has a known offset."""
    ct, cc = contact
    near = np.clip(np.searchsorted(ct, rep.t), 0, len(ct) - 1)
    r = np.hypot(cc[near, 0], cc[near, 1])
    known = ordinary & np.isfinite(r)
    if not known.any():
        return ()
    medians = [float(np.median(r[lo:hi][known[lo:hi]])) for lo, hi in runs(grasp)
               if known[lo:hi].any()]
    edges = offset_edges(limit_mm)
    out = []
    for name, lo, hi in zip(OFFSET_BINS, edges[:-1], edges[1:], strict=True):
        sel = known & (r >= lo) & (r < hi)
        out.append(OffsetBin(name, lo, hi, float(rep.ood[sel].mean()) if sel.any()
                             else math.nan, float(sel.sum() / known.sum()),
                             sum(lo <= m < hi for m in medians)))
    return tuple(out)


def checks_for(r: FingerResult) -> list[tuple[str, str, bool]]:
    """The issue's targets for one finger: (what, figures, met)."""
    out = []
    c = r.contact
    out.append(("contact F1 ≥ 0.99", f"{c['f1']:.3f}", c["f1"] >= 0.99))
    out.append(("release ≤ 150 ms", f"max {c['release_max_s'] * 1e3:.0f} ms",
                bool(c["release_max_s"] <= 0.15)))
    out.append(("zero lock-ups", f"{c['lockups']:.0f}", c["lockups"] == 0))
    for a in OUTPUT_AXES:
        tb = r.testbed_rmse.get(a, math.nan) * AXIS_SCALE[a]
        g = r.grasp[a]
        out.append((f"grasp RMSE {a} ≤ 2× testbed", f"{g['rmse']:.3f} vs {2 * tb:.3f}",
                    bool(g["rmse"] <= 2 * tb)))
        out.append((f"|mean error| {a} ≤ testbed RMSE", f"{abs(g['mean']):.3f} vs {tb:.3f}",
                    bool(abs(g["mean"]) <= tb)))
        out.append((f"unloaded drift {a} ≤ 3× testbed", f"{r.drift[a]:.3f} vs {3 * tb:.3f}",
                    bool(r.drift[a] <= 3 * tb)))
    out.append(("OOD ≤ 2 % in ordinary grasps", f"{r.ood_ordinary:.1%}",
                bool(r.ood_ordinary <= 0.02)))
    return out


def run_benchmark(folder: str | Path, models: str | Path, out: str | Path | None = None,
                  config: str | Path | None = None, plot: bool = True,
                  ) -> tuple[list[FingerResult], dict[str, Any]]:
    """Replay the dive in ``folder`` with a model per skin; score; write CSV and PNG."""
    from seaskin_gateway.config_files import load_gateway_config

    folder, models = Path(folder), Path(models)
    refs, meta = read_reference(folder)
    contacts = read_contact(folder)
    cfg = load_gateway_config(config)
    serials = meta.get("serials") or []
    fingers = [f for f in cfg.fingers if f.node in refs]
    if not fingers:
        raise DataError(f"{folder}: no finger of the config is a node of this dive "
                        f"(nodes {sorted(refs)})")
    out_dir = Path(out) if out is not None else folder / "benchmark"
    out_dir.mkdir(parents=True, exist_ok=True)
    results: list[FingerResult] = []
    traces: dict[str, tuple[Replayed, dict[str, Any]]] = {}
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        for f in fingers:
            serial = str(serials[f.node]) if f.node < len(serials) else f"node{f.node}"
            mpath = model_for(models, serial)
            _, card = load_card(mpath)
            rep = replay_finger(folder / "taxels.blf", cfg, f, mpath, Path(tmp))
            limit = contact_limit_of(card)
            s = score_finger(rep, *refs[f.node], card.training.get("load_ranges"),
                             contacts.get(f.node), limit)
            r = FingerResult(f.name, f.node, serial, f"{card.name} ({mpath})",
                             {a: float(v) for a, v in (card.metrics.get("rmse") or {}).items()},
                             s["grasp"], s["contact"], s["drift"], s["ood_grasp"],
                             s["ood_ordinary"], s["ood_all"], s["tare_available"],
                             len(rep.t), contact_limit_mm=limit, by_offset=s["by_offset"])
            results.append(replace(r, checks=checks_for(r)))
            traces[f.name] = (rep, s)
    write_csv(results, out_dir / "dive_metrics.csv")
    if plot:
        plot_dive(traces, meta, out_dir / "dive.png", results)
    return results, meta


def write_csv(results: list[FingerResult], path: Path) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["finger", "serial", "model", "quantity", "axis", "value", "unit"])
        for r in results:
            base = [r.finger, r.serial, r.model]
            for a in OUTPUT_AXES:
                for k, v in r.grasp[a].items():
                    w.writerow([*base, f"grasp_error_{k}", a, f"{v:.6g}",
                                "" if k == "r2" else AXIS_UNIT[a]])
                w.writerow([*base, "free_drift_max", a, f"{r.drift[a]:.6g}", AXIS_UNIT[a]])
                w.writerow([*base, "testbed_rmse", a,
                            f"{r.testbed_rmse.get(a, math.nan) * AXIS_SCALE[a]:.6g}",
                            AXIS_UNIT[a]])
            for k, v in r.contact.items():
                w.writerow([*base, f"contact_{k}", "", f"{v:.6g}",
                            "s" if k.endswith("_s") else ""])
            w.writerow([*base, "ood_grasp", "", f"{r.ood_grasp:.6g}", ""])
            w.writerow([*base, "ood_ordinary_grasp", "", f"{r.ood_ordinary:.6g}", ""])
            for b in r.by_offset:  # axis: the bin's offsets, mm
                span = f"{b.lo_mm:g}-{b.hi_mm:g}"
                w.writerow([*base, f"ood_ordinary_contact_{b.name}", span, f"{b.flagged:.6g}",
                            ""])
                w.writerow([*base, f"ordinary_share_contact_{b.name}", span, f"{b.share:.6g}",
                            ""])
                w.writerow([*base, f"grasps_contact_{b.name}", span, str(b.grasps), ""])
            w.writerow([*base, "contact_limit", "", f"{r.contact_limit_mm:.6g}", "mm"])
            w.writerow([*base, "ood_all", "", f"{r.ood_all:.6g}", ""])
            w.writerow([*base, "tare_available", "", f"{r.tare_available:.6g}", ""])
            for what, fig, ok in r.checks:
                w.writerow([*base, "target", what, fig, "pass" if ok else "FAIL"])
    return path


def format_results(results: list[FingerResult], meta: Mapping[str, Any]) -> str:
    sm = meta.get("scenario_meta", {})
    lines = [f"dive: {sm.get('depth_m', '?')} m at {sm.get('descent_m_s', '?')} m/s, "
             f"{sm.get('grasps', '?')} grasps, {len(results)} fingers"]
    head = f"{'finger':<7}{'axis':<5}{'mean':>8}{'std':>8}{'RMSE':>8}{'R²':>8}" \
           f"{'testbed':>9}{'drift':>8}"
    lines += ["grasp errors (estimate − reference, reference fz > 2 N; τz in N·mm), "
              "free-time drift (max |filtered|):", head, "-" * len(head)]
    for r in results:
        for a in OUTPUT_AXES:
            g = r.grasp[a]
            lines.append(f"{r.finger:<7}{a:<5}{g['mean']:>8.3f}{g['std']:>8.3f}"
                         f"{g['rmse']:>8.3f}{g['r2']:>8.3f}"
                         f"{r.testbed_rmse.get(a, math.nan) * AXIS_SCALE[a]:>9.3f}"
                         f"{r.drift[a]:>8.3f}")
    lines.append("")
    head = (f"{'finger':<7}{'serial':<12}{'precision':>10}{'recall':>8}{'F1':>7}"
            f"{'release med/max':>17}{'lock-ups':>9}{'OOD grasp':>10}{'ordinary':>9}"
            f"{'tare ok':>9}")
    lines += ["contact (reference |F| > 0.3 N), OOD (all grasps; ordinary: inside the "
              "calibrated loads), tare:", head, "-" * len(head)]
    for r in results:
        c = r.contact
        lines.append(f"{r.finger:<7}{r.serial:<12}{c['precision']:>10.3f}{c['recall']:>8.3f}"
                     f"{c['f1']:>7.3f}{c['release_median_s'] * 1e3:>9.0f}/"
                     f"{c['release_max_s'] * 1e3:<5.0f}ms{c['lockups']:>7.0f}"
                     f"{r.ood_grasp:>10.1%}{r.ood_ordinary:>9.1%}{r.tare_available:>9.1%}")
    if any(r.by_offset for r in results):
        lines += ["", "OOD on ordinary grasps by the reference's contact offset r against the "
                  f"card's limit L (inside: r < L − {NEAR_LIMIT_MM:g} mm, a flag is the "
                  f"detector's error; near: up to L, the estimate's error decides; past: L to "
                  f"{NOVEL_OFFSET_MM:g} mm, flagged by the limit's choice; novel: ≥ "
                  f"{NOVEL_OFFSET_MM:g} mm, to be flagged): flagged, of the bin's share of "
                  "the samples [grasps]:"]
        for r in results:
            parts = [f"{b.name} {b.flagged:.1%} of {b.share:.1%} [{b.grasps}]"
                     for b in r.by_offset]
            lines.append(f"  {r.finger}: L {r.contact_limit_mm:g} mm; " + ", ".join(parts))
    lines.append("")
    lines.append("targets (issue 14):")
    for r in results:
        fails = [f"{w} ({fig})" for w, fig, ok in r.checks if not ok]
        passed = sum(ok for _, _, ok in r.checks)
        lines.append(f"  {r.finger} ({r.model}): {passed}/{len(r.checks)} pass"
                     + (f"; FAIL: {'; '.join(fails)}" if fails else ""))
    return "\n".join(lines)


def plot_dive(traces: Mapping[str, tuple[Replayed, dict[str, Any]]], meta: Mapping[str, Any],
              path: Path, results: list[FingerResult]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(traces)
    fig, axes = plt.subplots(1 + n, 1, figsize=(12, 2.2 + 2.6 * n), sharex=True, dpi=90)
    first = next(iter(traces.values()))[0]
    depth_m = (first.depth_pa - 101_325.0) / (1025.0 * 9.80665)
    axes[0].plot(first.t, depth_m, color="tab:blue", lw=1)
    axes[0].invert_yaxis()
    axes[0].set_ylabel("depth [m]")
    sm = meta.get("scenario_meta", {})
    axes[0].set_title(f"dive {sm.get('depth_m', '?')} m at {sm.get('descent_m_s', '?')} m/s: "
                      "reference (dashed) vs gateway estimate; contact (green) and OOD "
                      "(red) flags", fontsize=9)
    colours = {"fx": "tab:orange", "fy": "tab:purple", "fz": "tab:blue"}
    for ax, (name, (rep, s)), r in zip(axes[1:], traces.items(), results, strict=True):
        step = max(1, len(rep.t) // 20000)
        t = rep.t[::step]
        for i, a in enumerate(("fx", "fy", "fz")):
            ax.plot(t, s["ref"][::step, i], color=colours[a], lw=0.8, ls="--")
            ax.plot(t, rep.filtered[::step, i], color=colours[a], lw=0.8, label=a)
        lo, hi = ax.get_ylim()
        ax.fill_between(t, lo, lo + (hi - lo) * 0.06, where=rep.contact[::step],
                        color="tab:green", alpha=0.6, step="mid", label="contact")
        ax.fill_between(t, hi - (hi - lo) * 0.06, hi, where=rep.ood[::step],
                        color="tab:red", alpha=0.6, step="mid", label="OOD")
        ax.set_ylim(lo, hi)
        ok = sum(x[2] for x in r.checks)
        ax.set_ylabel(f"{name} [N]")
        ax.set_title(f"{name} ({r.serial}, {r.model.split(' (')[0]}): targets "
                     f"{ok}/{len(r.checks)} pass", fontsize=8)
        ax.legend(loc="upper right", fontsize=7, ncol=5)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
