"""Drifting taxels from the gateway's own baseline (``core.baseline.baseline_inconsistency``).

A taxel whose zero walks is followed by the gateway's baseline in free time (so its Ṽ,
which the OOD detector sees, stays near zero: a per-sample test cannot find it), while
the other taxels' baselines move only with pressure and temperature, along patterns
common to the skin. :func:`fit_patterns` finds those patterns from the baselines of a
clean run of the skin (a dive, or a chamber run through pressures and temperatures);
:func:`drift_alarm` flags the samples where one taxel's baseline has moved more than
``limit_v`` beyond what they explain."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.baseline import baseline_inconsistency

FloatArray = npt.NDArray[np.float64]
PATTERNS = 2  # pressure and temperature: the simulated skins' clean dives are rank 2
LIMIT_V = 0.020


def since_tare(t: FloatArray, baseline_v: FloatArray, tare_s: float = 1.0,
               ) -> tuple[FloatArray, int]:
    """V₀ − V₀ at ``tare_s`` after the first sample, and that sample's index."""
    i0 = int(np.searchsorted(t, t[0] + tare_s))
    return np.asarray(baseline_v - baseline_v[i0]), i0


def fit_patterns(delta_v: FloatArray, k: int = PATTERNS) -> FloatArray:
    """[n, k] orthonormal: the ``k`` directions of largest move of a clean run's
    baselines (``delta_v`` since tare)."""
    _, _, vt = np.linalg.svd(np.asarray(delta_v, dtype=np.float64), full_matrices=False)
    return np.asarray(vt[:k].T)


def drift_alarm(delta_v: FloatArray, patterns: FloatArray, limit_v: float = LIMIT_V,
                ) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.intp]]:
    """Per sample: whether some taxel's unexplained move exceeds ``limit_v``, and the
    taxel with the largest."""
    r = np.abs(baseline_inconsistency(delta_v, patterns))
    return np.asarray((r > limit_v).any(axis=1)), np.asarray(r.argmax(axis=1))
