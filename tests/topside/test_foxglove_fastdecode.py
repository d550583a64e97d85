"""The Foxglove server's one-pass decoder (``seaskin_host.foxglove.fastdecode``, msgspec)
only ever accepts what the exact path accepts, and the server's verdict is the hub's.

Every hostile message of ``hostile.messages`` (payloads drawn from every schema, broken
the way an attacker would break them: wrong types, NaN, huge integers, unknown fields,
other names, deep nesting, truncation, bytes that are not UTF-8) goes through the real
``FoxgloveBridge.ingest`` (its channels stand-ins that always have a subscriber and keep
what is logged), and is judged independently by ``hostile.verdict`` (Python's parser, a
walk for non-finite numbers and big integers, ``jsonschema``). The fast decoder may say
yes only where the verdict is "taken"; the bridge forwards exactly the "taken" ones. The
cases where msgspec is stricter than JSON Schema (``1.0`` as an integer, unknown fields,
a repeated key) are each shown to defer to the exact path, which takes them.
"""

from __future__ import annotations

import json
from collections import Counter
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from seaskin_gateway.core import schema
from seaskin_gateway.core.schema import parse_key
from seaskin_host.foxglove.fastdecode import decoder_for
from seaskin_host.foxglove.live import SAMPLE_TOPICS, FoxgloveBridge

from .hostile import messages, verdict


class _Sink:
    """A channel's stand-in: always subscribed, keeps what is logged."""

    def __init__(self) -> None:
        self.base = self
        self.logged: list[tuple[bytes, int]] = []

    def has_sinks(self) -> bool:
        return True

    def log(self, data: bytes, log_time: int, sink: Any = None) -> None:
        self.logged.append((data, log_time))


class _Bridge(FoxgloveBridge):
    def __init__(self) -> None:
        super().__init__(context=None)
        self.sinks: dict[str, _Sink] = {}

    def channel(self, spec: Any) -> Any:
        return self.sinks.setdefault(spec.topic, _Sink())


def fast_accepts(key: str, data: bytes) -> bool | None:
    """The fast decoder's yes/no for a key's payload (None: the key has none)."""
    parsed = parse_key(key)
    if parsed is None or parsed[2] not in SAMPLE_TOPICS:
        return None
    dec = decoder_for(parsed[2], parsed[0], parsed[1])
    return None if dec is None else dec.accepts(data) is not None


def test_fast_path_only_accepts_what_the_exact_path_accepts() -> None:
    bridge = _Bridge()
    seen: Counter[str] = Counter()

    @settings(deadline=None, database=None, max_examples=400,
              suppress_health_check=list(HealthCheck))
    @given(messages())
    def check(msg: tuple[str, bytes]) -> None:
        key, data = msg
        expected = verdict(key, data, max_payload_bytes=16 * 1024)
        fast = fast_accepts(key, data)
        if fast:
            assert expected == "taken", (key, data, expected)
        went = bridge.ingest(key, data)
        assert went is (expected == "taken"), (key, data, expected, bridge.last_refusal)
        seen[f"{'fast' if fast else 'exact' if fast is False else 'other'} {expected}"] += 1

    check()
    # the fast path took valid ones and deferred others (the deferred valid ones: CASES);
    # the topics without a fast decoder were judged too
    assert seen["fast taken"] > 10, seen
    assert seen["exact refused"] + seen["exact bad"] > 20, seen
    assert seen["other taken"] > 10, seen


def _wrench(**over: Any) -> dict[str, Any]:
    p = schema.wrench_payload(vehicle="rov1", finger="f0", node=0, seq=7, t=12.5, t_pub=1.0,
                              raw=(0.1, -0.2, 5.0, 0.01), filtered=(0.1, -0.2, 5.0, 0.01),
                              flags=["contact"], contact=True)
    p.update(over)
    return p


W = schema.key_wrench("rov1", "f0")
G = schema.key_grip("rov1", "f0")
T = schema.key_taxels("rov1", "f0")


def _grip(**over: Any) -> dict[str, Any]:
    p = schema.grip_payload(vehicle="rov1", finger="f0", node=0, seq=7, t=12.5,
                            state="holding", margin=0.5, confidence=1, slip="none", mu=None)
    p.update(over)
    return p


def _j(p: Any) -> bytes:
    return json.dumps(p).encode()


