"""The monitor's state stays bounded under junk and stalled pages, and SIGTERM works.

A real ``seaskin-host monitor`` (``--expire-after 3 --client-timeout 3``) beside a
stand-in gateway, attacked from a separate Zenoh session with 10,000 junk keys (2,000
fake vehicles × 5 fingers) and 600 log messages of 8 kB, while 100 WebSocket
clients connect and never read. Its RSS (``/proc/PID/status``) grows by at most
:data:`PEAK_MB` more than a bare Zenoh subscriber's (``bare_subscriber.py``, the same
flood, the same run) during the attack, and keeps at most :data:`AFTER_MB` more once
the clients went and the junk expired; a good page keeps receiving real wrenches;
SIGTERM under a flood ends it at once. Figures are printed.

What bounds that shutdown is checked on its own: a closed hub takes nothing more (Zenoh
callbacks in flight during a shutdown return at once), and the shutdown deadline ends
a process even while one of its threads holds the GIL (where no Python timer can run).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from seaskin_gateway.core import schema
from seaskin_gateway.zenoh_conf import client_settings
from seaskin_host.topside.hub import Hub
from support import Figures, script

from .attack import StrictReader, origin, request, rss_mb, ws_handshake
from .fake_gateway import FakeGateway, Pump
from .procs import Proc
from .test_hostile_live import put, real_wrench_arrives

# RSS growth over the pre-attack figure, beyond what a bare Zenoh subscriber of the same
# router grows by in the same run (Zenoh's own buffers: ~20 MB for this flood, kept):
PEAK_MB = 25.0  # during the attack
AFTER_MB = 12.0  # once the stalled clients went and the junk expired
STALLED = 100
JUNK_VEHICLES, JUNK_FINGERS = 2000, 5
LOG_FLOOD = 600  # 8 kB each, paced at ~300/s (a faster burst grows Zenoh's own buffers:
# a bare zenoh-python subscriber takes 39 MB more for 3000 of them in 1.2 s, and keeps it)


def test_a_closed_hub_takes_nothing_and_calls_no_alarm() -> None:
    hub = Hub()
    alarms: list[None] = []
    hub.on_alarm = lambda: alarms.append(None)
    assert hub.ingest(schema.key_wrench("rov1", "f0"), junk_wrench("rov1", "f0", 1))
    assert len(alarms) == 1 and hub.counters().received == 1
    hub.close()
    assert hub.ingest(schema.key_wrench("rov1", "f0"), junk_wrench("rov1", "f0", 2)) is None
    assert hub.ingest("seaskin/rov2/gripper/f0/wrench", b"{") is None
    after = hub.counters()
    assert (after.received, after.bad_payloads, after.vehicles) == (1, 0, 1)
    assert len(alarms) == 1


def test_the_shutdown_deadline_ends_a_process_whose_gil_is_held() -> None:
    # The main thread sits in one regular-expression match (hours of backtracking) that
    # never lets the GIL go: a Python timer (exit 3) cannot run; the deadline can.
    child = subprocess.run(
        [sys.executable, "-c", "import os, re, threading\n"
         "from seaskin_host.topside.monitor import arm_shutdown_deadline\n"
         "threading.Timer(0.2, os._exit, (3,)).start()\n"
         "arm_shutdown_deadline(0.5)\n"
         "re.match(r'(a+)+$', 'a' * 64 + 'b')\n"],
        capture_output=True, text=True, timeout=15)
    assert child.returncode == 1, child.stderr
    assert "Timeout (0:00:00.500000)!" in child.stderr
    assert "in match" in child.stderr  # where it was: every thread's stack is written


def junk_wrench(vehicle: str, finger: str, seq: int) -> bytes:
    return schema.dumps(schema.wrench_payload(
        vehicle=vehicle, finger=finger, node=0, seq=seq, t=seq / 500, t_pub=time.time(),
        raw=(0, 0, 1, 0), filtered=(0, 0, 1, 0), flags=["overload"], contact=True))


def log_message(i: int) -> bytes:
    return schema.dumps({"v": 1, "timestamp": {"sec": int(time.time()), "nsec": 0},
                         "level": 4, "message": f"{i} " + "x" * 8000, "name": "attacker"})


class Sampler:
    """The peak RSS of a process, sampled every 0.1 s in a thread."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.peak = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(0.1):  # a sampling clock: nothing to await
            self.peak = max(self.peak, rss_mb(self.pid))

    def __enter__(self) -> Sampler:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join(5)


def state(url: str) -> dict[str, Any]:
    status, body, _ = request(url, "GET", "/api/state")
    assert status == 200 and isinstance(body, dict), body  # strict JSON, never a 500
    return body


