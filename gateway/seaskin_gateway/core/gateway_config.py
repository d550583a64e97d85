"""The gateway's TOML configuration: every table, key, default and limit in one place.

:func:`config_from_section` returns a frozen :class:`GatewayConfig`; every error names
the file and the dotted key (unknown keys are errors). The files (the config and the
skins it names) are read at the edge: ``seaskin_gateway.config_files.load_gateway_config``.
``docs/gateway.md`` lists the schema; ``seaskin_gateway/data/demo.toml`` is a complete
example. Relative paths are relative to the config file's folder.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .config import Section
from .schema import check_name
from .types import MAX_NODES, SkinGeometry

SkinReader = Callable[[Path | None], SkinGeometry]  # a skin file (None: the default skin)
FILTER_KINDS = ("moving_average", "lowpass", "none")
CAN_LOG_FORMATS = ("blf", "asc", "log", "csv")


@dataclass(frozen=True)
class BusConfig:
    interface: str = "remote"
    channel: str = "ws://127.0.0.1:54701/"
    bitrate: int | None = None
    receive_own_messages: bool = False
    window: int = 4  # reordering window, samples
    gap_s: float = 0.1  # a silence this long resets a node's pending samples
    batch_s: float = 0.0  # after a frame, keep collecting this long before processing
    intake: str = "auto"  # "auto": batch reads where the interface allows; "recv": per frame


@dataclass(frozen=True)
class FingerConfig:
    name: str
    node: int
    skin: SkinGeometry
    frame_id: str = ""


@dataclass(frozen=True)
class ModelConfig:
    path: Path | None = None
    threads: int = 1
    batch: int = 256
    verify_sha256: bool = True


@dataclass(frozen=True)
class BaselineConfig:
    tare_s: float = 0.5
    still_v: float = 0.003
    drift_tau_s: float = 30.0
    contact_on_v: float = 0.004
    contact_off_ratio: float = 0.5
    contact_sigma: float = 8.0
    release_s: float = 0.5
    depth_bin_pa: float = 50_000.0
    pressure_step_pa: float = 5_000.0
    settle_s: float = 10.0
    transient_tau_s: float = 1.0
    chunk: int = 32


@dataclass(frozen=True)
class FilterConfig:
    kind: str = "moving_average"
    window_s: float = 0.02
    cutoff_hz: float = 50.0
    rate_hz: float = 500.0

    @property
    def window_samples(self) -> int:
        return max(1, round(self.window_s * self.rate_hz))


@dataclass(frozen=True)
class LimitsConfig:
    fx: float = 7.5
    fy: float = 7.5
    fz: float = 15.0
    tz: float = 0.045

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.fx, self.fy, self.fz, self.tz)


@dataclass(frozen=True)
class FlagsConfig:
    stale_s: float = 0.1
    depth_timeout_s: float = 1.0
    ood: bool = True


@dataclass(frozen=True)
class ZenohConfig:
    enabled: bool = True
    mode: str = "client"
    connect: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    listen: tuple[str, ...] = ()
    config_file: Path | None = None
    publish_taxels: bool = True
    congestion: str = "drop"  # full-rate streams: "drop" for a slow subscriber, or "block"
    health_period_s: float = 1.0
    status_period_s: float = 1.0


@dataclass(frozen=True)
class MavlinkConfig:
    enabled: bool = True
    url: str = "udpout:127.0.0.1:14550"
    system_id: int = 1
    component_id: int = 158  # MAV_COMP_ID_PERIPHERAL
    rate_hz: float = 10.0
    heartbeat_s: float = 1.0
    alarm_interval_s: float = 5.0
    signing_key: Path | None = None  # MAVLink 2 signing: commands must be signed with it


@dataclass(frozen=True)
class DivelogConfig:
    enabled: bool = False
    folder: Path = Path("divelogs")
    can_format: str = "blf"
    max_bytes: int = 100_000_000
    flush_s: float = 1.0


@dataclass(frozen=True)
class GatewayConfig:
    vehicle: str = "rov1"
    fingers: tuple[FingerConfig, ...] = ()
    bus: BusConfig = field(default_factory=BusConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    baseline: BaselineConfig = field(default_factory=BaselineConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    flags: FlagsConfig = field(default_factory=FlagsConfig)
    zenoh: ZenohConfig = field(default_factory=ZenohConfig)
    mavlink: MavlinkConfig = field(default_factory=MavlinkConfig)
    divelog: DivelogConfig = field(default_factory=DivelogConfig)
    source: Path | None = None

    def finger_by_node(self, node: int) -> FingerConfig | None:
        for f in self.fingers:
            if f.node == node:
                return f
        return None

    def finger_by_name(self, name: str) -> FingerConfig | None:
        for f in self.fingers:
            if f.name == name:
                return f
        return None

    def with_model(self, path: Path | None) -> GatewayConfig:
        return self if path is None else replace(self, model=replace(self.model, path=path))


def _read(sec: Section, default: Any, **limits: Any) -> dict[str, Any]:
    """Every field of the dataclass ``default`` from ``sec`` (same names, same types)."""
    out: dict[str, Any] = {}
    for name in default.__dataclass_fields__:
        value = getattr(default, name)
        lim: dict[str, Any] = limits.get(name, {})
        if isinstance(value, bool):
            out[name] = sec.get(name, bool, value)
        elif isinstance(value, int):
            out[name] = sec.get(name, int, value, **lim)
        elif isinstance(value, float):
            out[name] = sec.get(name, float, value, **lim)
        elif isinstance(value, str):
            out[name] = sec.get(name, str, value, **lim)
    return out


def config_from_section(sec: Section, read_skin: SkinReader) -> GatewayConfig:
    """The config in ``sec``; ``read_skin`` reads each finger's skin file."""
    gw = sec.section("gateway")
    vehicle = gw.get("vehicle", str, "rov1")
    try:
        check_name("vehicle", vehicle)
    except ValueError as exc:
        raise gw.error("vehicle", str(exc)) from None
    gw.done()

    b = sec.section("bus")
    bus = BusConfig(interface=b.get("interface", str, "remote"),
                    channel=b.get("channel", str, BusConfig.channel),
                    bitrate=b.get("bitrate", int, None, min=10_000, max=8_000_000),
                    receive_own_messages=b.get("receive_own_messages", bool, False),
                    window=b.get("window", int, 4, min=1, max=64),
                    gap_s=b.get("gap_s", float, 0.1, min=0.001),
                    batch_s=b.get("batch_s", float, 0.0, min=0.0, max=0.1),
                    intake=b.get("intake", str, "auto", choices=("auto", "recv")))
    b.done()

    fingers: list[FingerConfig] = []
    tables = sec.sections("finger")
    if not tables:
        raise sec.error("finger", "at least one [[finger]] (name, node) is required")
    for t in tables:
        name = t.get("name", str)
        try:
            check_name("finger", name)
        except ValueError as exc:
            raise t.error("name", str(exc)) from None
        node = t.get("node", int, min=0, max=MAX_NODES - 1)
        if any(f.node == node for f in fingers):
            raise t.error("node", f"node {node} is already used by another finger")
        if any(f.name == name for f in fingers):
            raise t.error("name", f"finger name {name!r} is used twice")
        skin_path = t.get_path("skin", None, must_exist=True)
        frame_id = t.get("frame_id", str, "")
        t.done()
        fingers.append(FingerConfig(name, node, read_skin(skin_path), frame_id))

    m = sec.section("model")
    model = ModelConfig(path=m.get_path("path", None),
                        threads=m.get("threads", int, 1, min=1, max=64),
                        batch=m.get("batch", int, 256, min=1, max=65536),
                        verify_sha256=m.get("verify_sha256", bool, True))
    m.done()

    bl = sec.section("baseline")
    pos = {"min": 1e-9}
    baseline = BaselineConfig(**_read(
        bl, BaselineConfig(), tare_s=pos, still_v=pos, drift_tau_s=pos, contact_on_v=pos,
        contact_off_ratio={"min": 0.0, "max": 1.0}, contact_sigma={"min": 0.0},
        release_s={"min": 0.0}, depth_bin_pa=pos, pressure_step_pa=pos,
        settle_s={"min": 0.0}, transient_tau_s=pos, chunk={"min": 1, "max": 4096}))
    bl.done()

    fl = sec.section("filter")
    filt = FilterConfig(kind=fl.get("kind", str, "moving_average", choices=FILTER_KINDS),
                        window_s=fl.get("window_s", float, 0.02, min=0.0),
                        cutoff_hz=fl.get("cutoff_hz", float, 50.0, min=1e-3),
                        rate_hz=fl.get("rate_hz", float, 500.0, min=1.0))
    fl.done()

    li = sec.section("limits")
    limits = LimitsConfig(**_read(li, LimitsConfig(), fx=pos, fy=pos, fz=pos, tz=pos))
    li.done()

    fg = sec.section("flags")
    flags = FlagsConfig(**_read(fg, FlagsConfig(), stale_s=pos, depth_timeout_s=pos))
    fg.done()

    z = sec.section("zenoh")
    zen = ZenohConfig(enabled=z.get("enabled", bool, True),
                      mode=z.get("mode", str, "client", choices=("client", "peer", "router")),
                      connect=tuple(z.get_list("connect", str, ["tcp/127.0.0.1:7447"])),
                      listen=tuple(z.get_list("listen", str, [])),
                      config_file=z.get_path("config_file", None, must_exist=True),
                      publish_taxels=z.get("publish_taxels", bool, True),
                      congestion=z.get("congestion", str, "drop", choices=("drop", "block")),
                      health_period_s=z.get("health_period_s", float, 1.0, min=0.01),
                      status_period_s=z.get("status_period_s", float, 1.0, min=0.01))
    z.done()

    mv = sec.section("mavlink")
    mav = MavlinkConfig(enabled=mv.get("enabled", bool, True),
                        url=mv.get("url", str, MavlinkConfig.url),
                        system_id=mv.get("system_id", int, 1, min=1, max=255),
                        component_id=mv.get("component_id", int, 158, min=1, max=255),
                        rate_hz=mv.get("rate_hz", float, 10.0, min=0.1, max=1000.0),
                        heartbeat_s=mv.get("heartbeat_s", float, 1.0, min=0.1),
                        alarm_interval_s=mv.get("alarm_interval_s", float, 5.0, min=0.0),
                        signing_key=mv.get_path("signing_key", None, must_exist=True))
    mv.done()

    dl = sec.section("divelog")
    dive = DivelogConfig(enabled=dl.get("enabled", bool, False),
                         folder=dl.get_path("folder", "divelogs"),
                         can_format=dl.get("can_format", str, "blf", choices=CAN_LOG_FORMATS),
                         max_bytes=dl.get("max_bytes", int, 100_000_000, min=0),
                         flush_s=dl.get("flush_s", float, 1.0, min=0.01, max=1.0))
    dl.done()
    sec.done()
    return GatewayConfig(vehicle, tuple(fingers), bus, model, baseline, filt, limits, flags,
                         zen, mav, dive, sec.path)
