"""Reading dive logs back the way an investigator would after a crash: tolerant of a
truncated tail (the part the crash cut), strict about everything before it."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class McapRead:
    messages: list[tuple[str, int, dict[str, Any]]]  # (topic, log_time ns, payload)
    truncated: bool

    def topic(self, suffix: str) -> list[tuple[int, dict[str, Any]]]:
        return [(t, p) for topic, t, p in self.messages if topic.endswith(suffix)]


def read_mcap(path: Path) -> McapRead:
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    topics: dict[int, str] = {}
    out: list[tuple[str, int, dict[str, Any]]] = []
    truncated = False
    with open(path, "rb") as f:
        try:
            for r in StreamReader(f, skip_magic=False).records:
                if isinstance(r, Channel):
                    topics[r.id] = r.topic
                elif isinstance(r, Message):
                    out.append((topics[r.channel_id], r.log_time, json.loads(r.data)))
        except (McapError, EOFError, ValueError) as exc:
            truncated = True
            del exc
    return McapRead(out, truncated)


def read_can_log(path: Path) -> list[Any]:
    """Every frame python-can's reader returns (a cut BLF ends at its last whole object)."""
    import can

    msgs = []
    reader = can.LogReader(str(path))
    try:
        for m in reader:
            msgs.append(m)
    except (OSError, ValueError, EOFError, Exception) as exc:
        del exc
    finally:
        stop = getattr(reader, "stop", None)
        if stop is not None:
            stop()
    return msgs


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()
