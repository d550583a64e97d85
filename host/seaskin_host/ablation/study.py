"""Run the ablation: one CNN per configuration on one split; compare with Table 4.1."""

from __future__ import annotations

import csv
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from seaskin_gateway.core.modelcard import OUTPUT_AXES

from ..dataset.store import Dataset
from ..training.inputs import feature_map_for
from ..training.metrics import Scores
from ..training.pipeline import TrainOptions, train_cnn
from ..training.split import split_by_trial
from .configs import CONFIGURATIONS, TORQUE_GROUPS, Configuration

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AblationRow:
    config: Configuration
    scores: Scores
    seconds: float


@dataclass(frozen=True)
class PatternCheck:
    claim: str
    holds: bool
    detail: str


def run_ablation(ds: Dataset, opts: TrainOptions,
                 configs: Sequence[Configuration] = CONFIGURATIONS,
                 skin: str | Path | None = None,
                 on_row: Callable[[AblationRow], None] | None = None) -> list[AblationRow]:
    fm = feature_map_for(ds, skin)
    split = split_by_trial(ds, opts.test, opts.val, opts.split_seed)
    rows = []
    for i, c in enumerate(configs):
        label = f"[{i + 1}/{len(configs)}] {c.name}"
        trained = train_cnn(split, fm, replace(opts, fit=replace(opts.fit, label=label)),
                            keep=c.keep(ds.taxel_names))
        row = AblationRow(c, trained.scores, trained.fit.seconds)
        rows.append(row)
        log.info("%s: R² %s", c.name, {k: round(v, 4) for k, v in trained.scores.r2.items()})
        if on_row is not None:
            on_row(row)
    return rows


def check_pattern(rows: Sequence[AblationRow]) -> list[PatternCheck]:
    """The dissertation's three findings, checked on our rows (when present)."""
    by = {r.config.name: r for r in rows}
    checks = []
    singles = [n for n in ("Distal only", "On-axis only", "Normal only", "Off-axis only")
               if n in by]

    def best(names: Sequence[str], axis: str) -> str:
        return max(names, key=lambda n: by[n].scores.r2[axis])

    if len(singles) > 1:
        b = best(singles, "fy")
        checks.append(PatternCheck("Distal only is best on fy (single-group configs)",
                                   b == "Distal only", f"best on fy: {b}"))
        b = best(singles, "fx")
        checks.append(PatternCheck("On-axis only is best on fx (single-group configs)",
                                   b == "On-axis only", f"best on fx: {b}"))
    for group in TORQUE_GROUPS:
        names = [n for n in group if n in by]
        if len(names) < 2:
            continue
        b = best(names, "tz")
        off = next(n for n in names if n.startswith("Off-axis"))
        vals = ", ".join(f"{n} {by[n].scores.r2['tz']:.4f}" for n in names)
        checks.append(PatternCheck(f"{off} is best on τz among {len(names)}",
                                   b == off, vals))
    return checks


CSV_FIELDS = ["configuration", "taxels"] + [f"r2_{a}" for a in OUTPUT_AXES] + ["r2_mean"] + \
    [f"published_r2_{a}" for a in OUTPUT_AXES] + ["published_r2_mean", "seconds"]


def write_csv(rows: Sequence[AblationRow], path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(CSV_FIELDS)
        for r in rows:
            pub = r.config.published_r2
            w.writerow([r.config.name, " ".join(r.config.taxels)]
                       + [f"{r.scores.r2[a]:.4f}" for a in OUTPUT_AXES]
                       + [f"{r.scores.mean_r2:.4f}"] + [f"{v:.3f}" for v in pub]
                       + [f"{sum(pub) / len(pub):.3f}", f"{r.seconds:.1f}"])
    return path


def format_table(rows: Sequence[AblationRow]) -> str:
    """Ours / published R² per axis, one configuration a line."""
    head = f"{'configuration':<28}" + "".join(f"{a + ' ours/pub':>17}" for a in OUTPUT_AXES) \
        + f"{'mean ours/pub':>17}"
    lines = [head, "-" * len(head)]
    for r in rows:
        pub = r.config.published
        cells = [f"{r.scores.r2[a]:>8.3f}/{pub[a]:<6.3f}  " for a in OUTPUT_AXES]
        mean_pub = sum(pub.values()) / len(pub)
        lines.append(f"{r.config.name:<28}" + "".join(f"{c:>17}" for c in cells)
                     + f"{r.scores.mean_r2:>8.3f}/{mean_pub:<6.3f}  ")
    return "\n".join(lines)
