"""Helpers for the live tests: a running gateway process, a Zenoh listener, a MAVLink GCS."""

from __future__ import annotations

import os
import queue
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from seaskin_gateway.core import schema
from seaskin_gateway.zenoh_conf import client_settings
from support import script


def start_reading(proc: subprocess.Popen[str]) -> queue.Queue[str | None]:
    """Lines of ``proc``'s stdout, read by a thread into a queue; None at its end."""
    lines: queue.Queue[str | None] = queue.Queue()

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    return lines


def wait_line(lines: queue.Queue[str | None], needle: str, proc: subprocess.Popen[str],
              timeout: float = 30.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=0.2)
        except queue.Empty:
            continue
        if line is None:  # its stdout ended
            lines.put(None)
            raise RuntimeError(f"process exited ({proc.poll()}) before {needle!r}")
        if needle in line:
            return line
    raise TimeoutError(f"no line with {needle!r} within {timeout}s")


def wait_for(cond: Callable[[], Any], timeout: float, what: str) -> Any:
    """Poll ``cond`` (cheap, in-memory) until truthy; the events come from other threads."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.02)
    raise TimeoutError(f"{what} not within {timeout}s")


def gateway_proc(config: Path, *extra: str, env: dict[str, str] | None = None,
                 ) -> subprocess.Popen[str]:
    """``seaskin-gateway run``; stdout piped (read it with start_reading), stderr to
    ``<config folder>/gateway.err`` (a pipe nobody reads could fill and stall it)."""
    with open(config.parent / "gateway.err", "w") as err:
        return subprocess.Popen([script("seaskin-gateway"), "run", "--config", str(config),
                                 *extra], stdout=subprocess.PIPE, stderr=err, text=True,
                                env={**os.environ, **(env or {})})


@dataclass
class ZenohListener:
    """A Zenoh client of the router that keeps every seaskin payload by key."""

    endpoint: str
    got: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self.session = client_settings([self.endpoint]).open()

        def on_sample(sample: Any) -> None:
            data = schema.loads(sample.payload.to_bytes())
            data["_rx"] = time.time()
            with self.lock:
                self.got.setdefault(str(sample.key_expr), []).append(data)

        self.sub = self.session.declare_subscriber(schema.all_vehicles(), on_sample)

    def of(self, key: str) -> list[dict[str, Any]]:
        with self.lock:
            return list(self.got.get(key, []))

    def command(self, vehicle: str, command: str, finger: str | None = None,
                **args: Any) -> dict[str, Any]:
        req = schema.dumps(schema.command_request(command, finger, **args))
        replies = list(self.session.get(schema.key_command(vehicle), payload=req, timeout=5.0))
        assert len(replies) == 1, replies
        return schema.loads(replies[0].ok.payload.to_bytes())

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()
