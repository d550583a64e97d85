"""``seaskin_socketcan``: a python-can interface for Linux SocketCAN that reads in batches.

python-can's own ``socketcan`` bus pays a ``select`` and a ``recvmsg`` per frame, and a
``can.Message`` each. This bus reads the same ``CAN_RAW`` socket, with the same kernel
timestamps (``SO_TIMESTAMPNS``) and frame decoding (python-can's ``dissect_can_frame``),
but also offers one wait for many frames:

* :meth:`SeaskinSocketcanBus.recv_batch`: one ``select``, then ``recvmsg(MSG_DONTWAIT)``
  until the socket would block, as ``can.Message`` objects;
* :meth:`SeaskinSocketcanBus.recv_raw_batch`: the same as ``(t, id, flags, data)`` tuples
  (:data:`~.core.framebatch.RawFrame`), no Message built (the gateway's live loop).

It is an ordinary python-can bus otherwise (``recv``, iteration, ``send``, filters,
``fileno``, ``shutdown``), registered through python-can's ``can.interface`` entry point
(``pyproject.toml``), so any python-can program can open it::

    bus = can.Bus(interface="seaskin_socketcan", channel="can0")

Filters go into the kernel (``CAN_RAW_FILTER``); where the socket refuses them they are
matched here, for ``recv`` and the batch calls alike. ``sock=`` takes an already open
datagram socket instead of opening ``channel`` (tests on machines without CAN: any socket
carrying ``struct can_frame`` datagrams). A frame without a kernel timestamp (a socket
without ``SO_TIMESTAMPNS``) is stamped with ``time.time()`` when it is read.
"""

from __future__ import annotations

import select
import socket
import time
from collections.abc import Callable, Sequence
from typing import Any

import can
from can.interfaces.socketcan import constants as sc
from can.interfaces.socketcan.socketcan import (
    RECEIVED_ANCILLARY_BUFFER_SIZE,
    RECEIVED_TIMESTAMP_STRUCT,
    build_can_frame,
    dissect_can_frame,
)
from can.interfaces.socketcan.utils import pack_filters

from .core.framebatch import (
    RAW_BRS,
    RAW_ERROR,
    RAW_ESI,
    RAW_EXTENDED,
    RAW_FD,
    RAW_REMOTE,
    RawFrame,
)

INTERFACE = "seaskin_socketcan"
Matcher = Callable[[int, bool], bool]  # (arbitration id, extended) → passes


def id_matcher(filters: Sequence[Any] | None) -> Matcher | None:
    """python-can's filter rule (``id & mask == can_id & mask``, and ``extended`` when
    given) over (arbitration id, extended); ``None`` when everything passes."""
    if not filters:
        return None
    rules = [(f["can_id"] & f["can_mask"], f["can_mask"], f.get("extended")) for f in filters]

    def match(arb_id: int, extended: bool) -> bool:
        return any(arb_id & mask == want and (ext is None or ext == extended)
                   for want, mask, ext in rules)

    return match


def _timestamp(ancdata: list[tuple[int, int, bytes]]) -> float:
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


