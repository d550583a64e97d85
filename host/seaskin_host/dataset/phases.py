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

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Smallest change we call a load on each axis (fx, fy, fz in N, τz in N·m), whatever
#: the reference noise: 1 % of the testbed's ranges.
LOAD_FLOOR = np.array([0.05, 0.05, 0.1, 0.3e-3])


@dataclass(frozen=True)
class PhaseConfig:
    smooth_s: float = 0.02  # moving-average window on the reference
    noise_k: float = 8.0  # load threshold = max(noise_k · noise σ, LOAD_FLOOR)
    min_load_s: float = 0.2  # shorter excursions are spikes, not loads
    bridge_s: float = 0.05  # join runs separated by less than this
    hold_rel_tol: float = 0.02  # hold: within 2 % of the plateau (or the threshold)
    min_hold_s: float = 0.5
    baseline_s: float = 0.5  # longest baseline window used
    min_baseline_s: float = 0.1
    baseline_guard_s: float = 0.05  # gap kept before the ramp-up is detected
    recover_s: float = 0.2  # skip this long after the previous ramp-down
    settle_window_s: float = 0.1  # rate of change measured across this window
    settle_rate: float = 0.03  # per second, relative to each taxel's response
    hold_guard_s: float = 0.02  # samples this close to the hold's end are not used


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
            rejected.append((a, f"less than {cfg.min_baseline_s} s unloaded before the ramp"))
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
