"""The grip stage's outputs, from a real gateway run: two grasps whose shear passes μ·fz
and whose object falls while slipping (``gripkit``), through the real assembler,
pipeline (the ONNX model, baseline, contact, filter, the grip stage) and the service's
sinks, paced at real time:

* Zenoh (a client of a real router, multicast scouting off): ``…/<finger>/grip`` on every
  sample, each valid against ``PAYLOAD_SCHEMAS["grip"]`` (``jsonschema``), the grip
  events on the samples they happened on;
* MAVLink over UDP on loopback: ``<finger>_gm`` at the MAVLink rate (NaN without a
  grasp), one slip STATUSTEXT per onset within ``alarm_interval_s`` and none from the
  old shear rule;
* the dive log's MCAP read back by the ``mcap`` reader (CRCs checked): a grip channel per
  finger on the live key with the grip schema, every message valid.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import can
import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core import schema
from seaskin_gateway.core.alarms import AlarmEdges
from seaskin_gateway.core.grip import GripEvent
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.engine import build_engine
from seaskin_gateway.service import GatewayService
from seaskin_gateway.sinks.base import Sink
from seaskin_gateway.sinks.divelog import DiveLog
from seaskin_gateway.sinks.mavlink_sink import MavlinkSink, grip_margin_name
from seaskin_gateway.sinks.records import GripFormatter, grip_mu, wrench_rows
from seaskin_gateway.sinks.zenoh_sink import ZenohSink
from seaskin_gateway.zenoh_conf import client_settings
from support import free_port, free_udp_port, script, stop_process, wait_port

from gateway_tests.gripkit import (
    GRASPS,
    MU,
    N_SAMPLES,
    RATE_HZ,
    T0,
    config_text,
    grasp_frames,
    paced,
    slip_model,
)
from gateway_tests.gwkit import Gcs
from gateway_tests.live import wait_for

VEHICLE = "rovgrip"
FINGERS = ("f0", "thumb_l")  # a name longer than 7: its MAVLink name is cut
GRIP = schema.PAYLOAD_SCHEMAS["grip"]
SLOW_INTERVAL_S = 1.0  # the drop 0.5 s after each onset falls within it; the next onset not


class Keep(Sink):
    """What the service hands its sinks: batches, grip events and μ, alarms."""

    def __init__(self) -> None:
        self.batches: list[WrenchBatch] = []
        self.events: list[GripEvent] = []
        self.mu: list[float] = []
        self.alarms: list[Any] = []

    def on_grip(self, events: Any, mu: Any) -> None:
        self.events.extend(events)
        self.mu = list(mu)

    def on_wrenches(self, batch: WrenchBatch) -> None:
        self.batches.append(batch)

    def on_alarm(self, alarm: Any) -> None:
        self.alarms.append(alarm)


@dataclasses.dataclass
class Run:
    keep: Keep
    batch: WrenchBatch
    grip: dict[str, list[dict[str, Any]]]  # finger → Zenoh grip payloads
    slow: Gcs  # alarm_interval_s = SLOW_INTERVAL_S
    fast: Gcs  # alarm_interval_s = 0.05
    mcap: Path
    wall_s: float  # how long the paced feed took


@pytest.fixture(scope="module")
def router() -> Iterator[str]:
    """A Zenoh router (``seaskin-gateway router``) in its own process, for the module."""
    p = free_port()
    endpoint = f"tcp/127.0.0.1:{p}"
    proc = subprocess.Popen([script("seaskin-gateway"), "router", "--listen", endpoint],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_port(p, proc)
        yield endpoint
    finally:
        stop_process(proc)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, router: str) -> Iterator[Run]:
    tmp = tmp_path_factory.mktemp("grip_out")
    model = slip_model(tmp / "model")
    slow_port, fast_port = free_udp_port(), free_udp_port()
    (tmp / "gw.toml").write_text(config_text(model, vehicle=VEHICLE, fingers=FINGERS) + f"""
