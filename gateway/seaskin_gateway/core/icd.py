"""The CAN interface control document: the DBC, loaded once, turned into a fast codec.

The DBC file (``seaskin_gateway/data/seaskin.dbc``) is the single source of truth for
frame layout. :func:`icd_from_dbc` parses its text with cantools and, at load time,
turns each message into plain integer bit-field extractors, so that per-frame decoding is pure
Python arithmetic with no cantools call in the hot path. The simulator encodes with
the same object, and the tests check it against ``cantools`` itself.

Frame kinds are recognised by message name in the DBC (``TAXEL_<n>_<k>``,
``SKIN_STATUS_<n>``, ``SKIN_ID_<n>``, ``DEPTH``, ``SKIN_CMD_<n>``): move an ID in the DBC
and every component follows.

``SKIN_ID_<n>`` carries the skin's serial in chunks: a multiplexer ``chunk``, the whole
serial's ``length`` and ``crc8`` (:func:`crc8`), and one ``text_<k>`` signal per chunk
value (byte-aligned ASCII, first character in the lowest byte). How many chunks, how many
characters each and so the longest serial are read from the DBC at load time.

:func:`load_icd` gives the ICD of a DBC file (default: the packaged one) through the
loader the edge installs (:mod:`seaskin_gateway.dbc_file`, when the package is
imported): the file is read there, once a process.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .errors import FrameError, IcdError
from .types import (
    CHANNELS_PER_NODE,
    FRAMES_PER_SAMPLE,
    Command,
    DepthReading,
    SkinCommand,
    SkinError,
    SkinIdChunk,
    SkinStatus,
    TaxelFrame,
)

DEFAULT_DBC = "seaskin.dbc"

_TAXEL_RE = re.compile(r"^TAXEL_(\d+)_(\d+)$")
_STATUS_RE = re.compile(r"^SKIN_STATUS_(\d+)$")
_CMD_RE = re.compile(r"^SKIN_CMD_(\d+)$")
_ID_RE = re.compile(r"^SKIN_ID_(\d+)$")
_TEXT_RE = re.compile(r"^text_(\d+)$")


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS (polynomial 0x07, initial 0, no reflection, no final xor)."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


@dataclass(frozen=True, slots=True)
class Field:
    """A little-endian bit field: where it is and how raw bits become a value."""

    name: str
    start: int
    length: int
    signed: bool
    scale: float
    offset: float

    @property
    def mask(self) -> int:
        return (1 << self.length) - 1

    def extract(self, raw: int) -> int:
        v = (raw >> self.start) & self.mask
        if self.signed and v >> (self.length - 1):
            v -= 1 << self.length
        return v

    def insert(self, value: int) -> int:
        lo = -(1 << (self.length - 1)) if self.signed else 0
        hi = (1 << (self.length - 1)) - 1 if self.signed else self.mask
        if not lo <= value <= hi:
            raise FrameError(f"{self.name}={value} outside [{lo}, {hi}]")
        return (value & self.mask) << self.start


@dataclass(frozen=True, slots=True)
class MessageLayout:
    name: str
    frame_id: int
    length: int
    fields: dict[str, Field]

    def unpack(self, data: bytes | bytearray) -> int:
        if len(data) != self.length:
            raise FrameError(
                f"{self.name} (0x{self.frame_id:03X}) has DLC {len(data)}, expected {self.length}"
            )
        return int.from_bytes(data, "little")

    def pack(self, raw: int) -> bytes:
        return raw.to_bytes(self.length, "little")


class Icd:
    """The codec for every seaskin frame, derived from a DBC at load time."""

    def __init__(self, db: object, source: str) -> None:
        self.source = source
        self.messages: dict[int, MessageLayout] = {}
        self.taxel: dict[int, tuple[int, int]] = {}  # frame id -> (node, part)
        self.taxel_id: dict[tuple[int, int], int] = {}
        self.status: dict[int, int] = {}  # frame id -> node
        self.status_id: dict[int, int] = {}
        self.cmd: dict[int, int] = {}
        self.cmd_id: dict[int, int] = {}
        self.ident: dict[int, int] = {}  # SKIN_ID frame id -> node
        self.ident_id: dict[int, int] = {}
        self.depth_id: int | None = None
        self.bitrate = 1_000_000
        for msg in db.messages:  # type: ignore[attr-defined]
            if msg.is_extended_frame:
                raise IcdError(f"{source}: {msg.name} uses a 29-bit id; the ICD is CAN 2.0A")
            fields = {}
            for s in msg.signals:
                if s.byte_order != "little_endian":
                    raise IcdError(f"{source}: {msg.name}.{s.name} is not little-endian")
                fields[s.name] = Field(s.name, s.start, s.length, s.is_signed,
                                       float(s.scale), float(s.offset))
            layout = MessageLayout(msg.name, msg.frame_id, msg.length, fields)
            self.messages[msg.frame_id] = layout
            if m := _TAXEL_RE.match(msg.name):
                node, part = int(m[1]), int(m[2])
                self.taxel[msg.frame_id] = (node, part)
                self.taxel_id[(node, part)] = msg.frame_id
            elif m := _STATUS_RE.match(msg.name):
                self.status[msg.frame_id] = int(m[1])
                self.status_id[int(m[1])] = msg.frame_id
            elif m := _CMD_RE.match(msg.name):
                self.cmd[msg.frame_id] = int(m[1])
                self.cmd_id[int(m[1])] = msg.frame_id
            elif m := _ID_RE.match(msg.name):
                self.ident[msg.frame_id] = int(m[1])
                self.ident_id[int(m[1])] = msg.frame_id
            elif msg.name == "DEPTH":
                self.depth_id = msg.frame_id
        attrs = getattr(db, "dbc", None)
        if attrs is not None and "Baudrate" in attrs.attributes:
            self.bitrate = int(attrs.attributes["Baudrate"].value)
        self._check()
        #: SKIN_ID layout, from the DBC: characters per chunk, chunks, longest serial.
        self.serial_chunk_chars, self.serial_chunks = self._ident_layout()
        self.serial_max_len = self.serial_chunk_chars * self.serial_chunks
        first = self.messages[self.taxel_id[(0, 0)]]
        ch = first.fields["ch0"]
        self.volts_per_count = ch.scale
        self.adc_bits = ch.length
        self.full_scale_counts = (1 << (ch.length - 1)) - 1
        # Hot-path table, decided once: per TAXEL id (node, part, DLC, seq, a, b, sat_a,
        # sat_b) — the node, the part, the payload length and the fields.
        self.taxel_fields = {
            fid: (node, part, self.messages[fid].length,
                  self.messages[fid].fields["seq"],
                  self.messages[fid].fields[f"ch{2 * part}"],
                  self.messages[fid].fields[f"ch{2 * part + 1}"],
                  self.messages[fid].fields[f"sat_ch{2 * part}"],
                  self.messages[fid].fields[f"sat_ch{2 * part + 1}"])
            for fid, (node, part) in self.taxel.items()
        }

        # The same as plain integers for the live loop's per-frame decode: per TAXEL id
        # (node, part, DLC, seq shift, seq mask, then shift, mask and sign bit for a and b,
        # then the shifts of the two 1-bit saturation flags).
        self.taxel_bits: dict[int, tuple[int, ...]] = {}
        for fid, (node, part, dlc, f_seq, f_a, f_b, f_sa, f_sb) in self.taxel_fields.items():
            if f_sa.length != 1 or f_sb.length != 1 or f_seq.signed:
                continue  # an unusual layout: decode_taxel's general path handles it
            self.taxel_bits[fid] = (
                node, part, dlc, f_seq.start, f_seq.mask,
                f_a.start, f_a.mask, (1 << (f_a.length - 1)) if f_a.signed else 0,
                f_b.start, f_b.mask, (1 << (f_b.length - 1)) if f_b.signed else 0,
                f_sa.start, f_sb.start)

    def _check(self) -> None:
        nodes = {n for n, _ in self.taxel_id}
        if not nodes:
            raise IcdError(f"{self.source}: no TAXEL_<n>_<k> messages")
        for n in nodes:
            for k in range(FRAMES_PER_SAMPLE):
                fid = self.taxel_id.get((n, k))
                if fid is None:
                    raise IcdError(f"{self.source}: TAXEL_{n}_{k} is missing")
                need = {"seq", f"ch{2 * k}", f"ch{2 * k + 1}", f"sat_ch{2 * k}",
                        f"sat_ch{2 * k + 1}"}
                missing = need - set(self.messages[fid].fields)
                if missing:
                    raise IcdError(f"{self.source}: TAXEL_{n}_{k} lacks {sorted(missing)}")
        if self.depth_id is None:
            raise IcdError(f"{self.source}: no DEPTH message")

    def _ident_layout(self) -> tuple[int, int]:
        """(characters per chunk, chunks) of the SKIN_ID frames; (0, 0) if there are none."""
        layouts = set()
        for fid in self.ident:
            msg = self.messages[fid]
            f = msg.fields
            for need in ("chunk", "length", "crc8"):
                if need not in f:
                    raise IcdError(f"{self.source}: {msg.name} lacks {need!r}")
            texts = sorted((int(m[1]), fld) for name, fld in f.items()
                           if (m := _TEXT_RE.match(name)))
            if not texts or [k for k, _ in texts] != list(range(len(texts))):
                raise IcdError(f"{self.source}: {msg.name} needs text_0..text_<k-1>, one per "
                               "chunk value")
            widths = {(fld.start, fld.length) for _, fld in texts}
            start, bits = next(iter(widths))
            if len(widths) != 1 or start % 8 or bits % 8 or any(fld.signed for _, fld in texts):
                raise IcdError(f"{self.source}: {msg.name}: every text_k must be the same "
                               "unsigned, byte-aligned field")
            if len(texts) > f["chunk"].mask + 1:
                raise IcdError(f"{self.source}: {msg.name}: {len(texts)} chunks do not fit "
                               f"its {f['chunk'].length}-bit chunk index")
            chars = bits // 8
            if f["length"].mask < chars * len(texts):
                raise IcdError(f"{self.source}: {msg.name}: length cannot count "
                               f"{chars * len(texts)} characters")
            layouts.add((chars, len(texts)))
        if len(layouts) > 1:
            raise IcdError(f"{self.source}: SKIN_ID messages differ in layout")
        return next(iter(layouts)) if layouts else (0, 0)

    # -- classification ------------------------------------------------------------
    @property
    def nodes(self) -> tuple[int, ...]:
        return tuple(sorted({n for n, _ in self.taxel_id}))

    def kind(self, frame_id: int) -> str | None:
        """'taxel', 'status', 'ident', 'depth', 'cmd', or None for an id the ICD doesn't
        know."""
        if frame_id in self.taxel:
            return "taxel"
        if frame_id in self.status:
            return "status"
        if frame_id in self.ident:
            return "ident"
        if frame_id == self.depth_id:
            return "depth"
        if frame_id in self.cmd:
            return "cmd"
        return None

    # -- decode --------------------------------------------------------------------
    def decode_taxel(self, frame_id: int, data: bytes | bytearray,
                     timestamp: float = 0.0) -> TaxelFrame:
        try:
            node, part, _, f_seq, f_a, f_b, f_sa, f_sb = self.taxel_fields[frame_id]
        except KeyError:
            raise FrameError(f"0x{frame_id:03X} is not a TAXEL frame") from None
        raw = self.messages[frame_id].unpack(data)
        return TaxelFrame(node, part, f_seq.extract(raw),
                          (f_a.extract(raw), f_b.extract(raw)),
                          (bool(f_sa.extract(raw)), bool(f_sb.extract(raw))), timestamp)

    def _node_frame(self, nodes: dict[int, int], frame_id: int, data: bytes | bytearray,
                    what: str) -> tuple[int, int, dict[str, Field]]:
        """(node, raw bits, fields) of a per-node frame of kind ``what``."""
        node = nodes.get(frame_id)
        if node is None:
            raise FrameError(f"0x{frame_id:03X} is not a {what} frame")
        layout = self.messages[frame_id]
        return node, layout.unpack(data), layout.fields

    def decode_status(self, frame_id: int, data: bytes | bytearray,
                      timestamp: float = 0.0) -> SkinStatus:
        node, raw, f = self._node_frame(self.status, frame_id, data, "SKIN_STATUS")
        errors = SkinError.NONE
        for bit, name in ((SkinError.ADC_FAULT, "err_adc_fault"),
                          (SkinError.BROWN_OUT, "err_brown_out"),
                          (SkinError.OVER_TEMPERATURE, "err_over_temperature"),
                          (SkinError.WATCHDOG_RESET, "err_watchdog_reset")):
            if f[name].extract(raw):
                errors |= bit
        return SkinStatus(node, f["uptime_ms"].extract(raw), f["sample_rate_hz"].extract(raw),
                          f["fw_version"].extract(raw), errors, timestamp)

    def decode_ident(self, frame_id: int, data: bytes | bytearray,
                     timestamp: float = 0.0) -> SkinIdChunk:
        node, raw, f = self._node_frame(self.ident, frame_id, data, "SKIN_ID")
        chunk = f["chunk"].extract(raw)
        text = f.get(f"text_{chunk}")
        if text is None:
            raise FrameError(f"SKIN_ID_{node}: no chunk {chunk} in the ICD")
        return SkinIdChunk(node, chunk, f["length"].extract(raw), f["crc8"].extract(raw),
                           text.extract(raw).to_bytes(text.length // 8, "little"), timestamp)

    def decode_depth(self, frame_id: int, data: bytes | bytearray,
                     timestamp: float = 0.0) -> DepthReading:
        if frame_id != self.depth_id:
            raise FrameError(f"0x{frame_id:03X} is not the DEPTH frame")
        layout = self.messages[frame_id]
        raw = layout.unpack(data)
        f = layout.fields
        t = f["temperature"]
        return DepthReading(f["seq"].extract(raw), f["pressure_pa"].extract(raw),
                            t.extract(raw) * t.scale + t.offset,
                            bool(f["sensor_fault"].extract(raw)), timestamp)

    def decode_cmd(self, frame_id: int, data: bytes | bytearray) -> SkinCommand:
        node, raw, f = self._node_frame(self.cmd, frame_id, data, "SKIN_CMD")
        code = f["cmd"].extract(raw)
        try:
            cmd = Command(code)
        except ValueError:
            raise FrameError(f"SKIN_CMD_{node}: unknown cmd {code}") from None
        return SkinCommand(node, cmd, f["arg"].extract(raw))

    # -- encode --------------------------------------------------------------------
    def encode_taxel(self, node: int, part: int, seq: int, counts: tuple[int, int],
                     saturated: tuple[bool, bool] = (False, False)) -> tuple[int, bytes]:
        fid = self.taxel_id.get((node, part))
        if fid is None:
            raise FrameError(f"no TAXEL_{node}_{part} in the ICD")
        _, _, _, f_seq, f_a, f_b, f_sa, f_sb = self.taxel_fields[fid]
        raw = (f_seq.insert(seq) | f_a.insert(counts[0]) | f_b.insert(counts[1])
               | f_sa.insert(int(saturated[0])) | f_sb.insert(int(saturated[1])))
        return fid, self.messages[fid].pack(raw)

    def encode_sample(self, node: int, seq: int, counts: tuple[int, ...] | list[int],
                      saturated: tuple[bool, ...] | list[bool] | None = None,
                      ) -> list[tuple[int, bytes]]:
        """The four TAXEL frames of one sample, in part order."""
        if len(counts) != CHANNELS_PER_NODE:
            raise FrameError(f"a sample has {CHANNELS_PER_NODE} channels, not {len(counts)}")
        sat = saturated if saturated is not None else (False,) * CHANNELS_PER_NODE
        return [self.encode_taxel(node, k, seq, (int(counts[2 * k]), int(counts[2 * k + 1])),
                                  (bool(sat[2 * k]), bool(sat[2 * k + 1])))
                for k in range(FRAMES_PER_SAMPLE)]

    def encode_status(self, node: int, uptime_ms: int, sample_rate_hz: int, fw_version: int,
                      errors: SkinError = SkinError.NONE) -> tuple[int, bytes]:
        fid = self.status_id[node]
        layout = self.messages[fid]
        f = layout.fields
        raw = (f["uptime_ms"].insert(uptime_ms & 0xFFFFFFFF)
               | f["sample_rate_hz"].insert(sample_rate_hz)
               | f["fw_version"].insert(fw_version)
               | f["err_adc_fault"].insert(int(bool(errors & SkinError.ADC_FAULT)))
               | f["err_brown_out"].insert(int(bool(errors & SkinError.BROWN_OUT)))
               | f["err_over_temperature"].insert(int(bool(errors & SkinError.OVER_TEMPERATURE)))
               | f["err_watchdog_reset"].insert(int(bool(errors & SkinError.WATCHDOG_RESET))))
        return fid, layout.pack(raw)

    def encode_serial(self, node: int, serial: str) -> list[tuple[int, bytes]]:
        """The SKIN_ID frames of one serial, in chunk order (one chunk if it is empty)."""
        fid = self.ident_id.get(node)
        if fid is None:
            raise FrameError(f"no SKIN_ID_{node} in the ICD")
        if not (serial.isascii() and serial.isprintable()) or len(serial) > self.serial_max_len:
            raise FrameError(f"serial {serial!r}: SKIN_ID carries up to {self.serial_max_len} "
                             "printable ASCII characters")
        layout = self.messages[fid]
        f = layout.fields
        per = self.serial_chunk_chars
        text = serial.encode("ascii")
        head = f["length"].insert(len(text)) | f["crc8"].insert(crc8(text))
        return [(fid, layout.pack(head | f["chunk"].insert(k) | f[f"text_{k}"].insert(
                     int.from_bytes(text[k * per:(k + 1) * per], "little"))))
                for k in range(max(1, -(-len(text) // per)))]

    def encode_depth(self, seq: int, pressure_pa: int, temperature_c: float,
                     sensor_fault: bool = False) -> tuple[int, bytes]:
        assert self.depth_id is not None
        layout = self.messages[self.depth_id]
        f = layout.fields
        t = f["temperature"]
        raw = (f["seq"].insert(seq & 0xFF) | f["pressure_pa"].insert(int(pressure_pa))
               | t.insert(round((temperature_c - t.offset) / t.scale))
               | f["sensor_fault"].insert(int(sensor_fault)))
        return self.depth_id, layout.pack(raw)

    def encode_cmd(self, node: int, cmd: Command, arg: int = 0) -> tuple[int, bytes]:
        fid = self.cmd_id[node]
        layout = self.messages[fid]
        f = layout.fields
        return fid, layout.pack(f["cmd"].insert(int(cmd)) | f["arg"].insert(arg))

    # -- conversions ---------------------------------------------------------------
    def counts_to_volts(self, counts: int) -> float:
        return counts * self.volts_per_count


IcdLoader = Callable[[str | Path | None], "Icd"]
_loader: IcdLoader | None = None


def default_dbc_path() -> Path:
    """The packaged DBC (``seaskin_gateway/data/seaskin.dbc``)."""
    return Path(__file__).parent.parent / "data" / DEFAULT_DBC


def use_icd_loader(loader: IcdLoader) -> None:
    """Install what :func:`load_icd` calls (the edge's file reader)."""
    global _loader
    _loader = loader


def load_icd(path: str | Path | None = None) -> Icd:
    """The ICD of the DBC at ``path`` or the packaged DBC (read and cached by the edge)."""
    if _loader is None:
        raise IcdError("no ICD loader installed (seaskin_gateway installs one on import)")
    return _loader(path)


def icd_from_dbc(text: str, source: str) -> Icd:
    """The ICD of DBC ``text`` (read from ``source``, named in errors)."""
    import cantools  # load-time only

    try:
        db = cantools.database.load_string(text, database_format="dbc", strict=True)
    except Exception as exc:  # cantools raises many kinds for a bad file
        raise IcdError(f"{source}: not a valid DBC: {exc}") from None
    return Icd(db, source)
