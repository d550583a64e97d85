"""The seaskin dialect's Python module, generated from ``seaskin.xml`` by pymavlink's mavgen.

:func:`load` generates it once per (XML, pymavlink version) into a cache folder
(``$SEASKIN_CACHE`` or ``~/.cache/seaskin``), atomically, and imports it. Readers (a
ground station, the tests) call the same function to decode GRIP_WRENCH.

``seaskin.xml`` includes ``common.xml`` (taken from the pymavlink install, so nothing
generated lives in the repository). Of common.xml the generator keeps only the messages
the gateway sends or answers (:data:`COMMON_MESSAGES`) and the enums they use: the full
common dialect costs ~65 MB of resident memory once imported, the trimmed one ~2 MB.
Message definitions are copied unchanged, so their CRC extras — and the wire format —
are those of common.xml: any ground station decodes them.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import io
import os
import sys
import tempfile
from functools import lru_cache
from importlib import resources
from pathlib import Path
from types import ModuleType

from ..core.errors import SeaskinError

XML_NAME = "seaskin.xml"
GENERATOR_VERSION = "3"  # part of the cache key: bump when _trimmed/_generate change
COMMON_MESSAGES = ("HEARTBEAT", "STATUSTEXT", "COMMAND_LONG", "COMMAND_ACK", "DEBUG_VECT",
                   "NAMED_VALUE_FLOAT",
                   "SERVO_OUTPUT_RAW")  # the grip assist reads the gripper servo's output
COMMON_ENUMS = ("MAV_TYPE", "MAV_AUTOPILOT", "MAV_STATE", "MAV_MODE_FLAG", "MAV_RESULT",
                "MAV_SEVERITY", "MAV_CMD", "MAV_COMPONENT")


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
    stamp = f"{getattr(pymavlink, '__version__', '')}/{GENERATOR_VERSION}".encode()
    key = hashlib.sha256(xml + stamp).hexdigest()[:16]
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


def _trimmed(xml: bytes) -> bytes:
    """``xml`` with its includes replaced by the parts of them the gateway uses."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(xml)
    defs = _pymavlink_dir() / "dialects" / "v20"
    pending = [e.text or "" for e in root.findall("include")]
    seen: set[str] = set()
    messages: dict[str, ET.Element] = {}
    enums: dict[str, ET.Element] = {}
    version = None
    while pending:
        name = pending.pop()
        if name in seen:
            continue
        seen.add(name)
        inc = ET.parse(defs / name).getroot()
        pending.extend(e.text or "" for e in inc.findall("include"))
        version = version or inc.find("version")
        for m in inc.iter("message"):
            messages.setdefault(m.get("name", ""), m)
        for e in inc.iter("enum"):
            enums.setdefault(e.get("name", ""), e)
    keep_enums = set(COMMON_ENUMS)
    for name in COMMON_MESSAGES:
        if name not in messages:
            raise SeaskinError(f"pymavlink's common.xml has no {name}")
        keep_enums.update(f.get("enum", "") for f in messages[name].iter("field"))
    for inc in root.findall("include"):
        root.remove(inc)
    if version is not None and root.find("version") is None:
        root.insert(0, version)
    own_enums = root.find("enums")
    if own_enums is None:
        own_enums = ET.SubElement(root, "enums")
    own_msgs = root.find("messages")
    if own_msgs is None:
        own_msgs = ET.SubElement(root, "messages")
    for i, name in enumerate(sorted(n for n in keep_enums if n in enums)):
        own_enums.insert(i, enums[name])
    for i, name in enumerate(COMMON_MESSAGES):
        own_msgs.insert(i, messages[name])
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def _generate(xml: bytes, out: Path) -> None:
    from pymavlink.generator import mavgen, mavparse

    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        t = Path(tmp)
        (t / XML_NAME).write_bytes(_trimmed(xml))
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
