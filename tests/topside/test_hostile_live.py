"""Hostile publishers on the plain router against a real ``seaskin-host monitor``.

A separate Zenoh session (an attacker's) publishes through a real router what
``hostile.py`` draws from every payload schema, beside a stand-in gateway publishing
real wrenches; a strict WebSocket client (it takes only strict JSON, and checks every
item against its schema, as the page relies on) reads the dashboard the whole time.
Every hostile message is counted by the monitor as what it is, nothing invalid reaches
the client, and the real wrenches keep arriving. Figures are printed.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Iterator
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from seaskin_gateway.core import schema
from seaskin_gateway.zenoh_conf import client_settings
from support import Figures, script

from .attack import StrictReader, request
from .fake_gateway import FakeGateway, Pump
from .hostile import messages, verdict
from .procs import Proc


@pytest.fixture(scope="module")
def gateway(router: str) -> Iterator[FakeGateway]:
    g = FakeGateway(router, "rov1", ("f0", "f1"))
    with Pump([g], rate_hz=100.0):
        yield g
    g.close()


@pytest.fixture(scope="module")
def monitor(router: str, gateway: FakeGateway) -> Iterator[str]:
    with Proc([script("seaskin-host"), "monitor", "--mode", "client", "--connect", router,
               "--port", "0"]) as proc:
        yield proc.wait_for(r"dashboard: (http://\S+)", 30).group(1)


@pytest.fixture(scope="module")
def attacker(router: str) -> Iterator[Any]:
    session = client_settings([router]).open()
    yield session
    session.close()


def put(session: Any, key: str, data: bytes) -> bool:
    """Publish reliably (blocking, not dropped under congestion); False if Zenoh itself
    refuses the key (``*``, ``$``, ``?``, ``#``, an empty chunk)."""
    import zenoh

    try:
        session.put(key, data, congestion_control=zenoh.CongestionControl.BLOCK)
    except (zenoh.ZError, ValueError):
        return False
    return True


def counters(url: str) -> dict[str, Any]:
    status, state, _ = request(url, "GET", "/api/state")
    assert status == 200
    return dict(state["counters"])


def real_wrench_arrives(reader: StrictReader, gateway: FakeGateway, fz: float) -> bool:
    gateway.set("f0", fz=fz)
    return reader.wait(lambda r: r.latest.get(("rov1", "f0"), {}).get("filtered", {})
                       .get("fz") == fz, 10)


def test_nan_health_at_50_hz_does_not_cut_real_wrenches(
        monitor: str, gateway: FakeGateway, attacker: Any,
        figures: Figures) -> None:
    nan_health = (b'{"v":1,"vehicle":"rov1","uptime_s":NaN,"counters":{},"rates_hz":{},'
                  b'"latency_ms":{},"model":{}}')
    key = schema.key_health("rov1")
    stop = threading.Event()
    sent = 0

    def flood() -> None:
        nonlocal sent
        while not stop.wait(0.02):  # 50 Hz, as in the issue
            put(attacker, key, nan_health)
            sent += 1

    with StrictReader(monitor) as reader:
        before = reader.wrenches[("rov1", "f0")]
        thread = threading.Thread(target=flood, daemon=True)
        t0 = time.monotonic()
        thread.start()
        try:
            assert real_wrench_arrives(reader, gateway, 7.25)
            assert real_wrench_arrives(reader, gateway, 2.5)
            reader.wait(lambda r: time.monotonic() - t0 > 3, 5)  # 3 s of flood at least
            status, state, _ = request(monitor, "GET", "/api/state")
        finally:
            stop.set()
            thread.join(5)
        during = reader.wrenches[("rov1", "f0")] - before
        elapsed = time.monotonic() - t0
        assert reader.not_strict == [], reader.not_strict[:3]
        assert reader.invalid == []
    assert status == 200 and isinstance(state, dict), state  # strict JSON
    assert counters(monitor)["bad_payloads"] >= sent - 5  # each NaN message refused
    figures(f"\n[fuzz] top-side NaN health flood: {sent} messages at 50 Hz over "
            f"{elapsed:.1f} s; a strict client got {during / elapsed:.0f} real f0 "
            f"wrenches/s, every message strict JSON")


def test_hostile_payloads_from_every_schema_are_counted_and_never_reach_the_page(
        monitor: str, gateway: FakeGateway, attacker: Any,
        figures: Figures) -> None:
    expected = Counter[str]()
    unpublishable = 0
    with StrictReader(monitor) as reader:
        base = counters(monitor)
        t0 = time.monotonic()

        @settings(deadline=None, database=None, max_examples=400,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
        @given(messages())
        def publish(message: tuple[str, bytes]) -> None:
            nonlocal unpublishable
            key, data = message
            if put(attacker, key, data):
                expected[verdict(key, data)] += 1
            else:
                unpublishable += 1

        publish()
        names = {"refused": "refused", "bad": "bad_payloads", "foreign": "foreign_keys"}

        def seen() -> dict[str, int]:
            now = counters(monitor)
            return {v: now[n] - base[n] for v, n in names.items()}

        deadline = time.monotonic() + 30
        while seen() != {v: expected[v] for v in names} and time.monotonic() < deadline:
            time.sleep(0.2)  # polling the monitor's counters: no event to await
        assert seen() == {v: expected[v] for v in names}, counters(monitor)["last_refusal"]
        assert real_wrench_arrives(reader, gateway, 3.75)
        status, state, _ = request(monitor, "GET", "/api/state")
        assert status == 200 and isinstance(state, dict), state  # strict JSON
        assert reader.not_strict == [], reader.not_strict[:3]
        assert reader.invalid == [], reader.invalid[:3]
        got = reader.messages
    figures(f"\n[fuzz] top-side hostile payloads: {sum(expected.values())} published "
            f"through the router to the monitor ({', '.join(f'{k} {v}' for k, v in sorted(expected.items()))}; "  # noqa: E501
            f"{unpublishable} keys Zenoh itself refused), counted exactly; a strict client "
            f"read {got} messages, all strict JSON and schema-valid; "
            f"{time.monotonic() - t0:.1f} s")

