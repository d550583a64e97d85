"""One training loop for every torch model here: Adam, early stopping, fixed seed.

The loss is the mean squared error with each axis divided by its training standard
deviation, so τz (tens of mN·m) weighs as much as fz (N). The best weights on the
validation set are restored at the end.
"""

from __future__ import annotations

import copy
import logging
import os
import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FitConfig:
    epochs: int = 40
    batch_size: int = 256
    lr: float = 3e-3
    patience: int = 15  # epochs without validation improvement before stopping
    seed: int = 7
    threads: int = 1  # torch intra-op threads (see set_threads)
    rows_per_epoch: int = 0  # >0: each epoch trains on a fresh random subset this large
    weight_decay: float = 0.0  # AdamW decoupled weight decay
    schedule: str = "cosine"  # "cosine": anneal over `epochs`; "plateau": halve when val stalls
    progress: bool = True
    label: str = "train"


@dataclass(frozen=True)
class FitResult:
    epochs_run: int
    best_epoch: int
    best_val_loss: float
    seconds: float
    train_loss: tuple[float, ...]
    val_loss: tuple[float, ...]

    def to_json(self) -> dict[str, object]:
        return {"epochs_run": self.epochs_run, "best_epoch": self.best_epoch,
                "best_val_loss": self.best_val_loss, "seconds": round(self.seconds, 2)}


def set_threads(threads: int = 1) -> int:
    """Torch intra-op threads; 0 means one per CPU.

    The default is one: this network is small, and on a 2-core machine shared with
    other work torch's OpenMP workers spin against each other (measured here with the
    machine loaded: 6.2 s per epoch on one thread, 107 s on two).
    """
    n = threads if threads > 0 else (os.cpu_count() or 1)
    torch.set_num_threads(n)
    return n


def seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed)


def predict(model: nn.Module, x: npt.NDArray[np.floating], batch: int = 4096,
            ) -> npt.NDArray[np.float64]:
    model.eval()
    out = []
    with torch.no_grad():
        for i in range(0, len(x), batch):
            out.append(model(torch.as_tensor(x[i:i + batch], dtype=torch.float32)).numpy())
    return np.concatenate(out).astype(np.float64) if out else np.zeros((0, 4))


def fit(model: nn.Module, x_train: npt.NDArray[np.floating], y_train: npt.NDArray[np.floating],
        x_val: npt.NDArray[np.floating], y_val: npt.NDArray[np.floating],
        cfg: FitConfig = FitConfig()) -> FitResult:
    """Train ``model`` in place; returns the history. Deterministic for a given seed."""
    from tqdm import tqdm

    set_threads(cfg.threads)
    seed_everything(cfg.seed)
    xt = torch.as_tensor(x_train, dtype=torch.float32)
    yt = torch.as_tensor(y_train, dtype=torch.float32)
    xv = torch.as_tensor(x_val, dtype=torch.float32)
    yv = torch.as_tensor(y_val, dtype=torch.float32)
    inv_std = 1.0 / model.out_std  # type: ignore[operator]
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    plateau = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.5,
                                                         patience=max(1, cfg.patience // 3))
    cosine = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, cfg.epochs))
    gen = torch.Generator().manual_seed(cfg.seed)
    best = (float("inf"), 0, copy.deepcopy(model.state_dict()))
    train_hist: list[float] = []
    val_hist: list[float] = []
    start = time.perf_counter()
    bar = tqdm(range(cfg.epochs), desc=cfg.label, unit="epoch", disable=not cfg.progress,
               leave=False, dynamic_ncols=True)
    epoch = 0
    for epoch in bar:
        model.train()
        order = torch.randperm(len(xt), generator=gen)
        if 0 < cfg.rows_per_epoch < len(order):
            order = order[:cfg.rows_per_epoch]
        total = 0.0
        for i in range(0, len(order), cfg.batch_size):
            idx = order[i:i + cfg.batch_size]
            loss = (((model(xt[idx]) - yt[idx]) * inv_std) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        train_hist.append(total / len(order))
        model.eval()
        with torch.no_grad():
            val = float((((model(xv) - yv) * inv_std) ** 2).mean())
        val_hist.append(val)
        if cfg.schedule == "cosine":
            cosine.step()
        else:
            plateau.step(val)
        if val < best[0]:
            best = (val, epoch, copy.deepcopy(model.state_dict()))
        log.debug("%s epoch %d: train %.3e val %.3e", cfg.label, epoch, train_hist[-1], val)
        bar.set_postfix(train=f"{train_hist[-1]:.2e}", val=f"{val:.2e}",
                        best=f"{best[0]:.2e}@{best[1]}")
        if epoch - best[1] >= cfg.patience:
            log.info("%s: early stop at epoch %d (best %d)", cfg.label, epoch, best[1])
            break
    bar.close()
    model.load_state_dict(best[2])
    model.eval()
    return FitResult(epoch + 1, best[1], best[0], time.perf_counter() - start,
                     tuple(train_hist), tuple(val_hist))
