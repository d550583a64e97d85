"""Command requests: the one validation every command passes before it acts.

Zenoh (a ``command_request`` JSON payload or the selector's parameters) and MAVLink
(COMMAND_LONG tare) both turn what arrived into a :class:`CommandRequest` here, or get a
:class:`Refusal` with a typed ``code`` and one line saying what was wrong. Only a
``CommandRequest`` is acted on by
:meth:`seaskin_gateway.service.GatewayService.handle_command` (a ``Refusal`` is answered
and counted), so nothing reaches a skin unless it validated. Pure: no I/O.

Per command, the arguments (``COMMAND_ARGS``): ``tare``, ``start``, ``stop`` and
``status`` take none; ``set_rate`` takes ``rate_hz``, an integer 1..:data:`MAX_RATE_HZ`
(the DBC's TAXEL comment: "500 Hz default, up to 2 kHz"; SKIN_CMD ``arg`` is 16 bits).
A JSON request is an object with exactly the keys ``v`` (the integer
:data:`~seaskin_gateway.core.schema.SCHEMA_VERSION`), ``command``, and optionally
``finger`` (a configured finger's name, or null for all) and ``args`` (an object);
anything else is refused, never ignored: a misspelt ``finger`` must not tare every finger.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, get_args

import orjson

from .schema import COMMANDS, SCHEMA_VERSION

MAX_RATE_HZ = 2000
MAX_REQUEST_BYTES = 4096  # a request is a few dozen bytes; more is refused unread
RefusalCode = Literal["bad_json", "too_large", "bad_version", "bad_type", "unknown_field",
                      "unknown_command", "unknown_finger", "missing", "out_of_range"]
REFUSAL_CODES: tuple[str, ...] = get_args(RefusalCode)


@dataclass(frozen=True)
class IntArg:
    """An integer argument in ``lo..hi`` (2.0 counts as 2, as in JSON Schema); booleans
    and numbers with a fraction are refused, never rounded or cut."""

    lo: int
    hi: int
    unit: str = ""

    def describe(self) -> str:
        return f"an integer {self.lo}..{self.hi}{' ' + self.unit if self.unit else ''}"


COMMAND_ARGS: dict[str, dict[str, IntArg]] = {
    "tare": {}, "start": {}, "stop": {}, "status": {},
    "set_rate": {"rate_hz": IntArg(1, MAX_RATE_HZ, "Hz")},
}
_KEYS = ("v", "command", "finger", "args")
_DIGITS = re.compile(r"[+-]?[0-9]{1,12}")


class Refusal(ValueError):
    """A request that is not acted on: ``code`` (one of :data:`REFUSAL_CODES`) and why."""

    def __init__(self, code: RefusalCode, reason: str) -> None:
        super().__init__(reason)
        self.code: RefusalCode = code
        self.reason = reason


@dataclass(frozen=True)
class CommandRequest:
    """A validated command: ``finger`` None means every finger."""

    command: str
    finger: str | None = None
    args: tuple[tuple[str, int], ...] = ()

    def arg(self, name: str) -> int:
        return dict(self.args)[name]


def _integer(value: Any) -> int | None:
    """An integer as JSON Schema counts one (2 or 2.0), never a boolean; else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return None


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "an object"
    if isinstance(value, (list, tuple)):
        return "a list"
    return type(value).__name__


