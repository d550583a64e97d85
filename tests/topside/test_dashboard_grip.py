"""The grip on the top-side: the dashboard in real headless Chromium and the terminal
view, fed by a real gateway run (``gateway_tests.gripkit``: grasps whose shear passes
μ·fz and whose object falls while slipping) through the real assembler, pipeline and
Zenoh sink, published over a real router to ``seaskin-host monitor`` (its own process).

The page shows per finger the grasp state, a margin gauge, and the slip events as
vertical markers on the plots; ``/api/state`` and ``watch``'s table carry the same.
"""

from __future__ import annotations

import json
import threading
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from gateway_tests.gripkit import MU, Grasp, config_text, grasp_frames, paced, slip_model
from rich.console import Console
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.engine import build_engine
from seaskin_gateway.service import GatewayService
from seaskin_gateway.sinks.base import Sink
from seaskin_gateway.sinks.records import GripFormatter, PayloadFormatter, grip_mu
from seaskin_gateway.sinks.zenoh_sink import ZenohSink
from seaskin_host.topside.hub import Hub
from seaskin_host.topside.terminal import render
from seaskin_host.topside.view import build_view
from support import script

from .browser import dashboard, field_text, panel, wait_field
from .procs import Proc

VEHICLE = "rovgrip"
FINGERS = ("f0", "f1")
# a grasp every 2 s for 40 s (the feed stops when the test ends), so a page that opens
# late on a loaded machine still sees several
GRASPS = tuple(Grasp(400 + 1000 * k, 700 + 1000 * k, 950 + 1000 * k) for k in range(20))
N = 20300
HOLD_MARGIN = 1 - 0.1 / MU


class Feed:
    """The gateway: the service with a real Zenoh sink, fed the grasps at real time in
    a thread of its own."""

    def __init__(self, tmp: Path, router: str) -> None:
        model = slip_model(tmp / "model")
        (tmp / "gw.toml").write_text(config_text(model, vehicle=VEHICLE, fingers=FINGERS) + f"""
[zenoh]
connect = ["{router}"]
[mavlink]
enabled = false
""")
        cfg = load_gateway_config(tmp / "gw.toml")
        self.service = GatewayService(build_engine(cfg), None, [])
        self.service.sinks = [ZenohSink(cfg, self.service.handle_command)]
        self.frames = grasp_frames(nodes=range(len(FINGERS)), grasps=GRASPS, n=N)
        self.done = threading.Event()
        self.stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _feed(self, turn: list[Any]) -> None:
        if self.stop:
            raise StopIteration
        with self.service.lock:
            self.service.process_raw(turn)
            self.service.periodic(time.monotonic())

    def _run(self) -> None:
        try:
            paced(self.frames, self._feed)
        except StopIteration:
            pass
        finally:
            self.done.set()

    def close(self) -> None:
        self.stop = True
        self.done.wait(10)
        self.service.close()


@pytest.fixture(scope="module")
def monitor(router: str) -> Iterator[str]:
    with Proc([script("seaskin-host"), "monitor", "--mode", "client", "--connect", router,
               "--port", "0"]) as proc:
        yield proc.wait_for(r"dashboard: (http://\S+)", 30).group(1)


@pytest.fixture(scope="module")
def feed(tmp_path_factory: pytest.TempPathFactory, router: str, monitor: str,
         ) -> Iterator[Feed]:
    f = Feed(tmp_path_factory.mktemp("grip_dash"), router)
    f.thread.start()
    yield f
    f.close()


@pytest.mark.browser
@pytest.mark.slow  # 50–70 s on this loaded VM: 40 s of grasps generated, a real page
def test_gauge_state_and_slip_markers_from_real_grip_payloads(
        monitor: str, feed: Feed, artifacts: Path) -> None:
    with dashboard(monitor, len(FINGERS)) as page:
        for f in FINGERS:
            # holding: the gauge at the fixed-μ margin, green
            wait_field(page, VEHICLE, f, "grasp", "t === 'holding'", timeout_ms=8000)
            # read at one instant (the page moves on as the grasp does): the gauge's
            # value, its fill and its colour agree with the margin of the hold
            p = panel(VEHICLE, f)
            page.wait_for_function(
                f"""() => {{ const g = document.querySelector('{p} [data-field="margin_gauge"]');
                    if (!g) return false;
                    const m = parseFloat(g.dataset.value);
                    const w = parseFloat(g.querySelector('.fill').style.width);
                    const text = document.querySelector('{p} [data-field="margin"]').textContent;
                    return Math.abs(m - {HOLD_MARGIN}) < 0.01 && Math.abs(w - 100 * m) < 0.2
                        && Math.abs(parseFloat(text) - m) <= 0.0051
                        && g.classList.contains('ok'); }}""",
                timeout=6000)
            assert field_text(page, VEHICLE, f, "mu") == f"{MU:.2f}"
        # the slip: state, the gauge empty and red, the panel's alarm, at one instant
        p0 = panel(VEHICLE, "f0")
        page.wait_for_function(
            f"""() => {{ const q = (n) => document.querySelector('{p0} [data-field="' + n + '"]');
                const panel = document.querySelector('{p0}');
                return q('grasp').textContent === 'slipping' && q('margin').textContent === '0.00'
                    && q('margin_gauge').classList.contains('critical')
                    && parseFloat(q('margin_gauge').querySelector('.fill').style.width) === 0
                    && panel.dataset.alarms.split(',').includes('slip')
                    && panel.classList.contains('alarm'); }}""", timeout=6000)
        # the drop, then slip and drop markers on both plots
        page.wait_for_function(
            """() => window.seaskinGripEvents.filter(e => e.finger === 'f0')
                       .map(e => e.kind).join(',').includes('slip,dropped')""", timeout=4000)
        for plot in ("force", "torque"):
            sel = f'{p0} [data-plot="{plot}"]'
            page.wait_for_function(
                f"() => parseInt(document.querySelector('{sel}').dataset.markers) >= 2",
                timeout=4000)
        events = page.evaluate("window.seaskinGripEvents")
        slip_t = [e["sample_t"] for e in events if e["finger"] == "f0" and e["kind"] == "slip"]
        assert slip_t and all(isinstance(t, float) for t in slip_t)
        assert int(field_text(page, VEHICLE, "f0", "slips")) >= 1
        page.screenshot(path=str(artifacts / "dashboard_grip.png"), full_page=True)
        # /api/state carries the grasp and margin too
        with urllib.request.urlopen(monitor.rstrip("/") + "/api/state", timeout=5) as r:
            state = json.loads(r.read())
        fingers = {f["finger"]: f for v in state["vehicles"] if v["vehicle"] == VEHICLE
                   for f in v["fingers"]}
        assert set(fingers) == set(FINGERS)
        assert all(f["grasp"] in ("free", "contact", "holding", "slipping", "released",
                                  "dropped") for f in fingers.values())


