"""phases.png: a few loads of a testbed run with their phases and the samples kept."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .build import Built


def plot_phases(built: Built, out: str | Path, loads: int = 3) -> Path:
    """The first ``loads`` kept loads: reference wrench and taxel volts over time, the
    baseline and hold spans shaded, and the equilibrated samples kept marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ds = built.dataset
    keep = ds.trials[:loads]
    rows = ds.of_trials(keep)
    t0 = float(rows.t.min()) - 1.5
    t1 = float(rows.t.max()) + 1.0
    tx, ref = built.taxels, built.reference
    m = (tx.t >= t0) & (tx.t <= t1)
    r = (ref.t >= t0) & (ref.t <= t1)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 6), sharex=True, dpi=100)
    for i, (name, k) in enumerate((("fx [N]", 1.0), ("fy [N]", 1.0), ("fz [N]", 1.0),
                                   ("τz [N·mm]", 1000.0))):
        a1.plot(ref.t[r] - t0, ref.wrench[r, i] * k, lw=1, label=name)
    a1.set_ylabel("reference")
    a1.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    v = tx.taxel_v[m]
    a2.plot(tx.t[m] - t0, (v - v[:50].mean(axis=0)) * 1000.0, lw=0.8)
    a2.legend(ds.taxel_names, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    a2.set_ylabel("taxel Δ volts [mV]")
    a2.set_xlabel(f"time since {t0:.1f} s [s]")
    for trial in keep:
        ts = ds.t[ds.trial == trial]
        for ax in (a1, a2):
            ax.axvspan(float(ts.min()) - t0, float(ts.max()) - t0, color="tab:green",
                       alpha=0.2, lw=0)
        kept = ds.taxel_v[ds.trial == trial] * 1000.0
        a2.plot(ts - t0, np.zeros(len(ts)) + kept.max() * 1.1, "g|", ms=6)
    a1.set_title("testbed loads: the equilibrated hold samples kept (green)", fontsize=10)
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(out)
    fig.savefig(path)
    plt.close(fig)
    return path
