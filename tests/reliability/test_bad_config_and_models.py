"""Every config error and model problem: one line naming the file and what to do, exit 2.

Every case goes through the console script's own entry point (``seaskin_gateway.cli.main``,
the code the `seaskin-gateway` script runs: any exception other than a SeaskinError
escapes it and fails the case); the cases in :data:`IN_PROCESSES` also run as real
`seaskin-gateway` processes (four at a time), where a traceback on stderr fails them.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from gateway_tests.gwkit import clean_stream, write_log
from support import script

from . import rig


@dataclass(frozen=True)
class Case:
    name: str
    make: Callable[[Path], list[str]]  # builds the inputs in a folder, returns the argv
    expect: tuple[str, ...]  # substrings of the one-line message (the file, the advice)


_SHARED: dict[str, Path] = {}


def _model(folder: Path) -> Path:
    """A fresh copy of one tiny model (building it once keeps the suite quick)."""
    if "model" not in _SHARED:
        _SHARED["model"] = rig.model(folder.parent / "_shared_model")
    shutil.copytree(_SHARED["model"], folder)
    return folder


def _base(d: Path, *, extra: str = "", model: Path | None = None) -> Path:
    m = model or _model(d / "model")
    return rig.write_config(d / "gw.toml", channel="ws://127.0.0.1:1/", model_dir=m,
                            extra=extra)


def _replay(d: Path, cfg: Path) -> list[str]:
    if "log" not in _SHARED:
        _SHARED["log"] = write_log(clean_stream([0], 50).frames, d.parent / "_dive.blf")
    log = _SHARED["log"]
    return ["replay", str(log), "--config", str(cfg), "--out", str(d / "out.jsonl")]


def _edit(d: Path, old: str, new: str) -> Path:
    cfg = _base(d)
    text = cfg.read_text()
    assert old in text, old
    cfg.write_text(text.replace(old, new, 1))
    return cfg


def _card(d: Path, change: Callable[[dict], None]) -> list[str]:
    m = _model(d / "model")
    card = json.loads((m / "card.json").read_text())
    change(card)
    (m / "card.json").write_text(json.dumps(card))
    return _replay(d, _base(d, model=m))


def _model_file(d: Path, data: bytes, m: Path | None = None) -> list[str]:
    """Replace model.onnx (and keep the card's sha256 in step, so the load itself fails)."""
    from seaskin_gateway.modelfiles import file_sha256

    m = m or _model(d / "model")
    (m / "model.onnx").write_bytes(data)
    card = json.loads((m / "card.json").read_text())
    card["sha256"] = file_sha256(m / "model.onnx")
    (m / "card.json").write_text(json.dumps(card))
    return _replay(d, _base(d, model=m))


def _three_outputs(d: Path) -> list[str]:
    import onnx
    from onnx import helper

    m = _model(d / "model")
    model = onnx.load(str(m / "model.onnx"))
    w = onnx.numpy_helper.to_array(model.graph.initializer[0])[:3]
    model.graph.initializer[0].CopyFrom(onnx.numpy_helper.from_array(w, "W"))
    model.graph.output[0].CopyFrom(helper.make_tensor_value_info(
        "wrench", onnx.TensorProto.FLOAT, [None, 3]))
    return _model_file(d, model.SerializeToString(), m)


CASES = [
    # -- configuration --------------------------------------------------------------------
    Case("config missing", lambda d: _replay(d, d / "nope.toml"), ("nope.toml", "not found")),
    Case("config not TOML", lambda d: _replay(d, _edit(d, "[gateway]", "[gateway")),
         ("gw.toml", "invalid TOML")),
    Case("config not UTF-8", lambda d: (lambda c: (c.write_bytes(b"\xff\xfe[gateway]"),
                                                   _replay(d, c))[1])(d / "gw.toml"),
         ("gw.toml", "UTF-8")),
    Case("unknown key (typo)", lambda d: _replay(d, _edit(d, "[model]", "[model]\npaht = 1")),
         ("gw.toml", "model.paht", "unknown key")),
    Case("wrong type", lambda d: _replay(d, _edit(d, "node = 0", 'node = "zero"')),
         ("gw.toml", "node", "must be an integer")),
    Case("node out of range", lambda d: _replay(d, _edit(d, "node = 0", "node = 99")),
         ("gw.toml", "node", "<= 7")),
    Case("two fingers on one node", lambda d: _replay(d, _edit(d, "node = 1", "node = 0")),
         ("gw.toml", "node", "already used")),
    Case("no fingers", lambda d: _replay(d, _edit(d, "[[finger]]", "[[fingerz]]")),
         ("gw.toml",)),
    Case("bad vehicle name", lambda d: _replay(d, _edit(d, 'vehicle = "rov1"',
                                                        'vehicle = "rov/1"')),
         ("gw.toml", "gateway.vehicle", "must be non-empty and contain no /")),
    Case("skin file missing", lambda d: _replay(d, _edit(d, 'name = "f0"',
                                                         'name = "f0"\nskin = "gone.toml"')),
         ("gw.toml", "skin", "no such file")),
    Case("zenoh config file missing",
         lambda d: _replay(d, _edit(d, "[zenoh]\nenabled = false",
                                    '[zenoh]\nenabled = false\nconfig_file = "z.json5"')),
         ("gw.toml", "zenoh.config_file", "no such file")),
    Case("filter kind unknown", lambda d: _replay(d, _base(
        d, extra='\n[filter]\nkind = "kalman"\n')), ("gw.toml", "filter.kind", "one of")),
    Case("run: bus cannot open", lambda d: ["run", "--config", str(_edit(
        d, 'interface = "remote"', 'interface = "socketcan"')), "--channel", "nocan0"],
         ("gw.toml", "bus", "cannot open socketcan bus")),
    # -- models ---------------------------------------------------------------------------
    Case("model folder missing", lambda d: _replay(d, _base(d, model=d / "no-model")),
         ("no-model", "no model here", "seaskin-host train")),
    Case("card missing", lambda d: (lambda m: ((m / "card.json").unlink(),
                                               _replay(d, _base(d, model=m)))[1])(
        _model(d / "model")), ("card.json", "model card missing", "re-export")),
    Case("model file missing", lambda d: (lambda m: ((m / "model.onnx").unlink(),
                                                     _replay(d, _base(d, model=m)))[1])(
        _model(d / "model")), ("model.onnx", "model file missing")),
    Case("card corrupt", lambda d: (lambda m: ((m / "card.json").write_text("{not json"),
                                               _replay(d, _base(d, model=m)))[1])(
        _model(d / "model")), ("card.json", "unreadable model card")),
    Case("sha256 mismatch", lambda d: _card(d, lambda c: c.update(sha256="0" * 64)),
         ("model.onnx", "does not match its card", "re-export")),
    Case("card format version", lambda d: _card(d, lambda c: c.update(format_version=9)),
         ("card.json", "format_version 9")),
    Case("card for another skin layout", lambda d: _card(
        d, lambda c: c["input"]["taxels"].reverse()), ("the model expects taxels",)),
    Case("card input shape wrong", lambda d: _card(
        d, lambda c: c["input"].update(shape=[None, 1, 9, 5])), ("input shape",)),
    Case("model corrupt", lambda d: _model_file(d, b"\x08\x07garbage" * 100),
         ("model.onnx",)),
    Case("model outputs 3 axes", _three_outputs, ("model.onnx", "output")),
]


IN_PROCESSES = ("unknown key (typo)", "sha256 mismatch")


def _check(case: Case, rc: int, stderr: str) -> None:
    err = stderr.strip()
    assert "Traceback" not in stderr, stderr[-2000:]
    assert rc == 2, (rc, err)
    lines = [ln for ln in err.splitlines() if "error:" in ln]
    assert len(lines) == 1 and lines[0].startswith("seaskin-gateway: error: "), err
    for want in case.expect:
        assert want in lines[0], f"{want!r} not in {lines[0]!r}"


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_one_clear_line_and_exit_2(case: Case, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    from seaskin_gateway.cli import main

    argv = case.make(tmp_path)
    capsys.readouterr()
    rc = main(["-q", *argv])
    _check(case, rc, capsys.readouterr().err)


@pytest.fixture(scope="module")
def processes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, subprocess.CompletedProcess]:
    def one(case: Case) -> tuple[str, subprocess.CompletedProcess]:
        d = tmp_path_factory.mktemp(case.name.replace(" ", "_").replace(":", ""))
        return case.name, subprocess.run([script("seaskin-gateway"), *case.make(d)],
                                         capture_output=True, text=True, timeout=120)

    with ThreadPoolExecutor(3) as pool:
        return dict(pool.map(one, [c for c in CASES if c.name in IN_PROCESSES]))


@pytest.mark.parametrize("name", IN_PROCESSES)
def test_as_a_real_process(name: str, processes: dict) -> None:
    case = next(c for c in CASES if c.name == name)
    proc = processes[name]
    _check(case, proc.returncode, proc.stderr)


def test_cases_cover_the_issue_list() -> None:
    names = " ".join(c.name for c in CASES)
    for problem in ("missing", "corrupt", "shape", "sha256", "card missing"):
        assert problem in names
    assert shutil.which(script("seaskin-gateway"))
