"""The one small interface every output implements (all methods optional)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..core.grip import GripEvent
from ..core.pipeline import WrenchBatch
from ..core.types import DepthReading


@dataclass(frozen=True)
class Alarm:
    """Something an operator must see: ``kind`` is 'overload', 'slip', 'sensor_fault',
    'taxel_stuck', 'taxel_drift' (core/alarms.py) or 'no_model' (a finger whose skin has
    no model)."""

    kind: str
    finger: str
    text: str
    severity: int = 4  # MAV_SEVERITY_WARNING


class Sink:
    """Base class: override what the output carries. Called from the gateway's loop."""

    name = "sink"
    wants_frames = False  # True: on_frames is called, so the loop builds python-can Messages

    def on_frames(self, msgs: Sequence[Any]) -> None:
        """Every raw CAN frame received (python-can Messages); only if ``wants_frames``."""

    def on_wrenches(self, batch: WrenchBatch) -> None:
        """Every processed sample (full rate)."""

    def on_grip(self, events: Sequence[GripEvent], mu: Sequence[float]) -> None:
        """The grip events (``Pipeline.grip_events``) of the batch ``on_wrenches`` gets
        next, and each finger's friction estimate μ (indexed as the config's fingers).
        Called only when the grip stage runs, right before that ``on_wrenches``."""

    def on_depth(self, readings: Sequence[DepthReading]) -> None:
        """Every DEPTH reading."""

    def on_status(self, statuses: Sequence[Mapping[str, Any]]) -> None:
        """Per-finger status payloads (core.schema.status_payload), 1 Hz and on change."""

    def on_health(self, health: Mapping[str, Any]) -> None:
        """The gateway's health payload (core.schema.health_payload), 1 Hz."""

    def on_log(self, record: Mapping[str, Any]) -> None:
        """A gateway log record (core.schema.log_payload: warnings and errors, limited)."""

    def on_alarm(self, alarm: Alarm) -> None:
        """An alarm (each sink rate-limits as its link needs)."""

    def poll(self, now: float) -> None:
        """Periodic work (heartbeats, flushing, incoming commands); ``now`` is monotonic."""

    def counters(self) -> dict[str, int]:
        """This sink's own counters, merged into the health payload's ``counters``."""
        return {}

    def close(self) -> None:
        """Flush and release everything."""
