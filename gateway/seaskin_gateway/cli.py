"""``seaskin-gateway``: the ROV-side service and its offline tools."""

from __future__ import annotations

from collections.abc import Sequence

from . import __version__
from .cli_support import console, run_cli


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("seaskin-gateway",
                   "Read skin frames from CAN, estimate grip wrenches, publish them.",
                   "seaskin_gateway.commands", __version__, argv)


entry = console(main)  # the console script (pyproject's [project.scripts])

if __name__ == "__main__":
    entry()
