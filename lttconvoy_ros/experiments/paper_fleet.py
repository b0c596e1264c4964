"""The paper's own fleet: Hunters (car-like) and Scouts (unicycles), all three objectives.

A case (experiments/suites/paper_fleet.yaml) is a fleet (N robots, how many
of them Hunters: the first ones; all of them for an all-car fleet), a
target and a variant; everything else is drawn per seed:

* the paper's 2D parameters on the node's defaults: r = 1.5 m, zeta =
  0.2 m/s, R = r + 2 l + eta2 (4.4 m), standoff formulation;
* starts: the bodies in a box ``start_box_m`` wide (larger where the
  fleet does not fit) beside the target's start (its centre
  ``start_distance_m`` away, in a random direction),
  controlled points r + 2 l plus ``spacing_extra_m`` apart, headings random;
* the target: 'line' (``speed_mps``, a random direction), 'standing', or
  'circle' (the same speeds, a radius from ``circle_room_m`` beyond R_min +
  rho, so that a car in its place on the ring can follow it);
* variants: 'plain'; 'breakdown' (one robot, any, stops for good at a time
  drawn in ``breakdown_s``; fleets of 4 or more, so that the survivors can
  still hold the target inside their hull); 'post' (an obstacle of radius ``post_radius_m``
  on the target's path, met ``post_s`` after the start, or up to twice as
  late where the path runs among the starts); 'walls' (a
  rectangle around the starts and the target's whole path, with the room the
  ring needs, rho + l, plus ``wall_room_m``, beyond a margin of
  ``wall_margin_m``).

A run lasts the approach (1.5 times the farthest start's distance to the
ring at the speed left over the target's), the last event, then
``settle_s``; with a breakdown or a post, plus the time the target takes
to carry the ring past it. Success is :func:`.batch.judge`: Objectives 1,
2 and 3 and the batch's other checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import ScenarioError
from ..core.geometry import Arena, Obstacle, spaced_points
from ..core.params import ConvoyParams, derived_sensing_radius
from ..core.qp.standoff import standoff_radii
from ..core.scenarios import Breakdown, RobotSpec, Scenario, TargetMotion
from ..core.vehicles import HUNTER_1, reference_offset
from ..core.vocabulary import RobotModel
from .suites import load_suite

_SUITE = load_suite('paper_fleet')


@dataclass(frozen=True)
class PaperFleetCase:
    robots: int
    cars: int
    target: str
    variant: str

    @property
    def name(self) -> str:
        fleet = 'cars' if self.cars == self.robots else f'uni+{self.cars}car'
        return f'fleet N={self.robots} {fleet} {self.target} {self.variant}'

    @property
    def group(self) -> str:
        fleet = 'Hunters only' if self.cars == self.robots else 'Hunters and Scouts'
        return f'paper fleet, {fleet}, {self.target}'


# A breakdown leaves N - 1 robots: Objective 1 (the target strictly inside
# their hull) needs N - 1 >= n + 1 = 3 of them.
MIN_ROBOTS_FOR_BREAKDOWN = 4


def paper_fleet_cases() -> list[PaperFleetCase]:
    return [PaperFleetCase(int(robots), int(cars), str(target), str(variant))
            for robots, cars in _SUITE['fleets'] for target, variants in _SUITE['targets'].items()
            for variant in variants if variant != 'breakdown' or robots >= MIN_ROBOTS_FOR_BREAKDOWN]


def paper_fleet_params() -> ConvoyParams:
    params = ConvoyParams()  # the node's defaults: the standoff formulation, its IMM estimator
    return params.replace(sensing_radius=derived_sensing_radius(params, params.lookahead))


def _radii(case: PaperFleetCase) -> tuple[float, float, float]:
    """(rho, offset, R_min) of the case's fleet, m."""
    params = paper_fleet_params()
    offset = reference_offset(RobotModel.UNICYCLE.value, params.lookahead)
    rho, _ = standoff_radii(params, case.robots, offset)
    return rho, offset, HUNTER_1.min_turning_radius


def _target(case: PaperFleetCase, rng: np.random.Generator) -> TargetMotion:
    speed = float(rng.uniform(*_SUITE['speed_mps']))
    if case.target == 'standing':
        return TargetMotion(motion='static', start=(0.0, 0.0))
    if case.target == 'line':
        heading = rng.uniform(0.0, 2 * math.pi)
        return TargetMotion(motion='line', start=(0.0, 0.0),
                            velocity=(speed * math.cos(heading), speed * math.sin(heading)))
    rho, _, r_min = _radii(case)
    radius = r_min + rho + float(rng.uniform(*_SUITE['circle_room_m']))
    angle = float(rng.uniform(-math.pi, math.pi))
    sense = 1.0 if rng.uniform() < 0.5 else -1.0
    center = -radius * np.array([math.cos(angle), math.sin(angle)])   # through the origin at t = 0
    return TargetMotion(motion='circle', center=(float(center[0]), float(center[1])), radius=radius,
                        angular_rate=sense * speed / radius, start_angle=angle)


