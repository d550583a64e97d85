"""The batch intake (seaskin_gateway.intake, .remote_adapter, .socketcan_bus) against real
parts.

* Remote: a real python-can-remote server in its own process (the ``can_remote`` fixture);
  what the intake decodes is compared with what a plain python-can client decodes from
  the same stream. Byte-level cases (frames cut across reads, PING, CLOSE, masks, 16/64-bit
  lengths) feed bytes written by can_remote's own server-side WebSocket/protocol classes
  through an AF_UNIX socketpair, and compare with can_remote's own client-side decoder
  reading the very same bytes.
* SocketCAN (the ``seaskin_socketcan`` python-can interface): this kernel has no CAN/vcan,
  so the bus is given one end of an AF_UNIX datagram socketpair (``sock=``) and real
  ``struct can_frame``/``canfd_frame`` bytes (from python-can's ``build_can_frame`` or
  packed by hand) travel over it; the result is compared with python-can's own
  ``capture_message`` on the same datagram. SO_TIMESTAMPNS works on AF_UNIX sockets, so
  the kernel timestamp path is exercised as well as the no-ancillary fallback. Nothing
  here ran on a CAN interface.
"""

from __future__ import annotations

import json
import os
import random
import socket
import struct
import subprocess
import sys
import threading
import time
import tomllib
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import can
import pytest
from can.interfaces.socketcan import constants as sc
from can.interfaces.socketcan.socketcan import (
    RECEIVED_ANCILLARY_BUFFER_SIZE,
    build_can_frame,
    capture_message,
)
from can_remote import protocol as remote_protocol
from can_remote.protocol import RemoteError, RemoteProtocolBase
from can_remote.websocket import CLOSE, PING, PONG, TEXT, WebSocket, WebsocketClosed
from seaskin_gateway import remote_adapter
from seaskin_gateway.core import framebatch
from seaskin_gateway.core.framebatch import raw_of
from seaskin_gateway.intake import BatchIntake, RecvIntake, open_intake
from seaskin_gateway.remote_adapter import RemoteIntake
from seaskin_gateway.socketcan_bus import (
    INTERFACE,
    SeaskinSocketcanBus,
    decode_message,
    decode_raw,
)

ROOT = Path(__file__).resolve().parents[2]
FIELDS = ("timestamp", "arbitration_id", "is_extended_id", "is_remote_frame",
          "is_error_frame", "is_fd", "bitrate_switch", "error_state_indicator", "dlc",
          "channel", "is_rx")
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def fields(m: can.Message, skip: Sequence[str] = ()) -> tuple[Any, ...]:
    return (*(getattr(m, f) for f in FIELDS if f not in skip), bytes(m.data))


