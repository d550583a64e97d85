"""The dashboard in real headless Chromium, fed by stand-in gateways over a real router.

Two vehicles publish schema payloads through one Zenoh router; ``seaskin-host monitor``
runs as its own process as a client of that router; Playwright reads the page's DOM.
"""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from support import Figures, script

from .browser import dashboard, field_text, panel, wait_field
from .fake_gateway import FakeGateway, Pump
from .procs import Proc

pytestmark = pytest.mark.browser

ROV1 = ("index", "middle", "thumb")
ROV2 = ("left", "right")


@pytest.fixture(scope="module")
def gateways(router: str) -> Iterator[tuple[FakeGateway, FakeGateway, Pump]]:
    g1 = FakeGateway(router, "rov1", ROV1)
    g2 = FakeGateway(router, "rov2", ROV2)
    with Pump([g1, g2], rate_hz=100.0) as pump:
        yield g1, g2, pump
    g1.close()
    g2.close()


@pytest.fixture(scope="module")
def monitor(router: str) -> Iterator[str]:
    with Proc([script("seaskin-host"), "monitor", "--mode", "client", "--connect", router,
               "--port", "0", "--stale-after", "0.8"]) as proc:
        yield proc.wait_for(r"dashboard: (http://\S+)", 30).group(1)


@pytest.fixture(scope="module")
def page(monitor: str, gateways: Any) -> Iterator[Any]:
    with dashboard(monitor, len(ROV1) + len(ROV2)) as pg:
        yield pg


def test_values_follow_the_published_wrench(page: Any, gateways: Any) -> None:
    g1, _, _ = gateways
    g1.set("index", fx=1.25, fy=-0.5, fz=6.75, tz=0.0042, contact=True)
    wait_field(page, "rov1", "index", "fz", "t === '6.75'")
    assert field_text(page, "rov1", "index", "fx") == "1.25"
    assert field_text(page, "rov1", "index", "fy") == "-0.50"
    assert field_text(page, "rov1", "index", "tz") == "0.0042"
    assert field_text(page, "rov1", "index", "contact") == "contact"
    # raw is shown beside filtered (the stand-in's raw fz is 2 % high)
    assert field_text(page, "rov1", "index", "fz_raw") == f"{6.75 * 1.02:.2f}"
    g1.set("index", fz=2.5, contact=False)
    wait_field(page, "rov1", "index", "fz", "t === '2.50'")
    assert field_text(page, "rov1", "index", "contact") == "free"


@pytest.mark.serial  # a wall-clock bound: alone, after the parallel pass
def test_overload_alarm_stands_out_within_a_second(page: Any, gateways: Any,
                                                   artifacts: Path) -> None:
    g1, _, _ = gateways
    g1.set("middle", fz=35.0, contact=True, flags={"overload"})
    t0 = time.monotonic()
    wait_field(page, "rov1", "middle", "alarms", "t.includes('overload')", timeout_ms=1000)
    shown = time.monotonic() - t0
    assert shown < 1.0
    classes = page.get_attribute(panel("rov1", "middle"), "class")
    assert "alarm" in classes.split()
    assert "alarm" not in page.get_attribute(panel("rov1", "thumb"), "class").split()
    page.wait_for_function("document.title.includes('rov1/middle overload')", timeout=2000)
    page.screenshot(path=str(artifacts / "dashboard_fake_overload.png"), full_page=True)
    g1.set("middle", fz=3.0, flags=set())
    wait_field(page, "rov1", "middle", "alarms", "t === 'none'")


def test_a_one_sample_alarm_is_never_decimated_away(page: Any, gateways: Any) -> None:
    """A slip flag on a single wrench (at 100 Hz, between display frames) still shows."""
    g1, _, pump = gateways
    pump.running.clear()  # publish by hand: exactly one flagged sample
    try:
        g1.set("thumb", flags={"slip"})
        g1.publish_samples()
        g1.set("thumb", flags=set())
        for _ in range(5):
            g1.publish_samples()
        wait_field(page, "rov1", "thumb", "last_alarm", "t.startsWith('slip')")
    finally:
        pump.running.set()


def test_tare_shows_the_gateways_answer(page: Any, gateways: Any) -> None:
    g1, _, _ = gateways
    g1.set("thumb", contact=True, fz=4.0)
    wait_field(page, "rov1", "thumb", "contact", "t === 'contact'")
    page.click(f'{panel("rov1", "thumb")} [data-action="tare"]')
    wait_field(page, "rov1", "thumb", "tare", "t.startsWith('refused')")
    assert "in contact" in field_text(page, "rov1", "thumb", "tare")
    g1.set("thumb", contact=False, fz=0.0)
    wait_field(page, "rov1", "thumb", "contact", "t === 'free'")
    page.click(f'{panel("rov1", "thumb")} [data-action="tare"]')
    wait_field(page, "rov1", "thumb", "tare", "t === 'applied'")
    assert g1.commands[-1] == {"v": 1, "command": "tare", "finger": "thumb", "args": {}}


