"""How often a model's out-of-distribution flag fires: on held-out in-distribution
samples (false alarms) and on each kind of novelty (detections).

The flag is computed by the gateway's own check (``OodCheck.from_stats`` on the card's
``input_stats``) on baseline-subtracted taxel volts. Novelties:

* **another skin**: datasets of other skins under the same protocol;
* **dead taxel**: one taxel reads zero (its baseline) on the held-out samples, each
  taxel in turn; and the same on the samples where it *matters*: where the model's
  estimate with the taxel dead moves by more than its held-out RMSE on some axis (a
  taxel that carries nothing in a load is dead there unseen and harmless: the distal
  shear taxel D without fy); **drifting taxel**: one taxel offset by ± ``drift`` V, each
  in turn;
* **contact centre off**: a testbed run with the contact ≥ 3 mm from the calibrated
  centre (``seaskin-sim testbed --offset-mm 3``);
* **loads beyond the training ranges**: the rows of a wider testbed run (``--load-scale
  2``) with some axis more than 10 % of its half-range outside the training data's;
* **pressure or temperature beyond them**: a run in another chamber condition, flagged
  by the card's ``conditions`` ranges against the DEPTH frames (the taxel volts of an
  equilibrated skin do not change with pressure).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import ModelError
from seaskin_gateway.core.flags import OodCheck
from seaskin_gateway.core.modelcard import ModelCard
from seaskin_gateway.core.novelty import NoveltyCheck
from seaskin_gateway.modelfiles import load_card

from ..dataset.store import Dataset

RANGE_MARGIN = 0.1  # of each axis' half-range
FALSE_ALARM_TARGET = 0.01
DETECTION_TARGET = 0.90
SPREAD_TARGET = 0.02  # issue 14: ≤ 2 % on the dive's ordinary grasps


@dataclass(frozen=True)
class NoveltyRow:
    novelty: str
    rows: int
    flagged: float
    target: str
    ok: bool
    note: str = ""


def load_check(model: str | Path) -> tuple[ModelCard, OodCheck]:
    _, card = load_card(model)
    check = OodCheck.from_stats(card.input_stats, len(card.taxels), str(model))
    if check is None:
        raise ModelError(f"{model}: the card has no OOD statistics")
    return card, check


def flagged(check: OodCheck, taxel_v: npt.NDArray[np.float64],
            wrench: npt.NDArray[np.float64] | None = None) -> npt.NDArray[np.bool_]:
    """The gateway's decision per row (``wrench``: the model's estimates of the rows, for
    the card's bounds on them)."""
    return check.outside(taxel_v, wrench)


#: Ṽ → wrench as the gateway computes it, and the model's held-out RMSE per axis
Estimate = tuple[Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]],
                 npt.NDArray[np.float64]]


def model_estimator(model: str | Path, skin: str | Path | None = None) -> Estimate:
    """The model as the gateway runs it (Ṽ → wrench) and its card's held-out RMSE per axis
    (fx, fy, fz, tz)."""
    from .evaluate import model_wrench

    card, wrench = model_wrench(model, skin)
    rmse = card.metrics.get("rmse") or {}
    if not all(a in rmse for a in ("fx", "fy", "fz", "tz")):
        raise ModelError(f"{model}: the card states no held-out RMSE per axis")
    return wrench, np.array([float(rmse[a]) for a in ("fx", "fy", "fz", "tz")])


def _detect(name: str, rows: int, rate: float, note: str = "") -> NoveltyRow:
    return NoveltyRow(name, rows, rate, f"≥ {DETECTION_TARGET:.0%}", rate >= DETECTION_TARGET,
                      note)


