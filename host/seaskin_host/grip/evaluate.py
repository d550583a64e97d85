"""The slip detector's benchmark: held-out simulated grasps through the gateway's own
Pipeline, scored against the simulator's ground truth, beside the fixed-μ cone.

    seaskin-host grip evaluate [--grasps 300] [--models models] [--out build/grip-eval]

Each scenario is the simulator's ``grip`` scenario (``seaskin_sim.scenarios.grip``) with
three fingers on skins ``SK-0001``, ``.1``, ``.2``; the frames go through the gateway's
Assembler and :class:`~seaskin_gateway.core.pipeline.Pipeline` with each finger's model
from the model library (by its skin's serial, as the gateway picks it) and the detector
(``[grip] detector = "slip"``). The fixed-μ rule (:class:`FrictionCone`) runs on the same
filtered wrenches and contact. Seeds: :data:`TUNING_SEEDS` were used to choose the
detector's defaults; evaluation seeds start at :data:`EVAL_SEED0` and never overlap them.

Figures (per gross slip of a finger in the ground truth, ``slips.csv`` rows):

* **detected**: the finger is in ``slipping`` at some sample from ``t_onset − EARLY_S`` to
  ``max(t_end, t_onset + LATE_S)``; **latency**: from ``t_onset`` to the first such sample;
* **lead**: from the first incipient-or-gross flag in the hold before the onset (from
  ``t_onset − LEAD_WINDOW_S``, not before the grasp held) to ``t_onset``; the share with
  lead ≥ 50 ms;
* **false alarms**: gross-slip onsets (``slip`` events) of a finger inside the stable,
  vibrated holding intervals of the ground truth (``sc.loads``), per hour of them;
  incipient flags there are counted too.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
RATE_HZ = 500.0
NODES = 3
SERIAL = "SK-0001"
GRASPS_PER_SCENARIO = 20
TUNING_SEEDS = range(1, 100)  # what the defaults were tuned on (never evaluated on)
EVAL_SEED0 = 100_000  # evaluation scenarios: seeds EVAL_SEED0, EVAL_SEED0 + 1, …
EARLY_S = 0.05  # a detection this long before the onset still counts (latency < 0)
LATE_S = 0.2
LEAD_WINDOW_S = 1.0
LEAD_MIN_S = 0.05
TARGETS = {"detected": 0.95, "latency_median_ms": 15.0, "latency_p95_ms": 30.0,
           "lead_share": 0.70, "false_per_hour": 1.0}
Progress = Callable[[str], None]


@dataclass(frozen=True)
class SlipTruth:
    node: int
    kind: str
    t_incipient: float
    t_onset: float
    t_end: float
    dropped: bool


@dataclass(frozen=True)
class Hold:
    """A stable holding interval (no slip in the ground truth) of one node."""

    node: int
    t0: float
    t1: float
    vibration: bool


@dataclass
class Trace:
    """One node's output of one scenario (what the plot and scoring need)."""

    t: FloatArray
    taxel_v: FloatArray
    wrench: FloatArray
    contact: npt.NDArray[np.bool_]
    margin: dict[str, FloatArray]  # detector name → margin
    slip: dict[str, npt.NDArray[np.int8]]  # detector name → SlipKind codes
    state: dict[str, npt.NDArray[np.int8]]
    events: dict[str, list[Any]]


@dataclass
class DetectorFigures:
    name: str
    slips: int = 0
    detected: int = 0
    latencies_s: list[float] = field(default_factory=list)
    leads_s: list[float] = field(default_factory=list)  # NaN: no warning
    hold_s: float = 0.0  # stable holding under thruster vibration
    false_alarms: int = 0
    false_incipient: int = 0
    quiet_hold_s: float = 0.0  # stable holding without vibration
    quiet_false_alarms: int = 0

    def figures(self) -> dict[str, float]:
        lat = np.asarray(self.latencies_s) * 1e3
        lead = np.asarray(self.leads_s)
        hours = self.hold_s / 3600.0
        return {
            "slips": float(self.slips), "detected": self.detected / max(1, self.slips),
            "latency_median_ms": float(np.median(lat)) if lat.size else math.nan,
            "latency_p95_ms": float(np.percentile(lat, 95)) if lat.size else math.nan,
            "lead_median_ms": float(np.nanmedian(lead) * 1e3)
            if lead.size and not np.isnan(lead).all() else math.nan,
            "lead_share": float(np.mean(np.nan_to_num(lead, nan=-1.0) >= LEAD_MIN_S))
            if lead.size else math.nan,
            "hold_hours": hours, "false_alarms": float(self.false_alarms),
            "false_per_hour": self.false_alarms / hours if hours > 0 else math.nan,
            "false_incipient_per_hour": self.false_incipient / hours if hours > 0
            else math.nan,
            "quiet_hold_hours": self.quiet_hold_s / 3600.0,
            "quiet_false_per_hour": self.quiet_false_alarms / (self.quiet_hold_s / 3600.0)
            if self.quiet_hold_s > 0 else math.nan,
        }


