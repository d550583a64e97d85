"""MAVLink 2 message signing for the commands the gateway accepts.

The secret is 32 bytes, stored as 64 hex digits (``seaskin-gateway keys generate``) or
derived from a passphrase the way MAVProxy's ``signing setup`` does (SHA-256 of it),
so a ground station set up with the same passphrase interoperates.

Usage on a pymavlink connection (the gateway's MAVLink sink)::

    from seaskin_gateway.security.mavsign import CommandSigning
    signing = CommandSigning.from_file(path)        # or CommandSigning(key)
    use_mavlink2(conn, dialect)                     # signing is MAVLink 2 only
    signing.install(conn)                           # sign outgoing, refuse unsigned commands
    ...
    msg = conn.recv_match(blocking=False)           # refused ones come back as BAD_DATA
    if msg.get_type() == "COMMAND_LONG" and signing.accepts(conn, msg): act(msg)
    health["counters"].update(signing.counters(conn))

Telemetry-type messages may arrive unsigned (a ground station's HEARTBEAT); every
message that changes state (:data:`COMMAND_MESSAGES`) must carry a valid signature with
a fresh timestamp (a timestamp not newer than the last one seen on that link is a
replay and refused).

Hardening over stock pymavlink (2.4.50): its ``check_signature`` records a stream's
timestamp *before* checking the signature, so one forged packet with a far-future
timestamp makes every later genuine command look like a replay (a denial of service by
anyone on the tether). :meth:`CommandSigning.install` replaces it, on that connection
only, with :func:`check_signature`, which verifies first and only then advances time.
"""

from __future__ import annotations

import hashlib
import hmac
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..core.errors import ConfigError

# Messages that act on the gateway or the skin: never accepted without a good signature.
COMMAND_MESSAGES = frozenset({
    76,   # COMMAND_LONG (tare, start/stop, set rate)
    75,   # COMMAND_INT
    23,   # PARAM_SET
    256,  # SETUP_SIGNING
    11,   # SET_MODE
})
_HEX = re.compile(r"^[0-9a-fA-F]{64}$")


def load_signing_key(path: str | Path) -> bytes:
    """32 bytes from a key file: 64 hex digits, or ``passphrase:…`` (MAVProxy style)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8").strip()
    except FileNotFoundError:
        raise ConfigError(p, None, "MAVLink signing key file not found; create one with "
                          "`seaskin-gateway keys generate --out DIR`") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(p, None, f"cannot read the MAVLink signing key: {exc}") from None
    if text.startswith("passphrase:"):
        phrase = text.removeprefix("passphrase:")
        if len(phrase) < 8:
            raise ConfigError(p, None, "signing passphrase shorter than 8 characters")
        return passphrase_key(phrase)
    if not _HEX.match(text):
        raise ConfigError(p, None, "a MAVLink signing key is 64 hex digits (32 bytes) or "
                          "'passphrase:…'")
    return bytes.fromhex(text)


def passphrase_key(passphrase: str) -> bytes:
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def use_mavlink2(conn: Any, dialect: Any = None) -> None:
    """Make a pymavlink connection speak MAVLink 2 (signing needs it), without the
    process-wide ``MAVLINK20`` environment switch. ``dialect`` is a v20 dialect module
    (default: ``pymavlink.dialects.v20.common``)."""
    if dialect is None:
        from pymavlink.dialects.v20 import common

        dialect = common
    conn.mav = dialect.MAVLink(conn, srcSystem=conn.source_system,
                               srcComponent=conn.source_component)
    conn.mav.robust_parsing = conn.robust_parsing
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False


NEW_STREAM_SLACK = 6000 * 1000  # a new stream may be up to 60 s behind (10 µs units)


def check_signature(mav: Any, msgbuf: bytes | bytearray, src_system: int,
                    src_component: int) -> bool:
    """Verify a signed MAVLink 2 packet, then (only then) track its stream's timestamp."""
    signing = mav.signing
    digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
    if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
        return False
    timestamp = int.from_bytes(bytes(msgbuf[-12:-6]), "little")
    stream = (msgbuf[-13], src_system, src_component)
    last = signing.stream_timestamps.get(stream)
    if last is not None:
        if timestamp <= last:
            return False  # a replay
    elif timestamp + NEW_STREAM_SLACK < signing.timestamp:
        return False  # a new stream with a stale clock
    signing.stream_timestamps[stream] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True


def allow_unsigned(_mav: Any, msg_id: int) -> bool:
    """pymavlink's ``allow_unsigned_callback``: anything but a command may be unsigned."""
    return msg_id not in COMMAND_MESSAGES


@dataclass
class CommandSigning:
    """Signing state for one pymavlink connection, and what it refused."""

    key: bytes
    link_id: int | None = None
    refused_extra: int = 0  # commands refused above pymavlink (see :meth:`accepts`)
    _installed: set[int] = field(default_factory=set)

    def __post_init__(self) -> None:
        if len(self.key) != 32:
            raise ValueError("a MAVLink signing key is 32 bytes")

    @classmethod
    def from_file(cls, path: str | Path) -> CommandSigning:
        return cls(load_signing_key(path))

    def install(self, conn: Any) -> None:
        """Sign everything ``conn`` sends; refuse unsigned or badly signed commands.

        ``conn`` must speak MAVLink 2 (see :func:`use_mavlink2`).
        """
        if getattr(conn, "WIRE_PROTOCOL_VERSION", "2.0") != "2.0":
            raise ValueError("MAVLink signing needs MAVLink 2: call use_mavlink2(conn) first")
        conn.setup_signing(self.key, sign_outgoing=True, allow_unsigned_callback=allow_unsigned,
                           link_id=self.link_id)
        mav = conn.mav
        mav.check_signature = lambda buf, sys_id, comp_id: check_signature(mav, buf, sys_id,
                                                                           comp_id)
        self._installed.add(id(conn))

    def accepts(self, conn: Any, msg: Any) -> bool:
        """Belt and braces for a command that reached the caller: signed by our key?

        pymavlink already drops a command whose signature is bad; this refuses one that
        slipped through an unsigned parser (signing not installed on ``conn``).
        """
        ok = id(conn) in self._installed and bool(msg.get_signed())
        if not ok:
            self.refused_extra += 1
        return bool(ok)

    def counters(self, conn: Any) -> dict[str, int]:
        """For the health payload: signed/unsigned/refused message counts on ``conn``."""
        s = conn.mav.signing
        return {"mavlink_signed_ok": int(s.goodsig_count),
                "mavlink_bad_signature": int(s.badsig_count),
                "mavlink_unsigned_accepted": int(s.unsigned_count),
                "mavlink_refused": int(s.reject_count) + self.refused_extra}
