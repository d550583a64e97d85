"""The payload JSON Schemas describe what the payload builders make, and refuse what
they must not (checked with the independent `jsonschema` validator)."""

from __future__ import annotations

import json

import jsonschema
import pytest
from seaskin_gateway.core import schema


def _payloads() -> dict[str, dict]:
    return {
        "wrench": schema.wrench_payload(vehicle="rov1", finger="f0", node=0, seq=3, t=1.5,
                                        t_pub=1.6, raw=(1, 2, 3, 0.01), filtered=(1, 2, 3, 0),
                                        flags=["contact"], contact=True),
        "taxels": schema.taxels_payload(vehicle="rov1", finger="f0", node=0, seq=3, t=1.5,
                                        names=["N1", "N2"], taxel_v=[0.1, -0.2],
                                        saturated=[False, True]),
        "status": schema.status_payload(vehicle="rov1", finger="f0", node=0, contact=False,
                                        baseline="settled", flags=[], rate_hz=500.0,
                                        skin={"uptime_ms": 10, "sample_rate_hz": 500,
                                              "fw_version": 1, "errors": []}),
        "grip": schema.grip_payload(vehicle="rov1", finger="f0", node=0, seq=3, t=1.5,
                                    state="slipping", margin=0.0, confidence=0.4,
                                    slip="gross", mu=0.62,
                                    event={"kind": "slip", "mode": "rotational"}),
        "depth": schema.depth_payload(vehicle="rov1", t=1.0, pressure_pa=2e5, depth_m=9.8,
                                      temperature_c=8.0, sensor_fault=False),
        "health": schema.health_payload(vehicle="rov1", uptime_s=3.0, counters={"frames": 4},
                                        rates_hz={"f0": 500.0}, latency_ms={"p50": 1.0},
                                        model={"name": "m", "sha256": "ab"}),
        "log": schema.log_payload(t=1.5, level=30, message="x", name="seaskin.gateway"),
        "command": schema.command_reply(ok=False, result="error", reason="r", code="bad_type"),
        "wrench_row": schema.wrench_row(t=1.5, node=0, finger="f0", seq=3, raw_v=[0.1] * 8,
                                        taxel_v=[float("nan")] * 7, baseline_v=[0.0] * 7,
                                        wrench=(1, 2, 3, 0.1), wrench_filtered=(1, 2, 3, 0),
                                        depth_pa=float("nan"), flags=[], contact=False),
    }


SCHEMAS = {**schema.PAYLOAD_SCHEMAS, **schema.OTHER_SCHEMAS}


def test_published_and_other_payloads_are_apart() -> None:
    assert not set(schema.PAYLOAD_SCHEMAS) & set(schema.OTHER_SCHEMAS)
    for topic in schema.PAYLOAD_SCHEMAS:  # each a topic parse_key knows
        key = (schema.key_finger("r", "f", topic) if topic in ("wrench", "taxels", "status", "grip")
               else f"{schema.ROOT}/r/{'gateway/' if topic in ('health', 'log') else ''}{topic}")
        assert schema.parse_key(key) is not None and schema.parse_key(key)[2] == topic  # type: ignore[index]


@pytest.mark.parametrize("topic", sorted(SCHEMAS))
def test_builders_match_their_schema(topic: str) -> None:
    s = SCHEMAS[topic]
    jsonschema.Draft202012Validator.check_schema(s)
    # through JSON text, as a subscriber sees it
    jsonschema.validate(json.loads(schema.dumps(_payloads()[topic])), s)


@pytest.mark.parametrize(("topic", "field", "bad"), [
    ("wrench", "flags", {}), ("wrench", "flags", 5), ("wrench", "v", 2),
    ("wrench", "raw", {"fx": "1", "fy": 0, "fz": 0, "tz": 0}), ("wrench", "contact", 1),
    ("status", "flags", 5), ("status", "baseline", "maybe"), ("taxels", "taxel_v", "x"),
    ("health", "counters", {"frames": 1.5}), ("depth", "vehicle", "a/b"),
    ("log", "level", 9), ("command", "result", "maybe"), ("wrench_row", "raw_v", [True]),
    ("wrench_row", "wrench", {"fx": 1}), ("grip", "margin", 1.5), ("grip", "state", "held"),
    ("grip", "slip", True), ("grip", "event", {"kind": "slipped", "mode": ""}),
])
def test_schema_refuses_wrong_types(topic: str, field: str, bad: object) -> None:
    p = json.loads(schema.dumps(_payloads()[topic]))
    p[field] = bad
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(p, SCHEMAS[topic])