class CommandValidator:
    """Validates requests against the configured fingers (names, in config order)."""

    def __init__(self, fingers: Sequence[str]) -> None:
        self.fingers = tuple(fingers)

    # -- the three ways in --------------------------------------------------------------
    def from_json(self, data: bytes | bytearray | memoryview) -> CommandRequest:
        """A ``command_request`` payload (UTF-8 JSON text)."""
        if len(data) > MAX_REQUEST_BYTES:
            raise Refusal("too_large", f"request of {len(data)} bytes; at most "
                                       f"{MAX_REQUEST_BYTES}")
        try:
            obj = orjson.loads(bytes(data))
        except orjson.JSONDecodeError as exc:
            raise Refusal("bad_json", f"not JSON: {str(exc).split(':')[0]}") from None
        return self.from_mapping(obj)

    def from_mapping(self, obj: Any) -> CommandRequest:
        """A decoded ``command_request`` object."""
        if not isinstance(obj, Mapping):
            raise Refusal("bad_type", f"a request is a JSON object, not {_kind(obj)}")
        extra = sorted(str(k) for k in obj if k not in _KEYS)
        if extra:
            raise Refusal("unknown_field", f"unknown field {_show(extra[0])}; a request has "
                                           f"{', '.join(_KEYS)}")
        if "v" not in obj:
            raise Refusal("missing", f"no version: send \"v\": {SCHEMA_VERSION}")
        v = obj["v"]
        if _integer(v) != SCHEMA_VERSION:
            raise Refusal("bad_version", f"version {_show(v)} is not supported; this gateway "
                                         f"speaks v {SCHEMA_VERSION}")
        if "command" not in obj:
            raise Refusal("missing", f"no command; one of {', '.join(COMMANDS)}")
        command = self._command(obj["command"])
        finger = self._finger(obj.get("finger"))
        args = obj.get("args")
        if args is None:
            args = {}
        if not isinstance(args, Mapping):
            raise Refusal("bad_type", f"args is an object, not {_kind(args)}")
        return self._args(command, finger, args, from_text=False)

    def from_selector(self, params: Iterable[tuple[str, str]]) -> CommandRequest:
        """Selector parameters (``?command=set_rate;finger=f0;rate_hz=250``): text values;
        ``v`` is optional here, every other key is an argument."""
        seen: dict[str, str] = {}
        for key, value in params:
            if key in seen:
                raise Refusal("bad_type", f"parameter {_show(key)} given twice")
            seen[key] = value
        v = seen.pop("v", str(SCHEMA_VERSION))
        if v != str(SCHEMA_VERSION):
            raise Refusal("bad_version", f"version {_show(v)} is not supported; this gateway "
                                         f"speaks v {SCHEMA_VERSION}")
        if "command" not in seen:
            raise Refusal("missing", "no command: send a command_request payload or "
                                     f"?command=… (one of {', '.join(COMMANDS)})")
        command = self._command(seen.pop("command"))
        finger = self._finger(seen.pop("finger", None) or None)
        return self._args(command, finger, seen, from_text=True)

    def tare_node(self, param1: float, nodes: Mapping[int, str]) -> CommandRequest:
        """MAVLink COMMAND_LONG tare: ``param1`` is a finger's node, or −1 for all."""
        if param1 == -1:
            return CommandRequest("tare")
        if not math.isfinite(param1) or param1 != int(param1) or not 0 <= param1 <= 7:
            raise Refusal("out_of_range", f"param1 {param1!r}: a finger's node 0..7, or -1 for "
                                          "all")
        name = nodes.get(int(param1))
        if name is None:
            raise Refusal("unknown_finger", f"no finger on node {int(param1)}; nodes: "
                                            + ", ".join(str(n) for n in sorted(nodes)))
        return CommandRequest("tare", name)

    # -- the parts ----------------------------------------------------------------------
    def _command(self, value: Any) -> str:
        if not isinstance(value, str):
            raise Refusal("bad_type", f"command is a string, not {_kind(value)}")
        if value not in COMMAND_ARGS:
            raise Refusal("unknown_command", f"unknown command {_show(value)}; one of "
                                             f"{', '.join(COMMANDS)}")
        return value

    def _finger(self, value: Any) -> str | None:
        if value is None:
            return None
        if not isinstance(value, str):
            raise Refusal("bad_type", f"finger is a name or null, not {_kind(value)}")
        if value not in self.fingers:
            raise Refusal("unknown_finger", f"no finger {_show(value)}; fingers: "
                                            f"{', '.join(self.fingers)}")
        return value

    def _args(self, command: str, finger: str | None, args: Mapping[Any, Any], *,
              from_text: bool) -> CommandRequest:
        spec = COMMAND_ARGS[command]
        extra = sorted(str(k) for k in args if k not in spec)
        if extra:
            takes = ", ".join(spec) if spec else "no arguments"
            raise Refusal("unknown_field", f"{command} takes {takes}, not {_show(extra[0])}")
        out = []
        for name, arg in spec.items():
            if name not in args:
                raise Refusal("missing", f"{command} needs args.{name}: {arg.describe()}")
            value = args[name]
            if from_text:
                if not isinstance(value, str) or not _DIGITS.fullmatch(value):
                    raise Refusal("bad_type", f"args.{name} {_show(value)}: "
                                              f"{arg.describe()}")
                value = int(value)
            elif _integer(value) is None:
                raise Refusal("bad_type", f"args.{name} is {arg.describe()}, not "
                                          f"{_kind(value)} ({_show(value)})")
            value = _integer(value)
            assert isinstance(value, int)
            if not arg.lo <= value <= arg.hi:
                raise Refusal("out_of_range", f"args.{name} {_show(args[name])} outside "
                                              f"{arg.lo}..{arg.hi}")
            out.append((name, int(value)))
        return CommandRequest(command, finger, tuple(out))


def request_schema(fingers: Sequence[str]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a valid ``command_request`` for these fingers:
    the same rules as :class:`CommandValidator`, for clients and the tests' oracle."""
    variants = []
    for name, spec in COMMAND_ARGS.items():
        args = {"type": "object", "additionalProperties": False,
                "properties": {k: {"type": "integer", "minimum": a.lo, "maximum": a.hi}
                               for k, a in spec.items()}, "required": sorted(spec)}
        variant: dict[str, Any] = {"properties": {"command": {"const": name}, "args": args}}
        if spec:
            variant["required"] = ["args"]
        else:
            variant["properties"]["args"] = {"oneOf": [{"type": "null"}, args]}
        variants.append(variant)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "seaskin.CommandRequest", "type": "object",
            "additionalProperties": False, "required": ["v", "command"],
            "properties": {"v": {"const": SCHEMA_VERSION},
                           "command": {"enum": list(COMMAND_ARGS)},
                           "finger": {"enum": [None, *fingers]},
                           "args": {"type": ["object", "null"]}},
            "oneOf": variants}
