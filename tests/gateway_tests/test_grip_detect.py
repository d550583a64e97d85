"""The slip detector on synthetic skin signals: it fires on slip, stays quiet on
vibration-only holding, learns μ from repeated slips, moves only along legal grasp-state
transitions, and gives the same bits however the stream is cut."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from seaskin_gateway.core.gateway_config import GripConfig
from seaskin_gateway.core.grip import FrictionCone, GraspState, SlipDetector, SlipKind

RATE = 500.0
SHEAR = [2, 3, 4, 5, 6]  # the seed skin's shear taxels (N1, N2 normal)
NTAX = 7
G = GraspState

# state → the states the next sample may be in
LEGAL = {
    G.FREE: {G.FREE, G.CONTACT, G.HOLDING},
    G.CONTACT: {G.CONTACT, G.HOLDING, G.RELEASED},
    G.HOLDING: {G.HOLDING, G.CONTACT, G.SLIPPING, G.RELEASED, G.DROPPED},
    G.SLIPPING: {G.SLIPPING, G.HOLDING, G.CONTACT, G.DROPPED},
    G.RELEASED: {G.FREE, G.CONTACT, G.HOLDING},
    G.DROPPED: {G.FREE, G.CONTACT, G.HOLDING},
}


def _skin(w: np.ndarray, rng: np.random.Generator, noise_v: float = 2e-4) -> np.ndarray:
    """Taxel volts a linear skin would read for wrenches ``w`` [N, 4] (+ noise)."""
    gain = np.array([[0.0, 0.0, 0.004, 0.0], [0.0, 0.0, 0.004, 0.0],
                     [0.01, 0.0, 0.001, 0.0], [-0.01, 0.0, 0.001, 0.0],
                     [0.007, 0.003, 0.001, 0.3], [-0.007, 0.003, 0.001, 0.3],
                     [0.0, 0.01, 0.001, 0.0]])
    return np.asarray(w @ gain.T + rng.normal(0.0, noise_v, (len(w), NTAX)))


def grasp(mu: float, *, slip: bool, seed: int = 0, vibration_v: float = 0.0,
          hold_s: float = 3.0) -> dict[str, np.ndarray | float]:
    """One finger: free, squeeze to 6 N, the load tilts toward μ·fz (slip) or stays put
    (hold); at slip, shear drops to kinetic, the pattern changes before it and the
    taxels vibrate during it; then release. Times of incipient and onset returned."""
    rng = np.random.default_rng(seed)
    n = int((1.0 + hold_s + 1.0) * RATE)
    t = np.arange(n) / RATE
    w = np.zeros((n, 4))
    contact = (t >= 0.5) & (t < 1.0 + hold_s + 0.5)
    fz = np.clip((t - 0.5) / 0.3, 0.0, 1.0) * 6.0
    w[:, 2] = np.where(contact, fz, 0.0)
    w[:, 1] = np.where(contact, 0.2 * fz, 0.0)
    t_onset = t_inc = np.nan
    tax = _skin(w, rng)
    if slip:
        t0, t_onset = 1.3, 1.3 + 1.2
        ramp = np.clip((t - t0) / (t_onset - t0), 0.0, 1.0)
        w[:, 1] = np.where(contact, (0.2 + (mu - 0.2) * ramp) * w[:, 2], 0.0)
        after = (t >= t_onset) & contact
        w[after, 1] = 0.7 * mu * w[after, 2]  # kinetic friction
        tax = _skin(w, rng)
        t_inc = t_onset - 0.25  # partial slip: the edge taxels unload
        part = np.clip((t - t_inc) / 0.25, 0.0, 1.0) * contact
        tax[:, 4] -= 0.9 * part * tax[:, 4]
        tax[:, 5] -= 0.9 * part * tax[:, 5]
        tax[:, 6] += 2.0 * part * np.abs(tax[:, 6])
        sl = after & (t < t_onset + 0.3)
        tax[sl] += rng.normal(0.0, 3e-3, (int(sl.sum()), NTAX))  # stick-slip vibration
    if vibration_v:
        vib = vibration_v * np.sin(2 * np.pi * 60.0 * t)[:, None] * rng.uniform(
            0.5, 1.0, NTAX)
        tax += np.where(contact[:, None], vib, 0.0)
    return {"t": t, "w": w, "contact": contact, "tax": tax, "onset": t_onset,
            "incipient": t_inc}


def _run(det: SlipDetector | FrictionCone, g: dict, cuts: tuple[int, ...] = ()):
    t, w, c, tax = g["t"], g["w"], g["contact"], g["tax"]
    fi = np.zeros(len(t), np.int64)
    bounds = [0, *cuts, len(t)]
    parts, events = [], []
    for a, b in itertools.pairwise(bounds):
        cols, ev = det.update(t[a:b], fi[a:b], w[a:b], c[a:b], tax[a:b])
        parts.append(cols)
        events += ev
    from seaskin_gateway.core.grip import GripColumns
    return GripColumns.concat(parts), events


def _det(fingers: int = 1, **kw: float) -> SlipDetector:
    return SlipDetector(fingers, dataclasses.replace(GripConfig(), **kw), shear=SHEAR,
                        n_taxels=NTAX, rate_hz=RATE)


def test_it_detects_a_gross_slip_soon_after_onset_and_warns_before_it() -> None:
    g = grasp(0.5, slip=True)
    cols, events = _run(_det(), g)
    slips = [e for e in events if e.kind == "slip"]
    assert slips, "no slip detected"
    assert g["onset"] - 0.01 <= slips[0].t <= g["onset"] + 0.03
    inc = [e for e in events if e.kind == "incipient"]
    assert inc and inc[0].t <= g["onset"] - 0.05, "no incipient flag 50 ms ahead"
    assert (cols.slip == SlipKind.GROSS).any()
    assert events[-1].kind == "dropped" or "released" in [e.kind for e in events]
    held = (g["t"] > 1.0) & (g["t"] < 1.5)
    assert (cols.margin[held] > 0.5).all()  # far from slip while the load is light


def test_a_detector_that_never_fires_would_fail_here() -> None:
    never = _det(hf_on=1e9, incipient_margin=0.0, slip_margin=0.0, mu=100.0, mu_max=100.0,
                 drop_frac=1.0, drop_min=1e9, drop_alone_frac=1.0, drop_alone_min=1e9)
    _, events = _run(never, grasp(0.5, slip=True))
    assert not [e for e in events if e.kind == "slip"]  # so the test above can fail


def test_vibration_while_holding_is_no_slip() -> None:
    for seed in range(3):
        g = grasp(0.6, slip=False, seed=seed, vibration_v=2e-3, hold_s=8.0)
        cols, events = _run(_det(), g)
        assert [e.kind for e in events] == ["released"], events
        held = g["contact"] & (g["t"] > 1.2)
        assert (cols.state[held] == G.HOLDING).all()


def test_the_fixed_cone_misses_a_slippery_object_the_detector_sees() -> None:
    g = grasp(0.35, slip=True)
    _, ev_cone = _run(FrictionCone(1, mu=0.8, min_fz=0.5), g)
    _, ev = _run(_det(), g)
    assert not [e for e in ev_cone if e.kind == "slip"]
    assert [e for e in ev if e.kind == "slip"]


@pytest.mark.parametrize("mu", [0.35, 0.6, 1.1])
def test_mu_converges_toward_the_objects_on_repeated_slips(mu: float) -> None:
    det = _det()
    errors = []
    for i in range(5):
        g = grasp(mu, slip=True, seed=10 + i)
        _run(det, g)
        errors.append(abs(det.mu[0] - mu))
    assert det.slips[0] == 5
    assert errors[-1] < 0.1 * mu + 0.05, (det.mu, errors)
    assert errors[-1] <= errors[0] + 1e-9


def test_confidence_grows_with_slips() -> None:
    det = _det()
    seen = []
    for i in range(3):
        cols, _ = _run(det, grasp(0.6, slip=True, seed=i))
        c = cols.confidence[~np.isnan(cols.confidence)]
        seen.append(c.max())
    assert seen[0] < seen[1] < seen[2] <= 1.0


def test_states_move_only_along_legal_transitions() -> None:
    det = _det()
    states = []
    for i, (mu, slip) in enumerate([(0.5, True), (0.7, False), (0.4, True), (0.9, True)]):
        cols, _ = _run(det, grasp(mu, slip=slip, seed=i, vibration_v=1e-3 * (i % 2)))
        states += cols.state.tolist()
        # columns agree with the state
        contact = ~np.isin(cols.state, [G.FREE, G.RELEASED, G.DROPPED])
        assert np.isnan(cols.margin[~contact]).all()
        assert ((cols.margin[contact] >= 0) & (cols.margin[contact] <= 1)).all()
        assert (cols.slip[cols.state == G.SLIPPING] == SlipKind.GROSS).all()
    for a, b in itertools.pairwise(states):
        assert G(b) in LEGAL[G(a)], f"{G(a).label} → {G(b).label}"
    assert set(states) >= {G.FREE, G.HOLDING, G.SLIPPING, G.RELEASED}


@pytest.mark.parametrize("cuts", [(1,), (7, 8, 9, 500, 1250, 1251), tuple(range(3, 2900, 97))])
def test_the_result_does_not_depend_on_the_cutting(cuts: tuple[int, ...]) -> None:
    g = grasp(0.5, slip=True, seed=3, vibration_v=1e-3)
    whole, ev = _run(_det(), g)
    cut, ev_cut = _run(_det(), g, cuts)
    for f in ("state", "margin", "confidence", "slip"):
        assert np.array_equal(getattr(whole, f), getattr(cut, f), equal_nan=True), f
    assert ev == ev_cut


def test_fingers_interleaved_match_each_finger_alone() -> None:
    a, b = grasp(0.5, slip=True, seed=1), grasp(0.8, slip=False, seed=2, vibration_v=1e-3)
    n = len(a["t"])
    t = np.repeat(a["t"], 2)
    fi = np.tile([0, 1], n)
    w = np.empty((2 * n, 4))
    w[0::2], w[1::2] = a["w"], b["w"]
    c = np.empty(2 * n, bool)
    c[0::2], c[1::2] = a["contact"], b["contact"]
    tax = np.empty((2 * n, NTAX))
    tax[0::2], tax[1::2] = a["tax"], b["tax"]
    det = _det(2)
    parts = [det.update(t[i:i + 333], fi[i:i + 333], w[i:i + 333], c[i:i + 333],
                        tax[i:i + 333]) for i in range(0, 2 * n, 333)]
    state = np.concatenate([p[0].state for p in parts])
    alone_a, _ = _run(_det(), a)
    alone_b, _ = _run(_det(), b)
    assert np.array_equal(state[0::2], alone_a.state)
    assert np.array_equal(state[1::2], alone_b.state)
    events = [e for p in parts for e in p[1]]
    assert {e.finger for e in events if e.kind == "slip"} == {0}


def test_the_kinetic_drop_alone_is_slip_without_an_incipient_flag_first() -> None:
    # band energy drowned (hf_on out of reach, as under thruster vibration) and no
    # incipient flag: only the static → kinetic drop of the friction ratio tells
    g = grasp(0.5, slip=True, seed=4)
    blind = dict(hf_on=1e9, incipient_margin=0.0, pattern_scale=1e9)
    _, events = _run(_det(**blind), g)
    slips = [e for e in events if e.kind == "slip"]
    assert slips and g["onset"] - 0.01 <= slips[0].t <= g["onset"] + 0.03, events
    assert not [e for e in events if e.kind == "incipient"]
    _, events = _run(_det(**blind, drop_alone_frac=1.0), g)  # the cue off: missed
    assert not [e for e in events if e.kind == "slip"
                and abs(e.t - g["onset"]) < 0.1], events


def test_a_vibrating_friction_ratio_while_holding_is_no_slip() -> None:
    # thruster vibration on the wrench itself (60 Hz, ±25 % of the load): the ratio falls
    # by more than drop_alone_frac within drop_s every period; only its own rms while
    # holding (drop_noise_k) tells that from static friction letting go
    g = grasp(0.6, slip=False, seed=1, hold_s=4.0)
    t, w = g["t"], g["w"].copy()
    w[:, 1] *= 1.0 + 0.25 * np.sin(2 * np.pi * 60.0 * t)
    g = {**g, "w": w}
    blind = dict(hf_on=1e9, pattern_scale=1e9)  # neither band energy nor pattern
    _, events = _run(_det(**blind), g)
    assert [e.kind for e in events] == ["released"], events
    _, events = _run(_det(**blind, drop_noise_k=0.0), g)  # without the gate: slips
    assert [e for e in events if e.kind == "slip"], events


def _surge(seed: int = 0, peak: float = 0.5, dur: float = 0.6) -> dict:
    """One finger holding at |f_t|/fz 0.1, then a surge (sin², ``dur``) to 0.1 + ``peak``
    and back, well inside μ = 1.2: no slip, but a ratio that falls steeply on its way
    back down."""
    g = grasp(1.2, slip=False, seed=seed, hold_s=4.0)
    t, w = g["t"], g["w"].copy()
    u = np.clip((t - 2.5) / dur, 0.0, 1.0)
    w[:, 1] = np.where(g["contact"], (0.1 + peak * np.sin(np.pi * u) ** 2) * w[:, 2], 0.0)
    rng = np.random.default_rng(seed)
    return {**g, "w": w, "tax": _skin(w, rng)}


def test_a_surge_falling_back_smoothly_is_no_kinetic_drop() -> None:
    # the ratio falls by > drop_alone_frac within drop_s on the surge's way down, but it
    # was already falling the drop_s before: a slope, not static friction letting go
    g = _surge()
    blind = dict(hf_on=1e9, pattern_scale=1e9)
    _, events = _run(_det(**blind), g)
    assert not [e for e in events if e.kind == "slip"], events
    _, events = _run(_det(**blind, kink_frac=1e9), g)  # without the kink test: a slip
    assert [e for e in events if e.kind == "slip"], events


def _two(a: dict, b: dict) -> dict:
    n = len(a["t"])
    out = {"t": np.repeat(a["t"], 2), "fi": np.tile([0, 1], n)}
    for key in ("w", "tax", "contact"):
        x = np.empty((2 * n, *a[key].shape[1:]), a[key].dtype)
        x[0::2], x[1::2] = a[key], b[key]
        out[key] = x
    return out


def test_another_fingers_slip_is_slip_on_a_finger_at_its_limit() -> None:
    # finger 0 slips (its ratio drops: static → kinetic); finger 1 holds the same
    # object with the load near the limit (incipient slip flagged) and sees no drop of
    # its own: the object moves on both
    a = grasp(0.5, slip=True, seed=5)
    b = grasp(0.5, slip=True, seed=6)
    after = b["t"] >= b["onset"]
    b["w"][after, 1] = np.maximum.accumulate(b["w"][:, 1])[after]  # no drop on finger 1
    b["tax"] = _skin(b["w"], np.random.default_rng(6))
    two = _two(a, b)
    for fuse, want in ((True, True), (False, False)):
        det = _det(2, fuse_fingers=fuse, hf_on=1e9)
        _, events = det.update(two["t"], two["fi"], two["w"], two["contact"], two["tax"])
        on0 = [e.t for e in events if e.kind == "slip" and e.finger == 0]
        on1 = [e.t for e in events if e.kind == "slip" and e.finger == 1]
        assert on0, events
        assert bool(on1 and abs(on1[0] - on0[0]) < 0.05) is want, (fuse, events)


def _twist(mu: float, a_mm: float, *, seed: int = 0, fall: float = 0.12) -> dict:
    """One finger squeezed to 6 N, a torque ramping to the torsional limit ⅔·μ·fz·a of
    a patch of radius ``a_mm`` (a rotational slip's load), then kinetic: the torque
    falls by ``fall`` (μk/μs 0.88), under band energy drowned as by thruster vibration."""
    g = grasp(mu, slip=False, seed=seed, hold_s=3.0)
    t, w = g["t"], g["w"].copy()
    t0, t_onset = 1.3, 2.5
    limit = 2.0 / 3.0 * mu * a_mm * 1e-3 * w[:, 2]
    ramp = np.clip((t - t0) / (t_onset - t0), 0.0, 1.0)
    w[:, 3] = np.where(g["contact"], limit * np.where(t >= t_onset, 1.0 - fall, ramp), 0.0)
    return {**g, "w": w, "tax": _skin(w, np.random.default_rng(seed)), "onset": t_onset}


def test_a_rotational_slip_on_a_small_patch_is_warned_and_caught() -> None:
    # the true patch is 3 mm: with the old assumed 6 mm the torsional ratio read half
    # the true utilisation (no incipient flag, a fall below drop_min: missed); the
    # default assumes the simulator's smallest patch, so it never reads safer than truth
    g = _twist(0.6, 3.0)
    blind = dict(hf_on=1e9, pattern_scale=1e9)
    _, events = _run(_det(**blind), g)
    slips = [e for e in events if e.kind == "slip"]
    assert slips and g["onset"] - 0.01 <= slips[0].t <= g["onset"] + 0.03, events
    assert slips[0].mode == "rotational"
    inc = [e for e in events if e.kind == "incipient"]
    assert inc and inc[0].t <= g["onset"] - 0.05, events
    _, events = _run(_det(**blind, patch_radius_mm=6.0), g)
    assert not [e for e in events if e.kind == "slip" and abs(e.t - g["onset"]) < 0.1]
    assert not [e for e in events if e.kind == "incipient" and e.t <= g["onset"] - 0.05]



def test_the_shear_pattern_alone_warns_of_partial_slip() -> None:
    """With the friction ratios and the band energy blinded, the shear pattern's change
    (the edge taxels unloading before the onset) is what flags incipient slip; a
    ``pattern_min_v`` above every taxel's volts takes that away (no pattern is made)."""
    blind = dict(mu=2.5, mu_max=2.5, hf_on=1e9, drop_frac=1.0, drop_alone_frac=1.0,
                 fuse_fingers=False)
    g = grasp(0.5, slip=True, seed=5)
    _, ev = _run(_det(**blind), g)
    inc = [e.t for e in ev if e.kind == "incipient"]
    assert inc, "no incipient flag from the pattern"
    assert g["incipient"] - 0.05 <= inc[0] <= g["onset"] + 0.05
    _, ev_off = _run(_det(**blind, pattern_min_v=1.0), g)
    assert not [e for e in ev_off if e.kind == "incipient"]
    _, ev_cut = _run(_det(**blind), g, tuple(range(5, 2400, 53)))
    assert ev_cut == ev
