"""``seaskin-gateway``: the ROV-side service and its offline tools."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from . import __version__
from .cli_support import run_cli


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("seaskin-gateway",
                   "Read skin frames from CAN, estimate grip wrenches, publish them.",
                   "seaskin_gateway.commands", __version__, argv)


if __name__ == "__main__":
    sys.exit(main())
