"""The core is pure: nothing under ``seaskin_gateway/core/`` opens files, sockets or
sessions, or imports a library that does; readers and sessions come in from the edges.

The check walks every core module's syntax tree: forbidden imports (by top-level name),
calls of the builtin ``open``, of ``os`` functions and of the file-system methods of
``pathlib``, and relative imports that leave the core package.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from support import ROOT

CORE = ROOT / "gateway" / "seaskin_gateway" / "core"

FORBIDDEN_MODULES = frozenset({
    "can", "can_remote", "zenoh", "onnxruntime", "mcap", "pymavlink", "torch", "socket",
    "socketserver", "ssl", "selectors", "asyncio", "subprocess", "tempfile", "shutil",
    "sqlite3", "http", "urllib", "io", "os", "mmap", "importlib.resources", "asammdf",
})
# file-system methods (pathlib.Path and friends) and file readers of other libraries
FORBIDDEN_METHODS = frozenset({
    "read_text", "write_text", "read_bytes", "write_bytes", "open", "exists", "is_file",
    "is_dir", "stat", "lstat", "mkdir", "unlink", "rmdir", "touch", "rename", "iterdir",
    "glob", "rglob", "load_file", "fdopen", "samefile", "resolve",
})
def violations(source: str, name: str = "<src>") -> list[str]:
    """What in ``source`` (a core module's text) is I/O or leaves the core."""
    tree = ast.parse(source, name)
    found: list[str] = []

    def imported(module: str, line: int) -> None:
        parts = module.split(".")
        for i in range(1, len(parts) + 1):
            if ".".join(parts[:i]) in FORBIDDEN_MODULES:
                found.append(f"{line}: import {module}")
                return

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                imported(a.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            if node.level >= 2 or (node.level == 0 and node.module
                                   and node.module.startswith("seaskin_gateway")
                                   and not node.module.startswith("seaskin_gateway.core")):
                found.append(f"{node.lineno}: import from outside the core "
                             f"({'.' * node.level}{node.module or ''})")
            elif node.level == 0 and node.module:
                imported(node.module, node.lineno)
                for a in node.names:
                    imported(f"{node.module}.{a.name}", node.lineno)
        elif isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Name) and f.id == "open":
                found.append(f"{node.lineno}: call open")
            elif isinstance(f, ast.Attribute):
                if f.attr in FORBIDDEN_METHODS:
                    found.append(f"{node.lineno}: call .{f.attr}")
                elif isinstance(f.value, ast.Name) and f.value.id in ("os", "shutil", "io"):
                    found.append(f"{node.lineno}: call {f.value.id}.{f.attr}")
    return found


def _core_files() -> list[Path]:
    files = sorted(CORE.rglob("*.py"))
    assert len(files) > 10, CORE  # the walk sees the core
    return files


@pytest.mark.parametrize("path", _core_files(), ids=lambda p: p.name)
def test_core_module_is_pure(path: Path) -> None:
    bad = violations(path.read_text(encoding="utf-8"), str(path))
    assert not bad, f"{path.relative_to(ROOT)}: I/O in the pure core: {bad}"


@pytest.mark.parametrize("snippet", [
    "import can",
    "import can.io.blf",
    "from can import LogReader",
    "import onnxruntime as ort",
    "def f():\n    import zenoh\n",
    "from mcap.writer import Writer",
    "import socket",
    "from importlib import resources",
    "from ..logs import read_samples",
    "from seaskin_gateway.modelfiles import load_card",
    "x = open('f')",
    "from pathlib import Path\nPath('x').read_text()",
    "p.write_bytes(b'')",
    "import os\nos.replace('a', 'b')",
    "p.exists()",
    "import cantools\ncantools.database.load_file('x.dbc')",
])
def test_the_check_catches(snippet: str) -> None:
    assert violations(snippet), snippet


def test_the_check_lets_pure_code_pass() -> None:
    assert violations("from pathlib import Path\nimport numpy as np\nfrom .icd import Icd\n"
                      "p = Path('a') / 'b'\nq = p.parent.name\ns = 'a'.replace('a', 'b')\n") == []
