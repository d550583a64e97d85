"""``seaskin-host kinematics reproduce``: the dissertation's simulation study, both methods.

Sections (each prints a markdown table, the dissertation's numbers alongside):
Table 2.1 (1-/2-DOF, no noise), Table 2.2 (BCH order), the noise sweep (Fig. 2.6 as
box plots, PNG), the grid-prior ablation (a grid wider than the motion), non-orthogonal
axes, timings (N = 3000) and the qmt 1-DOF peer. Every dataset comes from its own seeded
generator so the methods see identical data.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TextIO

import numpy as np
from numpy.typing import NDArray
from seaskin_gateway.core.errors import DataError

from . import simulate as sim
from .fast import fit_fast
from .gtmkc import DEFAULT_PRIOR, GridSpec, fit_gtmkc
from .metrics import OUTLIER_DEG, axis_stats, errors_deg
from .result import AxisEstimate

Array = NDArray[np.float64]
Fit = Callable[[Array, int], AxisEstimate]

PUBLISHED_T21 = {1: ((0.04, 0.13),), 2: ((0.17, 0.87), (0.03, 0.92))}
PUBLISHED_T22 = {1: (11.6, 1.62), 2: (0.91, 1.71), 3: (0.87, 1.42)}
PUBLISHED_SECONDS = 1.72  # Table 2.3, GTM-KC 2-DOF, N = 3000
SECTIONS = ("t21", "t22", "sweep", "prior", "nonorth", "ik", "timing", "peer")
PUBLISHED_IK = (11.2, 1.4)  # §2.4.5: mean joint-angle error, eq. 2.17 vs Newton-Raphson


@dataclass(frozen=True)
class ReproduceConfig:
    seed: int = 2022
    datasets: int = 100
    samples: int = sim.N_SAMPLES
    noise_levels: tuple[float, ...] = tuple(3.0 * i for i in range(11))
    grid_points: int = 30
    prior_levels: tuple[float, ...] = (0.0, 12.0, 24.0, 30.0)
    prior_datasets: int = 20
    prior_grid_scale: float = 2.0
    separations: tuple[float, float] = (60.0, 120.0)
    timing_samples: int = 3000
    timing_repeats: int = 10
    peer_trials: int = 10
    sections: tuple[str, ...] = SECTIONS
    prior: str = DEFAULT_PRIOR  # GTM-KC's grid weights outside the prior ablation

    @classmethod
    def quick(cls, seed: int = 2022) -> ReproduceConfig:
        return cls(seed=seed, datasets=10, samples=1000, noise_levels=(0.0, 9.0, 18.0, 30.0),
                   prior_levels=(0.0, 24.0), prior_datasets=4, timing_repeats=3,
                   peer_trials=2)

    def with_sections(self, names: Sequence[str]) -> ReproduceConfig:
        bad = [n for n in names if n not in SECTIONS]
        if bad:
            raise DataError(f"unknown section(s) {', '.join(bad)}; choose from "
                            f"{', '.join(SECTIONS)}")
        return replace(self, sections=tuple(names))

    def with_prior(self, prior: str) -> ReproduceConfig:
        if prior not in ("learned", "equal"):
            raise DataError(f"prior must be learned or equal, not {prior!r}")
        return replace(self, prior=prior)

    def with_datasets(self, n: int) -> ReproduceConfig:
        if n < 2:
            raise DataError(f"--datasets must be at least 2 (bias and std need two), not {n}")
        return replace(self, datasets=n, prior_datasets=min(self.prior_datasets, n))


def _gtm(**kw: object) -> Fit:
    def fit(f: Array, dof: int) -> AxisEstimate:
        return fit_gtmkc(f, dof, check=False, **kw)  # type: ignore[arg-type]
    return fit


def _fast(f: Array, dof: int) -> AxisEstimate:
    return fit_fast(f, dof, check=False)


class _Progress:
    def __init__(self, total: int, label: str) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=label, unit="fit", leave=False,
                        disable=os.environ.get("SEASKIN_NO_PROGRESS") == "1")

    def update(self, n: int = 1) -> None:
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()


@dataclass(frozen=True)
class Cell:
    estimates: Array  # B×dof×3
    truths: Array
    seconds: Array

    def errors(self) -> Array:
        return errors_deg(self.estimates, self.truths)


def run_cell(fits: dict[str, Fit], make: Callable[[int], sim.Dataset], count: int,
             label: str) -> dict[str, Cell]:
    """Fit ``count`` datasets ``make(i)`` with every method; identical data for each."""
    prog = _Progress(count * len(fits), label)
    est: dict[str, list[Array]] = {k: [] for k in fits}
    secs: dict[str, list[float]] = {k: [] for k in fits}
    truths = []
    for i in range(count):
        d = make(i)
        truths.append(d.axes)
        for name, fit in fits.items():
            r = fit(d.rotations, d.dof)
            est[name].append(r.axes)
            secs[name].append(r.seconds)
            prog.update()
    prog.close()
    t = np.array(truths)
    return {k: Cell(np.array(est[k]), t, np.array(secs[k])) for k in fits}


def _rng(cfg: ReproduceConfig, *key: int) -> np.random.Generator:
    return np.random.default_rng([cfg.seed, *key])


def _maker(cfg: ReproduceConfig, key: tuple[int, ...], dof: int = 2,
           noise_max_deg: float = 0.0) -> Callable[[int], sim.Dataset]:
    """Dataset i of a cell: its own generator seeded by (seed, key…, i)."""
    def make(i: int) -> sim.Dataset:
        return sim.simulate(_rng(cfg, *key, i), dof=dof, n=cfg.samples,
                            noise_max_deg=noise_max_deg)
    return make


def _fmt(x: float) -> str:
    return f"{x:.2f}°"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


class Report:
    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def section(self, title: str, body: str) -> None:
        print(f"\n### {title}\n\n{body}", file=self.stream, flush=True)


def table_21(cfg: ReproduceConfig, rep: Report, fits: dict[str, Fit]) -> dict[str, Cell]:
    rows = []
    two: dict[str, Cell] = {}
    for dof in (1, 2):
        cells = run_cell(fits, _maker(cfg, (21, dof), dof=dof), cfg.datasets,
                         f"Table 2.1 {dof}-DOF")
        if dof == 2:
            two = cells
        for ax in range(dof):
            pub = PUBLISHED_T21[dof][ax]
            row = [f"{dof}-DOF", f"w{ax + 1}", f"{_fmt(pub[0])} / {_fmt(pub[1])}"]
            for c in cells.values():
                s = axis_stats(c.estimates, c.truths, ax)
                row.append(f"{_fmt(s.bias_deg)} / {_fmt(s.std_deg)} ({s.outliers})")
            rows.append(row)
    rep.section(f"Table 2.1 — no added noise, {cfg.datasets} datasets, N = {cfg.samples} "
                "(bias / std; outliers > 15° in parentheses)",
                _table(["motion", "axis", "dissertation", *fits], rows))
    return two


def table_22(cfg: ReproduceConfig, rep: Report, order3: Cell | None) -> None:
    variants: list[tuple[str, Fit | None]] = [
        ("1", _gtm(order=1, grid=GridSpec(cfg.grid_points), prior=cfg.prior)),
        ("2", _gtm(order=2, grid=GridSpec(cfg.grid_points), prior=cfg.prior)),
        ("3", None if order3 is not None else _gtm(grid=GridSpec(cfg.grid_points),
                                                     prior=cfg.prior)),
        ("3, published −1/12 sign", _gtm(published_sign=True, grid=GridSpec(cfg.grid_points),
                                         prior=cfg.prior)),
    ]
    todo = {k: f for k, f in variants if f is not None}
    cells = run_cell(todo, _maker(cfg, (21, 2)), cfg.datasets, "Table 2.2")
    if order3 is not None:
        cells["3"] = order3
    rows = []
    for name, _ in variants:
        c = cells[name]
        s1, s2 = axis_stats(c.estimates, c.truths, 0), axis_stats(c.estimates, c.truths, 1)
        pub = PUBLISHED_T22.get(int(name[0])) if name in ("1", "2", "3") else None
        rows.append([name, "—" if pub is None else f"{_fmt(pub[0])} / {_fmt(pub[1])}",
                     f"{_fmt(s1.bias_deg)} / {_fmt(s1.std_deg)} ({s1.outliers})",
                     f"{_fmt(s2.bias_deg)} / {_fmt(s2.std_deg)} ({s2.outliers})",
                     f"{np.median(c.seconds):.2f} s"])
    rep.section(f"Table 2.2 — GTM-KC vs BCH order, 2-DOF, no noise, {cfg.datasets} datasets",
                _table(["BCH order", "dissertation (bias / std)", "w1 bias / std",
                        "w2 bias / std", "median time"], rows))


def noise_sweep(cfg: ReproduceConfig, rep: Report, fits: dict[str, Fit], img: Path
                ) -> dict[float, dict[str, Cell]]:
    levels: dict[float, dict[str, Cell]] = {}
    for li, lv in enumerate(cfg.noise_levels):
        levels[lv] = run_cell(fits, _maker(cfg, (26, li), noise_max_deg=lv), cfg.datasets,
                              f"noise {lv:g}°")
    rows = []
    for lv, cells in levels.items():
        row = [f"{lv:g}°"]
        for c in cells.values():
            e = c.errors()
            s1, s2 = axis_stats(c.estimates, c.truths, 0), axis_stats(c.estimates, c.truths, 1)
            row.append(f"{e.mean():.2f}° · {_fmt(s1.std_deg)}/{_fmt(s2.std_deg)} · "
                       f"max {e.max():.1f}° ({int(np.sum(e > OUTLIER_DEG))})")
        rows.append(row)
    rep.section(f"Noise sweep (eq. 2.21) — 2-DOF, {cfg.datasets} datasets per level: pooled "
                "mean error · w1/w2 std · worst axis (outliers > 15°)",
                _table(["max noise", *next(iter(levels.values()))], rows))
    path = boxplots(levels, img / "kin_noise_boxplots.png")
    print(f"\n![noise sweep box plots]({path.name})  (written to {path})", file=rep.stream)
    return levels


def boxplots(levels: dict[float, dict[str, Cell]], path: Path) -> Path:
    """Fig. 2.6 analogue: pooled axis error per noise level, one box per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(next(iter(levels.values())))
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    fig, ax = plt.subplots(figsize=(10, 4.8), dpi=110)
    width = 0.8 / len(names)
    xs = np.arange(len(levels))
    for j, name in enumerate(names):
        data = [cells[name].errors().ravel() for cells in levels.values()]
        pos = xs - 0.4 + width * (j + 0.5)
        bp = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True,
                        whis=1.5, flierprops={"marker": "+", "markersize": 4,
                                              "markeredgecolor": colours[j]})
        for b in bp["boxes"]:
            b.set_facecolor(colours[j])
            b.set_alpha(0.55)
        for m in bp["medians"]:
            m.set_color("black")
        ax.plot([], [], color=colours[j], lw=8, alpha=0.55, label=name)
    ax.axhline(OUTLIER_DEG, color="grey", ls=":", lw=1)
    ax.text(len(levels) - 0.5, OUTLIER_DEG, " outlier 15°", va="bottom", ha="right",
            color="grey", fontsize=8)
    ax.set_xticks(xs, [f"{lv:g}" for lv in levels])
    ax.set_xlabel("maximum noise magnitude |ε|max (°), eq. 2.21")
    ax.set_ylabel("axis error (°), w1 and w2 pooled")
    ax.set_title("Sensitivity to noise, 2-DOF (cf. dissertation Fig. 2.6)")
    ax.set_ylim(bottom=0)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def prior_ablation(cfg: ReproduceConfig, rep: Report) -> None:
    g = GridSpec(cfg.grid_points, scale=cfg.prior_grid_scale)
    fits = {"equal weights": _gtm(prior="equal", grid=g),
            "learned weights": _gtm(prior="learned", grid=g),
            "equal, data-extent grid": _gtm(prior="equal", grid=GridSpec(cfg.grid_points)),
            "learned, data-extent grid": _gtm(prior="learned", grid=GridSpec(cfg.grid_points))}
    rows = []
    for li, lv in enumerate(cfg.prior_levels):
        cells = run_cell(fits, _maker(cfg, (27, li), noise_max_deg=lv), cfg.prior_datasets,
                         f"grid prior {lv:g}°")
        row = [f"{lv:g}°"]
        for c in cells.values():
            s1 = axis_stats(c.estimates, c.truths, 0)
            row.append(f"w1 {_fmt(s1.mean_deg)} (max {s1.max_deg:.1f}°)")
        rows.append(row)
    rep.section(f"GTM-KC grid prior — grid {cfg.prior_grid_scale:g}× wider than the data's "
                f"extent vs fitted to it, {cfg.prior_datasets} datasets per level "
                "(mean w1 error)", _table(["max noise", *fits], rows))


