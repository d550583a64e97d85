"""Batch intake: take every CAN frame that is already readable off the bus in one call.

The gateway reads 8,000 frames/s (2 skins × 1 kHz × 4 TAXEL frames) and must stay under
25 % of one core. python-can's ``bus.recv()`` pays its syscalls per frame: over
python-can-remote a ``select`` plus three unbuffered ``recv_into`` calls (WebSocket header,
length, payload) plus a ``can.Message`` — about 19 µs a frame, ~15 % of a core on its own;
on SocketCAN a ``select`` plus one ``recvmsg`` per frame. An *intake* waits once, then
takes everything readable:

* :class:`RemoteIntake` (``can_remote.client.RemoteBus``): one ``select`` and one
  ``recv(65536)`` bring in hundreds of WebSocket frames, parsed from a buffer here (a
  frame cut across two reads is kept for the next call).
* :class:`SocketcanIntake` (python-can's ``SocketcanBus``): one ``select``, then
  ``recvmsg(MSG_DONTWAIT)`` until the kernel queue is empty — no ``select`` per frame.
* :class:`RecvIntake` (any other bus): ``bus.recv(timeout)`` then ``bus.recv(0)`` until
  empty; what the gateway did before.

Usage::

    intake = open_intake(bus)                    # backend from the bus's type
    msgs = intake.drain(timeout=0.02, max_frames=2048)
    frames = intake.drain_raw(timeout=0.02)      # or (t, id, flags, data) tuples, no
    ...                                          # python-can Message built (remote,
    intake.close()                               # socketcan); then bus.shutdown()

Sending stays with python-can (``bus.send()`` only writes). Once an intake reads a bus,
nothing else may call ``bus.recv()`` on it: a ``RemoteIntake`` owns the socket's read side
and may hold a partial WebSocket frame.

``can_remote`` is a dev/test package that is not installed on the ROV, so it is imported
only inside the functions that need it.
"""

from __future__ import annotations

import contextlib
import json
import logging
import select
import socket
import time
from collections.abc import Callable
from typing import Any, Literal, Protocol

import can

# python-can's own SocketCAN helpers; this module imports on any platform (only the bus
# itself needs Linux), so they can be bound here rather than per frame.
from can.interfaces.socketcan import constants as sc
from can.interfaces.socketcan.socketcan import (
    RECEIVED_ANCILLARY_BUFFER_SIZE,
    RECEIVED_TIMESTAMP_STRUCT,
    dissect_can_frame,
)

from .core.framebatch import (
    RAW_BRS,
    RAW_ERROR,
    RAW_ESI,
    RAW_EXTENDED,
    RAW_FD,
    RAW_REMOTE,
    RawFrame,
    raw_of,
)

LOGGER = logging.getLogger(__name__)

DEFAULT_TIMEOUT = 0.02
DEFAULT_MAX_FRAMES = 2048

IntakeKind = Literal["auto", "recv"]
Matcher = Callable[[can.Message], bool]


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
    if _is_socketcan(bus):
        return SocketcanIntake(bus)
    if _is_remote(bus) and not _remote_uses_tls(bus):
        return RemoteIntake(bus)
    return RecvIntake(bus)


def _is_socketcan(bus: Any) -> bool:
    from can.interfaces.socketcan import SocketcanBus

    return isinstance(bus, SocketcanBus)


def _is_remote(bus: Any) -> bool:
    try:
        from can_remote.client import RemoteBus
    except ImportError:  # python-can-remote is not installed on the ROV
        return False
    return isinstance(bus, RemoteBus)


def _remote_uses_tls(bus: Any) -> bool:
    # An SSLSocket refuses recv flags and buffers decrypted bytes that select() cannot see:
    # wss:// stays on the library's own reader.
    return bool(getattr(bus.remote_protocol._ws, "_ssl", False))


def _deadline(timeout: float | None) -> float | None:
    return None if timeout is None else time.monotonic() + max(0.0, timeout)


def _remaining(deadline: float | None) -> float | None:
    return None if deadline is None else max(0.0, deadline - time.monotonic())


def _readable(sock: socket.socket, deadline: float | None) -> bool:
    return bool(select.select([sock], [], [], _remaining(deadline))[0])


