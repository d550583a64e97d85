"""The shipped Foxglove layout and the dive log's MCAP, as Foxglove would read them.

* ``deploy/foxglove/seaskin-layout.json`` is what ``seaskin_host.foxglove.layout`` builds
  (regenerate it with ``python -m seaskin_host.foxglove.layout``), in the app's exported
  layout form: every panel of the mosaic has a config, every topic it names is a channel
  of ``core.channels`` (so the live server and the dive log both have it), and every
  message path names a field of that channel's schema;
* the dive log's MCAP, read by the ``mcap`` reader with CRC checks: every message valid
  (``jsonschema``) against the JSON Schema its own channel carries, the channel set that
  of ``core.channels`` for the config (the live server's), and the
  layout's paths present in the recorded messages.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import can
import jsonschema
import numpy as np
from mcap.reader import make_reader
from seaskin_gateway.config_files import load_gateway_config
from seaskin_gateway.core import channels, schema
from seaskin_gateway.core.grip import GripColumns
from seaskin_gateway.core.pipeline import WrenchBatch
from seaskin_gateway.core.types import DepthReading
from seaskin_gateway.sinks.divelog import DiveLog
from seaskin_host.foxglove.layout import SHIPPED, build_layout

VEHICLE, FINGERS = "rov1", ("f0", "f1", "f2")


def _panels(node: Any, config: dict[str, Any]) -> list[str]:
    if isinstance(node, str):
        out = [node]
        if node.startswith("Tab!"):
            for tab in config[node]["tabs"]:
                out += _panels(tab["layout"], config)
        return out
    assert set(node) >= {"direction", "first", "second", "splitPercentage"}, node
    assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
    return _panels(node["first"], config) + _panels(node["second"], config)


def _paths(config: dict[str, Any]) -> list[str]:
    """Every topic or message path a panel config names."""
    out: list[str] = []
    for pid, cfg in config.items():
        kind = pid.split("!")[0]
        if kind == "Plot":
            out += [p["value"] for p in cfg["paths"]]
        elif kind == "3D":
            out += list(cfg["topics"])
        elif kind == "RosOut":
            out.append(cfg["topicToRender"])
        elif kind == "RawMessages":
            out.append(cfg["topicPath"])
    return out


def _split(path: str, topics: set[str]) -> tuple[str, list[str]]:
    topic = max((t for t in topics if path == t or path.startswith(t + ".")), key=len,
                default=None)
    assert topic is not None, f"{path}: no such channel"
    rest = path[len(topic) + 1:]
    return topic, rest.split(".") if rest else []


def test_shipped_layout_is_the_built_one_and_names_real_fields() -> None:
    text = SHIPPED.read_text(encoding="utf-8")
    assert text == build_layout(VEHICLE, FINGERS), \
        "regenerate: python -m seaskin_host.foxglove.layout"
    layout = json.loads(text)
    assert set(layout) == {"configById", "globalVariables", "userNodes", "playbackConfig",
                           "layout"}
    config = layout["configById"]
    shown = _panels(layout["layout"], config)
    assert sorted(shown) == sorted(config), "every panel in the mosaic has a config, once"
    kinds = {p.split("!")[0] for p in shown}
    assert kinds == {"Tab", "Plot", "3D", "RosOut", "RawMessages"}
    topics = channels.expected_topics(VEHICLE, FINGERS)
    found = [channels.channel_for_key(schema.key_finger(VEHICLE, f, k)) for f in FINGERS
             for k in ("wrench", "taxels", "status", "grip")]
    found += [channels.channel_for_key(schema.key_log(VEHICLE)),
              channels.channel_for_key(schema.key_health(VEHICLE)),
              channels.scene_channel(VEHICLE)]
    specs = {c.topic: c for c in found if c is not None}
    plotted = set()
    for path in _paths(config):
        topic, fields = _split(path, topics)
        js = specs[topic].json_schema
        for name in fields:  # each field is in the schema, down to a number
            assert name in js.get("properties", {}), (path, name)
            js = js["properties"][name]
            js = next((o for o in js.get("oneOf", []) if o.get("type") != "null"), js)
        if fields:
            assert "number" in str(js.get("type")), (path, js)
            plotted.add((topic.rsplit("/", 1)[-1], fields[-1]))
    assert plotted >= {("wrench", a) for a in ("fx", "fy", "fz", "tz")} | {("grip", "margin")}
    assert config["3D!seaskin7"]["followTf"] == channels.gripper_frame(VEHICLE)


def _dive(tmp_path: Path) -> Path:
    cfg = load_gateway_config()
    assert cfg.vehicle == VEHICLE and tuple(f.name for f in cfg.fingers) == FINGERS
    log = DiveLog(cfg, tmp_path)
    t0 = time.time()
    log.on_frames([can.Message(arbitration_id=0x100, data=bytes(8), timestamp=t0)])
    log.on_grip((), [0.5] * len(cfg.fingers))
    n = 600  # 0.4 s at 3 × 500 Hz: arrows about every 1/30 s of bus time
    for start in range(0, n, 30):
        k = np.arange(start, start + 30)
        w = np.stack([np.sin(k / 50), np.cos(k / 50), 5 + k / 100, k / 1000], axis=1)
        log.on_wrenches(WrenchBatch(
            k % 3, k // 3, t0 + k / 1500, np.zeros((30, 8)), np.full((30, 7), 0.01),
            np.zeros((30, 7)), w, w / 2, np.full(30, 2e5), np.where(k % 97 == 0, 1, 0),
            np.ones(30, bool), np.zeros((30, 7), bool),
            grip=GripColumns(np.ones(30, np.int8), 0.5 + k % 5 / 10, np.full(30, 0.9),
                             np.zeros(30, np.int8))))
    log.on_status([schema.status_payload(vehicle=VEHICLE, finger=f.name, node=f.node,
                                         contact=True, baseline="settled", flags=["contact"],
                                         skin=None, rate_hz=500.0) for f in cfg.fingers])
    log.on_health(schema.health_payload(vehicle=VEHICLE, uptime_s=1.0, counters={"frames": 1},
                                        rates_hz={"f0": 500.0}, latency_ms={}, model={}))
    log.on_log(schema.log_payload(t=t0, level=30, message="alarm: f1 overload", name="svc"))
    log.on_depth([DepthReading(1, 200_000, 12.0, False, t0)])
    log.close()
    return log.mcap_path


def test_every_dive_log_message_validates_against_its_channel(tmp_path: Path) -> None:
    path = _dive(tmp_path)
    by_topic: dict[str, list[dict[str, Any]]] = {}
    validators: dict[int, Any] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for sch, ch, msg in reader.iter_messages(log_time_order=False):
            assert ch.message_encoding == "json" and sch is not None, ch.topic
            assert sch.encoding == "jsonschema", ch.topic
            v = validators.get(sch.id)
            if v is None:
                js = json.loads(sch.data)
                jsonschema.Draft202012Validator.check_schema(js)
                assert js.get("properties"), ch.topic  # a schema that describes fields
                v = validators[sch.id] = jsonschema.Draft202012Validator(js)
            payload = json.loads(msg.data)
            v.validate(payload)
            # the same channel the live server advertises for this topic
            spec = (channels.channel_for_key(ch.topic[1:])
                    or {c.topic: c for c in (channels.scene_channel(VEHICLE),
                                             channels.tf_channel(VEHICLE))}[ch.topic])
            assert (sch.name, sch.data) == (spec.schema_name, spec.schema_data), ch.topic
            by_topic.setdefault(ch.topic, []).append(payload)
    expected = channels.expected_topics(VEHICLE, FINGERS)
    assert set(by_topic) == expected
    assert len(by_topic["/" + schema.key_wrench(VEHICLE, "f0")]) == 200
    assert len(by_topic["/" + schema.key_taxels(VEHICLE, "f2")]) == 200
    scenes = by_topic[channels.scene_channel(VEHICLE).topic]
    assert 8 <= len(scenes) <= 14, len(scenes)  # 0.4 s at 30 Hz of bus time
    last = {e["id"]: e for s in scenes for e in s["entities"]}
    assert set(last) == set(FINGERS)
    assert all(e["frame_id"] == f"{e['id']}_skin" for e in last.values())
    log = by_topic["/" + schema.key_log(VEHICLE)][0]
    assert log["level"] == 3 and log["message"] == "alarm: f1 overload"
    # the layout's paths hold numbers in the recorded dive
    layout = json.loads(SHIPPED.read_text(encoding="utf-8"))
    for p in _paths(layout["configById"]):
        topic, fields = _split(p, set(by_topic) | expected)
        if not fields or topic not in by_topic:
            continue
        value: Any = by_topic[topic][-1]
        for name in fields:
            value = value[name]
        assert isinstance(value, float | int), (p, value)
