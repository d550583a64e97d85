"""``seaskin-sim``: the simulated skin and MCU (scenarios, faults, replay)."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from seaskin_gateway.cli_support import run_cli

from . import __version__


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("seaskin-sim",
                   "Simulate seaskin skins and their MCU: scenarios, faults, replay.",
                   "seaskin_sim.commands", __version__, argv)


if __name__ == "__main__":
    sys.exit(main())