def mixed_stream(n: int, seed: int = 7) -> list[can.Message]:
    """Classic DLC 0..8, standard and extended ids, remote, error and CAN FD frames."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        ext = rng.random() < 0.4
        arb = rng.getrandbits(29 if ext else 11)
        kind = i % 10
        if kind == 7:
            m = can.Message(arbitration_id=arb, is_extended_id=ext, is_remote_frame=True,
                            dlc=rng.randint(0, 8))
        elif kind == 8:
            m = can.Message(arbitration_id=arb, is_extended_id=ext, is_error_frame=True,
                            data=rng.randbytes(8))
        elif kind == 9:
            m = can.Message(arbitration_id=arb, is_extended_id=ext, is_fd=True,
                            bitrate_switch=rng.random() < 0.5,
                            error_state_indicator=rng.random() < 0.3,
                            data=rng.randbytes(rng.choice(FD_LENGTHS)))
        else:
            m = can.Message(arbitration_id=arb, is_extended_id=ext,
                            data=rng.randbytes(rng.randint(0, 8)))
        out.append(m)
    return out


def drain_n(intake: Any, n: int, deadline_s: float = 30.0, max_frames: int = 2048,
            raw: bool = False) -> tuple[list[Any], list[int]]:
    """Drain until n frames (Messages, or RawFrame tuples with ``raw``); the batch sizes
    too. Bounded by a deadline."""
    out: list[Any] = []
    sizes: list[int] = []
    deadline = time.monotonic() + deadline_s
    drain = intake.drain_raw if raw else intake.drain
    while len(out) < n:
        assert time.monotonic() < deadline, f"only {len(out)}/{n} frames before the deadline"
        got = drain(timeout=0.5, max_frames=max_frames)
        assert len(got) <= max_frames
        if got:
            sizes.append(len(got))
        out += got
    return out, sizes


def recv_n(bus: can.BusABC, n: int, deadline_s: float = 30.0) -> list[can.Message]:
    out: list[can.Message] = []
    deadline = time.monotonic() + deadline_s
    while len(out) < n:
        assert time.monotonic() < deadline, f"only {len(out)}/{n} frames before the deadline"
        m = bus.recv(0.5)
        if m is not None:
            out.append(m)
    return out


# ------------------------------------------------------------------------ remote, real


def test_remote_stream_equals_plain_client(can_remote: Any) -> None:
    n = 5000
    sent = mixed_stream(n)
    with can_remote.bus() as tx, can_remote.bus() as plain, can_remote.bus() as rx:
        intake = open_intake(rx)
        assert isinstance(intake, RemoteIntake) and intake.name == "remote-buffered"
        for m in sent:
            tx.send(m)
        reference = recv_n(plain, n)
        got, sizes = drain_n(intake, n, max_frames=512)
        assert intake.drain(timeout=0.0) == []  # nothing extra
        intake.close()
    assert [fields(m) for m in got] == [fields(m) for m in reference]
    # and the stream is what was sent (the virtual bus stamps its own time)
    assert [fields(m, skip=("timestamp", "is_rx")) for m in got] == \
           [fields(m, skip=("timestamp", "is_rx")) for m in sent]
    assert {m.is_fd for m in got} == {True, False}
    assert any(m.is_error_frame for m in got) and any(m.is_remote_frame for m in got)
    assert max(sizes) > 1, "frames came one per drain: no batching happened"


def test_remote_raw_stream_equals_plain_client(can_remote: Any) -> None:
    """drain_raw: the same frames as a plain client's Messages, as (t, id, flags, data)."""
    n = 3000
    sent = mixed_stream(n, seed=17)
    with can_remote.bus() as tx, can_remote.bus() as plain, can_remote.bus() as rx:
        intake = open_intake(rx)
        for m in sent:
            tx.send(m)
        reference = recv_n(plain, n)
        got, sizes = drain_n(intake, n, max_frames=512, raw=True)
        assert intake.drain_raw(timeout=0.0) == []
        intake.close()
    assert got == [raw_of(m) for m in reference]
    assert max(sizes) > 1


def test_remote_close_then_shutdown(can_remote: Any) -> None:
    """intake.close() does the closing handshake through its own buffer; bus.shutdown()
    afterwards is a no-op (python-can's would otherwise read the socket itself)."""
    with can_remote.bus() as tx:
        rx = can_remote.bus()
        intake = open_intake(rx)
        for m in mixed_stream(300):
            tx.send(m)
        drain_n(intake, 1)  # some frames read, more probably buffered or in flight
        t0 = time.monotonic()
        intake.close()
        assert time.monotonic() - t0 < 2.0
        assert rx._is_shutdown
        rx.shutdown()  # no error, no hang
        with pytest.raises(WebsocketClosed):
            intake.drain(timeout=0.0)


def test_remote_idle_times_out(can_remote: Any) -> None:
    with can_remote.bus() as rx:
        intake = open_intake(rx)
        t0 = time.monotonic()
        assert intake.drain(timeout=0.05) == []
        assert time.monotonic() - t0 >= 0.045
        assert intake.drain(timeout=0.0) == []
        intake.close()


def test_remote_set_filters_applied(can_remote: Any) -> None:
    """Filters given at construction go to the server (in the bus request); filters set
    later with set_filters() only live in the client, where RemoteBus.recv ignores them.
    The intake applies them, as BusABC.recv would."""
    sent = mixed_stream(400)
    flt = [{"can_id": 0x100, "can_mask": 0x100, "extended": False}]
    end_mark = can.Message(arbitration_id=0x1FF, is_extended_id=False)  # matches
    with can_remote.bus() as tx, can_remote.bus() as plain, can_remote.bus() as rx:
        plain.set_filters(flt)
        rx.set_filters(flt)
        intake = open_intake(rx)
        for m in [*sent, end_mark]:
            tx.send(m)
        want = [m for m in sent if not m.is_extended_id and m.arbitration_id & 0x100]
        got, _ = drain_n(intake, len(want) + 1)
        assert len(recv_n(plain, len(sent) + 1)) == len(sent) + 1  # the library's quirk
        intake.close()
    assert [fields(m, skip=("timestamp", "is_rx")) for m in got] == \
           [fields(m, skip=("timestamp", "is_rx")) for m in [*want, end_mark]]


