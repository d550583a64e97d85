"""The DBC round trip: our load-time codec against cantools, at every signal's extremes."""

from __future__ import annotations

import subprocess
import sys

import cantools
import pytest
from seaskin_gateway.core.errors import FrameError, IcdError
from seaskin_gateway.core.icd import crc8, default_dbc_path, load_icd
from seaskin_gateway.core.skinid import SerialCollector
from seaskin_gateway.core.types import Command, SkinError, SkinIdChunk

ICD = load_icd()
DB = cantools.database.load_file(str(default_dbc_path()))
INT24 = (-(2**23), -1, 0, 1, 2**23 - 1)


def test_frame_ids_follow_the_interface_document() -> None:
    for n in range(8):
        for k in range(4):
            assert ICD.taxel_id[(n, k)] == 0x100 + 16 * n + k
        assert ICD.status_id[n] == 0x180 + n
        assert ICD.ident_id[n] == 0x190 + n
        assert ICD.messages[ICD.ident_id[n]].length == 8
        assert ICD.cmd_id[n] == 0x080 + n
        assert ICD.messages[ICD.cmd_id[n]].length == 3
    assert ICD.depth_id == 0x300
    assert ICD.bitrate == 1_000_000
    assert ICD.volts_per_count == pytest.approx(1.2 / 2**23, rel=1e-15)
    assert all(not m.is_extended_frame for m in DB.messages)


@pytest.mark.parametrize("a", INT24)
@pytest.mark.parametrize("b", INT24)
@pytest.mark.parametrize("seq", [0, 1, 254, 255])
def test_taxel_round_trip_at_extremes(a: int, b: int, seq: int) -> None:
    node, part = 5, 2
    fid, data = ICD.encode_taxel(node, part, seq, (a, b), (a == -(2**23), b == 2**23 - 1))
    assert len(data) == 8
    f = ICD.decode_taxel(fid, data)
    assert (f.node, f.part, f.seq, f.counts) == (node, part, seq, (a, b))
    assert f.saturated == (a == -(2**23), b == 2**23 - 1)
    # cantools agrees, raw and scaled
    raw = DB.decode_message(fid, data, scaling=False)
    assert (raw["seq"], raw["ch4"], raw["ch5"]) == (seq, a, b)
    assert (raw["sat_ch4"], raw["sat_ch5"], raw["reserved"]) == (int(f.saturated[0]),
                                                                 int(f.saturated[1]), 0)
    assert DB.decode_message(fid, data)["ch4"] == pytest.approx(a * 1.2 / 2**23)
    assert data[7] & 0b11111100 == 0  # bits 2-7 zero


def test_cantools_encoding_decodes_with_our_codec() -> None:
    msg = DB.get_message_by_name("TAXEL_7_3")
    data = msg.encode({"seq": 200, "ch6": -123456, "ch7": 654321, "sat_ch6": 1, "sat_ch7": 0,
                       "reserved": 0}, scaling=False)
    f = ICD.decode_taxel(msg.frame_id, data)
    assert (f.node, f.part, f.seq, f.counts, f.saturated) == (7, 3, 200, (-123456, 654321),
                                                               (True, False))


def test_byte_layout_is_little_endian_int24() -> None:
    _, data = ICD.encode_taxel(0, 0, 0x12, (0x123456, -2), (False, True))
    assert data == bytes([0x12, 0x56, 0x34, 0x12, 0xFE, 0xFF, 0xFF, 0x02])


def test_sample_is_four_frames_with_one_seq() -> None:
    frames = ICD.encode_sample(1, 9, list(range(-4, 4)))
    assert [fid for fid, _ in frames] == [0x110, 0x111, 0x112, 0x113]
    decoded = [ICD.decode_taxel(fid, d) for fid, d in frames]
    assert {f.seq for f in decoded} == {9}
    assert [c for f in decoded for c in f.counts] == list(range(-4, 4))


