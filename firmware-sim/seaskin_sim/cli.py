"""``seaskin-sim``: the simulated skin and MCU (scenarios, faults, replay)."""

from __future__ import annotations

from collections.abc import Sequence

from seaskin_gateway.cli_support import console, run_cli

from . import __version__


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("seaskin-sim",
                   "Simulate seaskin skins and their MCU: scenarios, faults, replay.",
                   "seaskin_sim.commands", __version__, argv)


entry = console(main)  # the console script (pyproject's [project.scripts])

if __name__ == "__main__":
    entry()
