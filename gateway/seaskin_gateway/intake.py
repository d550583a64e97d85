"""Intake: take every CAN frame that is already readable off a python-can bus in one call.

The live loop waits once, then takes everything readable (:mod:`.coalesce` decides how
long frames may gather). Per bus:

* :class:`BatchIntake`: a bus with batch receive (``recv_batch``/``recv_raw_batch``, as
  :class:`~.socketcan_bus.SeaskinSocketcanBus`, interface ``seaskin_socketcan``): one
  ``select``, then ``recvmsg`` until the socket would block;
* python-can-remote's ``remote`` bus, in the versions :mod:`.remote_adapter` pins: one
  ``recv`` for every WebSocket frame waiting;
* :class:`RecvIntake` (any other bus: ``virtual``, python-can's ``socketcan``, …):
  ``bus.recv(timeout)`` then ``bus.recv(0)`` until empty.

Usage::

    intake = open_intake(bus)                    # backend from the bus
    msgs = intake.drain(timeout=0.02, max_frames=2048)
    frames = intake.drain_raw(timeout=0.02)      # or (t, id, flags, data) tuples, no
    ...                                          # python-can Message built where the
    intake.close()                               # bus allows; then bus.shutdown()

Sending stays with python-can (``bus.send()`` only writes). Once an intake reads a bus,
nothing else may call ``bus.recv()`` on it (the remote reader may hold part of a frame).
"""

from __future__ import annotations

from typing import Any, Literal, Protocol

import can

from .core.framebatch import RawFrame, raw_of

DEFAULT_TIMEOUT = 0.02
DEFAULT_MAX_FRAMES = 2048

IntakeKind = Literal["auto", "recv"]


class Intake(Protocol):
    """What the gateway loop needs from a bus reader."""

    name: str

    def drain(self, timeout: float | None = DEFAULT_TIMEOUT,
              max_frames: int = DEFAULT_MAX_FRAMES) -> list[can.Message]:
        """Wait up to ``timeout`` s for a frame, then return every frame already readable
        (at most ``max_frames``), oldest first; ``[]`` on timeout. ``None`` waits forever."""
        ...

    def drain_raw(self, timeout: float | None = DEFAULT_TIMEOUT,
                  max_frames: int = DEFAULT_MAX_FRAMES) -> list[RawFrame]:
        """:meth:`drain` as :data:`~.core.framebatch.RawFrame` tuples, without building a
        python-can Message per frame where the backend allows (the live loop when no
        sink keeps raw frames)."""
        ...

    def close(self) -> None:
        """Stop reading. The owner still calls ``bus.shutdown()`` afterwards."""
        ...


def open_intake(bus: Any, kind: IntakeKind = "auto") -> Intake:
    """The fastest intake for ``bus``; ``kind="recv"`` forces plain ``bus.recv``."""
    if kind == "recv":
        return RecvIntake(bus)
    if kind != "auto":
        raise ValueError(f"unknown intake kind {kind!r} (expected 'auto' or 'recv')")
    if callable(getattr(bus, "recv_raw_batch", None)):
        return BatchIntake(bus)
    from . import remote_adapter

    if remote_adapter.supports(bus):
        return remote_adapter.RemoteIntake(bus)
    return RecvIntake(bus)


class RecvIntake:
    """``bus.recv(timeout)`` for the first frame, then ``bus.recv(0)`` until empty."""

    name = "recv"

    def __init__(self, bus: Any) -> None:
        self._bus = bus

    def drain(self, timeout: float | None = DEFAULT_TIMEOUT,
              max_frames: int = DEFAULT_MAX_FRAMES) -> list[can.Message]:
        recv = self._bus.recv
        first = recv(timeout)
        if first is None:
            return []
        out = [first]
        while len(out) < max_frames:
            msg = recv(0.0)
            if msg is None:
                break
            out.append(msg)
        return out

    def drain_raw(self, timeout: float | None = DEFAULT_TIMEOUT,
                  max_frames: int = DEFAULT_MAX_FRAMES) -> list[RawFrame]:
        return [raw_of(m) for m in self.drain(timeout, max_frames)]

    def close(self) -> None:
        """Nothing to release: ``bus.shutdown()`` does it all."""


class BatchIntake:
    """A bus's own batch receive (``recv_batch``, ``recv_raw_batch``)."""

    name = "batch"

    def __init__(self, bus: Any) -> None:
        self._bus = bus
        self.drain = bus.recv_batch
        self.drain_raw = bus.recv_raw_batch

    def close(self) -> None:
        """Nothing to release: ``bus.shutdown()`` does it all."""
