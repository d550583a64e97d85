"""SIGKILL mid-dive: the dive log reads back to within a second of the kill, and a
restarted gateway starts new files without touching the old ones.

Real parts: python-can's remote bus in its own process, `seaskin-sim stream` with two
fingers, `seaskin-gateway run` with the dive log on, killed with SIGKILL.
"""

from __future__ import annotations

import os
import signal
import socket
import threading
import time
from pathlib import Path

from . import rig
from .blackbox import digest, read_can_log, read_mcap

FLUSH_S = 0.5


def _drain(sock: socket.socket, out: list[bytes]) -> None:
    """What systemd would read from NOTIFY_SOCKET, until the socket is closed."""
    while True:
        try:
            out.append(sock.recv(4096))
        except TimeoutError:
            continue
        except OSError:
            return


def test_sigkill_mid_dive_loses_at_most_a_second(tmp_path: Path, can_remote,
                                                  zenoh_router) -> None:
    """What the gateway had published a second before the kill is all on disk.

    A Zenoh subscriber (the test) records each wrench's ``t_pub``: the samples the
    gateway had finished more than 1 s before the SIGKILL must be in the MCAP, and
    their frames in the BLF — whatever the gateway's lag behind the bus.
    """
    from seaskin_gateway.core import schema

    dives = tmp_path / "dives"
    cfg = rig.write_config(tmp_path / "gw.toml", channel=can_remote.channel,
                           model_dir=rig.model(tmp_path / "model"), divelog=dives,
                           flush_s=FLUSH_S, zenoh=[zenoh_router.endpoint])
    published: list[tuple[float, float]] = []  # (t_pub, t) of every wrench seen
    session = rig.zenoh_session(zenoh_router.endpoint)
    session.declare_subscriber(schema.key_wrench("rov1", "*"), lambda s: published.append(
        (lambda p: (p["t_pub"], p["t"]))(schema.loads(s.payload.to_bytes()))))
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)  # stands in for systemd
    notify.bind(str(tmp_path / "notify.sock"))
    notify.settimeout(0.2)
    notes: list[bytes] = []
    threading.Thread(target=_drain, args=(notify, notes), daemon=True).start()
    sim = rig.sim(can_remote.channel, "--duration", "120")
    try:
        gw = rig.gateway(cfg, env={"NOTIFY_SOCKET": str(tmp_path / "notify.sock"),
                                   "WATCHDOG_USEC": "1000000"})
        try:
            rig.wait_for(lambda: len(published) > 3000, 180, "a few seconds of wrenches")
            # systemd integration: READY=1 once, then watchdog pings from the loop
            assert notes and notes[0].startswith(b"READY=1"), notes[:3]
            assert notes.count(b"WATCHDOG=1") >= 4, notes  # every 0.5 s, seconds in
            os.kill(gw.pid, signal.SIGKILL)
            killed_at = time.time()
            assert gw.popen.wait(10) == -signal.SIGKILL
        finally:
            gw.stop()
        session.close()
        notify.close()  # ends the drain thread
        (blf,) = dives.glob("can-*.blf")
        (mcap,) = dives.glob("gateway-*.mcap")
        before = {p.name: digest(p) for p in (blf, mcap)}

        # -- what survived the kill ---------------------------------------------------
        m = read_mcap(mcap)
        wrenches = m.topic("/wrench")
        assert len(wrenches) > 1000
        first_t = min(p["t"] for _, p in wrenches)
        last_t = max(p["t"] for _, p in wrenches)
        # the newest sample the gateway had published a second before the kill
        due = max(t for t_pub, t in published if t_pub <= killed_at - 1.0)
        newest = max(t for _, t in published)
        frames = read_can_log(blf)
        taxel = [f for f in frames if 0x100 <= f.arbitration_id < 0x180]
        # After a kill python-can's BLF header lacks its start time, so the reader
        # returns times relative to the first frame: anchor them on the first sample.
        blf_end = first_t + frames[-1].timestamp - frames[0].timestamp
        print(f"\n[crash] SIGKILL after {last_t - first_t:.1f} s of dive; last published "
              f"sample t={newest:.3f}; MCAP {len(wrenches)} wrenches up to t={last_t:.3f} "
              f"({newest - last_t:.2f} s short; truncated tail: {m.truncated}); BLF "
              f"{len(frames)} frames up to ≈{blf_end:.3f} ({newest - blf_end:.2f} s short)")
        assert last_t >= due, f"MCAP ends {due - last_t:.2f} s before what was due"
        assert blf_end >= due - 0.01, f"BLF ends {due - blf_end:.2f} s before what was due"
        assert len(taxel) >= 4 * len(wrenches) * 0.9  # every sample's frames are logged

        # -- a restarted gateway: new files, the old ones untouched -------------------
        gw2 = rig.gateway(cfg)
        try:
            rig.wait_for(lambda: len(list(dives.glob("gateway-*.mcap"))) == 2, 90,
                         "the restarted gateway's new MCAP")
            rig.wait_for(lambda: all(p.stat().st_size > 20_000
                                     for p in dives.glob("gateway-*.mcap")), 90,
                         "the new MCAP to grow")
        finally:
            assert gw2.stop() == 0
        assert {p.name: digest(dives / p.name) for p in (blf, mcap)} == before
        new = sorted(set(dives.iterdir()) - {blf, mcap})
        assert {p.suffix for p in new} == {".blf", ".mcap"}
        clean = read_mcap(next(p for p in new if p.suffix == ".mcap"))
        assert not clean.truncated and clean.topic("/wrench")
    finally:
        sim.stop()


def test_two_dive_logs_in_the_same_second_do_not_collide(tmp_path: Path) -> None:
    """A gateway restarted within the same second (systemd RestartSec=1s after a crash)
    starts new files and leaves the previous run's byte-identical."""
    import dataclasses

    from seaskin_gateway.config_files import load_gateway_config
    from seaskin_gateway.sinks.divelog import DiveLog

    cfg = load_gateway_config()
    cfg = dataclasses.replace(cfg, divelog=dataclasses.replace(cfg.divelog, enabled=True,
                                                               folder=tmp_path))
    first = DiveLog(cfg)
    first.close()
    names = {p.name: digest(p) for p in tmp_path.iterdir()}
    second = DiveLog(cfg)
    second.close()
    assert {n: digest(tmp_path / n) for n in names} == names
    assert len(list(tmp_path.iterdir())) == 2 * len(names)
