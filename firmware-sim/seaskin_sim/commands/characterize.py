"""Plot a simulated skin's single-axis responses: analogues of Fig. 3.5, 4.6 and 4.7.

Writes DIR/sim_fig3_5.png (zero-load baseline through pressure cycles, its
transients, and a normal taxel's 0–220 N curve at four pressures), DIR/sim_fig4_6.png
(responses to in-plane force) and DIR/sim_fig4_7.png (responses to torque), all from
the full model (creep, bridge, ADC, noise) of the skin with the given serial.
"""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "characterize"
HELP = "PNG plots of the simulated skin's responses (Fig. 3.5, 4.6, 4.7 analogues)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument("--serial", default="SK-0001", help="skin serial (default SK-0001)")
    parser.add_argument("--skin", help="skin geometry TOML (default: the seed's skin)")
    parser.add_argument("--variability", type=float, default=1.0,
                        help="fabrication variability scale (0 = nominal design)")
    parser.add_argument("--seed", type=int, default=0, help="noise seed")


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.config_files import load_skin

    from ..characterize import plot_all
    from ..physics import fabricate

    geometry = load_skin(args.skin)
    params = fabricate(geometry, args.serial, args.variability)
    for path in plot_all(params, geometry, args.out, args.seed):
        print(path)
    return 0
