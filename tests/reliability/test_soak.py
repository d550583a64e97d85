"""Soak: a one-hour, two-finger dive with random (seeded, printed) faults, replayed at
maximum speed over the remote bus through the live gateway (dive log on).

Shown: the gateway's resident memory and open file descriptors stay flat, and every
sample that was complete on the bus comes out (counted against an independent reading
of the log). ``SEASKIN_SOAK_S`` sets the dive's length (default 3600 s of bus time).
Slow: excluded from `make test`; run with `make test-slow` or
``pytest -m slow tests/reliability/test_soak.py -s``.
"""

from __future__ import annotations

import json
import os
import random
import statistics
import subprocess
import time
from pathlib import Path

import pytest
from support import script

from . import rig
from .test_sim_faults_replay import _truth

SOAK_S = float(os.environ.get("SEASKIN_SOAK_S", "3600"))
pytestmark = [pytest.mark.slow, pytest.mark.timeout(int(3 * SOAK_S) + 900)]
SAMPLE_EVERY_S = 2.0


def _rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def _fds(pid: int) -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))


def test_one_hour_dive_at_max_speed(tmp_path: Path, can_remote) -> None:
    t_begin = time.monotonic()
    seed = random.randrange(1 << 16)
    rng = random.Random(seed)
    faults = [f"drop:p={rng.uniform(0.0005, 0.005):.4f}",
              f"duplicate:p={rng.uniform(0.0005, 0.003):.4f}",
              f"reorder:p={rng.uniform(0.0005, 0.005):.4f}",
              f"wrong-dlc:p={rng.uniform(0.0001, 0.001):.4f}",
              f"unknown-id:rate={rng.uniform(0.5, 5):.2f}",
              f"saturate:node=0,channel={rng.randrange(7)},start={SOAK_S * 0.3:.0f},"
              "duration=5"]
    # No `silence` fault here: at max speed the remote bus stamps frames on arrival, so
    # a silence in the log is no gap on the bus and seq alone cannot tell the samples
    # apart (the live silence test covers it; see docs/reliability.md).
    grasps = max(1, int(SOAK_S // 180))
    descent = 200.0 / max(SOAK_S - 8 * grasps - 10, 20)  # a grasp takes ~8 s of dive
    dive = tmp_path / "dive"
    subprocess.run([script("seaskin-sim"), "dive", "--out", str(dive), "--fingers", "2",
                    "--depth-m", "100", "--descent-m-s", f"{descent:.4f}", "--grasps",
                    str(grasps), "--no-progress", "--fault-seed", str(seed),
                    *[a for f in faults for a in ("--fault", f)]],
                   check=True, capture_output=True, timeout=3 * SOAK_S)
    meta = json.loads((dive / "meta.json").read_text())
    log = dive / "taxels.blf"
    t_made = time.monotonic()
    truth = _truth(log)
    cfg = rig.write_config(tmp_path / "gw.toml", channel=can_remote.channel,
                           model_dir=rig.model(tmp_path / "model"),
                           divelog=tmp_path / "dives")
    gw = rig.gateway(cfg)
    samples: list[tuple[float, int, int]] = []  # (t, rss kB, fds)
    try:
        player = rig.Proc([script("seaskin-sim"), "replay", str(log), "--interface",
                           "remote", "--channel", can_remote.channel, "--speed", "max"])
        player.wait_line("seaskin-sim: replaying")
        t_play = time.monotonic()
        deadline = t_play + 20 * SOAK_S  # bounded
        while player.popen.poll() is None and time.monotonic() < deadline:
            samples.append((time.monotonic() - t_play, _rss_kb(gw.pid), _fds(gw.pid)))
            time.sleep(SAMPLE_EVERY_S)
        assert player.popen.poll() == 0, "".join(player.err)[-2000:]
        played_s = time.monotonic() - t_play
        # The player finishes long before the gateway: the remote server queues what the
        # gateway has not read yet. Drained = its raw CAN log stopped growing (it flushes
        # every 0.5 s while frames arrive) and it is idle.
        blf = tmp_path / "dives"
        sizes: list[int] = []

        def drained() -> bool:
            sizes.append(sum(p.stat().st_size for p in blf.glob("can-*.blf")))
            return len(sizes) > 5 and len(set(sizes[-5:])) == 1 and _idle(gw.pid)
        rig.wait_for(drained, 20 * SOAK_S, "the gateway to drain the bus", every=1.0)
    finally:
        rc = gw.stop(timeout=60)
    assert rc == 0, "".join(gw.err)[-2000:]
    final = json.loads(next(line for line in reversed(gw.out) if line.startswith("{")))
    # What the gateway received, as its own dive log recorded it (arrival times): at max
    # speed the sender's pauses become gaps on the bus, and a sample whose frames are
    # split by more than gap_s is rightly dropped, not lost.
    received = sorted((tmp_path / "dives").glob("can-*.blf"),
                      key=lambda p: p.stat().st_mtime)
    seen = _truth(*received)
    n = len(samples)
    warm = [s for s in samples if s[0] > 30] or samples
    head, tail = warm[: max(1, len(warm) // 5)], warm[-max(1, len(warm) // 5):]
    rss0, rss1 = statistics.median(s[1] for s in head), statistics.median(s[1] for s in tail)
    fd0, fd1 = statistics.median(s[2] for s in head), statistics.median(s[2] for s in tail)
    complete = len(seen["complete"])
    print(f"\n[soak] fault seed {seed}: {' '.join(faults)}\n"
          f"[soak] dive {meta['duration_s']:.0f} s of bus time, {meta['frames']} frames, "
          f"{len(truth['complete'])} samples complete in the log, {complete} complete as "
          f"received ({len(received)} BLF files); made in {t_made - t_begin:.0f} s, "
          f"played at max speed in {played_s:.0f} s "
          f"({meta['frames'] / played_s:.0f} frames/s); gateway: {final['samples']} samples, "
          f"{final['dropped']} dropped (received partials {seen['partial']}), "
          f"{final['late']} late, "
          f"{final['duplicates']} duplicates, {final['unknown_ids']} unknown ids, "
          f"{final['bad_frames']} bad frames\n"
          f"[soak] RSS {rss0 / 1024:.1f} → {rss1 / 1024:.1f} MB (max "
          f"{max(s[1] for s in samples) / 1024:.1f}), fds {fd0:.0f} → {fd1:.0f} (max "
          f"{max(s[2] for s in samples)}), {n} readings; whole soak "
          f"{time.monotonic() - t_begin:.0f} s")
    assert final["samples"] == complete, "samples complete on the bus were lost"
    # A sample still pending when the gateway stops is counted as dropped (the service
    # flushes its assembler at shutdown); frames still unread in the socket at the stop
    # are in neither count.
    assert 0 <= seen["partial"] - final["dropped"] <= 2 * 4
    assert final["unknown_ids"] == truth["unknown_ids"] == seen["unknown_ids"]
    assert final["bad_frames"] == truth["bad_frames"] == seen["bad_frames"]
    assert rss1 - rss0 < 20 * 1024, "resident memory grew"
    assert fd1 - fd0 <= 2, "file descriptors grew"


def _idle(pid: int, window_s: float = 1.0) -> bool:
    """True when the process used < 5 % of a core over ``window_s``."""
    def cpu() -> float:
        f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
    a = cpu()
    time.sleep(window_s)
    return cpu() - a < 0.05 * window_s
