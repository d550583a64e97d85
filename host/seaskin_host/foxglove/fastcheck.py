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
_SCALARS = frozenset({"str", "int", "float", "bool", "NoneType"})
_ORDER = ("float", "int", "str", "bool", "dict", "list", "NoneType")  # likeliest first
MEMO_STRINGS = 1024  # per pattern: strings already seen to pass (a hostile flood just fills it)


def _py_types(schema: Mapping[str, Any]) -> frozenset[str] | None:
    """The Python types a value of ``schema`` can have, from its ``type`` (None: any);
    an integer may be a whole float."""
    if "type" not in schema:
        return None
    names = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
    types = {t for n in names for t in _EXACT[n]}
    if "integer" in names:
        types.add("float")
    return frozenset(types)


def _only_type(schema: Mapping[str, Any]) -> bool:
    """True when ``type`` is the one keyword that constrains (no whole-float subtlety)."""
    if set(schema) - {"type", "title", "description", "$comment", "default", "examples"}:
        return False
    names = schema["type"] if isinstance(schema.get("type"), list) else [schema.get("type")]
    return None not in names and not ("integer" in names and "number" not in names)


class _Gen:
    def __init__(self) -> None:
        self.consts: dict[str, Any] = {"_canon": _canon, "NoneType": type(None),
                                       "_MISSING": object(), "MEMO_STRINGS": MEMO_STRINGS}
        self.helpers: list[str] = []
        self.n = 0
        self.direct = False  # a required property looked up as x[k] (KeyError: missing)

    def name(self, prefix: str) -> str:
        self.n += 1
        return f"{prefix}{self.n}"

    def const(self, value: Any) -> str:
        name = self.name("_c")
        self.consts[name] = value
        return name

    def body(self, schema: Mapping[str, Any], x: str, ind: str) -> list[str]:
        """Lines returning False when ``x`` is not valid (falling through when it is).
        Where ``type`` leaves one Python type, later keywords skip their type guards."""
        unknown = set(schema) - _KNOWN
        if unknown:
            raise ValueError(f"schema keywords {sorted(unknown)} are not compiled")
        out: list[str] = []
        types = _py_types(schema)
        if types is not None:
            names = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
            wanted = {t for n in names for t in _EXACT[n]}
            exact = [t for t in _ORDER if t in wanted]
            if len(exact) == 1 and not ("integer" in names and "number" not in names):
                out += [f"{ind}if type({x}) is not {exact[0]}:", f"{ind}    return False"]
            else:
                t = self.name("_t")
                test = " and ".join(f"{t} is not {ty}" for ty in exact)
                if "integer" in names and "number" not in names:
                    test = f"{test} and not ({t} is float and {x}.is_integer())"
                out += [f"{ind}{t} = type({x})", f"{ind}if {test}:", f"{ind}    return False"]
        one = next(iter(types)) if types is not None and len(types) == 1 else None
        num = types is not None and types <= {"int", "float"}
        if "const" in schema:
            v = schema["const"]
            if type(v) in (int, float):  # a number: 1 == 1.0, but not true
                c = self.const(v)
                out += [f"{ind}if (type({x}) is not int and type({x}) is not float) "
                        f"or {x} != {c}:", f"{ind}    return False"]
            elif isinstance(v, str):
                out += [f"{ind}if type({x}) is not str or {x} != {self.const(v)}:",
                        f"{ind}    return False"]
            else:
                c = self.const(_canon(v))
                out += [f"{ind}if _canon({x}) != {c}:", f"{ind}    return False"]
        if "enum" in schema:
            values = schema["enum"]
            if all(isinstance(v, str) for v in values):
                c = self.const(frozenset(values))
                guard = "" if one == "str" else f"type({x}) is not str or "
                out += [f"{ind}if {guard}{x} not in {c}:", f"{ind}    return False"]
            else:
                c = self.const(frozenset(_canon(v) for v in values))
                out += [f"{ind}if _canon({x}) not in {c}:", f"{ind}    return False"]
        isnum = "" if num else f"(type({x}) is int or type({x}) is float) and "
        if "minimum" in schema:
            out += [f"{ind}if {isnum}{x} < {self.const(schema['minimum'])}:",
                    f"{ind}    return False"]
        if "maximum" in schema:
            out += [f"{ind}if {isnum}{x} > {self.const(schema['maximum'])}:",
                    f"{ind}    return False"]
        out += self.strings(schema, x, ind, one == "str")
        out += self.arrays(schema, x, ind, one == "list")
        out += self.objects(schema, x, ind, one == "dict")
        if "oneOf" in schema:
            out += self.one_of(schema["oneOf"], x, ind)
        return out

    def strings(self, schema: Mapping[str, Any], x: str, ind: str, known: bool) -> list[str]:
        """minLength, maxLength and pattern; with a pattern, the strings seen to pass are
        remembered (at most MEMO_STRINGS): a vehicle's or finger's name is matched once."""
        tests = []
        if "minLength" in schema:
            tests.append(f"len({x}) < {int(schema['minLength'])}")
        if "maxLength" in schema:
            tests.append(f"len({x}) > {int(schema['maxLength'])}")
        if not tests and "pattern" not in schema:
            return []
        i2 = ind if known else ind + "    "
        out = [] if known else [f"{ind}if type({x}) is str:"]
        if "pattern" not in schema:
            return [*out, f"{i2}if {' or '.join(tests)}:", f"{i2}    return False"]
        rx = self.const(re.compile(schema["pattern"]).search)
        memo = self.const(set())
        tests.append(f"not {rx}({x})")
        return [*out, f"{i2}if {x} not in {memo}:",
                f"{i2}    if {' or '.join(tests)}:", f"{i2}        return False",
                f"{i2}    if len({memo}) < MEMO_STRINGS:", f"{i2}        {memo}.add({x})"]

    def arrays(self, schema: Mapping[str, Any], x: str, ind: str, known: bool) -> list[str]:
        lines: list[str] = []
        items = schema.get("items")
        item_types = _py_types(items) if items is not None else None
        if items is not None and item_types is not None and _only_type(items):
            # only a type: every item's type in one C-level pass
            c = self.const(frozenset(eval(t, dict(self.consts)) for t in item_types))
            lines += [f"if not {c}.issuperset(map(type, {x})):", "    return False"]
        elif items is not None:
            it = self.name("_i")
            inner = self.body(items, it, "    ")
            if inner:
                lines += [f"for {it} in {x}:", *inner]
        if schema.get("uniqueItems"):
            plain = (item_types is not None and item_types <= _SCALARS
                     and not ("bool" in item_types and item_types & {"int", "float"}))
            if plain:  # hashable scalars where Python's == is JSON Schema's (1 == 1.0)
                lines += [f"if len(set({x})) != len({x}):", "    return False"]
            else:
                lines += [f"if len({{_canon(i) for i in {x}}}) != len({x}):",
                          "    return False"]
        if not lines:
            return []
        if known:
            return [ind + line for line in lines]
        return [f"{ind}if type({x}) is list:", *(ind + "    " + line for line in lines)]

    def objects(self, schema: Mapping[str, Any], x: str, ind: str, known: bool) -> list[str]:
        props = schema.get("properties", {})
        required = list(schema.get("required", ()))
        extra = schema.get("additionalProperties")
        if extra is False:
            raise ValueError("additionalProperties false is not compiled")
        i2 = ind if known else ind + "    "
        lines: list[str] = []
        for k in required:
            if k not in props:  # nothing to check of it but that it is there
                lines += [f"{i2}if {k!r} not in {x}:", f"{i2}    return False"]
        for k, sub in props.items():
            v = self.name("_v")
            inner = self.body(sub, v, i2 if k in required else i2 + "    ")
            if not inner:
                if k in required:
                    lines += [f"{i2}if {k!r} not in {x}:", f"{i2}    return False"]
                continue
            if k in required:  # looked up directly: a KeyError is its absence
                self.direct = True
                lines += [f"{i2}{v} = {x}[{k!r}]", *inner]
            else:
                lines += [f"{i2}{v} = {x}.get({k!r}, _MISSING)",
                          f"{i2}if {v} is not _MISSING:", *inner]
        if isinstance(extra, Mapping):
            k, v = self.name("_k"), self.name("_v")
            known_props = self.const(frozenset(props))
            inner = self.body(extra, v, i2 + "        ")
            if inner:
                lines += [f"{i2}for {k}, {v} in {x}.items():",
                          f"{i2}    if {k} not in {known_props}:", *inner]
        if not lines or known:
            return lines
        return [f"{ind}if type({x}) is dict:", *lines]

    def one_of(self, alts: list[Mapping[str, Any]], x: str, ind: str) -> list[str]:
        """Alternatives whose types cannot overlap: the one of the value's type decides
        (inline); else each is a helper and exactly one must say yes."""
        sets = [_py_types(a) for a in alts]
        disjoint = all(s is not None for s in sets) and sum(
            len(s) for s in sets if s is not None) == len(set().union(*(s or () for s in sets)))
        if not disjoint:
            names = [self.helper(a) for a in alts]
            return [f"{ind}if ({' + '.join(f'{a}({x})' for a in names)}) != 1:",
                    f"{ind}    return False"]
        t = self.name("_t")
        out = [f"{ind}{t} = type({x})"]
        for i, (alt, s) in enumerate(zip(alts, sets, strict=True)):
            c = self.const(frozenset(eval(n, dict(self.consts)) for n in s or ()))
            out += [f"{ind}{'if' if i == 0 else 'elif'} {t} in {c}:",
                    *(self.body(alt, x, ind + "    ") or [f"{ind}    pass"])]
        return [*out, f"{ind}else:", f"{ind}    return False"]

    def helper(self, schema: Mapping[str, Any]) -> str:
        name = self.name("_h")
        outer, self.direct = self.direct, False
        lines = self.body(schema, "x", "        ")
        if self.direct:  # nothing else in the generated code raises KeyError
            lines = ["    try:", *lines, "    except KeyError:", "        return False"]
        else:
            lines = [line[4:] for line in lines]
        self.direct = outer
        self.helpers.append("\n".join([f"def {name}(x):", *lines, "    return True"]))
        return name


def source(schema: Mapping[str, Any]) -> str:
    """The generated source of ``schema``'s check (to read it)."""
    g = _Gen()
    g.helper(schema)
    return "\n\n".join(g.helpers)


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