def beyond_rows(ds: Dataset, train_wrench: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    lo, hi = train_wrench.min(axis=0), train_wrench.max(axis=0)
    m = RANGE_MARGIN * (hi - lo) / 2
    return np.asarray(((ds.wrench < lo - m) | (ds.wrench > hi + m)).any(axis=1))


def novelty_table(model: str | Path, held_out: Dataset, train_wrench: npt.NDArray[np.float64],
                  others: Sequence[tuple[str, Dataset]] = (), offset: Dataset | None = None,
                  beyond: Dataset | None = None, conditions: Dataset | None = None,
                  drifts: Sequence[float] = (0.03, 0.1), spread: Dataset | None = None,
                  estimator: Estimate | None = None) -> list[NoveltyRow]:
    """The table: false alarms on ``held_out`` (and on ``spread``, a run over the
    gripper's contact spread the detector did not see), then detection of each novelty;
    with ``estimator`` (:func:`model_estimator`) the dead taxels also where they matter."""
    _, check = load_check(model)
    if estimator is not None:
        est: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]] | None = estimator[0]
    elif check.estimate_lo is not None:
        from .evaluate import model_wrench

        est = model_wrench(model)[1]
    else:
        est = None

    def hits(tv: npt.NDArray[np.float64], w: npt.NDArray[np.float64] | None = None,
             ) -> npt.NDArray[np.bool_]:
        """``w``: the rows' estimates when already made."""
        if w is None and est is not None:
            w = est(tv)
        return flagged(check, tv, w)

    v = held_out.taxel_v
    fa = float(hits(v).mean())
    rows = [NoveltyRow("held-out in-distribution (false alarms)", len(v), fa,
                       f"≤ {FALSE_ALARM_TARGET:.0%}", fa <= FALSE_ALARM_TARGET)]
    if spread is not None:
        fs = float(hits(spread.taxel_v).mean())
        rows.append(NoveltyRow("contact spread, unseen loads (false alarms)", len(spread), fs,
                               f"≤ {SPREAD_TARGET:.0%}", fs <= SPREAD_TARGET,
                               "regrasps 1 mm (1 σ) off"))
    for name, ds in others:
        rows.append(_detect(f"another skin ({name})", len(ds),
                            float(hits(ds.taxel_v).mean())))
    per = []
    moves: list[npt.NDArray[np.bool_]] = []  # where the dead taxel moves the estimate
    intact = estimator[0](v) if estimator is not None else None
    for k in range(v.shape[1]):
        dead = v.copy()
        dead[:, k] = 0.0
        w_dead = est(dead) if est is not None else None
        hit = hits(dead, w_dead)
        per.append(float(hit.mean()))
        if estimator is not None and intact is not None and w_dead is not None:
            moves.append(hit[(np.abs(w_dead - intact) > estimator[1]).any(axis=1)])
    worst = int(np.argmin(per))
    rows.append(_detect("dead taxel (each in turn)", len(v) * v.shape[1], float(np.mean(per)),
                        f"worst {held_out.taxel_names[worst]} {per[worst]:.0%}"))
    n_moved = sum(len(h) for h in moves)
    if n_moved:
        share = [float(h.mean()) if len(h) else float("nan") for h in moves]
        low = int(np.nanargmin(share))
        rows.append(_detect("  where it moves the estimate > its RMSE", n_moved,
                            float(np.concatenate(moves).mean()),
                            f"{n_moved / (len(v) * v.shape[1]):.0%} of them; worst "
                            f"{held_out.taxel_names[low]} {share[low]:.0%}"))
    for dv in drifts:
        per = []
        for k in range(v.shape[1]):
            for sign in (1.0, -1.0):
                moved = v.copy()
                moved[:, k] += sign * dv
                per.append(float(hits(moved).mean()))
        rows.append(_detect(f"drifting taxel (±{dv * 1e3:.0f} mV, each in turn)",
                            len(v) * v.shape[1] * 2, float(np.mean(per)),
                            f"worst {min(per):.0%}"))
    if offset is not None:
        rows.append(_detect("contact centre ≥ 3 mm off", len(offset),
                            float(hits(offset.taxel_v).mean())))
    if beyond is not None:
        sel = beyond_rows(beyond, train_wrench)
        rows.append(_detect("loads beyond the training ranges (> 10 %)", int(sel.sum()),
                            float(hits(beyond.taxel_v[sel]).mean())
                            if sel.any() else float("nan")))
    if conditions is not None:
        cond = conditions.summary.get("conditions", {})
        p_kpa = float(cond.get("pressure_kpa", float("nan")))
        t_c = float(cond.get("temperature_c", float("nan")))
        volts = float(hits(conditions.taxel_v).mean())
        if isinstance(check, NoveltyCheck) and check.pressure_kpa is not None:
            out = ~check.conditions_ok(np.full(len(conditions), p_kpa * 1e3),
                                       np.full(len(conditions), t_c))
            rate = float(out.mean())
            note = (f"{p_kpa:g} kPa / {t_c:g} °C against the card's "
                    f"{check.pressure_kpa} kPa, {check.temperature_c} °C; the taxel "
                    f"volts alone flag {volts:.0%}")
        else:
            rate, note = volts, "the card has no conditions: taxel volts only"
        rows.append(_detect("pressure or temperature beyond the training's", len(conditions),
                            rate, note))
    return rows


