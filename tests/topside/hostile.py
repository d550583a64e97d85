"""Hostile Zenoh messages for the top-side, drawn from the payload schemas (hypothesis).

:func:`messages` draws (key, bytes): a payload valid against its topic's schema in
``PAYLOAD_SCHEMAS`` (every field, every type the schema allows), then, most of the
time, broken the way an attacker on a plain router would break it: a field of the wrong
type, NaN or ±Infinity, an integer beyond 2**53, a number that overflows, a missing
field, deep nesting, unknown fields, a payload naming another vehicle, a bad name in
the key, a key of no topic, bytes that are not JSON or not UTF-8.

:func:`verdict` says what the hub must do with it, decided independently of the hub:
Python's own parser, a walk for non-finite numbers and the ``jsonschema`` validator.
"""

from __future__ import annotations

import json
import math
from typing import Any

import jsonschema
from hypothesis import strategies as st
from seaskin_gateway.core.schema import PAYLOAD_SCHEMAS, ROOT, parse_key
from seaskin_host.topside.hub import Limits

VALIDATORS = {t: jsonschema.Draft202012Validator(s) for t, s in PAYLOAD_SCHEMAS.items()}
NAME = jsonschema.Draft202012Validator(PAYLOAD_SCHEMAS["wrench"]["properties"]["vehicle"])
FINGER_TOPICS = tuple(t for t, s in PAYLOAD_SCHEMAS.items() if "finger" in s["required"])
KEY_SUFFIX = {"depth": "depth", "health": "gateway/health", "log": "gateway/log"}

_names = st.sampled_from(["rov1", "rov2", "auv-9", "ü"])
_bad_names = st.sampled_from(["", "a b", "x*", "x$", "q?", "#", "n" * 65, "tab\t"])
_finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
_hostile_numbers = st.sampled_from([math.nan, math.inf, -math.inf, 2**53 + 1, -(2**64),
                                    10**30, 1e308])
_json_leaf = st.one_of(st.none(), st.booleans(), st.integers(-(2**53), 2**53), _finite,
                       st.text(max_size=20))
_any_json = st.recursive(_json_leaf, lambda kids: st.one_of(
    st.lists(kids, max_size=4), st.dictionaries(st.text(max_size=8), kids, max_size=4)),
    max_leaves=12)
_hostile_value = st.one_of(_any_json, _hostile_numbers)


def value(schema: dict[str, Any]) -> st.SearchStrategy[Any]:
    """Any value valid against ``schema`` (the subset of JSON Schema the payloads use)."""
    if "const" in schema:
        return st.just(schema["const"])
    if "enum" in schema:
        return st.sampled_from(schema["enum"])
    if "oneOf" in schema:
        return st.one_of(*(value(s) for s in schema["oneOf"]))
    types = schema.get("type", ["null", "boolean", "integer", "number", "string", "array",
                                "object"])
    types = types if isinstance(types, list) else [types]
    return st.one_of(*(_of_type(t, schema) for t in types))


def _of_type(t: str, schema: dict[str, Any]) -> st.SearchStrategy[Any]:
    if t == "null":
        return st.none()
    if t == "boolean":
        return st.booleans()
    if t == "integer":
        return st.integers(schema.get("minimum", -(2**53)), schema.get("maximum", 2**53))
    if t == "number":
        return st.one_of(st.integers(int(schema.get("minimum", -(2**40))), 2**40),
                         st.floats(schema.get("minimum"), schema.get("maximum"),
                                   allow_nan=False, allow_infinity=False))
    if t == "string":
        if "pattern" in schema:
            return _names
        return st.text(min_size=schema.get("minLength", 0),
                       max_size=min(schema.get("maxLength", 24), 24))
    if t == "array":
        items = value(schema.get("items", {}))
        return st.lists(items, max_size=8, unique_by=(
            (lambda x: json.dumps(x, sort_keys=True)) if schema.get("uniqueItems") else None))
    if t == "object":
        props = schema.get("properties", {})
        required = set(schema.get("required", ()))
        extra = schema.get("additionalProperties")
        fixed = st.fixed_dictionaries(
            {k: value(s) for k, s in props.items() if k in required},
            optional={k: value(s) for k, s in props.items() if k not in required})
        if isinstance(extra, dict):
            more = st.dictionaries(st.text(min_size=1, max_size=8).filter(
                lambda k: k not in props), value(extra), max_size=4)
            return st.tuples(fixed, more).map(lambda p: {**p[1], **p[0]})
        return fixed
    raise AssertionError(t)


