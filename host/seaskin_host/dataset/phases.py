"""Each load's phases from the reference wrench, and where its taxels equilibrate.

A testbed load is (1) baseline, no load → (2) ramp-up → (3) hold → (4) ramp-down
(§4.5.2). Everything here works on arrays on one timeline (the taxel samples') and does
no I/O:

* **loads** are the runs where the smoothed reference leaves its noise band on any axis
  (thresholds from the reference's own noise, estimated robustly);
* a load's **hold** is the longest stretch where every axis stays within tolerance of
  the run's plateau (the median of its middle third);
* its **baseline** is the quiet stretch just before the ramp-up (after the previous
  load's ramp-down has had time to recover);
* its **equilibrated** part is the end of the hold from where every taxel's smoothed
  rate of change stays below ``settle_rate`` × its response size (creep has died down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import DataError

FloatArray = npt.NDArray[np.float64]

#: Smallest change we call a load on each axis (fx, fy, fz in N, τz in N·m), whatever
#: the reference noise: 1 % of the testbed's ranges.
LOAD_FLOOR = np.array([0.05, 0.05, 0.1, 0.3e-3])


#: Every phase timing and tolerance, with its meaning (the CLI's options are made from
#: this table: ``--recover-s`` for ``recover_s``, …). ``(default, lower bound, strict)``:
#: a value must be above the bound (strict) or at least it.
PHASE_OPTIONS: dict[str, tuple[str, float, bool]] = {
    "smooth_s": ("moving-average window on the reference, s", 0.0, False),
    "noise_k": ("a load leaves the reference's noise band by this many noise σ", 0.0, True),
    "min_load_s": ("shorter excursions of the reference are spikes, not loads, s", 0.0, True),
    "bridge_s": ("join load runs separated by less than this, s", 0.0, False),
    "hold_rel_tol": ("hold: every axis within this fraction of the plateau", 0.0, True),
    "min_hold_s": ("shortest hold kept, s", 0.0, True),
    "baseline_s": ("longest baseline window used before a ramp, s", 0.0, True),
    "min_baseline_s": ("shortest baseline window kept, s", 0.0, True),
    "baseline_guard_s": ("gap left between the baseline and the detected ramp-up, s",
                         0.0, False),
    "recover_s": ("time skipped after the previous ramp-down before the baseline, s",
                  0.0, False),
    "settle_window_s": ("taxel rate of change measured across this window, s", 0.0, True),
    "settle_rate": ("settled when every taxel changes by less than this fraction of its "
                    "response per second", 0.0, True),
    "hold_guard_s": ("samples this close to the hold's end are not used, s", 0.0, False),
}


@dataclass(frozen=True)
class PhaseConfig:
    """Phase timings and tolerances (see :data:`PHASE_OPTIONS`); checked on creation."""

    smooth_s: float = 0.02
    noise_k: float = 8.0  # load threshold = max(noise_k · noise σ, LOAD_FLOOR)
    min_load_s: float = 0.2
    bridge_s: float = 0.05
    hold_rel_tol: float = 0.02  # (or the load threshold, if larger)
    min_hold_s: float = 0.5
    baseline_s: float = 0.5
    min_baseline_s: float = 0.1
    baseline_guard_s: float = 0.05
    recover_s: float = 0.2
    settle_window_s: float = 0.1
    settle_rate: float = 0.03  # per second, relative to each taxel's response
    hold_guard_s: float = 0.02

    def __post_init__(self) -> None:
        for name, (_, bound, strict) in PHASE_OPTIONS.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and (value > bound if strict else value >= bound)):
                raise DataError(f"phase option {name} (--{name.replace('_', '-')}) = {value:g}: "
                                f"must be {'>' if strict else '≥'} {bound:g}")
        if self.min_baseline_s > self.baseline_s:
            raise DataError(f"phase option min_baseline_s ({self.min_baseline_s:g} s) is longer "
                            f"than baseline_s ({self.baseline_s:g} s): no baseline could pass")

    def unloaded_needed_s(self) -> float:
        """Unloaded time a load needs before its ramp for its baseline to be kept."""
        return self.recover_s + self.min_baseline_s + self.baseline_guard_s


#: What to change when loads are dropped for a reason (keyed by a word of the reason).
REMEDIES = {
    "unloaded": "shorten --recover-s, --baseline-guard-s or --min-baseline-s (a load needs "
                "recover + min-baseline + guard seconds unloaded before its ramp)",
    "holds": "lower --min-hold-s or raise --hold-rel-tol",
    "settle": "raise --settle-rate or lower --per-load",
    "no loads": "lower --noise-k or --min-load-s (is the reference the testbed's?)",
}


def remedy(reason: str) -> str | None:
    """The options to change for loads dropped (or none found) for ``reason``."""
    for key, what in REMEDIES.items():
        if key in reason:
            return what
    return None


@dataclass(frozen=True)
class LoadPhases:
    """Sample-index ranges [start, stop) of one load's phases on the taxel timeline."""

    load: int  # index of the load in the log, from 0
    baseline: tuple[int, int]
    ramp_up: tuple[int, int]
    hold: tuple[int, int]
    ramp_down: tuple[int, int]