@dataclass
class EvalContext:
    """What a section of the report gets: the run's settings and results (grip-assist's
    drops section, ``host/seaskin_host/grip/assist_eval.py``, is one)."""

    grasps: int
    seeds: list[int]
    models: Path
    out: Path
    progress: Progress
    figures: dict[str, DetectorFigures] = field(default_factory=dict)
    example: tuple[Trace, SlipTruth] | None = None
    seconds: float = 0.0
    drops: int = 0  # closed-loop grasps for the drops section (0: left out, it is slow)
    per_scenario: int = GRASPS_PER_SCENARIO
    workers: int = 2  # processes for the drops section


@dataclass(frozen=True)
class Section:
    """One titled block of the report: its printed lines and its figures (JSON/CSV)."""

    title: str
    lines: list[str]
    figures: dict[str, Any]


# -- simulation and the gateway ---------------------------------------------------------
def scenario(seed: int, grasps: int) -> Any:
    try:
        from seaskin_sim.scenarios import grip
    except ImportError:
        from seaskin_gateway.core.errors import SeaskinError

        raise SeaskinError("this simulator has no grip scenario (seaskin_sim.scenarios.grip): "
                           "the slip physics is needed to evaluate against") from None

    return grip.build(nodes=NODES, seed=seed, grasps=grasps)


def truth_of(sc: Any) -> tuple[list[SlipTruth], list[Hold]]:
    """The scenario's gross slips (after it was simulated: ``sc.slips``, one row per
    finger) and its stable holding intervals (``sc.loads``: [t_hold, t_stable_end] of
    every grasp, for every finger)."""
    slips = [SlipTruth(int(r["node"]), str(r["kind"]), float(r["t_incipient"]),
                       float(r["t_onset"]), float(r["t_end"]), bool(r["dropped"]))
             for r in _rows(sc.slips)]
    holds: list[Hold] = []
    for r in _rows(sc.loads):
        t0, t1 = float(r["t_hold"]), float(r["t_stable_end"])
        if not t1 > t0:
            continue
        for node in range(int(sc.nodes)):
            holds.append(Hold(node, t0, t1, bool(int(r.get("vibration", 0)))))
    return slips, holds


def _rows(table: Any) -> list[dict[str, Any]]:
    if table is None:
        return []
    if hasattr(table, "to_dict"):
        return list(table.to_dict("records"))
    return [dict(r) for r in table]


def gateway_config(models: Path) -> Any:
    """The demo's gateway config (three fingers, nodes 0..2) with ``models`` as the
    library and the slip detector on."""
    from seaskin_gateway.config_files import load_gateway_config

    cfg = load_gateway_config().with_models(models)
    return dataclasses.replace(cfg, grip=dataclasses.replace(cfg.grip, enabled=True,
                                                             detector="slip"))


def through_gateway(fb: Any, asm: Any, dec: Any, pipe: Any) -> Any:
    """One simulator chunk's frames (``Chunk.frames``) through the gateway's assembler
    and pipeline, as the live loop's turn takes them: its WrenchBatch."""
    from seaskin_gateway.core.framebatch import FrameBatch

    asm.push_batch(FrameBatch(fb.ids.astype(np.int64), fb.data.copy().view("<u8").reshape(-1),
                              fb.dlc.astype(np.int64), fb.ts.astype(np.float64),
                              np.ones(len(fb), bool)), dec)
    pipe.push_status(asm.take_status())
    pipe.push_depth(asm.take_depth())
    return pipe.process(asm.take_arrays())


