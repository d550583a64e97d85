"""The generic model's ceiling study: its static skin is the simulator's, and one model
across skins is only as good as the skins are alike."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from seaskin_gateway.config_files import load_skin
from seaskin_host import generic_ceiling as gc
from seaskin_sim.physics.params import fabricate
from seaskin_sim.physics.skin import SkinModel


def test_the_static_skin_is_the_simulators_without_its_dynamics() -> None:
    """Loaded minus unloaded volts, and the unloaded reading, as SkinModel gives them with
    no noise, hysteresis or creep, at 20 °C and a steady pressure."""
    p = fabricate(load_skin(), "CEIL-TEST-1")
    p = replace(p, hysteresis=0.0, creep_fractions=(0.0, 0.0))
    rng = np.random.default_rng(5)
    wrench = rng.uniform(gc.LOAD_LO, gc.LOAD_HI, (6, 4))
    contact = rng.normal(0.0, 0.3, (6, 2))
    model = SkinModel(p, 500.0, seed=0, noise=False)
    ch = list(p.channels)
    zero = model.respond(np.zeros(1), np.zeros((1, 4)), contact[0], 101.325, 20.0).volts[0, ch]
    sim = np.array([model.respond(np.full(1, 0.002 * (k + 1)), wrench[k:k + 1], contact[k],
                                  101.325, 20.0).volts[0, ch] for k in range(6)])
    v, v0 = gc.static_volts(p, wrench, contact)
    np.testing.assert_allclose(v0, zero, atol=1e-12)
    np.testing.assert_allclose(v, sim - zero[None, :], atol=1e-12)
    assert np.abs(v).max() > 0.05  # loads that move the taxels


def test_only_keeps_one_spread_and_variability_zero_is_the_design() -> None:
    geometry = load_skin()
    (fab,), (gain_only,), (design,) = (gc.skins(geometry, ["CEIL-TEST-2"]),
                                       gc.skins(geometry, ["CEIL-TEST-2"], only=("gain",)),
                                       gc.skins(geometry, ["CEIL-TEST-2"], 0.0))
    for f, g, d in zip(fab.taxels, gain_only.taxels, design.taxels, strict=True):
        assert g.gain == f.gain != d.gain
        assert g.crosstalk == d.crosstalk == (0.0, 0.0, 0.0, 0.0) != f.crosstalk


def test_one_model_across_skins_falls_short_only_when_the_skins_differ() -> None:
    geometry = load_skin()
    rng = np.random.default_rng(6)
    names = [f"CEIL-TEST-S{i}" for i in range(12)]
    tests = [f"CEIL-TEST-T{i}" for i in range(3)]
    worst = {}
    for v in (0.0, 1.0):
        train = gc.draw(gc.skins(geometry, names, v), 100, rng)
        test = gc.draw(gc.skins(geometry, tests, v), 300, rng)
        pred = gc.fit_mlp(train.v, train.wrench, epochs=15, steps=60)
        worst[v] = float(gc.per_skin(test, pred).min())
    assert worst[0.0] > 0.98, worst  # identical skins: one model serves them all
    assert worst[1.0] < worst[0.0] - 0.05, worst  # the fabrication spread costs it


def test_main_prints_the_oracle_and_the_learning_curve(capsys) -> None:
    assert gc.main(["--skins", "3", "6", "--test-skins", "2", "--oracle-skins", "1",
                    "--epochs", "1", "--rows", "120", "--no-ablation"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("model") and len(out) == 4, out
    assert out[1].startswith("oracle") and "(3 x 40)" in out[2] and "(6 x 20)" in out[3]