# (key, bytes, the fast path's verdict, the server's): where msgspec and JSON Schema
# differ the fast path defers (False) and the exact path decides
CASES = [
    (W, _j(_wrench()), True, True),
    (W, _j(_wrench(node=1.0)), False, True),  # JSON Schema: 1.0 is an integer
    (W, _j(_wrench(v=1.0)), False, True),  # const 1: 1.0 too
    (W, _j(_wrench(t=5)), True, True),  # a number may be an int
    (W, _j(_wrench(seq=2**53)), True, True),
    (W, _j(_wrench(seq=2**53 + 1)), False, False),  # strict JSON: beyond 2**53
    (W, _j(_wrench(t=10**30)), False, False),  # as an integer token too
    (W, _j(_wrench(t=1e300)), True, True),
    (W, _j(_wrench(t=-(2**53) - 1)), False, False),
    (W, _j(_wrench(extra={"anything": [1, 2]})), False, True),  # unknown: readers ignore
    (W, _j(_wrench(extra=float("nan"))), False, False),  # … but strict JSON still holds
    (W, _j(_wrench(flags=["contact", "contact"])), False, False),  # uniqueItems
    (W, _j(_wrench(flags=[])), True, True),
    (W, _j(_wrench(flags=[""])), False, False),
    (W, _j(_wrench(vehicle="rov2")), False, False),  # another vehicle's key
    (W, _j(_wrench(finger="f1")), False, False),
    (W, _j(_wrench(contact=1)), False, False),
    (W, _j(_wrench(raw={"fx": 1, "fy": None, "fz": 2.5, "tz": 0})), True, True),
    (W, _j(_wrench(raw={"fx": 1, "fy": 2, "fz": 3})), False, False),
    (W, _j(_wrench(raw={"fx": 1, "fy": 2, "fz": 3, "tz": 4, "q": 5})), False, True),
    (W, _j(_wrench()).replace(b'"rov1"', b'"rov\\u0031"'), True, True),  # an escape
    (W, _j(_wrench()).replace(b'"seq": 7', b'"seq": -1, "seq": 7'), False, True),  # last
    (W, _j(_wrench()).replace(b'"seq": 7', b'"seq": 7, "seq": -1'), False, False),
    (W, _j(_wrench()).replace(b'"fz": 5.0', b'"fz": NaN'), False, False),
    (W, _j(_wrench()).replace(b'"fz": 5.0', b'"fz": 1e400'), False, False),
    (W, _j(_wrench()) + b" x", False, False),
    (W, b"\xef\xbb\xbf" + _j(_wrench()), False, False),  # a byte-order mark
    (W, _j(_wrench(frame_id="\ud800")), False, True),  # a lone surrogate escape: JSON
    (G, _j(_grip()), True, True),
    (G, _j(_grip(margin=None, confidence=0)), True, True),
    (G, _j(_grip(margin=1.0000001)), False, False),
    (G, _j(_grip(state="flying")), False, False),
    (G, _j(_grip(event={"kind": "slip", "mode": "linear"})), True, True),
    (G, _j(_grip(event=None)), False, False),
    (G, _j({k: v for k, v in _grip().items() if k != "mu"}), False, False),
    (T, _j(schema.taxels_payload(vehicle="rov1", finger="f0", node=0, seq=1, t=1.0,
                                 names=["a", "a"], taxel_v=[0.1, None, 2],
                                 saturated=[False, True])), True, True),
    (T, _j(schema.taxels_payload(vehicle="rov1", finger="f0", node=0, seq=1, t=1.0,
                                 names=["a"], taxel_v=[True], saturated=[])), False, False),
    (schema.key_wrench("a b", "f0"), _j(_wrench(vehicle="a b")), None, False),  # bad name
]


@pytest.mark.parametrize("case", CASES, ids=[str(i) for i in range(len(CASES))])
def test_the_fast_path_defers_where_msgspec_is_stricter(
        case: tuple[str, bytes, bool | None, bool]) -> None:
    key, data, fast, taken = case
    assert (verdict(key, data) == "taken") is taken  # the independent verdict, as listed
    assert fast_accepts(key, data) is fast
    bridge = _Bridge()
    assert bridge.ingest(key, data, now=100.0) is taken, bridge.last_refusal
    if taken:
        ((logged, ns),) = bridge.sinks["/" + key].logged
        assert logged == data  # the bytes as they came
        t = json.loads(data)["t"]
        assert ns == (int(t * 1e9) if type(t) is float and t < 1e10 else 100_000_000_000)


def test_message_time_is_the_bus_time() -> None:
    bridge = _Bridge()
    assert bridge.ingest(W, _j(_wrench(t=12.5)), now=100.0)
    assert bridge.ingest(W, _j(_wrench(t=5)), now=100.0)  # an int: not a bus time
    assert bridge.ingest(W, _j(_wrench(t=1e300)), now=100.0)  # beyond a uint64 of ns
    assert bridge.ingest(W, _j(_wrench(t=-1.5)), now=100.0)
    assert [ns for _, ns in bridge.sinks["/" + W].logged] == [12_500_000_000] + [
        100_000_000_000] * 3
