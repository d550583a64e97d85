"""The dashboard's broadcast loop ends when cancelled, whenever the cancel comes: also
in the instant an alarm wakes it (Python 3.11's ``asyncio.wait_for`` swallowed a cancel
that came as its wait ended, and the monitor then hung in its shutdown until its
deadline killed it with exit 1)."""

from __future__ import annotations

import asyncio

from seaskin_gateway.config_files import load_skin
from seaskin_host.topside.hub import Hub
from seaskin_host.topside.server import Dashboard


def test_a_cancel_that_comes_with_an_alarm_ends_the_broadcast_loop() -> None:
    async def trials() -> list[int]:
        hung = []
        for trial in range(60):
            hub = Hub()
            dash = Dashboard(hub, lambda *_: None, load_skin())  # type: ignore[arg-type]
            task = asyncio.create_task(dash._broadcast_forever())
            for _ in range(3):  # into its wait
                await asyncio.sleep(0)
            assert hub.on_alarm is not None
            hub.on_alarm()  # wakes the loop (call_soon_threadsafe) ...
            for _ in range(trial % 4):  # ... and the cancel comes 0–3 steps later
                await asyncio.sleep(0)
            task.cancel()
            done, _ = await asyncio.wait({task}, timeout=1.0)
            if not done:
                hung.append(trial)
                task.cancel()
                await asyncio.wait({task}, timeout=1.0)
            dash._work.shutdown(wait=False, cancel_futures=True)
            dash._commands.shutdown(wait=False, cancel_futures=True)
        return hung

    assert asyncio.run(trials()) == []
