"""How far one model can go on skins it never saw (a benchmark, not a test).

    python -m seaskin_host.generic_ceiling [--skins 16 64 1024 4096] [--test-skins 40]

The simulator's static skin (``seaskin_sim.physics``: :func:`~seaskin_sim.physics.mechanics.strain`
through the bridge and amplifier, the unloaded reading subtracted, 0.3 mV of noise; no
creep, hysteresis, pressure or temperature), skins drawn by
:func:`~seaskin_sim.physics.params.fabricate` from made-up serials, loads uniform in the
testbed's box with its 0.25 mm contact jitter. An MLP on the seven taxels (SiLU, the
same one for every row) learns from K skins and is scored, per axis, on each of
``--test-skins`` other skins (300 loads each); what it reaches as K grows is what any
model that sees one sample of an unknown skin can reach, since the sample is all it has.
Against it: the same MLP trained on each test skin's own 300 loads (a full per-skin
calibration, the oracle). Then which fabrication spread costs it (one at a time), the
spreads scaled down (``fabricate``'s ``variability``), and the skin's unloaded reading V₀
(the only skin-specific number the gateway has without a load) as an extra input.

Prints one line a row: per-axis R² averaged over the test skins, the mean over skins of
each skin's worst axis, and the worst skin×axis value.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.types import SkinGeometry
from seaskin_sim.physics.electronics import bridge_volts
from seaskin_sim.physics.mechanics import strain
from seaskin_sim.physics.params import SkinParams, fabricate, nominal_params

FloatArray = npt.NDArray[np.float64]
Predict = Callable[[FloatArray], FloatArray]

#: The testbed's load box (fx, fy N; fz N; τz N·mm) and contact jitter (1 σ, mm, 3σ clip).
LOAD_LO = np.array([-5.0, -5.0, 0.0, -30.0])
LOAD_HI = np.array([5.0, 5.0, 10.0, 30.0])
JITTER_MM = 0.25
#: The fabrication spreads by group: TaxelParams fields ``fabricate`` draws.
GROUPS: dict[str, tuple[str, ...]] = {
    "gain": ("gain",), "axis angle": ("s1",), "position": ("position_mm",),
    "cross-talk": ("crosstalk",), "couplings": ("secondary", "normal_coupling"),
}


@dataclass(frozen=True)
class Rows:
    """Samples of several skins: taxel volts (N, n), wrench (N, 4), skin index (N,),
    and each skin's unloaded reading (n_skins, n)."""

    v: FloatArray
    wrench: FloatArray
    skin: npt.NDArray[np.int64]
    v0: FloatArray


def static_volts(params: SkinParams, wrench: FloatArray, contact_mm: FloatArray,
                 ) -> tuple[FloatArray, FloatArray]:
    """The skin's amplifier volts per taxel under ``wrench`` (N, 4: N, N, N, N·mm) with
    its unloaded reading subtracted, and that unloaded reading (bridge imbalance through
    the amplifier, plus the amplifier's offset): the simulator's chain at 20 °C with the
    pressure equilibrated and no creep, hysteresis, drift or noise."""
    x = strain(params, wrench, contact_mm)
    off = np.array([t.bridge_offset for t in params.taxels])
    gain, ex = params.amp_gain, params.excitation_v
    loaded = gain * bridge_volts((1.0 + off)[None, :] * (1.0 + x) - 1.0, ex)
    unloaded = gain * bridge_volts(off, ex)
    amp = np.array([params.amp_offset_v[t.channel] for t in params.taxels])
    return loaded - unloaded[None, :], unloaded + amp


def skins(geometry: SkinGeometry, serials: Sequence[str], variability: float = 1.0,
          only: tuple[str, ...] | None = None) -> list[SkinParams]:
    """Fabricated skins; ``only``: the nominal design with just these fields (and no
    amplifier spread) taken from the fabricated skin."""
    out: list[SkinParams] = []
    for s in serials:
        fab = fabricate(geometry, s, variability)
        if only is None:
            out.append(fab)
            continue
        nom = nominal_params(geometry, s)
        taxels = tuple(replace(n, **{f: getattr(t, f) for f in only})
                       for n, t in zip(nom.taxels, fab.taxels, strict=True))
        out.append(replace(nom, taxels=taxels))
    return out


def draw(params: Sequence[SkinParams], loads: int, rng: np.random.Generator,
         noise_v: float = 3e-4) -> Rows:
    """``loads`` random loads of every skin (uniform in the box, jittered contact)."""
    v, w, k, v0 = [], [], [], []
    for i, p in enumerate(params):
        wr = rng.uniform(LOAD_LO, LOAD_HI, (loads, 4))
        c = np.clip(rng.normal(0.0, JITTER_MM, (loads, 2)), -3 * JITTER_MM, 3 * JITTER_MM)
        vv, zero = static_volts(p, wr, c)
        v.append(vv + rng.normal(0.0, noise_v, vv.shape))
        w.append(wr)
        k.append(np.full(loads, i))
        v0.append(zero)
    return Rows(np.concatenate(v), np.concatenate(w), np.concatenate(k), np.array(v0))


