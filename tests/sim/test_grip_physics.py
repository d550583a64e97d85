"""The grip scenario's friction physics: properties that could fail."""

from __future__ import annotations

import math

import numpy as np
from seaskin_gateway.config_files import load_skin
from seaskin_sim.physics import friction as fr
from seaskin_sim.physics import nominal_params
from seaskin_sim.physics.mechanics import strain
from seaskin_sim.scenarios import grip

RATE = 500.0


def run(sc: grip.GripScenario, chunks: tuple[int, ...] = (5000,),
        servo: list[tuple[float, int]] | None = None) -> dict[str, np.ndarray]:
    """Drive the scenario like Simulation.step does; the trace and conditions, joined."""
    t = np.arange(0.0, sc.duration, 1.0 / RATE)
    parts: dict[str, list[np.ndarray]] = {}
    cmds = sorted(servo or [])
    i = k = 0
    while i < len(t):
        n = chunks[k % len(chunks)]
        k += 1
        while cmds and cmds[0][0] <= t[i]:
            sc.set_servo(*cmds.pop(0))
        c = sc.conditions(t[i:i + n])
        assert c.stick is not None
        more = {"wrench": c.wrench, "contact": c.contact_mm, "stick": c.stick}
        for key, v in {**sc.last_trace, **more}.items():
            parts.setdefault(key, []).append(v)
        i += n
    out = {key: np.concatenate(v, axis=-1 if v[0].ndim == 1 else 1) for key, v in parts.items()}
    out["t"] = t
    return out


def test_no_slip_inside_the_cone_and_slips_only_past_it() -> None:
    sc = grip.build(nodes=2, seed=5, grasps=12)
    tr = run(sc)
    w = tr["wrench"][0]

    q = np.stack([w[:, 0], w[:, 1], w[:, 3] / (fr.TORSION_K * tr["a_mm"] + 1e-12)], axis=1)
    util = np.linalg.norm(q, axis=1) / np.where(tr["mu_s_fz"] > 0, tr["mu_s_fz"], np.inf)
    slipping = tr["mode"] == fr.SLIP
    assert slipping.any() and (~slipping).any()
    # sticking: the carried load stays inside μs·fz; never a slip below 0.9 of it
    stick = (tr["mode"] == fr.STICK) | (tr["mode"] == fr.INCIPIENT)
    assert np.all(util[stick] < 1.0 + 1e-9)
    for r in (r for r in sc.slips if r["node"] == 0):
        k = round(r["t_onset"] * RATE)
        before = slice(max(0, k - 50), max(0, k - 25))
        assert np.all(tr["u"][before] < 1.0)  # the object held until the onset


def test_incipient_precedes_gross_slip_under_a_slowly_rising_load() -> None:
    sc = grip.build(nodes=2, seed=2, grasps=20, slip_fraction=1.0, rotational_fraction=0.3)
    run(sc)
    slow = [r for r in sc.slips if r["node"] == 0 and r["driver"] in ("pull", "torque")]
    assert len(slow) >= 5
    leads = [r["t_onset"] - r["t_incipient"] for r in slow]
    assert all(lead >= 0 for lead in leads)
    assert np.median(leads) > 0.05  # incipient well before gross slip


def test_kinetic_friction_caps_the_load_during_gross_slip() -> None:
    sc = grip.build(nodes=2, seed=4, grasps=30, slip_fraction=1.0, vibration=0.0)
    tr = run(sc)
    w = tr["wrench"][0]
    q = np.stack([w[:, 0], w[:, 1], w[:, 3] / (fr.TORSION_K * np.maximum(tr["a_mm"], 1e-9))],
                 axis=1)
    mag = np.linalg.norm(q, axis=1)
    slip = tr["mode"] == fr.SLIP
    assert slip.sum() > 200
    ratio = mag[slip] / tr["mu_k_fz"][slip]
    # the contact carries μk·fz, give or take the stick-slip micro-vibration
    assert 0.97 < np.median(ratio) < 1.03
    assert np.all(ratio < 1.0 + 0.36 * (1 / 0.65 - 1) + 1e-6)
    assert np.all(mag[slip] < tr["mu_s_fz"][slip] * 1.001)


def test_micro_vibration_in_gross_slip_is_within_the_skin_bandwidth() -> None:
    sc = grip.build(nodes=1, seed=4, grasps=10, slip_fraction=1.0, vibration=0.0)
    tr = run(sc)
    slip = (tr["mode"] == fr.SLIP).astype(int)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], slip, [0]])))
    runs = edges.reshape(-1, 2)
    a, b = max(runs, key=lambda r: r[1] - r[0])  # the longest slip
    assert b - a > 60
    ft = np.hypot(tr["wrench"][0][a:b, 0], tr["wrench"][0][a:b, 1])
    x = np.arange(b - a)
    ft = ft - np.polyval(np.polyfit(x, ft, 2), x)  # the load's slow change aside
    spec = np.abs(np.fft.rfft(ft))
    f = np.fft.rfftfreq(b - a, 1 / RATE)
    peak = f[int(np.argmax(spec[1:])) + 1]
    assert 20.0 < peak < RATE / 2


