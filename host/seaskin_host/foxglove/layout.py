"""The shipped Foxglove layout (``deploy/foxglove/seaskin-layout.json``), built with the
SDK's layout types (``foxglove.layouts``) from the channels of ``core.channels``, so
every topic it names is one the live server and the dive log have.

One tab per finger group: forces (fx, fy, fz) and τz of each finger (filtered, from the
wrench), each finger's grip margin; a 3D panel with the wrench arrows in the gripper
frame; the gateway log (alarms) in a Log panel; status and health as raw messages.

    python -m seaskin_host.foxglove.layout [--vehicle rov1] [--fingers f0,f1,f2] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from seaskin_gateway.core import channels, schema

DEFAULT_FINGERS = ("f0", "f1", "f2")
SHIPPED = Path(__file__).resolve().parents[3] / "deploy" / "foxglove" / "seaskin-layout.json"


def _t(key: str) -> str:
    return channels.topic_of(key)


def build_layout(vehicle: str = "rov1", fingers: Sequence[str] = DEFAULT_FINGERS) -> str:
    """The layout as Foxglove's layout JSON (import it: Layouts → Import from file)."""
    import foxglove.layouts as fl

    def plot(title: str, series: list[tuple[str, str]], y_label: str) -> fl.PlotPanel:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=v, label=lab) for v, lab in series],
            show_legend=True, y_axis_label=y_label, following_view_width=10.0))

    forces = []
    for f in fingers:
        w = _t(schema.key_wrench(vehicle, f))
        forces.append(fl.SplitItem(content=plot(
            f"{f}: force (N), filtered", [(f"{w}.filtered.{a}", f"{f} {a}") for a in
                                          ("fx", "fy", "fz")], "N")))
    torques = plot("τz (N·m), filtered",
                   [(f"{_t(schema.key_wrench(vehicle, f))}.filtered.tz", f"{f} tz")
                    for f in fingers], "N·m")
    margin = plot("grip margin (1: far from slip, 0: at the friction limit)",
                  [(f"{_t(schema.key_grip(vehicle, f))}.margin", f"{f} margin")
                   for f in fingers], "margin")
    scene = channels.scene_channel(vehicle).topic
    three_d = fl.ThreeDeePanel(title="wrench arrows (5 mm per N, red: alarm)",
                               config=fl.ThreeDeeConfig(
                                   follow_tf=channels.gripper_frame(vehicle),
                                   topics={scene: fl.BaseRendererSceneUpdateTopicSettings(
                                       visible=True)},
                                   scene=fl.BaseRendererSceneSettings(
                                       transforms=fl.BaseRendererTransforms(
                                           show_label=True, axis_size=0.02))))
    log = fl.LogPanel(title="gateway log and alarms", config=fl.LogConfig(
        topic_to_render=_t(schema.key_log(vehicle)), show_name=True, show_level=True))
    raws = [fl.SplitItem(content=fl.RawMessagesPanel(
        title=title, config=fl.RawMessagesConfig(topic_path=path)))
        for title, path in (("health", _t(schema.key_health(vehicle))),
                            *((f"{f} status", _t(schema.key_status(vehicle, f)))
                              for f in fingers))]
    layout = fl.Layout(content=fl.TabContainer(tabs=[
        fl.TabItem(title="grip", content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=2, content=fl.SplitContainer(
                direction="column", items=[*forces, fl.SplitItem(content=torques),
                                           fl.SplitItem(content=margin)])),
            fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
                fl.SplitItem(proportion=2, content=three_d),
                fl.SplitItem(proportion=1, content=log)])),
        ])),
        fl.TabItem(title="status and health", content=fl.SplitContainer(
            direction="row", items=raws)),
    ]))
    return json.dumps(exported(json.loads(layout.to_json())), indent=2,
                      ensure_ascii=False) + "\n"


# The SDK's panel type names that the app's exported layouts spell otherwise
EXPORTED_PANEL_TYPES = {"ThreeDee": "3D", "Log": "RosOut"}


def exported(tree: dict[str, Any]) -> dict[str, Any]:
    """The SDK's layout tree (``{"version": 1, "content": …}``) in the form the app
    exports and imports (Layouts → Import from file; Lichtblick too): ``configById``
    (``<PanelType>!<id>`` → its config, the title as ``foxglovePanelTitle``) and the
    ``layout`` mosaic (binary splits with ``splitPercentage``; tabs as a Tab panel)."""
    config_by_id: dict[str, Any] = {}
    counter = [0]

    def panel_id(kind: str) -> str:
        counter[0] += 1
        return f"{kind}!seaskin{counter[0]}"

    def node(c: dict[str, Any]) -> Any:
        if c["type"] == "panel":
            pid = panel_id(EXPORTED_PANEL_TYPES.get(c["panelType"], c["panelType"]))
            cfg = dict(c.get("config") or {})
            if c.get("title"):
                cfg["foxglovePanelTitle"] = c["title"]
            config_by_id[pid] = cfg
            return pid
        if c["type"] == "tabs":
            pid = panel_id("Tab")
            config_by_id[pid] = {"activeTabIdx": c.get("selectedTabIndex", 0), "tabs": [
                {"title": t["title"], "layout": node(t["content"])} for t in c["tabs"]]}
            return pid
        if c["type"] == "split":
            return split(c["direction"], [(i.get("proportion", 1), node(i["content"]))
                                          for i in c["items"]])
        raise ValueError(f"layout: no exported form for {c['type']!r}")

    def split(direction: str, items: list[tuple[float, Any]]) -> Any:
        if len(items) == 1:
            return items[0][1]
        first_p, first = items[0]
        total = sum(p for p, _ in items)
        return {"direction": direction, "first": first,
                "second": split(direction, items[1:]),
                "splitPercentage": round(100 * first_p / total, 3)}

    layout = node(tree["content"])
    return {"configById": config_by_id, "globalVariables": tree.get("variables") or {},
            "userNodes": {}, "playbackConfig": {"speed": 1}, "layout": layout}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="write the seaskin Foxglove layout")
    ap.add_argument("--vehicle", default="rov1")
    ap.add_argument("--fingers", default=",".join(DEFAULT_FINGERS))
    ap.add_argument("--out", type=Path, default=SHIPPED)
    args = ap.parse_args(argv)
    for name in (args.vehicle, *args.fingers.split(",")):
        schema.check_name("vehicle or finger", name)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(build_layout(args.vehicle, args.fingers.split(",")), encoding="utf-8")
    print(f"layout: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
