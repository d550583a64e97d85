"""``seaskin-host``: lab and top-side tools."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from seaskin_gateway.cli_support import run_cli

from . import __version__


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("seaskin-host",
                   "Lab and top-side tools: datasets, training, kinematics, monitoring.",
                   "seaskin_host.commands", __version__, argv)


if __name__ == "__main__":
    sys.exit(main())
