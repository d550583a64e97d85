"""BlueOS mavlink-server's Zenoh JSON → depth and attitude (no I/O: values in, values out).

mavlink-server (bluerobotics/mavlink-server, ``drivers/zenoh/json.rs``) puts every MAVLink
message it routes on ``mavlink/out`` and on ``mavlink/<system_id>/<component_id>/<NAME>``
(and each field below that), encoding ``application/json``, as its ``MAVLinkJSON``
struct serialised by serde::

    {"header": {"system_id": 1, "component_id": 1, "sequence": 17, "message_id": 137},
     "message": {"type": "SCALED_PRESSURE2", "time_boot_ms": 51234, "press_abs": 1329.5,
                 "press_diff": 0.0, "temperature": 1840, "temperature_press_diff": 0}}

``header`` is rust-mavlink's ``MavHeader`` (``system_id``, ``component_id``, ``sequence``)
flattened, plus an optional ``message_id``; ``message`` is rust-mavlink's message enum,
tagged by ``type`` (the message name), its fields by their MAVLink names and units
(enums as ``{"type": "NAME"}``). Written with json5's serialiser: NaN and Infinity may
appear as bare words, which Python's ``json`` reads.

Depth, by message (ArduSub):

* ``SCALED_PRESSURE2`` (the external depth sensor, a Bar30 on the second barometer;
  ``SCALED_PRESSURE`` / ``SCALED_PRESSURE3`` likewise): ``press_abs`` hPa → Pa,
  ``temperature`` cdegC → °C. The pressure itself: the baseline's pressure steps and
  transients work as with the skin bus's DEPTH frames.
* ``VFR_HUD``: ``alt`` m (negative below the surface) and ``GLOBAL_POSITION_INT``:
  ``relative_alt`` mm — depths, turned into pressure with the gateway's seawater
  constants (``core.depth``: 101,325 Pa at the surface, ρ g = 1025 · 9.80665 Pa/m).
  No temperature: NaN.

``ATTITUDE``: ``roll``, ``pitch``, ``yaw`` in rad.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from ..core.depth import PA_PER_M, SURFACE_PA
from ..core.types import DepthReading

#: The key mavlink-server publishes a message's JSON on.
KEY = "mavlink/{system_id}/{component_id}/{name}"
PRESSURE_MESSAGES = ("SCALED_PRESSURE", "SCALED_PRESSURE2", "SCALED_PRESSURE3")
DEPTH_MESSAGES = (*PRESSURE_MESSAGES, "VFR_HUD", "GLOBAL_POSITION_INT")


class MavJsonError(ValueError):
    """A payload that is not mavlink-server's MAVLinkJSON."""


@dataclass(frozen=True)
class MavJson:
    system_id: int
    component_id: int
    sequence: int
    name: str  # the message's ``type``
    fields: dict[str, Any]


def key(system_id: int, component_id: int, name: str) -> str:
    return KEY.format(system_id=system_id, component_id=component_id, name=name)


def parse(payload: bytes | str) -> MavJson:
    """One ``mavlink/<sysid>/<compid>/<NAME>`` (or ``mavlink/out``) payload."""
    try:
        doc = json.loads(payload)
    except (ValueError, UnicodeDecodeError) as exc:
        raise MavJsonError(f"not JSON: {exc}") from None
    if not isinstance(doc, dict):
        raise MavJsonError("not a JSON object")
    header, message = doc.get("header"), doc.get("message")
    if not isinstance(header, dict) or not isinstance(message, dict):
        raise MavJsonError("no 'header' and 'message' objects")
    name = message.get("type")
    if not isinstance(name, str):
        raise MavJsonError("message without a 'type' (its name)")
    try:
        ids = [int(header[k]) for k in ("system_id", "component_id")]
    except (KeyError, TypeError, ValueError):
        raise MavJsonError("header without integer system_id and component_id") from None
    seq = header.get("sequence", 0)
    return MavJson(ids[0], ids[1], int(seq) if isinstance(seq, int) else 0, name,
                   {k: v for k, v in message.items() if k != "type"})


def _num(fields: dict[str, Any], name: str) -> float:
    v = fields.get(name)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise MavJsonError(f"field {name!r} missing or not a number")
    return float(v)


def depth_reading(m: MavJson, timestamp: float,
                  attitude: tuple[float, float, float] | None = None) -> DepthReading | None:
    """A vehicle DepthReading (``source="vehicle"``) from a depth message, stamped
    ``timestamp`` (the gateway's bus clock at receipt); None for other messages. A value
    that is not finite gives a reading with ``sensor_fault`` (so ``depth_unknown``)."""
    f = m.fields
    temperature = math.nan
    if m.name in PRESSURE_MESSAGES:
        pressure = _num(f, "press_abs") * 100.0  # hPa
        temperature = _num(f, "temperature") / 100.0  # cdegC
    elif m.name == "VFR_HUD":
        pressure = SURFACE_PA + max(0.0, -_num(f, "alt")) * PA_PER_M
    elif m.name == "GLOBAL_POSITION_INT":
        pressure = SURFACE_PA + max(0.0, -_num(f, "relative_alt") / 1000.0) * PA_PER_M
    else:
        return None
    fault = not math.isfinite(pressure) or pressure <= 0.0
    return DepthReading(m.sequence & 0xFF, 0 if fault else round(pressure), temperature,
                        fault, timestamp, source="vehicle", attitude=attitude)


def attitude(m: MavJson) -> tuple[float, float, float] | None:
    """(roll, pitch, yaw) rad from ATTITUDE; None for other messages or non-finite values."""
    if m.name != "ATTITUDE":
        return None
    rpy = (_num(m.fields, "roll"), _num(m.fields, "pitch"), _num(m.fields, "yaw"))
    return rpy if all(math.isfinite(a) for a in rpy) else None


def payload(system_id: int, component_id: int, name: str, sequence: int = 0,
            message_id: int | None = None, **fields: Any) -> str:
    """A payload in mavlink-server's shape (for tests and emulators)."""
    return json.dumps({"header": {"system_id": system_id, "component_id": component_id,
                                  "sequence": sequence, "message_id": message_id},
                       "message": {"type": name, **fields}})
