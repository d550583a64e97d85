"""What happens to the skins over time: loads, contact, pressure, temperature.

A scenario is a set of :class:`~seaskin_sim.scenarios.tracks.Track` s evaluated at any
sample times, so the same scenario drives a file (all at once) or a live stream
(chunk by chunk). See :func:`build` for the names the CLI knows.
"""

from .base import Conditions, Scenario, build, names

__all__ = ["Conditions", "Scenario", "build", "names"]