def non_orthogonal(cfg: ReproduceConfig, rep: Report, fits: dict[str, Fit]) -> None:
    lo, hi = cfg.separations
    rows = []
    for li, lv in enumerate((0.0, 6.0)):
        def make(i: int, li: int = li, lv: float = lv) -> sim.Dataset:
            r = _rng(cfg, 28, li, i)
            return sim.simulate(r, n=cfg.samples, noise_max_deg=lv,
                                separation_deg=float(r.uniform(lo, hi)))
        cells = run_cell(fits, make, cfg.datasets, f"non-orthogonal {lv:g}°")
        for ax in (0, 1):
            row = [f"{lv:g}°", f"w{ax + 1}"]
            for c in cells.values():
                s = axis_stats(c.estimates, c.truths, ax)
                row.append(f"{_fmt(s.bias_deg)} / {_fmt(s.std_deg)} ({s.outliers})")
            rows.append(row)
    rep.section(f"Non-orthogonal axes — {lo:g}°–{hi:g}° apart, {cfg.datasets} datasets "
                "(bias / std; outliers > 15°)", _table(["max noise", "axis", *fits], rows))


def inverse_kinematics_table(cfg: ReproduceConfig, rep: Report) -> None:
    """§2.4.5: joint angles from eq. 2.17 alone, refined by Newton-Raphson, and the fast
    method's closed form, each with the axes its own method estimated."""
    from .gtmkc import newton_raphson

    levels = (0.0, 6.0)
    rows = []
    for li, lv in enumerate(levels):
        make = _maker(cfg, (31, li), noise_max_deg=lv)
        errs: dict[str, list[float]] = {"eq. 2.17": [], "2.17 + Newton-Raphson": [],
                                        "fast (closed form)": []}
        count = min(cfg.datasets, 20)
        prog = _Progress(count, f"inverse kinematics {lv:g}°")
        for i in range(count):
            d = make(i)
            g = fit_gtmkc(d.rotations, check=False, refine_angles=False,
                          grid=GridSpec(cfg.grid_points), prior=cfg.prior)  # type: ignore[arg-type]
            sign = np.sign(np.sum(g.axes * d.axes, axis=1))
            first = g.angles * sign
            refined = newton_raphson(d.rotations, g.axes * sign[:, None], first)
            fast = _fast(d.rotations, 2)
            fsign = np.sign(np.sum(fast.axes * d.axes, axis=1))
            for name, ang in (("eq. 2.17", first), ("2.17 + Newton-Raphson", refined),
                              ("fast (closed form)", fast.angles * fsign)):
                errs[name].append(float(np.degrees(np.abs(ang - d.angles)).mean()))
            prog.update()
        prog.close()
        rows.append([f"{lv:g}°", *(f"{np.mean(v):.2f}°" for v in errs.values())])
    rep.section(f"Inverse kinematics (§2.4.5) — mean joint-angle error, {min(cfg.datasets, 20)} "
                f"datasets; the dissertation (motion capture): eq. 2.17 {PUBLISHED_IK[0]}°, "
                f"Newton-Raphson {PUBLISHED_IK[1]}°",
                _table(["max noise", "eq. 2.17", "2.17 + Newton-Raphson", "fast (closed form)"],
                       rows))


