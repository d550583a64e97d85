"""The shipped model cards carry their skins' baseline patterns (``make model-patterns``),
so the demo's gateway flags ``taxel_drift``: its config (a model per skin from models/,
chosen by the serial each skin sends) over a short dive of the demo's skins (finger n of
``--serial SK-0001`` is skin SK-0001.n), not the dive the patterns were fitted from:
never on a clean dive, and on a finger whose taxel's zero walks once it has walked 30 mV,
on that finger only. And no finger of the demo's is out of distribution at rest."""

from __future__ import annotations

from functools import cache

from seaskin_gateway.config_files import demo_config_path, load_gateway_config
from seaskin_gateway.core.baseline import DriftCheck
from seaskin_gateway.core.flags import BIT
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.core.types import Flag
from seaskin_gateway.engine import build_engine
from seaskin_gateway.modelfiles import file_sha256, load_card
from support import ROOT

from gateway_tests.dive import chunks_of, concat, dive_scenario, simulate

_B = BIT[Flag.TAXEL_DRIFT]
_B_OOD, _B_CONTACT = BIT[Flag.OUT_OF_DISTRIBUTION], BIT[Flag.CONTACT]
CARDS = {0: ("seed7-cnn", "SK-0001"), 1: ("sk-0001.1-cnn", "SK-0001.1"),
         2: ("sk-0001.2-cnn", "SK-0001.2")}  # the demo's nodes: MODEL_SKINS in the Makefile
SEED = 100011  # held out: the patterns were fitted on tuning seed 61
DRIFT_NODE, CHANNEL, START_S, MV_S = 2, 5, 6.0, 2.0


def test_each_shipped_card_carries_its_skins_patterns() -> None:
    for node, (name, serial) in CARDS.items():
        model_file, card = load_card(ROOT / "models" / name)  # sha256 verified
        assert card.serials == (serial,) and file_sha256(model_file) == card.sha256
        check = DriftCheck.from_stats(card.input_stats, 7, name)
        assert check is not None and check.patterns.shape == (7, 2)
        assert check.limit_v == 0.02
        fitted = card.input_stats["baseline_patterns"]["fitted_from"]
        assert f"node {node} ({serial})" in fitted and not fitted.startswith("/")


@cache
def demo_dive(drift: bool) -> WrenchBatch:
    """A 20 m dive at 2 m/s of the demo's three skins through the demo's engine."""
    scen = dive_scenario(depth_m=20.0, descent_m_s=2.0, fingers=3, grasps=2, settle_s=4.0,
                         surface_s=2.0, seed=SEED)
    faults = ([f"drift:node={DRIFT_NODE},channel={CHANNEL},start={START_S},mv_s={MV_S}"]
              if drift else [])
    frames = simulate(scen, seed=SEED, serial="SK-0001", faults=faults).frames
    eng = build_engine(load_gateway_config(demo_config_path()))
    asm, pipe = eng.assembler, eng.pipeline
    outs = []
    for batch in chunks_of(frames, range(16384, len(frames), 16384)):  # as the replay turns
        asm.push_batch(batch, eng.decoder)
        pipe.push_status(asm.take_status())
        pipe.push_depth(asm.take_depth())
        eng.take_serials()
        outs.append(pipe.process(asm.take_arrays()))
    asm.flush()
    outs.append(pipe.process(asm.take_arrays()))
    names = [f.model.name if f.model is not None else None for f in pipe.fingers]
    assert names == [name for name, _ in CARDS.values()]  # each skin got its own card
    assert all(f.model is not None and f.model.drift is not None for f in pipe.fingers)
    return concat(outs)


def test_a_clean_dive_of_the_demo_skins_raises_no_taxel_drift() -> None:
    out = demo_dive(False)
    assert len(out) > 3 * 20_000
    assert not (out.flags & _B).any()


def test_a_drifting_taxel_on_the_demo_skins_is_flagged() -> None:
    out = demo_dive(True)
    flag = (out.flags & _B) != 0
    on = out.node == DRIFT_NODE
    walked = (out.t - START_S) * MV_S
    assert (on & (walked >= 30.0)).sum() > 10_000
    assert flag[on & (walked >= 30.0)].mean() >= 0.9
    assert not flag[out.t < START_S].any()
    assert not flag[~on].any()  # the other skins are sound


def test_the_demo_skins_at_rest_are_never_out_of_distribution() -> None:
    """Unloaded, Ṽ is noise about zero: the flag is the novelty of a load, not of rest
    (sk-0001.2-cnn's detector scored zero itself at 1.05 against 1, and the demo showed
    its finger out of distribution whenever it was free)."""
    out = demo_dive(False)
    rest = (out.flags & _B_CONTACT) == 0
    assert rest.sum() > 3 * 10_000
    for node in range(3):
        assert not (out.flags[rest & (out.node == node)] & _B_OOD).any(), node
    assert ((out.flags & _B_OOD) != 0).any()  # it is computed: some grasp samples are
