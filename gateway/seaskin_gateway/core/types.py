"""Value types shared by the gateway, the simulator and the host tools.

All are frozen dataclasses: a value, once made, never changes. Units are SI unless a
field name says otherwise (``_pa``, ``_c``, ``_ms``, ``_mm``).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

CHANNELS_PER_NODE = 8
FRAMES_PER_SAMPLE = 4
MAX_NODES = 8


class Command(enum.IntEnum):
    """SKIN_CMD ``cmd`` codes (see the DBC's value table)."""

    START_STREAMING = 1
    STOP_STREAMING = 2
    SET_SAMPLE_RATE = 3
    REQUEST_STATUS = 4


class SkinError(enum.IntFlag):
    """SKIN_STATUS error bits."""

    NONE = 0
    ADC_FAULT = 1
    BROWN_OUT = 2
    OVER_TEMPERATURE = 4
    WATCHDOG_RESET = 8


class Flag(enum.StrEnum):
    """Conditions attached to a wrench. A wrench with no flags is good to use."""

    SATURATED = "saturated"  # a taxel channel at ADC full scale
    OVERLOAD = "overload"  # a wrench component beyond its configured limit
    STALE = "stale"  # no complete sample within the timeout
    BASELINE_UNSETTLED = "baseline_unsettled"  # no baseline yet, or still equilibrating
    DEPTH_UNKNOWN = "depth_unknown"  # no (valid) DEPTH frame recently
    OUT_OF_DISTRIBUTION = "out_of_distribution"  # taxel pattern far from the training data
    SENSOR_FAULT = "sensor_fault"  # SKIN_STATUS error bits or DEPTH sensor fault
    CONTACT = "contact"  # the contact detector says the skin is loaded
    NO_MODEL = "no_model"  # no model for this skin: the wrench is NaN (taxels still valid)
    TAXEL_DRIFT = "taxel_drift"  # a taxel's baseline moved off the skin's common patterns
    TAXEL_STUCK = "taxel_stuck"  # a taxel repeats its exact reading: a dead channel


@dataclass(frozen=True, slots=True)
class TaxelFrame:
    """One decoded TAXEL_n_k frame: two channels of one sample."""

    node: int
    part: int  # k = 0..3: carries channels 2k and 2k+1
    seq: int
    counts: tuple[int, int]
    saturated: tuple[bool, bool]
    timestamp: float = 0.0


@dataclass(frozen=True, slots=True)
class SkinStatus:
    """One decoded SKIN_STATUS_n frame."""

    node: int
    uptime_ms: int
    sample_rate_hz: int
    fw_version: int
    errors: SkinError
    timestamp: float = 0.0


@dataclass(frozen=True, slots=True)
class SkinIdChunk:
    """One decoded SKIN_ID_n frame: chunk ``chunk`` of the skin's serial.

    ``length`` and ``crc`` describe the whole serial (the same in every chunk);
    ``text`` is this chunk's characters, NUL padding after the serial's end included.
    """

    node: int
    chunk: int
    length: int
    crc: int
    text: bytes
    timestamp: float = 0.0


@dataclass(frozen=True, slots=True)
class SkinSerial:
    """A node's skin serial, reassembled from its SKIN_ID chunks ('' if none is programmed)."""

    node: int
    serial: str
    timestamp: float = 0.0


@dataclass(frozen=True, slots=True)
class DepthReading:
    """One decoded DEPTH frame."""

    seq: int
    pressure_pa: int
    temperature_c: float
    sensor_fault: bool
    timestamp: float = 0.0
    source: str = "bus"  # "bus": a DEPTH frame; "vehicle": the autopilot's (BlueOS)
    attitude: tuple[float, float, float] | None = None  # vehicle roll, pitch, yaw (rad)


@dataclass(frozen=True, slots=True)
class SkinCommand:
    """One SKIN_CMD_n frame (gateway to skin node)."""

    node: int
    cmd: Command
    arg: int = 0


@dataclass(frozen=True, slots=True)
class Sample:
    """All eight channels of one (node, seq): the four TAXEL frames assembled.

    ``timestamp`` is the bus timestamp of the sample's first frame.
    """

    node: int
    seq: int
    timestamp: float
    counts: tuple[int, ...]  # CHANNELS_PER_NODE ADC counts
    saturated: tuple[bool, ...]  # CHANNELS_PER_NODE flags


@dataclass(frozen=True, slots=True)
class Wrench:
    """A grip wrench in the skin frame: force in N, torque about the skin normal in N·m.

    Shaped after ``geometry_msgs/WrenchStamped`` restricted to the axes the skin senses.
    """

    fx: float
    fy: float
    fz: float
    tz: float
    frame_id: str = ""
    timestamp: float = 0.0
    flags: frozenset[Flag] = field(default_factory=frozenset)

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.fx, self.fy, self.fz, self.tz)


class TaxelKind(enum.StrEnum):
    NORMAL = "normal"
    SHEAR = "shear"


@dataclass(frozen=True, slots=True)
class Taxel:
    """One taxel of a skin.

    ``position_mm`` is (x, y) in the skin frame (origin at the expected contact centre,
    z along the outward normal). ``axis`` is the principal axis of sensitivity as a
    unit 3-vector: n for a normal taxel, s1 for a shear taxel. ``channel`` is the ADC
    channel it is wired to; ``cell`` its (row, col) in the tactile image.
    """

    name: str
    kind: TaxelKind
    channel: int
    position_mm: tuple[float, float]
    axis: tuple[float, float, float]
    cell: tuple[int, int]


@dataclass(frozen=True, slots=True)
class SkinGeometry:
    """A skin's taxels (in the order models see them) and its tactile-image shape."""

    name: str
    taxels: tuple[Taxel, ...]
    image_shape: tuple[int, int]
    source: str = ""

    @property
    def taxel_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.taxels)

    @property
    def channels(self) -> tuple[int, ...]:
        return tuple(t.channel for t in self.taxels)

    def taxel(self, name: str) -> Taxel:
        for t in self.taxels:
            if t.name == name:
                return t
        raise KeyError(name)