def fit_mlp(x: FloatArray, y: FloatArray, epochs: int = 100, steps: int = 80,
            hidden: int = 128, seed: int = 7) -> Predict:
    """A 2-hidden-layer SiLU MLP, inputs and outputs standardised, Adam with a cosine
    schedule, ``steps`` batches of 256 rows an epoch (one thread)."""
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(seed)
    xm, xs = x.mean(0), np.maximum(x.std(0), 1e-12)
    ym, ys = y.mean(0), np.maximum(y.std(0), 1e-12)
    xt = torch.as_tensor((x - xm) / xs, dtype=torch.float32)
    yt = torch.as_tensor((y - ym) / ys, dtype=torch.float32)
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], hidden), torch.nn.SiLU(),
                              torch.nn.Linear(hidden, hidden), torch.nn.SiLU(),
                              torch.nn.Linear(hidden, y.shape[1]))
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        for _ in range(steps):
            idx = torch.randint(0, len(xt), (256,), generator=gen)
            loss = ((net(xt[idx]) - yt[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        sched.step()
    net.eval()

    def predict(xn: FloatArray) -> FloatArray:
        with torch.no_grad():
            out = net(torch.as_tensor((xn - xm) / xs, dtype=torch.float32)).numpy()
        return np.asarray(out, dtype=np.float64) * ys + ym

    return predict


def r2(y: FloatArray, pred: FloatArray) -> FloatArray:
    """R² per axis."""
    return np.asarray(1.0 - ((y - pred) ** 2).sum(0) / ((y - y.mean(0)) ** 2).sum(0))


def per_skin(rows: Rows, predict: Predict, with_v0: bool = False) -> FloatArray:
    """(n_skins, 4): R² per test skin and axis."""
    x = np.c_[rows.v, rows.v0[rows.skin]] if with_v0 else rows.v
    return np.array([r2(rows.wrench[rows.skin == k], predict(x[rows.skin == k]))
                     for k in range(len(rows.v0))])


def line(name: str, scores: FloatArray, seconds: float) -> str:
    m = scores.mean(0)
    return (f"{name:<44}" + "".join(f"{a:>8.4f}" for a in m)
            + f"{scores.min(1).mean():>10.4f}{scores.min():>9.4f}{seconds:>7.0f} s")


HEAD = (f"{'model':<44}" + "".join(f"{'R² ' + a:>8}" for a in ("fx", "fy", "fz", "tz"))
        + f"{'worst ax':>10}{'worst':>9}{'time':>9}")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m seaskin_host.generic_ceiling",
                                description=__doc__.split("\n\n")[0] if __doc__ else None)
    p.add_argument("--skins", type=int, nargs="+", default=[16, 64, 1024, 4096],
                   help="training skin counts (default %(default)s)")
    p.add_argument("--rows", type=int, default=102400,
                   help="training loads in all, shared over the skins, at most 300 a skin "
                        "(default %(default)s)")
    p.add_argument("--test-skins", type=int, default=40, help="(default %(default)s)")
    p.add_argument("--oracle-skins", type=int, default=10,
                   help="test skins that also get their own model (default %(default)s)")
    p.add_argument("--epochs", type=int, default=100, help="(default %(default)s)")
    p.add_argument("--seed", type=int, default=1, help="loads and noise (default %(default)s)")
    p.add_argument("--no-ablation", action="store_true",
                   help="only the learning curve and the oracle")
    args = p.parse_args(argv)
    geometry = load_skin()
    rng = np.random.default_rng(args.seed)
    test_serials = [f"CEIL-T{i:03d}" for i in range(args.test_skins)]
    train_serials = [f"CEIL-S{i:04d}" for i in range(max(args.skins))]
    test = draw(skins(geometry, test_serials), 300, rng)
    print(HEAD)

    def across(name: str, params: list[SkinParams], tparams: list[SkinParams] | None = None,
               with_v0: bool = False) -> None:
        t0 = time.perf_counter()
        loads = min(300, max(1, args.rows // len(params)))
        tr = draw(params, loads, rng)
        te = test if tparams is None else draw(tparams, 300, rng)
        x = np.c_[tr.v, tr.v0[tr.skin]] if with_v0 else tr.v
        pred = fit_mlp(x, tr.wrench, args.epochs)
        print(line(f"{name} ({len(params)} x {loads})", per_skin(te, pred, with_v0),
                   time.perf_counter() - t0), flush=True)

    t0 = time.perf_counter()
    own = []
    for k in range(min(args.oracle_skins, args.test_skins)):
        mine = Rows(test.v[test.skin == k], test.wrench[test.skin == k],
                    np.zeros(300, dtype=np.int64), test.v0[k:k + 1])
        fit = draw([skins(geometry, [test_serials[k]])[0]], 300, rng)
        own.append(per_skin(mine, fit_mlp(fit.v, fit.wrench, args.epochs))[0])
    print(line(f"oracle: each skin's own 300 loads ({len(own)} skins)", np.array(own),
               time.perf_counter() - t0), flush=True)
    for n in args.skins:
        across("one model across skins", skins(geometry, train_serials[:n]))
    if args.no_ablation:
        return 0
    n = min(1024, max(args.skins))
    for group, fields in GROUPS.items():
        across(f"only the {group} spread", skins(geometry, train_serials[:n], only=fields),
               skins(geometry, test_serials, only=fields))
    but = tuple(f for g, fs in GROUPS.items() if g != "cross-talk" for f in fs)
    across("every spread but cross-talk", skins(geometry, train_serials[:n], only=but),
           skins(geometry, test_serials, only=but))
    for v in (0.25, 0.5, 0.75):
        across(f"every spread x {v}", skins(geometry, train_serials[:n], v),
               skins(geometry, test_serials, v))
    across("with V0 as input", skins(geometry, train_serials[:n]), with_v0=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
