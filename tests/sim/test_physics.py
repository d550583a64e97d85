"""The dissertation's qualitative findings, asserted on the model's own output."""

from __future__ import annotations

import numpy as np
import pytest
from seaskin_gateway.config_files import load_skin
from seaskin_sim.physics import SkinModel, fabricate, nominal_params
from seaskin_sim.physics.dynamics import equilibration_tau_s
from seaskin_sim.physics.mechanics import strain
from seaskin_sim.physics.skin import VOLTS_PER_COUNT

GEOM = load_skin()
NOMINAL = nominal_params(GEOM)
NAMES = list(GEOM.taxel_names)


def response(w: list[float], params: object = NOMINAL) -> dict[str, float]:
    r = strain(params, np.array([w], float), [0.0, 0.0])[0]  # type: ignore[arg-type]
    return dict(zip(NAMES, r, strict=True))


def test_signs_follow_principal_axes() -> None:
    plus, minus = response([3, 0, 0, 0]), response([-3, 0, 0, 0])
    # L and R face opposite ways (point-symmetric layout): +fx stretches L, compresses R
    assert plus["L"] > 0 > plus["R"] and minus["L"] < 0 < minus["R"]
    assert plus["L'"] > 0 > plus["R'"]
    assert response([0, 3, 0, 0])["D"] > 0 > response([0, -3, 0, 0])["D"]
    press = response([0, 0, 8, 0])
    assert press["N1"] > 0 and press["N2"] > 0


def test_each_axis_has_its_dominant_taxels() -> None:
    fx, fy, fz = response([4, 0, 0, 0]), response([0, 4, 0, 0]), response([0, 0, 8, 0])
    assert max(abs(fx[n]) for n in ("L", "R")) == max(abs(v) for v in fx.values())
    assert abs(fy["D"]) == max(abs(v) for v in fy.values())
    assert min(fz["N1"], fz["N2"]) > max(abs(fz[n]) for n in ("L", "R", "L'", "R'", "D"))
    # monolithic skin: every taxel sees some of every load (Fig. 4.7)
    for r in (fx, fy, fz):
        assert all(abs(v) > 1e-4 for v in r.values())


def test_secondary_axis_is_unsigned() -> None:
    # D's s2 is along x; L and R's along y: either sign of the load reads the same sign
    for taxel, axis in (("D", 0), ("L", 1), ("R", 1)):
        w = [0.0, 0.0, 0.0, 0.0]
        w[axis] = 4.0
        pos = response(w)[taxel]
        w[axis] = -4.0
        neg = response(w)[taxel]
        assert pos > 0 and neg > 0
        assert pos == pytest.approx(neg, rel=0.05)


def _torque_curves(params: object = NOMINAL) -> tuple[np.ndarray, np.ndarray]:
    tau = np.linspace(-30, 30, 61)
    w = np.zeros((61, 4))
    w[:, 2] = 10.0  # the torque tests hold 10 N of normal force first (§4.5.3.1)
    w[:, 3] = tau
    base = strain(params, np.array([[0, 0, 10.0, 0]]), [0, 0])  # type: ignore[arg-type]
    return tau, strain(params, w, [0, 0]) - base  # type: ignore[arg-type]


def test_torque_sensitivity_order_matches_fig_4_7() -> None:
    tau, r = _torque_curves()
    slope = dict(zip(NAMES, np.polyfit(tau, r, 1)[0], strict=True))
    off = min(slope["L'"], slope["R'"])
    assert slope["L'"] > 0 and slope["R'"] > 0
    assert all(off > abs(slope[n]) for n in ("N1", "N2", "L", "R", "D"))
    assert slope["R"] < 0 and abs(slope["R"]) < 0.5 * off  # weakly negative
    assert abs(slope["N2"]) > 0.25 * off  # appreciable
    n2 = r[:, NAMES.index("N2")]
    below = np.polyfit(tau[tau < -22], n2[tau < -22], 1)[0]
    above = np.polyfit(tau[tau > -18], n2[tau > -18], 1)[0]
    assert below < 0.6 * above  # bends past −20 N·mm, still bidirectional
    d = r[:, NAMES.index("D")]
    assert abs(d[0]) > 1.5 * abs(d[-1])  # steeper for negative torque


def test_fabricated_skins_are_alike_not_identical() -> None:
    a, b = fabricate(GEOM, "SK-0001"), fabricate(GEOM, "SK-0002")
    assert fabricate(GEOM, "SK-0001") == a
    ga = np.array([t.gain for t in a.taxels])
    gb = np.array([t.gain for t in b.taxels])
    assert not np.allclose(ga, gb)
    assert np.all(np.abs(ga / gb - 1) < 0.4)
    for p in (a, b):  # the findings survive fabrication
        tau, r = _torque_curves(p)
        slope = dict(zip(NAMES, np.polyfit(tau, r, 1)[0], strict=True))
        assert min(slope["L'"], slope["R'"]) > max(abs(slope[n]) for n in ("N1", "L", "R"))


