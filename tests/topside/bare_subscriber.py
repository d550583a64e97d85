"""A bare Zenoh subscriber of ``seaskin/**`` (the reference for the monitor's memory):
it takes every sample's bytes and drops them, and gives freed heap back when idle, as
the monitor does. Prints ``ready``; runs until killed or 120 s."""

from __future__ import annotations

import sys
import time
from typing import Any

from seaskin_gateway.zenoh_conf import client_settings
from seaskin_host.topside.server import release_memory


def main() -> None:
    session = client_settings([sys.argv[1]]).open()
    last = [time.monotonic()]

    def on_sample(sample: Any) -> None:
        last[0] = time.monotonic()
        sample.payload.to_bytes()

    sub = session.declare_subscriber("seaskin/**", on_sample)
    print("ready", flush=True)
    end = time.monotonic() + 120
    while time.monotonic() < end:
        time.sleep(0.1)  # an idle clock
        if time.monotonic() - last[0] > 1.0:
            release_memory()
    sub.undeclare()
    session.close()


if __name__ == "__main__":
    main()
