"""A model per skin: the serial on the bus, the model folder, no_model, generic fallback.

Real parts: the simulator's dive written to BLF (SKIN_ID frames and all), the gateway's
replay with onnxruntime and the shipped models, the service's alarm and health path.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.errors import ConfigError, ModelError
from seaskin_gateway.core.gateway_config import GatewayConfig
from seaskin_gateway.model_library import ModelLibrary, log_serials
from seaskin_gateway.modelfiles import load_card
from seaskin_gateway.replay import replay_log
from support import ROOT

MODELS = ROOT / "models"
OWN = {0: "seed7-cnn", 1: "sk-0001.1-cnn", 2: "sk-0001.2-cnn"}
SERIALS = {0: "SK-0001", 1: "SK-0001.1", 2: "SK-0001.2"}


@pytest.fixture(scope="module")
def dive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short dive (1 m, one grasp) of three fingers, skins SK-0001, .1, .2, as BLF."""
    from seaskin_sim.engine import Simulation
    from seaskin_sim.files import run_to_files
    from seaskin_sim.scenarios import build

    out = tmp_path_factory.mktemp("dive")
    scenario = build("dive", nodes=3, seed=3, depth_m=1.0, grasps=1, surface_s=0.5,
                     settle_s=0.5)
    run_to_files(Simulation(scenario, 500.0, 3, "SK-0001"), out, "taxels.blf", progress=False)
    return out / "taxels.blf"


def _config(tmp: Path, model: str, nodes: tuple[int, ...] = (0, 1, 2)) -> GatewayConfig:
    path = tmp / "gw.toml"
    path.write_text("".join(f'[[finger]]\nname = "f{i}"\nnode = {i}\n' for i in nodes)
                    + f"[model]\n{model}\n")
    return load_gateway_config(path)


def _rows(out: Path, *nodes: int) -> dict[int, list[dict[str, Any]]]:
    """The JSONL records by node (of ``nodes`` only, if given: parsing is the slow part)."""
    keys = tuple(f'"node":{n},' for n in nodes)
    rows: dict[int, list[dict[str, Any]]] = {}
    for line in out.read_text().splitlines():
        if not keys or any(k in line for k in keys):
            r = json.loads(line)
            rows.setdefault(r["node"], []).append(r)
    return rows


def _wrench(rows: list[dict[str, Any]]) -> np.ndarray:
    return np.array([[np.nan if r["wrench"][a] is None else r["wrench"][a]
                      for a in ("fx", "fy", "fz", "tz")] for r in rows])


def _library(tmp: Path, *names: str) -> Path:
    folder = tmp / "lib"
    folder.mkdir()
    for n in names:
        shutil.copytree(MODELS / n, folder / n)
    return folder


def test_the_shipped_models_name_the_demo_skins() -> None:
    lib = ModelLibrary.scan(MODELS).check()
    for node, name in OWN.items():
        entry = lib.for_serial(SERIALS[node])
        assert entry is not None and entry.folder.name == name
    assert lib.for_serial("SK-0001.3") is None


def test_the_dive_log_carries_every_skins_serial(dive: Path) -> None:
    seen = log_serials(dive)
    assert [(s.node, s.serial) for s in seen] == sorted(SERIALS.items())
    assert max(s.timestamp for s in seen) < 0.002  # sent at boot, before the first sample


def test_replay_of_a_three_skin_dive_gives_each_finger_its_skins_model(
        dive: Path, tmp_path: Path) -> None:
    counters = replay_log(dive, tmp_path / "folder.jsonl",
                          _config(tmp_path, f'folder = "{MODELS}"'))
    assert counters["no_model_samples"] == 0 and counters["serial_errors"] == 0
    assert counters["ident"] > 0
    folder = _rows(tmp_path / "folder.jsonl")
    for node, name in OWN.items():
        other = (node + 1) % 3  # read with this model too: another skin's
        cfg = _config(tmp_path, f'path = "{MODELS / name}"', (node, other))
        replay_log(dive, tmp_path / f"{name}.jsonl", cfg)
        direct = _rows(tmp_path / f"{name}.jsonl")
        got, want = _wrench(folder[node]), _wrench(direct[node])
        assert got.shape == want.shape and np.isfinite(got).all()
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)  # the model given directly
        assert not any("no_model" in r["flags"] for r in folder[node])
        # another skin's model reads that skin differently: the choice matters
        assert np.abs(_wrench(direct[other]) - _wrench(folder[other])).max() > 1e-2


