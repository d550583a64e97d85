"""Flags on every wrench, as bit masks over arrays of samples.

Bit i is ``list(Flag)[i]`` (:class:`seaskin_gateway.core.types.Flag`). Which condition
sets which flag:

=====================  ================================================================
``saturated``          a channel wired to a taxel has its SAT bit set in the sample
``overload``           |fx|, |fy|, |fz| or |tz| (raw) beyond ``[limits]``
``stale``              more than ``flags.stale_s`` since the finger's previous sample
``baseline_unsettled`` no settled baseline yet, or within a pressure transient
``depth_unknown``      no DEPTH frame within ``flags.depth_timeout_s``, or it reports a fault
``out_of_distribution`` in contact: the card's OOD score of Ṽ (``core/novelty.py``) beyond
                       its threshold, or the model's estimate beyond the card's calibrated
                       loads (``ood.estimate_range``), held over ``flags.ood_window_s``;
                       never at rest
``sensor_fault``       the node's last SKIN_STATUS has error bits, or DEPTH's fault bit
``contact``            the contact detector says the skin is loaded
``no_model``           no model is loaded for the finger's skin: the wrench is NaN
``taxel_drift``        the card has ``input_stats.baseline_patterns`` (with one model for
                       every finger: on a skin the card names): some taxel's baseline move
                       since the last tare is more than ``limit_v`` off the skin's common
                       patterns (:class:`.baseline.DriftCheck`)
``taxel_stuck``        some taxel wired to the finger has read the exact same value for
                       ``flags.stuck_s`` (:class:`.stuck.StuckTaxels`); the first change
                       clears it
=====================  ================================================================
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import ModelError
from .types import Flag

ORDER: tuple[Flag, ...] = tuple(Flag)
BIT: dict[Flag, int] = {f: 1 << i for i, f in enumerate(ORDER)}
MaskArray = npt.NDArray[np.int64]
_NAMES_CACHE: dict[int, list[str]] = {}


def mask_of(flags: Iterable[Flag]) -> int:
    m = 0
    for f in flags:
        m |= BIT[f]
    return m


def names(mask: int) -> list[str]:
    """Flag names set in ``mask``, in :class:`Flag` order (cached: few masks occur)."""
    out = _NAMES_CACHE.get(mask)
    if out is None:
        out = [f.value for f in ORDER if mask & BIT[f]]
        _NAMES_CACHE[mask] = out
    return out


def flags_of(mask: int) -> frozenset[Flag]:
    return frozenset(f for f in ORDER if mask & BIT[f])


def set_where(mask: MaskArray, cond: Any, flag: Flag) -> None:
    mask |= np.where(cond, BIT[flag], 0).astype(np.int64)


class OodCheck:
    """Mahalanobis distance of taxel volts from the model card's ``input_stats``.

    ``estimate_lo`` / ``estimate_hi`` (fx, fy, fz, tz; None: not checked): the bounds
    past which the model's own estimate is out of distribution (:meth:`outside`)."""

    estimate_lo: npt.NDArray[np.float64] | None = None
    estimate_hi: npt.NDArray[np.float64] | None = None

    def __init__(self, mean: Any, cov_inv: Any, threshold: float) -> None:
        self.mean = np.asarray(mean, dtype=np.float64)
        self.cov_inv = np.asarray(cov_inv, dtype=np.float64)
        self.threshold = float(threshold)

    @staticmethod
    def from_stats(stats: Mapping[str, Any], n_taxels: int, where: str) -> OodCheck | None:
        """None when the card has no OOD statistics; ModelError when they are malformed.

        With ``input_stats["ood"]`` (cards from this version on) the check is the combined
        detector of :mod:`.novelty`, its threshold set for the card's false-alarm
        ``rate``; without it, the Mahalanobis distance alone against ``ood_threshold``.
        """
        if "ood_cov_inv" not in stats or "mean" not in stats:
            return None
        try:
            if "ood" in stats:
                from .novelty import NoveltyCheck

                check: OodCheck = NoveltyCheck(stats["ood"], stats["mean"], stats["ood_cov_inv"])
            else:
                check = OodCheck(stats["mean"], stats["ood_cov_inv"],
                                 stats.get("ood_threshold", 5.0))
        except (TypeError, ValueError, KeyError) as exc:
            raise ModelError(f"{where}: input_stats unusable: {exc!s}") from None
        if check.mean.shape != (n_taxels,) or check.cov_inv.shape != (n_taxels, n_taxels):
            raise ModelError(f"{where}: input_stats must be over {n_taxels} taxels "
                             f"(mean {check.mean.shape}, ood_cov_inv {check.cov_inv.shape})")
        return check

    def distance(self, taxel_v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        d = taxel_v - self.mean  # dᵀ Σ⁻¹ d per row (a three-operand einsum is 4× slower)
        return np.asarray(np.sqrt(np.maximum(np.einsum("ij,ij->i", d @ self.cov_inv, d), 0)))

    def beyond_range(self, wrench: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_] | None:
        """Rows whose estimate (fx, fy, fz, tz) lies outside the card's bounds; None when
        the card states none."""
        if self.estimate_lo is None or self.estimate_hi is None:
            return None
        w = np.asarray(wrench, dtype=np.float64)
        return np.asarray(((w < self.estimate_lo) | (w > self.estimate_hi)).any(axis=1))

    def outside(self, taxel_v: npt.NDArray[np.float64],
                wrench: npt.NDArray[np.float64] | None = None) -> npt.NDArray[np.bool_]:
        """Out of distribution per row: the score of Ṽ past the threshold, or (with the
        rows' ``wrench``) the estimate outside the card's bounds."""
        hit = np.asarray(self.distance(taxel_v) > self.threshold)
        far = None if wrench is None else self.beyond_range(wrench)
        return hit if far is None else hit | far
