"""mavlink-server's Zenoh JSON (``MAVLinkJSON``: a flattened MavHeader + message id, the
message tagged by ``type``) → vehicle DepthReadings; and the ``[depth] source`` merge."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import pytest
from seaskin_gateway.blueos import mavjson
from seaskin_gateway.blueos.vehicle import VehicleDepth
from seaskin_gateway.core.depth import PA_PER_M, SURFACE_PA
from seaskin_gateway.core.gateway_config import DepthConfig, FlagsConfig, GatewayConfig
from seaskin_gateway.core.types import DepthReading

# As mavlink-server's json5 serialiser writes it (serde of MAVLinkJSON<MavMessage>)
SP2 = ('{"header":{"system_id":1,"component_id":1,"sequence":211,"message_id":137},'
       '"message":{"type":"SCALED_PRESSURE2","time_boot_ms":812345,"press_abs":2018.77,'
       '"press_diff":0.0,"temperature":1843,"temperature_press_diff":0}}')
ATT = ('{"header":{"system_id":1,"component_id":1,"sequence":5,"message_id":30},'
       '"message":{"type":"ATTITUDE","time_boot_ms":812350,"roll":0.02,"pitch":-0.1,'
       '"yaw":1.5,"rollspeed":0.0,"pitchspeed":0.0,"yawspeed":0.0}}')


def test_scaled_pressure2_is_a_vehicle_depth_reading() -> None:
    m = mavjson.parse(SP2.encode())
    assert (m.system_id, m.component_id, m.name, m.sequence) == (1, 1, "SCALED_PRESSURE2", 211)
    r = mavjson.depth_reading(m, 12.5, (0.0, 0.1, 0.2))
    assert r is not None
    assert (r.pressure_pa, r.temperature_c, r.sensor_fault, r.source) == (
        201877, 18.43, False, "vehicle")
    assert r.timestamp == 12.5 and r.attitude == (0.0, 0.1, 0.2)


def test_attitude_and_the_depth_messages() -> None:
    assert mavjson.attitude(mavjson.parse(ATT)) == (0.02, -0.1, 1.5)
    hud = mavjson.parse(mavjson.payload(1, 1, "VFR_HUD", alt=-10.0, airspeed=0.0,
                                        groundspeed=0.0, heading=90, throttle=0, climb=0.0))
    r = mavjson.depth_reading(hud, 0.0)
    assert r is not None and r.pressure_pa == round(SURFACE_PA + 10.0 * PA_PER_M)
    assert math.isnan(r.temperature_c)
    gpi = mavjson.parse(mavjson.payload(1, 1, "GLOBAL_POSITION_INT", relative_alt=-2500))
    r = mavjson.depth_reading(gpi, 0.0)
    assert r is not None and r.pressure_pa == round(SURFACE_PA + 2.5 * PA_PER_M)
    assert mavjson.depth_reading(mavjson.parse(ATT), 0.0) is None
    nan = mavjson.parse(SP2.replace("2018.77", "NaN"))  # json5 writes NaN bare
    r = mavjson.depth_reading(nan, 0.0)
    assert r is not None and r.sensor_fault


@pytest.mark.parametrize("bad", [b"not json", b"[]", b'{"header":{}}',
                                 b'{"header":{"system_id":1},"message":{"type":"X"}}',
                                 b'{"header":{"system_id":1,"component_id":1},"message":{}}'])
def test_what_is_not_mavlink_json_is_refused(bad: bytes) -> None:
    with pytest.raises(mavjson.MavJsonError):
        mavjson.parse(bad)


def test_a_pressure_message_without_press_abs_is_refused() -> None:
    with pytest.raises(mavjson.MavJsonError, match="press_abs"):
        mavjson.depth_reading(mavjson.parse(mavjson.payload(1, 1, "SCALED_PRESSURE2")), 0.0)


class _Session:
    def __init__(self) -> None:
        self.callbacks: dict[str, Any] = {}

    def declare_subscriber(self, key: str, cb: Any) -> Any:
        self.callbacks[key] = cb
        return SimpleNamespace(undeclare=lambda: None)

    def put(self, key: str, text: str) -> None:
        self.callbacks[key](SimpleNamespace(key_expr=key, payload=SimpleNamespace(
            to_bytes=lambda: text.encode())))


def _vehicle(source: str) -> tuple[VehicleDepth, _Session]:
    s = _Session()
    cfg = GatewayConfig(depth=DepthConfig(source=source), flags=FlagsConfig(depth_timeout_s=1.0))
    return VehicleDepth(cfg, s), s


def test_auto_takes_the_vehicle_only_while_the_bus_is_silent() -> None:
    v, s = _vehicle("auto")
    assert set(s.callbacks) == {"mavlink/1/1/SCALED_PRESSURE2", "mavlink/1/1/ATTITUDE"}
    s.put("mavlink/1/1/ATTITUDE", ATT)
    s.put("mavlink/1/1/SCALED_PRESSURE2", SP2)
    # the wall clock is "now"; a bus DEPTH frame stamped now on the bus clock (offset 0)
    import time

    bus = [DepthReading(1, 150_000, 10.0, False, time.time())]
    out = v.merge(bus, 0.0)
    assert out == bus  # the bus's DEPTH is recent: the vehicle's reading is not used
    s.put("mavlink/1/1/ATTITUDE", ATT)  # an attitude older than the timeout is not used
    s.put("mavlink/1/1/SCALED_PRESSURE2", SP2)
    out = v.merge([], 5.0)  # 5 s later on the bus clock: the bus has been silent
    assert [r.source for r in out] == ["vehicle"] and out[0].attitude == (0.02, -0.1, 1.5)
    assert v.counters() == {"vehicle_depth_received": 4, "vehicle_depth_used": 1,
                            "vehicle_depth_bad": 0}
    s.put("mavlink/1/1/SCALED_PRESSURE2", "garbage")
    assert v.merge([], 5.0) == [] and v.counters()["vehicle_depth_bad"] == 1


def test_vehicle_leaves_the_bus_depth_out() -> None:
    v, s = _vehicle("vehicle")
    s.put("mavlink/1/1/SCALED_PRESSURE2", SP2)
    out = v.merge([DepthReading(1, 150_000, 10.0, False, 0.0)], 0.0)
    assert [(r.source, r.pressure_pa) for r in out] == [("vehicle", 201877)]


def test_the_extension_config_and_labels() -> None:
    """deploy/blueos: the seeded config is a valid gateway config with the BlueOS choices,
    and the permissions bind the persistent folder and the page's port."""
    import json
    import re
    from pathlib import Path

    from seaskin_gateway.config_files import load_gateway_config

    deploy = Path(__file__).resolve().parents[2] / "deploy" / "blueos"
    cfg = load_gateway_config(deploy / "blueos.toml")
    assert (cfg.zenoh.mode, cfg.depth.source, cfg.blueos.enabled) == ("auto", "auto", True)
    text = (deploy / "Dockerfile").read_text()
    perms = json.loads(re.search(r"LABEL permissions='(.*?)'", text, re.S).group(1)
                       .replace("\\\n", ""))
    assert "/usr/blueos/extensions/seaskin:/etc/seaskin" in perms["HostConfig"]["Binds"]
    assert perms["HostConfig"]["PortBindings"] == {"9341/tcp": [{"HostPort": str(
        cfg.blueos.port)}]}
