"""When the live loop takes a turn: adaptive coalescing of CAN frames.

A turn (assemble, pipeline, publish) has a fixed cost that dwarfs its per-frame cost, so
the loop should not take one per frame; but every frame held back is latency. As network
cards moderate interrupts and Linux NAPI switches between interrupt and polling mode,
the loop decides per turn, in :func:`coalesce_wait`:

* **keeping up** (nothing was waiting when the last turn ended): take a turn as soon as
  frames are readable, but not in the middle of a sample: a skin sends a sample's four
  TAXEL frames back to back (~130 µs each at 1 Mbit/s), so while the held frames end
  short of a sample's last part, wait for the parts still missing;
* **busy** (frames were already waiting when the last turn ended): let frames gather
  until the oldest held one is ``GAIN`` × the last turn's cost old, so turns spend at most
  ~1/(1+GAIN) of the loop's time in their fixed cost while load lasts;
* **never beyond the budget** (``[bus] max_coalesce_ms``): no frame is held back longer
  than the budget, counted from the moment the oldest held frame could first have been
  read; ``0`` turns coalescing off (a turn per read).

:class:`Coalescer` applies the decision to an intake's ``drain``: a blocking wait while
idle; while keeping up, a blocking wait for the missing parts (it returns as they come,
as an interrupt would); when busy, a sleep and one non-blocking read (as NAPI polls);
until the decision is "now".
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

GAIN = 4.0  # busy: gather this many times the last turn's cost
FRAME_S = 130e-6  # one classic 8-byte frame on a 1 Mbit/s bus (111–135 bit times)
MIN_WAIT_S = 20e-6  # a shorter wait is not worth a wake
MAX_FRAMES = 2048  # frames in one turn at most


def coalesce_wait(*, held_age_s: float, missing_frames: int, backlog: bool,
                  last_cost_s: float, budget_s: float) -> float:
    """Seconds to let frames gather before the held ones are processed; ``0``: now.

    ``held_age_s``: how long the oldest held frame may have waited already;
    ``missing_frames``: parts the last held sample still lacks (0 when it is whole);
    ``backlog``: frames were waiting when the last turn ended; ``last_cost_s``: that
    turn's wall time; ``budget_s``: the most a frame is held back. The result never
    exceeds ``budget_s − held_age_s``; below ``MIN_WAIT_S`` it is ``0``."""
    want = missing_frames * FRAME_S
    if backlog:
        want = max(want, GAIN * last_cost_s - held_age_s)
    wait = min(want, budget_s - held_age_s)
    return wait if wait >= MIN_WAIT_S else 0.0


class Coalescer:
    """Turns' frames from ``drain(timeout, max_frames)`` (an intake's ``drain`` or
    ``drain_raw``), coalesced by :func:`coalesce_wait`.

    ``missing(frames)``: parts the last frame's sample still lacks. ``cost_hint`` and
    ``busy_hint``: a turn cost and a backlog to decide with instead of this loop's own
    (the bench's floor, so that it coalesces as the gateway did). After each turn, call
    :meth:`done` with its cost. ``delay_s``: how long the last turn waited for frames to
    gather once it held some; ``busy``: whether it found a backlog."""

    def __init__(self, drain: Callable[..., list[Any]], budget_s: float,
                 missing: Callable[[Sequence[Any]], int], *, cost_hint: float | None = None,
                 busy_hint: bool | None = None, sleep: Callable[[float], None] = time.sleep,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._drain = drain
        self.budget_s = budget_s
        self._missing = missing
        self._cost_hint = cost_hint
        self._busy_hint = busy_hint
        self._sleep = sleep
        self._clock = clock
        self.last_cost_s = 0.0
        self.delay_s = 0.0
        self.busy = False
        self._last_read = clock()
        self._turned = False  # a turn ended since the last read (not an idle timeout)

    def take(self, idle_timeout: float) -> list[Any]:
        """The next turn's frames (oldest first); ``[]`` after ``idle_timeout`` s without
        a frame."""
        clock = self._clock
        since = self._last_read  # anything readable now came after the last read
        start = clock()
        held = self._drain(timeout=0.0, max_frames=MAX_FRAMES)
        backlog = bool(held) and self._turned
        if not held:
            held = self._drain(timeout=idle_timeout, max_frames=MAX_FRAMES)
            if not held:
                self._last_read = clock()
                self._turned = False
                return []
            since = start = clock()  # woken by the first frame
        if self._busy_hint is not None:
            backlog = self._busy_hint
        cost = self.last_cost_s if self._cost_hint is None else self._cost_hint
        while len(held) < MAX_FRAMES:
            wait = coalesce_wait(held_age_s=clock() - since, missing_frames=self._missing(held),
                                 backlog=backlog, last_cost_s=cost, budget_s=self.budget_s)
            if wait <= 0.0:
                break
            if backlog:  # poll: let them gather, one wake
                self._sleep(wait)
                held += self._drain(timeout=0.0, max_frames=MAX_FRAMES - len(held))
            else:  # interrupt: back as soon as the next parts come
                held += self._drain(timeout=wait, max_frames=MAX_FRAMES - len(held))
        self._last_read = now = clock()
        self.delay_s = now - start
        self.busy = backlog
        return held

    def done(self, cost_s: float) -> None:
        """The turn just taken cost ``cost_s`` s (wall time)."""
        self.last_cost_s = cost_s
        self._turned = True


def missing_parts(taxel: dict[int, tuple[int, int]], frame_id: Callable[[Any], int],
                  ) -> Callable[[Sequence[Any]], int]:
    """``missing`` for :class:`Coalescer` from the ICD's frame id → (node, part) table:
    the parts after the last held frame's part, 0 for a frame that is not a TAXEL part."""
    last_part: dict[int, int] = {}
    for node, part in taxel.values():
        last_part[node] = max(part, last_part.get(node, part))
    after = {fid: last_part[node] - part for fid, (node, part) in taxel.items()}

    def missing(frames: Sequence[Any]) -> int:
        return after.get(frame_id(frames[-1]), 0)

    return missing