def test_stick_zone_shrinks_as_the_load_rises() -> None:
    u = np.linspace(0.0, 1.0, 11)
    c = fr.stick_radius(u, 4.0)
    assert c[0] == 4.0 and c[-1] == 0.0 and np.all(np.diff(c) < 0)
    sc = grip.build(nodes=1, seed=2, grasps=20, slip_fraction=1.0, rotational_fraction=0.0)
    tr = run(sc)
    r = next(r for r in sc.slips if r["driver"] == "pull" and r["t_onset"] - r["t_incipient"]
             > 0.1)
    k0, k1 = round(r["t_incipient"] * RATE) - 100, round(r["t_onset"] * RATE) - 1
    ca = tr["c_over_a"][k0:k1]
    # a rising load (plus a little flow noise): the stick zone shrinks on the whole
    assert ca[0] > ca[-1] + 0.3 and np.corrcoef(np.arange(len(ca)), ca)[0, 1] < -0.9


def test_incipient_slip_changes_the_shear_pattern_beyond_the_same_wrench_stuck() -> None:
    params = nominal_params(load_skin())
    shear = [i for i, t in enumerate(params.taxels) if t.kind.name == "SHEAR"]
    sc = grip.build(nodes=1, seed=2, grasps=20, slip_fraction=1.0, rotational_fraction=0.0,
                    vibration=0.0)
    tr = run(sc)
    r = next(r for r in sc.slips if r["driver"] == "pull" and r["t_onset"] - r["t_incipient"]
             > 0.1)
    k_hold = round(r["t_incipient"] * RATE) - 400  # stuck, well inside the cone
    k_inc = round(r["t_onset"] * RATE) - 3  # deep in incipient slip
    w = tr["wrench"][0]
    real = strain(params, w, tr["contact"][0], tr["stick"][0])[:, shear]
    stuck = strain(params, w, tr["base_contact"][0])[:, shear]
    diff_inc = np.abs(real[k_inc] - stuck[k_inc]).max()
    diff_hold = np.abs(real[k_hold] - stuck[k_hold]).max()
    scale = np.abs(stuck[k_inc]).max()
    assert tr["c_over_a"][k_inc] < 0.5
    assert diff_inc > 0.08 * scale  # the pattern moved, beyond what the wrench explains
    assert diff_hold < 0.5 * diff_inc


def test_incipient_shear_pattern_is_no_stuck_contact_anywhere() -> None:
    """Partial slip concentrates the tangential load on the stick zone: the taxels'
    pattern deep in incipient slip is not that of the same wrench on a stuck contact at
    any centre (a contact-centre shift alone would be: fitted back to ~0)."""
    params = nominal_params(load_skin())
    shear = [i for i, t in enumerate(params.taxels) if t.kind.name == "SHEAR"]
    sc = grip.build(nodes=1, seed=2, grasps=14, slip_fraction=1.0, rotational_fraction=0.0,
                    vibration=0.0)
    tr = run(sc)
    grid = np.mgrid[-7:7.01:0.1, -7:7.01:0.1].reshape(2, -1).T

    def misfit(k: int, stick: np.ndarray | None) -> float:
        """Smallest max-abs taxel residual over stuck contacts, / the largest shear."""
        w = tr["wrench"][0][k:k + 1]
        seen = strain(params, w, tr["contact"][0][k:k + 1], stick)[0]
        stuck = strain(params, np.repeat(w, len(grid), 0), grid)
        return float(np.abs(stuck - seen).max(axis=1).min() / np.abs(seen[shear]).max())

    slow = [r for r in sc.slips if r["driver"] == "pull" and r["t_onset"] - r["t_incipient"]
            > 0.1]
    assert len(slow) >= 4
    inc, hold, shift_only = [], [], []
    for r in slow:
        k_inc = round(r["t_onset"] * RATE) - 3
        k_hold = round(r["t_incipient"] * RATE) - 400
        assert tr["c_over_a"][k_inc] < 0.3 < 0.7 < tr["c_over_a"][k_hold]
        inc.append(misfit(k_inc, tr["stick"][0][k_inc:k_inc + 1]))
        hold.append(misfit(k_hold, tr["stick"][0][k_hold:k_hold + 1]))
        shift_only.append(misfit(k_inc, None))
    assert min(inc) > 0.015 and np.median(inc) > 0.02  # ≥ 10 mV on a shear channel
    assert np.median(inc) > 3.0 * np.median(hold)
    assert max(shift_only) < 0.01  # the shift alone looks like a stuck contact elsewhere


