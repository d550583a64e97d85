"""The per-sample payloads decoded and validated in one pass, in C (msgspec).

The Foxglove server's exact check is strict JSON (``topside.checks.strict_loads``, the
hub's: no ``NaN``/``Infinity``, no number that overflows, no integer beyond 2**53, at most
256 brackets) and then the schema (:mod:`.fastcheck`, ``jsonschema``'s verdicts). At
3 × 500 Hz × 3 streams that is Python's work on every message. Here each schema of
``PAYLOAD_SCHEMAS`` that msgspec can state exactly becomes, at import, a tree of
``msgspec.Struct`` types (``forbid_unknown_fields``, ``Meta`` bounds, ``Literal`` for
``const``/``enum``) and one ``msgspec.json.Decoder``: parsing and the schema in one C
pass, ~1 µs a wrench.

It may only *accept* what the exact path accepts; anything it refuses goes to the exact
path, which gives the verdict and the reason. So it is stricter where msgspec and JSON
Schema differ:

- an ``integer`` is an int (JSON Schema also takes ``1.0``: deferred);
- a ``number`` is an int within ±2**53 or a float (msgspec's plain ``float`` would take
  ``9007199254740993`` and round it: the int arm, bounded, refuses it instead);
- ``const 1`` is the int 1 (``1.0`` deferred); ``enum`` only of strings;
- an unknown field is refused (the schemas admit them, but msgspec would skip their
  contents unchecked: deferred);
- ``uniqueItems`` only on arrays of strings, checked in Python after the decode;
- no ``oneOf`` but of ``null`` and one other type; no ``additionalProperties``, no
  free-form objects: such a schema is not compiled at all (:func:`decoder_for` gives
  None, and every payload of it takes the exact path).

The key's ``vehicle`` and ``finger`` are ``Literal``s of the key's names (a payload must
name its key's), checked once against the name's schema: msgspec's regex ``pattern`` costs
1.2 µs a string; a dict lookup in C nothing.

The typed fields bound the nesting (a wrench has 4 brackets), so the bracket limit holds;
msgspec's parser refuses ``NaN``, ``Infinity``, overflowing numbers, invalid UTF-8, lone
surrogates, control characters in strings and trailing data, as the exact path does. A
repeated key must be valid every time it appears (the last one counts, as in the exact
path). ``tests/topside/test_foxglove_fastdecode.py`` holds this against ``jsonschema``
and the hub's parser on the hostile payloads.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from typing import Annotated, Any, Literal

import msgspec
from seaskin_gateway.core.schema import PAYLOAD_SCHEMAS

from ..topside.checks import MAX_SAFE_INT
from .fastcheck import compile_fast

DecodeError = (msgspec.ValidationError, msgspec.DecodeError)

_INT = Annotated[int, msgspec.Meta(ge=-MAX_SAFE_INT, le=MAX_SAFE_INT)]
_ANNOTATIONS = frozenset({"title", "description", "$comment", "default", "examples"})


class Unsupported(ValueError):
    """A schema (part) msgspec cannot state exactly: its topic takes the exact path."""


class _Gen:
    def __init__(self, topic: str, names: Mapping[str, str]) -> None:
        self.topic = topic
        self.names = names  # top-level property → the one value it may have (the key's)
        self.n = 0
        self.unique: list[tuple[str, ...]] = []  # attribute paths of uniqueItems arrays

    def of(self, schema: Mapping[str, Any], path: tuple[str, ...]) -> Any:
        """The msgspec type of ``schema``'s values, or Unsupported."""
        keys = set(schema) - _ANNOTATIONS
        if "const" in schema:
            v = schema["const"]
            if keys != {"const"} or type(v) not in (int, str):
                raise Unsupported(f"const {v!r}")
            return Literal[v]
        if "enum" in schema:
            values = schema["enum"]
            if keys != {"enum"} or not values or not all(type(v) is str for v in values):
                raise Unsupported("enum")
            return Literal[tuple(values)]
        if "oneOf" in schema:
            alts = schema["oneOf"]
            if keys != {"oneOf"} or len(alts) != 2 or {"type": "null"} not in alts:
                raise Unsupported("oneOf")
            other = alts[0] if alts[1] == {"type": "null"} else alts[1]
            if other.get("type") == "null" or isinstance(other.get("type"), list):
                raise Unsupported("oneOf")
            return self.of(other, path) | None
        t = schema.get("type")
        if isinstance(t, list):
            if "null" not in t or len(t) != 2:
                raise Unsupported(f"type {t}")
            rest = {**schema, "type": next(x for x in t if x != "null")}
            return self.of(rest, path) | None
        if t == "boolean" and keys == {"type"}:
            return bool
        if t == "string" and keys <= {"type", "minLength", "maxLength", "pattern"}:
            meta: dict[str, Any] = {}
            if "minLength" in schema:
                meta["min_length"] = int(schema["minLength"])
            if "maxLength" in schema:
                meta["max_length"] = int(schema["maxLength"])
            if "pattern" in schema:
                re.compile(schema["pattern"])
                meta["pattern"] = schema["pattern"]
            return Annotated[str, msgspec.Meta(**meta)] if meta else str
        if t in ("integer", "number") and keys <= {"type", "minimum", "maximum"}:
            lo, hi = schema.get("minimum"), schema.get("maximum")
            ilo = -MAX_SAFE_INT if lo is None else max(-MAX_SAFE_INT, lo)
            ihi = MAX_SAFE_INT if hi is None else min(MAX_SAFE_INT, hi)
            if type(ilo) is not int or type(ihi) is not int:
                raise Unsupported("a bound that is not an int")
            int_t = Annotated[int, msgspec.Meta(ge=ilo, le=ihi)]
            if t == "integer":
                return int_t
            fmeta = {k: v for k, v in (("ge", lo), ("le", hi)) if v is not None}
            return int_t | (Annotated[float, msgspec.Meta(**fmeta)] if fmeta else float)
        if t == "array" and keys <= {"type", "items", "uniqueItems"} and "items" in schema:
            item = self.of(schema["items"], (*path, "[]"))
            if schema.get("uniqueItems"):
                if item is not str and schema["items"].get("type") != "string":
                    raise Unsupported("uniqueItems of other than strings")
                self.unique.append(path)
            return list[item]  # type: ignore[valid-type]
        if t == "object" and keys <= {"type", "properties", "required"}:
            return self.struct(schema, path)
        raise Unsupported(f"{'.'.join(path) or 'payload'}: {dict(schema)}")

    def struct(self, schema: Mapping[str, Any], path: tuple[str, ...]) -> Any:
        props = schema.get("properties", {})
        required = set(schema.get("required", ()))
        if required - set(props):
            raise Unsupported("a required property not listed")
        fields: list[Any] = []
        for k, sub in props.items():
            if not k.isidentifier() or k.startswith("_"):
                raise Unsupported(f"property name {k!r}")
            if not path and k in self.names:  # the key's name, itself valid (checked)
                if not compile_fast(sub)(self.names[k]):
                    raise Unsupported(f"{k} {self.names[k]!r} is not a valid name")
                typ: Any = Literal[self.names[k]]
            else:
                typ = self.of(sub, (*path, k))
            if k in required:
                fields.append((k, typ))
            else:  # absent: the default (never checked, never seen as valid input)
                fields.append((k, typ | msgspec.UnsetType, msgspec.UNSET))
        fields.sort(key=lambda f: len(f) == 3)  # required first, as Python's signature
        self.n += 1
        return msgspec.defstruct(f"_{self.topic}{self.n}", fields,
                                 forbid_unknown_fields=True, gc=False)  # no cycles: 10 %


