"""Splitting a dataset by trial: every sample of one load lands in the same part.

Samples of one hold are nearly identical, so a per-sample split (the dissertation's)
lets the test set see copies of training loads and inflates R².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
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


def split_by_trial(ds: Dataset, test: float = 0.2, val: float = 0.1, seed: int = 7) -> Split:
    """Shuffle the trial ids with ``seed`` and cut them into train / val / test."""
    if not (0 < test < 1 and 0 < val < 1 and test + val < 1):
        raise DataError(f"test ({test}) and val ({val}) fractions must be in (0, 1) and sum "
                        "to less than 1")
    trials = ds.trials
    if len(trials) < 3:
        raise DataError(f"{len(trials)} trials cannot be split into train, val and test; "
                        "record more loads")
    order = np.random.default_rng(seed).permutation(trials)
    n_test = max(1, round(test * len(order)))
    n_val = max(1, round(val * len(order)))
    if n_test + n_val >= len(order):
        raise DataError(f"{len(trials)} trials leave none to train on; record more loads")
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