def test_a_skin_without_a_model_is_flagged_its_taxels_still_out(dive: Path,
                                                                tmp_path: Path) -> None:
    lib = _library(tmp_path, "seed7-cnn", "sk-0001.1-cnn")  # none for SK-0001.2
    counters = replay_log(dive, tmp_path / "out.jsonl", _config(tmp_path, f'folder = "{lib}"'))
    rows = _rows(tmp_path / "out.jsonl")
    assert counters["no_model_samples"] == len(rows[2]) > 0
    assert all("no_model" in r["flags"] for r in rows[2])
    assert np.isnan(_wrench(rows[2])).all()
    taxels = np.array([r["taxel_v"] for r in rows[2]], dtype=float)
    assert np.isfinite(taxels).all() and np.abs(taxels).max() > 1e-3  # the grasp shows
    assert all(r["depth_pa"] is not None for r in rows[2][100:])
    assert any(r["contact"] for r in rows[2])
    assert np.isfinite(_wrench(rows[0])).all() and np.isfinite(_wrench(rows[1])).all()


def test_generic_model_only_when_configured(dive: Path, tmp_path: Path) -> None:
    lib = _library(tmp_path, "seed7-cnn", "sk-0001.1-cnn")
    generic = MODELS / "sk-0001.2-cnn"
    cfg = _config(tmp_path, f'folder = "{lib}"\ngeneric = "{generic}"')
    counters = replay_log(dive, tmp_path / "g.jsonl", cfg)
    assert counters["no_model_samples"] == 0
    replay_log(dive, tmp_path / "d.jsonl", _config(tmp_path, f'path = "{generic}"', (2,)))
    np.testing.assert_allclose(_wrench(_rows(tmp_path / "g.jsonl", 2)[2]),
                               _wrench(_rows(tmp_path / "d.jsonl", 2)[2]), rtol=0, atol=1e-5)
    # a card marked generic in the folder is not used unless the config names it
    card = json.loads((lib / "seed7-cnn" / "card.json").read_text())
    card.update(serials=[], generic=True)
    (lib / "seed7-cnn" / "card.json").write_text(json.dumps(card))
    counters = replay_log(dive, tmp_path / "n.jsonl", _config(tmp_path, f'folder = "{lib}"'))
    rows = _rows(tmp_path / "n.jsonl")
    assert counters["no_model_samples"] == len(rows[0]) + len(rows[2])


def test_no_serial_on_the_log_means_no_model_unless_path(tmp_path: Path) -> None:
    from gateway_tests.gwkit import clean_stream, write_log

    log = write_log(clean_stream([0], 200).frames, tmp_path / "old.blf")  # no SKIN_ID
    counters = replay_log(log, tmp_path / "o.jsonl",
                          _config(tmp_path, f'folder = "{MODELS}"', (0,)))
    assert counters["no_model_samples"] == counters["samples"] == 200
    counters = replay_log(log, tmp_path / "p.jsonl",
                          _config(tmp_path, f'path = "{MODELS / "seed7-cnn"}"', (0,)))
    assert counters["no_model_samples"] == 0


def test_the_service_alarms_and_reports_each_fingers_model(dive: Path, tmp_path: Path) -> None:
    """Through the live service: a finger without a model raises a no_model alarm (the
    path MAVLink's STATUSTEXT takes) once, health lists it and each finger's model."""
    import itertools

    import can
    from seaskin_gateway.engine import build_engine
    from seaskin_gateway.service import GatewayService
    from seaskin_gateway.sinks.base import Alarm, Sink

    class Record(Sink):
        def __init__(self) -> None:
            self.alarms: list[Alarm] = []
            self.health: list[dict[str, Any]] = []

        def on_alarm(self, alarm: Alarm) -> None:
            self.alarms.append(alarm)

        def on_health(self, health: Any) -> None:
            self.health.append(dict(health))

    lib = _library(tmp_path, "seed7-cnn", "sk-0001.1-cnn")
    sink = Record()
    svc = GatewayService(build_engine(_config(tmp_path, f'folder = "{lib}"')), None, [sink])
    msgs = list(itertools.islice(can.LogReader(str(dive)), 3000))  # the first 0.2 s
    for i in range(0, len(msgs), 100):  # live turns
        svc.process(msgs[i:i + 100])
    svc.periodic(1e9)
    assert [(a.kind, a.finger, a.text) for a in sink.alarms] == [
        ("no_model", "f2", "f2: no model for skin SK-0001.2")]
    h = sink.health[-1]
    assert "no_model:f2" in h["alarms"]
    fingers = h["model"]["fingers"]
    assert {k: (v["name"], v["serial"], v["source"]) for k, v in fingers.items()} == {
        "f0": ("seed7-cnn", "SK-0001", "serial"),
        "f1": ("sk-0001.1-cnn", "SK-0001.1", "serial"),
        "f2": (None, "SK-0001.2", "none")}
    assert fingers["f1"]["sha256"] == load_card(lib / "sk-0001.1-cnn")[1].sha256
    assert svc.engine.pipeline.finger("f0").model is not svc.engine.pipeline.finger("f1").model


