"""The payload schemas compiled into Python source, once: a yes/no check in straight-line
code (as fastjsonschema does; not a dependency here).

The dashboard's checks (``topside.checks``) are a tree of closures, one call per keyword,
which says *what* is wrong: 20–30 µs a wrench on this project's VM. The Foxglove server
checks every sample of 3 fingers × 500 Hz × 3 streams, and needs only the verdict: here
each schema becomes one function with the keywords inlined (a property lookup, a
``type(x) is …`` test, a range test) and helpers only for ``oneOf`` alternatives. The
reason for a refusal, rare, is then asked of ``topside.checks``. The same keywords as
``topside.checks.compile_schema`` (anything else fails at compile time), the same
semantics (a whole float is an integer; ``true`` is not a number; 1 == 1.0 in ``const``
and ``enum``); ``tests/topside/test_foxglove_fastcheck.py`` holds the verdicts against
``jsonschema`` on valid and broken payloads of every topic.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from typing import Any

from seaskin_gateway.core.schema import PAYLOAD_SCHEMAS

from ..topside.checks import _canon

FastCheck = Callable[[Any], bool]

_EXACT: dict[str, tuple[str, ...]] = {
    "object": ("dict",), "array": ("list",), "string": ("str",), "number": ("int", "float"),
    "integer": ("int",), "boolean": ("bool",), "null": ("NoneType",)}
_KNOWN = frozenset({"type", "const", "enum", "minimum", "maximum", "minLength", "maxLength",
                    "pattern", "properties", "required", "additionalProperties", "items",
                    "uniqueItems", "oneOf", "title", "description", "$schema", "$id",
                    "$comment", "default", "examples"})


class _Gen:
    def __init__(self) -> None:
        self.consts: dict[str, Any] = {"_canon": _canon, "NoneType": type(None),
                                       "_MISSING": object()}
        self.helpers: list[str] = []
        self.n = 0

    def name(self, prefix: str) -> str:
        self.n += 1
        return f"{prefix}{self.n}"

    def const(self, value: Any) -> str:
        name = self.name("_c")
        self.consts[name] = value
        return name

    def body(self, schema: Mapping[str, Any], x: str, ind: str) -> list[str]:
        unknown = set(schema) - _KNOWN
        if unknown:
            raise ValueError(f"schema keywords {sorted(unknown)} are not compiled")
        out: list[str] = []
        if "type" in schema:
            names = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
            types = sorted({t for n in names for t in _EXACT[n]})
            t = self.name("_t")
            test = " and ".join(f"{t} is not {ty}" for ty in types)
            if "integer" in names and "number" not in names:
                test = f"{test} and not ({t} is float and {x}.is_integer())"
            out += [f"{ind}{t} = type({x})", f"{ind}if {test}:", f"{ind}    return False"]
        if "const" in schema:
            c = self.const(_canon(schema["const"]))
            out += [f"{ind}if _canon({x}) != {c}:", f"{ind}    return False"]
        if "enum" in schema:
            values = schema["enum"]
            if all(isinstance(v, str) for v in values):
                c = self.const(frozenset(values))
                out += [f"{ind}if type({x}) is not str or {x} not in {c}:",
                        f"{ind}    return False"]
            else:
                c = self.const(frozenset(_canon(v) for v in values))
                out += [f"{ind}if _canon({x}) not in {c}:", f"{ind}    return False"]
        num = f"(type({x}) is int or type({x}) is float)"
        if "minimum" in schema:
            out += [f"{ind}if {num} and {x} < {self.const(schema['minimum'])}:",
                    f"{ind}    return False"]
        if "maximum" in schema:
            out += [f"{ind}if {num} and {x} > {self.const(schema['maximum'])}:",
                    f"{ind}    return False"]
        if "minLength" in schema:
            out += [f"{ind}if isinstance({x}, str) and len({x}) < {int(schema['minLength'])}:",
                    f"{ind}    return False"]
        if "maxLength" in schema:
            out += [f"{ind}if isinstance({x}, str) and len({x}) > {int(schema['maxLength'])}:",
                    f"{ind}    return False"]
        if "pattern" in schema:
            rx = self.const(re.compile(schema["pattern"]).search)
            out += [f"{ind}if isinstance({x}, str) and not {rx}({x}):", f"{ind}    return False"]
        if "items" in schema:
            it = self.name("_i")
            inner = self.body(schema["items"], it, ind + "        ")
            if inner:
                out += [f"{ind}if isinstance({x}, list):", f"{ind}    for {it} in {x}:", *inner]
        if schema.get("uniqueItems"):
            out += [f"{ind}if isinstance({x}, list) and "
                    f"len({{_canon(i) for i in {x}}}) != len({x}):", f"{ind}    return False"]
        props = schema.get("properties", {})
        required = schema.get("required", ())
        extra = schema.get("additionalProperties")
        if extra is False:
            raise ValueError("additionalProperties false is not compiled")
        if props or required or isinstance(extra, Mapping):
            lines: list[str] = []
            i2 = ind + "    "
            for k in required:
                lines += [f"{i2}if {k!r} not in {x}:", f"{i2}    return False"]
            for k, sub in props.items():
                v = self.name("_v")
                inner = self.body(sub, v, i2 + "    ")
                if inner:
                    lines += [f"{i2}{v} = {x}.get({k!r}, _MISSING)",
                              f"{i2}if {v} is not _MISSING:", *inner]
            if isinstance(extra, Mapping):
                k, v = self.name("_k"), self.name("_v")
                known = self.const(frozenset(props))
                inner = self.body(extra, v, i2 + "        ")
                if inner:
                    lines += [f"{i2}for {k}, {v} in {x}.items():",
                              f"{i2}    if {k} not in {known}:", *inner]
            if lines:
                out += [f"{ind}if isinstance({x}, dict):", *lines]
        if "oneOf" in schema:
            alts = [self.helper(s) for s in schema["oneOf"]]
            out += [f"{ind}if ({' + '.join(f'{a}({x})' for a in alts)}) != 1:",
                    f"{ind}    return False"]
        return out

    def helper(self, schema: Mapping[str, Any]) -> str:
        name = self.name("_h")
        lines = self.body(schema, "x", "    ")
        self.helpers.append("\n".join([f"def {name}(x):", *lines, "    return True"]))
        return name


def compile_fast(schema: Mapping[str, Any]) -> FastCheck:
    """``schema`` as one function: True when a value is valid."""
    g = _Gen()
    main = g.helper(schema)
    namespace = dict(g.consts)
    exec("\n\n".join(g.helpers), namespace)  # our own generated source
    fn: FastCheck = namespace[main]
    return fn


FAST_CHECKS: dict[str, FastCheck] = {topic: compile_fast(s)
                                     for topic, s in PAYLOAD_SCHEMAS.items()}
"""Per topic, compiled when this module is imported."""