def _software_matcher(bus: Any) -> Matcher | None:
    """``bus._matches_filters`` when filters are set, ``None`` when everything passes."""
    return None if getattr(bus, "_filters", None) is None else bus._matches_filters


# --------------------------------------------------------------------------- plain recv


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


# --------------------------------------------------------------------------- socketcan


def decode_socketcan(frame: bytes, ancdata: list[tuple[int, int, bytes]], msg_flags: int,
                     addr: Any, get_channel: bool) -> can.Message:
    """One ``recvmsg`` result → ``can.Message``, as python-can's ``capture_message`` does.

    Reuses python-can's ``dissect_can_frame`` and constants. The timestamp is the kernel's
    ``SO_TIMESTAMPNS`` ancillary datum; when there is none (a socket without the option,
    e.g. the AF_UNIX test stand-in) it falls back to ``time.time()`` at decode.
    """
    can_id, can_dlc, flags, data = dissect_can_frame(frame)
    extended = bool(can_id & sc.CAN_EFF_FLAG)
    channel = (addr[0] if isinstance(addr, tuple) else addr) if get_channel else None
    return can.Message(
        timestamp=_socketcan_timestamp(ancdata),
        channel=channel,
        arbitration_id=can_id & (0x1FFFFFFF if extended else 0x000007FF),
        is_extended_id=extended,
        is_remote_frame=bool(can_id & sc.CAN_RTR_FLAG),
        is_error_frame=bool(can_id & sc.CAN_ERR_FLAG),
        is_fd=len(frame) == sc.CANFD_MTU,
        is_rx=not bool(msg_flags & socket.MSG_DONTROUTE),
        bitrate_switch=bool(flags & sc.CANFD_BRS),
        error_state_indicator=bool(flags & sc.CANFD_ESI),
        dlc=can_dlc,
        data=data,
    )


def decode_socketcan_raw(frame: bytes, ancdata: list[tuple[int, int, bytes]]) -> RawFrame:
    """:func:`decode_socketcan` as a :data:`RawFrame` (no Message, no channel)."""
    can_id, _, flags, data = dissect_can_frame(frame)
    extended = can_id & sc.CAN_EFF_FLAG
    bits = ((RAW_EXTENDED if extended else 0) | (RAW_REMOTE if can_id & sc.CAN_RTR_FLAG else 0)
            | (RAW_ERROR if can_id & sc.CAN_ERR_FLAG else 0)
            | (RAW_FD if len(frame) == sc.CANFD_MTU else 0)
            | (RAW_BRS if flags & sc.CANFD_BRS else 0) | (RAW_ESI if flags & sc.CANFD_ESI else 0))
    return (_socketcan_timestamp(ancdata), can_id & (0x1FFFFFFF if extended else 0x000007FF),
            bits, b"" if bits & RAW_REMOTE else bytes(data))  # as a Message: no remote data


def _socketcan_timestamp(ancdata: list[tuple[int, int, bytes]]) -> float:
    if not ancdata:
        return time.time()
    if len(ancdata) != 1:
        raise can.CanOperationError(f"expected one control message, got {len(ancdata)}")
    level, kind, cmsg = ancdata[0]
    if level != socket.SOL_SOCKET or kind != sc.SO_TIMESTAMPNS:
        raise can.CanOperationError(f"unexpected control message ({level}, {kind})")
    seconds, nanoseconds = RECEIVED_TIMESTAMP_STRUCT.unpack_from(cmsg)
    if nanoseconds >= 1e9:
        raise can.CanOperationError(
            f"Timestamp nanoseconds field was out of range: {nanoseconds} not less than 1e9")
    return float(seconds + nanoseconds * 1e-9)