def _starts(case: PaperFleetCase, rng: np.random.Generator, spacing: float, clear_m: float) -> np.ndarray:
    """(N, 2) controlled points in the start box, pairwise ``spacing`` apart,
    farther than ``clear_m`` from the target's start (the origin); a box that
    jams (random placement stuck) is drawn again 10 % larger."""
    bearing = rng.uniform(0.0, 2 * math.pi)
    centre = float(rng.uniform(*_SUITE['start_distance_m'])) * np.array([math.cos(bearing), math.sin(bearing)])
    return spaced_points(rng, case.robots, centre, 0.5 * float(_SUITE['start_box_m']), spacing, np.zeros(2), clear_m)


def _post(target: TargetMotion, bodies: np.ndarray, radius: float, clear_m: float,
          rng: np.random.Generator) -> Obstacle:
    """A post on the target's path, met within ``post_s`` (or, where the path
    runs among the starts until then, up to twice as late), clear of every
    start by ``clear_m``."""
    first, last = (float(x) for x in _SUITE['post_s'])
    for attempt in range(400):
        centre = target.position(float(rng.uniform(first, last * (1 + attempt // 200))))[:2]
        if np.linalg.norm(bodies - centre, axis=1).min() > radius + clear_m:
            return Obstacle((float(centre[0]), float(centre[1])), radius)
    raise ScenarioError('no place on the target path clear of the starts for the post')


def paper_fleet_duration_s(case: PaperFleetCase) -> float:
    """One length for every seed of a case (module docstring)."""
    params = paper_fleet_params()
    rho, _, _ = _radii(case)
    speed = float(_SUITE['speed_mps'][1]) if case.target != 'standing' else 0.0
    farthest = float(_SUITE['start_distance_m'][1]) + math.sqrt(2) * 0.5 * float(_SUITE['start_box_m'])
    events = 1.5 * (farthest + rho) / (params.input_limit - speed)
    if case.variant == 'breakdown':
        events = max(events, float(_SUITE['breakdown_s'][1]))
    if case.variant == 'post':
        events = max(events, 2 * float(_SUITE['post_s'][1]))
    passing = 0.0
    if case.variant in ('breakdown', 'post') and case.target != 'standing':
        passing = 2.0 * (rho + params.sensing_radius) / float(_SUITE['speed_mps'][0])
    return round(events + passing + float(_SUITE['settle_s']))


def _walls(target: TargetMotion, points: np.ndarray, duration_s: float, room_m: float, margin_m: float) -> Arena:
    """A rectangle around the starts and the target's path, ``room_m`` beyond
    the margin from each."""
    path = np.array([target.position(t)[:2] for t in np.linspace(0.0, duration_s, 200)])
    low = np.minimum(path.min(axis=0) - room_m, points.min(axis=0) - 1.0) - margin_m
    high = np.maximum(path.max(axis=0) + room_m, points.max(axis=0) + 1.0) + margin_m
    return Arena(((float(low[0]), float(low[1])), (float(high[0]), float(low[1])),
                  (float(high[0]), float(high[1])), (float(low[0]), float(high[1]))), margin_m)


def build_paper_fleet(case: PaperFleetCase, seed: int) -> Scenario:
    """The scenario of one run (deterministic in ``seed``)."""
    params = paper_fleet_params()
    rng = np.random.default_rng([case.robots, case.cars, sorted(_SUITE['targets']).index(case.target),
                                 ('plain', 'breakdown', 'post', 'walls').index(case.variant), seed])
    rho, offset, _ = _radii(case)
    target = _target(case, rng)
    spacing = params.collision_radius + 2 * offset + float(rng.uniform(*_SUITE['spacing_extra_m']))
    clear_m = rho + 2 * offset
    points = _starts(case, rng, spacing, clear_m)
    headings = rng.uniform(-math.pi, math.pi, case.robots)
    bodies = points - offset * np.stack([np.cos(headings), np.sin(headings)], axis=1)
    duration = paper_fleet_duration_s(case)
    breakdowns: tuple[Breakdown, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    arena = None
    if case.variant == 'breakdown':
        breakdowns = (Breakdown(f'robot{int(rng.integers(case.robots)) + 1}',
                                round(float(rng.uniform(*_SUITE['breakdown_s'])), 2)),)
    elif case.variant == 'post':
        obstacles = (_post(target, bodies, float(rng.uniform(*_SUITE['post_radius_m'])), offset + 0.3, rng),)
    elif case.variant == 'walls':
        arena = _walls(target, bodies, duration, rho + offset + float(_SUITE['wall_room_m']),
                       float(_SUITE['wall_margin_m']))
    robots = tuple(RobotSpec(f'robot{k + 1}', (float(b[0]), float(b[1])), float(h),
                             RobotModel.CAR_LIKE.value if k < case.cars else RobotModel.UNICYCLE.value)
                   for k, (b, h) in enumerate(zip(bodies, headings, strict=True)))
    return Scenario(name=f'{case.name} seed {seed}', params=params, robots=robots, target=target,
                    duration_s=duration, obstacles=obstacles, breakdowns=breakdowns, arena=arena)


__all__ = ['PaperFleetCase', 'build_paper_fleet', 'paper_fleet_cases', 'paper_fleet_duration_s',
           'paper_fleet_params']