[zenoh]
connect = ["{router}"]
congestion = "block"  # this test checks every sample: lossless
grip_rate_hz = 0  # and unthinned (test_grip_thinner checks the thinning)
[mavlink]
url = "udpout:127.0.0.1:{slow_port}"
rate_hz = 20.0
alarm_interval_s = {SLOW_INTERVAL_S}
[divelog]
folder = "{tmp / 'divelog'}"
""")
    cfg = load_gateway_config(tmp / "gw.toml")
    fast_cfg = dataclasses.replace(cfg, mavlink=dataclasses.replace(
        cfg.mavlink, url=f"udpout:127.0.0.1:{fast_port}", alarm_interval_s=0.05))
    slow, fast = Gcs(slow_port), Gcs(fast_port)
    got: dict[str, list[dict[str, Any]]] = {f: [] for f in FINGERS}
    lock = threading.Lock()
    session = client_settings([router]).open()

    def on_grip(sample: Any) -> None:
        finger = str(sample.key_expr).split("/")[3]
        with lock:
            got[finger].append(json.loads(sample.payload.to_bytes()))

    sub = session.declare_subscriber(f"seaskin/{VEHICLE}/gripper/*/grip", on_grip)
    keep = Keep()
    engine = build_engine(cfg)
    service = GatewayService(engine, None, [])
    zs = ZenohSink(cfg, service.handle_command)
    divelog = DiveLog(cfg)
    sinks = [keep, zs, MavlinkSink(cfg, service.handle_command),
             MavlinkSink(fast_cfg, service.handle_command), divelog]
    service.sinks = sinks
    frames = grasp_frames(nodes=range(len(FINGERS)))

    def feed(turn: list[Any]) -> None:
        msgs = [can.Message(timestamp=t, arbitration_id=fid, data=data, is_extended_id=False)
                for t, fid, _, data in turn]
        with service.lock:
            service.process(msgs)
            service.periodic(time.monotonic())

    try:
        t_start = time.monotonic()
        paced(frames, feed)  # real time: the MAVLink rate and rate limit run on the clock
        wall_s = time.monotonic() - t_start
        n = N_SAMPLES
        wait_for(lambda: all(len(got[f]) >= n for f in FINGERS), 20, "every grip sample")
        wait_for(lambda: len(fast.of("STATUSTEXT")) >= 4 * len(FINGERS), 5, "slip texts")
        service.close()
        yield Run(keep, WrenchBatch.concat(keep.batches), got, slow, fast, divelog.mcap_path,
                  wall_s)
    finally:
        sub.undeclare()
        session.close()
        slow.close()
        fast.close()


def _t_of(i: int) -> float:
    return T0 + i / RATE_HZ


# -- Zenoh ---------------------------------------------------------------------------
def test_every_sample_has_a_valid_grip_payload_on_its_key(run: Run) -> None:
    validator = jsonschema.Draft202012Validator(GRIP)
    for k, f in enumerate(FINGERS):
        payloads = run.grip[f]
        assert len(payloads) == N_SAMPLES  # every sample, none twice
        for p in payloads:
            validator.validate(p)
        assert {p["finger"] for p in payloads} == {f}
        assert {p["node"] for p in payloads} == {k}
        assert {p["mu"] for p in payloads} == {MU}
        rows = run.batch.node == k
        assert [p["seq"] for p in payloads] == (run.batch.seq[rows]).tolist()
        state = [schema.GRASP_STATES[s] for s in run.batch.grip.state[rows].tolist()]
        assert [p["state"] for p in payloads] == state
        margin = run.batch.grip.margin[rows]
        got = np.array([np.nan if p["margin"] is None else p["margin"] for p in payloads])
        np.testing.assert_array_equal(got, margin)


def test_grasp_states_and_margin_follow_the_grasp(run: Run) -> None:
    p = {round((x["t"] - T0) * RATE_HZ): x for x in run.grip["f0"]}
    g = GRASPS[0]
    assert p[g.on - 50]["state"] == "free" and p[g.on - 50]["margin"] is None
    hold = p[g.ramp - 10]  # shear 0.1·fz, μ 0.8: margin 1 − 0.1/0.8
    assert hold["state"] == "holding" and hold["slip"] == "none"
    assert hold["margin"] == pytest.approx(1 - 0.1 / MU, abs=0.01)
    late = p[g.off - 5]
    assert late["state"] == "slipping" and late["slip"] == "gross" and late["margin"] == 0


def test_grip_events_ride_on_their_samples(run: Run) -> None:
    for k, f in enumerate(FINGERS):
        with_event = [(x["t"], x["event"]) for x in run.grip[f] if "event" in x]
        want = [(e.t, {"kind": e.kind, "mode": e.mode}) for e in run.keep.events
                if e.finger == k]
        assert with_event == want
        kinds = [e["kind"] for _, e in with_event]
        assert kinds == ["slip", "dropped"] * len(GRASPS)
        for (t, ev), g in zip(with_event[::2], GRASPS, strict=True):
            # the filtered shear passes μ·fz a few samples after the raw one does
            assert 0 <= (t - _t_of(g.onset_sample())) * RATE_HZ <= 10, ev
        for (t, _), g in zip(with_event[1::2], GRASPS, strict=True):
            assert t == pytest.approx(_t_of(g.off), abs=0.5 / RATE_HZ)


def test_publish_grip_off_publishes_no_grip(tmp_path: Path, router: str) -> None:
    model = slip_model(tmp_path / "model")
    (tmp_path / "gw.toml").write_text(config_text(model, vehicle="rovnogrip") + f"""