def test_model_config_keys_are_checked(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"model\.folder.*not both"):
        _config(tmp_path, f'path = "{MODELS / "seed7-cnn"}"\nfolder = "{MODELS}"')
    with pytest.raises(ConfigError, match=r"model\.generic.*folder too"):
        _config(tmp_path, f'generic = "{MODELS / "seed7-cnn"}"')
    with pytest.raises(ConfigError, match=r"model\.folder.*no such file"):
        _config(tmp_path, f'folder = "{tmp_path / "nowhere"}"')
    cfg = _config(tmp_path, f'folder = "{MODELS}"')
    assert cfg.with_model(MODELS / "seed7-cnn").model.folder is None
    assert cfg.with_model(None) is cfg
    one = _config(tmp_path, f'path = "{MODELS / "seed7-cnn"}"')
    assert one.with_models(MODELS).model.path is None


def test_a_broken_library_is_refused_with_one_line(tmp_path: Path) -> None:
    from seaskin_gateway.engine import build_engine

    lib = _library(tmp_path, "seed7-cnn", "sk-0001.1-cnn")
    card = json.loads((lib / "sk-0001.1-cnn" / "card.json").read_text())
    card["serials"] = ["SK-0001"]  # two models for one skin
    (lib / "sk-0001.1-cnn" / "card.json").write_text(json.dumps(card))
    with pytest.raises(ModelError, match=r"serial SK-0001 is named by .*seed7-cnn.* and "
                                         r".*sk-0001.1-cnn"):
        build_engine(_config(tmp_path, f'folder = "{lib}"'))
    (lib / "sk-0001.1-cnn" / "model.onnx").write_bytes(b"not a model")
    lib2 = ModelLibrary.scan(lib)
    assert [m.folder.name for m in lib2.models] == ["seed7-cnn"]
    assert len(lib2.problems) == 1 and "sha256" in lib2.problems[0]


def test_an_old_card_without_serials_loads_as_naming_none(tmp_path: Path) -> None:
    lib = _library(tmp_path, "seed7-cnn")
    card_file = lib / "seed7-cnn" / "card.json"
    card = json.loads(card_file.read_text())
    for key in ("serials", "generic", "created"):
        card.pop(key, None)
    card_file.write_text(json.dumps(card))
    _, c = load_card(lib / "seed7-cnn")
    assert (c.serials, c.generic, c.created) == ((), False, "")
    assert ModelLibrary.scan(lib).check().for_serial("SK-0001") is None
    card["serials"] = "SK-0001"
    card_file.write_text(json.dumps(card))
    with pytest.raises(ModelError, match="'serials' must be a list"):
        load_card(lib / "seed7-cnn")


@pytest.mark.parametrize("model", ["folder", "path"])
def test_the_live_gateway_asks_the_skins_who_they_are(tmp_path: Path, model: str) -> None:
    """With a model folder, ``run`` starts by sending REQUEST_STATUS to every finger's node
    (the skins answer with SKIN_STATUS and SKIN_ID at once, not at their next second)."""
    import threading

    import can
    from seaskin_gateway.core.icd import load_icd
    from seaskin_gateway.core.types import Command
    from seaskin_gateway.engine import build_engine
    from seaskin_gateway.service import GatewayService
    from seaskin_gateway.sinks.base import Sink

    class FirstHealth(Sink):  # the loop's first periodic work: frames to the skins go first
        def __init__(self) -> None:
            self.seen = threading.Event()

        def on_health(self, health: Any) -> None:
            self.seen.set()

    value = MODELS if model == "folder" else MODELS / "seed7-cnn"
    channel = f"skins-{model}-{id(tmp_path)}"
    gw_bus = can.Bus(interface="virtual", channel=channel)
    skins = can.Bus(interface="virtual", channel=channel)
    first = FirstHealth()
    stop = threading.Event()
    try:
        svc = GatewayService(build_engine(_config(tmp_path, f'{model} = "{value}"')), gw_bus,
                             [first])
        loop = threading.Thread(target=svc.run, args=(stop,))
        loop.start()
        assert first.seen.wait(60)
        stop.set()
        loop.join(30)
        got = []
        while (m := skins.recv(timeout=0.2)) is not None:
            c = load_icd().decode_cmd(m.arbitration_id, m.data)
            got.append((c.node, c.cmd))
    finally:
        gw_bus.shutdown()
        skins.shutdown()
    assert got == ([(n, Command.REQUEST_STATUS) for n in range(3)] if model == "folder" else [])
