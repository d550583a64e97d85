"""The pure core in-process: baseline, contact, depth, filters, flags, config errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.assemble import SampleArrays
from seaskin_gateway.core.baseline import Baseline
from seaskin_gateway.core.errors import ConfigError
from seaskin_gateway.core.filter import LowPass, MovingAverage
from seaskin_gateway.core.flags import BIT, names
from seaskin_gateway.core.gateway_config import BaselineConfig
from seaskin_gateway.core.pipeline import FingerModel, Pipeline, WrenchBatch
from seaskin_gateway.core.types import DepthReading, Flag, SkinError, SkinStatus

RATE = 500.0
N_TAX = 7


def feed(b: Baseline, v: np.ndarray, t0: float = 0.0, **kw):
    t = t0 + np.arange(v.shape[0]) / RATE
    return t, b.update(t, v, **kw)


def noise(n: int, seed: int = 0, sd: float = 3e-4) -> np.ndarray:
    return np.random.default_rng(seed).normal(0, sd, (n, N_TAX)) + np.linspace(0.1, 0.7, N_TAX)


def test_auto_tare_then_contact_with_hysteresis_and_frozen_drift() -> None:
    b = Baseline(N_TAX, BaselineConfig(drift_tau_s=5.0))
    v = noise(1000)
    _, out = feed(b, v)
    assert b.state == "settled"
    assert out.unsettled[:250].all() and not out.unsettled[250:].any()
    assert np.allclose(b.v0, v[:250].mean(axis=0), atol=2e-4)
    # a press on N1: +20 mV ramping in and out
    press = np.zeros((600, N_TAX))
    press[:, 0] = np.concatenate([np.linspace(0, 0.02, 100), np.full(400, 0.02),
                                  np.linspace(0.02, 0, 100)])
    v0_before = b.v0.copy()
    _, out = feed(b, noise(600, 1) + press, t0=2.0)
    on = np.flatnonzero(out.contact)
    assert out.contact[150:500].all() and not out.contact[:10].any()
    # hysteresis: contact ends later on the way down than it began on the way up
    assert 600 - on[-1] < on[0]
    assert np.allclose(b.v0, v0_before, atol=1e-4)  # frozen: the press did not leak in
    # unloaded again, past release_s: drift is tracked
    drift = noise(3000, 2) + 0.002
    feed(b, drift, t0=4.0)
    assert not b.contact
    assert abs(float(np.mean(b.v0 - v0_before)) - 0.002) < 0.001
    applied = b.tare()
    assert applied.applied and len(applied.baseline_v) == N_TAX


def test_tare_refused_in_contact_applied_after() -> None:
    b = Baseline(N_TAX)
    feed(b, noise(300))
    loaded = noise(100, 3)
    loaded[:, 2] += 0.05
    feed(b, loaded, t0=1.0)
    r = b.tare()
    assert not r.applied and "in contact" in r.reason
    feed(b, noise(600, 4), t0=1.2)  # released, and past release_s
    assert b.tare().applied


def test_not_still_at_start_keeps_collecting() -> None:
    b = Baseline(N_TAX)
    wobbly = noise(250)
    wobbly[:, 1] += np.sin(np.arange(250) / 10) * 0.02  # someone touching it at power-up
    feed(b, wobbly)
    assert b.state == "settling"
    feed(b, noise(600, 5), t0=0.5)
    assert b.state == "settled"


def test_pressure_transient_is_followed_not_read_as_contact() -> None:
    b = Baseline(N_TAX, BaselineConfig(transient_tau_s=0.5, settle_s=10.0))
    feed(b, noise(500))
    n = 3000
    t = 1.0 + np.arange(n) / RATE
    # unloaded taxels creep by 3 mV over 2 s while the vehicle descends
    v = noise(n, 6) + np.minimum(t - 1.0, 2.0)[:, None] * 0.0015
    out_tr = b.update(t, v, np.full(n, 200_000.0), np.ones(n, bool))
    assert not out_tr.contact.any() and out_tr.unsettled.all()
    b2 = Baseline(N_TAX, BaselineConfig(transient_tau_s=0.5, settle_s=10.0,
                                        drift_tau_s=30.0, contact_on_v=0.002))
    feed(b2, noise(500))
    out_slow = b2.update(t, v, np.full(n, 200_000.0), np.zeros(n, bool))
    assert out_slow.contact.any()  # the same creep, tracked slowly, would read as force


@pytest.mark.parametrize("chunks", [[1000], [1, 999], [37] * 27 + [1],
                                    [1, 2, 3, 4, 5, 4, 3, 2, 1] * 100,
                                    [1] * 1500 + [40, 3, 200]])
@pytest.mark.parametrize("window", [1, 10])
def test_filters_are_chunking_invariant(chunks: list[int], window: int) -> None:
    n = sum(chunks)
    x = np.random.default_rng(1).normal(size=(n, 4)) * 1e3
    ma, lp = MovingAverage(window), LowPass(50.0, 500.0)
    ys, zs, i = [], [], 0
    for c in chunks:
        ys.append(ma.apply(x[i:i + c]))
        zs.append(lp.apply(x[i:i + c]))
        i += c
    y = np.concatenate(ys)
    want = np.array([x[max(0, k - window + 1):k + 1].mean(axis=0) for k in range(n)])
    assert np.allclose(y, want, rtol=1e-12, atol=1e-9)
    assert np.array_equal(y, MovingAverage(window).apply(x))  # any cutting: the same bits
    z_ref = LowPass(50.0, 500.0).apply(x)
    assert np.allclose(np.concatenate(zs), z_ref)


def test_pipeline_flags(tmp_path: Path) -> None:
    cfg_file = tmp_path / "gw.toml"
    cfg_file.write_text('[[finger]]\nname = "a"\nnode = 0\n[[finger]]\nname = "b"\nnode = 1\n'
                        "[limits]\nfz = 1.0\n")
    cfg = load_gateway_config(cfg_file)
    pipe = Pipeline(cfg, lambda img: np.tile(img.reshape(img.shape[0], -1).sum(axis=1,
                                                                              keepdims=True)
                                             * 100, (1, 4)).astype(np.float64))
    n = 400
    counts = np.tile(np.arange(8) * 1000, (n, 1))
    t = 100.0 + np.arange(n) / RATE
    t[300:] += 0.5  # a silence: the next sample is stale
    sat = np.zeros((n, 8), bool)
    sat[350, 3] = True
    counts[380:, 0] += 400_000  # big load on N1 → contact and overload
    pipe.push_depth([DepthReading(0, 101_325, 10.0, False, 99.9)])
    pipe.push_status([SkinStatus(0, 1000, 500, 3, SkinError.NONE, 99.0),
                      SkinStatus(0, 2000, 500, 3, SkinError.ADC_FAULT, 100.7)])
    out = pipe.process(SampleArrays(np.zeros(n, np.int64), np.arange(n) % 256, t, counts, sat))
    f = [names(int(m)) for m in out.flags]
    assert "baseline_unsettled" in f[0] and "baseline_unsettled" not in f[299]
    assert "stale" in f[300] and "stale" not in f[301]
    assert "saturated" in f[350] and "saturated" not in f[349]
    assert {"contact", "overload"} <= set(f[390]) and "contact" not in f[370]
    assert "depth_unknown" not in f[10] and "depth_unknown" in f[399]  # DEPTH 1 s old
    assert "sensor_fault" not in f[100] and "sensor_fault" in f[399]  # ADC fault at 100.7
    assert pipe.current_flags(pipe.fingers[1], 101.5) & BIT[Flag.STALE]  # never heard from


@pytest.mark.parametrize("text, key", [
    ('[[finger]]\nname = "a"\nnode = 0\n[baseline]\ntare_secs = 1\n', "baseline.tare_secs"),
    ('[[finger]]\nname = "a"\nnode = 0\n[[finger]]\nname = "b"\nnode = 0\n', "finger[1].node"),
    ('[[finger]]\nname = "a b"\nnode = 0\n', "finger[0].name"),
    ('[[finger]]\nname = "a"\nnode = 0\n[filter]\nkind = "kalman"\n', "filter.kind"),
    ('[[finger]]\nname = "a"\nnode = 0\n[mavlink]\nsystem_id = "one"\n', "mavlink.system_id"),
    ('[gateway]\nvehicle = "rov1"\n', "finger"),
])
def test_config_errors_name_file_and_key(tmp_path: Path, text: str, key: str) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_gateway_config(p)
    assert str(p) in str(e.value) and key in str(e.value)


def test_demo_config_loads() -> None:
    cfg = load_gateway_config()
    assert [f.node for f in cfg.fingers] == [0, 1, 2]
    assert cfg.bus.interface == "remote" and cfg.zenoh.mode == "client"
    assert cfg.filter.window_samples == 10


def _stream(n: int = 3000) -> SampleArrays:
    """Two fingers interleaved at 500 Hz: noise, two presses on each, a silence, a
    saturated channel; counts as the ADC gives them."""
    rng = np.random.default_rng(5)
    node = np.tile([0, 1], n // 2)
    t = 50.0 + np.repeat(np.arange(n // 2), 2) / RATE + node * 1e-4
    t[2000:] += 0.4  # a silence: stale
    counts = (np.tile(np.arange(8) * 20_000, (n, 1)) + rng.normal(0, 30, (n, 8))).astype(np.int64)
    for lo, hi, ch in ((900, 1300, 0), (1500, 1700, 3), (2400, 2800, 5)):
        press = np.hanning(hi - lo)[:, None] * 300_000
        counts[lo:hi, ch:ch + 2] += press.astype(np.int64)
    sat = np.zeros((n, 8), bool)
    sat[2500:2510, 2] = True
    return SampleArrays(node, np.arange(n) // 2 % 256, t, counts, sat)


def _pipeline(tmp_path: Path) -> Pipeline:
    cfg_file = tmp_path / "gw.toml"
    cfg_file.write_text('[[finger]]\nname = "a"\nnode = 0\n[[finger]]\nname = "b"\nnode = 1\n'
                        "[limits]\nfz = 2.0\n[filter]\nrate_hz = 500.0\n")
    pipe = Pipeline(load_gateway_config(cfg_file),
                    lambda img: np.tile(img.reshape(img.shape[0], -1).sum(axis=1, keepdims=True)
                                        * 100, (1, 4)).astype(np.float64))
    pipe.push_depth([DepthReading(0, 101_325, 10.0, False, 49.0)])
    pipe.push_status([SkinStatus(1, 1000, 500, 3, SkinError.NONE, 49.0),
                      SkinStatus(1, 4000, 500, 3, SkinError.BROWN_OUT, 52.0),
                      SkinStatus(1, 5000, 500, 3, SkinError.NONE, 52.5)])
    return pipe


@pytest.mark.parametrize("turn", [1, 2, 3, 7, 64])
def test_live_turns_equal_one_batch(tmp_path: Path, turn: int) -> None:
    """The live loop hands the pipeline a sample or two at a time; replay hands it
    thousands. Every output is the same to the bit (the estimate here is row-wise)."""
    s = _stream()
    whole = _pipeline(tmp_path).process(s)
    pipe = _pipeline(tmp_path)
    parts = [pipe.process(s.select(np.arange(i, min(len(s), i + turn))))
             for i in range(0, len(s), turn)]
    assert sum(len(p) for p in parts) == len(s)
    joined = WrenchBatch.concat(parts).columns()
    for k, col in whole.columns().items():
        assert np.array_equal(joined[k], col, equal_nan=True), k
    f = [set(names(int(m))) for m in whole.flags]
    assert any("contact" in x for x in f) and any("stale" in x for x in f)
    assert any("saturated" in x for x in f) and any("overload" in x for x in f)
    assert any("sensor_fault" in x for x in f) and "sensor_fault" not in f[-1]
    assert any("baseline_unsettled" in x for x in f) and "baseline_unsettled" not in f[-1]


def test_service_close_counts_pending_samples_as_dropped(tmp_path: Path) -> None:
    """Stopping the gateway accounts for every frame: a sample still incomplete at the
    stop is counted as dropped, not forgotten."""
    import can
    from seaskin_gateway.core.assemble import Assembler
    from seaskin_gateway.core.framebatch import BatchDecoder
    from seaskin_gateway.core.icd import load_icd
    from seaskin_gateway.engine import Engine
    from seaskin_gateway.service import GatewayService

    pipe = _pipeline(tmp_path)
    icd = load_icd()
    eng = Engine(pipe.cfg, icd, None, pipe, Assembler(icd), BatchDecoder(icd))  # type: ignore[arg-type]
    svc = GatewayService(eng, None, [])
    frames = icd.encode_sample(0, 7, list(range(8))) + icd.encode_sample(1, 7, list(range(8)))
    msgs = [can.Message(arbitration_id=fid, data=data, timestamp=10.0 + i * 1e-4,
                        is_extended_id=False) for i, (fid, data) in enumerate(frames[:6])]
    svc.process(msgs)  # node 0 complete, node 1 two parts of four
    assert svc.counters()["samples"] == 1 and svc.counters()["dropped"] == 0
    svc.close()
    assert svc.counters()["dropped"] == 1


def test_a_model_per_finger(tmp_path: Path) -> None:
    """Each finger is estimated by its own model, fingers sharing a model share a call,
    and a finger without one gets NaN wrenches flagged no_model (contact still judged)."""
    cfg_file = tmp_path / "gw.toml"
    cfg_file.write_text("".join(f'[[finger]]\nname = "{n}"\nnode = {i}\n'
                                for i, n in enumerate("abc")))
    calls: list[tuple[str, int]] = []

    def model(name: str, value: float) -> FingerModel:
        def est(img: np.ndarray) -> np.ndarray:
            calls.append((name, img.shape[0]))
            return np.full((img.shape[0], 4), value)
        return FingerModel(est, name=name)

    one, two = model("one", 1.0), model("two", 2.0)
    pipe = Pipeline(load_gateway_config(cfg_file), {"a": one, "b": two})
    n = 1800
    node = np.arange(n) % 3
    t = 100.0 + np.arange(n) / (3 * RATE)
    counts = np.tile(np.arange(8) * 1000, (n, 1))
    counts[1740:, 0] += 400_000  # every finger loaded at the end
    out = pipe.process(SampleArrays(node, np.arange(n) // 3 % 256, t, counts,
                                    np.zeros((n, 8), bool)))
    assert np.all(out.wrench[node == 0] == 1.0) and np.all(out.wrench[node == 1] == 2.0)
    assert np.isnan(out.wrench[node == 2]).all()
    flags = [set(names(int(m))) for m in out.flags]
    assert all(("no_model" in f) == (k == 2) for f, k in zip(flags, node, strict=True))
    assert out.contact[-3:].all()
    assert sorted(calls) == [("one", 600), ("two", 600)]
    pipe.set_model("c", one)  # the serial arrived: one call for a and c together
    calls.clear()
    out = pipe.process(SampleArrays(node[:30], np.arange(30) // 3 % 256, t[-1] + t[:30] - 99,
                                    counts[:30], np.zeros((30, 8), bool)))
    assert calls == [("one", 20), ("two", 10)] and not np.isnan(out.wrench).any()
    with pytest.raises(ValueError, match="unknown fingers"):
        Pipeline(load_gateway_config(cfg_file), {"z": one})


def test_fingers_wired_differently_match_each_alone() -> None:
    """Two fingers whose skins use other channels (and so other image cells) run in one
    stacked pass; each finger's rows equal those of a pipeline of that finger alone."""
    import dataclasses

    from seaskin_gateway.config_files import load_skin
    from seaskin_gateway.core.gateway_config import FingerConfig

    skin = load_skin()
    moved = dataclasses.replace(skin, taxels=tuple(  # each taxel one channel over
        dataclasses.replace(t, channel=(t.channel + 1) % 8) for t in skin.taxels))
    base = load_gateway_config()

    def pipe(*skins: object) -> Pipeline:
        fingers = tuple(FingerConfig(f"f{k}", k, s) for k, s in enumerate(skins))
        return Pipeline(dataclasses.replace(base, fingers=fingers),  # type: ignore[arg-type]
                        lambda img: img.reshape(img.shape[0], -1)[:, :4].astype(np.float64))

    n = 1500
    rng = np.random.default_rng(2)
    node = np.tile([0, 1], n // 2)
    t = 10.0 + np.repeat(np.arange(n // 2), 2) / RATE
    counts = (2**21 + rng.normal(0, 3, (n, 8))).astype(np.int64)
    counts[900:1100, 3] += 60_000  # a press on finger 1's, then finger 0's, taxels
    both = pipe(skin, moved)
    outs = [both.process(SampleArrays(node[i:i + 6], np.arange(i, i + 6) % 256, t[i:i + 6],
                                      counts[i:i + 6], np.zeros((6, 8), bool)))
            for i in range(0, n, 6)]
    out = WrenchBatch.concat(outs)
    assert out.contact.any()
    for k, s in enumerate((skin, moved)):
        rows = node == k
        alone = pipe(s).process(SampleArrays(np.zeros(rows.sum(), np.int64),
                                             np.arange(rows.sum()) % 256, t[rows],
                                             counts[rows], np.zeros((rows.sum(), 8), bool)))
        for name in ("taxel_v", "baseline_v", "wrench", "wrench_filtered", "contact", "flags"):
            assert np.array_equal(getattr(out, name)[rows], getattr(alone, name),
                                  equal_nan=True), (k, name)