[zenoh]
connect = ["{router}"]
publish_grip = false
congestion = "block"
[mavlink]
enabled = false
""")
    cfg = load_gateway_config(tmp_path / "gw.toml")
    got: list[str] = []
    session = client_settings([router]).open()
    sub = session.declare_subscriber("seaskin/rovnogrip/**",
                                     lambda s: got.append(str(s.key_expr)))
    engine = build_engine(cfg)
    service = GatewayService(engine, None, [])
    zs = ZenohSink(cfg, service.handle_command)
    service.sinks = [zs]
    try:
        frames = grasp_frames(n=300)
        service.process_raw(frames)
        key = schema.key_wrench("rovnogrip", "f0")
        wait_for(lambda: got.count(key) >= 300, 10, "the wrenches")
        assert schema.key_grip("rovnogrip", "f0") not in got
    finally:
        service.close()
        sub.undeclare()
        session.close()


# -- MAVLink -------------------------------------------------------------------------
def test_grip_margin_named_value_at_the_mavlink_rate(run: Run) -> None:
    for f in FINGERS:
        name = grip_margin_name(f).decode()
        assert len(name) <= 10 and name.endswith("_gm")
        values = [m.value for m in run.slow.of("NAMED_VALUE_FLOAT") if m.name == name]
        # at most 20 Hz over the feed's wall time (4.6 s of bus time, longer when the
        # machine is loaded), and not much less
        assert 0.5 * 20 * run.wall_s <= len(values) <= 20 * run.wall_s + 2, \
            (len(values), run.wall_s)
        nan = [v for v in values if math.isnan(v)]
        held = [v for v in values if not math.isnan(v)]
        assert nan and held  # free between the grasps: NaN, no margin to show
        assert all(0.0 <= v <= 1.0 for v in held)
        assert any(abs(v - (1 - 0.1 / MU)) < 0.01 for v in held)  # holding
        assert any(v == 0.0 for v in held)  # slipping
    assert grip_margin_name("thumb_l") == b"thumb_l_gm"
    assert grip_margin_name("a_very_long_finger") == b"a_very__gm"


def test_one_slip_statustext_per_onset_within_the_rate_limit(run: Run) -> None:
    """Each grasp: a slip onset, then the drop 0.5 s later. With alarm_interval_s 1 s
    the drop falls inside the onset's interval, the next grasp's onset (2 s on) not:
    one SLIP text per onset and finger. With 0.05 s every onset and drop goes out once."""
    for f in FINGERS:
        slow = [m.text for m in run.slow.of("STATUSTEXT") if m.text.startswith(f"seaskin: {f} ")]
        assert slow == [f"seaskin: {f} SLIP linear margin 0.00"] * len(GRASPS)
        fast = [m.text for m in run.fast.of("STATUSTEXT") if m.text.startswith(f"seaskin: {f} ")]
        assert fast == [f"seaskin: {f} SLIP linear margin 0.00",
                        f"seaskin: {f} DROPPED after slip"] * len(GRASPS)
        assert all(m.severity == 5 for m in run.slow.of("STATUSTEXT") if "SLIP" in m.text)
    every = [m.text for g in (run.slow, run.fast) for m in g.of("STATUSTEXT")]
    assert not any("shear" in t for t in every)  # the old friction-cone alarm is gone
    assert [a.kind for a in run.keep.alarms] == ["slip"] * (2 * len(GRASPS) * len(FINGERS))


def test_slip_alarms_come_from_grip_events_only() -> None:
    """A batch whose shear is beyond 0.8·fz in contact raises no slip without an event;
    an event raises one, and 'incipient'/'restick' raise none."""
    n = 4
    b = WrenchBatch(np.zeros(n, np.int64), np.arange(n), np.arange(n) / 500.0,
                    np.zeros((n, 8)), np.zeros((n, 7)), np.zeros((n, 7)),
                    np.tile([6.0, 0.0, 5.0, 0.0], (n, 1)), np.tile([6.0, 0.0, 5.0, 0.0], (n, 1)),
                    np.full(n, np.nan), np.zeros(n, np.int64), np.ones(n, bool),
                    np.zeros((n, 7), bool))
    edges = AlarmEdges({0: "f0", 3: "f1"}, ["f0", "f1"])
    assert edges.update(b) == []
    ev = [GripEvent(1, 0.0, "incipient"), GripEvent(1, 0.002, "slip", "rotational", 0.0),
          GripEvent(1, 0.004, "restick")]
    assert edges.update(b, ev) == [("slip", "f1", "f1 SLIP rotational margin 0.00")]
    assert "slip:f1" in edges.current()


# -- the dive log --------------------------------------------------------------------
def test_dive_log_has_a_valid_grip_channel_per_finger(run: Run) -> None:
    per_topic: dict[str, list[dict[str, Any]]] = {}
    validators: dict[int, Any] = {}
    with open(run.mcap, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        grip_topics = ["/" + schema.key_grip(VEHICLE, f) for f in FINGERS]  # Foxglove's
        for sch, ch, msg in reader.iter_messages(topics=grip_topics):
            assert ch.message_encoding == "json" and sch.encoding == "jsonschema"
            v = validators.get(sch.id)
            if v is None:  # the channel's own schema, compiled once
                js = json.loads(sch.data)
                assert js == GRIP and sch.name == GRIP["title"], sch.name
                v = validators[sch.id] = jsonschema.Draft202012Validator(js)
            data = json.loads(msg.data)
            v.validate(data)
            assert msg.log_time == int(data["t"] * 1e9)
            per_topic.setdefault(ch.topic, []).append(data)
    assert sorted(per_topic) == sorted("/" + schema.key_grip(VEHICLE, f) for f in FINGERS)
    for f in FINGERS:
        rows = per_topic["/" + schema.key_grip(VEHICLE, f)]
        zenoh = run.grip[f]
        assert len(rows) == N_SAMPLES
        assert rows == zenoh  # the same payloads as live


# -- formatting ----------------------------------------------------------------------
def test_mu_per_finger_from_the_stage(run: Run) -> None:
    class PerFinger:
        mu = np.array([0.6, 0.9])

    class Method:
        def mu(self) -> list[float]:
            return [0.5, 0.7]

    assert grip_mu(PerFinger(), 2) == [0.6, 0.9]
    assert grip_mu(Method(), 2) == [0.5, 0.7]
    assert grip_mu(type("C", (), {"mu": 0.8})(), 3) == [0.8] * 3
    assert all(math.isnan(x) for x in grip_mu(None, 2))
    with pytest.raises(ValueError, match="3 μ values for 2 fingers"):
        grip_mu(type("C", (), {"mu": [1, 2, 3]})(), 2)
    b = run.batch.select(np.arange(40))
    fmt = GripFormatter(VEHICLE, {0: "f0", 1: "thumb_l"}, [0, 1])
    out = [json.loads(p) for _, p in fmt.rows(b, (), grip_mu(PerFinger(), 2))]
    assert {(x["finger"], x["mu"]) for x in out} == {("f0", 0.6), ("thumb_l", 0.9)}


def test_jsonl_rows_carry_the_grip_state(run: Run) -> None:
    b = run.batch.select(np.arange(1500, 1900))  # samples 750–950: hold, then slip
    rows = [json.loads(r) for r in wrench_rows(b, {0: "f0", 1: "thumb_l"})]
    validator = jsonschema.Draft202012Validator(schema.OTHER_SCHEMAS["wrench_row"])
    for r in rows:
        validator.validate(r)
    assert [r["grip"]["state"] for r in rows] == \
        [schema.GRASP_STATES[s] for s in b.grip.state.tolist()]
    assert {"slipping", "holding"} <= {r["grip"]["state"] for r in rows}
