"""What a scenario file may say: the keys of every part, and the fleets that
cannot convoy (too few robots, robots on top of each other or in an
obstacle, breakdowns that leave too few). Each problem is one
:class:`~.errors.ScenarioError` sentence naming the key and the fix."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from .errors import ScenarioError

TARGET_KEYS = {'static': {'motion', 'start'}, 'line': {'motion', 'start', 'velocity'},
               'circle': {'motion', 'center', 'radius', 'angular_rate', 'start_angle'},
               'waypoints': {'motion', 'waypoints', 'speeds', 'dwell_s'},
               'recorded': {'motion', 'times_s', 'positions'}}
ROBOT_KEYS = {'name', 'position', 'heading', 'model'}
RANDOM_START_KEYS = {'count', 'seed', 'half_width', 'min_separation', 'target_keepout'}
OBSTACLE_KEYS = {'center', 'radius'}
BREAKDOWN_KEYS = {'robot', 'time_s'}


def mapping(value: Any, what: str, known: set[str]) -> Mapping[str, Any]:
    """``value`` as a mapping with only ``known`` keys (ScenarioError otherwise)."""
    if not isinstance(value, Mapping):
        raise ScenarioError(f'{what} must be a mapping with keys {sorted(known)}, got {value!r}')
    unknown = sorted(str(key) for key in set(value) - known)
    if unknown:
        raise ScenarioError(f'{what}: unknown keys {unknown}; known: {sorted(known)} (a misspelling?)')
    return value


def entries(value: Any, what: str, known: set[str]) -> list[Mapping[str, Any]]:
    """``value`` (None for none) as a list of mappings with only ``known`` keys."""
    if value is None:
        return []
    if not isinstance(value, list):
        raise ScenarioError(f'{what} must be a list of mappings with keys {sorted(known)}, got {value!r}')
    return [mapping(entry, f'{what}[{index}]', known) for index, entry in enumerate(value)]


def integer(value: Any, what: str, low: int) -> int:
    """An integer >= ``low`` (a float with an integral value is accepted)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value) or value < low:
        raise ScenarioError(f'{what}: expected an integer >= {low}, got {value!r}')
    return int(value)


def check_fleet(names: Sequence[str], positions: np.ndarray, dimension: int, collision_radius: float,
                obstacles: Sequence[Any]) -> None:
    """Enough robots for a hull around the target, no two closer than r, none in an obstacle.

    positions: (N, n) the bodies' starts, m; obstacles: with ``center`` and ``radius``."""
    if len(names) < dimension + 1:
        raise ScenarioError(f'{len(names)} robot(s): a target strictly inside the fleet\'s convex hull needs at '
                            f'least {dimension + 1} robots in {dimension}D; add robots')
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            distance = float(np.linalg.norm(positions[i] - positions[j]))
            if distance < collision_radius:
                raise ScenarioError(f'robots {names[i]} and {names[j]} start {distance:.3f} m apart, closer than '
                                    f'collision_radius r = {collision_radius} m: move them apart')
    for obstacle in obstacles:
        inside = np.linalg.norm(positions - np.asarray(obstacle.center), axis=1) < obstacle.radius
        if np.any(inside):
            raise ScenarioError(f'robot {names[int(np.argmax(inside))]} starts inside the obstacle at '
                                f'{list(obstacle.center)} (radius {obstacle.radius} m): move it or the obstacle')


def check_breakdowns(robots: Sequence[str], breakdowns: Sequence[tuple[str, float]], duration_s: float,
                     dimension: int) -> None:
    """Each robot breaks at most once, within the run, and enough robots keep working."""
    seen: set[str] = set()
    for index, (robot, time_s) in enumerate(breakdowns):
        if robot in seen:
            raise ScenarioError(f'breakdowns[{index}]: {robot} already breaks down earlier in the list; '
                                'a robot breaks down once')
        seen.add(robot)
        if not 0.0 <= time_s <= duration_s:
            raise ScenarioError(f'breakdowns[{index}].time_s = {time_s} s is outside the run (0 .. duration_s = '
                                f'{duration_s} s)')
    working = len(robots) - len(seen)
    if working < dimension + 1:
        raise ScenarioError(f'after the breakdowns {working} robot(s) keep working: a hull around the target '
                            f'needs at least {dimension + 1} in {dimension}D; break fewer')
