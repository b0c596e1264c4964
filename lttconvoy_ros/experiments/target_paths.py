"""Real-like target paths: stop-and-go, 90-degree and U turns, speed ramps,
zigzags and figure-eights, in 2D (unicycles, the paper's 2D parameters) and
3D (holonomic robots, the paper's 3D parameters at 50 Hz), on the node's
defaults (standoff formulation; R derived).

A case is (dimension, path) (experiments/suites/target_paths.yaml); per seed
the fleet's size, its starts (random headings, controlled points r + 2 l
plus 2-300 mm apart, a box ``start_distance_m`` from the target), the
target's cruising speed, the path's scale, direction and handedness are
drawn. Every path is waypoints (core.target_paths): the target stands while
the fleet approaches (1.5 times the farthest start's distance over zeta, plus
``settle_s``), drives the path, turns through arcs of 15-degree chords (a
real target turns at a radius, not on the spot), and stands ``settle_s`` at
the end; stop-and-go stands ``stop_s`` at two stops on the way; the speed
ramp drives its five legs at 0.25, 0.5, 0.75, 1 and 1.25 times the cruising
speed (at most 0.9 zeta).

Judged by :func:`.batch.judge` plus ``standing``: over the last
``settled_window_s`` of every standing phase (the approach, each stop, the
end) the centroid error stays within 0.05 r.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.geometry import spaced_points
from ..core.params import PAPER_3D, ConvoyParams, derived_sensing_radius
from ..core.scenarios import RobotSpec, Scenario, TargetMotion
from ..core.vehicles import reference_offset
from ..core.vocabulary import RobotModel
from .suites import load_suite

_SUITE = load_suite('target_paths')
ARC_STEP_RAD = math.radians(15.0)
RAMP = (0.25, 0.5, 0.75, 1.0, 1.25)


@dataclass(frozen=True)
class PathCase:
    dimension: int
    path: str

    @property
    def name(self) -> str:
        return f'path {self.dimension}D {self.path}'

    @property
    def group(self) -> str:
        return f'target paths {self.dimension}D'


def target_path_cases() -> list[PathCase]:
    return [PathCase(dimension, str(path)) for dimension in (2, 3) for path in _SUITE['paths']]


def path_params(dimension: int) -> ConvoyParams:
    if dimension == 2:
        params = ConvoyParams(formulation='standoff')
        return params.replace(sensing_radius=derived_sensing_radius(params, params.lookahead))
    return PAPER_3D.replace(formulation='standoff', control_rate_hz=50.0)


def _arc(start: np.ndarray, heading: float, radius: float, turn: float) -> tuple[list[np.ndarray], float]:
    """Chord points of an arc of ``turn`` rad (left positive) from ``start``
    at ``heading``; (points after the start, the heading at its end)."""
    steps = max(1, int(math.ceil(abs(turn) / ARC_STEP_RAD)))
    side = math.copysign(1.0, turn)
    centre = start + radius * np.array([-math.sin(heading), math.cos(heading)]) * side
    points = []
    for k in range(1, steps + 1):
        angle = heading - side * math.pi / 2 + turn * k / steps
        points.append(centre + radius * np.array([math.cos(angle), math.sin(angle)]))
    return points, heading + turn


# Each path as steps: ('line', length in legs), ('arc', turn in half turns,
# left positive, at a third of a leg's radius), ('stop',): the target
# stands where it is; ('heading', half turns): the direction it sets off in.
PATH_STEPS: dict[str, tuple[tuple, ...]] = {
    'stop_and_go': (('line', 1.0), ('stop',), ('line', 1.0), ('stop',), ('line', 1.0)),
    'turn_90': (('line', 1.0), ('arc', 0.5), ('line', 1.0)),
    'u_turn': (('line', 1.0), ('arc', 1.0), ('line', 1.0)),
    'speed_ramp': (('line', 0.5),) * len(RAMP),
    'zigzag': (('heading', 0.25), ('line', 0.5), ('arc', -0.5), ('line', 0.5), ('arc', 0.5), ('line', 0.5),
               ('arc', -0.5), ('line', 0.5), ('arc', 0.5), ('line', 0.5)),
    'figure_eight': (('arc', 2.0), ('arc', -2.0)),
}


def plane_path(path: str, leg: float, sign: float) -> tuple[list[np.ndarray], list[int]]:
    """(waypoints in the plane from the origin heading +x, the indices the
    target stops at) of one path (:data:`PATH_STEPS`) of leg length ``leg``
    m, its turns to the left (``sign`` 1) or mirrored (-1)."""
    points, stops, heading = [np.zeros(2)], [], 0.0
    for step in PATH_STEPS[path]:
        if step[0] == 'line':
            points.append(points[-1] + step[1] * leg * np.array([math.cos(heading), math.sin(heading)]))
        elif step[0] == 'arc':
            arc, heading = _arc(points[-1], heading, leg / 3.0, sign * step[1] * math.pi)
            points += arc
        elif step[0] == 'heading':
            heading += sign * step[1] * math.pi
        else:
            stops.append(len(points) - 1)
    return points, stops


def _target(case: PathCase, params: ConvoyParams, rng: np.random.Generator,
            approach_s: float) -> TargetMotion:
    n = case.dimension
    speed = float(rng.uniform(*_SUITE['speed_mps'][n]))
    leg = float(rng.uniform(*_SUITE['leg_m'][n]))
    flat, stops = plane_path(case.path, leg, 1.0 if rng.uniform() < 0.5 else -1.0)
    # A random orientation: in 3D the path's plane tilted too.
    rotation = _rotation(rng, n)
    waypoints = [tuple(float(x) for x in rotation @ np.append(p, [0.0] * (n - 2))) for p in flat]
    legs = len(waypoints) - 1
    top = 0.9 * params.input_limit
    speeds = ([min(top, speed * RAMP[k]) for k in range(legs)] if case.path == 'speed_ramp'
              else [speed] * legs)
    dwell = [0.0] * len(waypoints)
    dwell[0] = approach_s
    for index in stops:
        dwell[index] = float(_SUITE['stop_s'][n])
    return TargetMotion(motion='waypoints', start=waypoints[0], waypoints=tuple(waypoints), speeds=tuple(speeds),
                        dwell_s=tuple(dwell))


def _rotation(rng: np.random.Generator, n: int) -> np.ndarray:
    if n == 2:
        angle = float(rng.uniform(0.0, 2 * math.pi))
        return np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _starts(case: PathCase, params: ConvoyParams, count: int, spacing: float, clear_m: float,
            rng: np.random.Generator) -> np.ndarray:
    """(count, n) controlled points, pairwise ``spacing`` apart, in a box
    ``start_distance_m`` from the target's start (the origin), farther than
    ``clear_m`` from it; the box grows 10 % when it jams."""
    n = case.dimension
    direction = rng.normal(size=n)
    centre = float(rng.uniform(*_SUITE['start_distance_m'][n])) * direction / np.linalg.norm(direction)
    half = 0.5 * spacing * math.ceil(count ** (1.0 / n)) * 1.5
    return spaced_points(rng, count, centre, half, spacing, np.zeros(n), clear_m)


def build_target_path(case: PathCase, seed: int) -> Scenario:
    """The scenario of one run (deterministic in ``seed``)."""
    n = case.dimension
    params = path_params(n)
    rng = np.random.default_rng([n, list(_SUITE['paths']).index(case.path), seed])
    fleet = _SUITE['fleets'][n]
    count = int(rng.integers(fleet['robots'][0], fleet['robots'][1] + 1))
    model = RobotModel(fleet['model'])
    offset = reference_offset(model.value, params.lookahead)
    spacing = params.collision_radius + 2 * offset + float(rng.uniform(0.002, 0.3))
    points = _starts(case, params, count, spacing, 3.0 * params.collision_radius, rng)
    farthest = float(np.linalg.norm(points, axis=1).max())
    settle = float(_SUITE['settle_s'][n])
    approach = 1.5 * farthest / params.input_limit + settle
    target = _target(case, params, rng, approach)
    headings = rng.uniform(-math.pi, math.pi, count) if model.planar else np.zeros(count)
    if model.planar:
        bodies = points - offset * np.stack([np.cos(headings), np.sin(headings)], axis=1)
    else:
        bodies = points
    robots = tuple(RobotSpec(f'robot{k + 1}', tuple(float(x) for x in b), float(h), model.value)
                   for k, (b, h) in enumerate(zip(bodies, headings, strict=True)))
    duration = float(target.track.end_s) + settle  # type: ignore[union-attr]
    return Scenario(name=f'{case.name} seed {seed}', params=params, robots=robots, target=target,
                    duration_s=round(duration, 2))


def standing_phases(target: TargetMotion, duration_s: float) -> list[tuple[float, float]]:
    """(start s, end s) of every stretch the target stands: its dwells and,
    after its last waypoint, to the end of the run."""
    track = target.track
    if track is None:
        return [(0.0, duration_s)] if target.motion == 'static' else []
    phases = [(float(track.times_s[k]), float(track.times_s[k + 1])) for k in range(len(track.times_s) - 1)
              if np.allclose(track.points[k], track.points[k + 1])]
    if track.end_s < duration_s:
        phases.append((track.end_s, duration_s))
    return phases


def settled_in_standing_phases(times: np.ndarray, errors: np.ndarray, target: TargetMotion, duration_s: float,
                               limit_m: float) -> bool:
    """The centroid error ``errors`` (T,) m within ``limit_m`` over the last
    ``settled_window_s`` of every standing phase."""
    window = float(_SUITE['settled_window_s'])
    for start, end in standing_phases(target, duration_s):
        chosen = (times >= max(start, end - window)) & (times <= end)
        if chosen.any() and float(errors[chosen].max()) > limit_m:
            return False
    return True