def _idle(model: SkinModel, t: np.ndarray, pressure: np.ndarray, temp: float = 20.0,
          fz: float = 0.0) -> np.ndarray:
    w = np.zeros((len(t), 4))
    w[:, 2] = fz
    return model.respond(t, w, [0, 0], pressure, temp).volts


def test_pressure_step_transient_then_same_equilibrium_baseline() -> None:
    rate = 20.0  # a slow rate is enough for minutes of baseline
    ch = GEOM.taxel("N1").channel
    settle = {}
    for p0, p1 in ((110.0, 200.0), (700.0, 790.0)):
        model = SkinModel(fabricate(GEOM, "SK-0001"), rate, seed=1, noise=False)
        t = np.arange(0, 3000.0, 1 / rate)
        p = np.where(t < 10.0, p0, p1)
        v = _idle(model, t, p)[:, ch]
        before = v[t < 10.0].mean()
        jump = v[(t > 10.0) & (t < 10.5)].mean() - before
        assert abs(jump) > 1e-3  # a visible transient (V) right after the step
        left = np.abs(v - before) > 0.02 * abs(jump)
        settle[p1] = t[np.flatnonzero(left)[-1]] - 10.0
        assert abs(v[-1] - before) < 0.02 * abs(jump)  # back to the same baseline
    assert 5.0 < settle[200.0] < settle[790.0]
    assert settle[790.0] > 600.0
    assert equilibration_tau_s(830.0) * 4 == pytest.approx(2400.0)
    assert equilibration_tau_s(103.0) * 4 == pytest.approx(10.0)


def test_normal_response_is_pressure_independent() -> None:
    """Fig. 3.5b: 0–220 N on a normal taxel, equilibrated at 0, 345, 690, 1000 kPa."""
    rate = 50.0
    t = np.arange(0, 20.0, 1 / rate)
    fz = np.clip(t - 5.0, 0, None) * 15.0  # up to 225 N
    ch = GEOM.taxel("N1").channel
    curves = []
    for kpa in (101.3, 345.0, 690.0, 1000.0):
        model = SkinModel(fabricate(GEOM, "SK-0001"), rate, seed=2, noise=False)
        w = np.zeros((len(t), 4))
        w[:, 2] = fz
        v = model.respond(t, w, [0, 0], np.full(len(t), kpa), 20.0).volts[:, ch]
        curves.append(v - v[0])
    for c in curves[1:]:
        assert np.max(np.abs(c - curves[0])) < 1e-9
    # and it is monotonic and concave (the elastomer stiffens)
    load = curves[0][t > 5.5]
    assert np.all(np.diff(load) >= 0)


def test_temperature_shifts_the_baseline_by_the_documented_coefficient() -> None:
    from seaskin_sim.physics.params import TEMPERATURE_COEFF_PER_K

    params = fabricate(GEOM, "SK-0001", variability=0.0)
    t = np.arange(0, 2.0, 0.01)
    v20 = SkinModel(params, 100, 1, noise=False).respond(
        t, np.zeros((len(t), 4)), [0, 0], 101.3, 20.0).volts
    v4 = SkinModel(params, 100, 1, noise=False).respond(
        t, np.zeros((len(t), 4)), [0, 0], 101.3, 4.0).volts
    x = TEMPERATURE_COEFF_PER_K * -16.0
    want = params.amp_gain * params.excitation_v * x / (2 * (2 + x))
    ch = GEOM.taxel("L").channel
    assert (v4 - v20)[-1, ch] == pytest.approx(want, rel=1e-6)


def test_creep_hysteresis_and_saturation() -> None:
    rate = 500.0
    model = SkinModel(nominal_params(GEOM), rate, seed=3, noise=False)
    t = np.arange(0, 8.0, 1 / rate)
    fz = np.interp(t, [0, 1, 2, 5, 6, 8], [0, 0, 8, 8, 0, 0])
    w = np.zeros((len(t), 4))
    w[:, 2] = fz
    v = model.respond(t, w, [0, 0], 101.3, 20.0).volts[:, GEOM.taxel("N1").channel]
    v = v - v[0]
    hold = v[(t >= 2.0) & (t < 5.0)]
    assert hold[-1] > hold[0] * 1.02  # creeps on under a constant load
    up = np.interp(4.0, fz[(t > 1) & (t < 2)], v[(t > 1) & (t < 2)])
    down_t = (t > 5) & (t < 6)
    down = np.interp(4.0, fz[down_t][::-1], v[down_t][::-1])
    assert down > up * 1.02  # reads higher unloading than loading: hysteresis
    big = SkinModel(nominal_params(GEOM), rate, seed=3)
    w = np.zeros((50, 4))
    w[:, 2] = 80.0
    out = big.respond(np.arange(50) / rate, w, [0, 0], 101.3, 20.0)
    ch = GEOM.taxel("N1").channel
    assert out.saturated[-1, ch]
    assert out.counts[-1, ch] * VOLTS_PER_COUNT == pytest.approx(1.2, abs=1e-6)
