"""Drifting taxels from the gateway's own baseline (``core.baseline.baseline_inconsistency``).

A taxel whose zero walks is followed by the gateway's baseline in free time (so its Ṽ,
which the OOD detector sees, stays near zero: a per-sample test cannot find it), while
the other taxels' baselines move only with pressure and temperature, along patterns
common to the skin. :func:`fit_patterns` finds those patterns from the baselines of a
clean run of the skin (a dive, or a chamber run through pressures and temperatures);
:func:`drift_alarm` flags the samples where one taxel's baseline has moved more than
``limit_v`` beyond what they explain. :func:`replay_baselines` and
:func:`card_with_patterns` put the patterns in a model card (``seaskin-host models
patterns``), where the gateway flags ``taxel_drift`` from them."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.baseline import baseline_inconsistency
from seaskin_gateway.core.errors import DataError
from seaskin_gateway.core.gateway_config import GatewayConfig
from seaskin_gateway.core.modelcard import ModelCard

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


def replay_baselines(log: Path, cfg: GatewayConfig, node: int,
                     ) -> tuple[FloatArray, FloatArray, str]:
    """The gateway's baselines of ``node``'s finger (``cfg``'s) over a CAN log: its
    sample times, its drift baseline [N, n] (the Pipeline's ``last_baseline.drift_v``,
    what the ``taxel_drift`` flag tests; no model needed) and the serial its skin sent
    ('' if none)."""
    from seaskin_gateway.core.assemble import Assembler
    from seaskin_gateway.core.framebatch import BatchDecoder
    from seaskin_gateway.core.pipeline import FingerModel, Pipeline
    from seaskin_gateway.logs import CanLog
    from seaskin_gateway.replay import turns

    fingers = tuple(f for f in cfg.fingers if f.node == node)
    if not fingers:
        raise DataError(f"no finger on node {node} in the gateway config "
                          f"(nodes {sorted(f.node for f in cfg.fingers)}); pass --node")
    one = replace(cfg, fingers=fingers[:1])
    pipe = Pipeline(one, FingerModel(lambda im: np.zeros((im.shape[0], 4))))
    asm = Assembler(pipe.icd, window=cfg.bus.window, gap_s=cfg.bus.gap_s)
    ts, v0s, serials = [], [], [""]

    def take_serial(_depth: object) -> None:
        serials[0] = next((s.serial for s in asm.take_serials() if s.node == node),
                          serials[0])

    for out in turns(CanLog(log), asm, BatchDecoder(pipe.icd), pipe, before=take_serial):
        if len(out) and pipe.last_baseline is not None:
            ts.append(out.t)
            v0s.append(pipe.last_baseline.drift_v)
    serial = serials[0]
    if not ts:
        return np.zeros(0), np.zeros((0, pipe.baselines.n)), serial
    return np.concatenate(ts), np.concatenate(v0s), serial


def card_with_patterns(card: ModelCard, t: FloatArray, baseline_v: FloatArray,
                       tare_s: float, fitted_from: str, limit_v: float = LIMIT_V,
                       ) -> ModelCard:
    """``card`` with ``input_stats["baseline_patterns"]`` fitted from a clean run's
    drift baselines (``t``, ``baseline_v``: :func:`replay_baselines`); DataError when the run
    is too short or its own baselines leave the fitted patterns (not clean)."""
    d, i0 = since_tare(t, baseline_v, tare_s)
    if t.shape[0] - i0 < 100:
        raise DataError(f"{fitted_from}: {t.shape[0]} samples of the node, too few to fit "
                        "the baseline patterns (a whole clean dive or chamber run is needed)")
    patterns = fit_patterns(d[i0:])
    alarm, taxel = drift_alarm(d[i0:], patterns, limit_v)
    if alarm.any():
        first = int(np.flatnonzero(alarm)[0]) + i0
        raise DataError(f"{fitted_from}: not a clean run: taxel {int(taxel[first - i0])}'s "
                        f"baseline leaves the fitted patterns by more than "
                        f"{limit_v * 1e3:g} mV at t {float(t[first]):.1f} s")
    stats = dict(card.input_stats)
    stats["baseline_patterns"] = {"patterns": patterns.tolist(), "limit_v": limit_v,
                                  "fitted_from": fitted_from}
    return replace(card, input_stats=stats)