def _mutate(draw: st.DrawFn, payload: dict[str, Any]) -> dict[str, Any]:
    """One hostile change to a valid payload (or none)."""
    how = draw(st.sampled_from(["none", "none", "field", "field", "nested", "drop",
                                "unknown", "vehicle"]))
    out = dict(payload)
    if how == "field" and out:
        out[draw(st.sampled_from(sorted(out)))] = draw(_hostile_value)
    elif how == "nested":
        objs = [k for k, v in out.items() if isinstance(v, dict) and v]
        if objs:
            k = draw(st.sampled_from(objs))
            inner = dict(out[k])
            inner[draw(st.sampled_from(sorted(inner)))] = draw(_hostile_value)
            out[k] = inner
    elif how == "drop" and out:
        out.pop(draw(st.sampled_from(sorted(out))))
    elif how == "unknown":
        out[draw(st.text(min_size=1, max_size=8))] = draw(_hostile_value)
    elif how == "vehicle" and "vehicle" in out:
        out["vehicle"] = draw(st.one_of(_names, _bad_names))
    return out


@st.composite
def messages(draw: st.DrawFn) -> tuple[str, bytes]:
    topic = draw(st.sampled_from(sorted(PAYLOAD_SCHEMAS)))
    vehicle = draw(st.one_of(_names, _names, _names, _bad_names))
    finger = draw(st.sampled_from(["f0", "f1", "thumb"])) if topic in FINGER_TOPICS else None
    key = (f"{ROOT}/{vehicle}/gripper/{finger}/{topic}" if finger is not None
           else f"{ROOT}/{vehicle}/{KEY_SUFFIX[topic]}")
    if draw(st.sampled_from([False] * 30 + [True])):
        key = f"{ROOT}/{vehicle}/gripper/{topic}"  # no topic's key
    payload = draw(value(PAYLOAD_SCHEMAS[topic]))
    if "vehicle" in payload:
        payload["vehicle"] = vehicle
    if finger is not None and "finger" in payload:
        payload["finger"] = finger
    payload = _mutate(draw, payload)
    data = json.dumps(payload, allow_nan=True).encode()
    tail = draw(st.sampled_from(["", "", "", "", "", "truncate", "garbage", "latin1",
                                 "array", "huge", "deep"]))
    if tail == "truncate":
        data = data[:draw(st.integers(0, max(0, len(data) - 1)))]
    elif tail == "garbage":
        data = draw(st.binary(max_size=40))
    elif tail == "latin1":
        data = data + b"\xff"
    elif tail == "array":
        data = b"[" + data + b"]"
    elif tail == "deep":  # nested past any recursion limit, inside the size limit
        n = draw(st.one_of(st.integers(240, 260), st.integers(1, 6000)))
        data = data[:-1] + b',"deep":' + b"[" * n + b"]" * n + b"}" if data.endswith(b"}") \
            else b"[" * n + b"]" * n
    elif tail == "huge":
        data = json.dumps({**payload, "pad": "x" * Limits.max_payload_bytes}).encode()
    return key, data


def _finite(x: Any) -> bool:
    """No NaN, no infinity, no integer beyond 2**53, however deep (an explicit stack)."""
    stack = [x]
    while stack:
        y = stack.pop()
        if isinstance(y, float) and not math.isfinite(y):
            return False
        if isinstance(y, int) and not isinstance(y, bool) and abs(y) > 2**53:
            return False
        if isinstance(y, list):
            stack.extend(y)
        elif isinstance(y, dict):
            stack.extend(y.values())
    return True


def _no_constants(token: str) -> Any:
    raise ValueError(token)


def verdict(key: str, data: bytes, max_payload_bytes: int = Limits.max_payload_bytes) -> str:
    """'foreign', 'refused', 'bad' or 'taken': what the hub must count this message as."""
    parsed = parse_key(key)
    if parsed is None:
        return "foreign"
    vehicle, finger, topic = parsed
    if not NAME.is_valid(vehicle) or (finger is not None and not NAME.is_valid(finger)):
        return "refused"
    if len(data) > max_payload_bytes:
        return "bad"
    if data.count(b"[") + data.count(b"{") > 256:  # the hub's nesting bound
        return "bad"
    try:
        obj = json.loads(data.decode("utf-8"), parse_constant=_no_constants)
    except (ValueError, RecursionError):
        return "bad"
    if not _finite(obj) or not isinstance(obj, dict):
        return "bad"
    if not VALIDATORS[topic].is_valid(obj):
        return "refused"
    if obj.get("vehicle", vehicle) != vehicle or (finger is not None
                                                  and obj.get("finger") != finger):
        return "refused"
    return "taken"