class SocketcanIntake:
    """One ``select``, then ``recvmsg(MSG_DONTWAIT)`` until the socket would block.

    Filters as ``BusABC.recv``: frames pass if the kernel filtered them
    (``bus._is_filtered``) or ``bus._matches_filters(msg)`` is true.
    """

    name = "socketcan-batch"

    def __init__(self, bus: Any) -> None:
        self._bus = bus
        self._sock: socket.socket = bus.socket

    def drain(self, timeout: float | None = DEFAULT_TIMEOUT,
              max_frames: int = DEFAULT_MAX_FRAMES) -> list[can.Message]:
        out: list[can.Message] = []
        deadline = _deadline(timeout)
        # Loop only while every frame read so far was filtered out and time is left.
        while not out and self._wait(deadline):
            self._read_available(out, max_frames)
        return out

    def drain_raw(self, timeout: float | None = DEFAULT_TIMEOUT,
                  max_frames: int = DEFAULT_MAX_FRAMES) -> list[RawFrame]:
        bus = self._bus
        if not bus._is_filtered and _software_matcher(bus) is not None:
            return [raw_of(m) for m in self.drain(timeout, max_frames)]  # filters need Messages
        out: list[RawFrame] = []
        deadline = _deadline(timeout)
        if self._wait(deadline):
            while len(out) < max_frames:
                got = self._recvmsg()
                if got is None:
                    break
                out.append(decode_socketcan_raw(got[0], got[1]))
        return out

    def close(self) -> None:
        """Nothing to release: ``bus.shutdown()`` closes the socket."""

    def _wait(self, deadline: float | None) -> bool:
        try:
            return _readable(self._sock, deadline)
        except OSError as error:  # e.g. the interface went down
            raise can.CanOperationError(
                f"Failed to receive: {error.strerror}", error.errno) from error

    def _read_available(self, out: list[can.Message], max_frames: int) -> None:
        bus = self._bus
        channel = bus.channel
        get_channel = channel == ""
        match = None if bus._is_filtered else _software_matcher(bus)
        for _ in range(max_frames - len(out)):  # filtered-out frames use the budget too
            got = self._recvmsg()
            if got is None:
                return
            msg = decode_socketcan(*got, get_channel)
            if not msg.channel and channel:
                msg.channel = channel
            if match is None or match(msg):
                out.append(msg)

    def _recvmsg(self) -> tuple[bytes, list[tuple[int, int, bytes]], int, Any] | None:
        try:
            return self._sock.recvmsg(sc.CANFD_MTU, RECEIVED_ANCILLARY_BUFFER_SIZE,
                                     socket.MSG_DONTWAIT)
        except BlockingIOError:
            return None
        except OSError as error:
            raise can.CanOperationError(
                f"Error receiving: {error.strerror}", error.errno) from error


# --------------------------------------------------------------------------- remote

_CHUNK = 65536
# RFC 6455 opcodes (the values can_remote.websocket uses)
_TEXT, _BINARY, _CLOSE, _PING, _PONG = 0x1, 0x2, 0x8, 0x9, 0xA
_FIN_BINARY = 0x80 | _BINARY  # a whole binary message in one frame


def parse_ws_header(buf: bytearray, pos: int) -> tuple[int, int, int, bytes | None] | None:
    """The WebSocket frame starting at ``buf[pos]``: ``(opcode, start, end, mask)`` of its
    payload, or ``None`` if the buffer does not hold the whole frame yet."""
    avail = len(buf) - pos
    if avail < 2:
        return None
    b1, b2 = buf[pos], buf[pos + 1]
    length, start = b2 & 0x7F, pos + 2
    if length == 126:
        if avail < 4:
            return None
        length, start = int.from_bytes(buf[pos + 2:pos + 4], "big"), pos + 4
    elif length == 127:
        if avail < 10:
            return None
        length, start = int.from_bytes(buf[pos + 2:pos + 10], "big"), pos + 10
    mask = None
    if b2 & 0x80:
        if len(buf) < start + 4:
            return None
        mask, start = bytes(buf[start:start + 4]), start + 4
    end = start + length
    if end > len(buf):
        return None
    return b1 & 0xF, start, end, mask