# ------------------------------------------------------------- remote, byte level


class SocketpairRemoteBus(can.BusABC):
    """What RemoteIntake reads off can_remote's RemoteBus (``remote_protocol._ws``,
    ``socket``, the filters, the shut-down flag), over one end of a socketpair instead of
    a TCP connection whose server would never send a PING or a masked frame."""

    def __init__(self, sock: socket.socket, **kwargs: Any) -> None:
        ws = WebSocket(None, "can.binary+json.v1", sock=sock)
        ws.mask = True  # a client masks what it sends
        self.remote_protocol = RemoteProtocolBase(ws)
        self.socket = sock
        super().__init__(channel="socketpair", **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.remote_protocol.send_msg(msg)


class Wire:
    """A client intake and can_remote's server-side WebSocket on the other end."""

    def __init__(self, **bus_kwargs: Any) -> None:
        self.client_sock, self.server_sock = socket.socketpair(socket.AF_UNIX,
                                                               socket.SOCK_STREAM)
        self.bus = SocketpairRemoteBus(self.client_sock, **bus_kwargs)
        self.intake = RemoteIntake(self.bus)
        self.ws = WebSocket(None, "can.binary+json.v1", sock=self.server_sock)  # unmasked
        self.server = RemoteProtocolBase(self.ws)

    def close(self) -> None:
        self.bus.shutdown()
        for s in (self.client_sock, self.server_sock):
            s.close()


@pytest.fixture
def wire() -> Iterator[Wire]:
    w = Wire()
    yield w
    w.close()


def encode(*writes: Callable[[RemoteProtocolBase], object], masked: bool = False,
           protocol: str = "can.binary+json.v1") -> list[bytes]:
    """The exact bytes can_remote's server-side classes write, one item per write."""
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    with a, b:
        ws = WebSocket(None, protocol, sock=a)
        ws.mask = masked
        proto = RemoteProtocolBase(ws)
        out = []
        for write in writes:
            write(proto)
            out.append(recv_all(b))
        return out


def recv_all(sock: socket.socket) -> bytes:
    chunks = []
    while True:
        try:
            chunks.append(sock.recv(1 << 20, socket.MSG_DONTWAIT))
        except BlockingIOError:
            return b"".join(chunks)


def library_decode(blob: bytes) -> list[Any]:
    """What can_remote's own client decoder makes of ``blob`` (events and Messages)."""
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    with a, b:
        ws = WebSocket(None, "can.binary+json.v1", sock=b)
        ws.mask = True
        proto = RemoteProtocolBase(ws)
        feeder = threading.Thread(target=a.sendall, args=(blob,))  # may exceed the buffer
        feeder.start()
        out = []
        while (event := proto.recv(0.2)) is not None:
            out.append(event)
        feeder.join()
        return [e for e in out if isinstance(e, can.Message)]


def msg_writer(m: can.Message) -> Callable[[RemoteProtocolBase], object]:
    return lambda p: p.send_msg(m)


def drain_cut(blob: bytes, cut: int, n: int, raw: bool = False) -> tuple[list[Any], list[Any]]:
    """``blob[:cut]`` sent, what is whole drained at once; the rest sent, drained until
    ``n`` frames in all (Messages, or RawFrame tuples with ``raw``)."""
    w = Wire()
    try:
        w.server_sock.sendall(blob[:cut])
        first = (w.intake.drain_raw if raw else w.intake.drain)(timeout=0.0)
        w.server_sock.sendall(blob[cut:])
        second, _ = drain_n(w.intake, n - len(first), deadline_s=5, raw=raw)
    finally:
        w.close()
    return first, second


def test_remote_frames_cut_at_every_byte() -> None:
    """7-bit and 16-bit lengths, binary and JSON, a classic and an FD frame: split the
    stream at every byte; the frames completed before the cut come out of the first
    drain, the rest out of the second, all equal to the library's decode."""
    fd = can.Message(arbitration_id=0x1ABCDE, is_extended_id=True, is_fd=True,
                     bitrate_switch=True, data=bytes(range(64)))
    json_msg = {"timestamp": 12.5, "arbitration_id": 0x123, "is_extended_id": False,
                "is_remote_frame": False, "is_error_frame": False, "dlc": 8,
                "data": list(range(8))}
    parts = encode(msg_writer(can.Message(arbitration_id=0x7FF, is_extended_id=False,
                                          data=b"\x01\x02\x03", timestamp=1.25)),
                   lambda p: p.send("message", json_msg),
                   msg_writer(fd),
                   lambda p: p.send("bus_response", {"channel_info": "y" * 200}),
                   msg_writer(can.Message(arbitration_id=5, is_remote_frame=True, dlc=3,
                                          is_extended_id=False)))
    assert parts[1][1] & 0x7F == 126 and parts[3][1] & 0x7F == 126  # 16-bit lengths
    blob = b"".join(parts)
    reference = library_decode(blob)
    assert len(reference) == 4
    ends = [sum(map(len, parts[:i + 1])) for i in range(len(parts))]
    message_parts = [0, 1, 2, 4]  # parts that carry a frame
    for cut in range(1, len(blob)):
        first, second = drain_cut(blob, cut, len(reference))
        done = sum(1 for p in message_parts if ends[p] <= cut)
        assert len(first) == done, cut
        assert [fields(m) for m in first + second] == [fields(m) for m in reference], cut


def test_remote_raw_frames_cut_at_every_byte() -> None:
    """drain_raw over a stream of server frames (the in-place path) with a JSON event,
    a 16-bit length and a remote frame among them (the converted path), cut anywhere."""
    stream = [can.Message(arbitration_id=0x100 + i, is_extended_id=False, timestamp=i / 8,
                          data=bytes(range(i % 9))) for i in range(6)]
    json_msg = {"timestamp": 12.5, "arbitration_id": 0x123, "is_extended_id": False,
                "is_remote_frame": False, "is_error_frame": False, "dlc": 8,
                "data": list(range(8))}
    fd = can.Message(arbitration_id=0x1ABCDE, is_extended_id=True, is_fd=True,
                     bitrate_switch=True, data=bytes(range(64)))
    parts = encode(*(msg_writer(m) for m in stream[:3]), lambda p: p.send("message", json_msg),
                   msg_writer(fd), *(msg_writer(m) for m in stream[3:]),
                   msg_writer(can.Message(arbitration_id=5, is_remote_frame=True, dlc=3,
                                          is_extended_id=False)))
    blob = b"".join(parts)
    reference = [raw_of(m) for m in library_decode(blob)]
    assert len(reference) == 9
    for cut in range(1, len(blob)):
        first, second = drain_cut(blob, cut, len(reference), raw=True)
        assert first + second == reference, cut


def test_remote_raw_with_filters_and_masks(wire: Wire) -> None:
    """Masked frames and a 64-bit length take the general path; software filters, which
    match Messages, still apply."""
    stream = mixed_stream(40, seed=3)
    big_event = lambda p: p.send("noise", "z" * 70000)  # noqa: E731
    blob = b"".join(encode(*(msg_writer(m) for m in stream[:20]), big_event,
                           *(msg_writer(m) for m in stream[20:]), masked=True))
    reference = library_decode(blob)
    feeder = threading.Thread(target=wire.server_sock.sendall, args=(blob,))
    feeder.start()
    got, _ = drain_n(wire.intake, 40, deadline_s=10, raw=True)
    feeder.join()
    assert got == [raw_of(m) for m in reference]
    flt = [{"can_id": 0x100, "can_mask": 0x100, "extended": False}]
    w = Wire(can_filters=flt)
    try:
        w.server_sock.sendall(b"".join(encode(*(msg_writer(m) for m in stream))))
        want = [raw_of(m) for m in reference
                if not m.is_extended_id and m.arbitration_id & 0x100]
        assert want and len(want) < 40
        got, _ = drain_n(w.intake, len(want), deadline_s=5, raw=True)
        assert got == want
    finally:
        w.close()


def test_remote_64bit_length_and_masked_frames(wire: Wire) -> None:
    big_event = lambda p: p.send("noise", "z" * 70000)  # noqa: E731 - ignored, > 65535 bytes
    stream = mixed_stream(40, seed=3)
    parts = encode(*(msg_writer(m) for m in stream[:20]), big_event,
                   *(msg_writer(m) for m in stream[20:]), masked=True)
    blob = b"".join(parts)
    assert blob[len(b"".join(parts[:20])) + 1] & 0x7F == 127  # 64-bit length, masked
    reference = library_decode(blob)
    assert len(reference) == 40
    feeder = threading.Thread(target=wire.server_sock.sendall, args=(blob,))
    feeder.start()
    got, _ = drain_n(wire.intake, 40, deadline_s=10)
    feeder.join()
    assert [fields(m) for m in got] == [fields(m) for m in reference]


def test_remote_many_frames_in_one_read(wire: Wire) -> None:
    stream = mixed_stream(1500, seed=11)
    blob = b"".join(encode(*(msg_writer(m) for m in stream)))
    assert len(blob) < 65536
    reference = library_decode(blob)
    wire.server_sock.sendall(blob)
    got = wire.intake.drain(timeout=1.0, max_frames=2048)
    assert [fields(m) for m in got] == [fields(m) for m in reference]
    # the max_frames cap: the rest stays buffered, in order
    wire.server_sock.sendall(blob)
    sizes = [len(b) for b in (wire.intake.drain(0.0, 400) for _ in range(4))]
    assert sizes == [400, 400, 400, 300]
    assert wire.intake.drain(timeout=0.0) == []


def test_remote_json_protocol_messages(wire: Wire) -> None:
    """A server that negotiated ``can.json.v1`` sends frames as JSON events."""
    stream = [m for m in mixed_stream(60, seed=5) if not m.is_fd]
    blob = b"".join(encode(*(msg_writer(m) for m in stream), protocol="can.json.v1"))
    assert blob[0] & 0xF == TEXT
    reference = library_decode(blob)
    wire.server_sock.sendall(blob)
    got, _ = drain_n(wire.intake, len(stream), deadline_s=5)
    assert [fields(m) for m in got] == [fields(m) for m in reference]


def test_remote_ping_is_answered(wire: Wire) -> None:
    wire.ws.send_frame(PING, b"seaskin")
    m = can.Message(arbitration_id=0x42, data=b"\x07", is_extended_id=False)
    wire.server.send_msg(m)
    got = wire.intake.drain(timeout=1.0)
    assert [fields(x, skip=("is_rx",)) for x in got] == [fields(m, skip=("is_rx",))]
    raw = recv_all(wire.server_sock)
    assert raw[0] == 0x80 | PONG and raw[1] & 0x80, "a masked PONG, as a client sends"
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    with a, b:  # decoded by the library's own frame reader
        a.sendall(raw)
        assert WebSocket(None, "x", sock=b).read_frame() == (PONG, bytearray(b"seaskin"))


def test_remote_ping_alone_does_not_end_the_wait(wire: Wire) -> None:
    """A PING (no frame) mid-wait: drain keeps waiting for a frame until its timeout."""
    wire.ws.send_frame(PING, b"")
    t0 = time.monotonic()
    assert wire.intake.drain(timeout=0.05) == []
    assert time.monotonic() - t0 >= 0.045
    assert recv_all(wire.server_sock)[0] == 0x80 | PONG


def test_remote_close_raises_after_earlier_frames(wire: Wire) -> None:
    m = can.Message(arbitration_id=0x10, data=b"ok", is_extended_id=False)
    wire.server.send_msg(m)
    wire.ws.close(1001, "going away")
    assert [x.arbitration_id for x in wire.intake.drain(timeout=1.0)] == [0x10]
    with pytest.raises(WebsocketClosed) as exc:
        wire.intake.drain(timeout=1.0)
    assert (exc.value.code, exc.value.reason) == (1001, "going away")
    with pytest.raises(WebsocketClosed):  # and it stays closed
        wire.intake.drain(timeout=0.0)
    # the client answered with a CLOSE, as the library does
    opcode, data = wire.ws.read_frame()
    assert opcode == CLOSE and struct.unpack_from(">H", data)[0] == 1001


def test_remote_socket_eof_raises_1006(wire: Wire) -> None:
    wire.server_sock.close()
    with pytest.raises(WebsocketClosed) as exc:
        wire.intake.drain(timeout=1.0)
    assert exc.value.code == 1006


def test_remote_error_event_raises_between_frames(wire: Wire) -> None:
    a = can.Message(arbitration_id=1, is_extended_id=False)
    b = can.Message(arbitration_id=2, is_extended_id=False)
    wire.server.send_msg(a)
    wire.server.send_error("bus off")
    wire.server.send_msg(b)
    assert [m.arbitration_id for m in wire.intake.drain(timeout=1.0)] == [1]
    with pytest.raises(RemoteError, match="bus off"):
        wire.intake.drain(timeout=1.0)
    assert [m.arbitration_id for m in wire.intake.drain(timeout=1.0)] == [2]


def test_remote_bad_event_is_reported_back(wire: Wire) -> None:
    """As the library: an event without a 'type' is answered with an error event."""
    wire.ws.send(json.dumps({"payload": 1}))
    assert wire.intake.drain(timeout=0.05) == []
    reply = json.loads(wire.ws.read())
    assert reply["type"] == "error" and "type" in reply["payload"]


# ------------------------------------------------------------------------ socketcan


def can_pair(timestamps: bool = True) -> tuple[socket.socket, socket.socket]:
    """(writer, reader): AF_UNIX datagrams; the reader stamps them as a CAN_RAW socket
    does (SO_TIMESTAMPNS, the option the bus sets on the sockets it opens)."""
    w, r = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    if timestamps:
        r.setsockopt(socket.SOL_SOCKET, sc.SO_TIMESTAMPNS, 1)
    return w, r


def raw_classic(can_id: int, length: int, data: bytes, len8_dlc: int = 0) -> bytes:
    """``struct can_frame`` packed by hand (16 bytes)."""
    return struct.pack("=IBBBB8s", can_id, length, 0, 0, len8_dlc, data)


def raw_fd(can_id: int, length: int, flags: int, data: bytes) -> bytes:
    """``struct canfd_frame`` packed by hand (72 bytes)."""
    return struct.pack("=IBBBB64s", can_id, length, flags, 0, 0, data)


def frame_cases() -> list[bytes]:
    eff, rtr, err = sc.CAN_EFF_FLAG, sc.CAN_RTR_FLAG, sc.CAN_ERR_FLAG
    built = [build_can_frame(m) for m in mixed_stream(60, seed=13)]
    by_hand = [
        raw_classic(0x123, 3, b"abc"),
        raw_classic(eff | 0x1ABCDEF0, 8, bytes(range(8))),
        raw_classic(rtr | 0x55, 4, b""),
        raw_classic(eff | rtr | 0x1FFFFFFF, 0, b""),
        raw_classic(err | 0x004, 8, b"\x00\x10\x00\x00\x00\x00\x00\x00"),
        raw_classic(0x7FF, 8, bytes(8), len8_dlc=13),  # DLC 13 with 8 data bytes
        raw_fd(0x100, 64, sc.CANFD_BRS | sc.CANFD_FDF, bytes(range(64))),
        raw_fd(eff | 0x0ABCDE, 12, sc.CANFD_ESI | sc.CANFD_FDF, bytes(range(12))),
        raw_fd(0x200, 13, sc.CANFD_FDF, bytes(range(13))),  # not a valid length: rounds up
        raw_fd(0x300, 0, 0, b""),
    ]
    return built + by_hand


FLT = [{"can_id": 0x100, "can_mask": 0x100, "extended": False}]


def passes(m: can.Message) -> bool:
    return not m.is_extended_id and bool(m.arbitration_id & 0x100)


@pytest.fixture
def pair() -> Iterator[tuple[socket.socket, socket.socket]]:
    w, r = can_pair()
    yield w, r
    w.close()
    r.close()


@pytest.mark.parametrize("channel", ["vcan0", ""])
def test_socketcan_decode_equals_capture_message(channel: str) -> None:
    """Same datagram, same kernel timestamp: peeked for our decoder, then consumed by
    python-can's capture_message; every field equal (an unbound bus, channel "", names
    the interface the frame came from, as python-can's does)."""
    w, r = can_pair()
    with w, r:
        bus = SeaskinSocketcanBus(channel, sock=r)
        for frame in frame_cases():
            w.send(frame)
            peeked = r.recvmsg(sc.CANFD_MTU, RECEIVED_ANCILLARY_BUFFER_SIZE, socket.MSG_PEEK)
            assert len(peeked[1]) == 1  # the SO_TIMESTAMPNS datum
            ours = decode_message(*peeked[:3], bus._channel_of(peeked[3]))
            theirs = capture_message(r, get_channel=not channel)
            assert theirs is not None
            if channel:
                theirs.channel = channel  # what python-can's bound bus sets
            assert fields(ours) == fields(theirs), frame.hex()
            assert decode_raw(peeked[0], peeked[1]) == raw_of(ours), frame.hex()


def test_socketcan_batch_takes_everything_in_one_call(pair: tuple[socket.socket, ...]) -> None:
    w, r = pair
    frames = frame_cases()
    w2, r2 = can_pair()
    with w2, r2:
        t0 = time.time()
        for f in frames:
            w.send(f)
            w2.send(f)
        t1 = time.time()
        bus = SeaskinSocketcanBus("vcan0", sock=r)
        got = bus.recv_batch(timeout=1.0)
        reference = [capture_message(r2) for _ in frames]
        assert bus.recv_batch(timeout=0.0) == []
    for m in reference:
        assert m is not None
        m.channel = "vcan0"
    assert [fields(m, skip=("timestamp",)) for m in got] == \
           [fields(m, skip=("timestamp",)) for m in reference if m is not None]
    stamps = [m.timestamp for m in got]  # the kernel's, at send
    assert stamps == sorted(stamps) and t0 - 0.001 <= stamps[0] and stamps[-1] <= t1 + 0.001
    assert {m.is_fd for m in got} == {True, False}


@pytest.mark.parametrize("filters", [None, FLT], ids=["all", "filtered"])
def test_socketcan_raw_batch_recv_and_iteration_agree(filters: Any) -> None:
    """recv_raw_batch, recv_batch and python-can's own recv take the same frames, with
    the filters applied (here in software: the socket is not a CAN socket)."""
    frames = frame_cases()
    got: dict[str, list[Any]] = {}
    for how in ("raw", "batch", "recv"):
        w, r = can_pair()
        with w, r:
            bus = SeaskinSocketcanBus("vcan0", can_filters=filters, sock=r)
            for f in frames:
                w.send(f)
            if how == "raw":
                got[how] = [x[1:] for x in bus.recv_raw_batch(timeout=1.0)]
            elif how == "batch":
                got[how] = [raw_of(m)[1:] for m in bus.recv_batch(timeout=1.0)]
            else:
                out = []
                while (m := bus.recv(timeout=0.05)) is not None:
                    out.append(raw_of(m)[1:])
                got[how] = out
    assert got["raw"] == got["batch"] == got["recv"]
    want = [m for m in (decode_message(f, [], 0, "vcan0") for f in frames)
            if filters is None or passes(m)]
    assert got["raw"] == [raw_of(m)[1:] for m in want] and want


def test_socketcan_without_ancillary_uses_wall_clock() -> None:
    w, r = can_pair(timestamps=False)
    with w, r:
        t0 = time.time()
        w.send(raw_classic(0x1, 1, b"\x01"))
        got = SeaskinSocketcanBus("vcan0", sock=r).recv_batch(timeout=1.0)
        t1 = time.time()
    assert len(got) == 1 and t0 <= got[0].timestamp <= t1


def test_socketcan_max_frames_and_timeout(pair: tuple[socket.socket, ...]) -> None:
    w, r = pair
    bus = SeaskinSocketcanBus("", sock=r)
    for i in range(10):
        w.send(raw_classic(i, 1, bytes([i])))
    sizes = [len(bus.recv_raw_batch(0.0, 4)) for _ in range(3)]
    assert sizes == [4, 4, 2]
    t0 = time.monotonic()
    assert bus.recv_batch(timeout=0.05) == []
    assert time.monotonic() - t0 >= 0.045


def test_socketcan_send_writes_a_can_frame(pair: tuple[socket.socket, ...]) -> None:
    w, r = pair
    bus = SeaskinSocketcanBus("vcan0", sock=w)
    m = can.Message(arbitration_id=0x1ABCDE, is_extended_id=True, data=b"\x01\x02")
    bus.send(m, timeout=1.0)
    assert r.recv(sc.CANFD_MTU) == build_can_frame(m)
    assert bus.fileno() == w.fileno()
    bus.shutdown()
    assert w.fileno() == -1


def test_socketcan_interface_is_found_through_the_entry_point(tmp_path: Path) -> None:
    """python-can finds the interface through the ``can.interface`` entry point that
    pyproject.toml declares (installed here as a dist-info of its own, in a fresh
    process): ``can.Bus(interface="seaskin_socketcan", …)`` reads a socket it is given,
    and on this kernel, which has no CAN, opening ``can0`` fails with python-can's
    error (nothing here pretends to have opened can0)."""
    with open(ROOT / "pyproject.toml", "rb") as f:
        points = tomllib.load(f)["project"]["entry-points"]["can.interface"]
    assert points == {INTERFACE: "seaskin_gateway.socketcan_bus:SeaskinSocketcanBus"}
    dist = tmp_path / "seaskin_iface_probe-0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: seaskin-iface-probe\n"
                                   "Version: 0\n")
    (dist / "entry_points.txt").write_text(
        "[can.interface]\n" + "".join(f"{k} = {v}\n" for k, v in points.items()))
    probe = f"""
import socket, can
w, r = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
with can.Bus(interface={INTERFACE!r}, channel="vcan0", sock=r) as bus:
    w.send({build_can_frame(can.Message(arbitration_id=0x321, data=b"hi",
                                        is_extended_id=False))!r})
    m = bus.recv(1.0)
    print(type(bus).__name__, hex(m.arbitration_id), bytes(m.data))
try:
    can.Bus(interface={INTERFACE!r}, channel="can0")
except can.CanInterfaceNotImplementedError as exc:
    print("can0:", exc)
"""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                         text=True, timeout=60, check=True).stdout.splitlines()
    assert out[0] == "SeaskinSocketcanBus 0x321 b'hi'"
    assert out[1].startswith("can0: cannot open a CAN_RAW socket")


