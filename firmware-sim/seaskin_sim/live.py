"""Real-time output onto a python-can bus, and the MCU's answers to SKIN_CMD.

:func:`stream` paces a :class:`~seaskin_sim.engine.Simulation` by its sample clock
(frames leave when their bus time is due on the monotonic clock), polling the same bus
for SKIN_CMD frames between sends: START/STOP streaming, SET_SAMPLE_RATE (``arg`` Hz)
and REQUEST_STATUS (an immediate SKIN_STATUS). :func:`replay` sends a recorded log
through python-can's ``LogReader`` and ``MessageSync`` at 1×, N× or as fast as possible.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from seaskin_gateway.core.errors import FrameError, SeaskinError
from seaskin_gateway.core.icd import Icd
from seaskin_gateway.core.types import Command

from .engine import Simulation
from .faults import FaultSet
from .mcu.frames import FrameBlock

log = logging.getLogger("seaskin.sim")

#: Generate this much ahead of the bus clock (s): a SKIN_CMD takes effect within it,
#: and per-chunk overhead stays small at 2 kHz.
CHUNK_S = 0.025
MAX_RATE_HZ = 2000


@dataclass
class StreamStats:
    """What a stream or replay did (printed as JSON at the end)."""

    frames_sent: int = 0
    send_errors: int = 0
    commands: Counter[str] = field(default_factory=Counter)
    bad_commands: int = 0
    elapsed_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {"frames_sent": self.frames_sent, "send_errors": self.send_errors,
                "commands": dict(self.commands), "bad_commands": self.bad_commands,
                "elapsed_s": round(self.elapsed_s, 3)}


def open_bus(interface: str, channel: str, **kwargs: Any) -> Any:
    import can

    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        raise SeaskinError(f"cannot open {interface} bus {channel!r}: {exc}") from None


def close_bus(bus: Any, timeout_s: float = 2.0) -> None:
    """Shut ``bus`` down within ``timeout_s``: python-can-remote's own shutdown reads
    until the server's CLOSE with no bound (a busy server kept the simulator from
    exiting on SIGTERM), so a remote bus is closed through the gateway's bounded reader."""
    from seaskin_gateway.remote_adapter import RemoteIntake, supports

    if supports(bus):
        RemoteIntake(bus).close(timeout_s)
    else:
        bus.shutdown()


def _send_block(bus: Any, block: FrameBlock, stats: StreamStats) -> None:
    import can

    for _, fid, payload in block.iter_frames():
        try:
            bus.send(can.Message(arbitration_id=fid, data=payload, is_extended_id=False))
            stats.frames_sent += 1
        except can.CanError as exc:
            stats.send_errors += 1
            log.debug("send failed: %s", exc)


def handle_command(sim: Simulation, icd: Icd, msg: Any, now_rel: float,
                   stats: StreamStats) -> FrameBlock:
    """Apply one received frame if it is a SKIN_CMD for a simulated node.

    Returns frames to send at once (a SKIN_STATUS for REQUEST_STATUS).
    """
    node = icd.cmd.get(msg.arbitration_id)
    if node is None or node >= sim.nodes:
        return FrameBlock.empty()
    try:
        cmd = icd.decode_cmd(msg.arbitration_id, bytes(msg.data))
    except FrameError as exc:
        stats.bad_commands += 1
        log.warning("ignored SKIN_CMD: %s", exc)
        return FrameBlock.empty()
    stats.commands[cmd.cmd.name] += 1
    if cmd.cmd is Command.START_STREAMING:
        sim.streaming[node] = True
    elif cmd.cmd is Command.STOP_STREAMING:
        sim.streaming[node] = False
    elif cmd.cmd is Command.SET_SAMPLE_RATE:
        if 1 <= cmd.arg <= MAX_RATE_HZ:
            sim.set_rate(cmd.arg)
        else:
            stats.bad_commands += 1
            log.warning("SKIN_CMD_%d: rate %d Hz outside 1..%d", node, cmd.arg, MAX_RATE_HZ)
    elif cmd.cmd is Command.REQUEST_STATUS:
        block = sim.status_now(node, now_rel)
        return FrameBlock(block.ts * 0.0, block.ids, block.data, block.dlc)
    return FrameBlock.empty()


