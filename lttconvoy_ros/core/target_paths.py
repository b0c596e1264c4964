"""Piecewise-linear target paths: waypoints driven at given speeds with dwell
times, and a real target's path sampled from a recording.

Both are a :class:`Track`: knots (time, position) joined by straight lines,
the target standing at the first knot before it and at the last one after.
A waypoint path puts two knots at a waypoint it dwells at (arrival and
departure); a recorded path has one knot per accepted sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .errors import ScenarioError

# A recorded target's sustained speed, the one the scenario's speed check
# compares with zeta, is measured over this long (s): over a single sample
# interval the measurement noise of a pose stream (1 cm at 20 Hz) would
# count as 0.2 m/s.
SUSTAINED_SPEED_WINDOW_S = 1.0


@dataclass(frozen=True)
class Track:
    """Knots of a piecewise-linear path."""

    times_s: np.ndarray
    """(K,) strictly increasing, s from the start of the run."""
    points: np.ndarray
    """(K, n) m."""

    def position(self, t: float) -> np.ndarray:
        """(n,) m at time t (s)."""
        return np.array([np.interp(t, self.times_s, axis) for axis in self.points.T])

    def velocity(self, t: float) -> np.ndarray:
        """(n,) m/s at time t (s): the slope of the segment t is on (0 before
        the first knot and after the last)."""
        segment = int(np.searchsorted(self.times_s, t, side='right')) - 1
        if segment < 0 or segment >= len(self.times_s) - 1:
            return np.zeros(self.points.shape[1])
        return (self.points[segment + 1] - self.points[segment]) / (self.times_s[segment + 1]
                                                                    - self.times_s[segment])

    def speed_bound_inf(self, window_s: float = 0.0) -> float:
        """The largest |v|_inf (m/s) over the path: over each segment, or,
        with ``window_s`` > 0, over every stretch at least that long."""
        if len(self.times_s) < 2:
            return 0.0
        if window_s <= 0:
            return float(np.max(np.abs(np.diff(self.points, axis=0))
                                / np.diff(self.times_s)[:, None]))
        grid = np.arange(self.times_s[0], self.times_s[-1] + window_s, window_s)
        sampled = np.stack([np.interp(grid, self.times_s, axis) for axis in self.points.T], axis=1)
        return float(np.max(np.abs(np.diff(sampled, axis=0)) / window_s))

    @property
    def end_s(self) -> float:
        """When the target reaches its last knot, s."""
        return float(self.times_s[-1])


def per_item(value: float | Sequence[float], count: int, what: str, positive: bool) -> list[float]:
    """One number for every item, or a list of ``count`` of them."""
    values = [value] * count if isinstance(value, (int, float)) and not isinstance(value, bool) else value
    try:
        numbers = [float(item) for item in values]  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ScenarioError(f'{what}: expected a number or a list of {count} numbers, got {value!r}') from None
    if len(numbers) != count:
        raise ScenarioError(f'{what}: expected {count} numbers (or one for all), got {len(numbers)}')
    bad = [item for item in numbers if not math.isfinite(item) or (item <= 0 if positive else item < 0)]
    if bad:
        raise ScenarioError(f'{what}: every value must be finite and {"> 0" if positive else ">= 0"}, got {bad[0]!r}')
    return numbers


def waypoint_track(waypoints: Sequence[Sequence[float]], speeds_mps: float | Sequence[float],
                   dwell_s: float | Sequence[float] = 0.0) -> Track:
    """The target stands ``dwell_s`` at each waypoint (the first one
    included: the run's start), then drives straight to the next at that
    leg's speed (``speeds_mps``: one for every leg, or a list of one per
    leg); it stops at the last waypoint. Raises ScenarioError."""
    points = np.asarray(waypoints, dtype=float)
    if points.ndim != 2 or len(points) < 2 or not np.all(np.isfinite(points)):
        raise ScenarioError(f'target.waypoints: expected two or more points of finite numbers, got {waypoints!r}')
    speeds = per_item(speeds_mps, len(points) - 1, 'target.speeds', positive=True)
    dwells = per_item(dwell_s, len(points), 'target.dwell_s', positive=False)
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if np.any(lengths <= 0):
        raise ScenarioError(f'target.waypoints: waypoint {int(np.argmin(lengths)) + 1} repeats the one before it '
                            '(dwell there instead: dwell_s)')
    times, knots, now = [], [], 0.0
    for index, point in enumerate(points):
        times.append(now)
        knots.append(point)
        if dwells[index] > 0:
            now += dwells[index]
            times.append(now)
            knots.append(point)
        if index < len(speeds):
            now += float(lengths[index]) / speeds[index]
    return Track(np.array(times), np.array(knots))


def recorded_track(times_s: Sequence[float], positions: Sequence[Sequence[float]]) -> Track:
    """A path from samples (times from the start of the run, s; positions,
    m), in time order with no time twice. Raises ScenarioError."""
    times = np.asarray(times_s, dtype=float)
    points = np.asarray(positions, dtype=float)
    if times.ndim != 1 or len(times) < 2 or points.shape[:1] != times.shape or points.ndim != 2:
        raise ScenarioError(f'target (recorded): expected two or more samples, as many times_s as positions, got '
                            f'{times.shape[0] if times.ndim else 0} times and {len(points)} positions')
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(points))):
        raise ScenarioError('target (recorded): times_s and positions must be finite numbers')
    if np.any(np.diff(times) <= 0):
        raise ScenarioError('target (recorded): times_s must increase from sample to sample')
    return Track(times, points)
