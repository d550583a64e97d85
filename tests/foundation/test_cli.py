"""Each console script answers --help, and user mistakes give one line, not a traceback."""

from __future__ import annotations

import subprocess

import pytest
from support import script


@pytest.mark.parametrize("name", ["seaskin-gateway", "seaskin-sim", "seaskin-host"])
def test_help(name: str) -> None:
    out = subprocess.run([script(name), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert f"usage: {name}" in out.stdout


def test_icd_command_summarises_the_dbc() -> None:
    out = subprocess.run([script("seaskin-gateway"), "icd"], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    assert "57 frames" in out and "0x300  DEPTH" in out and "0x197  SKIN_ID_7" in out


def test_user_error_is_one_line(tmp_path) -> None:
    bad = tmp_path / "x.dbc"
    bad.write_text("garbage")
    out = subprocess.run([script("seaskin-gateway"), "icd", "--dbc", str(bad)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert out.stderr.startswith("seaskin-gateway: error:") and "x.dbc" in out.stderr


def test_gateway_import_does_not_import_torch() -> None:
    code = ("import sys, pkgutil, importlib, seaskin_gateway as g\n"
            "for m in pkgutil.walk_packages(g.__path__, g.__name__ + '.'):\n"
            "    importlib.import_module(m.name)\n"
            "sys.exit(1 if 'torch' in sys.modules else 0)\n")
    import sys

    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
