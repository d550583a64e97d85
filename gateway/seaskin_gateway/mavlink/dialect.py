"""The seaskin dialect's Python module, generated from ``seaskin.xml`` by pymavlink's mavgen.

:func:`load` generates it once per (XML, pymavlink version) into a cache folder
(``$SEASKIN_CACHE`` or ``~/.cache/seaskin``), atomically, and imports it. The XML
includes ``common.xml``, which is taken from the pymavlink install, so nothing
generated lives in the repository. Readers (a ground station, the tests) call the same
function to decode GRIP_WRENCH.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import io
import os
import shutil
import sys
import tempfile
from functools import lru_cache
from importlib import resources
from pathlib import Path
from types import ModuleType

from ..core.errors import SeaskinError

XML_NAME = "seaskin.xml"


def xml_path() -> Path:
    return Path(str(resources.files("seaskin_gateway.mavlink") / XML_NAME))


def _cache_root() -> Path:
    root = os.environ.get("SEASKIN_CACHE")
    if root:
        return Path(root) / "mavlink"
    return Path.home() / ".cache" / "seaskin" / "mavlink"


def _pymavlink_dir() -> Path:
    import pymavlink

    return Path(pymavlink.__file__).parent


@lru_cache(maxsize=1)
def load() -> ModuleType:
    """The generated dialect module (MAVLink 2), generating it on first use."""
    import pymavlink

    xml = xml_path().read_bytes()
    key = hashlib.sha256(xml + getattr(pymavlink, "__version__", "").encode()).hexdigest()[:16]
    out = _cache_root() / key / "seaskin_mavlink.py"
    if not out.exists():
        _generate(xml, out)
    spec = importlib.util.spec_from_file_location(f"seaskin_mavlink_{key}", out)
    if spec is None or spec.loader is None:
        raise SeaskinError(f"{out}: cannot import the generated MAVLink dialect")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _generate(xml: bytes, out: Path) -> None:
    from pymavlink.generator import mavgen, mavparse

    defs = _pymavlink_dir() / "dialects" / "v20"
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        t = Path(tmp)
        for name in ("common.xml", "standard.xml", "minimal.xml"):
            shutil.copy(defs / name, t / name)
        (t / XML_NAME).write_bytes(xml)
        py = t / "seaskin_mavlink.py"
        opts = mavgen.Opts(str(py), wire_protocol=mavparse.PROTOCOL_2_0, language="Python3",
                           validate=False)
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                ok = mavgen.mavgen(opts, [str(t / XML_NAME)])
        except Exception as exc:
            raise SeaskinError(f"{xml_path()}: mavgen failed: {exc}") from None
        if not ok or not py.exists():
            raise SeaskinError(f"{xml_path()}: mavgen produced nothing")
        os.replace(py, out)
