"""Foreign and unsupported CAN logs: a clear line and exit 2 where the log cannot be read,
a warning with counts where frames are left out (CAN FD, other channels) or the log is
cut short. Fixtures are written by python-can's own writers and ``python -m
can.logconvert``."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import can
import pytest
from seaskin_gateway.core.errors import DataError
from seaskin_gateway.core.icd import load_icd
from seaskin_gateway.logs import CanLog, read_samples
from support import script

from gateway_tests.gwkit import clean_stream, to_messages, write_log

SAMPLES = 200  # per node
STREAM = clean_stream([0, 1], SAMPLES, depth_every=20)
N_DEPTH = SAMPLES // 20


def _write(messages: list[can.Message], path: Path) -> Path:
    with can.Logger(str(path)) as log:
        for m in messages:
            log.on_message_received(m)
    return path


def _convert(src: Path, dst: Path) -> Path:
    subprocess.run([sys.executable, "-m", "can.logconvert", str(src), str(dst)], check=True,
                   capture_output=True, timeout=60)
    return dst


def _replay(log: Path, tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([script("seaskin-gateway"), "replay", str(log), "--out",
                           str(tmp_path / "out.jsonl"), *args],
                          capture_output=True, text=True, timeout=120)


def _one_line_error(r: subprocess.CompletedProcess[str], *words: str) -> str:
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("seaskin-gateway: error: "), r.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


# -- formats that cannot be read: one line, exit 2 ---------------------------------------
@pytest.mark.skipif(importlib.util.find_spec("asammdf") is not None,
                    reason="asammdf is installed: .mf4 logs are readable here")
def test_mf4_without_asammdf(tmp_path: Path) -> None:
    log = tmp_path / "dive.mf4"
    log.write_bytes(b"MDF     4.10    " + bytes(48))
    _one_line_error(_replay(log, tmp_path), "dive.mf4", "asammdf", "not installed")
    assert not (tmp_path / "out.jsonl").exists()  # refused before any output


def test_db_that_is_not_sqlite(tmp_path: Path) -> None:
    log = tmp_path / "dive.db"
    log.write_bytes(b"this is not a database\n" * 20)
    _one_line_error(_replay(log, tmp_path), "dive.db", "not an SQLite database")


def test_sqlite_without_python_cans_table(tmp_path: Path) -> None:
    import sqlite3

    log = tmp_path / "other.db"
    with sqlite3.connect(log) as db:
        db.execute("CREATE TABLE readings (t REAL)")
    _one_line_error(_replay(log, tmp_path), "other.db", ".db log", "no such table")


def test_plain_candump_output_is_named(tmp_path: Path) -> None:
    """``candump can0`` (no -l): screen lines "  can0  100   [8]  01 02 …"."""
    log = tmp_path / "dump.log"
    log.write_text("".join(f"  can0  {fid:03X}   [{len(d)}]  {' '.join(f'{b:02X}' for b in d)}\n"
                           for fid, d, _ in STREAM.frames[:50]))
    line = _one_line_error(_replay(log, tmp_path), "dump.log", "candump's screen output",
                           "candump -L")
    assert "corrupt" not in line and ".blf" in line  # names what is supported


def test_unknown_suffix_lists_the_supported_formats(tmp_path: Path) -> None:
    log = tmp_path / "dive.pcap"
    log.write_bytes(b"\xd4\xc3\xb2\xa1")
    _one_line_error(_replay(log, tmp_path), "'.pcap'", ".blf", ".asc", ".trc")


def test_candump_log_and_gzip_made_by_python_can_are_read(tmp_path: Path) -> None:
    blf = write_log(STREAM.frames, tmp_path / "dive.blf")
    want = read_samples(blf)
    for out in ("dive.log", "dive.asc.gz", "dive.trc"):
        got = read_samples(_convert(blf, tmp_path / out))
        assert got.counters == want.counters, out
        assert got.log.fd_frames == 0 and got.log.other_channel_frames == 0


# -- a BLF cut short: read up to the cut, with a warning and the count --------------------
def test_truncated_blf_is_read_with_a_warning(tmp_path: Path,
                                              caplog: pytest.LogCaptureFixture) -> None:
    full = write_log(clean_stream([0, 1], 5_000, depth_every=20).frames,
                     tmp_path / "full.blf")
    whole = read_samples(full)
    assert not whole.log.truncated
    cut = tmp_path / "cut.blf"
    cut.write_bytes(full.read_bytes()[: int(full.stat().st_size * 0.6)])
    with caplog.at_level("WARNING", logger="seaskin_gateway.logs"):
        part = read_samples(cut)
    assert part.log.truncated.startswith("truncated BLF")
    assert 0 < part.counters.samples < whole.counters.samples
    assert part.counters.frames == part.log.frames
    warned = [r.getMessage() for r in caplog.records]
    assert any("cut.blf: truncated BLF" in w and f"{part.log.frames} frames" in w
               for w in warned), warned
    r = _replay(cut, tmp_path)
    assert r.returncode == 0, r.stderr
    assert "truncated BLF" in r.stderr
    counters = json.loads(r.stdout.splitlines()[-1])
    assert counters["log_truncated"] == 1 and counters["samples"] == part.counters.samples


def test_unclosed_blf_is_read_with_a_warning(tmp_path: Path) -> None:
    """A writer killed before ``stop()`` (the gateway's dive log on a power cut) leaves a
    header that counts nothing and loses the frames it had buffered."""
    path = tmp_path / "killed.blf"
    code = ("import can, os, sys\n"
            "w = can.BLFWriter(sys.argv[1])\n"
            "for i in range(50_000):\n"
            "    w.on_message_received(can.Message(timestamp=i * 1e-4, arbitration_id=0x100,"
            " data=bytes(8)))\n"
            "w.file.flush()\n"
            "os._exit(0)\n")
    subprocess.run([sys.executable, "-c", code, str(path)], check=True, timeout=60)
    got = read_samples(path)
    assert 0 < got.log.frames < 50_000
    assert got.log.truncated


# -- CAN FD and other channels: left out, counted, --channel picks --------------------------
def _with_fd(stream_msgs: list[can.Message]) -> list[can.Message]:
    """The stream plus CAN FD frames at the DEPTH id and at a TAXEL id."""
    icd = load_icd()
    out = list(stream_msgs)
    t = stream_msgs[0].timestamp
    for i in range(7):
        out.append(can.Message(timestamp=t + 0.01 * i + 0.0001, arbitration_id=icd.depth_id,
                               data=bytes(range(12)), is_fd=True, dlc=12,
                               is_extended_id=False))
        out.append(can.Message(timestamp=t + 0.01 * i + 0.0002, arbitration_id=0x100,
                               data=bytes(8), is_fd=True, bitrate_switch=True,
                               is_extended_id=False))
    out.sort(key=lambda m: m.timestamp)
    return out


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log"])
def test_can_fd_frames_are_left_out_and_counted(tmp_path: Path, suffix: str,
                                                caplog: pytest.LogCaptureFixture) -> None:
    classic = read_samples(write_log(STREAM.frames, tmp_path / "classic.blf"))
    blf = _write(_with_fd(to_messages(STREAM.frames)), tmp_path / "fd.blf")
    log = blf if suffix == ".blf" else _convert(blf, tmp_path / f"fd{suffix}")
    with caplog.at_level("WARNING", logger="seaskin_gateway.logs"):
        got = read_samples(log)
    assert got.log.fd_frames == 14
    assert got.counters == classic.counters  # depth: the 10 classic DEPTH frames only
    assert got.counters.depth == N_DEPTH
    assert any("left out 14 CAN FD frames" in r.getMessage() for r in caplog.records)


def _two_channels(tmp_path: Path) -> tuple[Path, int]:
    """The ICD stream on channel 0; on channel 1 another stream (node 5, other counts)."""
    other = clean_stream([5], 50, depth_every=0, seed=9)
    msgs = [can.Message(arbitration_id=f, data=d, timestamp=t, channel=0, is_extended_id=False)
            for f, d, t in STREAM.frames]
    msgs += [can.Message(arbitration_id=f, data=d, timestamp=t + 1e-6, channel=1,
                         is_extended_id=False) for f, d, t in other.frames]
    msgs.sort(key=lambda m: m.timestamp)
    return _write(msgs, tmp_path / "two.blf"), len(other.frames)


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log"])
def test_other_channels_are_left_out_and_counted(tmp_path: Path, suffix: str) -> None:
    blf, n_other = _two_channels(tmp_path)
    log = blf if suffix == ".blf" else _convert(blf, tmp_path / f"two{suffix}")
    first = "can0" if suffix == ".log" else "0"
    second = "can1" if suffix == ".log" else "1"
    got = read_samples(log)
    assert got.log.channel == first
    assert got.log.other_channel_frames == n_other
    assert set(got.samples.node.tolist()) == {0, 1}  # never node 5 of the other channel
    assert got.counters.samples == 2 * SAMPLES
    picked = read_samples(log, channel=second)
    assert set(picked.samples.node.tolist()) == {5} and picked.counters.samples == 50
    assert picked.log.other_channel_frames == len(STREAM.frames)
    with pytest.raises(DataError, match=f"no frames on channel '7'; the log has channels "
                                        f"{first}, {second}"):
        read_samples(log, channel="7")


def test_replay_channel_flag(tmp_path: Path) -> None:
    blf, n_other = _two_channels(tmp_path)
    r = _replay(blf, tmp_path)
    assert r.returncode == 0, r.stderr
    assert "frames on channels 0" in r.stderr and "--channel" in r.stderr
    counters = json.loads(r.stdout.splitlines()[-1])
    assert counters["log_other_channel_frames"] == n_other
    assert counters["samples"] == 2 * SAMPLES
    r = _replay(blf, tmp_path, "--channel", "1")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.splitlines()[-1])["samples"] == 50
    _one_line_error(_replay(blf, tmp_path, "--channel", "3"), "no frames on channel '3'")


def test_channel_on_a_log_without_channels_is_refused(tmp_path: Path) -> None:
    csv = _convert(write_log(STREAM.frames, tmp_path / "a.blf"), tmp_path / "a.csv")
    with pytest.raises(DataError, match=r"a \.csv log records no channels"):
        CanLog(csv, channel="1")


def test_blf_objects_of_other_kinds_read_as_python_can_reads_them(tmp_path: Path) -> None:
    """Error frames, 29-bit frames and CAN FD frames between classic ones: the numpy path
    and python-can's public reader agree on every frame (FD frames left out)."""
    msgs = []
    for i in range(3000):
        t = 1000.0 + i * 1e-3
        msgs.append(can.Message(timestamp=t, arbitration_id=0x100 + i % 4,
                                data=bytes([i % 256] * 8), is_extended_id=False))
        if i % 100 == 0:
            msgs += [can.Message(timestamp=t + 1e-5, is_error_frame=True, data=b""),
                     can.Message(timestamp=t + 2e-5, arbitration_id=0x300, data=bytes(8),
                                 is_fd=True, is_extended_id=False),
                     can.Message(timestamp=t + 3e-5, arbitration_id=0x1234567, data=bytes(8))]
    log = CanLog(_write(msgs, tmp_path / "mix.blf"))
    batches = list(log.batches(1000))
    want = [m for m in can.BLFReader(str(tmp_path / "mix.blf")) if not m.is_fd]
    assert log.counts.fd_frames == 30 and log.counts.frames == len(want) == 3060
    t = [x for b in batches for x in b.t.tolist()]
    assert t == pytest.approx([m.timestamp for m in want], abs=1e-9)
    assert [x for b in batches for x in b.valid.tolist()] == [
        not (m.is_error_frame or m.is_extended_id) for m in want]


@pytest.mark.parametrize("suffix", [".log", ".csv"])
def test_text_log_cut_mid_line_is_read_with_a_warning(tmp_path: Path, suffix: str) -> None:
    text = _convert(write_log(STREAM.frames, tmp_path / "a.blf"), tmp_path / f"a{suffix}")
    whole = read_samples(text)
    raw = text.read_bytes()
    cut = tmp_path / f"cut{suffix}"
    cut.write_bytes(raw[: raw.index(b"\n", len(raw) // 2) + 9])  # 8 bytes into a line
    part = read_samples(cut)
    assert part.log.truncated.startswith(f"truncated {suffix} log: its last line is cut")
    assert 0 < part.counters.frames < whole.counters.frames


def test_text_log_corrupt_inside_is_an_error(tmp_path: Path) -> None:
    text = _convert(write_log(STREAM.frames, tmp_path / "a.blf"), tmp_path / "a.log")
    lines = text.read_text().splitlines()
    lines[100] = "garbage"
    text.write_text("\n".join(lines) + "\n")
    _one_line_error(_replay(text, tmp_path), "a.log", "cannot parse this .log log after 100",
                    "supported")
