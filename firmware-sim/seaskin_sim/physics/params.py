"""Every number the skin model uses, with where it comes from.

Sources are Peltola (2022), "the dissertation": chapter 3 (the skin, its pressure tests)
and chapter 4 (the taxel model, eq. 4.1–4.9, and the measured responses, Fig. 4.6/4.7).
Where the dissertation gives a number it is used as is (bridge excitation 0.25 V,
AD620 amplifier, 500 Hz, 4 mm skin, 10 s–40 min equilibration, 220 N, ±30 N·mm);
where it shows only a shape (the figures' axes are not in the text) the magnitude is an
assumption, chosen so that the signals land in the DAQ's range as §4.5.2 says they
did, and marked *assumed* below. docs/simulator.md has the same table.

A skin is :class:`SkinParams`: the nominal design (:func:`nominal_params`) or one
fabricated skin (:func:`fabricate`), which perturbs the design with seeded,
serial-specific variability so two skins are alike but not identical (§4.6.1.1:
"variability during fabrication").
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, replace

import numpy as np
from seaskin_gateway.core.types import SkinGeometry, TaxelKind

# -- skin-wide constants -------------------------------------------------------------

#: Bridge excitation (V), §4.5.2: "each Wheatstone bridge was excited at 0.25 V".
BRIDGE_EXCITATION_V = 0.25
#: Instrumentation-amplifier gain (AD620, §4.5.2). *Assumed* 200: it maps the taxels'
#: working range (a few % ΔR/R0) to a few hundred mV, inside the ±1.2 V ADC, as §4.5.2's
#: "[-1.5, 1.5] V range" suggests; 40 N normal load then drives N1/N2 to full scale.
AMP_GAIN = 200.0
#: White output noise (V rms). *Assumed*: AD620's 9 nV/√Hz × gain 200 over 250 Hz is
#: 28 µV; liquid-metal contact noise and EMI make the real figure larger. 0.3 mV is
#: ~0.2 % of a 5 N shear response, consistent with §4.5.4.1 needing only a 50 Hz
#: moving average.
NOISE_V_RMS = 3.0e-4
#: Amplifier offset random walk (V/√s). *Assumed* small: slow drift between tares.
DRIFT_V_PER_SQRT_S = 2.0e-5

#: Spatial decay length (mm) of load-induced deformation away from the contact centre:
#: w(d) = 1 / (1 + (d/λ)²). *Assumed* ~3× the 4 mm skin thickness (§3.3.2), so taxels
#: 8–10 mm out still see ~60 % (the skin "moves monolithically", §4.1).
DECAY_LENGTH_MM = 12.0
#: Torsion normaliser (mm): a torque τ (N·mm) deforms the skin at radius vector d by
#: τ·(ẑ × d)/R_t² (eq. 4.5 with a rigid-rotation magnitude ∝ |d|). *Assumed* so that
#: L′/R′ see ~2–3 N-equivalent at 30 N·mm (§4.5.3.1's torque range), comparable to
#: the ±5 N shear range, as Fig. 4.7 shows them clearly.
TORSION_RADIUS_MM = 6.0
#: Shear strain saturation (N-equivalent) of the elastomer: x_s·tanh(x/x_s).
#: *Assumed*: ~3.5 % compression of the response at 5 N, strong beyond 15 N.
SHEAR_SATURATION_N = 15.0
#: Normal stiffening scale (N): compression F → F0·ln(1 + F/F0). *Assumed*; gives the
#: concave, monotonic 0–220 N curve of Fig. 3.5b.
NORMAL_STIFFENING_N = 40.0
#: Secondary-axis skew scale (N-equivalent): the unsigned response grows as
#: a²/(|a| + a0) (Fig. 4.2c/d: skew along s2 lengthens the channel either way).
SECONDARY_KNEE_N = 2.0

#: Viscoelastic creep (Prony series) of the silicone (DS-30, §3.3.2): fractions of the
#: equilibrium deformation that arrive with time constants (s). *Assumed*; they give
#: the ramp hysteresis and hold creep the dissertation avoids by taking "equilibrated"
#: hold samples (§4.5.4.2) and equilibrated points (Fig. 4.7 caption).
CREEP_FRACTIONS = (0.06, 0.04)
CREEP_TAU_S = (0.25, 3.0)
#: Rate-independent hysteresis: half-width of a play operator on the wrench, as a
#: fraction of the load (unloading reads higher than loading). *Assumed* 2 %.
HYSTERESIS_FRACTION = 0.02

#: Pressure-step equilibration (§3.4.2): after a step, the baseline recovers over
#: "10 sec and 40 min, with higher pressures exhibiting longer equilibration times".
#: Equilibration time (to 2 %, ≈ 4 time constants) is log-linear in pressure between
#: the two measured ends (103 kPa → 10 s, 830 kPa → 40 min), clamped outside.
EQUILIBRATION_LOW = (103.0, 10.0)  # (kPa, s)
EQUILIBRATION_HIGH = (830.0, 2400.0)
#: Magnitude of the transient: ΔR/R0 per kPa of step, drawn per taxel (sign too).
#: *Assumed* 1e-5/kPa (a 100 kPa step reads like ~0.1 N of shear before it settles; a
#: 100 m descent at 1 m/s leaves the baseline ~60 mV off, decaying over tens of minutes);
#: the equilibrated baseline itself does not depend on pressure (Fig. 3.5a).
PRESSURE_TRANSIENT_PER_KPA = 1.0e-5

#: Baseline temperature coefficient: EGaIn's resistance rises with temperature.
#: ΔR0/R0 = α·(T − 20 °C) with α = 8.6e-4 /K. *Not in the dissertation* (it reports no
#: temperature tests): the order of magnitude of liquid gallium alloys' resistivity
#: coefficient. The completion resistors of the bridge do not drift, so this is an
#: offset (and a ≤2 % scale via the bridge) on each taxel.
TEMPERATURE_COEFF_PER_K = 8.6e-4
#: Thermal time constant of the 4 mm skin over the finger core (s). *Assumed*.
THERMAL_TAU_S = 60.0
REFERENCE_TEMPERATURE_C = 20.0


@dataclass(frozen=True, slots=True)
class TaxelParams:
    """One taxel's response parameters (ΔR/R0 is its relative resistance change).

    ``position_mm`` is the taxel's *effective* origin (design position plus fabrication
    offset); ``s1`` its in-plane principal axis (unit; unused for normal taxels).
    """

    name: str
    kind: TaxelKind
    channel: int
    position_mm: tuple[float, float]
    s1: tuple[float, float]
    #: ΔR/R0 per N-equivalent along s1 (shear, signed) or per N of compression (normal).
    gain: float
    #: Shear: unsigned secondary-axis gain relative to ``gain`` (Fig. 4.2c/d).
    secondary: float = 0.0
    #: Shear: gain for compression along s1 relative to tension (§4.4.1.2, thick skin).
    compression: float = 1.0
    #: Shear: ΔR/R0 per N of normal load, weighted by proximity (§4.4.2.1: shear taxels
    #: "also respond to deformations normal to the skin's surface").
    normal_coupling: float = 0.0
    #: Normal: ΔR/R0 per N of in-plane force (x, y) (§4.4.1.1: "planar shear can create a
    #: measurable taxel response"): pressure redistribution by the shear moment.
    shear_coupling: tuple[float, float] = (0.0, 0.0)
    #: Normal: ΔR/R0 per N·mm of torque ("furling and unfurling the spiral", §4.6.1.2).
    torque_gain: float = 0.0
    #: Normal: the torque (N·mm) past which the response bends (N2: −20 N·mm, Fig. 4.7)
    #: and the slope ratio beyond it.
    torque_knee: float = -20.0
    torque_knee_ratio: float = 1.0
    #: Monolithic cross-talk (Fig. 4.7: "all taxels exhibit some sensitivity"):
    #: ΔR/R0 per (N, N, N, 10 N·mm) of (fx, fy, fz, τz).
    crosstalk: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    #: ΔR/R0 per kPa of a pressure step, before it equilibrates (§3.4.2).
    pressure_transient: float = 0.0
    #: Bridge imbalance at zero load (ΔR/R0 of the taxel vs its completion resistors).
    bridge_offset: float = 0.0


@dataclass(frozen=True, slots=True)
class SkinParams:
    """A whole skin: its taxels and the skin-wide constants above."""

    serial: str
    taxels: tuple[TaxelParams, ...]
    amp_gain: float = AMP_GAIN
    amp_offset_v: tuple[float, ...] = (0.0,) * 8
    excitation_v: float = BRIDGE_EXCITATION_V
    noise_v: float = NOISE_V_RMS
    drift_v_per_sqrt_s: float = DRIFT_V_PER_SQRT_S
    decay_mm: float = DECAY_LENGTH_MM
    torsion_mm: float = TORSION_RADIUS_MM
    shear_saturation_n: float = SHEAR_SATURATION_N
    normal_stiffening_n: float = NORMAL_STIFFENING_N
    secondary_knee_n: float = SECONDARY_KNEE_N
    creep_fractions: tuple[float, ...] = CREEP_FRACTIONS
    creep_tau_s: tuple[float, ...] = CREEP_TAU_S
    hysteresis: float = HYSTERESIS_FRACTION
    temperature_coeff: float = TEMPERATURE_COEFF_PER_K
    thermal_tau_s: float = THERMAL_TAU_S

    @property
    def channels(self) -> tuple[int, ...]:
        return tuple(t.channel for t in self.taxels)

    def taxel(self, name: str) -> TaxelParams:
        for t in self.taxels:
            if t.name == name:
                return t
        raise KeyError(name)


# -- the nominal design ---------------------------------------------------------------

#: Systematic offsets of effective taxel origins (mm) that Fig. 4.7's discussion
#: infers: R's origin "displaced slightly along the −y global axis" (its weakly
#: negative torque slope), and D, embedded between the faces, slightly off its axis.
_EFFECTIVE_OFFSET_MM = {"R": (0.0, -1.0), "D": (-0.8, 0.0)}

#: Per-taxel nominal values, *assumed* magnitudes with the qualitative pattern of
#: Fig. 4.6/4.7 and Table 4.1 (shear ≈ 1 %/N along s1; normal ≈ 0.45 %/N; N2's torque
#: response appreciable and bending past −20 N·mm, N1's smaller; D softer in
#: compression, "compressible inhomogeneities", §4.6.1.2).
_SHEAR_GAIN = 0.010
_NORMAL_GAIN = 0.0045
_NOMINAL: dict[str, dict[str, object]] = {
    "N1": dict(shear_coupling=(0.0020, -0.0006), torque_gain=2.0e-4, torque_knee=-25.0,
               torque_knee_ratio=0.8, pressure_transient=1.0),
    "N2": dict(shear_coupling=(0.0015, 0.0006), torque_gain=3.5e-4, torque_knee=-20.0,
               torque_knee_ratio=0.35, pressure_transient=0.8),
    "L": dict(secondary=0.12, compression=0.85, normal_coupling=0.0030,
              pressure_transient=-0.6),
    "R": dict(secondary=0.12, compression=0.85, normal_coupling=0.0030,
              pressure_transient=-0.7),
    "L'": dict(secondary=0.12, compression=0.85, normal_coupling=0.0030,
               pressure_transient=-0.5),
    "R'": dict(secondary=0.12, compression=0.85, normal_coupling=0.0030,
               pressure_transient=-0.5),
    "D": dict(secondary=0.25, compression=0.6, normal_coupling=0.0020,
              pressure_transient=0.6),
}


def nominal_params(geometry: SkinGeometry, serial: str = "nominal") -> SkinParams:
    """The design skin: geometry from the skin file, responses from the table above.

    Taxels not in the table (another layout) get the generic values of their kind.
    """
    taxels = []
    for t in geometry.taxels:
        base = dict(_NOMINAL.get(t.name, {}))
        dx, dy = _EFFECTIVE_OFFSET_MM.get(t.name, (0.0, 0.0))
        ax, ay = t.axis[0], t.axis[1]
        norm = math.hypot(ax, ay)
        s1 = (ax / norm, ay / norm) if norm > 1e-9 else (1.0, 0.0)
        gain = _NORMAL_GAIN if t.kind is TaxelKind.NORMAL else _SHEAR_GAIN
        if t.kind is TaxelKind.SHEAR:
            base.setdefault("secondary", 0.12)
            base.setdefault("compression", 0.85)
            base.setdefault("normal_coupling", 0.002)
        rel = base.pop("pressure_transient", 0.5)
        pt = float(rel) * PRESSURE_TRANSIENT_PER_KPA  # type: ignore[arg-type]
        taxels.append(TaxelParams(
            name=t.name, kind=t.kind, channel=t.channel,
            position_mm=(t.position_mm[0] + dx, t.position_mm[1] + dy), s1=s1, gain=gain,
            pressure_transient=pt, **base))  # type: ignore[arg-type]
    return SkinParams(serial=serial, taxels=tuple(taxels))


# -- fabrication variability ------------------------------------------------------------

#: Fabrication spreads (1 σ), *assumed*: the dissertation names the causes (taxel
#: placement, "thicker material surrounding one edge", §4.6.1.1) but not their size.
GAIN_SPREAD = 0.08  # relative
ANGLE_SPREAD_DEG = 2.0  # rotation of s1 ("on-axis" taxels slightly off-axis)
POSITION_SPREAD_MM = 0.5
CROSSTALK_SPREAD = 0.06  # of the taxel's gain, per unit load
BRIDGE_OFFSET_SPREAD = 0.004  # ΔR/R0 of imbalance (resistor and taxel tolerance)
AMP_OFFSET_SPREAD_V = 0.002
AMP_GAIN_SPREAD = 0.01  # gain-resistor tolerance


def serial_seed(serial: str) -> int:
    """A stable 64-bit seed from a skin serial (same serial, same skin, every run)."""
    return int.from_bytes(hashlib.sha256(serial.encode()).digest()[:8], "little")


def fabricate(geometry: SkinGeometry, serial: str, variability: float = 1.0) -> SkinParams:
    """One fabricated skin: the nominal design perturbed by serial-seeded variability.

    ``variability`` scales every spread (0 gives the nominal design with this serial).
    """
    nominal = nominal_params(geometry, serial)
    rng = np.random.default_rng(serial_seed(serial))
    v = float(variability)
    taxels = []
    for t in nominal.taxels:
        ang = math.radians(rng.normal(0.0, ANGLE_SPREAD_DEG) * v)
        c, s = math.cos(ang), math.sin(ang)
        s1 = (c * t.s1[0] - s * t.s1[1], s * t.s1[0] + c * t.s1[1])
        pos = (t.position_mm[0] + rng.normal(0.0, POSITION_SPREAD_MM) * v,
               t.position_mm[1] + rng.normal(0.0, POSITION_SPREAD_MM) * v)
        g = t.gain * max(0.5, 1.0 + rng.normal(0.0, GAIN_SPREAD) * v)
        xt = tuple(float(rng.normal(0.0, CROSSTALK_SPREAD) * v * t.gain) for _ in range(4))
        taxels.append(replace(
            t, s1=s1, position_mm=pos, gain=g,
            secondary=t.secondary * max(0.3, 1.0 + rng.normal(0.0, 0.15) * v),
            normal_coupling=t.normal_coupling * max(0.3, 1.0 + rng.normal(0.0, 0.15) * v),
            crosstalk=(xt[0], xt[1], xt[2], xt[3]),
            pressure_transient=t.pressure_transient * (1.0 + rng.normal(0.0, 0.2) * v),
            bridge_offset=float(rng.normal(0.0, BRIDGE_OFFSET_SPREAD) * v)))
    amp_offset = tuple(float(rng.normal(0.0, AMP_OFFSET_SPREAD_V) * v) for _ in range(8))
    gain = AMP_GAIN * (1.0 + rng.normal(0.0, AMP_GAIN_SPREAD) * v)
    return replace(nominal, taxels=tuple(taxels), amp_offset_v=amp_offset, amp_gain=gain)
