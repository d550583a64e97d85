"""The hub's decimation keeps the latest value and every alarm change, in order."""

from __future__ import annotations

import itertools

from seaskin_gateway.core import schema
from seaskin_host.topside.hub import Hub, Limits
from seaskin_host.topside.view import build_view


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def wrench(seq: int, fz: float, flags: frozenset[str] | set[str] = frozenset(),
           contact: bool = False) -> bytes:
    return schema.dumps(schema.wrench_payload(
        vehicle="rov", finger="f0", node=0, seq=seq, t=seq / 500, t_pub=seq / 500,
        raw=(0, 0, fz, 0), filtered=(0, 0, fz, 0), flags=flags, contact=contact))


KEY = schema.key_wrench("rov", "f0")


def test_full_rate_is_decimated_to_an_even_series_and_the_latest() -> None:
    hub = Hub(series_hz=30.0)
    for seq in range(500):  # one second of samples at 500 Hz, arriving in one burst
        hub.ingest(KEY, wrench(seq, seq * 0.1))
    out = hub.drain()
    ts = [m.payload["t"] for m in out]
    assert out[-1].payload["seq"] == 499  # the latest always
    series = ts[:-1]
    assert 29 <= len(series) <= 30
    assert all(1 / 30 <= b - a < 1 / 30 + 1 / 500 + 1e-9 for a, b in itertools.pairwise(series))
    assert hub.drain() == []
    assert hub.counters().received == 500


def test_a_single_flagged_sample_between_drains_is_kept() -> None:
    hub = Hub(series_hz=1.0)  # a series point per second of samples: none in these 0.2 s
    hub.ingest(KEY, wrench(0, 0.0))
    hub.drain()
    for seq in range(1, 100):
        flags = {"overload"} if seq == 50 else set()
        hub.ingest(KEY, wrench(seq, 1.0, flags))
    seqs = [(m.payload["seq"], tuple(m.payload["flags"])) for m in hub.drain()]
    # the overload onset and its end are both events; the latest value follows
    assert seqs == [(50, ("overload",)), (51, ()), (99, ())]


def test_events_beyond_the_cap_are_counted_not_silently_lost() -> None:
    hub = Hub(limits=Limits(max_events=10), series_hz=1.0)
    for seq in range(40):
        hub.ingest(KEY, wrench(seq, 0.0, {"slip"} if seq % 2 else set()))
    out = hub.drain()
    assert len(out) == 10
    assert hub.counters().events_dropped == 30
    assert out[-1].payload["seq"] == 39  # the newest are kept


def test_foreign_bad_and_refused_payloads_are_counted() -> None:
    hub = Hub()
    assert hub.ingest("other/thing", b"{}") is None
    assert hub.ingest(KEY, b"not json") is None
    assert hub.ingest(KEY, b'{"no_version": 1}') is None  # JSON, but not the schema
    assert hub.ingest(KEY, wrench(1, 1.0).replace(b'"fz":1.0', b'"fz":NaN')) is None
    c = hub.counters()
    assert (c.foreign_keys, c.bad_payloads, c.refused, c.received) == (1, 2, 1, 0)
    assert c.refused_by_topic == (("wrench", 1),)


def test_view_marks_silence_stale_and_uses_status_flags_until_a_wrench() -> None:
    clock = Clock()
    hub = Hub(clock=clock)
    hub.ingest(schema.key_status("rov", "f0"), schema.dumps(schema.status_payload(
        vehicle="rov", finger="f0", node=0, contact=False, baseline="settling",
        flags={"sensor_fault"}, skin=None, rate_hz=500)))
    [v] = build_view(hub.snapshot(), clock(), stale_after=1.0)
    assert v.fingers[0].alarms == ("sensor_fault", "stale")  # no wrench yet
    hub.ingest(KEY, wrench(1, 5.0, {"contact", "sensor_fault"}, contact=True))
    [v] = build_view(hub.snapshot(), clock(), stale_after=1.0)
    [f] = v.fingers
    assert (f.fz, f.contact, f.alarms, f.baseline) == (5.0, True, ("sensor_fault",),
                                                       "settling")
    clock.t += 1.5
    [v] = build_view(hub.snapshot(), clock(), stale_after=1.0, vehicle_stale_after=3.0)
    assert v.fingers[0].alarms == ("sensor_fault", "stale")
    assert not v.stale
    clock.t += 2.0
    [v] = build_view(hub.snapshot(), clock(), stale_after=1.0, vehicle_stale_after=3.0)
    assert v.stale and "stale" in v.alarms


