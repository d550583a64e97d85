"""Zenoh key expressions and JSON payloads: the contract between gateway and top-side.

Keys (``<vehicle>`` and ``<finger>`` are names from the gateway config)::

    seaskin/<vehicle>/gripper/<finger>/wrench    every sample (full rate)
    seaskin/<vehicle>/gripper/<finger>/taxels    every sample
    seaskin/<vehicle>/gripper/<finger>/status    1 Hz and on change
    seaskin/<vehicle>/gripper/<finger>/grip      every sample: grasp state, margin, slip
    seaskin/<vehicle>/depth                      every DEPTH frame (20 Hz)
    seaskin/<vehicle>/gateway/health             1 Hz
    seaskin/<vehicle>/gateway/command            queryable: tare, start, stop, set_rate, status
    seaskin/<vehicle>/gateway/log                the gateway's log (Foxglove Log shape)

Every payload is a JSON object with ``"v": SCHEMA_VERSION``; readers must ignore
fields they don't know. Every payload is encoded by :func:`dumps` (orjson): a NaN or ±inf
becomes ``null``, never a bare ``NaN``; Zenoh puts carry the encoding ``application/json``.
Times: ``t`` is the sample's bus timestamp (seconds, the CAN
interface's clock), ``t_pub`` the gateway's wall clock at publication (Unix seconds).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import orjson

SCHEMA_VERSION = 1
ROOT = "seaskin"
_BAD = re.compile(r"[/*$?#\s]")

COMMANDS = ("tare", "start", "stop", "set_rate", "status")


def check_name(kind: str, name: str) -> str:
    """A vehicle or finger name usable inside a key: non-empty, no ``/ * $ ? #`` or spaces."""
    if not name or _BAD.search(name):
        raise ValueError(f"{kind} name {name!r} must be non-empty and contain no / * $ ? # "
                         "or spaces")
    return name


def key_finger(vehicle: str, finger: str, topic: str) -> str:
    return f"{ROOT}/{vehicle}/gripper/{finger}/{topic}"


def key_wrench(vehicle: str, finger: str) -> str:
    return key_finger(vehicle, finger, "wrench")


def key_taxels(vehicle: str, finger: str) -> str:
    return key_finger(vehicle, finger, "taxels")


def key_status(vehicle: str, finger: str) -> str:
    return key_finger(vehicle, finger, "status")


def key_grip(vehicle: str, finger: str) -> str:
    return key_finger(vehicle, finger, "grip")


def key_depth(vehicle: str) -> str:
    return f"{ROOT}/{vehicle}/depth"


def key_health(vehicle: str) -> str:
    return f"{ROOT}/{vehicle}/gateway/health"


def key_command(vehicle: str) -> str:
    return f"{ROOT}/{vehicle}/gateway/command"


def key_log(vehicle: str) -> str:
    return f"{ROOT}/{vehicle}/gateway/log"


def all_vehicles() -> str:
    """Key expression matching everything every gateway publishes."""
    return f"{ROOT}/**"


_KEY_RE = re.compile(rf"^{ROOT}/(?P<vehicle>[^/]+)/(?:gripper/(?P<finger>[^/]+)/"
                     r"(?P<ftopic>wrench|taxels|status|grip)|(?P<vtopic>depth|gateway/health|"
                     r"gateway/log))$")


def parse_key(key: str) -> tuple[str, str | None, str] | None:
    """(vehicle, finger or None, topic) for a seaskin key, or None for any other key."""
    m = _KEY_RE.match(key)
    if not m:
        return None
    if m["ftopic"]:
        return m["vehicle"], m["finger"], m["ftopic"]
    return m["vehicle"], None, m["vtopic"].removeprefix("gateway/")


def _w(values: Sequence[float]) -> dict[str, float]:
    fx, fy, fz, tz = values
    return {"fx": float(fx), "fy": float(fy), "fz": float(fz), "tz": float(tz)}


def wrench_payload(*, vehicle: str, finger: str, node: int, seq: int, t: float, t_pub: float,
                   raw: Sequence[float], filtered: Sequence[float], flags: Iterable[str],
                   contact: bool, frame_id: str = "") -> dict[str, Any]:
    """Force in N, torque about the skin normal in N·m, raw and filtered."""
    return {"v": SCHEMA_VERSION, "vehicle": vehicle, "finger": finger, "node": node,
            "seq": seq, "t": t, "t_pub": t_pub, "frame_id": frame_id or f"{finger}_skin",
            "raw": _w(raw), "filtered": _w(filtered), "flags": sorted(flags),
            "contact": bool(contact)}