def timing(cfg: ReproduceConfig, rep: Report, fits: dict[str, Fit]) -> None:
    """Wall and CPU time per fit; ratios on CPU time, which other tenants do not inflate."""
    d = sim.simulate(_rng(cfg, 29), n=cfg.timing_samples)
    measured: dict[str, tuple[list[float], list[float]]] = {}
    for name, fit in fits.items():
        wall, cpu = [], []
        for _ in range(cfg.timing_repeats if name == "fast" else max(cfg.timing_repeats // 3, 2)):
            c0, t0 = time.process_time(), time.perf_counter()
            fit(d.rotations, 2)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        measured[name] = (wall, cpu)
    base = min(measured["fast"][1]) if "fast" in measured else None
    rows = []
    for name, (wall, cpu) in measured.items():
        best = min(cpu)
        rows.append([name, f"{min(wall) * 1000:.1f} ms", f"{np.median(wall) * 1000:.1f} ms",
                     f"{best * 1000:.1f} ms", f"{np.median(cpu) * 1000:.1f} ms",
                     f"{PUBLISHED_SECONDS / best:.0f}×",
                     "—" if base is None or name == "fast" else f"{best / base:.0f}×"])
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rep.section(f"Timing — 2-DOF, N = {cfg.timing_samples}, no noise, one BLAS thread, this "
                f"machine (load average {load:.1f} on {os.cpu_count()} cores: wall time "
                "includes waiting for a core, CPU time does not)",
                _table(["method", "best wall", "median wall", "best CPU", "median CPU",
                        f"faster than the dissertation's {PUBLISHED_SECONDS} s (CPU)",
                        "CPU time vs fast"], rows))


def peer_table(cfg: ReproduceConfig, rep: Report) -> None:
    from .peer import compare

    prog = _Progress(cfg.peer_trials, "qmt peer")
    rows = compare(_rng(cfg, 30), cfg.peer_trials, prog)
    prog.close()
    body = _table(["method", "input", "j1 error mean / max", "j2 error mean / max",
                   "median time"],
                  [[r.method, r.inputs,
                    f"{r.j1_err_deg.mean():.2f}° / {r.j1_err_deg.max():.2f}°",
                    f"{r.j2_err_deg.mean():.2f}° / {r.j2_err_deg.max():.2f}°",
                    f"{np.median(r.seconds) * 1000:.0f} ms"] for r in rows])
    rep.section(f"1-DOF peer: qmt — {cfg.peer_trials} simulated hinges, 30 s at 100 Hz "
                "(gyro σ 0.01 rad/s, acc σ 0.05 m/s²; orientations with |ε| ~ U(0, 1°))", body)


def reproduce(cfg: ReproduceConfig, out_dir: str | Path = "docs", peer: bool = True,
              stream: TextIO | None = None) -> None:
    import sys

    out = stream or sys.stdout
    rep = Report(out)
    img = Path(out_dir) / "img"
    g = GridSpec(cfg.grid_points)
    gtm_name = f"GTM-KC ({cfg.prior})"
    fits: dict[str, Fit] = {"fast": _fast, gtm_name: _gtm(grid=g, prior=cfg.prior)}
    print(f"## kinematics reproduce — seed {cfg.seed}, {cfg.datasets} datasets, "
          f"N = {cfg.samples}, GTM-KC grid {cfg.grid_points}², BCH order 3", file=out)
    t0 = time.perf_counter()
    order3 = None
    if "t21" in cfg.sections:
        two = table_21(cfg, rep, fits)
        order3 = two[gtm_name]
    if "t22" in cfg.sections:
        table_22(cfg, rep, order3)
    if "sweep" in cfg.sections:
        noise_sweep(cfg, rep, fits, img)
    if "prior" in cfg.sections:
        prior_ablation(cfg, rep)
    if "nonorth" in cfg.sections:
        non_orthogonal(cfg, rep, fits)
    if "ik" in cfg.sections:
        inverse_kinematics_table(cfg, rep)
    if "timing" in cfg.sections:
        timing(cfg, rep, fits)
    if peer and "peer" in cfg.sections:
        peer_table(cfg, rep)
    print(f"\n(total {time.perf_counter() - t0:.0f} s)", file=out)