def decode_message(frame: bytes, ancdata: list[tuple[int, int, bytes]], msg_flags: int,
                   channel: Any) -> can.Message:
    """One ``recvmsg`` result → ``can.Message``, the fields python-can's socketcan bus
    gives it (``channel``: the bus's, or the interface the frame came in on)."""
    can_id, can_dlc, flags, data = dissect_can_frame(frame)
    extended = bool(can_id & sc.CAN_EFF_FLAG)
    return can.Message(
        timestamp=_timestamp(ancdata),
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


def decode_raw(frame: bytes, ancdata: list[tuple[int, int, bytes]]) -> RawFrame:
    """:func:`decode_message` as a :data:`RawFrame` (no Message, no channel)."""
    can_id, _, flags, data = dissect_can_frame(frame)
    extended = can_id & sc.CAN_EFF_FLAG
    bits = ((RAW_EXTENDED if extended else 0) | (RAW_REMOTE if can_id & sc.CAN_RTR_FLAG else 0)
            | (RAW_ERROR if can_id & sc.CAN_ERR_FLAG else 0)
            | (RAW_FD if len(frame) == sc.CANFD_MTU else 0)
            | (RAW_BRS if flags & sc.CANFD_BRS else 0) | (RAW_ESI if flags & sc.CANFD_ESI else 0))
    return (_timestamp(ancdata), can_id & (0x1FFFFFFF if extended else 0x000007FF),
            bits, b"" if bits & RAW_REMOTE else bytes(data))  # as a Message: no remote data


def _open_can_raw(channel: str, receive_own_messages: bool, local_loopback: bool,
                  fd: bool) -> socket.socket:
    try:
        sock = socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except (OSError, AttributeError) as exc:  # no CAN in this kernel, or not Linux
        raise can.CanInterfaceNotImplementedError(
            f"cannot open a CAN_RAW socket: {exc}") from exc
    try:
        sock.setsockopt(sc.SOL_CAN_RAW, sc.CAN_RAW_LOOPBACK, int(local_loopback))
        sock.setsockopt(sc.SOL_CAN_RAW, sc.CAN_RAW_RECV_OWN_MSGS, int(receive_own_messages))
        if fd:
            sock.setsockopt(sc.SOL_CAN_RAW, sc.CAN_RAW_FD_FRAMES, 1)
        sock.setsockopt(socket.SOL_SOCKET, sc.SO_TIMESTAMPNS, 1)
        sock.bind((channel,))
    except OSError as exc:
        sock.close()
        raise can.CanInitializationError(f"cannot open {channel!r}: {exc}") from exc
    return sock


class SeaskinSocketcanBus(can.BusABC):
    """A SocketCAN ``CAN_RAW`` bus with batch receive (see the module)."""

    def __init__(self, channel: str = "", can_filters: Any = None, *,
                 receive_own_messages: bool = False, local_loopback: bool = True,
                 fd: bool = True, sock: socket.socket | None = None, **kwargs: Any) -> None:
        self.socket = sock if sock is not None else _open_can_raw(
            channel, receive_own_messages, local_loopback, fd)
        self.channel = channel
        self.channel_info = f"seaskin socketcan channel '{channel}'"
        self._fd = fd
        self._match: Matcher | None = None  # software filters, where the kernel refused
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    @property
    def protocol(self) -> can.CanProtocol:
        return can.CanProtocol.CAN_FD if self._fd else can.CanProtocol.CAN_20

    def fileno(self) -> int:
        return self.socket.fileno()

    # -- filters: python-can calls this hook from set_filters -------------------------
    def _apply_filters(self, filters: Any) -> None:
        try:
            self.socket.setsockopt(sc.SOL_CAN_RAW, sc.CAN_RAW_FILTER, pack_filters(filters))
            self._match = None
        except OSError:  # not a CAN socket, or the kernel refuses: match here
            self._match = id_matcher(filters)

    # -- receive ------------------------------------------------------------------------
    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        """One frame (python-can's ``recv`` loops while time is left); ``True``: it has
        been filtered already."""
        if not self._wait(timeout):
            return None, True
        got = self._recvmsg()
        if got is None:
            return None, True
        msg = decode_message(*got[:3], self._channel_of(got[3]))
        match = self._match
        return (msg if match is None or match(msg.arbitration_id, msg.is_extended_id)
                else None), True

    def recv_batch(self, timeout: float | None = None,
                   max_frames: int = 2048) -> list[can.Message]:
        """Wait up to ``timeout`` s (``None``: forever) for a frame, then return every
        frame readable now (at most ``max_frames``, filtered), oldest first; ``[]`` when
        none came (or every one read was filtered out)."""
        out: list[can.Message] = []
        if self._wait(timeout):
            match = self._match
            for _ in range(max_frames):  # filtered-out frames use the budget too
                got = self._recvmsg()
                if got is None:
                    break
                msg = decode_message(*got[:3], self._channel_of(got[3]))
                if match is None or match(msg.arbitration_id, msg.is_extended_id):
                    out.append(msg)
        return out

    def recv_raw_batch(self, timeout: float | None = None,
                       max_frames: int = 2048) -> list[RawFrame]:
        """:meth:`recv_batch` as :data:`RawFrame` tuples, without a Message per frame."""
        out: list[RawFrame] = []
        if self._wait(timeout):
            match = self._match
            for _ in range(max_frames):
                got = self._recvmsg()
                if got is None:
                    break
                raw = decode_raw(got[0], got[1])
                if match is None or match(raw[1], bool(raw[2] & RAW_EXTENDED)):
                    out.append(raw)
        return out

    def _channel_of(self, addr: Any) -> Any:
        if self.channel:
            return self.channel
        return addr[0] if isinstance(addr, tuple) else addr  # bound to every interface

    def _wait(self, timeout: float | None) -> bool:
        try:
            return bool(select.select([self.socket], [], [], timeout)[0])
        except OSError as error:  # e.g. the interface went down
            raise can.CanOperationError(
                f"Failed to receive: {error.strerror}", error.errno) from error

    def _recvmsg(self) -> tuple[bytes, list[tuple[int, int, bytes]], int, Any] | None:
        try:
            return self.socket.recvmsg(sc.CANFD_MTU, RECEIVED_ANCILLARY_BUFFER_SIZE,
                                       socket.MSG_DONTWAIT)
        except BlockingIOError:
            return None
        except OSError as error:
            raise can.CanOperationError(
                f"Error receiving: {error.strerror}", error.errno) from error

    # -- send, shutdown -------------------------------------------------------------------
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        data = build_can_frame(msg)
        if timeout is not None and not select.select([], [self.socket], [], timeout)[1]:
            raise can.CanOperationError("Transmit buffer full")
        try:
            sent = self.socket.send(data)
        except OSError as error:
            raise can.CanOperationError(
                f"Failed to transmit: {error.strerror}", error.errno) from error
        if sent != len(data):
            raise can.CanOperationError(f"sent {sent} of {len(data)} bytes")

    def shutdown(self) -> None:
        super().shutdown()
        self.socket.close()