class _Keep(Sink):
    def __init__(self) -> None:
        self.batches: list[WrenchBatch] = []
        self.events: list[Any] = []

    def on_grip(self, events: Any, mu: Any) -> None:
        self.events.extend(events)

    def on_wrenches(self, batch: WrenchBatch) -> None:
        self.batches.append(batch)


def test_terminal_view_shows_grasp_and_margin(tmp_path: Path) -> None:
    """The payloads a real run publishes, through the hub, as ``watch`` draws them."""
    model = slip_model(tmp_path / "model")
    (tmp_path / "gw.toml").write_text(config_text(model, vehicle=VEHICLE) +
                                      "[zenoh]\nenabled = false\n[mavlink]\nenabled = false\n")
    cfg = load_gateway_config(tmp_path / "gw.toml")
    service = GatewayService(build_engine(cfg), None, [])
    keep = _Keep()
    service.sinks = [keep]
    frames = grasp_frames(n=900)  # into the first grasp, shear still inside the cone
    service.process_raw(frames)
    batch = WrenchBatch.concat(keep.batches)
    hub = Hub()
    wrench = PayloadFormatter(VEHICLE, {0: ("f0", "")}, None).rows(batch, time.time())
    grip = GripFormatter(VEHICLE, {0: "f0"}, [0]).rows(batch, keep.events,
                                                       grip_mu(service.engine.pipeline.grip, 1))
    for (_, w, _), (_, g) in zip(wrench[:650], grip[:650], strict=True):
        assert hub.ingest(f"seaskin/{VEHICLE}/gripper/f0/wrench", w) is not None
        assert hub.ingest(f"seaskin/{VEHICLE}/gripper/f0/grip", g) is not None
    views = build_view(hub.snapshot(), hub.now())
    f0 = views[0].fingers[0]
    assert f0.grasp == "holding" and f0.margin == pytest.approx(HOLD_MARGIN, abs=0.01)
    console = Console(record=True, width=200)
    console.print(render(views))
    text = console.export_text()
    assert "grasp" in text and "margin" in text and "holding" in text
    assert f"{f0.margin:.2f} " + "█" * round(f0.margin * 10) in text
    # a slipping grasp is an alarm in the view
    for (_, w, _), (_, g) in zip(wrench[650:], grip[650:], strict=True):
        hub.ingest(f"seaskin/{VEHICLE}/gripper/f0/wrench", w)
        hub.ingest(f"seaskin/{VEHICLE}/gripper/f0/grip", g)
    f0 = build_view(hub.snapshot(), hub.now())[0].fingers[0]
    assert f0.grasp == "slipping" and f0.margin == 0.0 and "slip" in f0.alarms


def test_hub_never_decimates_a_grip_event_or_state_change(tmp_path: Path) -> None:
    model = slip_model(tmp_path / "model")
    (tmp_path / "gw.toml").write_text(config_text(model, vehicle=VEHICLE) +
                                      "[zenoh]\nenabled = false\n[mavlink]\nenabled = false\n")
    cfg = load_gateway_config(tmp_path / "gw.toml")
    service = GatewayService(build_engine(cfg), None, [])
    keep = _Keep()
    service.sinks = [keep]
    service.process_raw(grasp_frames(n=1300))
    batch = WrenchBatch.concat(keep.batches)
    rows = GripFormatter(VEHICLE, {0: "f0"}, [0]).rows(batch, keep.events, [MU])
    hub = Hub()
    for _, g in rows:  # one burst between two drains
        hub.ingest(f"seaskin/{VEHICLE}/gripper/f0/grip", g)
    drained = [m.payload for m in hub.drain()]
    kinds = [p["event"]["kind"] for p in drained if "event" in p]
    assert kinds == [e.kind for e in keep.events] == ["slip", "dropped"]
    states = [p["state"] for p in drained]
    changes = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    assert changes[:5] == ["free", "contact", "holding", "slipping", "dropped"]
    assert len(drained) < 30  # the rest is the latest, not 1,300 events