def format_table(rows: Sequence[NoveltyRow]) -> str:
    head = f"{'case':<48}{'samples':>9}{'flagged':>9}{'target':>8}  ok"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r.novelty:<48}{r.rows:>9}{r.flagged:>9.1%}{r.target:>8}  "
                     f"{'pass' if r.ok else 'FAIL'}" + (f"  ({r.note})" if r.note else ""))
    return "\n".join(lines)


@dataclass(frozen=True)
class DetectorCost:
    samples: int
    chunk: int
    us_without: float  # pipeline µs a sample, flags.ood off
    us_with: float  # … on (the card's detector)

    @property
    def ratio(self) -> float:
        return self.us_with / self.us_without

    def line(self) -> str:
        return (f"pipeline cost ({self.samples} samples of node 0 in calls of {self.chunk}, "
                f"one run, interleaved): {self.us_without:.1f} µs a sample without the "
                f"detector, {self.us_with:.1f} with it: ×{self.ratio:.3f}")


def pipeline_cost(model: str | Path, log: str | Path, samples: int = 20000, chunk: int = 16,
                  repeats: int = 3) -> DetectorCost:
    """The gateway's pipeline over ``samples`` of a log's node 0, in live-sized calls of
    ``chunk``, with the model and without and with its OOD detector: alternating runs,
    the best of ``repeats`` each (the machine's other load falls on both alike)."""
    import time
    from dataclasses import replace

    from seaskin_gateway.config_files import load_gateway_config
    from seaskin_gateway.core.pipeline import FingerModel, Pipeline
    from seaskin_gateway.logs import read_samples
    from seaskin_gateway.onnx_session import open_estimator

    cfg = load_gateway_config(None)
    finger = cfg.fingers[0]
    cfg = replace(cfg, fingers=(finger,))
    _, check = load_check(model)
    est = open_estimator(model, [finger.skin], batch=4096)
    got = read_samples(log).samples
    s = got.select(got.node == finger.node)
    s = s.select(np.arange(len(s)) < samples)
    cuts = [s.select(slice(i, i + chunk)) for i in range(0, len(s), chunk)]
    best = {False: np.inf, True: np.inf}
    for _ in range(repeats):
        for on in (False, True):
            c = replace(cfg, flags=replace(cfg.flags, ood=on))
            pipe = Pipeline(c, FingerModel(est.run, check))
            t0 = time.perf_counter()
            for part in cuts:
                pipe.process(part)
            best[on] = min(best[on], time.perf_counter() - t0)
    n = max(len(s), 1)
    return DetectorCost(len(s), chunk, best[False] / n * 1e6, best[True] / n * 1e6)