@pytest.mark.parametrize("errors", [SkinError.NONE, SkinError.ADC_FAULT, SkinError.BROWN_OUT,
                                    SkinError.OVER_TEMPERATURE | SkinError.WATCHDOG_RESET,
                                    SkinError(15)])
@pytest.mark.parametrize("uptime", [0, 2**32 - 1])
def test_status_round_trip(errors: SkinError, uptime: int) -> None:
    fid, data = ICD.encode_status(3, uptime, 2000, 255, errors)
    s = ICD.decode_status(fid, data)
    assert (s.node, s.uptime_ms, s.sample_rate_hz, s.fw_version, s.errors) == (
        3, uptime, 2000, 255, errors)
    assert DB.decode_message(fid, data)["uptime_ms"] == uptime


@pytest.mark.parametrize("pressure", [0, 101_325, 1_101_325, 2**32 - 1])
@pytest.mark.parametrize("temp", [-327.68, -1.5, 0.0, 4.0, 327.67])
@pytest.mark.parametrize("fault", [False, True])
def test_depth_round_trip(pressure: int, temp: float, fault: bool) -> None:
    fid, data = ICD.encode_depth(255, pressure, temp, fault)
    d = ICD.decode_depth(fid, data)
    assert (d.seq, d.pressure_pa, d.sensor_fault) == (255, pressure, fault)
    assert d.temperature_c == pytest.approx(temp, abs=1e-9)
    assert DB.decode_message(fid, data)["temperature"] == pytest.approx(temp)


@pytest.mark.parametrize("cmd", list(Command))
@pytest.mark.parametrize("arg", [0, 500, 65535])
def test_command_round_trip(cmd: Command, arg: int) -> None:
    fid, data = ICD.encode_cmd(2, cmd, arg)
    assert fid == 0x082 and len(data) == 3
    c = ICD.decode_cmd(fid, data)
    assert (c.node, c.cmd, c.arg) == (2, cmd, arg)
    assert str(DB.decode_message(fid, data)["cmd"]) == cmd.name


def test_bad_frames_are_refused() -> None:
    with pytest.raises(FrameError, match="DLC 7"):
        ICD.decode_taxel(0x100, bytes(7))
    with pytest.raises(FrameError, match="not a TAXEL"):
        ICD.decode_taxel(0x7FF, bytes(8))
    with pytest.raises(FrameError, match="outside"):
        ICD.encode_taxel(0, 0, 0, (2**23, 0))
    with pytest.raises(FrameError, match="unknown cmd"):
        ICD.decode_cmd(0x080, bytes([9, 0, 0]))
    assert ICD.kind(0x7FF) is None
    assert ICD.kind(0x123) == "taxel" and ICD.kind(0x300) == "depth"
    assert ICD.kind(0x193) == "ident"


def test_a_broken_dbc_is_a_clear_error(tmp_path) -> None:
    bad = tmp_path / "bad.dbc"
    bad.write_text("BO_ nonsense")
    with pytest.raises(IcdError, match="not a valid DBC"):
        load_icd(bad)
    with pytest.raises(IcdError, match="not found"):
        load_icd(tmp_path / "missing.dbc")


def test_cantools_dump_prints_all_four_frame_kinds() -> None:
    out = subprocess.run([sys.executable, "-m", "cantools", "dump", str(default_dbc_path())],
                         capture_output=True, text=True, check=True).stdout
    for name in ("TAXEL_0_0", "TAXEL_7_3", "SKIN_STATUS_0", "SKIN_ID_7", "DEPTH", "SKIN_CMD_7"):
        assert f"Name:           {name}" in out


# -- SKIN_ID: the skin's serial in multiplexed chunks ------------------------------------
SERIALS = ["SK-0001", "SK-0001.1", "SK-0001.2", "", "X", "ABCDEF", "ABCDEFG",
           "~" * 24, "SK 0001/rev B (2026)"]