def stream(sim: Simulation, bus: Any, duration: float | None, announce: str,
           ) -> StreamStats:
    """Stream ``sim`` onto ``bus`` in real time until ``duration`` (or the scenario) ends."""
    stats = StreamStats()
    start = time.monotonic()
    sim.t0 = 0.0
    print(announce, flush=True)
    try:
        while not sim.done and (duration is None or sim.t < duration):
            n = max(1, round(CHUNK_S * sim.rate_hz))
            if duration is not None:
                n = max(1, min(n, round((duration - sim.t) * sim.rate_hz)))
            chunk = sim.step(n, flush=False)
            _pace(sim, bus, chunk.frames, start, stats)
        _pace(sim, bus, sim.faults.apply_frames(FrameBlock.empty(), 0.0, None), start, stats)
    finally:
        stats.elapsed_s = time.monotonic() - start
    return stats


def _pace(sim: Simulation, bus: Any, frames: FrameBlock, start: float,
          stats: StreamStats) -> None:
    """Send frames when due, answering commands while waiting."""
    i, n = 0, len(frames)
    ts = frames.ts.tolist()
    while i < n:
        now = time.monotonic() - start
        j = i
        while j < n and ts[j] <= now:
            j += 1
        if j > i:
            _send_block(bus, frames.take(slice(i, j)), stats)
            i = j
            continue
        _poll(sim, bus, now, stats, timeout=min(max(ts[i] - now, 0.0), 0.002))
    # between chunks: a quick look for commands
    _poll(sim, bus, time.monotonic() - start, stats, timeout=0.0)


def _poll(sim: Simulation, bus: Any, now_rel: float, stats: StreamStats,
          timeout: float) -> None:
    msg = bus.recv(timeout=timeout) if timeout > 0 else bus.recv(timeout=0.0)
    while msg is not None:
        reply = handle_command(sim, sim.icd, msg, now_rel, stats)
        if len(reply):
            _send_block(bus, reply, stats)
        msg = bus.recv(timeout=0.0)


# -- replay ---------------------------------------------------------------------------

def _batches(path: Path, size: int = 4096) -> Iterator[list[Any]]:
    import can

    try:
        reader = can.LogReader(str(path))
    except (OSError, ValueError) as exc:
        raise SeaskinError(f"{path}: cannot read log: {exc}") from None
    batch: list[Any] = []
    for msg in reader:
        if msg.is_error_frame or msg.is_remote_frame:
            continue
        batch.append(msg)
        if len(batch) >= size:
            yield batch
            batch = []
    if batch:
        yield batch


def _faulted(path: Path, faults: FaultSet) -> Iterator[Any]:
    """The log's frames with frame faults applied, as can.Message s."""
    import can

    t0: float | None = None
    for batch in _batches(path):
        block = FrameBlock.of([(m.timestamp, m.arbitration_id, bytes(m.data)) for m in batch])
        if t0 is None:
            t0 = float(block.ts[0])
        out = faults.apply_frames(block, t0, float(block.ts[-1]))
        for ts, fid, payload in out.iter_frames():
            yield can.Message(timestamp=ts, arbitration_id=fid, data=payload,
                              is_extended_id=False)
    if t0 is not None:
        for ts, fid, payload in faults.apply_frames(FrameBlock.empty(), t0, None).iter_frames():
            yield can.Message(timestamp=ts, arbitration_id=fid, data=payload,
                              is_extended_id=False)


def replay(path: Path, bus: Any, speed: float | None, faults: FaultSet,
           announce: str) -> StreamStats:
    """Send a log's frames onto ``bus``: paced at ``speed``× (None: as fast as possible)."""
    import can

    if not path.exists():
        raise SeaskinError(f"{path}: no such log")
    for f in faults.faults:
        if f.name not in ("drop", "duplicate", "reorder", "delay", "wrong-dlc", "unknown-id",
                          "silence"):
            raise SeaskinError(f"--fault {f.spec()}: replay can only inject frame faults "
                               "(drop, duplicate, reorder, delay, wrong-dlc, unknown-id, "
                               "silence)")
    stats = StreamStats()
    messages: Iterator[Any] = _faulted(path, faults)
    if speed is not None:
        messages = _scaled(messages, speed)
        messages = iter(can.MessageSync(messages, timestamps=True, gap=0.0, skip=3600.0))
    start = time.monotonic()
    print(announce, flush=True)
    try:
        for msg in messages:
            try:
                bus.send(msg)
                stats.frames_sent += 1
            except can.CanError:
                stats.send_errors += 1
    finally:
        stats.elapsed_s = time.monotonic() - start
    return stats


def _scaled(messages: Iterator[Any], speed: float) -> Iterator[Any]:
    first: float | None = None
    for m in messages:
        if first is None:
            first = m.timestamp
        m.timestamp = first + (m.timestamp - first) / speed
        yield m
