"""Foxglove channels: one topic name, encoding and schema per stream, live and recorded.

The live Foxglove server (``seaskin-host foxglove``) and the dive log's MCAP
(``sinks/mcap_out.py``) both take their channels from here, so a layout made on the
live server opens a recorded dive too. Pure: no I/O, no ``foxglove`` import (the gateway
does not depend on the Foxglove SDK).

* :func:`channel_for_key` — the one helper for topic naming and schema choice: a seaskin
  Zenoh key's channel is the key with a leading ``/``, JSON-encoded, with its payload's
  JSON Schema (``schema.PAYLOAD_SCHEMAS``), except the gateway log, which is
  ``foxglove.Log`` (Foxglove's own schema, JSON-encoded: :func:`log_message`).
* :func:`scene_channel` / :func:`tf_channel` — per vehicle, the wrench as arrows
  (``foxglove.SceneUpdate``, one arrow per finger, in the finger's frame, length ∝ force)
  and the finger frames (``foxglove.FrameTransforms``, a display convention: the fingers
  side by side in ``<vehicle>_gripper``, :data:`FINGER_SPACING_M` apart).

Foxglove's schemas are written here as JSON Schemas of the fields Foxglove documents for
them (the app recognises them by schema name in any encoding). Messages built by
:func:`scene_update`, :func:`frame_transforms` and :func:`log_message` carry every field.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from . import schema

SCENE_HZ = 30.0  # arrows per second, per vehicle (the wrench itself goes at full rate)
TF_PERIOD_S = 1.0  # finger frames, re-sent so a late subscriber or a seek finds them
ARROW_M_PER_N = 0.005  # arrow length: 5 mm per newton (20 N: 10 cm)
FINGER_SPACING_M = 0.05  # finger frames side by side along the gripper frame's y axis


def _o(props: Mapping[str, Any]) -> dict[str, Any]:
    return {"type": "object", "properties": dict(props), "required": sorted(props)}


_N = {"type": "number"}
_TIME = _o({"sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}})
_DURATION = _o({"sec": {"type": "integer"},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}})
_VEC3 = _o({"x": _N, "y": _N, "z": _N})
_QUAT = _o({"x": _N, "y": _N, "z": _N, "w": _N})
_POSE = _o({"position": _VEC3, "orientation": _QUAT})
_COLOR = _o({"r": _N, "g": _N, "b": _N, "a": _N})
_ARROW = _o({"pose": _POSE, "shaft_length": _N, "shaft_diameter": _N, "head_length": _N,
             "head_diameter": _N, "color": _COLOR})
_ANY_LIST = {"type": "array", "items": {"type": "object"}}  # primitives not used here
_ENTITY = _o({"timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
              "lifetime": _DURATION, "frame_locked": {"type": "boolean"},
              "metadata": {"type": "array", "items": _o({"key": {"type": "string"},
                                                         "value": {"type": "string"}})},
              "arrows": {"type": "array", "items": _ARROW},
              **{k: _ANY_LIST for k in ("cubes", "spheres", "cylinders", "lines",
                                        "triangles", "texts", "models")}})
_DELETION = _o({"timestamp": _TIME, "type": {"enum": [0, 1]}, "id": {"type": "string"}})

FOXGLOVE_SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.Log": {**_o({
        "timestamp": _TIME, "level": {"enum": [0, 1, 2, 3, 4, 5]},
        "message": {"type": "string"}, "name": {"type": "string"},
        "file": {"type": "string"}, "line": {"type": "integer", "minimum": 0}}),
        "title": "foxglove.Log"},
    "foxglove.SceneUpdate": {**_o({"deletions": {"type": "array", "items": _DELETION},
                                   "entities": {"type": "array", "items": _ENTITY}}),
                             "title": "foxglove.SceneUpdate"},
    "foxglove.FrameTransforms": {**_o({"transforms": {"type": "array", "items": _o({
        "timestamp": _TIME, "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"}, "translation": _VEC3, "rotation": _QUAT})}}),
        "title": "foxglove.FrameTransforms"},
}
"""JSON Schemas (draft 2020-12) of the Foxglove message types the channels use."""


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """A Foxglove channel: topic, message encoding, and its schema (name, encoding, text)."""

    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes

    @property
    def json_schema(self) -> dict[str, Any]:
        return dict(json.loads(self.schema_data))


_SCHEMA_TEXT: dict[str, bytes] = {}  # schema title → its text, made once


def _spec(topic: str, js: Mapping[str, Any]) -> ChannelSpec:
    name = str(js["title"])
    data = _SCHEMA_TEXT.get(name)
    if data is None:
        data = _SCHEMA_TEXT[name] = json.dumps(js, sort_keys=True,
                                               separators=(",", ":")).encode()
    return ChannelSpec(topic, "json", name, "jsonschema", data)


def topic_of(key: str) -> str:
    """The Foxglove topic of a Zenoh key: the key with a leading ``/``."""
    return "/" + key.lstrip("/")


def channel_for_key(key: str) -> ChannelSpec | None:
    """The channel of a seaskin Zenoh key (None for a key of no seaskin topic)."""
    parsed = schema.parse_key(key)
    if parsed is None:
        return None
    topic = parsed[2]
    if topic == "log":
        return _spec(topic_of(key), FOXGLOVE_SCHEMAS["foxglove.Log"])
    return _spec(topic_of(key), schema.PAYLOAD_SCHEMAS[topic])


def scene_channel(vehicle: str) -> ChannelSpec:
    return _spec(f"/{schema.ROOT}/{vehicle}/gripper/wrench_arrows",
                 FOXGLOVE_SCHEMAS["foxglove.SceneUpdate"])


def tf_channel(vehicle: str) -> ChannelSpec:
    return _spec(f"/{schema.ROOT}/{vehicle}/gripper/tf",
                 FOXGLOVE_SCHEMAS["foxglove.FrameTransforms"])


def gripper_frame(vehicle: str) -> str:
    return f"{vehicle}_gripper"


def expected_topics(vehicle: str, fingers: Iterable[str], *, grip: bool = True) -> set[str]:
    """Every topic a vehicle with these fingers gets once each stream has sent."""
    out = {topic_of(schema.key_depth(vehicle)), topic_of(schema.key_health(vehicle)),
           topic_of(schema.key_log(vehicle)), scene_channel(vehicle).topic,
           tf_channel(vehicle).topic}
    kinds = ("wrench", "taxels", "status", *(("grip",) if grip else ()))
    for f in fingers:
        out.update(topic_of(schema.key_finger(vehicle, f, k)) for k in kinds)
    return out


def stamp(t: float) -> dict[str, int]:
    """A Foxglove time from seconds (never negative; nsec in 0..999,999,999)."""
    t = max(0.0, float(t)) if math.isfinite(t) else 0.0
    sec = int(t)
    return {"sec": sec, "nsec": min(999_999_999, round((t - sec) * 1e9))}


def log_message(payload: Mapping[str, Any]) -> dict[str, Any]:
    """A gateway log payload (``schema.log_payload``) as a complete ``foxglove.Log``."""
    ts = payload.get("timestamp") or {}
    return {"timestamp": {"sec": int(ts.get("sec", 0)), "nsec": int(ts.get("nsec", 0))},
            "level": int(payload.get("level", 0)), "message": str(payload.get("message", "")),
            "name": str(payload.get("name", "")), "file": str(payload.get("file", "")),
            "line": int(payload.get("line", 0))}


def _toward(v: Sequence[float]) -> dict[str, float]:
    """The unit quaternion turning +x (an arrow's direction) onto ``v``."""
    x, y, z = v
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        return {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    x, y, z = x / n, y / n, z / n
    if x < -1 + 1e-9:  # opposite: half a turn about z
        return {"x": 0.0, "y": 0.0, "z": 1.0, "w": 0.0}
    w, qy, qz = 1.0 + x, -z, y  # cross((1,0,0), v) = (0, -z, y)
    m = math.sqrt(w * w + qy * qy + qz * qz)
    return {"x": 0.0, "y": qy / m, "z": qz / m, "w": w / m}


def _arrow(force: Sequence[float | None], color: Mapping[str, float]) -> dict[str, Any]:
    f = [float(c) if c is not None and math.isfinite(c) else 0.0 for c in force]
    magnitude = math.sqrt(sum(c * c for c in f))
    return {"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": _toward(f)},
            "shaft_length": magnitude * ARROW_M_PER_N, "shaft_diameter": 0.004,
            "head_length": 0.01 if magnitude > 0 else 0.0, "head_diameter": 0.01,
            "color": dict(color)}


_OK = {"r": 0.1, "g": 0.6, "b": 1.0, "a": 1.0}
_ALARM = {"r": 1.0, "g": 0.15, "b": 0.1, "a": 1.0}
_QUIET = frozenset({"contact"})  # flags that are not alarms


def scene_update(wrenches: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """One ``foxglove.SceneUpdate``: an arrow per wrench payload (the latest of each
    finger), the filtered force in the payload's ``frame_id``, red while it has an alarm
    flag. The entity id is the finger, so each arrow replaces that finger's last one."""
    entities = []
    for w in wrenches:
        f = w.get("filtered") or {}
        alarm = bool(set(w.get("flags") or ()) - _QUIET)
        entities.append({
            "timestamp": stamp(float(w.get("t", 0.0))),
            "frame_id": str(w.get("frame_id") or f"{w.get('finger')}_skin"),
            "id": f"{w.get('finger')}", "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": True,
            "metadata": [{"key": "vehicle", "value": str(w.get("vehicle", ""))}],
            "arrows": [_arrow((f.get("fx"), f.get("fy"), f.get("fz")),
                              _ALARM if alarm else _OK)],
            "cubes": [], "spheres": [], "cylinders": [], "lines": [], "triangles": [],
            "texts": [], "models": []})
    return {"deletions": [], "entities": entities}


def frame_transforms(vehicle: str, frames: Sequence[str], t: float) -> dict[str, Any]:
    """``foxglove.FrameTransforms``: each finger frame (in finger order) in the gripper
    frame, :data:`FINGER_SPACING_M` apart along y, centred, not rotated."""
    mid = (len(frames) - 1) / 2
    return {"transforms": [
        {"timestamp": stamp(t), "parent_frame_id": gripper_frame(vehicle),
         "child_frame_id": fid,
         "translation": {"x": 0.0, "y": (i - mid) * FINGER_SPACING_M, "z": 0.0},
         "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
        for i, fid in enumerate(frames)]}


class SceneClock:
    """When a vehicle's next arrows and frames are due (by message time, seconds)."""

    def __init__(self, scene_hz: float = SCENE_HZ, tf_period_s: float = TF_PERIOD_S) -> None:
        self.scene_dt = 1.0 / scene_hz
        self.tf_period_s = tf_period_s
        self._scene_at = -math.inf
        self._tf_at = -math.inf

    def scene_due(self, t: float) -> bool:
        if t < self._scene_at:
            return False
        # the next one dt after this one, or after the slot it was due in (no drift)
        slot = self._scene_at + self.scene_dt
        self._scene_at = slot if self._scene_at <= t < slot else t + self.scene_dt
        return True

    def tf_due(self, t: float, force: bool = False) -> bool:
        if t < self._tf_at and not force:
            return False
        self._tf_at = t + self.tf_period_s
        return True