# ------------------------------------------------------------------------ selection


def test_open_intake_picks_by_bus(can_remote: Any) -> None:
    with can_remote.bus() as rb:
        assert open_intake(rb).name == "remote-buffered"
        assert isinstance(open_intake(rb, kind="recv"), RecvIntake)
        unknown: Any = "fast"  # a config typo
        with pytest.raises(ValueError):
            open_intake(rb, kind=unknown)
    with can.Bus(interface="virtual", channel="intake-sel") as vb:
        assert open_intake(vb).name == "recv"
    w, r = can_pair()
    with w, r:
        intake = open_intake(SeaskinSocketcanBus("vcan0", sock=r))
        assert isinstance(intake, BatchIntake)
        w.send(raw_classic(0x321, 2, b"hi"))
        assert [m.arbitration_id for m in intake.drain(timeout=1.0)] == [0x321]


def test_open_intake_without_can_remote(monkeypatch: pytest.MonkeyPatch) -> None:
    """On the ROV python-can-remote is absent: open_intake must still work."""
    for name in [n for n in sys.modules if n == "can_remote" or n.startswith("can_remote.")]:
        monkeypatch.setitem(sys.modules, name, None)  # makes `import can_remote…` fail
    with can.Bus(interface="virtual", channel="intake-noremote") as tx, \
            can.Bus(interface="virtual", channel="intake-noremote") as rx:
        intake = open_intake(rx)
        assert intake.name == "recv"
        for i in range(5):
            tx.send(can.Message(arbitration_id=i, is_extended_id=False))
        assert [m.arbitration_id for m in intake.drain(timeout=1.0)] == list(range(5))
        assert intake.drain(timeout=0.0) == []