def moving_average(x: FloatArray, n: int) -> FloatArray:
    """Centred moving average along axis 0 (edges use the samples they have)."""
    if n <= 1:
        return np.asarray(x, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    c = np.cumsum(np.vstack([np.zeros((1, *x.shape[1:])), x]), axis=0)
    lo = np.clip(np.arange(len(x)) - n // 2, 0, len(x))
    hi = np.clip(np.arange(len(x)) + (n - n // 2), 0, len(x))
    return (c[hi] - c[lo]) / (hi - lo).reshape(-1, *([1] * (x.ndim - 1)))


def noise_sigma(x: FloatArray) -> FloatArray:
    """Per-column white-noise σ from the median absolute first difference (robust to
    steps and ramps, which are rare or slow next to sample-to-sample noise)."""
    d = np.diff(np.asarray(x, dtype=np.float64), axis=0)
    med = np.median(d, axis=0)
    return np.asarray(np.median(np.abs(d - med), axis=0) / 0.6745 / np.sqrt(2.0))


def runs(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """[start, stop) of each run of True."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _bridge(spans: list[tuple[int, int]], gap: int) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for a, b in spans:
        if out and a - out[-1][1] < gap:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def find_loads(ref: FloatArray, rate_hz: float, cfg: PhaseConfig = PhaseConfig(),
               ) -> tuple[list[LoadPhases], list[tuple[int, str]]]:
    """Loads in a (N, 4) reference wrench sampled at ``rate_hz`` on the taxel timeline.

    Returns the loads found, and for each load given up, (its start index, why).
    """
    smooth = moving_average(ref, max(1, round(cfg.smooth_s * rate_hz)))
    sigma = noise_sigma(ref) / np.sqrt(max(1.0, cfg.smooth_s * rate_hz))
    thr = np.maximum(cfg.noise_k * sigma, LOAD_FLOOR)
    active = (np.abs(smooth) > thr).any(axis=1)
    spans = _bridge(runs(active), round(cfg.bridge_s * rate_hz))
    spans = [s for s in spans if s[1] - s[0] >= cfg.min_load_s * rate_hz]
    loads: list[LoadPhases] = []
    rejected: list[tuple[int, str]] = []
    prev_end = 0
    for i, (a, b) in enumerate(spans):
        third = (b - a) // 3
        plateau = np.median(smooth[a + third:b - third], axis=0)
        tol = np.maximum(cfg.hold_rel_tol * np.abs(plateau), thr)
        in_hold = (np.abs(smooth[a:b] - plateau) <= tol).all(axis=1)
        holds = runs(in_hold)
        h0, h1 = max(holds, key=lambda s: s[1] - s[0]) if holds else (0, 0)
        h0, h1 = h0 + a, h1 + a
        base_hi = a - round(cfg.baseline_guard_s * rate_hz)
        base_lo = max(prev_end + round(cfg.recover_s * rate_hz),
                      base_hi - round(cfg.baseline_s * rate_hz))
        prev_end = b
        if h1 - h0 < cfg.min_hold_s * rate_hz:
            rejected.append((a, f"reference never holds steady for {cfg.min_hold_s} s "
                                f"(longest {(h1 - h0) / rate_hz:.2f} s)"))
            continue
        if base_hi - base_lo < cfg.min_baseline_s * rate_hz:
            rejected.append((a, f"less than {cfg.min_baseline_s} s unloaded before the ramp "
                                f"(found {max(0, base_hi - base_lo) / rate_hz:.2f} s after "
                                f"recover_s {cfg.recover_s} s)"))
            continue
        loads.append(LoadPhases(i, (base_lo, base_hi), (a, h0), (h0, h1), (h1, b)))
    return loads, rejected


def equilibrated(taxel_v: FloatArray, baseline: FloatArray, noise: FloatArray,
                 rate_hz: float, cfg: PhaseConfig = PhaseConfig()) -> int | None:
    """Where, within one hold's (M, n_taxels) taxel volts, the taxels have settled.

    Returns the index from which every taxel's smoothed rate of change stays below
    ``settle_rate`` of its response size per second (or a noise floor), or None if the
    hold ends first.
    """
    m = len(taxel_v)
    w = max(2, round(cfg.settle_window_s * rate_hz))
    if m <= w + 1:
        return None
    smooth = moving_average(taxel_v, w)
    rate = np.abs(smooth[w:] - smooth[:-w]) * rate_hz / w  # V/s, aligned to the start
    response = np.abs(smooth[-w:].mean(axis=0) - baseline)
    floor = 6.0 * np.sqrt(2.0 / w) * noise * rate_hz / w  # 6 σ of what noise alone gives
    tol = np.maximum(cfg.settle_rate * response, floor)
    ok = (rate <= tol).all(axis=1)
    bad = np.flatnonzero(~ok)
    start = 0 if bad.size == 0 else int(bad[-1]) + 1
    if start >= len(ok):
        return None
    return start
