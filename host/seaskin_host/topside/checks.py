"""The payload schemas compiled into fast checks, once, at load; and strict JSON parsing.

``seaskin_gateway.core.schema.PAYLOAD_SCHEMAS`` is the one definition of every payload
(JSON Schema, draft 2020-12). A general validator walks a schema for every message;
the hub sees thousands a second, so :func:`compile_schema` turns each schema into a
tree of closures when this module loads (as cantools decides its conversions at load
time): each keyword becomes one small test, and a keyword it does not know is an error
at load, so a check can never silently ignore part of its schema. The verdicts agree
with the independent ``jsonschema`` validator (``tests/topside/test_checks.py``).

:func:`strict_loads` is what JSON is: no ``NaN``/``Infinity`` (Python's parser takes
them, a browser's does not), no number that overflows to infinity, no integer a double
cannot hold exactly, no more than :data:`MAX_BRACKETS` brackets (the payloads have a
dozen). What it returns can be written back with ``allow_nan=False``.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping
from typing import Any

from seaskin_gateway.core.schema import PAYLOAD_SCHEMAS

Check = Callable[[Any], str | None]  # None when valid, else what is wrong (path: reason)

MAX_SAFE_INT = 2**53  # beyond it a double (the browser's number) is not exact
MAX_BRACKETS = 256  # '[' and '{' in a message: bounds nesting below any recursion limit


class StrictJSONError(ValueError):
    """Not strict JSON: a NaN or infinity, or an integer a double cannot hold."""


def _constant(token: str) -> Any:
    raise StrictJSONError(f"{token} is not JSON")


def _float(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):
        raise StrictJSONError(f"{text} overflows a double")
    return x


def _int(text: str) -> int:
    if len(text) > 17:  # cheap test first: up to 16 digits and a sign is always exact
        raise StrictJSONError(f"integer {text[:20]}… is too large")
    x = int(text)
    if abs(x) > MAX_SAFE_INT:
        raise StrictJSONError(f"integer {text} is beyond 2**53")
    return x


_DECODER = json.JSONDecoder(parse_constant=_constant, parse_float=_float, parse_int=_int)


def strict_loads(data: bytes | bytearray | memoryview | str, *,
                 max_brackets: int | None = MAX_BRACKETS) -> Any:
    """Parse strict JSON with at most ``max_brackets`` opening brackets (so the verdict
    never depends on the caller's stack depth; None: any); raises ValueError
    (StrictJSONError, JSONDecodeError, UnicodeDecodeError)."""
    text = data if isinstance(data, str) else bytes(data).decode("utf-8")
    if max_brackets is not None and text.count("[") + text.count("{") > max_brackets:
        raise StrictJSONError(f"more than {max_brackets} brackets")
    return _DECODER.decode(text)


def strict_dumps(obj: Any) -> str:
    """Compact JSON that a browser's ``JSON.parse`` accepts (raises on NaN/inf)."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


# -- the compiler ---------------------------------------------------------------------------
def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _is_integer(x: Any) -> bool:  # JSON Schema: 1.0 is an integer
    return (isinstance(x, int) and not isinstance(x, bool)) or (
        isinstance(x, float) and x.is_integer())


_TYPES: dict[str, Callable[[Any], bool]] = {
    "object": lambda x: isinstance(x, dict),
    "array": lambda x: isinstance(x, list),
    "string": lambda x: isinstance(x, str),
    "number": _is_number,
    "integer": _is_integer,
    "boolean": lambda x: isinstance(x, bool),
    "null": lambda x: x is None,
}


# The Python types ``json`` parses each JSON type into (bool is not a number; a whole
# float is also an integer, handled beside).
_EXACT: dict[str, tuple[type, ...]] = {
    "object": (dict,), "array": (list,), "string": (str,), "number": (int, float),
    "integer": (int,), "boolean": (bool,), "null": (type(None),)}


def _kind(x: Any) -> str:
    for name in ("null", "boolean", "integer", "number", "string", "array", "object"):
        if _TYPES[name](x):
            return name
    return type(x).__name__


def _canon(x: Any) -> Any:
    """A hashable form in which JSON Schema's equal values are equal (1 == 1.0, but
    true != 1)."""
    if isinstance(x, bool):
        return ("b", x)
    if isinstance(x, int | float):
        return ("n", x)
    if isinstance(x, list):
        return ("l", tuple(_canon(i) for i in x))
    if isinstance(x, dict):
        return ("d", frozenset((k, _canon(v)) for k, v in x.items()))
    return ("s", x)


# Keywords that say nothing about validity.
_ANNOTATIONS = frozenset({"title", "description", "$schema", "$id", "$comment", "default",
                          "examples"})


def compile_schema(schema: Mapping[str, Any], path: str = "") -> Check:
    """One check for ``schema``; raises ValueError for a keyword it does not implement."""
    where = path or "payload"
    unknown = set(schema) - _ANNOTATIONS - {
        "type", "const", "enum", "minimum", "maximum", "minLength", "maxLength", "pattern",
        "properties", "required", "additionalProperties", "items", "uniqueItems", "oneOf"}
    if unknown:
        raise ValueError(f"{where}: schema keywords {sorted(unknown)} are not compiled")
    checks: list[Check] = []
    if "type" in schema:
        names = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        exact = frozenset(t for n in names for t in _EXACT[n])  # what JSON parsing makes
        whole_floats = "integer" in names and "number" not in names
        wanted = " or ".join(names)

        def of_type(x: Any) -> str | None:
            if type(x) in exact or (whole_floats and type(x) is float and x.is_integer()):
                return None
            return f"{where}: expected {wanted}, got {_kind(x)}"

        checks.append(of_type)
    if "const" in schema:
        c = _canon(schema["const"])
        checks.append(lambda x: None if _canon(x) == c else f"{where}: must be {c[1]!r}")
    if "enum" in schema:
        allowed = {_canon(e) for e in schema["enum"]}
        listed = ", ".join(repr(e) for e in schema["enum"])
        checks.append(lambda x: None if _canon(x) in allowed else
                      f"{where}: not one of {listed}")
    if "minimum" in schema:
        lo = schema["minimum"]
        checks.append(lambda x: f"{where}: below {lo}" if _is_number(x) and x < lo else None)
    if "maximum" in schema:
        hi = schema["maximum"]
        checks.append(lambda x: f"{where}: above {hi}" if _is_number(x) and x > hi else None)
    if "minLength" in schema:
        n_min = schema["minLength"]
        checks.append(lambda x: f"{where}: shorter than {n_min}"
                      if isinstance(x, str) and len(x) < n_min else None)
    if "maxLength" in schema:
        n_max = schema["maxLength"]
        checks.append(lambda x: f"{where}: longer than {n_max}"
                      if isinstance(x, str) and len(x) > n_max else None)
    if "pattern" in schema:
        rx = re.compile(schema["pattern"])
        checks.append(lambda x: f"{where}: does not match {rx.pattern}"
                      if isinstance(x, str) and not rx.search(x) else None)
    if "items" in schema:
        item = compile_schema(schema["items"], f"{where}[]")

        def items(x: Any) -> str | None:
            if isinstance(x, list):
                for i in x:
                    err = item(i)
                    if err is not None:
                        return err
            return None

        checks.append(items)
    if schema.get("uniqueItems"):
        checks.append(lambda x: f"{where}: items are not unique" if isinstance(x, list) and
                      len({_canon(i) for i in x}) != len(x) else None)
    props = {k: compile_schema(v, f"{path}.{k}" if path else k)
             for k, v in schema.get("properties", {}).items()}
    required = tuple(schema.get("required", ()))
    extra = schema.get("additionalProperties")
    extra_check = compile_schema(extra, f"{where}.*") if isinstance(extra, Mapping) else None
    if extra is False:
        raise ValueError(f"{where}: additionalProperties false is not compiled")
    if props or required or extra_check is not None:
        def obj(x: Any) -> str | None:
            if not isinstance(x, dict):
                return None
            for k in required:
                if k not in x:
                    return f"{where}: missing {k!r}"
            for k, v in x.items():
                c = props.get(k, extra_check)
                if c is not None:
                    err = c(v)
                    if err is not None:
                        return err
            return None

        checks.append(obj)
    if "oneOf" in schema:
        alts = [compile_schema(s, where) for s in schema["oneOf"]]
        checks.append(lambda x: None if sum(a(x) is None for a in alts) == 1 else
                      f"{where}: matches {sum(a(x) is None for a in alts)} of "
                      f"{len(alts)} alternatives, not one")
    if len(checks) == 1:
        return checks[0]

    def all_of(x: Any) -> str | None:
        for c in checks:
            err = c(x)
            if err is not None:
                return err
        return None

    return all_of


CHECKS: dict[str, Check] = {topic: compile_schema(s) for topic, s in PAYLOAD_SCHEMAS.items()}
"""Per topic, compiled when this module is imported."""

KNOWN_FIELDS: dict[str, frozenset[str]] = {
    topic: frozenset(s.get("properties", {})) for topic, s in PAYLOAD_SCHEMAS.items()}
"""The fields a topic's schema lists: the hub keeps these and drops the others (readers
ignore fields they do not know)."""
