"""The gateway's log tap: WARNING and above become log payloads (Foxglove Log shape, valid
under PAYLOAD_SCHEMAS["log"]), at most a burst at once and a rate on average; the rest
are counted, and nothing below WARNING is kept."""

from __future__ import annotations

import logging

import jsonschema
from seaskin_gateway.core import schema
from seaskin_gateway.sinks.logtap import LogTap


def _record(t: float, level: int, msg: str) -> logging.LogRecord:
    r = logging.LogRecord("seaskin_gateway.x", level, __file__, 1, msg, (), None)
    r.created = t
    return r


def test_burst_rate_and_levels() -> None:
    tap = LogTap(per_s=2.0, burst=5)
    for i in range(50):  # a flood within one instant
        tap.handle(_record(1000.0, logging.WARNING, f"w{i}"))
    tap.handle(_record(1000.0, logging.INFO, "info is not kept"))
    got = tap.take()
    assert [r["message"] for r in got] == [f"w{i}" for i in range(5)]
    assert tap.dropped == 45 and tap.take() == []
    tap.handle(_record(1001.0, logging.ERROR, "after 1 s: 2 more allowed"))
    tap.handle(_record(1001.0, logging.CRITICAL, "second"))
    tap.handle(_record(1001.0, logging.ERROR, "third: dropped"))
    got = tap.take()
    assert [(r["level"], r["message"]) for r in got] == [(4, "after 1 s: 2 more allowed"),
                                                         (5, "second")]
    assert tap.dropped == 46
    for r in got:
        jsonschema.validate(r, schema.PAYLOAD_SCHEMAS["log"])
        assert r["timestamp"] == {"sec": 1001, "nsec": 0}


def test_attach_and_detach() -> None:
    logger = logging.getLogger("seaskin_gateway.test_logtap")
    tap = LogTap.attach(logger)
    logger.warning("seen %d", 1)
    tap.detach()
    logger.warning("not seen")
    assert [r["message"] for r in tap.take()] == ["seen 1"]