def taxels_payload(*, vehicle: str, finger: str, node: int, seq: int, t: float,
                   names: Sequence[str], taxel_v: Sequence[float],
                   saturated: Sequence[bool]) -> dict[str, Any]:
    """Baseline-subtracted taxel volts in the skin's taxel order (sequences of floats and
    booleans: lists or numpy arrays, as :func:`dumps` writes either)."""
    return {"v": SCHEMA_VERSION, "vehicle": vehicle, "finger": finger, "node": node,
            "seq": seq, "t": t, "names": names, "taxel_v": taxel_v, "saturated": saturated}


def status_payload(*, vehicle: str, finger: str, node: int, contact: bool, baseline: str,
                   flags: Iterable[str], skin: Mapping[str, Any] | None,
                   rate_hz: float) -> dict[str, Any]:
    """``baseline`` is 'none', 'settling' or 'settled'; ``skin`` the last SKIN_STATUS."""
    return {"v": SCHEMA_VERSION, "vehicle": vehicle, "finger": finger, "node": node,
            "contact": bool(contact), "baseline": baseline, "flags": sorted(flags),
            "skin": dict(skin) if skin is not None else None, "rate_hz": float(rate_hz)}


GRASP_STATES = ("free", "contact", "holding", "slipping", "released", "dropped")
SLIP_STATES = ("none", "incipient", "gross")


