"""The gateway config: defaults live once, in the dataclasses; the loader derives every
key, type and default from them; every error names the file and the dotted key; the
docs' table lists every key with the same default."""

from __future__ import annotations

import dataclasses
import re
import tomllib
from pathlib import Path
from typing import Any

import pytest
from seaskin_gateway.config_files import load_gateway_config, load_skin
from seaskin_gateway.core.config import parse_toml, read_table, section_from_dict, setting
from seaskin_gateway.core.errors import ConfigError
from seaskin_gateway.core.gateway_config import (
    _TABLES,
    BusConfig,
    FingerConfig,
    GatewayConfig,
    config_from_section,
)
from support import ROOT

FINGER = "[[finger]]\nname = 'f0'\nnode = 0\n"
TABLES: dict[str, type] = {"bus": BusConfig, **_TABLES}


def _load(tmp_path: Path, text: str) -> GatewayConfig:
    p = tmp_path / "gw.toml"
    p.write_text(text)
    return load_gateway_config(p)


def _scalar_fields() -> list[tuple[str, dataclasses.Field[Any]]]:
    return [(t, f) for t, cls in TABLES.items() for f in dataclasses.fields(cls)]


def test_a_config_with_only_a_finger_is_every_dataclass_default(tmp_path: Path) -> None:
    cfg = _load(tmp_path, FINGER)
    for table, cls in TABLES.items():
        want = cls()
        got = getattr(cfg, table)
        for f in dataclasses.fields(cls):
            w, g = getattr(want, f.name), getattr(got, f.name)
            if isinstance(w, Path):  # relative to the config file's folder
                w = tmp_path / w
            assert g == w, f"{table}.{f.name}"
    assert cfg.vehicle == GatewayConfig.vehicle
    assert cfg.fingers == (FingerConfig("f0", 0, load_skin()),)


def test_every_field_is_a_key(tmp_path: Path) -> None:
    """Each field can be set by its own name, and the value set is the value read."""
    for table, f in _scalar_fields():
        default = f.default if f.default is not dataclasses.MISSING else None
        if isinstance(default, bool):
            value: Any = not default
        elif isinstance(default, int) and default is not None:
            value = min(max(default + 1, f.metadata.get("min") or 0),
                        f.metadata.get("max") or default + 1)
        elif isinstance(default, float):
            lo, hi = f.metadata.get("min"), f.metadata.get("max")
            value = default * 0.5 if default > 0 else 0.5 * (hi if hi is not None else 1.0)
            value = max(value, lo) if lo is not None else value
        elif isinstance(default, str):
            choices = f.metadata.get("choices")
            value = next(c for c in choices if c != default) if choices else default + "x"
        elif isinstance(default, tuple):
            value = ["tcp/127.0.0.1:1"]
        else:
            continue  # paths (checked elsewhere) and None-able numbers
        text = f"[{table}]\n{f.name} = {_toml(value)}\n" + FINGER
        got = getattr(getattr(_load(tmp_path, text), table), f.name)
        assert got == (tuple(value) if isinstance(value, list) else value), f"{table}.{f.name}"


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return repr(v)


