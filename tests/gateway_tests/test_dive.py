"""Contact and baseline through simulated dives, scored against the reference sensor.

Dives and grasp series the simulator makes (depths, descent speeds, grasps right after
arrival or later, water temperatures, grasp spacings, skin serials and seeds other than
those the defaults were chosen on: seed 0, SK-0001), through the real Assembler and
Pipeline. Contact against "loaded" (reference |F| > 0.3 N): F1 ≥ 0.99, release ≤ 150 ms
after every unloading, no lock-up (contact > 1 s with the reference unloaded). While
unloaded, the baseline-subtracted volts stay within the contact threshold (drift
is tracked: from 1.5 s after each unloading), and a tare is accepted whenever the finger
has been unloaded for a second.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.pipeline import Pipeline
from seaskin_gateway.modelfiles import load_card

from gateway_tests.dive import (
    LOADED_N,
    Dive,
    Output,
    chunks_of,
    dive_scenario,
    exact_taxel_volts,
    grasp_scenario,
    run,
    score,
    simulate,
)

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "seed7-cnn"
# the shipped model's held-out testbed RMSE of fx, fy, fz (N), as its card states it
TESTBED_RMSE = np.array([load_card(MODEL)[1].metrics["rmse"][a] for a in ("fx", "fy", "fz")])


def zero_estimate(images: np.ndarray) -> np.ndarray:
    return np.zeros((images.shape[0], 4))


def pipeline(tmp_path: Path, fingers: int, estimate=zero_estimate) -> Pipeline:
    cfg = tmp_path / "gw.toml"
    cfg.write_text("".join(f'[[finger]]\nname = "f{i}"\nnode = {i}\n' for i in range(fingers)))
    return Pipeline(load_gateway_config(cfg), estimate)


class TareProbe:
    """After a turn, at most every ``every_s`` of bus time: for every finger whose
    reference has been unloaded for the last second, a tare must be accepted."""

    def __init__(self, dive: Dive, every_s: float = 0.25) -> None:
        self.dive = dive
        self.every_s = every_s
        self.next_t = -np.inf
        self.tried = 0
        self.refused: list[tuple[str, float, str]] = []
        self._loaded = {k: np.linalg.norm(w[:, :3], axis=1) > LOADED_N
                        for k, w in dive.reference.wrench.items()}

    def __call__(self, pipe: Pipeline) -> None:
        for k, f in enumerate(pipe.fingers):
            if f.last_t is None or f.last_t < self.next_t or f.baseline.state != "settled":
                continue
            self.next_t = f.last_t + self.every_s
            t = self.dive.reference.t[k]
            lo, hi = np.searchsorted(t, [f.last_t - 1.0, f.last_t], side="right")
            if hi - lo < 400 or self._loaded[k][lo:hi].any():
                continue
            self.tried += 1
            r = pipe.tare(f.cfg.name)[f.cfg.name]
            if not r.applied:
                self.refused.append((f.cfg.name, f.last_t, r.reason))


def check(tmp_path: Path, dive: Dive, fingers: int = 1, turn_frames: int = 4096,
          min_tares: int = 3) -> None:
    pipe = pipeline(tmp_path, fingers)
    probe = TareProbe(dive)
    cuts = range(turn_frames, len(dive.frames), turn_frames)
    out, _ = run(pipe, chunks_of(dive.frames, cuts), on_turn=probe)
    s = score(Output.of(out), dive.reference)
    print(s.table())
    assert s.lockups == 0, s.table()
    assert s.max_release_s <= 0.15, s.table()
    assert s.f1 >= 0.99, s.table()
    assert probe.tried >= min_tares and not probe.refused, probe.refused[:3]
    for k, f in enumerate(pipe.fingers):  # drift tracked: unloaded Ṽ well inside θ
        sel = out.node == f.cfg.node
        t = out.t[sel]
        ref_t = dive.reference.t[k]
        loaded = np.linalg.norm(dive.reference.wrench[k][:, :3], axis=1) > LOADED_N
        last_loaded = np.maximum.accumulate(np.where(loaded, ref_t, -np.inf))
        unloaded_for = np.interp(t, ref_t, ref_t - last_loaded)
        force = np.interp(t, ref_t, np.linalg.norm(dive.reference.wrench[k][:, :3], axis=1))
        quiet = (unloaded_for > 1.5) & (force < 0.03) & (t > t[0] + 1.0)
        r = np.abs(out.taxel_v[sel][quiet]) / f.baseline.theta
        assert r.max() < 1.0, (f.cfg.name, float(r.max()))


@pytest.mark.parametrize("depth_m, descent_m_s, settle_s, surface_c, deep_c, serial, seed", [
    (5.0, 1.0, 10.0, 20.0, 4.0, "SK-0101", 11),  # shallow
    (30.0, 2.0, 0.5, 20.0, 4.0, "SK-0202", 12),  # fast descent, grasps right on arrival
    (60.0, 1.5, 2.0, 28.0, 2.0, "SK-0303", 13),  # deep, a strong thermocline
    (20.0, 0.5, 1.0, 10.0, 10.0, "SK-0404", 14),  # slow descent, isothermal water
])
def test_contact_and_baseline_through_a_dive(tmp_path: Path, depth_m: float,
                                             descent_m_s: float, settle_s: float,
                                             surface_c: float, deep_c: float, serial: str,
                                             seed: int) -> None:
    dive = simulate(dive_scenario(depth_m=depth_m, descent_m_s=descent_m_s, grasps=3,
                                  settle_s=settle_s, surface_c=surface_c, deep_c=deep_c,
                                  seed=seed), seed=seed, serial=serial)
    check(tmp_path, dive)


@pytest.mark.parametrize("rest_s, pressure_kpa, temperature_c", [
    (0.3, 101.325, 20.0),  # grasps 0.3 s apart: the recovery of one runs into the next
    (1.0, 1000.0, 4.0),  # 90 m, cold
    (4.0, 500.0, 12.0),
])
def test_contact_releases_at_any_grasp_spacing(tmp_path: Path, rest_s: float,
                                               pressure_kpa: float,
                                               temperature_c: float) -> None:
    dive = simulate(grasp_scenario(grasps=5, rest_s=rest_s, pressure_kpa=pressure_kpa,
                                   temperature_c=temperature_c, seed=21), seed=21,
                    serial="SK-0505")
    check(tmp_path, dive, min_tares=3 if rest_s > 2.0 else 0)  # unloaded ≥ 1 s: tare


def test_three_fingers_live_sized_turns(tmp_path: Path) -> None:
    """Three fingers, a turn of a few frames (as the live loop takes them)."""
    dive = simulate(dive_scenario(depth_m=4.0, fingers=3, grasps=2, settle_s=1.5,
                                  surface_s=1.5, seed=31), seed=31, serial="SK-0606")
    check(tmp_path, dive, fingers=3, turn_frames=24, min_tares=1)


def test_shipped_model_unloaded_drift_and_grasp_bias_at_30m(tmp_path: Path) -> None:
    """The calibrated skin with the shipped model (real onnxruntime) on a 30 m dive:
    unloaded |f| ≤ 3× the testbed RMSE throughout, descent and ascent included (from
    150 ms after each unloading, the release allowance), and during grasps the mean
    error no further from zero than what a perfect baseline gives, plus half the testbed
    RMSE (the model's own dive error is the model's; the baseline adds no bias of its
    own). The perfect baseline is the noise-free loaded skin minus the unloaded one: it
    keeps the earlier grasps' creep recovery, which reads as load and which the
    gateway removes in contact, so the gateway may be nearer the reference than it."""
    from seaskin_gateway.config_files import load_skin
    from seaskin_gateway.core.features import feature_map
    from seaskin_gateway.onnx_session import open_estimator

    skin = load_skin()
    est = open_estimator(MODEL, [skin])
    scen = dive_scenario(depth_m=30.0, grasps=3, settle_s=5.0, seed=41)
    dive = simulate(scen, seed=41, serial="SK-0001")
    pipe = pipeline(tmp_path, 1, est.run)
    out, _ = run(pipe, chunks_of(dive.frames, range(16384, len(dive.frames), 16384)))
    s = score(Output.of(out), dive.reference, unloaded_after_s=0.15).nodes[0]
    t, exact = exact_taxel_volts(scen, 0, "SK-0001")
    best = score(Output({0: t}, {0: np.zeros(len(t), bool)},
                        {0: est.run(feature_map(skin).image(exact))}), dive.reference).nodes[0]
    print(s, "\nperfect baseline: grasp mean", best.grasp_mean)
    assert (s.unloaded_max_abs[:3] <= 3 * TESTBED_RMSE).all(), s.unloaded_max_abs
    assert (np.abs(s.grasp_mean)[:3] <= np.abs(best.grasp_mean)[:3]
            + 0.5 * TESTBED_RMSE).all(), (s.grasp_mean, best.grasp_mean)