def _unique_check(paths: list[tuple[str, ...]]) -> Callable[[Any], bool] | None:
    """True when each listed array of strings has no repeated item (absent: fine)."""
    if not paths:
        return None
    for p in paths:
        if "[]" in p:
            raise Unsupported("uniqueItems inside an array")

    if len(paths) == 1 and len(paths[0]) == 1:  # one top-level array (the wrench's
        name = paths[0][0]  # flags): the same test without the loops, 0.2 us less

        def check_one(obj: Any) -> bool:
            x = getattr(obj, name)
            return x is msgspec.UNSET or x is None or len(set(x)) == len(x)

        return check_one

    def check(obj: Any) -> bool:
        for p in paths:
            x = obj
            for k in p:
                x = getattr(x, k)
                if x is msgspec.UNSET or x is None:
                    break
            else:
                if len(set(x)) != len(x):
                    return False
        return True

    return check


class FastDecoder:
    """One key's decoder: ``decode(bytes)`` gives a Struct (raises one of
    :data:`DecodeError` for anything it does not accept) and ``post`` the checks left to
    Python (None: none); valid only where ``post`` says yes too."""

    def __init__(self, topic: str, schema: Mapping[str, Any],
                 names: Mapping[str, str]) -> None:
        if schema.get("type") != "object":
            raise Unsupported("not an object")
        g = _Gen(topic, names)
        self.type = g.struct(schema, ())
        self.decode: Callable[[bytes], Any] = msgspec.json.Decoder(self.type).decode
        self.post = _unique_check(g.unique)

    def accepts(self, data: bytes) -> Any:
        """The decoded payload when the fast path accepts ``data``, else None (the
        bridge inlines this)."""
        try:
            p = self.decode(data)
        except DecodeError:
            return None
        return p if self.post is None or self.post(p) else None


def decoder_for(topic: str, vehicle: str, finger: str | None) -> FastDecoder | None:
    """The fast decoder of one key's payloads: its ``vehicle`` (and ``finger``, for a
    finger's topic) must be the key's, so they are ``Literal``s (a name equal to a valid
    name is valid: no regex per message). None when the topic's schema is not one msgspec
    states exactly or a name of the key is not valid (every payload then fails)."""
    s = PAYLOAD_SCHEMAS.get(topic)
    if s is None:
        return None
    required = s.get("required", ())
    if "vehicle" not in required or (finger is not None) != ("finger" in required):
        return None  # the bridge's name checks differ from a Literal there
    names = {"vehicle": vehicle} if finger is None else {"vehicle": vehicle,
                                                          "finger": finger}
    try:
        return FastDecoder(topic, s, names)
    except Unsupported:
        return None
