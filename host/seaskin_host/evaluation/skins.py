"""A generic model on skins it never saw: as is, after a short per-skin fit, and
against a full per-skin calibration, all scored on the same held-out trials of each skin.

For each skin's dataset: the split by trial of ``seaskin-host train`` (same seed and
fractions); the short fit takes ``n_fit`` random loads of its training trials, or the
loads of a separate run of that skin (``fit_sets``: e.g. the testbed's designed set,
``seaskin-sim testbed --design corners``); the full calibration trains a CNN from
scratch on all of its training trials.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from seaskin_gateway.core.errors import DataError

from ..dataset.store import Dataset
from ..training.adapt import adapt
from ..training.export import load_torch
from ..training.fit import predict
from ..training.inputs import feature_map_for, images
from ..training.linear import fit_linear
from ..training.metrics import Scores, score
from ..training.pipeline import TrainOptions, train_cnn
from ..training.split import Split, split_by_trial


@dataclass(frozen=True)
class SkinRow:
    skin: str
    model: str  # "generic", "short fit (input, 20 loads)", "full calibration (210 loads)"
    scores: Scores


def skin_name(ds: Dataset, k: int) -> str:
    src = ds.summary.get("source", {})
    serial = src.get("serial") if isinstance(src, dict) else None
    return str(serial or ds.summary.get("conditions", {}).get("serial") or f"skin {k + 1}")


def study(generic: str | Path, skins: Sequence[Dataset], n_fit: int = 20,
          methods: Sequence[str] = ("linear",), full: bool = True,
          opts: TrainOptions | None = None, names: Sequence[str] | None = None,
          fit_sets: Sequence[Dataset] | None = None) -> list[SkinRow]:
    """Rows per skin: the generic model, each short-fit method, the skin's own linear
    calibration matrix from the same few loads (no generic model), and (``full``) a CNN
    calibrated on all of the skin's training trials; all on the skin's test trials.
    ``fit_sets`` (one per skin): the short fit's loads, instead of ``n_fit`` random ones."""
    opts = opts if opts is not None else TrainOptions()
    if fit_sets is not None and len(fit_sets) != len(skins):
        raise DataError(f"{len(fit_sets)} short-fit datasets for {len(skins)} skins: give "
                        "one per skin, in the same order")
    base, _ = load_torch(generic)
    rows: list[SkinRow] = []
    for k, ds in enumerate(skins):
        name = names[k] if names else skin_name(ds, k)
        fm = feature_map_for(ds)
        split = split_by_trial(ds, opts.test, opts.val, opts.split_seed)
        pool = np.concatenate([split.train.trials, split.val.trials])
        if fit_sets is not None:
            few = fit_sets[k]
            design = few.summary.get("conditions", {}).get("design", "random")
            kind = f", {design} run" if design != "random" else ", own run"
        elif len(pool) < n_fit:
            raise DataError(f"{name}: {len(pool)} training trials, fewer than --short-fit "
                            f"{n_fit}")
        else:
            few = ds.of_trials(np.random.default_rng(opts.split_seed).permutation(pool)[:n_fit])
            kind = ""
        n_few = len(few.trials)
        x_test = images(fm, split.test)
        rows.append(SkinRow(name, "generic", score(split.test.wrench, predict(base, x_test))))
        for method in methods:
            fitted, _ = adapt(base, images(fm, few), few.wrench,
                              replace(opts.adapt, method=method), opts.fit, few.trial)
            rows.append(SkinRow(name, f"short fit ({method}, {n_few} loads{kind})",
                                score(split.test.wrench, predict(fitted, x_test))))
        own = fit_linear(few.taxel_v, few.wrench)
        rows.append(SkinRow(name, f"own linear matrix ({n_few} loads{kind})",
                            score(split.test.wrench, own.predict(split.test.taxel_v))))
        if full:
            cnn = train_cnn(Split(split.train, split.val, split.test), fm,
                            replace(opts, fit=replace(opts.fit, label=f"full {name}")))
            rows.append(SkinRow(name, f"full calibration ({len(split.train.trials)} loads)",
                                cnn.scores))
    return rows


def format_rows(rows: Sequence[SkinRow]) -> str:
    head = f"{'skin':<12}{'model':<43}" + "".join(f"{'R² ' + a:>9}" for a in
                                                  ("fx", "fy", "fz", "tz"))
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r.skin:<12}{r.model:<43}" + "".join(
            f"{r.scores.r2[a]:>9.4f}" for a in ("fx", "fy", "fz", "tz")))
    return "\n".join(lines)


def worst(rows: Sequence[SkinRow], model_prefix: str) -> float:
    """The lowest R² over the four axes and every skin, of the rows of one kind."""
    vals = [min(r.scores.r2.values()) for r in rows if r.model.startswith(model_prefix)]
    return float(min(vals)) if vals else float("nan")
