"""The Foxglove server's generated checks (``seaskin_host.foxglove.fastcheck``) give the
``jsonschema`` validator's verdict on every topic's payloads: valid ones drawn from the
schemas, and the same broken the way ``hostile.py`` breaks them (wrong types, NaN and
±Infinity, huge integers, missing and unknown fields, bad names); the dashboard's
closures agree too. Prints how much faster than those closures they are."""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from seaskin_gateway.core import schema
from seaskin_gateway.core.schema import PAYLOAD_SCHEMAS
from seaskin_host.foxglove.fastcheck import FAST_CHECKS, compile_fast
from seaskin_host.topside.checks import CHECKS

from .hostile import VALIDATORS, _mutate, value


def _finite(x: Any) -> bool:
    if isinstance(x, float):
        return math.isfinite(x)
    if isinstance(x, list):
        return all(_finite(i) for i in x)
    if isinstance(x, dict):
        return all(_finite(v) for v in x.values())
    return True


@st.composite
def payloads(draw: st.DrawFn) -> tuple[str, Any]:
    topic = draw(st.sampled_from(sorted(PAYLOAD_SCHEMAS)))
    p = draw(value(PAYLOAD_SCHEMAS[topic]))
    if isinstance(p, dict) and draw(st.booleans()):
        p = _mutate(draw, p)
    if draw(st.sampled_from([False] * 9 + [True])):
        p = draw(st.sampled_from([[], "x", 1, None, True, 1.5]))
    return topic, p


def test_generated_checks_agree_with_jsonschema() -> None:
    seen: Counter[str] = Counter()

    @settings(deadline=None, database=None, max_examples=500,
              suppress_health_check=list(HealthCheck))
    @given(payloads())
    def check(case: tuple[str, Any]) -> None:
        topic, p = case
        if not _finite(p):  # never reaches a check: strict JSON refuses it first
            return
        p = json.loads(json.dumps(p))  # what a JSON parser hands over
        expected = VALIDATORS[topic].is_valid(p)
        assert FAST_CHECKS[topic](p) is expected, (topic, p)
        assert (CHECKS[topic](p) is None) is expected, (topic, p)
        seen[f"{topic} {'valid' if expected else 'refused'}"] += 1

    check()
    assert sum(v for k, v in seen.items() if k.endswith("refused")) > 30, seen
    assert sum(v for k, v in seen.items() if k.endswith("valid")) > 100, seen


def test_semantics_at_the_edges() -> None:
    f = compile_fast({"type": "object", "properties": {
        "i": {"type": "integer", "minimum": 0}, "n": {"type": "number", "maximum": 1},
        "c": {"const": 1}, "e": {"enum": ["a", 2]}, "u": {"type": "array",
                                                            "uniqueItems": True},
        "o": {"oneOf": [{"type": "null"}, {"type": "number"}]}}, "required": ["i"]})
    assert f({"i": 1.0}) and f({"i": 0}) and not f({"i": 1.5}) and not f({"i": True})
    assert not f({"i": -1}) and not f({}) and not f({"i": 1, "n": True})
    assert f({"i": 1, "n": 1}) and not f({"i": 1, "n": 1.01})
    assert f({"i": 1, "c": 1.0}) and not f({"i": 1, "c": True})
    assert f({"i": 1, "e": 2.0}) and f({"i": 1, "e": "a"}) and not f({"i": 1, "e": "b"})
    assert f({"i": 1, "u": [1, "1"]}) and not f({"i": 1, "u": [1, 1.0]})
    assert f({"i": 1, "o": None}) and f({"i": 1, "o": 2}) and not f({"i": 1, "o": "x"})


def test_generated_checks_are_faster() -> None:
    t = time.time()
    w = schema.wrench_payload(vehicle="rov1", finger="f0", node=0, seq=1, t=t, t_pub=t,
                              raw=(1.0, 2.0, 3.0, 0.1), filtered=(1.0, 2.0, 3.0, 0.1),
                              flags=["contact"], contact=True)
    n = 3000
    t0 = time.process_time()
    for _ in range(n):
        CHECKS["wrench"](w)
    closures = (time.process_time() - t0) / n
    t0 = time.process_time()
    for _ in range(n):
        FAST_CHECKS["wrench"](w)
    fast = (time.process_time() - t0) / n
    print(f"\n[bench] wrench check: closures {closures * 1e6:.1f} us, generated "
          f"{fast * 1e6:.1f} us (x{closures / fast:.1f})")
    assert FAST_CHECKS["wrench"](w)


def test_shortcuts_give_jsonschemas_verdicts() -> None:
    """The generator's shortcuts — required properties looked up directly (a KeyError is
    their absence), arrays of a bare type checked in one pass, uniqueItems on plain
    scalars with a set, oneOf of disjoint types dispatched on the type, a pattern's
    passing strings remembered — against jsonschema on values that probe each."""
    import jsonschema

    js = {"type": "object", "required": ["id", "n", "any", "inner"], "properties": {
        "id": {"type": "string", "minLength": 2, "pattern": "^[a-z]+$"},
        "n": {"type": "array", "items": {"type": ["number", "null"]}},
        "b": {"type": "array", "items": {"type": "boolean"}, "uniqueItems": True},
        "s": {"type": "array", "items": {"type": "string"}, "uniqueItems": True},
        "m": {"type": "array", "items": {"type": ["number", "boolean"]}, "uniqueItems": True},
        "i": {"type": "array", "items": {"type": "integer"}},
        "any": {},
        "u": {"oneOf": [{"type": "null"}, {"type": "number", "minimum": 0, "maximum": 1},
                        {"type": "string", "enum": ["x"]}]},
        "w": {"oneOf": [{"type": "integer"}, {"type": "number", "minimum": 5}]},
        "inner": {"type": "object", "required": ["k"], "properties": {"k": {"const": 2}}}}}
    f = compile_fast(js)
    validator = jsonschema.Draft202012Validator(js)
    base = {"id": "ab", "n": [1, 2.5, None], "any": [1], "inner": {"k": 2}}
    cases = [base, {**base, "id": "ab"}, {**base, "id": "a"}, {**base, "id": "AB"},
             {**base, "id": 3}, {k: v for k, v in base.items() if k != "any"},
             {k: v for k, v in base.items() if k != "id"}, {**base, "inner": {}},
             {**base, "inner": {"k": 2.0}}, {**base, "inner": {"k": True}},
             {**base, "inner": {"k": "2"}}, {**base, "n": [True]}, {**base, "n": ["1"]},
             {**base, "n": []}, {**base, "n": {"a": 1}}, {**base, "b": [True, False]},
             {**base, "b": [True, True]}, {**base, "b": [1]}, {**base, "s": ["a", "a"]},
             {**base, "s": ["a", "b"]}, {**base, "m": [1, True]}, {**base, "m": [1, 1.0]},
             {**base, "m": [True, True]}, {**base, "i": [1, 2.0]}, {**base, "i": [1.5]},
             {**base, "i": [True]}, {**base, "u": None}, {**base, "u": 0.5},
             {**base, "u": 2}, {**base, "u": "x"}, {**base, "u": "y"}, {**base, "u": True},
             {**base, "u": []}, {**base, "w": 3}, {**base, "w": 6.0}, {**base, "w": 6.5},
             {**base, "w": 4.5}, {**base, "w": 3.0}, [], "x", None]
    for case in cases * 2:  # twice: the second time with the passing ids remembered
        assert f(case) is validator.is_valid(case), case
    assert sum(validator.is_valid(c) for c in cases) >= 10