@pytest.mark.parametrize(("text", "key", "message"), [
    ("[bus]\nwindw = 4\n", "bus.windw", "unknown key"),
    ("[baseline]\ntare = 1\nchunky = 2\n", "baseline.chunky", "unknown key"),
    ("[gateway]\nvehicel = 'x'\n", "gateway.vehicel", "unknown key"),
    ("[mavlink]\nsystem_id = 'one'\n", "mavlink.system_id", "must be an integer"),
    ("[flags]\nood = 1\n", "flags.ood", "must be true or false"),
    ("[model]\nthreads = true\n", "model.threads", "must be an integer"),
    ("[zenoh]\nconnect = 'tcp/x:1'\n", "zenoh.connect", "must be an array"),
    ("[zenoh]\nconnect = [1]\n", "zenoh.connect[0]", "must be a string"),
    ("[filter]\nwindow_s = '20ms'\n", "filter.window_s", "must be a number"),
    ("[bus]\nwindow = 0\n", "bus.window", "must be >= 1"),
    ("[bus]\nwindow = 65\n", "bus.window", "must be <= 64"),
    ("[bus]\nbitrate = 5\n", "bus.bitrate", "must be >= 10000"),
    ("[bus]\nintake = 'poll'\n", "bus.intake", "must be one of 'auto', 'recv'"),
    ("[baseline]\ncontact_off_ratio = 1.5\n", "baseline.contact_off_ratio", "must be <= 1.0"),
    ("[limits]\nfz = 0\n", "limits.fz", "must be >= 1e-09"),
    ("[divelog]\nflush_s = 2\n", "divelog.flush_s", "must be <= 1.0"),
    ("[mavlink]\nsigning_key = 'nope.key'\n", "mavlink.signing_key", "no such file"),
    ("[gateway]\nvehicle = 'a/b'\n", "gateway.vehicle", "vehicle"),
    ("bus = 3\n", "bus", "must be a table"),
    ("[surprise]\n", "surprise", "unknown key"),
])
def test_errors_name_file_and_key(tmp_path: Path, text: str, key: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        _load(tmp_path, text + ("" if "finger" in text else FINGER))
    assert err.value.path == tmp_path / "gw.toml"
    assert err.value.key == key, str(err.value)
    assert message in err.value.reason, str(err.value)
    assert str(err.value).startswith(f"{tmp_path / 'gw.toml'}: {key}: ")


@pytest.mark.parametrize(("fingers", "key", "message"), [
    ("", "finger", "at least one"),
    ("[[finger]]\nnode = 0\n", "finger[0].name", "required key is missing"),
    ("[[finger]]\nname = 'f0'\n", "finger[0].node", "required key is missing"),
    (FINGER + "[[finger]]\nname = 'f1'\nnode = 0\n", "finger[1].node", "already used"),
    (FINGER + "[[finger]]\nname = 'f0'\nnode = 1\n", "finger[1].name", "used twice"),
    ("[[finger]]\nname = 'f 0'\nnode = 0\n", "finger[0].name", "finger"),
    ("[[finger]]\nname = 'f0'\nnode = 8\n", "finger[0].node", "must be <= 7"),
    ("[[finger]]\nname = 'f0'\nnode = 0\nskin = 'no.toml'\n", "finger[0].skin", "no such file"),
    ("[[finger]]\nname = 'f0'\nnode = 0\nnod = 1\n", "finger[0].nod", "unknown key"),
])
def test_finger_errors(tmp_path: Path, fingers: str, key: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        _load(tmp_path, fingers)
    assert err.value.key == key, str(err.value)
    assert message in err.value.reason, str(err.value)


def test_the_core_parses_text_and_takes_its_skin_reader_from_the_edge() -> None:
    read: list[Path | None] = []

    def skins(path: Path | None) -> Any:
        read.append(path)
        return load_skin(None)

    sec = parse_toml(FINGER + "[[finger]]\nname = 'f1'\nnode = 1\nskin = 'sk.toml'\n",
                     "/etc/seaskin/gw.toml")
    cfg = config_from_section(sec, skins)
    assert read == [None, Path("/etc/seaskin/sk.toml")]  # relative to the named file
    assert cfg.source == Path("/etc/seaskin/gw.toml")
    with pytest.raises(ConfigError, match=r"^/etc/seaskin/gw\.toml: invalid TOML"):
        parse_toml("a = = 1", "/etc/seaskin/gw.toml")


def test_a_new_field_is_a_key_with_no_loader_change() -> None:
    @dataclasses.dataclass(frozen=True)
    class Extra:
        max_coalesce_ms: float = setting(4.0, min=0.0, max=50.0)
        hosts: tuple[str, ...] = ("a",)

    sec = section_from_dict({"extra": {"max_coalesce_ms": 2}}, "x.toml")
    assert read_table(sec, "extra", Extra) == Extra(2.0, ("a",))
    with pytest.raises(ConfigError, match=r"x\.toml: extra\.max_coalesce_ms: must be <= 50"):
        read_table(section_from_dict({"extra": {"max_coalesce_ms": 99}}, "x.toml"), "extra",
                   Extra)


_ROW = re.compile(r"^\| `([a-z_]+)\.([a-z_0-9]+)` \| `([^`]*)` \|", re.M)


def test_the_docs_list_every_key_with_its_default() -> None:
    doc = (ROOT / "docs" / "gateway.md").read_text(encoding="utf-8")
    table = doc[doc.index("## Configuration (TOML)"):doc.index("## The pipeline")]
    for table_name, f in _scalar_fields():
        assert f"`{table_name}.{f.name}`" in table or f"`.{f.name}`" in table, (
            f"docs/gateway.md does not document {table_name}.{f.name}")
    defaults = {(t, f.name): f.default for t, f in _scalar_fields()}
    checked = 0
    for t, k, v in _ROW.findall(table):
        if (t, k) not in defaults or " / " in v or v.startswith("["):
            continue
        want = defaults[(t, k)]
        got = tomllib.loads(f"v = {v}")["v"]
        assert got == (str(want) if isinstance(want, Path) else want), f"{t}.{k}: docs {v}"
        checked += 1
    assert checked >= 30, checked


def test_fingers_whose_skins_differ_in_taxel_count_name_the_finger() -> None:
    """The pipeline stacks every finger's taxels: a skin with another taxel count is a
    config error on that finger's skin key, not a crash at the first sample."""
    full = load_skin(None)
    short = dataclasses.replace(full, taxels=full.taxels[:-1])

    sec = parse_toml(FINGER + "[[finger]]\nname = 'f1'\nnode = 1\nskin = 'six.toml'\n",
                     "/etc/seaskin/gw.toml")
    with pytest.raises(ConfigError) as err:
        config_from_section(sec, lambda path: short if path is not None else full)
    assert err.value.key == "finger[1].skin", str(err.value)
    assert "6 taxels" in err.value.reason and "'f0'" in err.value.reason, str(err.value)
