"""``seaskin-host``: lab and top-side tools."""

from __future__ import annotations

from collections.abc import Sequence

from seaskin_gateway.cli_support import console, run_cli

from . import __version__


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("seaskin-host",
                   "Lab and top-side tools: datasets, training, kinematics, monitoring.",
                   "seaskin_host.commands", __version__, argv)


entry = console(main)  # the console script (pyproject's [project.scripts])

if __name__ == "__main__":
    entry()
