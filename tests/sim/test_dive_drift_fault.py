"""The simulator's ``drift`` fault (a taxel whose zero walks): the channel's volts move by
``mv_s`` mV a second from the fault's start, the offset held after its end; the other
channels and the clean run's noise untouched."""

from __future__ import annotations

import numpy as np

from sim.test_faults import CLEAN, _channel, counts, run


def test_a_drifting_channel_walks_at_its_rate_and_holds_after() -> None:
    drift, s = run(["drift:channel=2,start=1,duration=1.5,mv_s=20"])
    t, v, flag = _channel(drift, 2)
    t0, v0, _ = _channel(CLEAN, 2)
    assert np.array_equal(t, t0)
    moved = (v.astype(np.int64) - v0) * 1.2 / 2**23 * 1e3  # mV
    want = np.clip(t - 1.0, 0.0, 1.5) * 20.0
    assert np.abs(moved - want).max() < 0.01  # frames are stamped a fraction of a ms late
    assert moved[t < 1.0].max() == 0.0 and moved[t >= 2.5].min() > 29.99
    assert counts(s)["samples"] == int((moved > 0).sum()) == 999 and not flag.any()
    for ch in (0, 1, 3, 4, 5, 6, 7):  # the other channels: the clean run's counts
        assert np.array_equal(_channel(drift, ch)[1], _channel(CLEAN, ch)[1]), ch
