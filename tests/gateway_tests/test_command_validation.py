"""core.command: every command has a typed schema; a request that does not fit is refused
with a typed code and one line naming what was wrong (never ``internal``), and the JSON
Schema of a request (``REQUEST_SCHEMA``) agrees with the validator (checked by the
independent ``jsonschema``)."""

from __future__ import annotations

import json

import jsonschema
import pytest
from seaskin_gateway.core import command, schema
from seaskin_gateway.core.command import CommandRequest, CommandValidator, Refusal

V = CommandValidator(["f0", "f1"])


def _req(**kw: object) -> bytes:
    return json.dumps({"v": 1, **kw}).encode()


@pytest.mark.parametrize(("payload", "code", "needle"), [
    (_req(command="set_rate", args={"rate_hz": True}), "bad_type", "not a boolean"),
    (_req(command="set_rate", args={"rate_hz": 500.7}), "bad_type", "500.7"),
    (b'{"v":1,"command":"set_rate","args":{"rate_hz":1e309}}', "bad_json", "not JSON"),
    (_req(command="set_rate", args={"rate_hz": 10**30}), "out_of_range", "1..2000"),
    (_req(command="set_rate", args={"rate_hz": 2001}), "out_of_range", "1..2000"),
    (_req(command="set_rate", args={"rate_hz": 0}), "out_of_range", "1..2000"),
    (_req(command="set_rate"), "missing", "rate_hz"),
    (_req(command="set_rate", args=[1, 2]), "bad_type", "args is an object, not a list"),
    (_req(command="tare", args={"x": 1}), "unknown_field", "takes no arguments"),
    (_req(command="tare", fingr="f0"), "unknown_field", "fingr"),
    (b"[" * 5000 + b"]" * 5000, "too_large", "at most"),
    (b"[" * 1500 + b"]" * 1500, "bad_json", "depth"),
    (b'{"v":1,"command":"tare","finger":' + b"[" * 1000 + b"]" * 1000 + b"}", "bad_type",
     "not a list"),
    (json.dumps({"v": 1, "command": "tare", "finger": {"a": {"b": {"c": []}}}}).encode(),
     "bad_type", "not an object"),
    (_req(command="tare", finger="f9"), "unknown_finger", "fingers: f0, f1"),
    (_req(command="tare", finger=0), "bad_type", "not an integer"),
    (_req(command="reboot"), "unknown_command", "one of tare"),
    (_req(command=None), "bad_type", "null"),
    (_req(), "missing", "no command"),
    (b'{"v":2,"command":"status"}', "bad_version", "speaks v 1"),
    (b'{"v":"1","command":"status"}', "bad_version", "speaks v 1"),
    (b'{"v":true,"command":"status"}', "bad_version", "speaks v 1"),
    (b'{"command":"status"}', "missing", '"v": 1'),
    (b'"status"', "bad_type", "not a string"),
    (b"\xff\xfe", "bad_json", "not JSON"),
    (b'{"v":1,"command":"status"', "bad_json", "not JSON"),
    (b'{"v":1,"command":NaN}', "bad_json", "not JSON"),
])
def test_malformed_requests_get_typed_refusals(payload: bytes, code: str, needle: str) -> None:
    with pytest.raises(Refusal) as info:
        V.from_json(payload)
    assert info.value.code == code and needle in info.value.reason, info.value.reason
    assert info.value.code in command.REFUSAL_CODES


def test_valid_requests() -> None:
    assert V.from_json(_req(command="set_rate", finger="f1", args={"rate_hz": 250})) == \
        CommandRequest("set_rate", "f1", (("rate_hz", 250),))
    assert V.from_json(_req(command="tare", finger=None, args={})) == CommandRequest("tare")
    assert V.from_json(_req(command="set_rate", args={"rate_hz": 500.0})).arg("rate_hz") == 500
    assert V.from_json(schema.dumps(schema.command_request("status"))) == \
        CommandRequest("status")