def _unmask(payload: bytearray, mask: bytes) -> bytearray:
    key = (mask * (len(payload) // 4 + 1))[:len(payload)]
    return bytearray((int.from_bytes(payload, "big") ^ int.from_bytes(key, "big"))
                     .to_bytes(len(payload), "big"))


class RemoteIntake:
    """Reads a ``can_remote`` client bus's socket in bulk and parses the WebSocket stream.

    Decodes what ``can_remote.protocol.RemoteProtocolBase.recv`` decodes, into the same
    ``can.Message`` fields: binary type-1 messages, JSON ``message`` events; a JSON
    ``error`` event raises ``RemoteError``; PING is answered with PONG through the
    websocket's ``send_frame`` (which holds its send lock); CLOSE or end of stream raises
    ``WebsocketClosed``. An exception met after some frames of a batch is raised on the
    next call, so the frames before it are not lost. Unlike ``RemoteBus.recv`` (which
    ignores them), the bus's software filters (``bus.set_filters``) are applied.
    """

    name = "remote-buffered"

    def __init__(self, bus: Any) -> None:
        from can_remote import protocol, websocket

        self._bus = bus
        self._proto = bus.remote_protocol
        self._ws = self._proto._ws
        self._sock: socket.socket = self._ws.socket
        self._lib_protocol = protocol
        self._lib_websocket = websocket
        self._buf = bytearray()
        self._pending: BaseException | None = None  # raised by the next drain()
        self._closed: BaseException | None = None  # sticky WebsocketClosed

    def drain(self, timeout: float | None = DEFAULT_TIMEOUT,
              max_frames: int = DEFAULT_MAX_FRAMES) -> list[can.Message]:
        match = _software_matcher(self._bus)
        out: list[can.Message] = []
        self._drain(out, timeout, max_frames, lambda: self._decode(out, max_frames, match))
        return out

    def drain_raw(self, timeout: float | None = DEFAULT_TIMEOUT,
                  max_frames: int = DEFAULT_MAX_FRAMES) -> list[RawFrame]:
        if _software_matcher(self._bus) is not None:  # filters match Messages
            return [raw_of(m) for m in self.drain(timeout, max_frames)]
        out: list[RawFrame] = []
        self._drain(out, timeout, max_frames, lambda: self._decode_raw(out, max_frames))
        return out

    def _drain(self, out: list[Any], timeout: float | None, max_frames: int,
               decode: Callable[[], None]) -> None:
        self._raise_pending()
        deadline = _deadline(timeout)
        decode()
        while len(out) < max_frames and self._pending is None:
            if not out and not _readable(self._sock, deadline):
                break
            got = self._read()
            decode()
            if out and got < _CHUNK:  # a short read: the socket is empty for now
                break
        if not out:
            self._raise_pending()

    def close(self, timeout: float = 2.0) -> None:
        """Close the WebSocket as ``RemoteBus.shutdown`` does (send CLOSE, read until the
        server's CLOSE) but through this intake's buffer, then mark the bus shut down so
        a later ``bus.shutdown()`` is a no-op. Frames still arriving are dropped."""
        if self._bus._is_shutdown:
            return
        if self._closed is None:
            with contextlib.suppress(OSError):
                self._ws.close()
            self._read_until_closed(timeout)
        if self._sock.fileno() != -1:
            self._sock.close()
        can.BusABC.shutdown(self._bus)  # what RemoteBus.shutdown ends with

    def _read_until_closed(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while self._closed is None and time.monotonic() < deadline:
            try:
                self.drain(timeout=_remaining(deadline), max_frames=1 << 30)
            except (self._lib_websocket.WebsocketClosed, OSError):
                return
            except Exception:  # RemoteError, a bad event: keep reading to the CLOSE
                continue

    def _raise_pending(self) -> None:
        exc, self._pending = self._pending, self._closed
        if exc is not None:
            raise exc

    def _read(self) -> int:
        """One non-blocking ``recv`` into the buffer; the number of bytes read."""
        try:
            chunk = self._sock.recv(_CHUNK, socket.MSG_DONTWAIT)
        except BlockingIOError:
            return 0
        except OSError as exc:  # e.g. a reset: raised after the frames already decoded
            self._pending = exc
            return 0
        if not chunk:
            self._closed = self._pending = self._lib_websocket.WebsocketClosed(
                1006, "Socket closed unexpectedly")
            return 0
        self._buf += chunk
        return len(chunk)

    def _decode(self, out: list[can.Message], max_frames: int, match: Matcher | None) -> None:
        pos = 0
        while len(out) < max_frames and self._pending is None:
            after = self._take_frame(pos, out, match)
            if after is None:
                break
            pos = after
        del self._buf[:pos]

    def _take_frame(self, pos: int, out: list[can.Message], match: Matcher | None,
                    ) -> int | None:
        """The WebSocket frame at ``buf[pos]`` through :meth:`_on_frame` (an exception is
        kept for the next drain(), so the frames before it are out): the position after
        it, or ``None`` if the buffer does not hold it whole yet."""
        head = parse_ws_header(self._buf, pos)
        if head is None:
            return None
        opcode, start, end, mask = head
        payload = self._buf[start:end]
        try:
            self._on_frame(opcode, _unmask(payload, mask) if mask else payload, out, match)
        except Exception as exc:
            self._pending = exc
        return end

    def _decode_raw(self, out: list[RawFrame], max_frames: int) -> None:
        """:meth:`_decode` into :data:`RawFrame` tuples. A frame as the server sends it
        (FIN + binary, unmasked, 7-bit length, type 1) is taken apart in place; anything
        else goes through :meth:`_on_frame` and is converted."""
        buf, pos, n = self._buf, 0, len(self._buf)
        unpack = self._lib_protocol.BINARY_MSG_STRUCT.unpack_from
        kind = self._lib_protocol.BINARY_MESSAGE_TYPE
        while len(out) < max_frames and self._pending is None:
            if pos + 3 <= n and buf[pos] == _FIN_BINARY and buf[pos + 1] < 126 \
                    and buf[pos + 2] == kind:
                end = pos + 2 + buf[pos + 1]
                if end > n:
                    break
                if end >= pos + 17:  # type byte + timestamp, id, dlc, flags
                    timestamp, arb_id, _, flags = unpack(buf, pos + 3)
                    out.append((timestamp, arb_id, flags, bytes(buf[pos + 17:end])))
                    pos = end
                    continue
            msgs: list[can.Message] = []
            after = self._take_frame(pos, msgs, None)
            if after is None:
                break
            pos = after
            out.extend(raw_of(m) for m in msgs)
        del buf[:pos]

    def _on_frame(self, opcode: int, payload: bytearray, out: list[can.Message],
                  match: Matcher | None) -> None:
        if opcode == _BINARY:
            msg = self._binary_message(payload)
        elif opcode == _TEXT:
            msg = self._text_event(payload)
        else:
            self._control(opcode, payload)
            return
        if msg is not None and (match is None or match(msg)):
            out.append(msg)

    def _binary_message(self, data: bytearray) -> can.Message | None:
        p = self._lib_protocol
        if data[0] != p.BINARY_MESSAGE_TYPE:
            return None
        timestamp, arb_id, dlc, flags = p.BINARY_MSG_STRUCT.unpack_from(data, 1)
        return can.Message(timestamp=timestamp,
                           arbitration_id=arb_id,
                           dlc=dlc,
                           is_extended_id=bool(flags & p.IS_EXTENDED_ID),
                           is_remote_frame=bool(flags & p.IS_REMOTE_FRAME),
                           is_error_frame=bool(flags & p.IS_ERROR_FRAME),
                           is_fd=bool(flags & p.IS_FD),
                           bitrate_switch=bool(flags & p.IS_BRS),
                           error_state_indicator=bool(flags & p.IS_ESI),
                           data=data[15:])

    def _text_event(self, payload: bytearray) -> can.Message | None:
        p = self._lib_protocol
        try:
            event = json.loads(payload.decode("utf-8"))
            if not isinstance(event, dict):
                raise TypeError("Message is not a dictionary")
            if "type" not in event:
                raise p.NoTypeError("Message must contain a 'type' key")
            if event["type"] == "error":
                raise p.RemoteError(event["payload"])
            if event["type"] == "message":
                return can.Message(**event["payload"])
        except (p.NoTypeError, TypeError, KeyError) as exc:  # as the library: tell the server
            LOGGER.warning("An error occurred: %s", exc)
            self._proto.send_error(exc)
        return None  # other events (bus_response, …) carry no frame

    def _control(self, opcode: int, payload: bytearray) -> None:
        if opcode == _PING:
            self._ws.send_frame(_PONG, payload)
        elif opcode == _CLOSE:
            status = int.from_bytes(payload[:2], "big") if payload else 1000
            reason = payload[2:].decode("utf-8") if payload else ""
            with contextlib.suppress(OSError):  # the peer may be gone already
                self._ws.close(status, reason)
            self._sock.close()
            raise self._closed_error(status, reason)
        # PONG and continuation frames: ignored, as the library does

    def _closed_error(self, status: int, reason: str) -> BaseException:
        exc = self._lib_websocket.WebsocketClosed(status, reason)
        self._closed = exc
        return exc
