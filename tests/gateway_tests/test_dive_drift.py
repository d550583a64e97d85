"""A drifting taxel found in the gateway's own baseline (core/baseline.py
``baseline_inconsistency``, host/seaskin_host/evaluation/drift.py): on simulated dives
of one skin, the common patterns fitted from one clean dive explain another clean
dive's baselines to within the limit (no alarm), and not a taxel whose zero walks
(the simulator's ``drift`` fault): alarmed, on that taxel, once it has walked 30 mV."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.pipeline import FingerModel, Pipeline
from seaskin_host.evaluation.drift import LIMIT_V, drift_alarm, fit_patterns, since_tare

from gateway_tests.dive import dive_scenario, run, simulate

RATE = 100.0
SERIAL = "DR-0030"
DRIFT_START_S, DRIFT_MV_S, CHANNEL = 8.0, 1.5, 3


@cache
def baselines(seed: int, drift: bool) -> tuple[np.ndarray, np.ndarray]:
    import tempfile

    scen = dive_scenario(depth_m=40.0, descent_m_s=2.0, fingers=1, grasps=2, settle_s=4.0,
                         surface_s=2.0, seed=seed)
    faults = ([f"drift:channel={CHANNEL},start={DRIFT_START_S},mv_s={DRIFT_MV_S}"]
              if drift else [])
    dive = simulate(scen, seed=seed, serial=SERIAL, rate_hz=RATE, faults=faults)
    cfg = Path(tempfile.mkdtemp()) / "gw.toml"
    cfg.write_text(f'[[finger]]\nname = "a"\nnode = 0\n[filter]\nrate_hz = {RATE}\n')
    pipe = Pipeline(load_gateway_config(cfg), FingerModel(lambda im: np.zeros((len(im), 4))))
    out, _ = run(pipe, [dive.frames])
    return out.t, out.baseline_v


def test_a_clean_dive_s_baselines_are_explained_and_a_drifting_taxel_s_are_not() -> None:
    t, b = baselines(1, False)
    d, i0 = since_tare(t, b)
    assert np.abs(d[i0:]).max() > 3 * LIMIT_V  # the baselines do move, a lot, in a dive
    patterns = fit_patterns(d[i0:])
    t2, b2 = baselines(2, False)
    d2, j0 = since_tare(t2, b2)
    alarm, _ = drift_alarm(d2[j0:], patterns)
    assert not alarm.any()
    t3, b3 = baselines(3, True)
    d3, k0 = since_tare(t3, b3)
    alarm, taxel = drift_alarm(d3, patterns)
    walked = t3 > DRIFT_START_S + 30.0 / DRIFT_MV_S
    assert walked.sum() > 1000
    assert alarm[walked].mean() >= 0.9 and not alarm[(t3 < DRIFT_START_S) & (t3 > t3[k0])].any()
    assert (taxel[walked & alarm] == CHANNEL).all()  # the default skin: taxel i on channel i