def test_selector_parameters() -> None:
    assert V.from_selector([("command", "tare"), ("finger", "f1")]) == \
        CommandRequest("tare", "f1")
    assert V.from_selector([("command", "set_rate"), ("rate_hz", "2000")]).arg("rate_hz") == 2000
    for params, code in [([], "missing"), ([("command", "set_rate"), ("rate_hz", "500.7")],
                                           "bad_type"),
                         ([("command", "set_rate"), ("rate_hz", "true")], "bad_type"),
                         ([("command", "tare"), ("command", "stop")], "bad_type"),
                         ([("command", "tare"), ("v", "2")], "bad_version"),
                         ([("command", "stop"), ("rate_hz", "5")], "unknown_field")]:
        with pytest.raises(Refusal) as info:
            V.from_selector(params)
        assert info.value.code == code, (params, info.value)


@pytest.mark.parametrize(("param1", "code"), [
    (float("inf"), "out_of_range"), (float("-inf"), "out_of_range"),
    (float("nan"), "out_of_range"), (2.5, "out_of_range"), (-2.0, "out_of_range"),
    (1e30, "out_of_range"), (7.0, "unknown_finger"),
])
def test_mavlink_tare_param1(param1: float, code: str) -> None:
    with pytest.raises(Refusal) as info:
        V.tare_node(param1, {0: "f0", 1: "f1"})
    assert info.value.code == code


def test_mavlink_tare_nodes() -> None:
    assert V.tare_node(-1.0, {0: "f0"}) == CommandRequest("tare")
    assert V.tare_node(1.0, {0: "f0", 1: "f1"}) == CommandRequest("tare", "f1")


def test_every_command_has_a_schema_and_the_json_schema_agrees() -> None:
    assert set(command.COMMAND_ARGS) == set(schema.COMMANDS)
    js = command.request_schema(["f0", "f1"])
    jsonschema.Draft202012Validator.check_schema(js)
    good = [{"v": 1, "command": c, "finger": f, **({"args": {"rate_hz": r}} if a else {})}
            for c, a in command.COMMAND_ARGS.items() for f in (None, "f0")
            for r in (1, 2000)]
    bad = [{"v": 1, "command": "set_rate", "args": {"rate_hz": True}},
           {"v": 1, "command": "set_rate", "args": {"rate_hz": 2.5}},
           {"v": 2, "command": "tare"}, {"v": True, "command": "tare"},
           {"v": 1, "command": "tare", "finger": "f7"}, {"v": 1, "command": "tare", "x": 1}]
    for req in good:
        jsonschema.validate(req, js)
        V.from_mapping(req)
    for req in bad:
        assert not jsonschema.Draft202012Validator(js).is_valid(req), req
        with pytest.raises(Refusal):
            V.from_mapping(req)


def test_the_rate_range_is_the_dbcs() -> None:
    """set_rate's range is what the DBC says a skin does ("up to 2 kHz") and what
    SKIN_CMD's ``arg`` can carry."""
    from importlib.resources import files

    import cantools

    db = cantools.database.load_file(str(files("seaskin_gateway") / "data" / "seaskin.dbc"))
    taxel = db.get_message_by_name("TAXEL_0_0")
    assert "up to 2 kHz" in (taxel.comment or "") and command.MAX_RATE_HZ == 2000
    arg = db.get_message_by_name("SKIN_CMD_0").get_signal_by_name("arg")
    assert arg.minimum <= 1 and arg.maximum >= command.MAX_RATE_HZ
    assert command.COMMAND_ARGS["set_rate"]["rate_hz"].hi == command.MAX_RATE_HZ


@pytest.mark.parametrize("text", [
    "x" * 50, "x" * 51, "x" * 100, "seaskin: tare: f0: in contact (load ratio 3.2 ≥ 1 on the "
    "contact detector): unload the finger and tare again", "é" * 60, "a" + "≥" * 40])
def test_statustext_chunks(text: str) -> None:
    from seaskin_gateway.sinks.mavlink_sink import statustext_chunks

    chunks = statustext_chunks(text)
    if len(text.encode()) <= 50:
        assert chunks == [text.encode()]
        return
    assert all(len(c) == 50 for c in chunks[:-1]) and len(chunks[-1]) < 50
    parts = [c.decode() for c in chunks]  # each valid UTF-8 on its own
    joined = "".join(parts)
    assert joined.replace(" ", "") == text.replace(" ", "") and len(joined) >= len(text)