def grip_payload(*, vehicle: str, finger: str, node: int, seq: int, t: float, state: str,
                 margin: float, confidence: float, slip: str, mu: float,
                 event: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The grasp state (one of :data:`GRASP_STATES`), the grip margin 0..1 (1: far from
    slip, 0: at the friction limit; null without a grasp) with its ``confidence`` 0..1,
    ``slip`` (one of :data:`SLIP_STATES`), the finger's friction estimate ``mu`` and, on
    the sample where one happens, the ``event`` ({"kind", "mode"}: see core.grip)."""
    out = {"v": SCHEMA_VERSION, "vehicle": vehicle, "finger": finger, "node": node,
           "seq": seq, "t": t, "state": state, "margin": margin, "confidence": confidence,
           "slip": slip, "mu": mu}
    if event is not None:
        out["event"] = dict(event)
    return out


def depth_payload(*, vehicle: str, t: float, pressure_pa: float, depth_m: float,
                  temperature_c: float, sensor_fault: bool, source: str = "bus",
                  attitude: Sequence[float] | None = None) -> dict[str, Any]:
    """``source``: ``bus`` (the skin bus's DEPTH frame) or ``vehicle`` (the autopilot's,
    through BlueOS mavlink-server); ``attitude``: the vehicle's roll, pitch, yaw (rad)."""
    out = {"v": SCHEMA_VERSION, "vehicle": vehicle, "t": t, "pressure_pa": float(pressure_pa),
           "depth_m": float(depth_m), "temperature_c": float(temperature_c),
           "sensor_fault": bool(sensor_fault), "source": source}
    if attitude is not None:
        roll, pitch, yaw = (float(a) for a in attitude)
        out["attitude"] = {"roll": roll, "pitch": pitch, "yaw": yaw}
    return out


def health_payload(*, vehicle: str, uptime_s: float, counters: Mapping[str, int],
                   rates_hz: Mapping[str, float], latency_ms: Mapping[str, float],
                   model: Mapping[str, Any], alarms: Iterable[str] = (),
                   bus_lag_ms: Mapping[str, float] | None = None,
                   turns: Mapping[str, float] | None = None,
                   assist: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``counters``: frames, samples, dropped, duplicates, unknown_ids, bad_frames, …;
    ``latency_ms``: a sample's bus time → its publication; ``bus_lag_ms``: how old the
    newest frame of a turn was when the loop took it (wall clock − its bus time: the
    backlog in front of the gateway, where the bus stamps with the wall clock); ``turns``:
    the live loop's turns (``per_s``, ``frames_p50``/``_p99`` per turn, ``coalesce_ms_p50``
    /``_p99``/``_max``: how long a turn waited for frames to gather, ``cost_ms_p50``/``_p99``:
    a turn's wall time, ``busy``: the share of turns that found a backlog); ``assist``:
    the grip assist's state (``mode``, ``state`` off|armed|active|stood_down, ``reason``,
    ``pwm_us``…; only when ``[grip] assist`` is not off)."""
    out = {"v": SCHEMA_VERSION, "vehicle": vehicle, "uptime_s": float(uptime_s),
           "counters": dict(counters), "rates_hz": dict(rates_hz),
           "latency_ms": dict(latency_ms), "bus_lag_ms": dict(bus_lag_ms or {}),
           "turns": dict(turns or {}),
           "model": dict(model), "alarms": sorted(alarms)}
    if assist is not None:
        out["assist"] = dict(assist)
    return out


def command_request(command: str, finger: str | None = None, **args: Any) -> dict[str, Any]:
    if command not in COMMANDS:
        raise ValueError(f"unknown command {command!r}; one of {', '.join(COMMANDS)}")
    return {"v": SCHEMA_VERSION, "command": command, "finger": finger, "args": args}


def command_reply(*, ok: bool, result: str, reason: str = "", code: str = "",
                  **extra: Any) -> dict[str, Any]:
    """``result`` is 'applied', 'refused' (valid, but not now: e.g. tare in contact) or
    'error' (not acted on: ``code`` says what kind of fault, e.g. ``bad_type``; see
    ``core.command.REFUSAL_CODES``, plus ``internal``); ``reason`` says why in one line."""
    out = {"v": SCHEMA_VERSION, "ok": bool(ok), "result": result, "reason": reason, **extra}
    if code:
        out["code"] = code
    return out


def wrench_row(*, t: float, node: int, finger: str | None, seq: int, raw_v: Sequence[float],
               taxel_v: Sequence[float], baseline_v: Sequence[float],
               wrench: Sequence[float], wrench_filtered: Sequence[float], depth_pa: float,
               flags: Sequence[str], contact: bool,
               grip: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """One completed sample as the replay's ``.jsonl`` keeps it (volts, N, N·m, Pa), with
    its ``grip`` ({"state", "margin", "confidence", "slip"}, as in the grip payload) when
    the grip stage runs."""
    out = {"t": t, "node": node, "finger": finger, "seq": seq, "raw_v": raw_v,
           "taxel_v": taxel_v, "baseline_v": baseline_v, "wrench": _w(wrench),
           "wrench_filtered": _w(wrench_filtered), "depth_pa": depth_pa,
           "flags": flags, "contact": contact}
    if grip is not None:
        out["grip"] = dict(grip)
    return out


def log_payload(*, t: float, level: int, message: str, name: str) -> dict[str, Any]:
    """A gateway log record in Foxglove's Log shape; ``level`` is Python's logging level
    (DEBUG 10 … CRITICAL 50), written as Foxglove's (DEBUG 1 … FATAL 5)."""
    sec = int(t)
    return {"v": SCHEMA_VERSION, "timestamp": {"sec": sec, "nsec": int((t - sec) * 1e9)},
            "level": min(5, max(1, level // 10)),
            "message": message, "name": name}


def dumps(payload: Any) -> bytes:
    """The one JSON encoder of every payload: compact UTF-8, NaN and ±inf as null."""
    return orjson.dumps(payload, option=orjson.OPT_SERIALIZE_NUMPY)


def loads(data: bytes | bytearray | memoryview | str) -> dict[str, Any]:
    """A payload (strict JSON: ``NaN`` is not a value); ValueError when not one."""
    obj = orjson.loads(bytes(data) if not isinstance(data, str) else data)
    if not isinstance(obj, dict) or "v" not in obj:
        raise ValueError("not a seaskin payload (no version field)")
    return obj


# -- JSON Schemas of the payloads above (draft 2020-12): one definition, used by the
# dive log's MCAP channels, the top-side's validation and the tests. Readers ignore
# fields they don't know, so objects admit more properties than they list.
def _obj(props: Mapping[str, Any], required: Iterable[str] | None = None,
         title: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object", "properties": dict(props),
                           "required": sorted(props if required is None else required)}
    if title:
        out["title"] = title
    return out


_NAME = {"type": "string", "minLength": 1, "maxLength": 64, "pattern": r"^[^/*$?#\s]+$"}
_VERSION = {"const": SCHEMA_VERSION}
_NUM = {"type": "number"}
_NUM_OR_NULL = {"type": ["number", "null"]}  # null where a value is NaN or ±inf
_UINT = {"type": "integer", "minimum": 0}
_FLAGS = {"type": "array", "items": {"type": "string", "minLength": 1, "maxLength": 64},
          "uniqueItems": True}
_AXES = _obj({k: _NUM_OR_NULL for k in ("fx", "fy", "fz", "tz")})
_HEAD = {"v": _VERSION, "vehicle": _NAME, "finger": _NAME, "node": _UINT, "seq": _UINT,
         "t": _NUM}
_MS = {"type": "object", "additionalProperties": _NUM}
_VOLTS = {"type": "array", "items": _NUM_OR_NULL}

_UNIT_OR_NULL = {"oneOf": [{"type": "null"}, {"type": "number", "minimum": 0, "maximum": 1}]}
_GRIP_STATE = {"state": {"enum": list(GRASP_STATES)}, "margin": _UNIT_OR_NULL,
               "confidence": _UNIT_OR_NULL, "slip": {"enum": list(SLIP_STATES)}}

PAYLOAD_SCHEMAS: dict[str, dict[str, Any]] = {
    "wrench": _obj({**_HEAD, "t_pub": _NUM, "frame_id": {"type": "string"},
                    "raw": _AXES, "filtered": _AXES, "flags": _FLAGS,
                    "contact": {"type": "boolean"}}, title="seaskin.Wrench"),
    "taxels": _obj({**_HEAD, "names": {"type": "array", "items": {"type": "string"}},
                    "taxel_v": {"type": "array", "items": _NUM_OR_NULL},
                    "saturated": {"type": "array", "items": {"type": "boolean"}}},
                   title="seaskin.Taxels"),
    "status": _obj({"v": _VERSION, "vehicle": _NAME, "finger": _NAME, "node": _UINT,
                    "contact": {"type": "boolean"},
                    "baseline": {"enum": ["none", "settling", "settled"]},
                    "flags": _FLAGS,
                    "skin": {"oneOf": [{"type": "null"}, _obj(
                        {"uptime_ms": _UINT, "sample_rate_hz": _NUM, "fw_version": _NUM,
                         "errors": {"type": "array", "items": {"type": "string"}}},
                        required=())]},
                    "rate_hz": _NUM}, title="seaskin.Status"),
    "grip": _obj({**_HEAD, **_GRIP_STATE, "mu": _NUM_OR_NULL,
                  "event": _obj({"kind": {"enum": ["incipient", "slip", "restick",
                                                   "released", "dropped"]},
                                 "mode": {"enum": ["linear", "rotational", ""]}})},
                 required=(*_HEAD, "state", "margin", "confidence", "slip", "mu"),
                 title="seaskin.Grip"),
    "depth": _obj({"v": _VERSION, "vehicle": _NAME, "t": _NUM, "pressure_pa": _NUM,
                   "depth_m": _NUM, "temperature_c": _NUM,
                   "sensor_fault": {"type": "boolean"},
                   "source": {"enum": ["bus", "vehicle"]},
                   "attitude": _obj({"roll": _NUM_OR_NULL, "pitch": _NUM_OR_NULL,
                                     "yaw": _NUM_OR_NULL})},
                  required=("v", "vehicle", "t", "pressure_pa", "depth_m", "temperature_c",
                            "sensor_fault"), title="seaskin.Depth"),
    "health": _obj({"v": _VERSION, "vehicle": _NAME, "uptime_s": _NUM,
                    "counters": {"type": "object", "additionalProperties": {"type": "integer"}},
                    "rates_hz": _MS, "latency_ms": _MS, "bus_lag_ms": _MS, "turns": _MS,
                    "model": {"type": "object"},
                    "alarms": {"type": "array", "items": {"type": "string"}},
                    "assist": _obj({"mode": {"enum": ["off", "advise", "servo"]},
                                    "state": {"enum": ["off", "armed", "active",
                                                       "stood_down"]},
                                    "reason": {"type": "string"},
                                    "pwm_us": {"type": ["integer", "null"]}},
                                   required=("mode", "state", "reason"))},
                   required=("v", "vehicle", "uptime_s", "counters"), title="seaskin.Health"),
    "log": _obj({"v": _VERSION, "timestamp": _obj({"sec": _UINT, "nsec": _UINT}),
                 "level": {"type": "integer", "minimum": 0, "maximum": 5},
                 "message": {"type": "string"}, "name": {"type": "string"}},
                title="seaskin.Log"),
}
"""Per published topic (the last part of a seaskin key, as :func:`parse_key` returns it):
what a subscriber receives."""

OTHER_SCHEMAS: dict[str, dict[str, Any]] = {
    "command": _obj({"v": _VERSION, "ok": {"type": "boolean"},
                     "result": {"enum": ["applied", "refused", "error"]},
                     "reason": {"type": "string"}, "code": {"type": "string"}},
                    required=("v", "ok", "result", "reason"), title="seaskin.CommandReply"),
    "wrench_row": _obj({"t": _NUM, "node": _UINT, "finger": {"type": ["string", "null"]},
                        "seq": _UINT, "raw_v": _VOLTS, "taxel_v": _VOLTS,
                        "baseline_v": _VOLTS, "wrench": _AXES, "wrench_filtered": _AXES,
                        "depth_pa": _NUM_OR_NULL, "flags": _FLAGS,
                        "contact": {"type": "boolean"}, "grip": _obj(_GRIP_STATE)},
                       required=("t", "node", "finger", "seq", "raw_v", "taxel_v",
                                 "baseline_v", "wrench", "wrench_filtered", "depth_pa",
                                 "flags", "contact"), title="seaskin.WrenchRow"),
}
"""The payloads that are not published on a topic: ``command``, the command queryable's
reply (``command_reply``), and ``wrench_row``, a line of the replay's ``.jsonl``."""