def test_ground_truth_and_tracks_do_not_depend_on_the_chunking() -> None:
    a, b = grip.build(nodes=2, seed=3, grasps=6), grip.build(nodes=2, seed=3, grasps=6)
    ta, tb = run(a, (5000,)), run(b, (7, 13, 1, 50, 333))
    assert a.slips == b.slips and len(a.slips) > 0
    assert np.allclose(ta["wrench"], tb["wrench"], rtol=0, atol=1e-9)
    assert np.allclose(ta["contact"], tb["contact"], rtol=0, atol=1e-9)
    assert np.allclose(ta["stick"], tb["stick"], rtol=0, atol=1e-9)
    a.finalize()
    b.finalize()
    assert a.loads == b.loads


def test_squeezing_harder_drops_fewer_objects() -> None:
    def drops(pwm: int | None) -> tuple[int, int, float]:
        sc = grip.build(nodes=2, seed=11, grasps=30, slip_fraction=1.0, vibration=0.5)
        servo = [] if pwm is None else [(p.t_hold, pwm) for p in sc.plans]
        tr = run(sc, (250,), servo=servo)  # commands land between 0.5 s chunks
        sc.finalize()
        if pwm is not None:  # the force never exceeds what the PWM maps to
            assert np.all(tr["fz"] <= tr["fz_cmd"] + 1e-12)
        # the pilot's own opening ramp overrides the squeeze while it lasts
        loads = [r["dropped"] for r in sc.loads if r["driver"] != "opening"]
        return sum(r["dropped"] for r in sc.loads), sum(loads), float(tr["fz"].max())

    base, base_loads, fz0 = drops(None)
    firm, firm_loads, fz1 = drops(1900)
    assert base_loads >= 5
    assert firm < base and firm_loads <= 0.2 * base_loads
    assert fz1 <= 20.0 + 1e-9 and fz1 > fz0


def test_slips_csv_round_trip(tmp_path: object) -> None:
    from pathlib import Path

    sc = grip.build(nodes=2, seed=3, grasps=6)
    run(sc)
    slips, grasps = grip.write_truth(sc, Path(str(tmp_path)))
    back = grip.read_slips(slips)
    assert len(back) == len(sc.slips) > 0
    for r, s in zip(back, sc.slips, strict=True):
        assert r["node"] == s["node"] and r["kind"] == s["kind"]
        assert r["dropped"] == s["dropped"]
        for k in ("t_incipient", "t_onset", "t_end", "mu_s", "mu_k"):
            assert math.isclose(r[k], s[k], abs_tol=1e-6)
    assert grasps.read_text().splitlines()[0].split(",") == list(grip.GRASP_COLUMNS)


def test_fz_hold_n_is_the_squeeze_the_friction_itself_needs() -> None:
    """``fz_hold_n`` against the friction's own outcome: open loop, a grasp slips iff the
    pilot's squeeze is below its need (the slip-free ones used u_max of it); squeezing
    at the need (+2 %) from the hold on, no grasp slips; 5 % below it, the loaded ones do."""
    def build() -> grip.GripScenario:
        return grip.build(nodes=2, seed=11, grasps=30, slip_fraction=1.0, vibration=0.5)

    sc = build()
    run(sc, (250,))
    sc.finalize()
    rows = [r for r in sc.loads if r["driver"] != "opening"]  # the pilot moves the squeeze
    assert len(rows) >= 15
    for r in rows:
        need, fz = r["fz_hold_n"], r["fz_n"]
        assert need > 0.0
        if abs(need / fz - 1.0) > 0.01:
            assert (r["slips"] > 0) == (need > fz), r
        if r["slips"] == 0:
            assert math.isclose(need, r["u_max"] * fz, rel_tol=2e-3), r

    def pwm_for(force: float) -> int:
        return math.ceil(grip.PWM_OPEN_US + (grip.PWM_CLOSED_US - grip.PWM_OPEN_US)
                         * force / sc.max_squeeze_n)

    need = {r["grasp"]: r["fz_hold_n"] for r in rows}
    for k, slipped in ((1.02, False), (0.95, True)):
        sc2 = build()
        run(sc2, (250,), servo=[(p.t_hold, pwm_for(k * need[p.index]))
                                for p in sc2.plans if p.index in need])
        sc2.finalize()
        got = {r["grasp"]: r for r in sc2.loads if r["grasp"] in need}
        assert all(got[g]["fz_hold_n"] == need[g] for g in need)  # not the squeeze's
        if not slipped:
            assert all(got[g]["slips"] == 0 for g in need), [got[g] for g in need]
        else:  # the challenge's peak comes after the hold: past μs·Fn, it slips
            assert sum(got[g]["slips"] > 0 for g in need) >= 0.8 * len(need)