def finger_models(cfg: Any, models: Path, serials: Sequence[str]) -> dict[str, Any]:
    """Each finger's model as the gateway's library picks it (its skin's serial)."""
    from seaskin_gateway.core.errors import ModelError
    from seaskin_gateway.core.flags import OodCheck
    from seaskin_gateway.core.pipeline import FingerModel
    from seaskin_gateway.model_library import ModelLibrary
    from seaskin_gateway.onnx_session import open_estimator

    lib = ModelLibrary.scan(models, verify=False)
    out: dict[str, Any] = {}
    opened: dict[Path, Any] = {}
    for f in cfg.fingers:
        serial = serials[f.node]
        entry = lib.for_serial(serial)
        if entry is None:
            raise ModelError(f"{models}: no model for skin {serial} (finger {f.name}); the "
                             "shipped models/ has one per demo skin (make model)")
        if entry.folder not in opened:
            est = open_estimator(entry.folder, [f.skin], batch=4096, verify=False)
            opened[entry.folder] = FingerModel(est.run, OodCheck.from_stats(
                est.card.input_stats, len(f.skin.taxels), str(entry.folder)),
                est.card.name, est.sha256)
        out[f.name] = opened[entry.folder]
    return out


def run_scenario(sc: Any, seed: int, cfg: Any, models: dict[str, Any],
                 chunk_frames: int = 4000) -> tuple[Any, dict[str, Any]]:
    """The scenario simulated, through Assembler + Pipeline (the detector); the cone on
    the same wrenches. Returns (the WrenchBatch, {detector name: (GripColumns, events)})."""
    from seaskin_gateway.core.assemble import Assembler
    from seaskin_gateway.core.framebatch import BatchDecoder
    from seaskin_gateway.core.grip import FrictionCone
    from seaskin_gateway.core.icd import load_icd
    from seaskin_gateway.core.pipeline import Pipeline, WrenchBatch
    from seaskin_sim.engine import Simulation

    icd = load_icd()
    sim = Simulation(sc, rate_hz=RATE_HZ, seed=seed, serial=SERIAL, icd=icd)
    pipe = Pipeline(cfg, models, icd=icd)
    asm = Assembler(icd, window=cfg.bus.window)
    dec = BatchDecoder(icd)
    outs: list[WrenchBatch] = []
    events: list[Any] = []
    step = max(1, chunk_frames // (4 * sc.nodes))
    total = round(float(sc.duration) * RATE_HZ) + 1
    done = 0
    while done < total:
        n = min(step, total - done)
        done += n
        chunk = sim.step(n, flush=done >= total)
        fb = chunk.frames
        if len(fb) == 0:
            continue
        outs.append(through_gateway(fb, asm, dec, pipe))
        events += pipe.grip_events
    asm.flush()
    outs.append(pipe.process(asm.take_arrays()))
    events += pipe.grip_events
    out = WrenchBatch.concat(outs)
    fi = finger_index(out, cfg)
    cone = FrictionCone(len(cfg.fingers), mu=cfg.grip.mu, min_fz=cfg.grip.min_fz)
    cone_cols, cone_events = cone.update(out.t, fi, out.wrench_filtered, out.contact)
    return out, {"detector": (out.grip, events), "friction cone": (cone_cols, cone_events)}


def finger_index(out: Any, cfg: Any) -> npt.NDArray[np.int64]:
    of = np.zeros(max([f.node for f in cfg.fingers], default=0) + 1, np.int64)
    for k, f in enumerate(cfg.fingers):
        of[f.node] = k
    return np.asarray(of[out.node])


def detect_offline(out: Any, cfg: Any, grip: Any) -> tuple[Any, list[Any]]:
    """The slip detector with config ``grip`` over a pipeline's output (what the stage
    inside the pipeline computes from the same columns: for tuning)."""
    from seaskin_gateway.core.grip import SlipDetector

    shear = [i for i, tx in enumerate(cfg.fingers[0].skin.taxels) if tx.kind == "shear"]
    det = SlipDetector(len(cfg.fingers), grip, shear=shear, n_taxels=out.taxel_v.shape[1],
                       rate_hz=cfg.filter.rate_hz)
    return det.update(out.t, finger_index(out, cfg), out.wrench_filtered, out.contact,
                      out.taxel_v)


# -- scoring ----------------------------------------------------------------------------
def score(out: Any, results: dict[str, Any], slips: list[SlipTruth], holds: list[Hold],
          cfg: Any, figs: dict[str, DetectorFigures]) -> None:
    """Add one scenario's figures to ``figs`` (per detector name)."""
    from seaskin_gateway.core.grip import GraspState, SlipKind

    node_of = {k: f.node for k, f in enumerate(cfg.fingers)}
    for name, (cols, events) in results.items():
        fg = figs.setdefault(name, DetectorFigures(name))
        for node in sorted(set(node_of.values())):
            sel = out.node == node
            t = out.t[sel]
            if not len(t):
                continue
            state = cols.state[sel]
            kind = cols.slip[sel]
            gross = state == GraspState.SLIPPING
            warn = kind >= SlipKind.INCIPIENT
            holding = np.isin(state, [GraspState.HOLDING, GraspState.SLIPPING])
            k = next(i for i, n in node_of.items() if n == node)
            onsets = np.asarray([e.t for e in events if e.finger == k and e.kind == "slip"])
            incs = np.asarray([e.t for e in events if e.finger == k and e.kind == "incipient"])
            for s in (s for s in slips if s.node == node):
                fg.slips += 1
                lo = np.searchsorted(t, s.t_onset - EARLY_S)
                hi = np.searchsorted(t, max(s.t_end, s.t_onset + LATE_S), side="right")
                hit = np.flatnonzero(gross[lo:hi])
                if hit.size:
                    fg.detected += 1
                    fg.latencies_s.append(float(t[lo + hit[0]] - s.t_onset))
                # the warning: the first flag in this hold before the onset
                i_on = int(np.searchsorted(t, s.t_onset))
                w0 = int(np.searchsorted(t, s.t_onset - LEAD_WINDOW_S))
                not_held = np.flatnonzero(~holding[w0:i_on])
                start = w0 + (int(not_held[-1]) + 1 if not_held.size else 0)
                flags = np.flatnonzero(warn[start:i_on + 1])
                fg.leads_s.append(float(s.t_onset - t[start + flags[0]]) if flags.size
                                  else math.nan)
            for h in (h for h in holds if h.node == node):
                n_false = int(((onsets >= h.t0) & (onsets < h.t1)).sum())
                if h.vibration:
                    fg.hold_s += h.t1 - h.t0
                    fg.false_alarms += n_false
                    fg.false_incipient += int(((incs >= h.t0) & (incs < h.t1)).sum())
                else:
                    fg.quiet_hold_s += h.t1 - h.t0
                    fg.quiet_false_alarms += n_false


def trace_of(out: Any, results: dict[str, Any], node: int, k: int) -> Trace:
    sel = out.node == node
    return Trace(out.t[sel], out.taxel_v[sel], out.wrench_filtered[sel], out.contact[sel],
                 {n: c.margin[sel] for n, (c, _) in results.items()},
                 {n: c.slip[sel] for n, (c, _) in results.items()},
                 {n: c.state[sel] for n, (c, _) in results.items()},
                 {n: [e for e in ev if e.finger == k] for n, (_, ev) in results.items()})


def evaluate(grasps: int, *, models: Path, out: Path, seed0: int = EVAL_SEED0,
             per_scenario: int = GRASPS_PER_SCENARIO, progress: Progress = print,
             ) -> EvalContext:
    """Simulate ``grasps`` held-out grasps (scenarios of ``per_scenario``), run and score."""
    from seaskin_gateway.core.errors import SeaskinError

    if grasps < 1:
        raise SeaskinError(f"--grasps {grasps}: at least 1")
    if seed0 in TUNING_SEEDS or seed0 + math.ceil(grasps / per_scenario) - 1 in TUNING_SEEDS:
        raise SeaskinError(f"--seed {seed0}: seeds {TUNING_SEEDS.start}..{TUNING_SEEDS.stop - 1}"
                           " tuned the detector; evaluate on others (default "
                           f"{EVAL_SEED0})")
    t_start = time.monotonic()
    cfg = gateway_config(models)
    from seaskin_sim.engine import node_serial

    fmodels = finger_models(cfg, models, [node_serial(SERIAL, n) for n in range(NODES)])
    n_sc = math.ceil(grasps / per_scenario)
    ctx = EvalContext(grasps, [seed0 + i for i in range(n_sc)], models, out, progress,
                      per_scenario=per_scenario)
    left = grasps
    fallback: tuple[Trace, SlipTruth] | None = None
    for i, seed in enumerate(ctx.seeds):
        g = min(per_scenario, left)
        left -= g
        sc = scenario(seed, g)
        wb, results = run_scenario(sc, seed, cfg, fmodels)
        slips, holds = truth_of(sc)
        score(wb, results, slips, holds, cfg, ctx.figures)
        if ctx.example is None:
            ex = _example(wb, results, slips, cfg)
            if ex is not None and all(_caught(*ex)):
                ctx.example = ex
            elif ex is not None and fallback is None:
                fallback = ex
        done = grasps - left
        el = time.monotonic() - t_start
        progress(f"  {done}/{grasps} grasps ({i + 1}/{n_sc} scenarios, seed {seed}), "
                 f"{el:.0f} s, ~{el / done * left:.0f} s left")
    if ctx.example is None:
        ctx.example = fallback
    ctx.seconds = time.monotonic() - t_start
    return ctx


def _caught(tr: Trace, s: SlipTruth) -> tuple[bool, bool]:
    """(the detector called the slip gross in the scoring window, it flagged incipient
    slip at least LEAD_MIN_S before the onset)."""
    from seaskin_gateway.core.grip import GraspState, SlipKind

    st, sl = tr.state.get("detector"), tr.slip.get("detector")
    if st is None or sl is None:
        return False, False
    on = (tr.t >= s.t_onset - EARLY_S) & (tr.t <= max(s.t_end, s.t_onset + LATE_S))
    warn = (tr.t >= s.t_onset - LEAD_WINDOW_S) & (tr.t <= s.t_onset - LEAD_MIN_S)
    return bool((st[on] == GraspState.SLIPPING).any()), bool(
        (sl[warn] == SlipKind.INCIPIENT).any())


def _example(out: Any, results: dict[str, Any], slips: Iterable[SlipTruth], cfg: Any,
             ) -> tuple[Trace, SlipTruth] | None:
    """The first linear slip that did not drop and that the detector caught after an
    incipient flag (for the plot), else the first caught, else any."""
    ss = sorted(slips, key=lambda s: (s.kind != "linear", s.dropped, s.t_onset))
    best: tuple[int, tuple[Trace, SlipTruth]] | None = None
    for s in ss:
        k = next((i for i, f in enumerate(cfg.fingers) if f.node == s.node), None)
        if k is None:
            continue
        tr = trace_of(out, results, s.node, k)
        hit, warned = _caught(tr, s)
        rank = 0 if hit and warned else (1 if hit else 2)
        if rank == 0:
            return tr, s
        if best is None or rank < best[0]:
            best = (rank, (tr, s))
    return best[1] if best is not None else None


# -- the report -------------------------------------------------------------------------
def detection_section(ctx: EvalContext) -> Section:
    names = list(ctx.figures)
    figs = {n: ctx.figures[n].figures() for n in names}
    rows = [("gross slips", "slips", "{:.0f}", None),
            ("detected", "detected", "{:.1%}", "≥ 95 %"),
            ("latency after onset, median", "latency_median_ms", "{:.1f} ms", "≤ 15 ms"),
            ("latency after onset, p95", "latency_p95_ms", "{:.1f} ms", "≤ 30 ms"),
            ("warning lead before gross, median", "lead_median_ms", "{:.0f} ms", None),
            ("warned ≥ 50 ms before gross", "lead_share", "{:.1%}", "≥ 70 %"),
            ("stable holding under vibration", "hold_hours", "{:.2f} h", None),
            ("  false gross-slip alarms per hour", "false_per_hour", "{:.2f}", "≤ 1"),
            ("  false incipient flags per hour", "false_incipient_per_hour", "{:.1f}", None),
            ("stable holding without vibration", "quiet_hold_hours", "{:.2f} h", None),
            ("  false gross-slip alarms per hour", "quiet_false_per_hour", "{:.2f}", None)]
    w = 36
    head = f"{'':<{w}}" + "".join(f"{n:>16}" for n in names) + f"{'target':>10}"
    lines = [head, "-" * len(head)]
    for label, key, fmt, target in rows:
        cells = "".join(f"{_fmt(fmt, figs[n][key]):>16}" for n in names)
        lines.append(f"{label:<{w}}{cells}{target or '':>10}")
    return Section("gross slip detection at 500 Hz (held-out grasps)", lines, figs)


def _fmt(fmt: str, v: float) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)


