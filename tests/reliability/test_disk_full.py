"""Disk full: the gateway keeps publishing, raises an alarm, resumes logging with space.

A real tmpfs a few hundred kB big (root; skipped cleanly where mount is not allowed) holds
the dive log; `seaskin-sim stream` feeds the gateway over the remote bus. Space "returns"
by remounting the tmpfs larger.

* ``test_guarded_dive_log_…`` runs the gateway's own loop (GatewayService, the real
  DiveLog) in-process with :class:`seaskin_gateway.diskguard.GuardedSink` wired as the
  hook describes;
* ``test_gateway_keeps_publishing_…`` does the same with the real `seaskin-gateway run`
  (which wires the guard), watched over Zenoh.
"""

from __future__ import annotations

import subprocess
import threading
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pytest
from seaskin_gateway.diskguard import ALARM, GuardedSink
from seaskin_gateway.sinks.base import Alarm, Sink

from . import rig
from .blackbox import read_mcap


@pytest.fixture
def tiny_fs(tmp_path: Path) -> Iterator[Path]:
    mnt = tmp_path / "dives"
    mnt.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=400k,mode=0755", "tmpfs",
                           str(mnt)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _grow(mnt: Path) -> None:
    subprocess.run(["mount", "-o", "remount,size=64m", str(mnt)], check=True)


class Recorder(Sink):
    """Stands for the Zenoh/MAVLink sinks: what the gateway kept publishing."""

    name = "recorder"

    def __init__(self) -> None:
        self.samples = 0
        self.health: list[dict[str, Any]] = []
        self.alarms: list[Alarm] = []

    def on_wrenches(self, batch: Any) -> None:
        self.samples += len(batch)

    def on_health(self, health: Mapping[str, Any]) -> None:
        self.health.append({"alarms": list(health["alarms"]),
                            "counters": dict(health["counters"])})

    def on_alarm(self, alarm: Alarm) -> None:
        self.alarms.append(alarm)


@pytest.mark.slow  # the same in-process, with the guard's internals in view
def test_guarded_dive_log_survives_a_full_disk(tmp_path: Path, tiny_fs: Path,
                                                can_remote) -> None:
    import can
    from seaskin_gateway.config_files import load_gateway_config
    from seaskin_gateway.engine import build_engine
    from seaskin_gateway.service import GatewayService
    from seaskin_gateway.sinks.divelog import DiveLog

    cfg = load_gateway_config(rig.write_config(
        tmp_path / "gw.toml", channel=can_remote.channel,
        model_dir=rig.model(tmp_path / "model"), divelog=tiny_fs))
    sim = rig.sim(can_remote.channel, "--duration", "120")
    bus = can.Bus(interface="remote", channel=can_remote.channel)
    recorder = Recorder()
    sinks: list[Sink] = []
    guard = GuardedSink(lambda: DiveLog(cfg), tiny_fs, retry_s=0.3, min_free_bytes=1 << 20,
                        announce=lambda a: [s.on_alarm(a) for s in sinks if s is not guard])
    sinks += [guard, recorder]
    service = GatewayService(build_engine(cfg), bus, sinks)
    stop = threading.Event()
    loop = threading.Thread(target=service.run, args=(stop,), daemon=True)
    loop.start()
    try:
        first = set(tiny_fs.iterdir())
        rig.wait_for(lambda: guard.suspended, 90, "the dive log to fill the disk")
        at_full = recorder.samples
        rig.wait_for(lambda: recorder.samples > at_full + 2000, 90,
                     "wrenches to keep flowing with the disk full")
        rig.wait_for(lambda: any(ALARM in h["alarms"] for h in recorder.health), 10,
                     "the alarm in the health payload")
        assert guard.suspended and loop.is_alive()
        _grow(tiny_fs)
        rig.wait_for(lambda: guard.resumes == 1, 90, "logging to resume")
        new = lambda: sorted(set(tiny_fs.iterdir()) - first)  # noqa: E731
        rig.wait_for(lambda: any(p.suffix == ".mcap" and p.stat().st_size > 50_000
                                 for p in new()), 90, "the new MCAP to grow")
    finally:
        stop.set()
        loop.join(15)
        service.close()
        bus.shutdown()
        sim.stop()
    assert not loop.is_alive()
    texts = [a.text for a in recorder.alarms if a.kind == "divelog"]
    assert texts[0].startswith("dive log suspended: No space left on device"), texts
    assert any(t.startswith("dive log resumed") for t in texts)
    c = guard.counters()
    print(f"\n[disk-full] suspended after {at_full} samples; {c['divelog_lost_frames']} "
          f"frames and {c['divelog_lost_samples']} samples not logged while full; "
          f"published {recorder.samples} in all; resumed {c['divelog_resumes']}x")
    assert c["divelog_failures"] == 1 and c["divelog_lost_frames"] > 0
    resumed = read_mcap(next(p for p in new() if p.suffix == ".mcap"))
    assert not resumed.truncated and len(resumed.topic("/wrench")) > 100


def test_gateway_keeps_publishing_on_a_full_disk(tmp_path: Path, tiny_fs: Path, can_remote,
                                                 zenoh_router) -> None:
    """The real `seaskin-gateway run`: wrenches keep flowing over Zenoh with the disk full,
    the health payload carries the alarm, and logging resumes into new files."""
    from seaskin_gateway.core import schema

    cfg = rig.write_config(tmp_path / "gw.toml", channel=can_remote.channel,
                           model_dir=rig.model(tmp_path / "model"), divelog=tiny_fs,
                           zenoh=[zenoh_router.endpoint])
    wrenches: list[float] = []
    health: list[dict[str, Any]] = []
    session = rig.zenoh_session(zenoh_router.endpoint)
    session.declare_subscriber(schema.key_wrench("rov1", "*"),
                               lambda s: wrenches.append(1.0))
    session.declare_subscriber(schema.key_health("rov1"), lambda s: health.append(
        schema.loads(s.payload.to_bytes())))
    sim = rig.sim(can_remote.channel, "--duration", "120")
    try:
        gw = rig.gateway(cfg)
        try:
            first = set(tiny_fs.iterdir())
            rig.wait_for(lambda: any(ALARM in h["alarms"] for h in health), 90,
                         "the disk-full alarm in the gateway's health")
            at_alarm = len(wrenches)
            rig.wait_for(lambda: len(wrenches) > at_alarm + 2000, 90,
                         "wrenches to keep flowing with the disk full")
            assert gw.popen.poll() is None
            _grow(tiny_fs)
            rig.wait_for(lambda: ALARM not in health[-1]["alarms"], 90, "the alarm to clear")
            rig.wait_for(lambda: any(p.suffix == ".mcap" and p.stat().st_size > 50_000
                                     for p in set(tiny_fs.iterdir()) - first), 90,
                         "logging to resume into a new MCAP")
            assert gw.popen.poll() is None
        finally:
            rc = gw.stop()
        assert rc == 0, "".join(gw.err)[-1500:]
        c = health[-1]["counters"]
        print(f"\n[disk-full] gateway process: {len(wrenches)} wrenches published, "
              f"{c.get('divelog_lost_frames')} frames not logged while full, resumed "
              f"{c.get('divelog_resumes')}x")
        assert c["divelog_failures"] >= 1 and c["divelog_resumes"] >= 1
        assert "Traceback" not in "".join(gw.err)
    finally:
        sim.stop()
        session.close()
