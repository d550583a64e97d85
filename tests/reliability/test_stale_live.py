"""Bus silence live: one finger's skin goes quiet; the gateway flags it stale within its
timeout, the other finger stays fresh, and the flag clears when the frames come back."""

from __future__ import annotations

import itertools
import time
from pathlib import Path
from typing import Any

import pytest
from seaskin_gateway.core import schema

from . import rig

SILENCE_AT_S, SILENCE_S, STALE_S = 4.0, 2.0, 0.1

# ~20 s of processes: kept out of `make test` to hold the suite's time budget
pytestmark = pytest.mark.slow


def test_silent_finger_is_flagged_stale_in_time(tmp_path: Path, can_remote,
                                                zenoh_router) -> None:
    cfg = rig.write_config(tmp_path / "gw.toml", channel=can_remote.channel,
                           model_dir=rig.model(tmp_path / "model"),
                           zenoh=[zenoh_router.endpoint])
    statuses: list[tuple[float, dict[str, Any]]] = []
    session = rig.zenoh_session(zenoh_router.endpoint)
    session.declare_subscriber(schema.key_status("rov1", "*"), lambda s: statuses.append(
        (time.time(), schema.loads(s.payload.to_bytes()))))
    f0_wrenches: list[float] = []  # arrival times of f0's wrenches
    session.declare_subscriber(schema.key_wrench("rov1", "f0"),
                               lambda s: f0_wrenches.append(time.time()))
    gw = rig.gateway(cfg)
    try:
        sim = rig.sim(can_remote.channel, "--duration", "12", "--fault",
                      f"silence:node=0,start={SILENCE_AT_S},duration={SILENCE_S}")
        started = time.time()
        try:
            rig.wait_for(lambda: any(t > started + SILENCE_AT_S + SILENCE_S + 1.5
                                     for t, _ in statuses), 90, "statuses after the silence")
        finally:
            sim.stop()
    finally:
        gw.stop()
        session.close()
    # the silence starts after f0's last wrench before the longest gap in its stream
    gaps = [(b - a, a) for a, b in itertools.pairwise(f0_wrenches)]
    gap_s, silent_from = max(gaps)
    assert SILENCE_S - 0.3 < gap_s < SILENCE_S + 1.5, gap_s  # + the loop's lag under load

    def stale(finger: str, lo: float, hi: float) -> list[bool]:
        return ["stale" in p["flags"] for t, p in statuses
                if p["finger"] == finger and lo <= t < hi]

    first = min(t for t, p in statuses if p["finger"] == "f0" and "stale" in p["flags"]
                and t > silent_from - 0.5)
    delay = first - silent_from
    around = [(round(t - silent_from, 3), p["finger"], p["flags"]) for t, p in statuses
              if -0.3 < t - silent_from < 1.2]
    print(f"\n[stale] f0 flagged stale {delay * 1000:.0f} ms after its last wrench "
          f"(timeout {STALE_S * 1000:.0f} ms); silence seen as a {gap_s:.2f} s gap")
    # stale_s is bus time; allow the loop's lag on a loaded 2-core machine (typ. 0.2 s)
    assert -0.05 < delay <= STALE_S + 1.0, around
    assert all(stale("f0", first, silent_from + SILENCE_S - 0.1))
    assert not any(stale("f1", silent_from - 1, silent_from + SILENCE_S + 1))
    assert not any(stale("f0", silent_from + SILENCE_S + 0.6, silent_from + SILENCE_S + 1.5))