def test_only_the_latest_taxels_are_shown_and_each_is_validated() -> None:
    hub = Hub()
    key = schema.key_taxels("rov", "f0")
    for seq in range(300):
        hub.ingest(key, schema.dumps(schema.taxels_payload(
            vehicle="rov", finger="f0", node=0, seq=seq, t=seq / 500, names=["N1"],
            taxel_v=[seq * 1e-4], saturated=[False])))
    assert hub.ingest(key, b"garbage") is None  # counted at once, the last good one kept
    assert hub.counters().bad_payloads == 1
    [m] = hub.drain()
    assert (m.topic, m.payload["seq"]) == ("taxels", 299)
    assert hub.snapshot() == [m] and hub.counters().received == 300


def test_vehicles_and_fingers_beyond_the_caps_are_refused_and_counted() -> None:
    hub = Hub(limits=Limits(max_vehicles=3, max_fingers=2))
    for v in range(5):
        for f in range(4):
            hub.ingest(schema.key_wrench(f"v{v}", f"f{f}"), schema.dumps(schema.wrench_payload(
                vehicle=f"v{v}", finger=f"f{f}", node=f, seq=1, t=0.0, t_pub=0.0,
                raw=(0, 0, 0, 0), filtered=(0, 0, 0, 0), flags=(), contact=False)))
    c = hub.counters()
    assert (c.vehicles, c.keys, c.vehicles_refused, c.fingers_refused) == (3, 6, 8, 6)
    assert sorted({(m.vehicle, m.finger) for m in hub.snapshot()}) == [
        (f"v{v}", f"f{f}") for v in range(3) for f in range(2)]


def test_silent_keys_and_vehicles_expire_and_free_their_place() -> None:
    clock = Clock()
    hub = Hub(limits=Limits(max_vehicles=1, expire_after_s=10.0), clock=clock)
    hub.ingest(KEY, wrench(1, 1.0))
    hub.ingest(schema.key_depth("rov"), schema.dumps(schema.depth_payload(
        vehicle="rov", t=0.0, pressure_pa=1e5, depth_m=0.0, temperature_c=9.0,
        sensor_fault=False)))
    other = schema.key_wrench("rov2", "f0")
    payload = wrench(1, 1.0).replace(b'"vehicle":"rov"', b'"vehicle":"rov2"')
    assert hub.ingest(other, payload) is None  # the cap: one vehicle
    clock.t += 6.0
    hub.ingest(schema.key_depth("rov"), schema.dumps(schema.depth_payload(
        vehicle="rov", t=6.0, pressure_pa=1e5, depth_m=0.0, temperature_c=9.0,
        sensor_fault=False)))
    clock.t += 6.0  # the wrench is 12 s old, the depth 6 s: the finger goes, not the vehicle
    hub.drain()
    assert hub.take_expired() == [("rov", "f0")]
    assert [m.topic for m in hub.snapshot()] == ["depth"]
    clock.t += 6.0
    hub.drain()
    assert hub.take_expired() == [("rov", None)] and hub.snapshot() == []
    assert hub.ingest(other, payload) is not None  # its place is free
    assert hub.counters().expired_keys == 2


def test_a_log_flood_is_bounded_by_bytes_between_drains() -> None:
    hub = Hub(limits=Limits(max_event_bytes=100_000))
    line = schema.dumps({"v": 1, "timestamp": {"sec": 1, "nsec": 0}, "level": 4,
                         "message": "x" * 8000, "name": "flood"})
    for _ in range(100):
        hub.ingest(schema.key_log("rov"), line)
    out = hub.drain()
    assert len(out) == 100_000 // len(line)
    assert hub.counters().events_dropped == 100 - len(out)
