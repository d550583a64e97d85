"""A fast reader of python-can-remote's ``remote`` bus: the one place that reaches into it.

Why: python-can-remote's public ``RemoteBus.recv`` pays, per frame, a ``select`` and
three unbuffered ``recv_into`` calls (WebSocket header, length, payload) and builds a
``can.Message``: 12–13 µs of CPU a frame on the project's 2-core VM, against 5–6 µs here,
where one ``recv(65536)`` brings in every WebSocket frame waiting and they are parsed from
a buffer (``seaskin-gateway bench`` prints both, its "reading" line). At 8,000 frames/s
that is ~6 % of a core. The ``remote`` bus is the development and demo transport (the ROV
reads ``seaskin_socketcan``), and the demo machine is the one near saturation.

What it relies on beyond python-can-remote's public API, all checked by
``tests/gateway_tests/test_intake.py::test_remote_adapter_pins_what_it_relies_on``:

* ``bus.remote_protocol._ws``: the library's WebSocket, to answer PING with PONG and to
  close through ``send_frame``/``close`` (they hold its send lock, shared with
  ``bus.send``);
* ``can_remote.protocol``'s ``BINARY_MSG_STRUCT``, ``BINARY_MESSAGE_TYPE`` and flag bits,
  the binary frame layout it decodes;
* ``RemoteBus.shutdown`` returning at once once ``BusABC.shutdown`` has run (this reader
  closes the WebSocket itself, through its buffer, then calls ``BusABC.shutdown``).

Only the versions in :data:`SUPPORTED` are read this way; any other version, and
``wss://`` (an ``ssl.SSLSocket`` buffers decrypted bytes ``select`` cannot see), get
python-can's public ``recv`` (:class:`~.intake.RecvIntake`). ``can_remote`` is a
dev/test package, not installed on the ROV: imported only when a ``remote`` bus is open.

The decoder is the library's (``RemoteProtocolBase.recv``), into the same Message fields:
binary type-1 messages, JSON ``message`` events; a JSON ``error`` event raises
``RemoteError``; CLOSE or end of stream raises ``WebsocketClosed``. An exception met after
some frames of a batch is raised on the next call, so the frames before it are not lost.
Unlike ``RemoteBus.recv`` (which ignores them), the bus's filters (``bus.filters``) apply.
"""

from __future__ import annotations

import contextlib
import json
import logging
import select
import socket
import ssl
import time
from collections.abc import Callable
from importlib import metadata
from typing import Any

import can

from .core.framebatch import RawFrame, raw_of
from .intake import DEFAULT_MAX_FRAMES, DEFAULT_TIMEOUT
from .socketcan_bus import Matcher, id_matcher

LOGGER = logging.getLogger(__name__)

SUPPORTED = ((0, 3), (0, 4))  # python-can-remote versions: >= 0.3, < 0.4


def _version() -> tuple[int, ...] | None:
    try:
        text = metadata.version("python-can-remote")
    except metadata.PackageNotFoundError:
        return None
    return tuple(int(p) for p in text.split(".")[:2] if p.isdigit())


def supports(bus: Any) -> bool:
    """Whether ``bus`` is a python-can-remote bus this reader may read."""
    try:
        from can_remote.client import RemoteBus
    except ImportError:  # python-can-remote is not installed (the ROV)
        return False
    version = _version()
    return (isinstance(bus, RemoteBus) and version is not None
            and SUPPORTED[0] <= version < SUPPORTED[1]
            and not isinstance(bus.socket, ssl.SSLSocket))


def _deadline(timeout: float | None) -> float | None:
    return None if timeout is None else time.monotonic() + max(0.0, timeout)


def _remaining(deadline: float | None) -> float | None:
    return None if deadline is None else max(0.0, deadline - time.monotonic())


def _readable(sock: socket.socket, deadline: float | None) -> bool:
    return bool(select.select([sock], [], [], _remaining(deadline))[0])


def _matcher(bus: Any) -> Callable[[can.Message], bool] | None:
    match: Matcher | None = id_matcher(bus.filters)
    return None if match is None else (lambda m: match(m.arbitration_id, m.is_extended_id))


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
    """Reads a ``can_remote`` client bus's socket in bulk and parses the WebSocket stream
    (see the module)."""

    name = "remote-buffered"

    def __init__(self, bus: Any) -> None:
        from can_remote import protocol, websocket

        self._bus = bus
        self._proto = bus.remote_protocol
        self._ws = self._proto._ws  # pinned: see the module
        self._sock: socket.socket = bus.socket
        self._lib_protocol = protocol
        self._lib_websocket = websocket
        self._buf = bytearray()
        self._pending: BaseException | None = None  # raised by the next drain()
        self._closed: BaseException | None = None  # sticky WebsocketClosed
        self._shut = False

    def drain(self, timeout: float | None = DEFAULT_TIMEOUT,
              max_frames: int = DEFAULT_MAX_FRAMES) -> list[can.Message]:
        match = _matcher(self._bus)
        out: list[can.Message] = []
        self._drain(out, timeout, max_frames, lambda: self._decode(out, max_frames, match))
        return out

    def drain_raw(self, timeout: float | None = DEFAULT_TIMEOUT,
                  max_frames: int = DEFAULT_MAX_FRAMES) -> list[RawFrame]:
        if self._bus.filters:  # filters match Messages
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
        if self._shut:
            return
        self._shut = True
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

    def _decode(self, out: list[can.Message], max_frames: int,
                match: Callable[[can.Message], bool] | None) -> None:
        pos = 0
        while len(out) < max_frames and self._pending is None:
            after = self._take_frame(pos, out, match)
            if after is None:
                break
            pos = after
        del self._buf[:pos]

    def _take_frame(self, pos: int, out: list[can.Message],
                    match: Callable[[can.Message], bool] | None) -> int | None:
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
                  match: Callable[[can.Message], bool] | None) -> None:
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
