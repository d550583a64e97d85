"""Config files: every error names the file and the key."""

from __future__ import annotations

from pathlib import Path

import pytest
from seaskin_gateway.config_files import load_skin, load_toml
from seaskin_gateway.core.errors import ConfigError


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


def test_missing_file_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nope\.toml: file not found"):
        load_toml(tmp_path / "nope.toml")


def test_invalid_toml_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"c\.toml: invalid TOML"):
        load_toml(write(tmp_path, "a = = 1"))


def test_wrong_type_names_the_dotted_key(tmp_path: Path) -> None:
    sec = load_toml(write(tmp_path, "[bus]\nbitrate = 'fast'\n"))
    with pytest.raises(ConfigError, match=r"c\.toml: bus\.bitrate: must be an integer"):
        sec.section("bus").get("bitrate", int)


def test_choices_ranges_and_required(tmp_path: Path) -> None:
    sec = load_toml(write(tmp_path, "[bus]\ninterface = 'usb'\nrate = 0\n"))
    bus = sec.section("bus")
    with pytest.raises(ConfigError, match=r"bus\.interface: must be one of"):
        bus.get("interface", str, choices=("socketcan", "virtual"))
    with pytest.raises(ConfigError, match=r"bus\.rate: must be >= 1"):
        bus.get("rate", int, min=1)
    with pytest.raises(ConfigError, match=r"bus\.channel: required key is missing"):
        bus.get("channel", str)
    assert bus.get("timeout", float, 0.5) == 0.5


def test_unknown_keys_are_errors(tmp_path: Path) -> None:
    sec = load_toml(write(tmp_path, "[bus]\ninterfce = 'virtual'\n"))
    bus = sec.section("bus")
    bus.get("interface", str, "virtual")
    with pytest.raises(ConfigError, match=r"bus\.interfce: unknown key"):
        bus.done()


def test_bools_are_not_ints_and_ints_are_floats(tmp_path: Path) -> None:
    sec = load_toml(write(tmp_path, "a = true\nb = 3\nc = [1, 2.5]\n"))
    with pytest.raises(ConfigError, match="a: must be an integer"):
        sec.get("a", int)
    assert sec.get("b", float) == 3.0
    assert sec.get_list("c", float, length=2) == [1.0, 2.5]


def test_paths_are_relative_to_the_file(tmp_path: Path) -> None:
    sec = load_toml(write(tmp_path, "model = 'models/m'\n"))
    assert sec.get_path("model") == tmp_path / "models" / "m"


def test_default_skin_is_the_seed_layout() -> None:
    skin = load_skin()
    assert skin.taxel_names == ("N1", "N2", "L", "R", "L'", "R'", "D")
    assert skin.channels == (0, 1, 2, 3, 4, 5, 6)
    assert skin.image_shape == (7, 5)
    assert skin.taxel("D").kind == "shear" and skin.taxel("N1").kind == "normal"


@pytest.mark.parametrize(("edit", "message"), [
    ("channel = 0\n", "channel 0 is wired to two taxels"),
    ("cell = [9, 9]\n", "outside the 7x5 image"),
    ("kind = 'diagonal'\n", "kind: must be one of"),
    ("axis = [0.0, 0.0, 0.0]\n", "zero vector"),
])
def test_skin_file_errors(tmp_path: Path, edit: str, message: str) -> None:
    from seaskin_gateway.config_files import default_skin_path

    text = default_skin_path().read_text()
    key = edit.split(" =")[0]
    # replace that key in the last [[taxel]] table (D)
    head, last = text.rsplit("[[taxel]]", 1)
    lines = [edit.rstrip("\n") if ln.startswith(key + " =") else ln for ln in last.splitlines()]
    p = tmp_path / "skin.toml"
    p.write_text(head + "[[taxel]]" + "\n".join(lines) + "\n")
    with pytest.raises(ConfigError, match=message) as err:
        load_skin(p)
    assert "skin.toml: taxel[6]" in str(err.value)