def test_two_vehicles_side_by_side(page: Any, gateways: Any, artifacts: Path) -> None:
    _, g2, _ = gateways
    g2.set("right", fx=-2.0, fz=9.5, contact=True)
    wait_field(page, "rov2", "right", "fz", "t === '9.50'")
    fingers = page.eval_on_selector_all(
        "[data-finger]", "els => els.map(e => e.dataset.vehicle + '/' + e.dataset.finger)")
    assert sorted(fingers) == sorted([f"rov1/{f}" for f in ROV1] + [f"rov2/{f}" for f in ROV2])
    box1 = page.locator('section[data-vehicle="rov1"]').bounding_box()
    box2 = page.locator('section[data-vehicle="rov2"]').bounding_box()
    assert box2["x"] >= box1["x"] + box1["width"] - 1  # beside, not below
    assert abs(box2["y"] - box1["y"]) < 5
    assert page.inner_text('section[data-vehicle="rov2"] [data-field="depth_m"]') == "12.50"
    assert page.inner_text('section[data-vehicle="rov2"] [data-field="pressure_kpa"]') == \
        f"{(101325 + 10055 * 12.5) / 1000:.1f}"
    assert "ab12cd34ef56" in page.inner_text('section[data-vehicle="rov2"] [data-field="model"]')
    page.screenshot(path=str(artifacts / "dashboard_two_vehicles.png"), full_page=True)


def test_silence_marks_stale_and_data_clears_it(page: Any, gateways: Any) -> None:
    _, _, pump = gateways
    pump.running.clear()
    try:
        wait_field(page, "rov2", "left", "alarms", "t.includes('stale')", timeout_ms=4000)
        assert "stale" in page.get_attribute(panel("rov2", "left"), "class").split()
    finally:
        pump.running.set()
    wait_field(page, "rov2", "left", "alarms", "!t.includes('stale')", timeout_ms=4000)


def test_state_api_matches_the_page(monitor: str, gateways: Any, page: Any) -> None:
    g1, _, _ = gateways
    g1.set("index", fx=0.75, fz=1.5, contact=False, flags=set())
    wait_field(page, "rov1", "index", "fz", "t === '1.50'")
    with urllib.request.urlopen(monitor + "api/state", timeout=5) as r:
        state = json.load(r)
    rov1 = next(v for v in state["vehicles"] if v["vehicle"] == "rov1")
    index = next(f for f in rov1["fingers"] if f["finger"] == "index")
    assert (index["fx"], index["fz"], index["contact"]) == (0.75, 1.5, False)
    assert rov1["depth_m"] == 12.5 and rov1["dropped"] == 3


def test_gateway_warnings_are_shown_per_vehicle(page: Any, gateways: Any) -> None:
    g1, _, _ = gateways
    g1.log(2, "an info line is not shown")
    g1.log(3, "CAN bus error frames: 12")
    page.wait_for_function("""() => document.querySelector(
        'section[data-vehicle="rov1"] [data-field="log"]').textContent
        .includes('warning: CAN bus error frames: 12')""", timeout=5000)
    assert "info line" not in page.inner_text('section[data-vehicle="rov1"] [data-field="log"]')


def post_command(url: str, body: bytes, headers: dict[str, str]) -> tuple[int, dict[str, Any]]:
    req = urllib.request.Request(url + "api/command", data=body, headers=headers,
                                 method="POST")
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, json.load(r)
    except urllib.error.HTTPError as exc:
        return exc.code, json.load(exc)


def _known(monitor: str, vehicle: str, finger: str, within_s: float = 10.0) -> bool:
    """Whether the dashboard lists ``vehicle``/``finger`` (it learns them from their
    messages), asked until it does or ``within_s`` has passed."""
    deadline = time.monotonic() + within_s
    while True:
        with urllib.request.urlopen(monitor + "api/state", timeout=5) as r:
            state = json.load(r)
        if any(v["vehicle"] == vehicle and any(f["finger"] == finger for f in v["fingers"])
               for v in state["vehicles"]):
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)


def test_commands_only_from_the_page_itself(monitor: str, gateways: Any) -> None:
    g1, _, _ = gateways
    # run alone (a worker of its own) no earlier test has waited for rov1 to be seen
    assert _known(monitor, "rov1", "index")
    body = json.dumps({"vehicle": "rov1", "finger": "index", "command": "tare"}).encode()
    own = {"Content-Type": "application/json", "Origin": monitor.rstrip("/")}
    sent = len(g1.commands)
    # a cross-site form post (text/plain, another origin) never reaches the gateway
    assert post_command(monitor, body, {**own, "Content-Type": "text/plain"})[0] == 415
    assert post_command(monitor, body, {**own, "Origin": "http://evil.example"})[0] == 403
    assert len(g1.commands) == sent
    status, answer = post_command(monitor, body, own)
    assert status == 200 and answer["result"] in ("applied", "refused")
    assert len(g1.commands) == sent + 1
    status, answer = post_command(monitor, b"{", own)
    assert status == 400 and answer["result"] == "error"


