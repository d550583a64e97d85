"""SKIN_ID chunks → each node's skin serial (pure).

A skin sends its serial as SKIN_ID frames (layout in the DBC, see :mod:`.icd`): chunk k
holds characters ``chars·k ..``, and every chunk repeats the whole serial's length and
CRC-8. :class:`SerialCollector` keeps, per node, the chunks of the serial being sent
(those sharing one length and CRC); once it holds all of them and the text's CRC matches,
the serial is known. It is handed out when it is new or differs from the node's last one
(a skin swapped behind a rebooted MCU), so a consumer acts once per skin, not once a
second. Chunks of two different serials never mix: their (length, CRC) differ, and a
chunk of another serial restarts the collection.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .icd import crc8
from .types import SkinIdChunk, SkinSerial


@dataclass
class _Partial:
    length: int
    crc: int
    parts: dict[int, bytes] = field(default_factory=dict)


class SerialCollector:
    """Per node: the serial being reassembled and the last one completed."""

    def __init__(self, chunk_chars: int) -> None:
        self.chunk_chars = chunk_chars
        self.serials: dict[int, str] = {}  # node -> its last complete serial
        self.errors = 0  # completed chunk sets whose text failed the CRC or the padding
        self._partial: dict[int, _Partial] = {}

    def push(self, c: SkinIdChunk) -> SkinSerial | None:
        """Take one chunk; a :class:`SkinSerial` when it completes a new or changed serial."""
        p = self._partial.get(c.node)
        if p is None or (p.length, p.crc) != (c.length, c.crc):
            p = self._partial[c.node] = _Partial(c.length, c.crc)
        p.parts[c.chunk] = c.text
        need = max(1, -(-c.length // self.chunk_chars))
        if any(k not in p.parts for k in range(need)):
            return None
        del self._partial[c.node]
        text = b"".join(p.parts[k] for k in range(need))
        body, pad = text[:c.length], text[c.length:]
        if (crc8(body) != c.crc or pad.strip(b"\0")
                or not all(0x20 <= b < 0x7F for b in body)):
            self.errors += 1
            return None
        serial = body.decode("ascii")
        if self.serials.get(c.node) == serial:
            return None
        self.serials[c.node] = serial
        return SkinSerial(c.node, serial, c.timestamp)