def test_ident_layout_is_decided_from_the_dbc() -> None:
    msg = DB.get_message_by_name("SKIN_ID_0")
    assert msg.is_multiplexed() and msg.cycle_time == 1000
    texts = [s for s in msg.signals if s.name.startswith("text_")]
    assert ICD.serial_chunks == len(texts) == 4
    assert ICD.serial_chunk_chars == texts[0].length // 8 == 6
    assert ICD.serial_max_len == 24


def test_crc8_is_crc8_smbus() -> None:
    assert crc8(b"123456789") == 0xF4  # the catalogue's check value
    assert crc8(b"") == 0


@pytest.mark.parametrize("serial", SERIALS)
@pytest.mark.parametrize("node", [0, 7])
def test_serial_round_trip_through_cantools(serial: str, node: int) -> None:
    frames = ICD.encode_serial(node, serial)
    assert len(frames) == max(1, -(-len(serial) // 6))
    collector = SerialCollector(ICD.serial_chunk_chars)
    text = b""
    for k, (fid, data) in enumerate(frames):
        assert fid == 0x190 + node and len(data) == 8
        c = ICD.decode_ident(fid, data)
        assert (c.node, c.chunk, c.length, c.crc) == (node, k, len(serial),
                                                      crc8(serial.encode()))
        raw = DB.decode_message(fid, data, scaling=False)  # cantools reads the same
        assert (raw["chunk"], raw["length"], raw["crc8"]) == (k, len(serial), c.crc)
        assert raw[f"text_{k}"].to_bytes(6, "little") == c.text
        assert set(raw) == {"chunk", "length", "crc8", f"text_{k}"}  # multiplexed
        text += c.text
        got = collector.push(c)
        assert (got is None) == (k < len(frames) - 1)
    assert text.rstrip(b"\0").decode() == serial
    assert got is not None and (got.node, got.serial) == (node, serial)


def test_cantools_encoded_chunks_decode_with_our_codec() -> None:
    msg = DB.get_message_by_name("SKIN_ID_3")
    serial = b"SK-0001.2"
    collector = SerialCollector(ICD.serial_chunk_chars)
    out = None
    for k in (1, 0):  # chunks in any order
        data = msg.encode({"chunk": k, "length": len(serial), "crc8": crc8(serial),
                           f"text_{k}": int.from_bytes(serial[6 * k:6 * k + 6], "little")},
                          scaling=False)
        out = collector.push(ICD.decode_ident(msg.frame_id, data)) or out
    assert out is not None and (out.node, out.serial) == (3, "SK-0001.2")


def test_serials_too_long_or_not_ascii_are_refused() -> None:
    with pytest.raises(FrameError, match="up to 24 printable ASCII"):
        ICD.encode_serial(0, "S" * 25)
    with pytest.raises(FrameError, match="printable ASCII"):
        ICD.encode_serial(0, "SK-ÄÖ")
    with pytest.raises(FrameError, match="printable ASCII"):
        ICD.encode_serial(0, "SK\n1")


def test_chunks_of_two_serials_never_mix() -> None:
    collector = SerialCollector(ICD.serial_chunk_chars)
    a = [ICD.decode_ident(f, d) for f, d in ICD.encode_serial(1, "SK-0001.1")]
    b = [ICD.decode_ident(f, d) for f, d in ICD.encode_serial(1, "SK-0009.1")]
    # same length, different CRC: a's first chunk then b's second gives nothing
    assert collector.push(a[0]) is None and collector.push(b[1]) is None
    assert collector.push(b[0]) is not None and collector.serials[1] == "SK-0009.1"
    # the same serial again is not news; a changed one is
    assert collector.push(b[0]) is None and collector.push(b[1]) is None
    assert collector.push(a[0]) is None
    got = collector.push(a[1])
    assert got is not None and got.serial == "SK-0001.1"
    # a chunk set whose text does not match its CRC is discarded and counted
    bad = SkinIdChunk(1, 0, 3, crc8(b"abc"), b"abd\0\0\0")
    assert collector.push(bad) is None and collector.errors == 1
    assert collector.serials[1] == "SK-0001.1"