def test_remote_adapter_pins_what_it_relies_on(can_remote: Any,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """Fails when python-can-remote changes what remote_adapter reads beyond its public
    API (its docstring lists it): the version, the WebSocket behind the protocol, the
    binary layout and flag bits, and a shutdown that returns once BusABC's has run."""
    version = remote_adapter._version()
    assert version is not None and remote_adapter.SUPPORTED[0] <= version \
        < remote_adapter.SUPPORTED[1], version
    assert remote_protocol.BINARY_MSG_STRUCT.format == ">dIBB"
    assert remote_protocol.BINARY_MESSAGE_TYPE == 1
    assert (remote_protocol.IS_EXTENDED_ID, remote_protocol.IS_REMOTE_FRAME,
            remote_protocol.IS_ERROR_FRAME, remote_protocol.IS_FD, remote_protocol.IS_BRS,
            remote_protocol.IS_ESI) == (framebatch.RAW_EXTENDED, framebatch.RAW_REMOTE,
                                        framebatch.RAW_ERROR, framebatch.RAW_FD,
                                        framebatch.RAW_BRS, framebatch.RAW_ESI)
    rb = can_remote.bus()
    ws = rb.remote_protocol._ws
    assert ws.socket is rb.socket and callable(ws.send_frame) and callable(ws.close)
    intake = open_intake(rb)
    assert isinstance(intake, RemoteIntake)
    t0 = time.monotonic()
    intake.close()  # the closing handshake, then BusABC.shutdown
    rb.shutdown()  # returns at once: it would otherwise read the closed socket
    assert time.monotonic() - t0 < 2.0
    # any other version: python-can's public recv
    monkeypatch.setattr(remote_adapter, "_version", lambda: (0, 4))
    with can_remote.bus() as rb2:
        assert isinstance(open_intake(rb2), RecvIntake)
