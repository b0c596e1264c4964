"""Depot starts: fleets that leave the place where they were parked.

Robots in a depot or a charging row stand with their bodies a little more
than r apart, their NID look-ahead points closer than r + 2 l: inside the
point barriers' violated region, where the body rows (.core.qp.bodies)
keep the bodies apart. Each case (experiments/suites/depot.yaml) is a
fleet size, how many of it are Hunters (the first robots), a layout (a row
along x, or a square lattice), headings (drawn per robot, or one drawn for
all) and a target (standing, or on a line in a random direction), all
drawn per seed: the gap between neighbouring bodies beyond r, the
target's distance and direction from the depot. Standoff formulation, the
paper's 2D parameters with R = r + 2 l + eta2. A run lasts 1.5 times the
approach at the speed left over the target's, then ``settle_s``; success is
:func:`.batch.judge`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.params import ConvoyParams, derived_sensing_radius
from ..core.qp.standoff import standoff_radii
from ..core.scenarios import RobotSpec, Scenario, TargetMotion
from ..core.vehicles import reference_offset
from ..core.vocabulary import RobotModel
from .suites import load_suite

_SUITE = load_suite('depot')


@dataclass(frozen=True)
class DepotCase:
    robots: int
    cars: int
    layout: str
    headings: str
    target: str

    @property
    def name(self) -> str:
        fleet = f'uni+{self.cars}car' if self.cars else 'uni'
        return f'depot N={self.robots} {fleet} {self.layout} {self.headings} {self.target}'

    @property
    def group(self) -> str:
        return f'depot {"with Hunters" if self.cars else "unicycles"} {self.target}'


def depot_cases() -> list[DepotCase]:
    return [DepotCase(int(robots), int(cars), str(layout), str(headings), str(target))
            for robots in _SUITE['robots'] for cars in _SUITE['cars'] for layout in _SUITE['layouts']
            for headings in _SUITE['headings'] for target in _SUITE['targets']]


def depot_params() -> ConvoyParams:
    params = ConvoyParams(formulation='standoff')
    return params.replace(sensing_radius=derived_sensing_radius(params, params.lookahead))


def _layout(case: DepotCase, rng: np.random.Generator, r: float) -> np.ndarray:
    """(N, 2) the parked bodies, each neighbour r + gap apart (gap drawn per seed)."""
    low, high = (float(x) for x in _SUITE['gap_m'])
    gap = r + rng.uniform(low, high)
    if case.layout == 'row':
        return np.array([[k * gap, 0.0] for k in range(case.robots)])
    columns = math.ceil(math.sqrt(case.robots))
    return np.array([[k % columns, k // columns] for k in range(case.robots)], dtype=float) * gap


def build_depot(case: DepotCase, seed: int) -> Scenario:
    """The scenario of one run (deterministic in ``seed``)."""
    params = depot_params()
    rng = np.random.default_rng([case.robots, case.cars, seed])
    centres = _layout(case, rng, params.collision_radius)
    headings = (np.full(case.robots, rng.uniform(-math.pi, math.pi)) if case.headings == 'alike'
                else rng.uniform(-math.pi, math.pi, case.robots))
    bearing = rng.uniform(0.0, 2 * math.pi)
    distance = rng.uniform(*(float(x) for x in _SUITE['target_distance_m']))
    start = centres.mean(axis=0) + distance * np.array([math.cos(bearing), math.sin(bearing)])
    speed = float(_SUITE['target_speed_mps']) if case.target == 'line' else 0.0
    heading = rng.uniform(0.0, 2 * math.pi)
    velocity = (speed * math.cos(heading), speed * math.sin(heading))
    robots = tuple(RobotSpec(f'robot{k + 1}', (float(c[0]), float(c[1])), float(h),
                             RobotModel.CAR_LIKE.value if k < case.cars else RobotModel.UNICYCLE.value)
                   for k, (c, h) in enumerate(zip(centres, headings, strict=True)))
    return Scenario(name=f'{case.name} seed {seed}', params=params, robots=robots,
                    target=TargetMotion(motion='line', start=(float(start[0]), float(start[1])), velocity=velocity),
                    duration_s=depot_duration_s(case))


def depot_duration_s(case: DepotCase) -> float:
    """One length for every seed of a case: from the farthest target start
    to the ring, 1.5 times over at the speed left over the target's, then settle_s."""
    params = depot_params()
    rho, _ = standoff_radii(params, case.robots, reference_offset(RobotModel.UNICYCLE.value, params.lookahead))
    speed = float(_SUITE['target_speed_mps']) if case.target == 'line' else 0.0
    # The target's farthest start from the depot's centre, and the depot's half extent beyond it.
    extent = (case.robots - 1 if case.layout == 'row' else math.ceil(math.sqrt(case.robots)) * math.sqrt(2))
    farthest = float(_SUITE['target_distance_m'][1]) + 0.5 * extent * (params.collision_radius + 0.3)
    return round(1.5 * (farthest + rho) / (params.input_limit - speed) + float(_SUITE['settle_s']))
