"""The hub's payload checks, compiled from PAYLOAD_SCHEMAS, agree with ``jsonschema``;
hostile messages (hypothesis, ``hostile.py``) are each counted as what they are.

Figures (messages tried, per verdict, disagreements; checks per second compiled and
with jsonschema) are printed at the end of each test.
"""

from __future__ import annotations

import json
import time
from collections import Counter

import pytest
from hypothesis import HealthCheck, given, settings
from seaskin_gateway.core import schema
from seaskin_host.topside.checks import CHECKS, StrictJSONError, compile_schema, strict_loads
from seaskin_host.topside.hub import Hub
from support import Figures

from .hostile import VALIDATORS, messages, verdict

FUZZ = settings(deadline=None, database=None, max_examples=800,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def test_hostile_messages_are_each_counted_as_what_they_are(
        figures: Figures) -> None:
    hub = Hub()
    seen = Counter[str]()
    field = {"taken": "received", "refused": "refused", "bad": "bad_payloads",
             "foreign": "foreign_keys"}
    started = time.monotonic()

    @FUZZ
    @given(messages())
    def check(message: tuple[str, bytes]) -> None:
        key, data = message
        expected = verdict(key, data)
        before = hub.counters().to_json()
        taken = hub.ingest(key, data)
        after = hub.counters().to_json()
        changed = {k for k in field.values() if after[k] != before[k]}
        seen[expected] += 1
        assert changed == {field[expected]}, (expected, key, data[:200],
                                              after["last_refusal"])
        if taken is not None:  # what is kept is strict JSON, valid, with known fields only
            text = json.dumps(taken.payload, allow_nan=False)
            assert VALIDATORS[taken.topic].is_valid(json.loads(text))

    check()
    figures(f"\n[fuzz] top-side hub: {sum(seen.values())} hostile messages tried "
            f"({', '.join(f'{k} {v}' for k, v in sorted(seen.items()))}), disagreements "
            f"with jsonschema 0, {time.monotonic() - started:.1f} s")
    assert seen["taken"] and seen["refused"] and seen["bad"]


@pytest.mark.parametrize("text", ['{"v": NaN}', '{"v": Infinity}', '{"v": -Infinity}',
                                  '{"v": 1e999}', '{"v": 9007199254740993}',
                                  '{"v": -123456789012345678901234567890}'])
def test_strict_json_refuses_what_a_browser_cannot_take(text: str) -> None:
    assert json.loads(text)  # Python's parser takes it
    with pytest.raises(StrictJSONError):
        strict_loads(text)
    assert strict_loads('{"v": 9007199254740992, "x": 1e308}') == {
        "v": 2**53, "x": 1e308}


def test_a_keyword_the_compiler_does_not_know_fails_at_load() -> None:
    with pytest.raises(ValueError, match="patternProperties"):
        compile_schema({"type": "object", "patternProperties": {"^a": {}}})
    with pytest.raises(ValueError, match="additionalProperties false"):
        compile_schema({"type": "object", "additionalProperties": False})


def test_compiled_checks_against_jsonschema_speed(figures: Figures) -> None:
    """Not a timed test: prints both rates (same run, same payload) and their ratio."""
    payload = json.loads(schema.dumps(schema.wrench_payload(
        vehicle="rov1", finger="f0", node=0, seq=3, t=1.5, t_pub=1.6, raw=(1, 2, 3, 0.01),
        filtered=(1, 2, 3, 0), flags=["contact"], contact=True)))
    hub = Hub()
    key, data = schema.key_wrench("rov1", "f0"), schema.dumps(payload)
    rates = {}
    for name, fn in (("compiled", lambda: CHECKS["wrench"](payload) is None),
                     ("jsonschema", lambda: VALIDATORS["wrench"].is_valid(payload)),
                     ("ingest", lambda: hub.ingest(key, data) is not None)):
        n = 3000
        t0 = time.perf_counter()
        for _ in range(n):
            assert fn()
        rates[name] = n / (time.perf_counter() - t0)
    figures(f"\n[bench] wrench checks/s: compiled {rates['compiled']:.0f}, jsonschema "
            f"{rates['jsonschema']:.0f} (x{rates['compiled'] / rates['jsonschema']:.1f}); "
            f"Hub.ingest (parse, check, keep) {rates['ingest']:.0f}/s")
