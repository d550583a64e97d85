"""The hub's Zenoh side: subscribe to every vehicle, send gateway commands.

Zenoh is imported by the caller's session (``ZenohSettings.open()``); nothing here opens
sockets by itself.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from seaskin_gateway.core.schema import (
    ROOT,
    all_vehicles,
    check_name,
    command_request,
    dumps,
    key_command,
    loads,
)

from .hub import Hub, Message

log = logging.getLogger(__name__)

COMMAND_TIMEOUT_S = 3.0


@dataclass(frozen=True, slots=True)
class CommandResult:
    """A gateway's answer: ``result`` is 'applied', 'refused' or 'error'."""

    vehicle: str
    finger: str | None
    command: str
    result: str
    reason: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle, "finger": self.finger, "command": self.command,
                "result": self.result, "reason": self.reason}


# Everything but the taxels (the heaviest stream), for views that show no heatmap.
WITHOUT_TAXELS = (f"{ROOT}/*/gripper/*/wrench", f"{ROOT}/*/gripper/*/status",
                  f"{ROOT}/*/gripper/*/grip",
                  f"{ROOT}/*/depth", f"{ROOT}/*/gateway/health", f"{ROOT}/*/gateway/log")


class Subscription:
    """The Zenoh subscribers feeding a hub; :meth:`undeclare` them when done."""

    def __init__(self, subscribers: list[Any]) -> None:
        self.subscribers = subscribers

    def undeclare(self) -> None:
        for s in self.subscribers:
            s.undeclare()


def subscribe(session: Any, hub: Hub, notify: Callable[[Message], None] | None = None,
              keys: tuple[str, ...] = (all_vehicles(),)) -> Subscription:
    """Feed every sample on ``keys`` (default ``seaskin/**``) into ``hub`` (and to
    ``notify``, if given)."""

    def on_sample(sample: Any) -> None:
        msg = hub.ingest(str(sample.key_expr), sample.payload.to_bytes())
        if msg is not None and notify is not None:
            notify(msg)

    return Subscription([session.declare_subscriber(k, on_sample) for k in keys])


def send_command(session: Any, vehicle: str, finger: str | None, command: str,
                 timeout_s: float = COMMAND_TIMEOUT_S, **args: Any) -> CommandResult:
    """Query the gateway's command queryable and wait for its first reply (blocking)."""
    try:
        check_name("vehicle", vehicle)
        if finger is not None:
            check_name("finger", finger)
        request = command_request(command, finger, **args)
    except ValueError as exc:
        return CommandResult(vehicle, finger, command, "error", str(exc))
    replies = session.get(key_command(vehicle), payload=dumps(request), timeout=timeout_s)
    for reply in replies:
        if reply.ok is None:
            err = reply.err
            text = err.payload.to_string() if err is not None else "error reply"
            return CommandResult(vehicle, finger, command, "error", text)
        try:
            answer = loads(reply.ok.payload.to_bytes())
        except ValueError as exc:
            return CommandResult(vehicle, finger, command, "error", f"bad reply: {exc}")
        return CommandResult(vehicle, finger, command, str(answer.get("result", "error")),
                             str(answer.get("reason", "")))
    return CommandResult(vehicle, finger, command, "error",
                         f"no reply from gateway {vehicle!r} within {timeout_s:g} s")
