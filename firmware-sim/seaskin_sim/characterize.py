"""Single-axis characterisation of a simulated skin: the analogues of Fig. 3.5, 4.6, 4.7.

Every point comes from the full model (creep, hysteresis, bridge, ADC, noise) under
the dissertation's protocols: static loads held until equilibrated, 10 N of normal
preload before shear and torque loads (§4.5.3.1), the response taken relative to the
preload alone (eq. 4.10's V₀), and pressure cycles 103–830 kPa for the baseline
(§3.4.2). The data functions are separate from the plotting, so tests can use them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.types import SkinGeometry

from .physics import SkinModel, SkinParams
from .physics.dynamics import equilibration_tau_s
from .scenarios.tracks import Track

FloatArray = npt.NDArray[np.float64]

PRELOAD_N = 10.0
RATE_HZ = 500.0


@dataclass(frozen=True)
class Sweep:
    """Equilibrated responses (mV at the amplifier) of every taxel to static loads."""

    values: FloatArray  # (K,) the swept load
    response_mv: FloatArray  # (K, n_taxels)
    names: tuple[str, ...]


def static_sweep(params: SkinParams, loads: FloatArray, seed: int = 0,
                 pressure_kpa: float = 101.325, preload: float = PRELOAD_N,
                 strain: bool = False) -> FloatArray:
    """Taxel mV (or ΔR/R0 in %, ``strain``) per static wrench (K, 4), minus the preload's.

    Per load: preload ramp (0.5 s) and hold (0.5 s), ramp to preload + load (0.5 s),
    hold 2 s, the last 40 samples averaged (§4.5.4.2), back to zero.
    """
    model = SkinModel(params, RATE_HZ, seed)
    keys: list[tuple[float, list[float]]] = [(0.0, [0.0] * 4)]
    windows = []
    t = 0.5
    pre = [0.0, 0.0, preload, 0.0]
    for w in loads:
        full = [pre[i] + float(w[i]) for i in range(4)]
        keys += [(t, [0.0] * 4), (t + 0.5, pre), (t + 1.0, pre), (t + 1.5, full),
                 (t + 3.5, full), (t + 4.0, [0.0] * 4)]
        windows.append((t + 0.92, t + 1.0, t + 3.42, t + 3.5))
        t += 4.5
    track = Track.of(keys)
    tt = np.arange(0.0, t, 1.0 / RATE_HZ)
    out = model.respond(tt, track(tt), [0.0, 0.0], pressure_kpa, 20.0)
    v = out.strain * 100.0 if strain else out.volts[:, list(params.channels)] * 1000.0
    res = []
    for a, b, c, d in windows:
        base = v[(tt >= a) & (tt < b)].mean(axis=0)
        res.append(v[(tt >= c) & (tt < d)].mean(axis=0) - base)
    return np.asarray(res)


def torque_sweep(params: SkinParams, seed: int = 0) -> Sweep:
    tau = np.linspace(-30.0, 30.0, 25)
    loads = np.zeros((len(tau), 4))
    loads[:, 3] = tau
    names = tuple(t.name for t in params.taxels)
    return Sweep(tau, static_sweep(params, loads, seed), names)


def force_sweeps(params: SkinParams, seed: int = 0) -> tuple[Sweep, Sweep]:
    f = np.linspace(-5.0, 5.0, 21)
    names = tuple(t.name for t in params.taxels)
    out = []
    for axis in (0, 1):
        loads = np.zeros((len(f), 4))
        loads[:, axis] = f
        out.append(Sweep(f, static_sweep(params, loads, seed), names))
    return out[0], out[1]


def normal_vs_pressure(params: SkinParams, taxel: str, pressures: tuple[float, ...] = (
        101.325, 446.325, 791.325, 1101.325), seed: int = 0,
        ) -> tuple[FloatArray, FloatArray]:
    """Fig. 3.5b: ΔR/R0 (%) of a normal taxel for 0–220 N at each pressure (the ADC
    would clip past ~40 N at the testbed's gain, so the resistance is plotted)."""
    loads = np.linspace(0.0, 220.0, 23)
    i = [t.name for t in params.taxels].index(taxel)
    curves = []
    for p in pressures:
        w = np.zeros((len(loads), 4))
        w[:, 2] = loads
        curves.append(static_sweep(params, w, seed, pressure_kpa=p, preload=0.0,
                                   strain=True)[:, i])
    return loads, np.asarray(curves)


def pressure_cycles(params: SkinParams, cycles: int = 3, seed: int = 0,
                    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Fig. 3.5a: zero-load baseline (mV) through pressure cycles 103→830→103 kPa.

    Steps of ~73 kPa, each held ~4.5 equilibration time constants. Returns the time,
    pressure and taxel mV series and, per step, (pressure, equilibrated mV…) rows.
    """
    rate = 2.0
    model = SkinModel(params, rate, seed)
    levels = np.linspace(103.0, 830.0, 11)
    seq = []
    for _ in range(cycles):
        seq += list(levels) + list(levels[-2:0:-1])
    seq.append(levels[0])
    keys = [(0.0, [seq[0]])]
    t = 60.0
    ends = []
    for p in seq[1:]:
        keys.append((t, [keys[-1][1][0]]))
        keys.append((t + 5.0, [p]))
        hold = float(4.5 * equilibration_tau_s(p)) + 30.0
        t += 5.0 + hold
        ends.append((t - 10.0, t, p))
    tt = np.arange(0.0, t, 1.0 / rate)
    p_t = Track.of(keys, ease=False)(tt)[:, 0]
    out = model.respond(tt, np.zeros((len(tt), 4)), [0.0, 0.0], p_t, 20.0)
    v = out.volts[:, list(params.channels)] * 1000.0
    rows = [[p, *v[(tt >= a) & (tt < b)].mean(axis=0)] for a, b, p in ends]
    return tt, p_t, v, np.asarray(rows)


def plot_all(params: SkinParams, geometry: SkinGeometry, out: Path, seed: int = 0,
             ) -> list[Path]:
    """Write sim_fig3_5.png, sim_fig4_6.png, sim_fig4_7.png into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    names = [t.name for t in params.taxels]
    cmap = plt.get_cmap("tab10")
    colours = {name: cmap(i % 10) for i, name in enumerate(names)}
    paths = []

    # Fig. 3.5 ------------------------------------------------------------------------
    tt, p_t, v, rows = pressure_cycles(params, seed=seed)
    loads, curves = normal_vs_pressure(params, "N1", seed=seed)
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.4))
    for name in ("N1", "L", "D"):
        i = names.index(name)
        ax[0].plot(rows[:, 0], rows[:, 1 + i] - rows[0, 1 + i], "o-", ms=3, lw=0.8,
                   color=colours[name], label=name)
    ax[0].set(xlabel="hydrostatic pressure (kPa)", ylabel="equilibrated baseline change (mV)",
              title="(a) zero-load baseline, 3 pressure cycles")
    ax[0].set_ylim(-5, 5)
    ax[0].legend()
    for name in ("N1", "L"):
        i = names.index(name)
        ax[1].plot(tt / 60.0, v[:, i] - v[0, i], lw=0.6, color=colours[name], label=name)
    ax2 = ax[1].twinx()
    ax2.plot(tt / 60.0, p_t, color="0.6", lw=0.8)
    ax2.set_ylabel("pressure (kPa)", color="0.4")
    ax[1].set(xlabel="time (min)", ylabel="baseline change (mV)",
              title="(a') transients after each step: 10 s to 40 min")
    ax[1].set_xlim(0, tt[-1] / 60.0 / 3)
    ax[1].legend(loc="lower left")
    for p, c, mk in zip((0, 345, 690, 1000), curves, ("o-", "s--", "^:", "x-."),
                        strict=True):
        ax[2].plot(loads, c, mk, ms=4, lw=1, label=f"{p} kPa gauge")
    ax[2].set(xlabel="normal load (N)", ylabel="N1 ΔR/R0 (%)",
              title="(b) normal taxel, 0–220 N, at four pressures")
    ax[2].legend()
    fig.suptitle(f"Simulated skin {params.serial}: analogue of Fig. 3.5")
    fig.tight_layout()
    paths.append(out / "sim_fig3_5.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    # Fig. 4.6 ------------------------------------------------------------------------
    sx, sy = force_sweeps(params, seed)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.4), sharey=True)
    for a, sweep, axis in ((ax[0], sx, "x"), (ax[1], sy, "y")):
        for i, name in enumerate(names):
            style = "o-" if params.taxels[i].kind.value == "shear" else "x--"
            a.plot(sweep.values, sweep.response_mv[:, i], style, ms=3, lw=1,
                   color=colours[name], label=name)
        a.axhline(0, color="0.8", lw=0.6)
        a.axvline(0, color="0.8", lw=0.6)
        a.set(xlabel=f"f{axis} (N), with {PRELOAD_N:g} N normal preload",
              title=f"shear along {axis}")
    ax[0].set_ylabel("taxel response (mV)")
    ax[1].legend(ncol=2, fontsize=8)
    fig.suptitle("Simulated responses to in-plane force (analogue of Fig. 4.6): signed "
                 "along s1, unsigned along s2")
    fig.tight_layout()
    paths.append(out / "sim_fig4_6.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    # Fig. 4.7 ------------------------------------------------------------------------
    st = torque_sweep(params, seed)
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for i, name in enumerate(names):
        ax.plot(st.values, st.response_mv[:, i], "o-", ms=3.5, lw=1, color=colours[name],
                label=name)
    ax.axhline(0, color="0.8", lw=0.6)
    ax.axvline(0, color="0.8", lw=0.6)
    ax.set(xlabel="torque about the normal (N·mm), 10 N normal preload",
           ylabel="equilibrated taxel response (mV)",
           title="Simulated responses to torque (analogue of Fig. 4.7)")
    ax.legend(ncol=2)
    fig.tight_layout()
    paths.append(out / "sim_fig4_7.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