SectionFn = Callable[[EvalContext], Section]


def sections(drops: bool = True) -> list[SectionFn]:
    """The report's sections in order: detection, then any others installed
    (``seaskin_host.grip.assist_eval.assist_section(ctx) -> Section``: drops with assist
    off and on, when ``drops``)."""
    out: list[SectionFn] = [detection_section]
    if not drops:
        return out
    try:
        from . import assist_eval
    except ImportError:
        return out
    fn = getattr(assist_eval, "assist_section", None)
    if fn is not None:
        out.append(fn)
    return out


def write_figures(ctx: EvalContext, secs: Sequence[Section], out: Path) -> tuple[Path, Path]:
    import csv
    import json

    out.mkdir(parents=True, exist_ok=True)
    doc = {"grasps": ctx.grasps, "seeds": ctx.seeds, "tuning_seeds":
           [TUNING_SEEDS.start, TUNING_SEEDS.stop - 1], "rate_hz": RATE_HZ,
           "models": str(ctx.models), "seconds": round(ctx.seconds, 1), "targets": TARGETS,
           "sections": {s.title: s.figures for s in secs}}
    jp = out / "grip_eval.json"
    jp.write_text(json.dumps(doc, indent=2, default=_json) + "\n", encoding="utf-8")
    cp = out / "grip_eval.csv"
    with open(cp, "w", newline="", encoding="utf-8") as f:
        wr = csv.writer(f)
        wr.writerow(["section", "detector", "figure", "value"])
        for s in secs:
            for det, vals in s.figures.items():
                if isinstance(vals, dict):
                    for k, v in vals.items():
                        wr.writerow([s.title, det, k, f"{v:.6g}" if isinstance(v, float) else v])
                else:
                    wr.writerow([s.title, "", det, vals])
    return jp, cp