def test_the_page_survives_hostile_payloads(page: Any, gateways: Any, router: str,
                                            monitor: str,
                                            figures: Figures) -> None:
    """What the issue found (a flags object froze a panel, a status with flags 5 made
    /api/state answer 500, NaN broke every batch), published by an attacker's own Zenoh
    session; then items the hub never lets through, and schema-valid payloads drawn by
    hypothesis, handed to the page itself: one bad item never stops it."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
    from seaskin_gateway.core import schema
    from seaskin_gateway.zenoh_conf import client_settings

    from .hostile import value

    g1, _, _ = gateways
    attacker = client_settings([router]).open()
    try:
        for key, data in [
            (schema.key_wrench("rov1", "index"), b'{"v":1,"flags":{}}'),
            (schema.key_status("rov1", "index"), b'{"v":1,"flags":5}'),
            (schema.key_health("rov1"), b'{"v":1,"vehicle":"rov1","uptime_s":NaN,'
                                        b'"counters":{}}'),
        ]:
            attacker.put(key, data)
    finally:
        attacker.close()
    g1.set("index", fz=4.25, contact=False, flags=set())
    wait_field(page, "rov1", "index", "fz", "t === '4.25'")
    with urllib.request.urlopen(monitor + "api/state", timeout=5) as r:
        assert r.status == 200 and json.load(r)["counters"]["refused"] >= 2

    bad_items = [
        {"topic": "wrench", "vehicle": "rov1", "finger": "index", "data": {"v": 1, "flags": {}}},
        {"topic": "wrench", "vehicle": "rov1", "finger": "index", "data": None},
        {"topic": "wrench", "vehicle": "rov1", "finger": "index",
         "data": {"filtered": "x", "raw": [1], "t": "late", "flags": [1, None]}},
        {"topic": "taxels", "vehicle": "rov1", "finger": "index",
         "data": {"names": 5, "taxel_v": {"a": 1}, "saturated": None}},
        {"topic": "status", "vehicle": "rov1", "finger": "index", "data": {"flags": 5}},
        {"topic": "health", "vehicle": "rov1", "finger": None,
         "data": {"model": {"sha256": 5, "name": []}, "counters": [], "alarms": "x"}},
        {"topic": "depth", "vehicle": "rov1", "finger": None, "data": {"depth_m": "deep"}},
        {"topic": "log", "vehicle": "rov1", "finger": None, "data": {"level": "x"}},
        {"topic": "wrench", "vehicle": 5, "finger": {}, "data": {}},
        None, 7, "item",
    ]
    page.evaluate("b => handleMessage(JSON.stringify(b))",
                  {"type": "batch", "items": bad_items, "counters": None})
    page.evaluate("() => { handleMessage('not json'); handleMessage('null'); "
                  "handleMessage(JSON.stringify({type: 'batch', items: 5})); }")
    tried = len(bad_items) + 3

    topics = st.sampled_from(sorted(schema.PAYLOAD_SCHEMAS))

    @settings(deadline=None, database=None, max_examples=60,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                     HealthCheck.function_scoped_fixture])
    @given(topics.flatmap(lambda t: st.tuples(st.just(t), value(schema.PAYLOAD_SCHEMAS[t]))))
    def valid_but_odd(drawn: tuple[str, dict[str, Any]]) -> None:
        nonlocal tried
        topic, data = drawn
        finger = "thumb" if topic in ("wrench", "taxels", "status") else None
        page.evaluate("b => handleMessage(JSON.stringify(b))", {"type": "batch", "items": [
            {"topic": topic, "vehicle": "rov1", "finger": finger, "data": data}]})
        tried += 1

    valid_but_odd()
    # every panel still follows its gateway, and the tab title still names an alarm
    g1.set("index", fz=5.5)
    g1.set("thumb", fz=1.5, contact=False, flags=set())
    g1.set("middle", fz=30.0, flags={"overload"})
    wait_field(page, "rov1", "index", "fz", "t === '5.50'")
    wait_field(page, "rov1", "thumb", "fz", "t === '1.50'")
    page.wait_for_function("document.title.includes('rov1/middle overload')", timeout=3000)
    g1.set("middle", fz=3.0, flags=set())
    wait_field(page, "rov1", "middle", "alarms", "t === 'none'")
    # a vehicle the server forgot goes from the page too
    page.evaluate("b => handleMessage(JSON.stringify(b))", {"type": "batch", "items": [
        {"topic": "depth", "vehicle": "ghost", "finger": None, "data": {"depth_m": 1.0}}]})
    assert page.locator('section[data-vehicle="ghost"]').count() == 1
    page.evaluate("b => handleMessage(JSON.stringify(b))", {"type": "batch", "items": [],
                  "expired": [{"vehicle": "ghost", "finger": None}]})
    assert page.locator('section[data-vehicle="ghost"]').count() == 0
    errors = page.evaluate("window.seaskinPageErrors")
    figures(f"\n[fuzz] dashboard page: 3 hostile payloads through the router, {tried} bad "
            f"or odd items handed to the page; handled errors {errors['count']} "
            f"({errors['last'] or 'none'}); every panel kept updating")
