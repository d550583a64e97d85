"""A calibration dataset in memory and on disk.

On disk a dataset is a folder holding ``dataset.npz`` (the arrays) and ``summary.json``
(where it came from, what was kept and dropped). Each row is one equilibrated hold
sample: baseline-subtracted taxel volts in the skin's taxel order, the reference wrench
(fx, fy, fz in N, τz in N·m) and the id of the load (trial) it belongs to.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import DataError
from seaskin_gateway.core.modelcard import OUTPUT_AXES

ARRAYS_FILE = "dataset.npz"
SUMMARY_FILE = "summary.json"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class Dataset:
    """Rows of (taxel volts, wrench, trial id). Arrays are never modified in place."""

    taxel_v: npt.NDArray[np.float64]  # (N, n_taxels) baseline-subtracted volts
    wrench: npt.NDArray[np.float64]  # (N, 4) fx, fy, fz [N], tz [N·m]
    trial: npt.NDArray[np.int64]  # (N,) load id
    t: npt.NDArray[np.float64]  # (N,) sample time on the CAN log's clock
    taxel_names: tuple[str, ...]
    summary: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.trial)
        if self.taxel_v.ndim != 2 or self.taxel_v.shape != (n, len(self.taxel_names)):
            raise DataError(f"taxel_v has shape {self.taxel_v.shape}, expected "
                            f"({n}, {len(self.taxel_names)})")
        if self.wrench.shape != (n, len(OUTPUT_AXES)):
            raise DataError(f"wrench has shape {self.wrench.shape}, expected ({n}, 4)")
        if self.t.shape != (n,):
            raise DataError(f"t has shape {self.t.shape}, expected ({n},)")

    def __len__(self) -> int:
        return len(self.trial)

    @property
    def trials(self) -> npt.NDArray[np.int64]:
        return np.unique(self.trial)

    def take(self, rows: npt.NDArray[np.intp] | npt.NDArray[np.bool_]) -> Dataset:
        """The rows selected by an index or mask, as a new dataset."""
        return Dataset(self.taxel_v[rows], self.wrench[rows], self.trial[rows], self.t[rows],
                       self.taxel_names, dict(self.summary))

    def of_trials(self, trials: npt.ArrayLike) -> Dataset:
        return self.take(np.isin(self.trial, np.asarray(trials)))


def save_dataset(ds: Dataset, folder: str | Path) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(folder / ARRAYS_FILE, taxel_v=ds.taxel_v, wrench=ds.wrench,
                        trial=ds.trial, t=ds.t, taxel_names=np.asarray(ds.taxel_names))
    summary = {"format_version": FORMAT_VERSION, "rows": len(ds),
               "trials": len(ds.trials), "taxels": list(ds.taxel_names),
               "axes": list(OUTPUT_AXES), "units": {"taxel_v": "V", "fx": "N", "fy": "N",
                                                    "fz": "N", "tz": "N*m"},
               **ds.summary}
    (folder / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return folder


def load_dataset(path: str | Path) -> Dataset:
    """Load a dataset folder (or its ``dataset.npz``); errors say what is wrong."""
    p = Path(path)
    arrays = p / ARRAYS_FILE if p.is_dir() else p
    if not arrays.exists():
        raise DataError(f"{path}: no dataset here (expected {ARRAYS_FILE}); build one with "
                        "`seaskin-host dataset build`")
    try:
        with np.load(arrays, allow_pickle=False) as z:
            missing = {"taxel_v", "wrench", "trial", "t", "taxel_names"} - set(z.files)
            if missing:
                raise DataError(f"{arrays}: not a seaskin dataset (lacks {sorted(missing)})")
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise DataError(f"{arrays}: unreadable dataset: {exc}") from None
    summary_path = arrays.parent / SUMMARY_FILE
    summary: dict[str, Any] = {}
    if summary_path.exists():
        try:
            summary = json.loads(summary_path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise DataError(f"{summary_path}: unreadable summary: {exc}") from None
    if len(data["trial"]) == 0:
        raise DataError(f"{arrays}: the dataset is empty")
    return Dataset(data["taxel_v"].astype(np.float64), data["wrench"].astype(np.float64),
                   data["trial"].astype(np.int64), data["t"].astype(np.float64),
                   tuple(str(s) for s in data["taxel_names"]), summary)


#: Trial ids of the k-th dataset combined are offset by k × this (ids stay unique).
TRIAL_STRIDE = 1_000_000


def combine_datasets(datasets: list[Dataset]) -> Dataset:
    """Several datasets as one (e.g. testbeds of many skins): rows concatenated, the k-th
    dataset's trial ids offset by k × :data:`TRIAL_STRIDE`; the summary lists each
    dataset's source and conditions under ``parts``."""
    if not datasets:
        raise DataError("no datasets to combine")
    names = datasets[0].taxel_names
    for k, ds in enumerate(datasets):
        if ds.taxel_names != names:
            raise DataError(f"dataset {k + 1} has taxels {list(ds.taxel_names)}, the first "
                            f"{list(names)}: datasets of one model must share a skin layout")
        if len(ds.trials) and (ds.trials.min() < 0 or ds.trials.max() >= TRIAL_STRIDE):
            raise DataError(f"dataset {k + 1}: trial ids must be in [0, {TRIAL_STRIDE})")
    if len(datasets) == 1:
        return datasets[0]
    parts = [{"source": ds.summary.get("source", {}),
              "conditions": ds.summary.get("conditions", {}), "rows": len(ds),
              "trials": len(ds.trials)} for ds in datasets]
    return Dataset(np.concatenate([d.taxel_v for d in datasets]),
                   np.concatenate([d.wrench for d in datasets]),
                   np.concatenate([d.trial + k * TRIAL_STRIDE for k, d in enumerate(datasets)]),
                   np.concatenate([d.t for d in datasets]), names,
                   {"parts": parts})