def _json(x: Any) -> Any:
    if isinstance(x, float) and math.isnan(x):
        return None
    return str(x)


def plot_slip(ex: tuple[Trace, SlipTruth], path: Path) -> Path:
    """One slip: taxels, the margins of both detectors, the detections against truth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr, s = ex
    lo, hi = s.t_onset - 1.2, s.t_end + 0.6
    sel = (tr.t >= lo) & (tr.t <= hi)
    t = tr.t[sel] - s.t_onset
    fig, ax = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True, dpi=100)
    ax[0].plot(t, tr.taxel_v[sel] * 1e3, lw=0.7)
    ax[0].set_ylabel("taxels [mV]")
    ax[0].set_title(f"a {s.kind} slip on node {s.node}: ground truth (shaded: incipient "
                    "→ onset → end) against the detectors", fontsize=9)
    ax[1].plot(t, np.hypot(tr.wrench[sel, 0], tr.wrench[sel, 1]), label="|f_t| [N]")
    ax[1].plot(t, np.abs(tr.wrench[sel, 2]), label="|fz| [N]")
    ax[1].set_ylabel("filtered [N]")
    ax[1].legend(loc="upper right", fontsize=7)
    colours = {"detector": "tab:blue", "friction cone": "tab:orange"}
    for n, m in tr.margin.items():
        ax[2].plot(t, m[sel], color=colours.get(n), label=f"{n} margin")
        g = tr.slip[n][sel]
        ax[2].fill_between(t, -0.12 if n == "detector" else -0.24,
                           -0.02 if n == "detector" else -0.14, where=g == 2,
                           color=colours.get(n), alpha=0.8, step="mid",
                           label=f"{n}: gross")
        ax[2].fill_between(t, -0.12 if n == "detector" else -0.24,
                           -0.02 if n == "detector" else -0.14, where=g == 1,
                           color=colours.get(n), alpha=0.3, step="mid",
                           label=f"{n}: incipient")
    ax[2].set_ylim(-0.3, 1.05)
    ax[2].set_ylabel("grip margin")
    ax[2].legend(loc="lower left", fontsize=7, ncol=3)
    for a in ax:
        a.axvspan(s.t_incipient - s.t_onset, 0.0, color="gold", alpha=0.25)
        a.axvspan(0.0, s.t_end - s.t_onset, color="tab:red", alpha=0.15)
        a.grid(alpha=0.3)
    ax[2].set_xlabel("t − onset of gross slip [s]")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
