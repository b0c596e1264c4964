"""Which robots a convoy node hears at the full fleet-state rate.

With a fleet summary (``fleet_summary_rate_hz`` > 0) every robot publishes
its fleet state twice: at the full rate, and at the summary rate on a
topic the whole fleet hears. A node subscribes to a robot's full-rate
state only while that robot is near: the collision rows need only the
robots within the sensing radius R, and on WiFi every subscriber of a
topic costs its publisher one frame per message. Far robots are heard in
their summary, which is enough for the fleet's centroid.

Near is measured between the robots' bases (the poses the fleet state
carries), so ``reach_m`` adds twice the largest controlled-point offset to
R, and a margin: a robot coming in is heard at the full rate before it
counts for a collision row, despite the summary's age and the time a new
subscription takes to be matched. A robot is let go only beyond
``reach_m + RELEASE_HYSTERESIS_M``, so that one on the edge does not make
the node subscribe and unsubscribe over and over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Collection, Mapping

import numpy as np

RELEASE_HYSTERESIS_M = 0.5
DEFAULT_MARGIN_M = 1.0
"""The node's ``full_rate_margin_m`` unless set: beyond R, m."""


@dataclass(frozen=True)
class FullRateRange:
    reach_m: float
    """A robot whose base is within this distance of this robot's is heard at the full rate, m."""

    @classmethod
    def for_fleet(cls, sensing_radius_m: float, margin_m: float, largest_offset_m: float) -> 'FullRateRange':
        """R plus ``margin_m`` between controlled points, as a distance between bases."""
        return cls(sensing_radius_m + margin_m + 2 * largest_offset_m)

    @property
    def release_m(self) -> float:
        """A robot heard at the full rate is let go beyond this distance, m."""
        return self.reach_m + RELEASE_HYSTERESIS_M

    def changes(self, own_m: np.ndarray, positions_m: Mapping[str, np.ndarray],
                heard: Collection[str]) -> tuple[list[str], list[str]]:
        """(robots to start hearing at the full rate, robots to stop hearing
        at it), from this robot's base position and the others' as last heard
        (robots never heard are left as they are); ``heard``: those heard at
        the full rate now."""
        own = own_m.tolist()
        start, stop = [], []
        for name, position in positions_m.items():
            distance = math.dist(own, position.tolist())
            if name not in heard and distance <= self.reach_m:
                start.append(name)
            elif name in heard and not distance <= self.release_m:  # a NaN distance lets go too
                stop.append(name)
        return start, stop
