"""Alarms on flags (core/alarms.py): one per finger on the flag's rising edge, re-armed
when it clears; a stuck or drifting taxel is an alarm as a sensor fault is."""

from __future__ import annotations

import numpy as np
from seaskin_gateway.core.alarms import FLAG_ALARMS, AlarmEdges
from seaskin_gateway.core.flags import BIT
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.core.types import Flag


def batch(node: list[int], flags: list[int]) -> WrenchBatch:
    n = len(node)
    z = np.zeros((n, 4))
    v = np.zeros((n, 7))
    return WrenchBatch(np.array(node), np.arange(n), np.arange(n) * 0.002, np.zeros((n, 8)),
                       v, v, z, z, np.full(n, 101325.0), np.array(flags, np.int64),
                       np.zeros(n, bool), np.zeros((n, 7), bool), None)


def test_each_flag_alarm_rises_once_per_finger_and_rearms() -> None:
    for kind, flag in FLAG_ALARMS.items():
        edges = AlarmEdges({0: "f0", 1: "f1"})
        b = BIT[flag]
        out = edges.update(batch([0, 1, 0, 1], [b, 0, b, 0]))
        assert [(k, f) for k, f, _ in out] == [(kind, "f0")], kind
        assert edges.current() == [f"{kind}:f0"]
        assert edges.update(batch([0, 0], [b, b])) == []  # still on: no second alarm
        assert edges.update(batch([0], [0])) == [] and edges.current() == []
        (again,) = edges.update(batch([0], [b]))  # cleared, then set again: raised again
        assert again[:2] == (kind, "f0")


def test_a_stuck_and_a_drifting_taxel_are_named_in_the_text() -> None:
    edges = AlarmEdges({2: "f2"})
    out = edges.update(batch([2, 2], [BIT[Flag.TAXEL_STUCK] | BIT[Flag.TAXEL_DRIFT]] * 2))
    assert sorted(t for _, _, t in out) == ["f2 TAXEL DRIFT", "f2 TAXEL STUCK"]
    assert all(len(t) <= 50 for _, _, t in out)  # one MAVLink STATUSTEXT
