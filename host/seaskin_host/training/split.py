"""Splitting a dataset by trial: every sample of one load lands in the same part.

Samples of one hold are nearly identical, so a per-sample split (the dissertation's)
lets the test set see copies of training loads and inflates R².

A run whose first loads are a design (``seaskin-sim testbed --design corners``: its
conditions' ``designed_loads``) keeps them all in the training part: a short per-skin
fit needs every corner, and the test and validation loads come from the loads recorded
after the design.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import DataError

from ..dataset.store import Dataset


@dataclass(frozen=True)
class Split:
    train: Dataset
    val: Dataset
    test: Dataset

    def describe(self) -> dict[str, int]:
        return {"train_trials": len(self.train.trials),
                "val_trials": len(self.val.trials),
                "test_trials": len(self.test.trials),
                "train_rows": len(self.train), "val_rows": len(self.val),
                "test_rows": len(self.test)}


def designed_trials(ds: Dataset) -> npt.NDArray[np.int64]:
    """The trials of the run's designed loads (its first ``designed_loads``), or none."""
    cond = ds.summary.get("conditions", {})
    n = cond.get("designed_loads", 0) if isinstance(cond, dict) else 0
    if not isinstance(n, int) or isinstance(n, bool) or n < 0:
        raise DataError(f"the dataset's conditions.designed_loads {n!r} is not a count of "
                        "loads")
    return ds.trials[ds.trials < n]


def split_by_trial(ds: Dataset, test: float = 0.2, val: float = 0.1, seed: int = 7) -> Split:
    """Shuffle the trial ids with ``seed`` and cut them into train / val / test (the
    designed loads, if any, all train; the fractions are of all the trials)."""
    if not (0 < test < 1 and 0 < val < 1 and test + val < 1):
        raise DataError(f"test ({test}) and val ({val}) fractions must be in (0, 1) and sum "
                        "to less than 1")
    trials = ds.trials
    if len(trials) < 3:
        raise DataError(f"{len(trials)} trials cannot be split into train, val and test; "
                        "record more loads")
    designed = designed_trials(ds)
    n_test = max(1, round(test * len(trials)))
    n_val = max(1, round(val * len(trials)))
    order = np.random.default_rng(seed).permutation(np.setdiff1d(trials, designed))
    if n_test + n_val > len(order) - (0 if len(designed) else 1):  # train needs one
        if len(designed):
            raise DataError(f"{len(trials)} trials, {len(designed)} of them designed, leave "
                            f"too few after the design for {n_test} test and {n_val} "
                            "validation loads; record more loads after the design (e.g. "
                            f"--loads {len(designed) + 8} for 20 to fit)")
        raise DataError(f"{len(trials)} trials leave none to train on; record more loads")
    order = np.concatenate([order, designed])
    return Split(train=ds.of_trials(order[n_test + n_val:]),
                 val=ds.of_trials(order[n_test:n_test + n_val]),
                 test=ds.of_trials(order[:n_test]))


def held_out_of(ds: Dataset, card_split: dict[str, object]) -> Dataset:
    """The test trials of the split a model card describes, re-made from its seed."""
    try:
        seed = int(card_split["seed"])  # type: ignore[call-overload]
        test = float(card_split["test_fraction"])  # type: ignore[arg-type]
        val = float(card_split["val_fraction"])  # type: ignore[arg-type]
        rows = sum(int(card_split[k]) for k in  # type: ignore[call-overload]
                   ("train_rows", "val_rows", "test_rows"))
    except (KeyError, TypeError, ValueError):
        raise DataError("the model card does not record its split (seed, fractions, rows); "
                        "evaluate on a separate dataset instead") from None
    if rows != len(ds):
        raise DataError(f"the model was trained on {rows} rows, this dataset has {len(ds)}: "
                        "--held-out needs the dataset the model was trained on")
    return split_by_trial(ds, test, val, seed).test