def wait_state(url: str, test: Any, timeout: float = 30.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        s = state(url)
        if test(s) or time.monotonic() > deadline:
            return s
        time.sleep(0.2)  # polling an HTTP endpoint: no event to await


@pytest.fixture
def gateway(router: str) -> Iterator[FakeGateway]:
    g = FakeGateway(router, "rov1", ("f0", "f1"))
    with Pump([g], rate_hz=100.0):
        yield g
    g.close()


@pytest.mark.serial  # a wall-clock bound: alone, after the parallel pass
def test_memory_stays_bounded_under_junk_and_stalled_clients_then_falls_back(
        router: str, gateway: FakeGateway, figures: Figures) -> None:
    attacker = client_settings([router]).open()
    monitor = Proc([script("seaskin-host"), "monitor", "--mode", "client", "--connect",
                    router, "--port", "0", "--expire-after", "3", "--client-timeout", "3"])
    bare = Proc([sys.executable, str(Path(__file__).with_name("bare_subscriber.py")), router])
    stalled: list[Any] = []
    try:
        url = monitor.wait_for(r"dashboard: (http://\S+)", 30).group(1)
        bare.wait_for("ready", 30)
        pid = monitor.popen.pid
        with StrictReader(url) as reader:
            assert real_wrench_arrives(reader, gateway, 1.25)
            for _ in range(3):
                state(url)
            before, bare_before = rss_mb(pid), rss_mb(bare.popen.pid)
            with Sampler(pid) as sampler, Sampler(bare.popen.pid) as bare_sampler:
                statuses = []
                for _ in range(STALLED):
                    status, sock = ws_handshake(url, {"Origin": origin(url)}, rcvbuf=4096)
                    statuses.append(status)
                    stalled.append(sock)
                t0 = time.monotonic()
                for i in range(JUNK_VEHICLES):
                    for f in range(JUNK_FINGERS):
                        put(attacker, schema.key_wrench(f"junk{i}", f"f{f}"),
                            junk_wrench(f"junk{i}", f"f{f}", i))
                for i in range(LOG_FLOOD):
                    put(attacker, schema.key_log("rov1"), log_message(i))
                    if i % 10 == 9:
                        time.sleep(0.033)  # pacing a publisher
                flood_s = time.monotonic() - t0
                during = state(url)
                assert real_wrench_arrives(reader, gateway, 6.5)  # a good page still served
                cut = wait_state(url, lambda s: s["monitor"]["clients_dropped"] >=
                                 statuses.count(101))
            peak, bare_peak = sampler.peak, bare_sampler.peak
            for sock in stalled:
                sock.close()
            stalled.clear()
            after_state = wait_state(url, lambda s: s["counters"]["vehicles"] == 1)
            bare_after = rss_mb(bare.popen.pid)
            deadline = time.monotonic() + 10  # freed heap goes back within a second or so
            while True:
                after = rss_mb(pid)
                if after - before - (bare_after - bare_before) < AFTER_MB or \
                        time.monotonic() > deadline:
                    break
                time.sleep(0.2)  # sampling memory: no event to await
            assert real_wrench_arrives(reader, gateway, 2.0)
            assert reader.not_strict == [] and reader.invalid == []
        accepted = statuses.count(101)
        figures(f"\n[bounds] monitor RSS {before:.1f} MB before; peak {peak:.1f} MB with "
                f"{JUNK_VEHICLES * JUNK_FINGERS} junk keys, {LOG_FLOOD} 8 kB logs "
                f"(sent in {flood_s:.1f} s) and {STALLED} stalled clients ({accepted} "
                f"let in, {statuses.count(503)} refused, "
                f"{cut['monitor']['clients_dropped']} cut); {after:.1f} MB after; "
                f"vehicles refused {during['counters']['vehicles_refused']}, "
                f"events dropped {during['counters']['events_dropped']}, "
                f"keys expired {after_state['counters']['expired_keys']}; a bare Zenoh "
                f"subscriber {bare_before:.1f} → peak {bare_peak:.1f} → {bare_after:.1f} MB")
        assert accepted + statuses.count(503) == STALLED
        assert statuses.count(503) >= STALLED - 32
        assert during["counters"]["vehicles"] <= 16
        assert during["counters"]["vehicles_refused"] > 0
        assert [v["vehicle"] for v in during["vehicles"]].count("rov1") == 1
        assert cut["monitor"]["clients_dropped"] >= accepted
        assert [v["vehicle"] for v in after_state["vehicles"]] == ["rov1"]
        zenoh_peak, zenoh_kept = bare_peak - bare_before, bare_after - bare_before
        assert peak - before - zenoh_peak < PEAK_MB, (before, peak, zenoh_peak)
        assert after - before - zenoh_kept < AFTER_MB, (before, after, zenoh_kept)

        # SIGTERM while a flood is coming in: the monitor ends at once, cleanly
        stop = threading.Event()

        def flood() -> None:
            i = 0
            while not stop.is_set() and i < 200_000:  # bounded
                put(attacker, schema.key_wrench(f"late{i % 5000}", "f0"),
                    junk_wrench(f"late{i % 5000}", "f0", i))
                i += 1

        thread = threading.Thread(target=flood, daemon=True)
        thread.start()
        try:
            state(url)
            t0 = time.monotonic()
            monitor.popen.send_signal(signal.SIGTERM)
            try:
                code = monitor.popen.wait(15)
            except subprocess.TimeoutExpired:
                pytest.fail("the monitor ignored SIGTERM under a flood for 15 s")
            figures(f"[bounds] SIGTERM under a flood: exited {code} in "
                    f"{time.monotonic() - t0:.2f} s")
            assert code == 0, "\n".join(monitor.drain()[-80:])
        finally:
            stop.set()
            thread.join(10)
    finally:
        for sock in stalled:
            sock.close()
        monitor.stop()
        bare.stop()
        attacker.close()
