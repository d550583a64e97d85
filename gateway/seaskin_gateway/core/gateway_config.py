"""The gateway's TOML configuration: every table, key, default and limit in one place.

:func:`config_from_section` returns a frozen :class:`GatewayConfig`; every error names
the file and the dotted key (unknown keys are errors). The files (the config and the
skins it names) are read at the edge: ``seaskin_gateway.config_files.load_gateway_config``.
``docs/gateway.md`` lists the schema; ``seaskin_gateway/data/demo.toml`` is a complete
example. Relative paths are relative to the config file's folder.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .config import Section, limits, read_fields, read_table, setting
from .schema import check_name
from .types import MAX_NODES, SkinGeometry

SkinReader = Callable[[Path | None], SkinGeometry]  # a skin file (None: the default skin)
FILTER_KINDS = ("moving_average", "lowpass", "none")
CAN_LOG_FORMATS = ("blf", "asc", "log", "csv")


POSITIVE = 1e-9  # the least value of a quantity that must be > 0


def _name(kind: str) -> Callable[[str], object]:
    return lambda value: check_name(kind, value)


@dataclass(frozen=True)
class BusConfig:
    interface: str = "remote"
    channel: str = "ws://127.0.0.1:54701/"
    bitrate: int | None = setting(None, min=10_000, max=8_000_000)
    receive_own_messages: bool = False
    window: int = setting(4, min=1, max=64)  # reordering window, samples
    gap_s: float = setting(0.1, min=0.001)  # a silence this long resets a node's pending samples
    # the most a frame waits for others to join its turn (adaptive coalescing)
    max_coalesce_ms: float = setting(4.0, min=0.0, max=100.0)
    # "auto": batch reads where the interface allows; "recv": per frame
    intake: str = setting("auto", choices=("auto", "recv"))


@dataclass(frozen=True)
class FingerConfig:
    name: str = field(metadata=limits(check=_name("finger")))
    node: int = field(metadata=limits(min=0, max=MAX_NODES - 1))
    skin: SkinGeometry  # key "skin": the path of its file (default: the packaged skin)
    frame_id: str = ""


@dataclass(frozen=True)
class ModelConfig:
    path: Path | None = None  # one model for every finger
    # a library of models, each finger's chosen by its skin's serial (not with path)
    folder: Path | None = field(default=None, metadata=limits(must_exist=True))
    # with folder: the model for skins the folder has none for (only when given)
    generic: Path | None = field(default=None, metadata=limits(must_exist=True))
    threads: int = setting(1, min=1, max=64)
    batch: int = setting(256, min=1, max=65536)
    verify_sha256: bool = True


@dataclass(frozen=True)
class BaselineConfig:
    tare_s: float = setting(0.5, min=POSITIVE)
    still_v: float = setting(0.003, min=POSITIVE)
    drift_tau_s: float = setting(2.0, min=POSITIVE)
    contact_on_v: float = setting(0.004, min=POSITIVE)
    contact_off_ratio: float = setting(0.5, min=0.0, max=1.0)
    contact_release_ratio: float = setting(0.05, min=0.0, max=1.0)
    contact_sigma: float = setting(8.0, min=0.0)
    release_s: float = setting(0.5, min=0.0)
    creep_fast: float = setting(0.06, min=0.0, max=0.5)
    creep_fast_tau_s: float = setting(0.25, min=POSITIVE)
    creep_slow: float = setting(0.04, min=0.0, max=0.5)
    creep_slow_tau_s: float = setting(3.0, min=POSITIVE)
    pressure_step_pa: float = setting(5_000.0, min=POSITIVE)
    settle_s: float = setting(10.0, min=0.0)
    transient_tau_s: float = setting(1.0, min=POSITIVE)
    chunk: int = setting(32, min=1, max=4096)


@dataclass(frozen=True)
class FilterConfig:
    kind: str = setting("moving_average", choices=FILTER_KINDS)
    window_s: float = setting(0.02, min=0.0)
    cutoff_hz: float = setting(50.0, min=1e-3)
    rate_hz: float = setting(500.0, min=1.0)

    @property
    def window_samples(self) -> int:
        return max(1, round(self.window_s * self.rate_hz))


@dataclass(frozen=True)
class LimitsConfig:
    fx: float = setting(7.5, min=POSITIVE)
    fy: float = setting(7.5, min=POSITIVE)
    fz: float = setting(15.0, min=POSITIVE)
    tz: float = setting(0.045, min=POSITIVE)

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.fx, self.fy, self.fz, self.tz)


@dataclass(frozen=True)
class FlagsConfig:
    stale_s: float = setting(0.1, min=POSITIVE)
    depth_timeout_s: float = setting(1.0, min=POSITIVE)
    ood: bool = True
    # the contact-centre score judged on the grasp's pooled estimate (core/novelty.py
    # GraspNovelty), not sample by sample; and the hysteresis band about its limit. Off:
    # on the dive not used for tuning it flags no fewer grasps (docs/host-tools.md)
    ood_per_grasp: bool = False
    ood_contact_band_mm: float = setting(0.0, min=0.0)
    # the OOD flag held over this window (core/debounce.py): on once half its samples
    # were out of distribution, off once none was; 0: sample by sample
    ood_window_s: float = setting(0.05, min=0.0, max=5.0)
    # a taxel that has read the exact same value this long is stuck (core/stuck.py): a
    # live channel's noise is thousands of ADC counts, it never repeats for long
    stuck_s: float = setting(0.05, min=POSITIVE, max=60.0)


@dataclass(frozen=True)
class ZenohConfig:
    enabled: bool = True
    # "auto": a client of the router at `connect` if one answers there (BlueOS's zenohd),
    # else a router of our own listening on those endpoints (decided once, at start)
    mode: str = setting("client", choices=("client", "peer", "router", "auto"))
    connect: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    listen: tuple[str, ...] = ()
    config_file: Path | None = field(default=None, metadata=limits(must_exist=True))
    publish_taxels: bool = True
    publish_grip: bool = True  # …/grip (when the grip stage runs)
    # …/grip samples a second per finger at most (0: every sample); a sample with an
    # event or a new grasp state or slip is always published
    grip_rate_hz: float = setting(100.0, min=0.0)
    # full-rate streams: "drop" for a slow subscriber, or "block"
    congestion: str = setting("drop", choices=("drop", "block"))
    health_period_s: float = setting(1.0, min=0.01)
    status_period_s: float = setting(1.0, min=0.01)
    probe_timeout_s: float = setting(0.5, min=0.01, max=10.0)  # mode "auto": the probe's bound


@dataclass(frozen=True)
class MavlinkConfig:
    enabled: bool = True
    url: str = "udpout:127.0.0.1:14550"
    system_id: int = setting(1, min=1, max=255)
    component_id: int = setting(158, min=1, max=255)  # MAV_COMP_ID_PERIPHERAL
    rate_hz: float = setting(10.0, min=0.1, max=1000.0)
    heartbeat_s: float = setting(1.0, min=0.1)
    alarm_interval_s: float = setting(5.0, min=0.0)
    # MAVLink 2 signing: commands must be signed with it
    signing_key: Path | None = field(default=None, metadata=limits(must_exist=True))


@dataclass(frozen=True)
class DivelogConfig:
    enabled: bool = False
    folder: Path = Path("divelogs")
    can_format: str = setting("blf", choices=CAN_LOG_FORMATS)
    max_bytes: int = setting(100_000_000, min=0)
    flush_s: float = setting(1.0, min=0.01, max=1.0)


DEPTH_SOURCES = ("bus", "vehicle", "auto")
VEHICLE_DEPTH_MESSAGES = ("SCALED_PRESSURE2", "SCALED_PRESSURE", "SCALED_PRESSURE3",
                          "VFR_HUD", "GLOBAL_POSITION_INT")


@dataclass(frozen=True)
class DepthConfig:
    """Where depth comes from: the skin bus's DEPTH frames, or the vehicle's autopilot
    (BlueOS mavlink-server's Zenoh keys ``mavlink/<system_id>/<component_id>/<message>``)."""

    # "bus": DEPTH frames only; "vehicle": the vehicle's only; "auto": the vehicle's while
    # the bus has sent no DEPTH for flags.depth_timeout_s
    source: str = setting("bus", choices=DEPTH_SOURCES)
    system_id: int = setting(1, min=1, max=255)  # the autopilot's MAVLink ids
    component_id: int = setting(1, min=1, max=255)
    message: str = setting("SCALED_PRESSURE2", choices=VEHICLE_DEPTH_MESSAGES)
    attitude: bool = True  # also take ATTITUDE (roll, pitch, yaw) from the vehicle


@dataclass(frozen=True)
class BlueosConfig:
    """The BlueOS extension's page (``/register_service`` and a status page) and log file."""

    enabled: bool = False
    port: int = setting(9341, min=0, max=65535)  # 0: any free port (tests)
    host: str = "0.0.0.0"
    log_folder: Path | None = None  # also write the gateway's log here (rotating)


ASSIST_MODES = ("off", "advise", "servo")
GRIP_DETECTORS = ("slip", "cone")


@dataclass(frozen=True)
class GripConfig:
    """Grasp state, grip margin and slip (``core.grip``), and the assist to the gripper."""

    enabled: bool = True
    mu: float = setting(0.8, min=POSITIVE)  # prior friction coefficient (the fixed-μ rule)
    min_fz: float = setting(0.5, min=0.0)  # |fz| below this is contact, not a grasp
    # "advise": STATUSTEXT to the pilot; "servo": squeeze harder on the gripper's servo
    assist: str = setting("off", choices=ASSIST_MODES)
    servo_channel: int = setting(9, min=1, max=16)  # MAV_CMD_DO_SET_SERVO instance
    pwm_open_us: int = setting(1100, min=500, max=2500)
    pwm_closed_us: int = setting(1900, min=500, max=2500)
    pwm_step_us: int = setting(25, min=1, max=500)  # the most one assist command moves
    rate_hz: float = setting(20.0, min=0.1, max=50.0)  # assist commands per second, at most
    force_ceiling_n: float = setting(12.0, min=POSITIVE)  # |fz| the assist never squeezes past
    low_margin: float = setting(0.2, min=0.0, max=1.0)  # the assist acts below this margin
    ceiling_margin: float = setting(0.1, min=0.0, max=0.5)  # the assist stops this share below
    # the gripper's calibration: its force per finger at pwm_closed_us (force ∝ travel from
    # pwm_open_us, never above it); then the servo assist's stop is on the force it
    # commands, not on the skin's estimate. 0: not calibrated (the stop on the estimate)
    servo_force_n: float = setting(0.0, min=0.0)
    servo_force_tolerance: float = setting(0.02, min=0.0, max=0.5)  # the calibration's error
    advice_interval_s: float = setting(2.0, min=0.0)  # advise: one text per finger this often
    autopilot_system_id: int = setting(1, min=1, max=255)  # servo commands go to it
    autopilot_component_id: int = setting(1, min=0, max=255)  # (its HEARTBEAT: the link)
    link_timeout_s: float = setting(3.0, min=POSITIVE)  # no autopilot HEARTBEAT: stand down
    settle_s: float = setting(1.0, min=0.0)  # the pilot's commands this quiet before re-arming

    # -- the slip detector (core.grip.SlipDetector; "cone": the fixed-μ rule alone) ----
    detector: str = setting("slip", choices=GRIP_DETECTORS)
    patch_radius_mm: float = setting(2.5, min=POSITIVE)  # contact patch: torsional limit
    mu_min: float = setting(0.05, min=POSITIVE)  # bounds of the online μ estimate
    mu_max: float = setting(2.5, min=POSITIVE)
    mu_gain: float = setting(0.5, min=0.0, max=1.0)  # least weight of one slip's μ
    confidence_slips: float = setting(2.0, min=POSITIVE)  # slips for confidence 0.5
    hf_tau_s: float = setting(0.006, min=POSITIVE)  # taxel band energy smoothing
    quiet_tau_s: float = setting(2.0, min=POSITIVE)  # the finger's quiet band level
    hf_floor_v: float = setting(2e-4, min=POSITIVE)  # V rms, the least quiet level
    hf_on: float = setting(6.0, min=1.0)  # band energy ÷ quiet level: gross slip
    hf_off: float = setting(2.5, min=1.0)  # … below this for restick_s: re-stuck
    slip_margin: float = setting(0.5, min=0.0, max=1.0)  # vibration counts below this
    restick_s: float = setting(0.04, min=0.0)
    drop_s: float = setting(0.02, min=0.0)  # the kinetic drop: |f_t|/fz now vs this long ago
    drop_frac: float = setting(0.07, min=0.0, max=1.0)  # … fell by this share
    drop_min: float = setting(0.04, min=0.0)  # … and by this much (|f_t|/fz, or torsional)
    max_slip_s: float = setting(1.0, min=POSITIVE)  # a "slip" this long, still held: vibration
    pattern_settle_s: float = setting(0.15, min=0.0)  # the shear reference learnt fast
    min_hold_s: float = setting(0.3, min=0.0)  # no slip sooner; the quiet level learns
    pattern_scale: float = setting(0.5, min=POSITIVE)  # shear-pattern change at margin 0
    pattern_min_v: float = setting(0.002, min=0.0)  # least shear-taxel |V| for a pattern
    pattern_tau_s: float = setting(0.01, min=POSITIVE)  # pattern change smoothing
    pattern_ref_tau_s: float = setting(2.0, min=POSITIVE)  # the settled pattern follows
    incipient_margin: float = setting(0.45, min=0.0, max=1.0)  # margin below: incipient
    drop_window_s: float = setting(0.3, min=0.0)  # contact lost this soon after slip: dropped
    # the kinetic drop alone (no incipient flag first): fallen by this share is slip
    drop_alone_frac: float = setting(0.15, min=0.0, max=1.0)
    drop_noise_k: float = setting(4.0, min=0.0)  # … and by this × its rms while holding
    drop_alone_min: float = setting(0.04, min=0.0)  # … and by this much
    # the fingers hold one object: another finger's gross slip (within fuse_s of its
    # onset) with a fall here by drop_frac, fuse_min and out of the noise is slip here too
    fuse_fingers: bool = True
    # a kinetic drop is a kink: the ratio fell in the drop_s before by at most this share
    # of its fall now (a load already falling, a surge receding, is no slip)
    kink_frac: float = setting(0.3, min=0.0)
    fuse_s: float = setting(0.05, min=0.0)
    fuse_min: float = setting(0.01, min=0.0)
    fuse_incipient: bool = True  # … or with incipient slip flagged here
    # the lone kinetic drop falls by at most this share (μk is a good share of μs)
    drop_max_frac: float = setting(0.4, min=0.0, max=1.0)

ROS2_MODES = ("rmw_zenoh", "ros2dds")
_ROS_TOKEN = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def ros_token(kind: str, value: str) -> str:
    """A ROS name token (a node name, one part of a topic): a letter, then letters, digits
    and single underscores, no trailing underscore (the rules of ``rcl``'s validators)."""
    if not _ROS_TOKEN.fullmatch(value) or "__" in value or value.endswith("_"):
        raise ValueError(f"{kind} {value!r} is not a ROS name token (a letter, then letters, "
                         "digits and single underscores)")
    return value


def ros_namespace(value: str) -> str:
    """A ROS namespace: ``/`` or ``/a/b`` of ROS name tokens."""
    if value == "/":
        return value
    if not value.startswith("/") or value.endswith("/"):
        raise ValueError(f"namespace {value!r} must be '/' or start with '/' and not end "
                         "with one")
    for part in value[1:].split("/"):
        ros_token("a namespace part", part)
    return value


@dataclass(frozen=True)
class Ros2Config:
    """ROS 2 over Zenoh (``sinks.ros2_sink``): rmw_zenoh's keys, CDR, attachment and
    liveliness tokens, or zenoh-plugin-ros2dds's plain keys."""

    enabled: bool = False
    domain_id: int = setting(0, min=0, max=232)  # ROS_DOMAIN_ID
    mode: str = setting("rmw_zenoh", choices=ROS2_MODES)
    node: str = setting("seaskin_gateway", check=lambda v: ros_token("node name", v))
    namespace: str = setting("/", check=ros_namespace)  # the node's (topics are absolute)
    topic_root: str = setting("/seaskin", check=ros_namespace)  # <root>/<vehicle>/gripper/…
    publish_wrench: bool = True  # /seaskin/<vehicle>/gripper/<finger>/wrench WrenchStamped
    publish_wrench_filtered: bool = False  # …/wrench_filtered: the filtered wrench
    publish_depth: bool = True  # /seaskin/<vehicle>/depth FluidPressure
    publish_taxels: bool = False  # /seaskin/<vehicle>/gripper/<finger>/taxels Float32MultiArray
    depth_variance: float = setting(0.0, min=0.0)  # Pa², FluidPressure.variance (0: unknown)
    depth_frame_id: str = "depth"  # FluidPressure header.frame_id


@dataclass(frozen=True)
class GatewayConfig:
    vehicle: str = setting("rov1", check=_name("vehicle"))  # in table [gateway]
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
    grip: GripConfig = field(default_factory=GripConfig)
    depth: DepthConfig = field(default_factory=DepthConfig)
    blueos: BlueosConfig = field(default_factory=BlueosConfig)
    ros2: Ros2Config = field(default_factory=Ros2Config)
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
        """``path`` (if given) as the one model for every finger."""
        return self if path is None else replace(self, model=replace(
            self.model, path=path, folder=None, generic=None))

    def with_models(self, folder: Path | None) -> GatewayConfig:
        """``folder`` (if given) as the model library, a model per skin serial."""
        return self if folder is None else replace(self, model=replace(
            self.model, path=None, folder=folder))


def config_from_section(sec: Section, read_skin: SkinReader) -> GatewayConfig:
    """The config in ``sec``; ``read_skin`` reads each finger's skin file."""
    gw = sec.section("gateway")
    vehicle = read_fields(gw, GatewayConfig, only=("vehicle",))["vehicle"]
    gw.done()
    if "batch_s" in sec.section("bus"):  # a fixed cadence: adaptive coalescing has no
        raise sec.section("bus").error(  # equivalent to map it to
            "batch_s", "replaced by bus.max_coalesce_ms (turns coalesce adaptively, "
            "holding a frame back at most this many ms; default 4): remove batch_s")
    bus = read_table(sec, "bus", BusConfig)
    fingers: list[FingerConfig] = []
    tables = sec.sections("finger")
    if not tables:
        raise sec.error("finger", "at least one [[finger]] (name, node) is required")
    for t in tables:
        values = read_fields(t, FingerConfig, skip=("skin",))
        if any(f.node == values["node"] for f in fingers):
            raise t.error("node", f"node {values['node']} is already used by another finger")
        if any(f.name == values["name"] for f in fingers):
            raise t.error("name", f"finger name {values['name']!r} is used twice")
        skin_path = t.get_path("skin", None, must_exist=True)
        t.done()
        skin = read_skin(skin_path)
        if fingers and len(skin.taxels) != len(fingers[0].skin.taxels):
            raise t.error("skin", f"{len(skin.taxels)} taxels, but finger "
                          f"{fingers[0].name!r}'s skin has {len(fingers[0].skin.taxels)}: "
                          "every finger's skin needs the same number of taxels")
        fingers.append(FingerConfig(skin=skin, **values))
    tables_: dict[str, Any] = {name: read_table(sec, name, cls) for name, cls in _TABLES.items()}
    _check_models(sec, tables_["model"])
    _check_grip(sec, tables_["grip"], tables_["limits"])
    if tables_["depth"].source != "bus" and not tables_["zenoh"].enabled:
        raise sec.section("depth").error(
            "source", "the vehicle's depth comes over Zenoh (BlueOS mavlink-server's "
            "mavlink/… keys): needs zenoh.enabled = true, or source = \"bus\"")
    _check_ros2(sec, tables_["ros2"], tables_["zenoh"], vehicle, fingers)
    if tables_["grip"].assist != "off" and not tables_["mavlink"].enabled:
        raise sec.section("grip").error(
            "assist", f"{tables_['grip'].assist!r} speaks to the gripper over MAVLink: set "
            "[mavlink] enabled = true, or assist = \"off\"")
    sec.done()
    return GatewayConfig(vehicle=vehicle, fingers=tuple(fingers), bus=bus, source=sec.path,
                         **tables_)


def _check_models(sec: Section, model: ModelConfig) -> None:
    if model.path is not None and model.folder is not None:
        raise sec.section("model").error(
            "folder", "give path (one model for every finger) or folder (a model per skin, "
            "chosen by its serial), not both")
    if model.generic is not None and model.folder is None:
        raise sec.section("model").error(
            "generic", "a generic model is what a model folder falls back on: set [model] "
            "folder too (path alone already serves every finger)")


def _check_grip(sec: Section, grip: GripConfig, lim: LimitsConfig) -> None:
    if grip.assist == "servo" and grip.force_ceiling_n >= lim.fz:
        raise sec.section("grip").error(
            "force_ceiling_n", f"{grip.force_ceiling_n:g} N must be below the overload limit "
            f"limits.fz = {lim.fz:g} N (the assist squeezes at most to the ceiling)")
    if grip.pwm_open_us == grip.pwm_closed_us:
        raise sec.section("grip").error(
            "pwm_closed_us", "must differ from pwm_open_us (the servo's closing direction)")


def _check_ros2(sec: Section, ros2: Ros2Config, zenoh: ZenohConfig, vehicle: str,
                fingers: list[FingerConfig]) -> None:
    """With [ros2] on, the vehicle and finger names are parts of ROS topic names."""
    if not ros2.enabled:
        return
    if (ros2.mode == "ros2dds" and zenoh.enabled
            and ros2.topic_root.strip("/").split("/")[0] == "seaskin"):
        raise sec.section("ros2").error(
            "topic_root", f"with mode = \"ros2dds\" the keys are the topic names without "
            f"the leading '/': {ros2.topic_root!r} would put raw CDR on the gateway's own "
            "JSON keys (seaskin/<vehicle>/…); choose another root, e.g. \"/ros2/seaskin\"")
    names = [("gateway", "vehicle", vehicle), *(("finger", "name", f.name) for f in fingers)]
    for table, key, value in names:
        try:
            ros_token(f"{table}.{key}", value)
        except ValueError as exc:
            raise sec.section("ros2").error(
                "enabled", f"{exc}: it is part of the ROS 2 topic names") from None


_TABLES: dict[str, type] = {
    "model": ModelConfig, "baseline": BaselineConfig, "filter": FilterConfig,
    "limits": LimitsConfig, "flags": FlagsConfig, "zenoh": ZenohConfig,
    "mavlink": MavlinkConfig, "divelog": DivelogConfig, "grip": GripConfig,
    "depth": DepthConfig, "blueos": BlueosConfig,
    "ros2": Ros2Config,
}
