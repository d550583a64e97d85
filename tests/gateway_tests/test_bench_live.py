"""The live bench's passes at light load, with real processes (the python-can-remote
server, a Zenoh router, the paced sender, ``seaskin-gateway run``, the floor): every
wrench arrives, and the gateway and its floors both take one turn per sample, never one
per frame; the publication floor's wrenches arrive too. No timing is asserted (the bench
prints it)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from seaskin_gateway.bench.live import Load, floor_run, gateway_run, remote_transport
from support import free_udp_port, script

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "seed7-cnn"


def test_light_load_passes_deliver_everything_a_turn_per_sample(
        tmp_path: Path, can_remote: Any, zenoh_router: Any) -> None:
    bus = remote_transport(can_remote.port)
    assert bus.channel == can_remote.channel
    load = Load(1, 100.0)
    g = gateway_run(gateway=script("seaskin-gateway"), tmp=tmp_path, bus=bus,
                    router=zenoh_router.endpoint, load=load, model=MODEL,
                    mav_port=free_udp_port(), budget_ms=4.0, seconds=2.0, pin_core=None)
    assert g.received == 1.0 and g.published == 200 and g.dropped == 0
    assert g.frames_p50 == 4  # a sample's four frames, one turn
    assert 0 < g.cpu_share < 2 and 0 < g.rss_mb <= g.peak_rss_mb
    assert 0 < g.inner_p50_ms <= g.inner_p99_ms
    f = floor_run(bus=bus, load=load, model=MODEL, seconds=2.0, tmp=tmp_path, pin_core=None,
                  budget_ms=4.0, cost_hint_s=g.cost_p50_ms / 1000, busy_hint=g.busy >= 0.5)
    assert f.frames_p50 == 4 and 0 < f.cpu_share < 2
    assert 0 < f.turns_per_s <= load.rate_hz * 1.1  # never a turn per frame
    # the publication floor: the gateway's config (the demo's: ROS 2 on), its wrenches
    # arrive, a wrench, a taxels and a ROS 2 put a sample, a grip put at most
    pf = floor_run(bus=bus, load=load, model=MODEL, seconds=2.0, tmp=tmp_path, pin_core=None,
                   budget_ms=4.0, cost_hint_s=g.cost_p50_ms / 1000, busy_hint=g.busy >= 0.5,
                   publish=(tmp_path / "bench.toml", zenoh_router.endpoint))
    assert pf.received == 1.0
    assert 3 * 200 <= pf.puts <= 4 * 200
    assert pf.frames_p50 == 4 and 0 < pf.cpu_share < 2
